"""Figures of training and evaluation (matplotlib, Agg; no global pyplot state)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from lsrc_env.config import read_json
from lsrc_env.fileio import atomic_write

__all__ = ["plot_comparison", "plot_learning_curve", "plot_outcome_curves", "plot_rllib_curves",
           "plot_seed_margins", "plot_team_comparison", "plot_team_deadlines", "read_monitor",
           "read_outcomes",
           "read_rllib_progress", "seed_margins"]

#: Overlay colours of the true obstacles in ``comparison.png``: found by the scout's map, missed.
DETECTED_RGBA = (1.0, 0.1, 0.1, 0.8)
MISSED_RGBA = (1.0, 1.0, 1.0, 0.6)


def _monitor_files(run_dir: Path):
    """``(start_step, path, rows)`` of every ``monitor_<start>.monitor.csv`` in ``run_dir``,
    in start order (a resumed run's file continues from its start step)."""
    files = sorted(Path(run_dir).glob("monitor_*.monitor.csv"),
                   key=lambda p: int(p.name.split("_")[1].split(".")[0]))
    for f in files:
        start = int(f.name.split("_")[1].split(".")[0])
        with f.open() as fh:
            next(fh)  # the JSON header line
            yield start, f, list(csv.DictReader(fh))


def read_monitor(run_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """Training episodes of every ``monitor_<start>.monitor.csv`` in ``run_dir``.

    Returns:
        ``(steps, returns)``: (E,) cumulative environment steps at each episode end (a
        resumed run's file continues from its start step) and (E,) episode returns.
    """
    steps, rets = [], []
    for start, _, rows in _monitor_files(run_dir):
        if rows:
            lengths = np.array([float(r["l"]) for r in rows])
            steps.append(start + np.cumsum(lengths))
            rets.append(np.array([float(r["r"]) for r in rows]))
    if not steps:
        return np.zeros(0), np.zeros(0)
    return np.concatenate(steps), np.concatenate(rets)


def read_outcomes(run_dir: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rover outcome of every training episode of a ``rover_agent: drive_after`` run
    (the monitor files' ``rover_success`` and ``rover_stuck`` columns).

    Returns:
        ``(steps, success, stuck)``: (E,) cumulative env steps at each episode end and (E,)
        0/1 outcomes; empty arrays when the run's monitor has no such columns.

    Raises:
        ValueError: a monitor file whose outcome columns are not numbers (names the file).
    """
    steps, success, stuck = [], [], []
    for start, f, rows in _monitor_files(run_dir):
        if not rows or "rover_success" not in rows[0]:
            continue
        try:
            steps.append(start + np.cumsum([float(r["l"]) for r in rows]))
            success.append(np.array([float(r["rover_success"]) for r in rows]))
            stuck.append(np.array([float(r["rover_stuck"]) for r in rows]))
        except (TypeError, ValueError) as err:
            raise ValueError(f"{f}: a rover outcome that is not a number ({err})") from None
    if not steps:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    return np.concatenate(steps), np.concatenate(success), np.concatenate(stuck)


def plot_outcome_curves(run_dirs, path: str | Path, window: int = 200) -> Figure:
    """Rover success and immobilised share of the training episodes (rolling means over
    ``window`` episodes) against env steps, one line per run, beside the expert's own
    (``pretrain.json``'s ``expert_mean_rover_success``/``_stuck``, dashed): does the learned
    scout's rover do better than the teacher's on the training fields?

    Args:
        run_dirs: ``train.py`` output folders of ``rover_agent: drive_after`` runs (e.g. one
            per seed), labelled by folder name.
        path: output PNG (written atomically).
        window: episodes per rolling mean (a quarter of a short run's episodes).

    Raises:
        ValueError: no run has rover outcomes in its monitor files.
    """
    dirs = _run_dirs(run_dirs)
    fig = Figure(figsize=(9.0, 3.6), dpi=120)
    axes = fig.subplots(1, 2, sharex=True)
    drawn = 0
    for j, run_dir in enumerate(dirs):
        steps, success, stuck = read_outcomes(run_dir)
        if not len(steps):
            continue
        drawn += 1
        c = f"C{j % 10}"
        for ax, v in zip(axes, (success, stuck), strict=True):
            k, smooth = _rolling(v, window)
            ax.plot(steps[k - 1:], smooth, color=c, lw=1.2, label=f"{run_dir.name} (mean of {k})")
        pre = run_dir / "pretrain.json"
        if pre.is_file():
            report = read_json(pre, "pretrain report")
            for ax, key in zip(axes, ("expert_mean_rover_success", "expert_mean_rover_stuck"),
                               strict=True):
                if key in report:
                    ax.axhline(report[key], color=c, ls="--", lw=1,
                               label=f"expert ({report.get('expert_episodes', '?')} episodes)")
    if not drawn:
        raise ValueError(f"no rover outcomes in the monitor files of {', '.join(map(str, dirs))}"
                         " (a rover_agent: drive_after run writes them)")
    for ax, title in zip(axes, ("rover success", "rover immobilised"), strict=True):
        ax.set_title(f"{title}, training episodes", fontsize=9)
        ax.set_xlabel("environment steps")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    _save(fig, path)
    return fig


def _run_dirs(run_dirs) -> list[Path]:
    """One ``train.py`` output folder or several, as a list of paths."""
    return [Path(run_dirs)] if isinstance(run_dirs, (str, Path)) else [Path(d) for d in run_dirs]


def _rolling(v: np.ndarray, window: int) -> tuple[int, np.ndarray]:
    """``(k, means)``: the rolling means of ``v`` over ``k`` = ``window`` values, or a quarter
    of them for a short run (a full window over a short run would leave one point: no line
    in the plot)."""
    k = max(1, min(window, len(v) // 4))
    return k, np.convolve(v, np.ones(k) / k, mode="valid")


def _save(fig: Figure, path: str | Path) -> None:
    FigureCanvasAgg(fig)
    atomic_write(path, lambda fh: fig.savefig(fh, format="png"))


def _curve_title(run_dir: Path) -> str:
    """What the returns of a run are: cooperative training adds the rovers' reward to the
    training episodes (the validation episodes are ScoutCoverage's scout reward)."""
    from lsrc_env.config import read_yaml

    cfg = run_dir / "config.yaml"
    mode = None
    if cfg.is_file():
        data = read_yaml(cfg, what="training configuration")
        mode = (data.get("env") or {}).get("mode") if isinstance(data, dict) else None
    if mode == "cooperative":
        return ("training: scout reward + w_team × rover reward (with the rovers); "
                "validation: scout reward")
    return "scout reward: % of route-weighted map variance removed − effort"


def plot_learning_curve(run_dirs, path: str | Path, window: int = 100) -> Figure:
    """Training returns (each episode, and their rolling mean over ``window`` episodes, or a
    quarter of the episodes when there are fewer, so a short run still shows a curve),
    validation returns (± std) and the boustrophedon / random baselines on the validation
    seeds, against env steps.

    Args:
        run_dirs: a ``train.py`` output folder, or several (e.g. a run and its resumed
            continuation in another folder), drawn in order, labelled by folder name.
        path: output PNG (written atomically).
        window: episodes in the rolling mean of the training returns.

    Returns:
        The figure (its legend names only what is drawn).
    """
    dirs = _run_dirs(run_dirs)
    fig = Figure(figsize=(7.0, 4.0), dpi=120)
    ax = fig.add_subplot()
    for j, run_dir in enumerate(dirs):
        tag = f" ({run_dir.name})" if len(dirs) > 1 else ""
        steps, rets = read_monitor(run_dir)
        if len(rets):
            grey = f"{0.45 + 0.2 * j:.2f}"
            ax.plot(steps, rets, ".", ms=2, color=grey, alpha=0.35)
            k, smooth = _rolling(rets, window)
            ax.plot(steps[k - 1:], smooth, color=grey, lw=1,
                    marker="o" if len(smooth) < 2 else None, ms=3,
                    label=f"training episodes, mean of {k}{tag}")
        eval_csv = run_dir / "eval.csv"
        if eval_csv.exists():
            with eval_csv.open(newline="") as fh:
                rows = list(csv.DictReader(fh))
            t = np.array([float(r["timesteps"]) for r in rows])
            m = np.array([float(r["mean_return"]) for r in rows])
            sd = np.array([float(r["std_return"]) for r in rows])
            c = ("C0", "C2", "C4")[j % 3]
            ax.plot(t, m, "o-", color=c, ms=3, label=f"learned, validation seeds{tag}")
            ax.fill_between(t, m - sd, m + sd, color=c, alpha=0.2, lw=0)
    base = dirs[0] / "eval_baselines.json"
    if base.exists():
        for (name, b), c in zip(read_json(base, "validation baselines").items(), ("C1", "C3")):
            ax.axhline(b["mean_return"], color=c, ls="--", lw=1.2, label=f"{name}, validation")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("episode return")
    ax.set_title(_curve_title(dirs[0]), fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    _save(fig, path)
    return fig


def seed_margins(run_dir: str | Path, baseline: str = "boustrophedon"
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A run's validation curve against its teacher on the same fields.

    Returns:
        ``(steps, margin, std)``: per row of ``eval.csv`` the env steps, the mean validation
        return minus ``baseline``'s mean return in ``eval_baselines.json`` (the same fields:
        each run's validation seeds are keyed by its run seed), and the std of the returns.

    Raises:
        ConfigError: a missing or malformed ``eval.csv`` / ``eval_baselines.json``, or no
            ``baseline`` in it, naming the file.
    """
    from lsrc_env.config import ConfigError

    run_dir = Path(run_dir)
    eval_csv, base_json = run_dir / "eval.csv", run_dir / "eval_baselines.json"
    if not eval_csv.is_file():
        raise ConfigError(f"{eval_csv}: no such file (a train.py output folder has one)")
    base = read_json(base_json, "validation baselines")
    if not isinstance(base, dict) or baseline not in base:
        raise ConfigError(f"{base_json}: no {baseline!r} baseline")
    try:
        with eval_csv.open(newline="") as fh:
            rows = list(csv.DictReader(fh))
        steps = np.array([float(r["timesteps"]) for r in rows])
        mean = np.array([float(r["mean_return"]) for r in rows])
        std = np.array([float(r["std_return"]) for r in rows])
    except (KeyError, ValueError, TypeError) as err:
        raise ConfigError(f"{eval_csv}: malformed row ({err})") from None
    return steps, mean - float(base[baseline]["mean_return"]), std


def plot_seed_margins(run_dirs, path: str | Path, baseline: str = "boustrophedon",
                      labels: list[str] | None = None) -> Figure:
    """Validation return over the teacher's on the same fields, one line per run (seed),
    against env steps (:func:`seed_margins`); the first point of a warm-started run is the
    imitation start, 0 is the teacher.

    Args:
        run_dirs: ``train.py`` output folders (either backend), one per seed.
        path: output PNG (written atomically).
        baseline: the teacher in ``eval_baselines.json``.
        labels: legend labels (default: the folder names).
    """
    dirs = _run_dirs(run_dirs)
    labels = labels or [d.name for d in dirs]
    fig = Figure(figsize=(7.0, 4.0), dpi=120)
    ax = fig.add_subplot()
    for j, (run_dir, label) in enumerate(zip(dirs, labels)):
        t, m, _ = seed_margins(run_dir, baseline)
        c = f"C{j % 10}"
        ax.plot(t, m, "-", color=c, lw=1.2, label=label)
        ax.plot(t[:1], m[:1], "o", color=c, ms=5)
    ax.plot([], [], "o", color="0.3", ms=5, label="step 0 (imitation start)")
    ax.axhline(0.0, color="k", ls="--", lw=1.2, label=f"{baseline} (the teacher)")
    ax.set_xlabel("environment steps")
    ax.set_ylabel(f"validation return − {baseline}'s")
    ax.set_title("each seed on its own validation fields (8, deterministic policy)", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    _save(fig, path)
    return fig


def plot_comparison(summary: dict, path: str | Path, metrics: dict[str, str],
                    traces: list | None = None) -> None:
    """One panel per metric: mean and 95 % interval against distance walked, one line per
    policy.

    Args:
        summary: ``{policy: {metric: (budgets (B,), mean (B,), low (B,), high (B,))}}``.
        path: output PNG (written atomically).
        metrics: ``{metric: axis label}``, in panel order.
        traces: optional :class:`~lsrc_env.training.evaluate.EpisodeTrace` per policy (one
            field): a last row shows each scout's walk over the true strength, the rover
            route, and the true obstacles it detected (red) or missed (white).
    """
    n = len(metrics)
    cols = min(n, 3)
    rows = int(np.ceil(n / cols))
    extra = int(np.ceil(len(traces) / cols)) if traces else 0
    fig = Figure(figsize=(4.0 * cols + 0.8, 3.2 * rows + 3.9 * extra), dpi=110,
                 layout="constrained")
    grid = fig.add_gridspec(rows + extra, cols)
    trace_axes, image = [], None
    for k, tr in enumerate(traces or []):
        ax = fig.add_subplot(grid[rows + k // cols, k % cols])
        trace_axes.append(ax)
        image = ax.imshow(tr.log10_alpha, origin="lower", extent=tr.extent, cmap="viridis",
                          vmin=-1.5, vmax=1.0)
        overlay = np.zeros((*tr.true_obstacle.shape, 4))
        overlay[tr.true_obstacle & tr.detected] = DETECTED_RGBA
        overlay[tr.true_obstacle & ~tr.detected] = MISSED_RGBA
        ax.imshow(overlay, origin="lower", extent=tr.extent, interpolation="nearest")
        ax.plot(*tr.trail_xy.T, color="k", lw=1.0, label="scout's walk")
        ax.plot(*tr.route_xy.T, "--", color="C1", lw=1.5, label="rover route")
        ax.set_title(f"{tr.policy}", fontsize=8)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)", fontsize=7)
        ax.set_ylabel("y (m)", fontsize=7)
        ax.tick_params(labelsize=6)
    if trace_axes:
        fig.colorbar(image, ax=trace_axes, location="bottom", shrink=0.6, aspect=40).set_label(
            "true log₁₀ α (α in N/cm³)", fontsize=8)
        handles, _ = trace_axes[0].get_legend_handles_labels()
        handles += [Patch(facecolor=DETECTED_RGBA, label="true obstacle, detected"),
                    Patch(facecolor=MISSED_RGBA[:3], edgecolor="0.5",
                          label="true obstacle, missed")]
        trace_axes[0].legend(handles=handles, fontsize=6, loc="lower left",
                             framealpha=0.85)
    for k, (metric, label) in enumerate(metrics.items()):
        ax = fig.add_subplot(grid[k // cols, k % cols])
        if k == 0:
            first_metric = ax
        for j, (policy, by_metric) in enumerate(summary.items()):
            b, m, lo, hi = by_metric[metric]
            err = np.nan_to_num(np.vstack([m - lo, hi - m]), nan=0.0)
            ax.errorbar(b + 0.4 * (j - 1), m, yerr=err, marker="o", ms=3, capsize=3,
                        color=f"C{j}", label=policy)
        ax.set_xlabel("distance walked (m)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    first_metric.legend(fontsize=8)
    _save(fig, path)


def plot_team_comparison(summary: dict, path: str | Path) -> Figure:
    """Bars of every team's targets-reached share and immobilised share (means over the
    fields, 95 % t intervals as error bars) from ``lsrc evaluate-team``'s summary
    (:func:`lsrc_env.training.team_eval.team_summary`); heuristic teams grey."""
    teams = summary["teams"]
    labels = list(teams)
    fig = Figure(figsize=(max(6.0, 1.3 * len(labels) + 2.5), 3.6), dpi=120)
    axes = fig.subplots(1, 2)
    x = np.arange(len(labels))
    for ax, metric, title in zip(axes, ("targets_share", "immobilised_share"),
                                 ("targets reached (share of the goals)",
                                  "rovers immobilised (share)"), strict=True):
        mean = np.array([np.nan if teams[t][metric]["mean"] is None else teams[t][metric]["mean"]
                         for t in labels], dtype=float)
        lo = np.array([teams[t][metric]["ci_low"] if teams[t][metric]["ci_low"] is not None
                       else m for t, m in zip(labels, mean)], dtype=float)
        hi = np.array([teams[t][metric]["ci_high"] if teams[t][metric]["ci_high"] is not None
                       else m for t, m in zip(labels, mean)], dtype=float)
        colours = ["0.6" if t in summary["heuristics"] else f"C{j % 10}"
                   for j, t in enumerate(labels)]
        ax.bar(x, np.nan_to_num(mean), color=colours,
               yerr=np.vstack([np.nan_to_num(mean - lo), np.nan_to_num(hi - mean)]),
               capsize=3)
        ax.set_xticks(x, labels, rotation=30, ha="right", fontsize=7)
        ax.set_ylim(0, 1.05)
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3, axis="y")
    return _team_title_and_save(fig, summary.get("meta", {}), path)


def _team_title_and_save(fig: Figure, meta: dict, path: str | Path) -> Figure:
    """The team figures' title (fields, stream, config, goals), laid out and saved."""
    fig.suptitle(f"{meta.get('episodes', '?')} {meta.get('split', '')} fields of stream "
                 f"{meta.get('eval_seed', '?')}, {meta.get('config', '')}, goals "
                 f"{meta.get('goals', '')}", fontsize=9)
    fig.tight_layout()
    _save(fig, path)
    return fig


def plot_team_deadlines(curve: dict, path: str | Path) -> Figure:
    """Targets-reached share and immobilised share against the episode's end, one line per
    team with its 95 % interval as a band (heuristic teams grey, each with its own dashes;
    trained teams coloured), from :func:`lsrc_env.training.team_eval.deadline_curve`."""
    t = np.asarray(curve["deadlines_s"], dtype=float)
    fig = Figure(figsize=(10.0, 3.8), dpi=120)
    axes = fig.subplots(1, 2)
    dashes = ["-", "--", ":", "-."]
    k_h = k_t = 0
    styles = {}
    for label in curve["teams"]:
        if label in curve["heuristics"]:
            styles[label] = {"color": f"{0.25 + 0.15 * (k_h % 4):.2f}",
                             "linestyle": dashes[k_h % 4], "marker": "s"}
            k_h += 1
        else:
            styles[label] = {"color": f"C{k_t % 10}", "linestyle": "-", "marker": "o",
                             "linewidth": 2.0}
            k_t += 1
    for ax, metric, title in zip(axes, ("targets_share", "immobilised_share"),
                                 ("targets reached (share of the goals)",
                                  "rovers immobilised (share)"), strict=True):
        for label, c in curve["teams"].items():
            pts = c[metric]
            mean = np.array([np.nan if p["mean"] is None else p["mean"] for p in pts], float)
            lo = np.array([m if p["ci_low"] is None else p["ci_low"]
                           for p, m in zip(pts, mean)], float)
            hi = np.array([m if p["ci_high"] is None else p["ci_high"]
                           for p, m in zip(pts, mean)], float)
            ax.plot(t, mean, label=label, markersize=4, **styles[label])
            ax.fill_between(t, lo, hi, color=styles[label]["color"], alpha=0.15, linewidth=0)
        ax.set_xlabel("episode end (time limit) [s]")
        ax.set_ylim(-0.02, 1.05)
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="best")
    return _team_title_and_save(fig, curve.get("meta", {}), path)


def read_rllib_progress(run_dir: str | Path) -> dict[str, np.ndarray]:
    """The columns of ``lsrc train-rllib``'s ``progress.csv`` in ``run_dir`` as float arrays
    (``timesteps``, ``episode_return_mean``, ``return_mean/<policy>``, ...).

    Raises:
        FileNotFoundError: no ``progress.csv``. ValueError: a malformed one (naming it).
    """
    path = Path(run_dir) / "progress.csv"
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows or "timesteps" not in rows[0]:
        raise ValueError(f"{path}: not a progress.csv of lsrc train-rllib (no timesteps "
                         f"column or no rows)")
    out = {}
    for key in rows[0]:
        try:
            out[key] = np.array([float(r[key]) if r[key] not in ("", None) else np.nan
                                 for r in rows])
        except ValueError:
            raise ValueError(f"{path}: column {key!r} holds a value that is not a number"
                             ) from None
    return out


def plot_rllib_curves(run_dirs, path: str | Path) -> Figure:
    """Mean training-episode return per policy against env steps for ``lsrc train-rllib``
    runs (one line per run folder, labelled by its name; one panel per policy).

    Raises:
        ValueError: a run without per-policy returns.
    """
    dirs = _run_dirs(run_dirs)
    progress = [read_rllib_progress(d) for d in dirs]
    policies = list(dict.fromkeys(k.split("/", 1)[1] for p in progress for k in p
                                  if k.startswith("return_mean/")))
    if not policies:
        raise ValueError(f"no return_mean/<policy> columns in {', '.join(map(str, dirs))}")
    fig = Figure(figsize=(4.5 * len(policies), 3.4), dpi=120)
    axes = np.atleast_1d(fig.subplots(1, len(policies), sharex=True))
    for j, (d, p) in enumerate(zip(dirs, progress, strict=True)):
        for ax, pol in zip(axes, policies, strict=True):
            key = f"return_mean/{pol}"
            if key in p:
                ax.plot(p["timesteps"], p[key], color=f"C{j % 10}", lw=1.2, label=d.name)
    for ax, pol in zip(axes, policies, strict=True):
        ax.set_title(f"{pol} policy: mean return of the training episodes", fontsize=9)
        ax.set_xlabel("environment steps")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    _save(fig, path)
    return fig
