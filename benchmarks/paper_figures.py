"""The paper's method figures, drawn from this package: Fig. 7 D and F, Fig. 8 C and F.

- ``fig7_trace.png`` (Fig. 7 C-D): a real Traveler force–depth trace (dense packing,
  ``tests/data/traveler_penetration/GB_V0625_1_*.csv``), force against time and against
  depth, with the loading window the estimator finds by itself and its fit
  f = A·α·(z − z₀) (``lsrc_env.sensing.estimate_penetration``).
- ``fig7_kriging.png`` (Fig. 7 E-F): 1-D kriging along a line of the Ames LHS-1 testbed
  (x = 0.5 m, the first column of its 1 m cells, 4.17 → 1.03 N/cm³): the crawling scout's
  footsteps every 0.25 m (simulated presses with sensor noise, a 1 m gap left unwalked),
  the GP posterior mean ± 2σ (the paper's kernel: l = 0.5 m, C = 5, n = 0.2), against the
  true strength and what the scout's toe reads of it without noise.
- ``fig8_rhex_speed.png`` (Fig. 8 C): RHex speed against strength. Left, the lab robot's
  rotary-walking risk model for 0.3–0.7 kg (the paper's five curves). Right, the full-scale
  RHex at 40 and 80 kg: the risk model and the terramechanics truth
  (``lsrc_env.terramechanics``), both on the true strength; the truth's speed is
  (1 − slip) × nominal speed.
- ``fig8_wheel.png`` (Fig. 8 F): the wheeled rover's slip and axle torque per wheel against
  strength, risk model (granular RFT) and truth (Bekker's wheel), 0, 20 and 60 kg.

Each figure's data come from a function of this module (``trace_fit``, ``kriging_line``,
``rhex_speed``, ``wheel_slip_torque``) that tests/test_figures.py checks.

Run: ``OMP_NUM_THREADS=1 .venv/bin/python benchmarks/paper_figures.py [--out docs/img]``
(~5 s). Last line: ``RESULT trace_alpha_ncm3=... trace_r2=... kriging_coverage=...
rhex80_alpha_star_model=... wheeled60_alpha_star_truth=...``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from _harness import parse_args, pin_threads, result
from lsrc_env.fileio import atomic_write
from lsrc_env.mapping.gp import IncrementalGP
from lsrc_env.robots import get_rover, make_vehicle
from lsrc_env.scenarios import make_scenario
from lsrc_env.sensing import TRAVELER_TOE, estimate_penetration, read_traveler_trace
from lsrc_env.sensing.footstep import apparent_alpha_ncm3, measure_footstep

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "docs" / "img"
#: The real trace of Fig. 7 D: Traveler on dense (stiff) glass beads.
TRACE = ROOT / "tests" / "data" / "traveler_penetration" / "GB_V0625_1_Mon_Feb_19_19_58_21_2024.csv"
#: Strengths of the Fig. 8 curves [N/cm³]: full-scale rovers, the lab robot.
ALPHA_NCM3 = np.geomspace(0.03, 20.0, 120)
LAB_ALPHA_NCM3 = np.geomspace(0.02, 1.0, 120)
#: The paper's GP kernel (SPEC, Table S2): l [m], C [(N/cm³)²], n [(N/cm³)²].
KERNEL = (0.5, 5.0, 0.2)


def _save(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)
    return atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=110,
                                                     bbox_inches="tight", pad_inches=0.05))


# ---------------------------------------------------------------------------- Fig. 7 D
def trace_fit(path: Path = TRACE) -> dict:
    """A real trace and the estimator's fit.

    Returns:
        ``t_s``, ``depth_m``, ``force_n`` (T,) the trace; ``window`` (T,) bool, the samples
        the fit used; ``fit_depth_m`` (2,) and ``fit_force_n`` (2,) the fit line's ends over
        the window; ``estimate`` the :class:`~lsrc_env.sensing.PenetrationEstimate`.
    """
    trace = read_traveler_trace(path)
    est = estimate_penetration(trace.depth_m, trace.force_n, TRAVELER_TOE.area_cm2)
    window = np.zeros(trace.t_s.shape, dtype=bool)
    window[est.i_start: est.i_end + 1] = True
    z = trace.depth_m[window]
    ends = np.array([z.min(), z.max()])
    return {"t_s": trace.t_s, "depth_m": trace.depth_m, "force_n": trace.force_n,
            "window": window, "fit_depth_m": ends,
            "fit_force_n": est.k_n_per_m * (ends - est.depth0_m), "estimate": est,
            "name": path.name}


def save_trace_figure(data: dict, path: Path) -> Path:
    est = data["estimate"]
    w = data["window"]
    fig = Figure(figsize=(9.5, 3.6), layout="constrained")
    ax_t, ax_z = fig.subplots(1, 2)
    ax_t.plot(data["t_s"], data["force_n"], color="0.5", lw=0.8, label="toe force")
    ax_t.plot(data["t_s"][w], data["force_n"][w], color="C0", lw=1.2,
              label="loading window (found by the estimator)")
    ax_t.set_xlabel("time (s)")
    ax_t.set_ylabel("vertical force F (N)")
    ax_t.set_title("C: force over one press", fontsize=9)
    ax_t.legend(fontsize=7)
    ax_z.plot(100 * data["depth_m"], data["force_n"], color="0.7", lw=0.8,
              label="whole trace (press, hold, retract)")
    ax_z.plot(100 * data["depth_m"][w], data["force_n"][w], ".", ms=2, color="C0",
              label="loading window")
    ax_z.plot(100 * data["fit_depth_m"], data["fit_force_n"], "-", color="C3", lw=2,
              label=f"fit F = A α (z − z₀): k = {est.k_n_per_m:.0f} N/m,\n"
                    f"α = {est.alpha_ncm3:.3g} N/cm³ (A = {TRAVELER_TOE.area_cm2:g} cm²), "
                    f"R² = {est.r2:.2f}")
    ax_z.set_xlabel("depth z (cm)")
    ax_z.set_ylabel("vertical force F (N)")
    ax_z.set_title("D: penetration resistance from the force–depth slope", fontsize=9)
    ax_z.legend(fontsize=7, loc="upper left")
    fig.suptitle(f"A real Traveler trace, dense glass beads ({data['name']})", fontsize=9)
    return _save(fig, path)


# ---------------------------------------------------------------------------- Fig. 7 F
def kriging_line(seed: int = 0, x_m: float = 0.5, spacing_m: float = 0.25,
                 gap_m: tuple[float, float] = (2.5, 3.5)) -> dict:
    """1-D kriging of the crawling scout's footsteps along ``x = x_m`` on Ames LHS-1.

    Returns:
        ``y_m`` (m,) the line; ``true_ncm3`` (m,) the true strength; ``read_ncm3`` (m,) the
        scout's noise-free reading of it; ``meas_y_m``, ``meas_ncm3`` (k,) the footsteps;
        ``mean_ncm3``, ``std_ncm3`` (m,) the GP posterior (latent std).
    """
    field = make_scenario("ames_lhs1", seed)
    rng = np.random.default_rng(seed)
    top = float(field.extent[3])
    y = np.linspace(0.0, top, 241)
    line = np.column_stack([np.full_like(y, x_m), y])
    steps = np.arange(spacing_m / 2, top, spacing_m)
    steps = steps[(steps < gap_m[0]) | (steps > gap_m[1])]
    meas = np.array([measure_footstep(field, np.array([x_m, s]), rng).alpha_ncm3
                     for s in steps])
    gp = IncrementalGP(line, *KERNEL, prior_mean="running")
    gp.add_batch(np.column_stack([np.full_like(steps, x_m), steps]), meas)
    true = np.array([float(field.alpha_at(p)) for p in line])
    return {"y_m": y, "true_ncm3": true, "read_ncm3": apparent_alpha_ncm3(true),
            "meas_y_m": steps, "meas_ncm3": meas, "mean_ncm3": gp.mean.copy(),
            "std_ncm3": gp.std.copy(), "gap_m": gap_m, "x_m": x_m}


def save_kriging_figure(data: dict, path: Path) -> Path:
    y, m, s = data["y_m"], data["mean_ncm3"], data["std_ncm3"]
    fig = Figure(figsize=(8.0, 3.6), layout="constrained")
    ax = fig.subplots()
    ax.fill_between(y, m - 2 * s, m + 2 * s, color="C0", alpha=0.2, lw=0,
                    label="GP mean ± 2σ (latent)")
    ax.plot(y, m, color="C0", lw=1.5, label="GP mean")
    ax.plot(y, data["true_ncm3"], color="k", lw=1, label="true α (1 m cells, textured)")
    ax.plot(y, data["read_ncm3"], "--", color="0.4", lw=1,
            label="what the scout's toe reads of it (noise-free)")
    ax.plot(data["meas_y_m"], data["meas_ncm3"], "o", ms=3.5, mfc="white", mec="C3",
            label="footsteps (simulated presses, noisy)")
    ax.axvspan(*data["gap_m"], color="0.9", zorder=0, label="not walked")
    ax.set_xlabel(f"y along the line x = {data['x_m']:g} m (m)")
    ax.set_ylabel("α (N/cm³)")
    ax.set_title("F: 1-D kriging along a path, Ames LHS-1 (l = 0.5 m, C = 5, n = 0.2)",
                 fontsize=9)
    fig.legend(fontsize=7, ncols=3, loc="outside lower center")
    return _save(fig, path)


# ---------------------------------------------------------------------------- Fig. 8 C
def rhex_speed(alpha_ncm3: np.ndarray = ALPHA_NCM3, lab_alpha_ncm3: np.ndarray = LAB_ALPHA_NCM3,
               lab_masses_kg: tuple[float, ...] = (0.3, 0.4, 0.5, 0.6, 0.7),
               payloads_kg: tuple[float, ...] = (40.0, 80.0)) -> dict:
    """RHex speed [m/s] against strength.

    Returns:
        ``alpha_ncm3`` (m,), ``lab_alpha_ncm3`` (q,); ``lab`` {mass_kg: (q,) risk-model
        speed of the lab robot};
        ``model`` and ``truth`` {payload_kg: (m,) full-scale speed}, both on the true
        strength.
    """
    alpha = np.asarray(alpha_ncm3, dtype=float)
    lab_alpha = np.asarray(lab_alpha_ncm3, dtype=float)
    lab = {mass: np.asarray(get_rover("rhex_lab", 0.0, mass_kg=mass).speed_mps(lab_alpha))
           for mass in lab_masses_kg}
    model, truth = {}, {}
    for p in payloads_kg:
        model[p] = np.asarray(get_rover("rhex", p).speed_mps(alpha))
        vehicle = make_vehicle("rhex", p)
        truth[p] = (1.0 - vehicle.steady_state(alpha).slip) * vehicle.nominal_speed_mps
    return {"alpha_ncm3": alpha, "lab_alpha_ncm3": lab_alpha, "lab": lab, "model": model,
            "truth": truth}


def save_rhex_figure(data: dict, path: Path) -> Path:
    a = data["alpha_ncm3"]
    fig = Figure(figsize=(10.0, 3.8), layout="constrained")
    ax_lab, ax_full = fig.subplots(1, 2)
    for j, (mass, v) in enumerate(data["lab"].items()):
        ax_lab.plot(data["lab_alpha_ncm3"], 100 * v, color=f"C{j}", label=f"{mass:g} kg")
    ax_lab.set_xscale("log")
    ax_lab.set_xlabel("penetration resistance α (N/cm³)")
    ax_lab.set_ylabel("speed (cm/s)")
    ax_lab.set_title("C: lab RHex, rotary-walking risk model", fontsize=9)
    ax_lab.legend(fontsize=7, title="robot mass", title_fontsize=7)
    for j, p in enumerate(data["model"]):
        ax_full.plot(a, data["model"][p], color=f"C{j}", label=f"{p:g} kg, risk model")
        ax_full.plot(a, data["truth"][p], "--", color=f"C{j}",
                     label=f"{p:g} kg, terramechanics truth")
    ax_full.set_xscale("log")
    ax_full.set_xlabel("true α (N/cm³)")
    ax_full.set_ylabel("speed (m/s)")
    ax_full.set_title("full-scale RHex with payload", fontsize=9)
    ax_full.legend(fontsize=7)
    for ax in (ax_lab, ax_full):
        ax.grid(alpha=0.3)
    return _save(fig, path)


# ---------------------------------------------------------------------------- Fig. 8 F
def wheel_slip_torque(alpha_ncm3: np.ndarray = ALPHA_NCM3,
                      payloads_kg: tuple[float, ...] = (0.0, 20.0, 60.0)) -> dict:
    """The wheeled rover's slip and axle torque per wheel against strength.

    Returns:
        ``alpha_ncm3`` (m,); for each of ``model`` and ``truth``: {payload_kg: {"slip",
        "torque_nm", "immobilised"} (m,) arrays}; both on the true strength.
    """
    alpha = np.asarray(alpha_ncm3, dtype=float)
    model, truth = {}, {}
    for p in payloads_kg:
        perf = get_rover("wheeled", p).performance(alpha)
        slip = np.asarray(perf.slip, dtype=float)
        model[p] = {"slip": slip, "torque_nm": np.asarray(perf.torque_nm, dtype=float),
                    "immobilised": slip >= 1.0}
        st = make_vehicle("wheeled", p).steady_state(alpha)
        truth[p] = {"slip": np.asarray(st.slip, dtype=float),
                    "torque_nm": np.asarray(st.torque_nm, dtype=float),
                    "immobilised": np.asarray(st.immobilised, dtype=bool)}
    return {"alpha_ncm3": alpha, "model": model, "truth": truth}


def save_wheel_figure(data: dict, path: Path) -> Path:
    a = data["alpha_ncm3"]
    fig = Figure(figsize=(10.0, 3.8), layout="constrained")
    ax_s, ax_t = fig.subplots(1, 2)
    for j, p in enumerate(data["model"]):
        for source, ls in (("model", "-"), ("truth", "--")):
            d = data[source][p]
            name = "risk model (RFT)" if source == "model" else "truth (Bekker)"
            ax_s.plot(a, d["slip"], ls, color=f"C{j}", label=f"{p:g} kg, {name}")
            torque = np.where(d["immobilised"], np.nan, d["torque_nm"])
            ax_t.plot(a, torque, ls, color=f"C{j}", label=f"{p:g} kg, {name}")
    for ax in (ax_s, ax_t):
        ax.set_xscale("log")
        ax.set_xlabel("true α (N/cm³)")
        ax.grid(alpha=0.3)
    ax_s.set_ylabel("slip (1 = immobilised)")
    ax_s.set_ylim(0, 1.05)
    ax_s.set_title("F: wheel slip against strength", fontsize=9)
    ax_t.set_ylabel("axle torque per wheel (N m), while mobile")
    ax_t.set_title("axle torque against strength", fontsize=9)
    ax_s.legend(fontsize=6.5, ncols=1)
    return _save(fig, path)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=OUT, help="output folder (default docs/img)")
    args = parse_args(p, argv)
    pin_threads()
    args.out.mkdir(parents=True, exist_ok=True)
    trace = trace_fit()
    save_trace_figure(trace, args.out / "fig7_trace.png")
    est = trace["estimate"]
    print(f"Fig. 7 D: {trace['name']}: k = {est.k_n_per_m:.1f} N/m, α = {est.alpha_ncm3:.3f} "
          f"N/cm³, R² = {est.r2:.3f}, window {est.n_points} samples")
    krig = kriging_line()
    save_kriging_figure(krig, args.out / "fig7_kriging.png")
    at = np.interp(krig["meas_y_m"], krig["y_m"], krig["mean_ncm3"])
    sd = np.interp(krig["meas_y_m"], krig["y_m"], krig["std_ncm3"])
    coverage = float(np.mean(np.abs(krig["meas_ncm3"] - at) <= 2 * np.hypot(sd, KERNEL[2] ** 0.5)))
    print(f"Fig. 7 F: {len(krig['meas_ncm3'])} footsteps; max std in the gap "
          f"{krig['std_ncm3'][(krig['y_m'] > 2.5) & (krig['y_m'] < 3.5)].max():.2f}, on the "
          f"walked line {np.median(krig['std_ncm3']):.2f} N/cm³ (median); footsteps within "
          f"±2σ (noise included): {coverage:.0%}")
    rhex = rhex_speed()
    save_rhex_figure(rhex, args.out / "fig8_rhex_speed.png")
    a = rhex["alpha_ncm3"]
    stars = {p: float(a[v == 0].max()) if np.any(v == 0) else 0.0
             for p, v in rhex["model"].items()}
    print("Fig. 8 C: full-scale RHex, highest true α with the model immobilised: "
          + ", ".join(f"{p:g} kg {s:.2f} N/cm³" for p, s in stars.items()))
    wheel = wheel_slip_torque()
    save_wheel_figure(wheel, args.out / "fig8_wheel.png")
    w_stars = {p: float(a[d["immobilised"]].max()) if d["immobilised"].any() else 0.0
               for p, d in wheel["truth"].items()}
    print("Fig. 8 F: wheeled truth immobilised up to α = "
          + ", ".join(f"{p:g} kg {s:.2f}" for p, s in w_stars.items()) + " N/cm³")
    print(f"wrote {args.out}/fig7_trace.png, fig7_kriging.png, fig8_rhex_speed.png, "
          "fig8_wheel.png")
    result(trace_alpha_ncm3=est.alpha_ncm3, trace_r2=est.r2, kriging_coverage=coverage,
           rhex80_alpha_star_model=stars.get(80.0, 0.0),
           wheeled60_alpha_star_truth=w_stars.get(60.0, 0.0))


if __name__ == "__main__":
    main()
