"""Print the sensing calibration tables quoted in the README (docs/physics/sensing.md).

- between-press repeatability, split in halves: the packing factor
  (``CALIBRATED_PRESS_STRENGTH_CV``) is fitted on the loose preparation's real Traveler
  presses (:data:`FIT_HALF`) and reported on the dense preparation's (:data:`HOLDOUT_HALF`),
  never the data it was fitted to; the slope error inside one press (HAC), and simulated
  Traveler presses at the same strengths without and with the calibrated factor;
- Ames LHS-1: mean ± SD of the scout's readings over each class's cells (``ames_lhs1`` fields,
  crawl-lattice footsteps) for both gaits, without and with the packing factor;
- the Ames stiff-ground bias: Traveler truth -> simulated scout reading per class and gait;
- the calibration curve (noise-free reading against true strength);
- crusts: reading and R² with and without a brittle crust;
- cost of one footstep (simulate + estimate, and the environment's ``measure_ground`` with the
  default and the calibrated gait) against np.polyfit on the same trace, timed interleaved
  (``_harness.interleaved``, median of 7 repeats), and the first footstep of the process
  (numba compiles the kernels, or loads them from its disk cache, on first use).

The last line is ``RESULT fit_c=… holdout_cv_sim=… holdout_cv_real=… tamped_sd=… raked_sd=…
sifted_sd=…``: the packing factor fitted on the loose half, the between-press CV of k̂ on the
held-out dense half (simulated with the calibrated factor, and real), and the calibrated
Crawl N' Sense spreads [N/cm³] over the Ames classes. Threads: BLAS/OpenMP pinned to 1
(``_harness.pin_threads``).

Run: ``OMP_NUM_THREADS=1 .venv/bin/python benchmarks/sensing_calibration.py``
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from _harness import interleaved, median, pin_threads, ratio, result
from lsrc_env.scenarios import make_scenario
from lsrc_env.sensing import _kernels
from lsrc_env.sensing.estimator import estimate_penetration, read_traveler_trace
from lsrc_env.sensing.footstep import (
    CALIBRATED_PRESS_STRENGTH_CV,
    GAITS,
    SPIRIT_TOE,
    TRAVELER_PRESS,
    TRAVELER_TOE,
    apparent_alpha_ncm3,
    measure_footsteps,
    measure_ground,
    simulate_footstep,
)

TRACES = Path(__file__).resolve().parents[1] / "tests" / "data" / "traveler_penetration"
PACKINGS = (("loose", "GB_V0565"), ("dense", "GB_V0625"))
#: The halves of the real presses: the packing factor is fitted on one, reported on the other.
FIT_HALF, HOLDOUT_HALF = "loose", "dense"
# Bartlett window of the slope error inside one press: the real force residual oscillates
# with a ~0.2 s (~90 samples) stick-slip period, so the window spans about one period.
HAC_LAG = 100
AMES = (("tamped", 5.07, 1.80, 0.24), ("raked", 1.34, 1.21, 0.23),
        ("sifted", 0.51, 0.60, 0.25))
AMES_FIELD_SEEDS = (0, 1, 2)
CURVE = (0.05, 0.1, 0.3, 0.51, 1.0, 1.34, 2.0, 3.0, 5.07, 8.38, 20.0, 100.0)
CRUSTS = ((0.3, 0.0, 0.0), (0.3, 8.0, 0.5), (1.2, 0.0, 0.0), (1.2, 10.0, 0.88),
          (1.2, 19.0, 0.88), (1.2, 40.0, 0.88), (17.0, 19.0, 0.88), (0.1, 0.0, 0.0))


def cv(values) -> float:
    """Coefficient of variation: sample SD (n − 1) over the mean."""
    values = np.asarray(values, dtype=float)
    return float(values.std(ddof=1) / values.mean())


def slope_error_hac(trace, est) -> float:
    """Relative standard error of k̂ inside one press from its correlated residuals: the
    through-the-onset slope's sandwich variance with a Bartlett window of HAC_LAG samples."""
    s = slice(est.i_start, est.i_end + 1)
    u = trace.depth_m[s] - est.depth0_m
    g = u * (trace.force_n[s] - est.k_n_per_m * u)
    var = g @ g + sum(2.0 * (1.0 - lag / (HAC_LAG + 1)) * (g[:-lag] @ g[lag:])
                      for lag in range(1, HAC_LAG + 1))
    return math.sqrt(var) / (u @ u) / est.k_n_per_m


def real_presses() -> dict[str, list[tuple[str, object, object]]]:
    """Per packing: (file name, trace, estimate) of the real Traveler presses."""
    out: dict[str, list] = {name: [] for name, _ in PACKINGS}
    for path in sorted(TRACES.glob("*.csv")):
        for name, prefix in PACKINGS:
            if path.name.startswith(prefix):
                trace = read_traveler_trace(path)
                out[name].append((path.name, trace, estimate_penetration(
                    trace.depth_m, trace.force_n, TRAVELER_TOE.area_cm2)))
    return out


def traveler_slopes(alpha: float, gait, n: int, rng) -> np.ndarray:
    """k̂ [N/m] of ``n`` simulated Traveler presses at ``alpha``."""
    out = np.empty(n)
    for i in range(n):
        tr = simulate_footstep(alpha, rng, gait=gait, toe=TRAVELER_TOE)
        out[i] = estimate_penetration(tr.depth_m, tr.force_n, TRAVELER_TOE.area_cm2).k_n_per_m
    return out


def as_recorded_press(presses) -> object:
    """TRAVELER_PRESS with the kinematics the traces record (mean descent speed over the fit
    windows, mean deepest point below the start height) instead of the settings' 1 cm/s to
    4 cm."""
    speeds, depths = [], []
    for _, trace, est in (p for rows in presses.values() for p in rows):
        s = slice(est.i_start, est.i_end + 1)
        speeds.append(np.polyfit(trace.t_s[s], trace.depth_m[s], 1)[0])
        depths.append(trace.depth_m.max())
    return dataclasses.replace(TRAVELER_PRESS, penetration_speed_mps=float(np.mean(speeds)),
                               max_depth_m=float(np.mean(depths)),
                               press_strength_cv=CALIBRATED_PRESS_STRENGTH_CV)


def ames_class_readings(gait, field_seed: int) -> dict[str, np.ndarray]:
    """Readings of crawl-lattice footsteps (0.125 m apart, 64 per 1 m cell) over each Ames
    class's cells of one ``ames_lhs1`` field."""
    field = make_scenario("ames_lhs1", rng=field_seed)
    offsets = np.arange(0.0625, 1.0, 0.125)
    rng = np.random.default_rng(1000 + field_seed)
    out = {}
    for prep, *_ in AMES:
        iy, ix = np.nonzero(field.meta["preparation"] == prep)
        xy = np.array([(x + ox, y + oy) for y, x in zip(iy, ix)
                       for oy in offsets for ox in offsets])
        out[prep] = np.array([e.alpha_ncm3 for e in measure_footsteps(field, xy, rng, gait)])
    return out


def readings(alpha: float, gait: str, n: int, rng, crust=(0.0, 0.0)) -> np.ndarray:
    out = np.empty((n, 2))
    for i in range(n):
        tr = simulate_footstep(alpha, rng, gait=gait, crust_strength_ncm2=crust[0],
                               crust_thickness_cm=crust[1])
        e = estimate_penetration(tr.depth_m, tr.force_n, SPIRIT_TOE.area_cm2)
        out[i] = e.alpha_ncm3, e.r2
    return out


def footstep_costs(gait: str, trace, rng) -> dict[str, list[float]]:
    """Seconds per call, one value per interleaved repeat: np.polyfit on ``trace`` (the
    in-run baseline), simulate, estimate, and ``measure_ground`` with the default and the
    calibrated ``gait`` (1.34 N/cm³, no crust)."""
    ground = np.array([1.34]), np.array([0.0]), np.array([0.0])
    return interleaved({
        "polyfit": lambda: np.polyfit(trace.depth_m, trace.force_n, 1),
        "simulate": lambda: simulate_footstep(1.34, rng, gait=gait),
        "estimate": lambda: estimate_penetration(trace.depth_m, trace.force_n,
                                                 SPIRIT_TOE.area_cm2),
        "env": lambda: measure_ground(*ground, rng, GAITS[gait]),
        "env_sensor_noise_only": lambda: measure_ground(
            *ground, rng, replace(GAITS[gait], press_strength_cv=0.0)),
    }, repeats=7)


def fitted_packing_cv(real_cv: float, clean_cv: float) -> float:
    """The packing factor c whose scatter, with the simulated press's own (``clean_cv``) in
    quadrature, gives the real between-press CV."""
    return math.sqrt(max(real_cv ** 2 - clean_cv ** 2, 0.0))


def repeatability(rng) -> tuple[float, float, float]:
    """Print the between-press tables; return the packing factor fitted on the fit half and
    the held-out half's simulated (calibrated) and real CVs."""
    presses = real_presses()
    c = CALIBRATED_PRESS_STRENGTH_CV
    print("Real Traveler presses (estimator k̂; slope error inside the press: HAC, "
          f"Bartlett {HAC_LAG} samples)")
    print(f"{'file':<26} {'half':<8} {'k [N/m]':>8} {'alpha':>6} {'in-press SE':>11}")
    for packing, rows in presses.items():
        half = "fit" if packing == FIT_HALF else "held out"
        for name, trace, est in rows:
            print(f"{name[:26]:<26} {half:<8} {est.k_n_per_m:>8.1f} {est.alpha_ncm3:>6.3f} "
                  f"{slope_error_hac(trace, est):>10.1%}")
    recorded = as_recorded_press(presses)
    print(f"\nBetween-press CV of k̂ at one preparation: real vs simulated Traveler presses "
          f"(400 each; packing factor c = {c})")
    print(f"{'packing':<8} {'half':<8} {'alpha':>6} {'real CV':>8} {'in-press':>8} "
          f"{'beyond':>7}  {'sim c=0':>8} {'sim c':>7} {'sim/real':>8}  {'c fitted here':>13}  "
          f"{'as recorded':>11}")
    out = {}
    for packing, rows in presses.items():
        slopes = np.array([est.k_n_per_m for *_, est in rows])
        alpha = float(slopes.mean()) / 100.0 / TRAVELER_TOE.area_cm2
        se = math.sqrt(np.mean([slope_error_hac(tr, est) ** 2 for _, tr, est in rows]))
        real_cv = cv(slopes)
        clean = cv(traveler_slopes(alpha, TRAVELER_PRESS, 400, rng))
        sim = cv(traveler_slopes(alpha, dataclasses.replace(
            TRAVELER_PRESS, press_strength_cv=c), 400, rng))
        rec = cv(traveler_slopes(alpha, recorded, 400, rng))
        beyond = math.sqrt(max(real_cv ** 2 - se ** 2, 0.0))
        here = fitted_packing_cv(real_cv, clean)
        half = "fit" if packing == FIT_HALF else "held out"
        print(f"{packing:<8} {half:<8} {alpha:>6.3f} {real_cv:>8.1%} {se:>8.1%} {beyond:>7.1%}  "
              f"{clean:>8.1%} {sim:>7.1%} {sim / real_cv:>8.2f}  {here:>13.3f}  {rec:>11.1%}")
        out[packing] = (real_cv, clean, sim)
    fit_c = fitted_packing_cv(*out[FIT_HALF][:2])
    real_hold, _, sim_hold = out[HOLDOUT_HALF]
    feb19 = [est.k_n_per_m for name, _, est in presses["dense"] if "new" not in name]
    print(f"dense without the separate GB_V0625new preparation: real CV {cv(feb19):.1%}")
    print(f"'as recorded': the press the traces show ({100 * recorded.penetration_speed_mps:.2f}"
          f" cm/s to {100 * recorded.max_depth_m:.1f} cm) instead of the settings' 1 cm/s "
          "to 4 cm")
    print(f"c fitted on the {FIT_HALF} half: {fit_c:.3f} (calibrated constant: {c}); on the "
          f"held-out {HOLDOUT_HALF} half the simulated CV is {sim_hold:.1%} against the real "
          f"{real_hold:.1%} (sim/real {sim_hold / real_hold:.2f})")
    return fit_c, sim_hold, real_hold


def ames_spread() -> dict[str, float]:
    """Print the Ames class means ± SDs; return the calibrated crawl SDs per class."""
    print(f"\nAmes LHS-1: scout readings over each class's cells (mean ± SD, fields "
          f"{AMES_FIELD_SEEDS}, 64 footsteps per cell)")
    columns = [(f"{g} c=0", replace(GAITS[g], press_strength_cv=0.0)) for g in GAITS] + [
        (f"{g} c={CALIBRATED_PRESS_STRENGTH_CV}", GAITS[g]) for g in GAITS]
    table = {}
    for label, gait in columns:
        per_seed = [ames_class_readings(gait, s) for s in AMES_FIELD_SEEDS]
        table[label] = {prep: (float(np.mean([r[prep].mean() for r in per_seed])),
                               float(np.mean([r[prep].std() for r in per_seed])))
                        for prep, *_ in AMES}
    print(f"{'class':>7} {'paper':>12}  " + "  ".join(f"{label:>22}" for label, _ in columns))
    for prep, _, mean, spread in AMES:
        cells = [f"{table[label][prep][0]:>13.2f} ± {table[label][prep][1]:.3f}"
                 for label, _ in columns]
        print(f"{prep:>7} {mean:>5.2f} ± {spread:.2f}  " + "  ".join(f"{c:>22}" for c in cells))
    calibrated = table[f"crawl_n_sense c={CALIBRATED_PRESS_STRENGTH_CV}"]
    return {prep: calibrated[prep][1] for prep, *_ in AMES}


def main() -> None:
    pin_threads(1)
    t = time.perf_counter()
    tr = simulate_footstep(1.34, np.random.default_rng(0))
    estimate_penetration(tr.depth_m, tr.force_n, SPIRIT_TOE.area_cm2)
    first_s = time.perf_counter() - t
    cached = all(not k.stats.cache_misses for k in (_kernels.press_trace, _kernels.fit_press))
    # Own draws for the repeatability tables, so the older tables keep theirs.
    fit_c, cv_sim, cv_real = repeatability(np.random.default_rng(1))
    spreads = ames_spread()
    rng = np.random.default_rng(0)  # the remaining tables' draws

    print("\nAmes stiff-ground bias at the class truths (Spirit toe, default gaits, 300 noisy "
          "footsteps per class)")
    print(f"{'class':>7} {'truth':>6} {'paper scout':>12}  " + "  ".join(
        f"{g + ' noise-free':>24} {'simulated':>14} {'R2':>5}" for g in GAITS))
    for name, alpha, mean, spread in AMES:
        cells = []
        for g in GAITS:
            r = readings(alpha, g, 300, rng)
            free = float(apparent_alpha_ncm3(alpha, g))
            cells.append(f"{free:>24.3f} {r[:, 0].mean():>7.2f} ± {r[:, 0].std():.3f} "
                         f"{r[:, 1].mean():>5.3f}")
        print(f"{name:>7} {alpha:>6.2f} {mean:>5.2f} ± {spread:.2f}  " + "  ".join(cells))

    print("\nCalibration curve: noise-free reading [N/cm³] for true α")
    print("alpha          " + " ".join(f"{a:>6g}" for a in CURVE))
    for g in GAITS:
        print(f"{g:<14} " + " ".join(f"{v:>6.3f}" for v in apparent_alpha_ncm3(CURVE, g)))

    print("\nCrusts: mean reading and R² of 100 noisy footsteps (default gaits)")
    print(f"{'alpha':>6} {'crust':>6} {'h_cm':>5}  " + "  ".join(f"{g:>22}" for g in GAITS))
    for alpha, sigma, h in CRUSTS:
        cells = []
        for g in GAITS:
            r = readings(alpha, g, 100, rng, (sigma, h))
            cells.append(f"{r[:, 0].mean():>10.2f} / R2 {r[:, 1].mean():.2f}")
        print(f"{alpha:>6g} {sigma:>6g} {h:>5g}  " + "  ".join(f"{c:>22}" for c in cells))

    print("\nCost per footstep (interleaved, median of 7 repeats of ~0.1 s each)")
    for g in GAITS:
        tr = simulate_footstep(1.34, rng, gait=g)
        t = footstep_costs(g, tr, rng)
        base = t["polyfit"]
        print(f"{g:<14} polyfit {1e6 * median(base):5.0f} us   simulate "
              f"{1e6 * median(t['simulate']):5.0f} us ({ratio(t['simulate'], base):.1f}x)   "
              f"estimate {1e6 * median(t['estimate']):5.0f} us "
              f"({ratio(t['estimate'], base):.1f}x)   measure_ground "
              f"{1e6 * median(t['env']):5.1f} us ({ratio(t['env'], base):.1f}x), sensor noise only "
              f"{1e6 * median(t['env_sensor_noise_only']):5.1f} us "
              f"({ratio(t['env_sensor_noise_only'], t['env']):.2f}x)   samples {tr.t_s.size}")
    print(f"first footstep of this process: {first_s:.2f} s (numba kernels "
          f"{'loaded from the disk cache' if cached else 'compiled'})")
    result(fit_c=f"{fit_c:.4f}", holdout_cv_sim=f"{cv_sim:.4f}", holdout_cv_real=f"{cv_real:.4f}",
           tamped_sd=f"{spreads['tamped']:.3f}", raked_sd=f"{spreads['raked']:.3f}",
           sifted_sd=f"{spreads['sifted']:.3f}")


if __name__ == "__main__":
    main()
