"""Rendering of a scout-rover episode: truth, estimate, uncertainty, risk, science, paths."""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure

_PANELS = ("true strength α (N/cm³)", "estimated α (N/cm³)", "latent std (N/cm³)",
           "rover P(stuck)", "science reward", "model fitness R²")


def render_frame(core, width_px: int = 960, height_px: int = 600) -> np.ndarray:
    """Draw the six panels of the current state.

    Args:
        core: a :class:`~lsrc_env.env.core.ScoutRoverCore` after ``reset``.
        width_px, height_px: image size.

    Returns:
        (height_px, width_px, 3) uint8 RGB image.
    """
    dpi = 100
    fig = Figure(figsize=(width_px / dpi, height_px / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    axes = fig.subplots(2, 3)
    f = core.field
    ext = f.extent
    g = core.grid
    gext = g.extent
    mean = core.belief.mean_ncm3  # finite before a running prior has data
    layers = [
        (f.alpha_ncm3, ext, "viridis", LogNorm(vmin=0.05, vmax=50.0)),
        (np.clip(mean, 0.05, None), gext, "viridis", LogNorm(vmin=0.05, vmax=50.0)),
        (core.mapper.std_map(), gext, "magma", None),
        (core.risk[0].p_stuck if core.risk else np.zeros(g.shape), gext, "Reds", None),
        (core.science_map(), gext, "cividis", None),
        (core.mapper.fitness_map(), gext, "RdYlGn", None),
    ]
    for ax, title, (img, e, cmap, norm) in zip(axes.ravel(), _PANELS, layers):
        kw = {"norm": norm} if norm is not None else {}
        if title == "rover P(stuck)" or title == "model fitness R²":
            kw.update(vmin=0.0, vmax=1.0)
        im = ax.imshow(img, origin="lower", extent=e, cmap=cmap, interpolation="nearest", **kw)
        fig.colorbar(im, ax=ax, fraction=0.046, pad=0.02)
        ax.set_title(title, fontsize=8)
        ax.tick_params(labelsize=6)
        for s in core.scouts:
            tr = np.asarray(s.trail_xy)
            ax.plot(tr[:, 0], tr[:, 1], "-", color="white", lw=0.6, alpha=0.8)
            ax.plot(*s.pos_m, "o", color="white", ms=3)
        for r in core.rovers:
            ax.plot(r.log.column("x_m"), r.log.column("y_m"), "-", color="orange", lw=1.0)
            ax.plot(*r.pos_m, "s", color="red" if r.stuck else "orange", ms=4)
        for route in core.routes_xy:  # goals of simulated and virtual rovers alike
            ax.plot(route[1:, 0], route[1:, 1], "*", color="gold", ms=7, mec="k", mew=0.4)
        ax.set_xlim(ext[0], ext[1])
        ax.set_ylim(ext[2], ext[3])
        ax.set_aspect("equal")
    fig.suptitle(f"{f.name}  t = {core.t_s:.1f} s  footsteps = {core.mapper.n_measurements}",
                 fontsize=9)
    fig.tight_layout()
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    return np.ascontiguousarray(rgba[..., :3])
