"""Figures of a mission: maps, rover risk, executed paths coloured by speed, speed vs time."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure

from lsrc_env.fileio import atomic_write
from lsrc_env.risk.plots import save_risk_figure


def _save(fig: Figure, path: Path) -> None:
    FigureCanvasAgg(fig)
    atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=110))


def _style(ax, extent) -> None:
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)", fontsize=7)
    ax.set_ylabel("y (m)", fontsize=7)
    ax.tick_params(labelsize=6)


def save_mission_figures(out: dict, out_dir: Path) -> list[Path]:
    """Write ``maps.png``, ``risk.png``, ``paths.png`` and ``speed.png`` into ``out_dir``."""
    snap = out["env"].core
    f, g = snap.field, snap.grid
    rover = out["rover"]
    maps = snap.estimated_maps(rover)
    targets = out["targets_xy"]
    scout_trail = np.asarray(snap.scouts[0].trail_xy)
    written = []

    fig = Figure(figsize=(13, 4.6))
    axes = fig.subplots(1, 5)
    panels = [
        ("true α (N/cm³), simulation only", f.alpha_ncm3, f.extent, "viridis",
         LogNorm(0.05, 50)),
        ("scout estimate α (N/cm³)", np.clip(maps.mean_ncm3, 0.05, None), g.extent, "viridis",
         LogNorm(0.05, 50)),
        ("latent std (N/cm³)", maps.std_ncm3, g.extent, "magma", None),
        ("model fitness R²", maps.fitness, g.extent, "RdYlGn", None),
        ("science reward", snap.science_map(), g.extent, "cividis", None),
    ]
    for ax, (title, img, ext, cmap, norm) in zip(axes, panels):
        kw = {"norm": norm} if norm is not None else {}
        im = ax.imshow(img, origin="lower", extent=ext, cmap=cmap, interpolation="nearest",
                       **kw)
        fig.colorbar(im, ax=ax, fraction=0.046, pad=0.03).ax.tick_params(labelsize=6)
        ax.plot(scout_trail[:, 0], scout_trail[:, 1], "w--", lw=0.5, alpha=0.7)
        ax.plot(targets[:, 0], targets[:, 1], "*", ms=10, color="gold", mec="k", mew=0.5)
        ax.set_title(title, fontsize=8)
        _style(ax, f.extent)
    fig.suptitle(f"{f.name}: {maps.n_measurements} footsteps along the scout's boustrophedon",
                 fontsize=9)
    fig.tight_layout()
    _save(fig, out_dir / "maps.png")
    written.append(out_dir / "maps.png")

    risk = snap.risk[snap.rover_names.index(rover)]
    written.append(save_risk_figure(out_dir / "risk.png", g.x_m, g.y_m, risk))

    runs = out["runs"]
    fig = Figure(figsize=(4.2 * len(runs) + 1, 5.2))
    axes = np.atleast_1d(fig.subplots(1, len(runs)))
    vmax = max(snap.rover_models[snap.rover_names.index(rover)].nominal_speed_mps, 1e-3)
    for ax, (planner, env) in zip(axes, runs.items()):
        r = env.core.rover_state(rover)
        log = r.log.table(from_s=snap.t_s)
        ax.imshow(risk.p_stuck, origin="lower", extent=g.extent, cmap="Reds", vmin=0, vmax=1,
                  alpha=0.8)
        ax.contour(g.x_m, g.y_m, risk.obstacle.astype(float), levels=[0.5], colors="k",
                   linewidths=0.8)
        plan = out["agents"][planner].plans[0]
        ax.plot(plan.xy[:, 0], plan.xy[:, 1], ":", color="tab:blue", lw=1, label="plan")
        pts = np.column_stack([log["x_m"], log["y_m"]])
        if len(pts) > 1:
            segs = np.stack([pts[:-1], pts[1:]], axis=1)
            lc = LineCollection(segs, cmap="viridis", linewidths=2.5)
            lc.set_array(log["speed_mps"][1:])
            lc.set_clim(0, vmax)
            ax.add_collection(lc)
            fig.colorbar(lc, ax=ax, fraction=0.046, pad=0.03, label="speed (m/s)")
        ax.plot(*pts[0], "o", color="tab:blue", ms=6, label="start")
        ax.plot(targets[:, 0], targets[:, 1], "*", ms=12, color="gold", mec="k", mew=0.5,
                label="goals")
        if r.stuck:
            ax.plot(*r.pos_m, "X", color="k", ms=10, label="immobilised")
        ax.set_title(f"{planner}: {r.goals_reached}/{len(r.goals_xy)} goals"
                     f"{', stuck' if r.stuck else ''}", fontsize=9)
        ax.legend(fontsize=6, loc="upper right")
        _style(ax, f.extent)
    fig.suptitle(f"{rover} ({risk.rover_name}) on the true field; background: estimated "
                 "P(stuck), black: obstacle boundary", fontsize=9)
    fig.tight_layout()
    _save(fig, out_dir / "paths.png")
    written.append(out_dir / "paths.png")

    fig = Figure(figsize=(7, 3.4))
    ax = fig.subplots()
    for planner, env in runs.items():
        r = env.core.rover_state(rover)
        log = r.log.table(after_s=snap.t_s)
        ax.plot(log["t_s"] - snap.t_s, log["speed_mps"], label=planner)
        for t in r.goal_times_s:
            ax.axvline(t - snap.t_s, ls=":", lw=0.8, color=ax.lines[-1].get_color())
    ax.set_xlabel("time since rover start (s)")
    ax.set_ylabel("speed (m/s)")
    ax.set_title("rover speed on the true field (dotted: goal reached)", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    _save(fig, out_dir / "speed.png")
    written.append(out_dir / "speed.png")
    return written
