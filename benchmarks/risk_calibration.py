"""Print the traversal-risk models' numbers: the lab calibration and the models against the truth.

- ``rhex_lab``: the one calibration of a risk model, to the paper's lab numbers (Lab
  Validation): the (h, Δt) family that stops the robot at α* = 0.05 N/cm³, the preset's
  speed on compact sand, and the critical strength against robot mass (the held-out trend);
- ``rhex`` (the lab's h/R and Δt carried over, nothing fitted) and ``wheeled`` (ζ = α_z,
  nothing fitted) against the terramechanics truth: α* and the immobilised share of the 24
  Ames cells against payload (the model on the true cells and on the crawling scout's
  noise-free reading of them; the truth on the true cells), the Chrono-twin rows (paper
  Fig. 4C-D), the share of cells under 10 % slip at 40 kg, speed, slip and torque against
  strength;
- RFT: the steady state at a few slips, the no-solution W̃, and the public sinkage
  cross-check (qishuny/3D-RFT-wheel: R = 0.13 m, width 1.23 R, ζ = 3.05 N/cm³, 80 N, slip 0).

BLAS/OpenMP pinned to one thread (``_harness.pin_threads``). Run:
``OMP_NUM_THREADS=1 .venv/bin/python benchmarks/risk_calibration.py`` (~20 s); the last line
is ``RESULT wheeled60_share=... rhex60_share=... wheeled60_alpha_star=...
rhex60_alpha_star=... rhex_lab_alpha_star=... w_tilde_max=...`` (the shares of the model on
the scout's reading of the 24 cells, the paper's "mapped region").
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.constants import g as G_MPS2
from scipy.optimize import brentq

from _harness import pin_threads, result
from lsrc_env.risk import payload_sweep, wheel_steady_state_direct
from lsrc_env.risk.rft import max_w_tilde, wheel_forces
from lsrc_env.risk.rhex import critical_alpha_ncm3, rhex_performance
from lsrc_env.robots import get_robot, get_rover, make_vehicle
from lsrc_env.robots.rhex import RISK_PARAMS as rhex
from lsrc_env.robots.rhex_lab import RISK_PARAMS as rhex_lab
from lsrc_env.scenarios.ames_lhs1 import AMES_LHS1_TABLE_NCM3
from lsrc_env.sensing.footstep import apparent_alpha_ncm3
from lsrc_env.terrain.procedural import preparation_of

AMES = np.asarray(AMES_LHS1_TABLE_NCM3, dtype=float)


def read(alpha_ncm3):
    """What the crawling scout reads of true strengths (noise-free) [N/cm³]."""
    return apparent_alpha_ncm3(alpha_ncm3, gait="crawl_n_sense")


#: The mapped Ames region: the scout's readings of the 24 cells.
AMES_MAPPED = read(AMES)
PAYLOADS_KG = (0.0, 20.0, 40.0, 60.0, 80.0, 100.0)
# Strengths of the model-vs-truth curves [N/cm³] (the brief's range 0.2-20).
CURVE_NCM3 = np.array([0.2, 0.3, 0.5, 0.7, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 6.0, 10.0, 20.0])
PAPER_SHARE_60KG = {"wheeled": 0.63, "rhex": 0.28}
CURVE_READ = read(CURVE_NCM3)  # the curves' strengths as the scout reads them


def lab() -> None:
    print("rhex_lab (0.4 kg, R = 4 cm, W = 1.1 cm, 1 Hz, tripod; h = "
          f"{100 * rhex_lab.hip_height_m:g} cm, dt = {rhex_lab.response_time_s:g} s)")
    v_max = rhex_lab.max_speed_mps
    v01 = float(rhex_performance(0.1, rhex_lab).speed_mps)
    print(f"  v_max = {v_max:.4f} m/s; v(alpha = 0.1) = {v01:.4f} m/s (paper: ~0.16 m/s)")
    print(f"  no forward progress below alpha* = "
          f"{critical_alpha_ncm3(rhex_lab, max_slip=np.inf):.4f} N/cm^3 (paper: 0.05); "
          f"slip 0.95 at {critical_alpha_ncm3(rhex_lab):.4f}")
    print("  mass kg   alpha* (no progress) N/cm^3")
    for m in (0.3, 0.4, 0.5, 0.6, 0.7):
        p = dataclasses.replace(rhex_lab, mass_kg=m)
        print(f"  {m:7.1f}   {critical_alpha_ncm3(p, max_slip=np.inf):.4f}")


def lab_family() -> None:
    """The (h, Δt) family that puts the lab robot's no-progress strength at the paper's
    0.05 N/cm³: m (g + Rω/Δt) = α* n R W (2R − h)."""
    print("  the lab calibration's family (no progress at 0.05 N/cm^3): h cm, dt s, "
          "v(0.1) m/s")
    r_cm, area_cm2 = 100 * rhex_lab.leg_radius_m, rhex_lab.stance_area_cm2
    for h_cm in (0.0, 0.5, 1.0, 1.5, 2.0):
        dynamic = 0.05 * area_cm2 * (2 * r_cm - h_cm) / rhex_lab.mass_kg - G_MPS2
        if dynamic <= 0:
            print(f"    {h_cm:4.1f}   none")
            continue
        dt = rhex_lab.omega_rad_s * rhex_lab.leg_radius_m / dynamic
        p = dataclasses.replace(rhex_lab, hip_height_m=h_cm / 100, response_time_s=dt)
        print(f"    {h_cm:4.1f}   {dt:6.3f}   {float(rhex_performance(0.1, p).speed_mps):.4f}")
    print(f"  preset: h = {100 * rhex_lab.hip_height_m:g} cm, dt = {rhex_lab.response_time_s:g}"
          " s; the full-scale rhex carries h/R and dt over")


def payload_table(name: str, truths: dict) -> None:
    print(f"  {name}: payload_kg  alpha*_model  alpha*_truth  model/truth  share_model(read)  "
          "share_model(true)  share_truth" + ("  set_by" if name == "wheeled" else ""))
    _, shares = payload_sweep(AMES_MAPPED, get_robot(name).risk_model, PAYLOADS_KG)
    _, true_shares = payload_sweep(AMES, get_robot(name).risk_model, PAYLOADS_KG)
    for payload, share, true_share in zip(PAYLOADS_KG, shares, true_shares):
        rover, truth = get_rover(name, payload), truths[payload]
        crit_t = truth.critical_alpha_ncm3()
        line = (f"  {payload:19.0f}  {rover.critical_alpha_ncm3:12.3f}  {crit_t:12.3f}  "
                f"{rover.critical_alpha_ncm3 / crit_t:11.2f}  {share:17.3f}  "
                f"{true_share:17.3f}  {truth.steady_state(AMES).immobilised.mean():11.3f}")
        if name == "wheeled":
            line += "  torque" if rover.params.torque_limited(payload) else "  sinkage"
        print(line)
    print(f"  at 60 kg: model {shares[3]:.1%} of the 24 mapped cells (paper "
          f"{PAPER_SHARE_60KG[name]:.0%}, +-8 points: "
          f"{'within' if abs(shares[3] - PAPER_SHARE_60KG[name]) <= 0.08 else 'outside'})")


def rhex_ames(truths: dict) -> None:
    payload_table("rhex", truths)
    rover40 = get_rover("rhex", 40.0)
    # The model on the scout's reading of each cell, as everywhere in this script.
    print(f"  40 kg: slip < 10 % on {np.mean(np.asarray(rover40.slip(AMES_MAPPED)) < 0.1):.0%} "
          "of the cells (paper: most of the testbed)")
    print("  Chrono-twin rows (paper Fig. 4C-D): first cell where the model (on the scout's "
          "reading) is immobilised")
    for y in (1, 0):
        row = AMES[y]
        label = " -> ".join(f"{v:.2f} {preparation_of(v).name}" for v in row)
        for payload in (40.0, 80.0):
            stuck = np.asarray(get_rover("rhex", payload).speed_mps(AMES_MAPPED[y])) == 0
            at = f"x {int(np.argmax(stuck))}-{int(np.argmax(stuck)) + 1} m, " \
                 f"{preparation_of(row[np.argmax(stuck)]).name}" if stuck.any() else "none"
            print(f"    y {y}-{y + 1} m ({label}), {payload:.0f} kg: {at}")
    print(f"  40 kg truth: slip < 10 % on "
          f"{np.mean(truths[40.0].steady_state(AMES).slip < 0.1):.0%} of the true cells")
    print("  speed / nominal speed against the true strength (the model on the scout's reading "
          "of it; 1 - slip for the truth)")
    print("    payload  alpha:  " + " ".join(f"{a:5.2f}" for a in CURVE_NCM3))
    for payload in (40.0, 60.0, 80.0):
        v_model = np.asarray(get_rover("rhex", payload).speed_mps(CURVE_READ)) / \
            rhex.max_speed_mps
        v_truth = 1.0 - truths[payload].steady_state(CURVE_NCM3).slip
        print(f"    {payload:5.0f} kg model  " + " ".join(f"{v:5.3f}" for v in v_model))
        print("             truth  " + " ".join(f"{v:5.3f}" for v in v_truth))


def rft() -> None:
    print("\nRFT wheel steady state (direct solve)")
    print("  slip    W~       theta0 rad  sinkage/R  torque/(m g R)")
    for s in (0.05, 0.3, 0.63):
        w = brentq(lambda w, s=s: float(wheel_steady_state_direct(w).slip) - s, 1e-5,
                   max_w_tilde() * 0.999)
        st = wheel_steady_state_direct(w)
        print(f"  {s:4.2f}  {w:.4f}    {float(st.theta0_rad):.4f}      "
              f"{float(st.sinkage_over_r):.4f}     {float(st.torque_over_mgr):.4f}")
    limit = wheel_steady_state_direct(max_w_tilde() * (1 - 1e-9))
    print(f"  no self-propelled steady state above W~ = {max_w_tilde():.4f} (slip "
          f"{float(limit.slip):.3f}, torque/(m g R) {float(limit.torque_over_mgr):.3f}: "
          "immobilised)")
    # Public cross-check: a free-rolling wheel (slip 0) under 80 N.
    r_cm, width_cm, zeta = 13.0, 1.23 * 13.0, 3.05
    w_tilde = 80.0 / (zeta * r_cm**2 * width_cm)
    theta0 = brentq(lambda t: float(wheel_forces(t, 0.0).fz) - w_tilde, 1e-4, 1.5)
    sink_cm = r_cm * (1.0 - np.cos(theta0))
    print(f"  cross-check (R 13 cm, width 1.23 R, zeta 3.05, 80 N, slip 0): sinkage "
          f"{sink_cm:.3f} cm (public code: 0.615 cm, {100 * (sink_cm / 0.615 - 1):+.1f} %)")


def wheeled(truths: dict) -> None:
    """Print the wheeled rover against the truth."""
    rover = get_rover("wheeled", 60.0)
    p = rover.params
    print(f"\nwheeled ({p.n_wheels} wheels, R {100 * p.wheel_radius_m:g} cm, width "
          f"{100 * p.wheel_width_m:g} cm, {p.chassis_mass_kg:g} kg chassis, "
          f"{p.torque_limit_nm:g} N m per wheel; zeta = {p.zeta_per_alpha:g} alpha_z) against "
          "the truth")
    ratio = p.torque_limit_nm / (p.wheel_load_n(0.0) * p.wheel_radius_m)
    limit = wheel_steady_state_direct(max_w_tilde() * (1 - 1e-9))
    onset_kg = p.chassis_mass_kg * (ratio / float(limit.torque_over_mgr) - 1.0)
    print(f"  the {p.torque_limit_nm:g} N m limit binds above {onset_kg:.1f} kg payload (the "
          "largest steady torque, at the sinkage limit, then exceeds it)")
    payload_table("wheeled", truths)
    print("  slip and torque per wheel against the true strength (the model on the scout's "
          "reading of it; 1 = immobilised)")
    print("    payload  alpha:       " + " ".join(f"{a:5.2f}" for a in CURVE_NCM3))
    for payload in (0.0, 60.0, 100.0):
        perf = get_rover("wheeled", payload).performance(CURVE_READ)
        truth = truths[payload].steady_state(CURVE_NCM3)
        print(f"    {payload:5.0f} kg slip   model " + " ".join(f"{s:5.3f}" for s in perf.slip))
        print("                  truth " + " ".join(f"{s:5.3f}" for s in truth.slip))
        print("          torque  model " + " ".join(f"{t:5.1f}" for t in perf.torque_nm))
        print("                  truth " + " ".join(f"{t:5.1f}" for t in truth.torque_nm))
        both = (np.asarray(perf.slip) < 1) & (truth.slip < 1)
        if both.any():
            gap = np.abs(np.asarray(perf.slip) - truth.slip)[both]
            print(f"          where both move: mean |slip diff| {gap.mean():.3f}, max "
                  f"{gap.max():.3f}")


def main() -> None:
    pin_threads(1)
    truths = {name: {p: make_vehicle(name, p) for p in PAYLOADS_KG}
              for name in ("wheeled", "rhex")}
    lab()
    lab_family()
    print(f"\nrhex (27.4 kg, R = {100 * rhex.leg_radius_m:g} cm, W = "
          f"{100 * rhex.leg_width_m:.2f} cm, {rhex.gait_frequency_hz:g} Hz; h = "
          f"{100 * rhex.hip_height_m:.2f} cm, dt = {rhex.response_time_s:g} s) against the truth")
    rhex_ames(truths["rhex"])
    rft()
    wheeled(truths["wheeled"])
    shares = {name: float(payload_sweep(AMES_MAPPED, get_robot(name).risk_model, [60.0])[1][0])
              for name in ("wheeled", "rhex")}
    result(wheeled60_share=f"{shares['wheeled']:.3f}", rhex60_share=f"{shares['rhex']:.3f}",
           wheeled60_alpha_star=f"{get_rover('wheeled', 60.0).critical_alpha_ncm3:.3f}",
           rhex60_alpha_star=f"{get_rover('rhex', 60.0).critical_alpha_ncm3:.3f}",
           rhex_lab_alpha_star=f"{critical_alpha_ncm3(rhex_lab, max_slip=np.inf):.4f}",
           w_tilde_max=f"{max_w_tilde():.4f}")


if __name__ == "__main__":
    main()
