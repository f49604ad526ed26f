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


def test_one_episode_learning_curve_marks_its_point(tmp_path):
    from lsrc_env.training.plots import plot_learning_curve

    (tmp_path / "monitor_0.monitor.csv").write_text('#{"t_start": 0}\nr,l,t\n1.5,60,1.0\n')
    fig = plot_learning_curve(tmp_path, tmp_path / "curve.png")
    (line,) = [ln for ln in _lines_by_label(fig).values()]
    assert _visible(line) and line.get_ydata()[0] == pytest.approx(1.5)
