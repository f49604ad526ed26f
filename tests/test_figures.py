"""Figures: what they draw is the data they should draw (legends name only what is drawn,
the paper-figure script's curves are the physics they claim to show)."""

import json

import numpy as np
import pytest


def _lines_by_label(fig):
    return {ln.get_label(): ln for ax in fig.axes for ln in ax.get_lines()
            if not ln.get_label().startswith("_")}


def _visible(line) -> bool:
    """A plotted line shows something: two or more points, or a marker."""
    return len(line.get_xdata()) >= 2 or line.get_marker() not in (None, "None", "", " ")


def test_short_run_learning_curve_draws_every_legend_entry(tmp_path):
    # A smoke run: 34 training episodes, 3 validation points, the two baselines.
    from lsrc_env.training.plots import plot_learning_curve

    rng = np.random.default_rng(0)
    rows = "\n".join(f"{r:.4f},60,{i:.1f}" for i, r in enumerate(rng.normal(3, 1, 34)))
    (tmp_path / "monitor_0.monitor.csv").write_text('#{"t_start": 0}\nr,l,t\n' + rows + "\n")
    (tmp_path / "eval.csv").write_text("timesteps,wall_s,mean_return,std_return,mean_walked_m\n"
                                       "0,1,0.4,0.1,0\n1024,2,3,0.1,4\n2048,3,9,0.8,10\n")
    (tmp_path / "eval_baselines.json").write_text(json.dumps(
        {"boustrophedon": {"mean_return": 4.1}, "random": {"mean_return": -0.2}}))
    fig = plot_learning_curve(tmp_path, tmp_path / "curve.png")
    assert (tmp_path / "curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    lines = _lines_by_label(fig)
    assert set(legend) == set(lines)
    assert all(_visible(lines[name]) for name in legend), legend
    # The rolling mean of the 34 episodes is a curve (window a quarter of them), and it is
    # the mean it says it is.
    (train,) = [n for n in legend if n.startswith("training episodes")]
    k = int(train.split("mean of ")[1])
    assert k == 34 // 4
    returns = np.loadtxt(tmp_path / "monitor_0.monitor.csv", delimiter=",", skiprows=2)[:, 0]
    np.testing.assert_allclose(lines[train].get_ydata()[0], returns[:k].mean())
    assert len(lines[train].get_xdata()) == 34 - k + 1


def test_cooperative_run_says_its_training_returns_include_the_rovers(tmp_path):
    from lsrc_env.training.plots import plot_learning_curve

    (tmp_path / "monitor_0.monitor.csv").write_text('#{"t_start": 0}\nr,l,t\n1.5,60,1.0\n')
    coverage = plot_learning_curve(tmp_path, tmp_path / "a.png").axes[0].get_title()
    (tmp_path / "config.yaml").write_text("env:\n  mode: cooperative\n")
    cooperative = plot_learning_curve(tmp_path, tmp_path / "b.png").axes[0].get_title()
    assert "rover reward" in cooperative and "rover" not in coverage


def test_one_episode_learning_curve_marks_its_point(tmp_path):
    from lsrc_env.training.plots import plot_learning_curve

    (tmp_path / "monitor_0.monitor.csv").write_text('#{"t_start": 0}\nr,l,t\n1.5,60,1.0\n')
    fig = plot_learning_curve(tmp_path, tmp_path / "curve.png")
    (line,) = [ln for ln in _lines_by_label(fig).values()]
    assert _visible(line) and line.get_ydata()[0] == pytest.approx(1.5)


# ------------------------------------------------------------------ benchmarks/paper_figures.py
@pytest.fixture(scope="module")
def paper():
    import importlib
    import sys
    from pathlib import Path

    bench = str(Path(__file__).resolve().parents[1] / "benchmarks")
    sys.path.insert(0, bench)
    try:
        return importlib.import_module("paper_figures")
    finally:
        sys.path.remove(bench)


def test_fig7_fit_line_runs_through_the_loading_segment_of_a_real_trace(paper):
    d = paper.trace_fit()
    est, w = d["estimate"], d["window"]
    idx = np.flatnonzero(w)
    assert idx[0] == est.i_start and idx[-1] == est.i_end
    assert np.all(np.diff(idx) == 1)  # one contiguous segment
    z, f = d["depth_m"][w], d["force_n"][w]
    # The loading segment: the toe goes down and the force climbs to near its peak.
    assert z[-1] - z[0] > 0.5 * (d["depth_m"].max() - d["depth_m"].min())
    assert f[-200:].mean() > 0.6 * d["force_n"].max()
    # The drawn line is the estimator's fit, and it runs through the segment: residuals
    # centred on it, its slope that of a least-squares line through the same points.
    np.testing.assert_allclose(d["fit_force_n"], est.k_n_per_m * (d["fit_depth_m"] - est.depth0_m))
    np.testing.assert_allclose(d["fit_depth_m"], [z.min(), z.max()])
    res = f - est.k_n_per_m * (z - est.depth0_m)
    assert abs(np.median(res)) < 0.1 * np.ptp(f)
    free_slope = np.polyfit(z, f, 1)[0]
    assert est.k_n_per_m == pytest.approx(free_slope, rel=0.25)
    # Dense packing: the data README's 140-159 N/m with the lab's fixed window.
    assert 100 < est.k_n_per_m < 200 and est.r2 > 0.7


def test_fig7_kriging_line_is_the_gp_posterior_of_its_footsteps(paper):
    d = paper.kriging_line()
    ls, c, n = paper.KERNEL
    y, yq = d["meas_y_m"], d["y_m"]
    # An independent solve of the same 1-D kriging (running prior mean: the data mean).
    def k(a, b):
        return c * np.exp(-0.5 * (a[:, None] - b[None, :]) ** 2 / ls**2)

    prior = d["meas_ncm3"].mean()
    kinv = np.linalg.inv(k(y, y) + n * np.eye(len(y)))
    kq = k(yq, y)
    mean = prior + kq @ kinv @ (d["meas_ncm3"] - prior)
    std = np.sqrt(np.maximum(c - np.einsum("ij,jk,ik->i", kq, kinv, kq), 0))
    np.testing.assert_allclose(d["mean_ncm3"], mean, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(d["std_ncm3"], std, rtol=1e-6, atol=1e-6)
    # The unwalked gap is where the band widens; no footstep falls in it.
    lo, hi = d["gap_m"]
    gap = (yq > lo) & (yq < hi)
    assert not np.any((y > lo) & (y < hi))
    assert d["std_ncm3"][gap].max() > 3 * np.median(d["std_ncm3"][~gap])
    # Footsteps lie in the ±2σ band of the measurement (latent and noise).
    at_mean = np.interp(y, yq, d["mean_ncm3"])
    at_std = np.hypot(np.interp(y, yq, d["std_ncm3"]), np.sqrt(n))
    assert np.mean(np.abs(d["meas_ncm3"] - at_mean) <= 2 * at_std) >= 0.9


def test_fig8c_rhex_speed_rises_with_strength_and_falls_with_mass(paper):
    d = paper.rhex_speed()
    for curves in (d["lab"], d["model"], d["truth"]):
        for v in curves.values():
            assert np.all(np.diff(v) >= -1e-9)  # stronger ground is never slower
            assert v[0] == 0.0 and v[-1] > 0  # stranded on the softest, moving on the firmest
    masses = sorted(d["lab"])
    for light, heavy in zip(masses, masses[1:]):
        assert np.all(d["lab"][heavy] <= d["lab"][light] + 1e-12)
    for curves in (d["model"], d["truth"]):
        assert np.all(curves[80.0] <= curves[40.0] + 1e-9)
        # Both near the full-stride speed on firm ground.
        assert curves[40.0][-1] == pytest.approx(0.35, rel=0.06)


def test_fig8f_wheel_slip_non_increasing_and_torque_up_with_payload(paper):
    d = paper.wheel_slip_torque()
    for source, tol in (("model", 1e-12), ("truth", 1e-3)):
        for p, c in d[source].items():
            assert np.all(np.diff(c["slip"]) <= tol), (source, p)
            assert np.all((c["slip"] >= 1.0) == c["immobilised"])
            assert c["immobilised"][0] and not c["immobilised"][-1]
    for c in d["model"].values():
        mobile = ~c["immobilised"]
        assert np.all(np.diff(c["torque_nm"][mobile]) <= 1e-9)  # firmer: less torque
    # A heavier rover needs more torque wherever both move.
    loads = sorted(d["model"])
    for source in ("model", "truth"):
        for light, heavy in zip(loads, loads[1:]):
            a, b = d[source][light], d[source][heavy]
            both = ~a["immobilised"] & ~b["immobilised"]
            assert both.any() and np.all(b["torque_nm"][both] > a["torque_nm"][both])


def test_paper_figures_script_writes_its_four_figures(paper, tmp_path):
    paper.main(["--out", str(tmp_path)])
    for name in ("fig7_trace.png", "fig7_kriging.png", "fig8_rhex_speed.png", "fig8_wheel.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
