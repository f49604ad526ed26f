"""Print the terramechanics truth's tables (docs/physics/terramechanics.md).

- the immobilised share of the Ames map (the 24 cells of Table A.1, steady state) against
  payload, of the textured ``ames_lhs1`` field and of the ``white_sands`` field, on both
  soils (``chrono_twin`` on the twin's own cell values);
- the critical strength against payload, and its reason; the slip just above it (the
  approach to the 95 % threshold);
- the Chrono-twin straight runs (paper Fig. 4C-D): where the RHex rover stops;
- the truth's slip against today's risk models over α in [0.2, 20] N/cm³;
- slip against grade, and the steepest grade climbed;
- Bekker's closed form against the full integral;
- table construction time and the cost of one ``advance`` (timeit, best of repeats).

Run: ``OMP_NUM_THREADS=1 .venv/bin/python benchmarks/terramechanics_tables.py``
"""

from __future__ import annotations

import os
import time
import timeit

import numpy as np

from lsrc_env import limit_blas_threads
from lsrc_env.robots import get_rover, make_vehicle
from lsrc_env.robots.wheeled import HARDWARE as WHEELED
from lsrc_env.scenarios import make_scenario
from lsrc_env.scenarios.ames_chrono import CHRONO_TWIN_TABLE_NCM3
from lsrc_env.scenarios.ames_lhs1 import AMES_LHS1_TABLE_NCM3
from lsrc_env.terramechanics import BekkerSoil, drive_straight, rim_forces, wheel_static_sinkage_m

AMES = np.asarray(AMES_LHS1_TABLE_NCM3, dtype=float)
PAYLOADS_KG = (0.0, 20.0, 40.0, 60.0, 80.0, 100.0)


def shares() -> dict[tuple[str, str], float]:
    textured = make_scenario("ames_lhs1", rng=0).alpha_ncm3
    sands = make_scenario("white_sands", rng=0).alpha_ncm3
    twin_cells = np.asarray(CHRONO_TWIN_TABLE_NCM3, dtype=float)
    print("Immobilised share (steady state; paper at 60 kg: wheeled 63 %, RHex 28 %). "
          "slip_above: the slip at 1.02 alpha*")
    print("  soil         vehicle  payload_kg  ames_24_cells  ames_textured  white_sands  "
          "alpha*_ncm3  slip_above  reason_below")
    at60 = {}
    for soil in ("bekker", "chrono_twin"):
        cells_of = twin_cells if soil == "chrono_twin" else AMES
        for name in ("wheeled", "rhex"):
            for payload in PAYLOADS_KG:
                v = make_vehicle(name, payload, soil=soil)
                crit = v.critical_alpha_ncm3()
                reason = v.steady_state([0.999 * crit]).reason[0]
                above = v.steady_state([1.02 * crit]).slip[0]
                cells = v.steady_state(cells_of).immobilised.mean()
                print(f"  {soil:11s}  {name:7s}  {payload:10.0f}  {cells:13.3f}  "
                      f"{v.steady_state(textured).immobilised.mean():13.3f}  "
                      f"{v.steady_state(sands).immobilised.mean():11.3f}  {crit:11.3f}  "
                      f"{above:10.3f}  {reason}")
                if payload == 60.0:
                    at60[soil, name] = cells
    return at60


def chrono_runs() -> None:
    print("\nChrono-twin straight runs (3 m cells of an Ames row, 0.05 s steps; paper: 80 kg "
          "stuck in raked, 40 kg crosses raked, stuck in sifted)")
    print("  row (strength along x)          vehicle  payload_kg  stuck_at_x_m  ground_there"
          "  reason        mean_v_first_cell_mps")
    for row_index in (1, 0):
        row = AMES[row_index]

        def line(x, row=row):
            return row[np.clip((np.asarray(x) // 3.0).astype(int), 0, row.size - 1)]

        label = " -> ".join(f"{v:.2f}" for v in row)
        for name, payload in (("rhex", 40.0), ("rhex", 60.0), ("rhex", 80.0),
                              ("wheeled", 0.0), ("wheeled", 60.0)):
            run = drive_straight(make_vehicle(name, payload), line, 1.0, 12.0)
            where = "-" if run.stuck_x_m is None else f"{run.stuck_x_m:.2f}"
            ground = "-" if run.stuck_x_m is None else f"{float(line(run.stuck_x_m)):.2f}"
            v0 = run.speed_mps[run.x_m < 2.5].mean()
            print(f"  y={row_index}-{row_index + 1} m: {label:19s}  {name:7s}  {payload:10.0f}  "
                  f"{where:>12s}  {ground:>12s}  {run.reason or '-':12s}  {v0:.3f}")


def truth_vs_risk() -> None:
    alphas = np.array([0.2, 0.3, 0.5, 0.7, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 6.0, 10.0, 20.0])
    print("\nSlip: truth vs the risk model (lsrc_env.robots.get_rover, on the true strength), "
          "1 = immobilised")
    for name in ("wheeled", "rhex"):
        for payload in (0.0, 40.0, 60.0, 80.0):
            truth = make_vehicle(name, payload).steady_state(alphas).slip
            model = np.asarray(get_rover(name, payload_kg=payload).slip(alphas), dtype=float)
            print(f"  {name} {payload:.0f} kg  alpha: " + " ".join(f"{a:5.2f}" for a in alphas))
            print("      truth        " + " ".join(f"{s:5.3f}" for s in truth))
            print("      risk model   " + " ".join(f"{s:5.3f}" for s in model))
            both = (truth < 1) & (model < 1)
            gap = np.abs(truth - model)[both]
            crit_t = make_vehicle(name, payload).critical_alpha_ncm3()
            crit_m = get_rover(name, payload_kg=payload).critical_alpha_ncm3
            print(f"      where both mobile: mean |diff| {gap.mean():.3f}, max {gap.max():.3f};"
                  f" immobilised disagree at {int(((truth == 1) != (model == 1)).sum())}/"
                  f"{alphas.size}; alpha* truth {crit_t:.3f}, model {crit_m:.3f} N/cm^3")


def grades() -> None:
    print("\nSlip against grade (uniform ground, 60 kg payload; 1 = immobilised) and the "
          "steepest grade still climbed")
    degrees = (0.0, 5.0, 10.0, 15.0, 20.0, 30.0)
    print("  vehicle  alpha_ncm3  " + "  ".join(f"{d:4.0f} deg" for d in degrees)
          + "  steepest_deg  reason_beyond")
    for name in ("wheeled", "rhex"):
        v = make_vehicle(name, 60.0)
        for alpha in (3.0, 5.0, 17.0):
            slips = [v.steady_state([alpha], np.radians(d)).slip[0] for d in degrees]
            fine = np.arange(0.0, 45.0, 0.25)
            stuck = np.array([v.steady_state([alpha], np.radians(d)).immobilised[0]
                              for d in fine])
            first = int(np.argmax(stuck)) if stuck.any() else fine.size
            beyond = (v.steady_state([alpha], np.radians(fine[first])).reason[0]
                      if first < fine.size else "-")
            print(f"  {name:7s}  {alpha:10.1f}  " + "  ".join(f"{x:8.3f}" for x in slips)
                  + f"  {fine[max(first - 1, 0)]:12.2f}  {beyond}")


def closed_form() -> None:
    print("\nBekker closed form vs full integral (towed rim, b = width, no shear, c1 = c2 = 0;"
          f" R = {WHEELED.wheel_radius_m} m, W = {WHEELED.wheel_width_m} m, k_phi = 3e6)")
    print("  n     z/D    closed/full - 1")
    r, w = WHEELED.wheel_radius_m, WHEELED.wheel_width_m
    for n in (1.0, 0.8, 1.2):
        soil = BekkerSoil(k_c_npm_n1=0.0, k_phi_npm_n2=3e6, n=n, cohesion_pa=0.0,
                          friction_angle_deg=0.0, janosi_k_m=0.01)
        for z_over_d in (0.002, 0.01, 0.05, 0.1):
            z = z_over_d * 2 * r
            load = rim_forces(soil, r, w, z, 0.0, c1=0.0, c2=0.0, bekker_b_m=w).vertical_n
            closed = wheel_static_sinkage_m(load, w, 2 * r, 0.0, 3e6, n)
            print(f"  {n:.1f}  {z_over_d:6.3f}  {closed / z - 1:+.4f}")


def timing() -> None:
    print(f"\nCost (OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}, "
          f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores)")
    for name in ("wheeled", "rhex"):
        start = time.perf_counter()
        vehicle = make_vehicle(name, 61.5)  # a payload not cached yet
        build_s = time.perf_counter() - start
        state = vehicle.initial_state()
        ground = np.full(vehicle.n_contacts, 3.0)
        vehicle.advance(state, ground, 0.2, 0.1)
        n = 20000
        best = min(timeit.repeat(lambda v=vehicle, s=state, g=ground: v.advance(s, g, 0.2, 0.1),
                                 number=n, repeat=7)) / n
        baseline = min(timeit.repeat(lambda: np.empty(8), number=n, repeat=7)) / n
        print(f"  {name:7s}  tables {build_s:5.2f} s   advance ({vehicle.n_contacts} contacts) "
              f"{1e6 * best:5.2f} us  (np.empty(8) here: {1e6 * baseline:4.2f} us)")


def main() -> None:
    limit_blas_threads(1)
    at60 = shares()
    chrono_runs()
    truth_vs_risk()
    grades()
    closed_form()
    timing()
    print(f"RESULT wheeled_immobilised_share={at60['bekker', 'wheeled']:.3f} "
          f"rhex_immobilised_share={at60['bekker', 'rhex']:.3f} "
          f"twin_wheeled_immobilised_share={at60['chrono_twin', 'wheeled']:.3f} "
          f"twin_rhex_immobilised_share={at60['chrono_twin', 'rhex']:.3f}")


if __name__ == "__main__":
    main()
