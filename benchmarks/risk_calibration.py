"""Print the traversal-risk calibration numbers quoted in the README (docs/notes/risk.md).

- ``rhex_lab``: speed on compact sand, the strength of no forward progress, slip 0.95, and
  the critical strength against robot mass (paper, Lab Validation);
- ``rhex``: the Ames testbed cells (SPEC §8) classified at 40 and 80 kg payload (SPEC §5.1),
  and the stuck area against payload;
- RFT: the steady state at a few slips, the no-solution W̃, and the public sinkage
  cross-check (qishuny/3D-RFT-wheel: R = 0.13 m, width 1.23 R, ζ = 3.05 N/cm³, 80 N, slip 0);
- ``wheeled``: the slip on the softest Ames cell with 60 kg payload (paper: 63 %) and α*.

BLAS/OpenMP pinned to one thread (``_harness.pin_threads``). Run:
``.venv/bin/python benchmarks/risk_calibration.py``; the last line is ``RESULT
rhex_lab_alpha_star=<N/cm^3> w_tilde_max=<float> wheeled60_alpha_star=<N/cm^3>``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.optimize import brentq

from _harness import pin_threads, result
from lsrc_env.risk import get_rover, payload_sweep, wheel_steady_state_direct
from lsrc_env.risk.rft import max_w_tilde, wheel_forces
from lsrc_env.risk.rhex import critical_alpha_ncm3, rhex, rhex_lab, rhex_performance
from lsrc_env.terrain.scenarios import AMES_LHS1_TABLE_NCM3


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


def full_scale() -> None:
    cells = AMES_LHS1_TABLE_NCM3.ravel()
    sifted, raked = cells < 1.0, (cells >= 1.0) & (cells < 4.0)
    tamped = cells >= 4.0
    print(f"\nrhex (27.4 kg, R = {100 * rhex.leg_radius_m:g} cm, W = "
          f"{100 * rhex.leg_width_m:g} cm) on the 24 Ames cells (SPEC §8)")
    print("  payload kg  alpha*  sifted stuck  raked crossed  raked stuck  tamped passable"
          "  slip<10 %")
    for payload in (40.0, 80.0):
        rover = get_rover("rhex", payload_kg=payload)
        crit = rover.critical_alpha_ncm3
        stuck = cells < crit
        slip = np.asarray(rover.slip(cells))
        print(f"  {payload:10.0f}  {crit:6.3f}  {stuck[sifted].sum():>5}/{sifted.sum()}"
              f"       {(~stuck[raked]).sum():>5}/{raked.sum()}       "
              f"{stuck[raked].sum():>3}/{raked.sum()}         {(~stuck[tamped]).sum():>3}/"
              f"{tamped.sum()}        {np.mean(slip < 0.1):5.0%}")
    payloads = np.array([0, 20, 40, 60, 80, 100], dtype=float)
    _, frac = payload_sweep(AMES_LHS1_TABLE_NCM3, "rhex", payloads)
    print("  stuck cells vs payload: " + ", ".join(
        f"{p:.0f} kg {f:.0%}" for p, f in zip(payloads, frac)))


def rft() -> None:
    print("\nRFT wheel steady state (direct solve)")
    print("  slip    W~       theta0 rad  sinkage/R  torque/(m g R)")
    for s in (0.05, 0.3, 0.63):
        w = brentq(lambda w, s=s: float(wheel_steady_state_direct(w).slip) - s, 1e-5,
                   max_w_tilde() * 0.999)
        st = wheel_steady_state_direct(w)
        print(f"  {s:4.2f}  {w:.4f}    {float(st.theta0_rad):.4f}      "
              f"{float(st.sinkage_over_r):.4f}     {float(st.torque_over_mgr):.4f}")
    print(f"  no self-propelled steady state above W~ = {max_w_tilde():.4f} (immobilised)")
    # Public cross-check: a free-rolling wheel (slip 0) under 80 N.
    r_cm, width_cm, zeta = 13.0, 1.23 * 13.0, 3.05
    w_tilde = 80.0 / (zeta * r_cm**2 * width_cm)
    theta0 = brentq(lambda t: float(wheel_forces(t, 0.0).fz) - w_tilde, 1e-4, 1.5)
    sink_cm = r_cm * (1.0 - np.cos(theta0))
    print(f"  cross-check (R 13 cm, width 1.23 R, zeta 3.05, 80 N, slip 0): sinkage "
          f"{sink_cm:.3f} cm (public code: 0.615 cm, {100 * (sink_cm / 0.615 - 1):+.1f} %)")


def wheeled() -> None:
    soft = float(AMES_LHS1_TABLE_NCM3.min())
    print("\nwheeled (4 wheels, R 16.5 cm, width 11.6 cm, 50 kg chassis)")
    for payload in (0.0, 60.0):
        rover = get_rover("wheeled", payload_kg=payload)
        print(f"  payload {payload:4.0f} kg: alpha* = {rover.critical_alpha_ncm3:.3f} N/cm^3, "
              f"slip on the softest Ames cell ({soft} N/cm^3) = {float(rover.slip(soft)):.4f}"
              + ("  (paper: 63 %)" if payload else ""))


def main() -> None:
    pin_threads(1)
    lab()
    full_scale()
    rft()
    wheeled()
    crit = get_rover("wheeled", payload_kg=60.0).critical_alpha_ncm3
    result(rhex_lab_alpha_star=f"{critical_alpha_ncm3(rhex_lab, max_slip=np.inf):.4f}",
           w_tilde_max=f"{max_w_tilde():.4f}", wheeled60_alpha_star=f"{crit:.4f}")


if __name__ == "__main__":
    main()
