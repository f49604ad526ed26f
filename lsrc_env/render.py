"""Frames of a scout-rover episode at video rate: numpy composition over a static background.

:class:`FrameRenderer` turns a :class:`~lsrc_env.env.core.ScoutRoverCore` into one
``(H, W, 3)`` uint8 RGB frame with a panel per layer: the TRUE strength (simulation only), the
estimated strength, the latent std, each configured rover's P(stuck) (one panel per rover,
its obstacle boundary in black), the science reward and the model fitness R². Every panel
shows the scouts' and rovers' trails and positions (a rover square turns red when it is
immobilised, green when it has reached every goal) and the goals (gold; green once reached).
A title line gives the scenario, time, step, footsteps and each rover's state.

How a frame is made (``docs/notes/render.md``; ``benchmarks/render_speed.py`` measures it):

- **Static background**, drawn with matplotlib once per layout (map grid, extent, rovers,
  colour ranges): panel titles, axes with metre ticks, a colour bar per panel and the legend.
  The panels' pixel rectangles are fixed in advance, so numpy writes straight into them.
- **Layers** are map values turned into colours by precomputed 256-entry colour tables
  (:class:`ColourTable`, the matplotlib colormap sampled once; the colour bars use the same
  table) and upscaled by an integer factor (each map cell a ``s × s`` block). They are
  recomputed only when the team's maps change (a footstep): between footsteps a frame is
  copies and overlays. The truth panel is resampled once per episode.
- **Overlays** are drawn per frame into all panels at once: trails are kept as pixel masks
  that grow with the logs (only the new rows are rasterised), markers are small stamps.
- **Title** text comes from a glyph atlas (monospace, rendered once per process).

Before the first footstep a running prior mean (``map.prior_mean: running``) leaves the
strength mean undefined (NaN); every layer derived from it (estimate, P(stuck), science) is
then drawn in the *no data* grey, as are NaN cells of any layer.

:class:`Viewer` is what the environments' ``render()`` delegates to: frames for ``rgb_array``;
for ``human`` a window (pygame if installed, else an interactive matplotlib backend) paced
to the environment's ``render_fps`` (one step per ``dt_s`` of wall time). Without a display
(no ``DISPLAY``/``WAYLAND_DISPLAY`` on Linux, or a non-interactive matplotlib backend and no
pygame) ``human`` warns once and shows nothing; ``render()`` still returns None.
"""

from __future__ import annotations

import functools
import math
import os
import sys
import time
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from lsrc_env.risk.maps import stuck_probability

__all__ = ["COLOURS", "NO_DATA_RGB", "ColourTable", "FrameRenderer", "Layout", "MapLayers",
           "SimTimeMetadata", "Viewer", "map_layers", "warn_no_render_mode"]

#: Colour of cells without a value (a NaN mean before the first footstep, NaN cells).
NO_DATA_RGB = (150, 150, 150)
#: Overlay colours (RGB): trails and markers of scouts and rovers, goals, outlines.
COLOURS = {
    "scout": (255, 255, 255), "rover": (255, 140, 0), "rover_stuck": (220, 20, 20),
    "rover_done": (50, 205, 50), "goal": (255, 215, 0), "goal_reached": (50, 205, 50),
    "outline": (0, 0, 0),
}
#: Strength colour range [N/cm³] (log scale) of the truth and estimate panels.
STRENGTH_RANGE_NCM3 = (0.05, 50.0)


@dataclass(frozen=True)
class ColourTable:
    """A matplotlib colormap sampled once into 256 uint8 colours, plus a no-data colour.

    Values map as matplotlib maps them for a 256-colour colormap: ``u = (v − lo)/(hi − lo)``
    (of log10 v and the log10 bounds when ``log``), colour ``floor(256·u)`` clipped to
    [0, 255]; NaN maps to entry 256, :data:`NO_DATA_RGB`.

    Attributes:
        cmap: a matplotlib colormap name.
        lo, hi: the values of the first and last colour (units of the layer).
        log: a logarithmic scale (lo > 0).
    """

    cmap: str
    lo: float
    hi: float
    log: bool = False

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lo) and math.isfinite(self.hi) and self.lo < self.hi):
            raise ValueError(f"ColourTable needs finite lo < hi, got lo={self.lo}, hi={self.hi}")
        if self.log and self.lo <= 0:
            raise ValueError(f"a log ColourTable needs lo > 0, got lo={self.lo}")

    @functools.cached_property
    def lut(self) -> np.ndarray:
        """(257, 3) uint8: the 256 colours, then the no-data colour."""
        from matplotlib import colormaps

        rgba = colormaps[self.cmap].resampled(256)(np.arange(256))
        lut = np.empty((257, 3), dtype=np.uint8)
        lut[:256] = np.rint(rgba[:, :3] * 255.0)
        lut[256] = NO_DATA_RGB
        lut.setflags(write=False)
        return lut

    @functools.cached_property
    def _affine(self) -> tuple[float, float]:
        lo, hi = (math.log10(self.lo), math.log10(self.hi)) if self.log else (self.lo, self.hi)
        return lo, 256.0 / (hi - lo)

    def indices(self, values: np.ndarray) -> np.ndarray:
        """Colour-table indices (intp, shape of ``values``): 0..255, or 256 for NaN."""
        v = np.array(values, dtype=float)
        if self.log:
            # A kriging mean can dip below 0: the lowest colour, as any value below lo.
            np.maximum(v, 1e-3 * self.lo, out=v)  # NaN stays NaN
            np.log10(v, out=v)
        lo, scale = self._affine
        v -= lo
        v *= scale
        nan = np.isnan(v)
        np.clip(v, 0.0, 255.0, out=v)
        v[nan] = 256.0
        return v.astype(np.intp)

    def colours(self, values: np.ndarray) -> np.ndarray:
        """(..., 3) uint8 colours of ``values``."""
        return self.lut[self.indices(values)]

    def colormap(self):
        """The table as a matplotlib ``ListedColormap`` (for colour bars)."""
        from matplotlib.colors import ListedColormap

        return ListedColormap(self.lut[:256] / 255.0)

    def norm(self):
        """The matplotlib norm of the table's range."""
        from matplotlib.colors import LogNorm, Normalize

        return (LogNorm if self.log else Normalize)(vmin=self.lo, vmax=self.hi)


@dataclass(frozen=True)
class Panel:
    """One map panel: ``key`` names its layer (``truth``, ``mean``, ``std``, ``p_stuck``,
    ``science``, ``fitness``), ``rover`` the configured rover of a P(stuck) panel."""

    key: str
    title: str
    table: ColourTable
    colourbar_label: str
    rover: int | None = None


@dataclass(frozen=True)
class Layout:
    """Where everything lies in a frame (pixels; rows from the top).

    Attributes:
        panels: the panels in drawing order.
        origins: per panel, ``(row, col)`` of its top-left map pixel.
        scale: pixels per map cell along each axis.
        shape: ``(ny, nx)`` of the map grid. extent: ``(xmin, xmax, ymin, ymax)`` [m] of the
            map cells' edges.
        height, width: frame size (multiples of 16, which video encoders want).
        title_origin: ``(row, col)`` of the title text.
    """

    panels: tuple[Panel, ...]
    origins: tuple[tuple[int, int], ...]
    scale: int
    shape: tuple[int, int]
    extent: tuple[float, float, float, float]
    height: int
    width: int
    title_origin: tuple[int, int]

    @property
    def panel_shape(self) -> tuple[int, int]:
        """``(h, w)`` pixels of every panel."""
        return self.shape[0] * self.scale, self.shape[1] * self.scale

    def panel_index(self, key: str, rover: int | None = None) -> int:
        """Index of the panel of layer ``key`` (and ``rover`` for ``p_stuck``)."""
        for i, p in enumerate(self.panels):
            if p.key == key and p.rover == rover:
                return i
        raise KeyError(f"no panel {key!r} (rover {rover}); panels are "
                       f"{[(p.key, p.rover) for p in self.panels]}")

    def panel_pixels(self, x_m: np.ndarray, y_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Float pixel coordinates ``(row, col)`` inside a panel of points [m] (any shape);
        pixel ``(r, c)`` covers ``[r, r + 1) × [c, c + 1)``."""
        xmin, xmax, ymin, ymax = self.extent
        h, w = self.panel_shape
        col = (np.asarray(x_m, dtype=float) - xmin) * (w / (xmax - xmin))
        row = (ymax - np.asarray(y_m, dtype=float)) * (h / (ymax - ymin))
        return row, col

    def pixel_of(self, panel: int, x_m: float, y_m: float) -> tuple[int, int]:
        """``(row, col)`` in the frame of the pixel showing point ``(x_m, y_m)`` in
        ``panel``."""
        row, col = self.panel_pixels(x_m, y_m)
        h, w = self.panel_shape
        r0, c0 = self.origins[panel]
        return (r0 + min(max(int(math.floor(row)), 0), h - 1),
                c0 + min(max(int(math.floor(col)), 0), w - 1))


# ------------------------------------------------------------------------------ glyph atlas
_FIRST_GLYPH, _LAST_GLYPH = 32, 126


@functools.cache
def _glyph_atlas(height_px: int) -> np.ndarray:
    """(95, height_px, w) uint8 grey levels of the printable ASCII characters, black on white,
    in a monospace font; ``w`` is the advance width. Rendered once per process."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    em_px = 0.75 * height_px  # leaves room for ascenders and descenders
    size_pt = em_px * 72.0 / 100.0
    cell_w = max(1, int(math.ceil(0.61 * em_px)))  # DejaVu Sans Mono advances 0.602 em
    n = _LAST_GLYPH - _FIRST_GLYPH + 1
    width = n * cell_w
    fig = Figure(figsize=(width / 100.0, height_px / 100.0), dpi=100)
    canvas = FigureCanvasAgg(fig)
    baseline = 0.24 * height_px
    for i in range(n):
        fig.text(i * cell_w / width, baseline / height_px, chr(_FIRST_GLYPH + i),
                 fontsize=size_pt, family="DejaVu Sans Mono", color="black")
    canvas.draw()
    grey = np.asarray(canvas.buffer_rgba())[:height_px, :width, 0]
    atlas = np.ascontiguousarray(grey.reshape(height_px, n, cell_w).transpose(1, 0, 2))
    atlas.setflags(write=False)
    return atlas


def _text_pixels(text: str, atlas: np.ndarray) -> np.ndarray:
    """(h, len(text)·w) uint8 grey image of ``text`` from ``atlas`` (unknown characters: ?)."""
    codes = np.frombuffer(text.encode("ascii", "replace"), dtype=np.uint8).astype(np.intp)
    codes -= _FIRST_GLYPH
    codes[(codes < 0) | (codes >= len(atlas))] = ord("?") - _FIRST_GLYPH
    glyphs = atlas[codes]  # (n, h, w)
    return glyphs.transpose(1, 0, 2).reshape(atlas.shape[1], -1)


# ------------------------------------------------------------------------------ stamps
def _disk(radius: float) -> tuple[np.ndarray, np.ndarray]:
    r = int(math.ceil(radius))
    dy, dx = np.mgrid[-r:r + 1, -r:r + 1]
    keep = dy**2 + dx**2 <= radius**2 + 1e-9
    return dy[keep], dx[keep]


def _square(half: int) -> tuple[np.ndarray, np.ndarray]:
    dy, dx = np.mgrid[-half:half + 1, -half:half + 1]
    return dy.ravel(), dx.ravel()


def _diamond(radius: int) -> tuple[np.ndarray, np.ndarray]:
    dy, dx = np.mgrid[-radius:radius + 1, -radius:radius + 1]
    keep = np.abs(dy) + np.abs(dx) <= radius
    return dy[keep], dx[keep]


#: Marker stamps (row, col offsets): outline first, then fill.
_STAMPS = {
    "scout": (_disk(4.0), _disk(2.9)),
    "rover": (_square(4), _square(3)),
    "goal": (_diamond(6), _diamond(4)),
}


_PIXEL = np.dtype("V3")


def _pixels(rgb: np.ndarray) -> np.ndarray:
    """A C-contiguous (..., 3) uint8 array viewed as one 3-byte item per pixel, shape (...):
    fancy indexing then copies one item per pixel, many times faster than (k, 3) rows."""
    return rgb.view(_PIXEL)[..., 0]


def _pixel(colour: tuple[int, int, int]) -> np.ndarray:
    """One colour as a 3-byte pixel item."""
    return np.array(colour, dtype=np.uint8).view(_PIXEL)[0]


@dataclass(frozen=True)
class MapLayers:
    """The team's maps as displayed (frames, MCAP grids): NaN where there is no value.

    Attributes:
        mean, std: (ny, nx) kriging mean and latent std of α [N/cm³]; the mean is NaN
            everywhere while a running prior has no data.
        fitness: (ny, nx) model fitness R² in [0, 1].
        science: (ny, nx) science reward in [0, 1] (NaN without a mean).
        p_stuck: per configured rover, (ny, nx) P(stuck) (NaN without a mean).
        obstacle: per configured rover, (ny, nx) bool, what its planner avoids: P(stuck)
            above ``risk.threshold`` or slopes above the rovers' limit.
    """

    mean: np.ndarray
    std: np.ndarray
    fitness: np.ndarray
    science: np.ndarray
    p_stuck: tuple[np.ndarray, ...]
    obstacle: tuple[np.ndarray, ...]


def map_layers(core) -> MapLayers:
    """The displayed layers of ``core``'s current maps (:class:`MapLayers`).

    The environment's own layers read a placeholder strength before a running prior has
    data (observations must be finite); a display shows that there is no data instead.
    """
    mapper = core.mapper
    mean, std = mapper.mean_map(), mapper.std_map()
    if np.isfinite(mean).all():
        science = core.science_map()
    else:
        mean = np.full_like(mean, np.nan)
        science = np.full_like(mean, np.nan)
    p_stuck = tuple(stuck_probability(mean, std, m.critical_alpha_ncm3)
                    for m in core.rover_models)
    steep = core.belief.steep
    return MapLayers(mean, std, mapper.fitness_map(), science, p_stuck,
                     tuple((p > core.cfg.risk.threshold) | steep for p in p_stuck))


class FrameRenderer:
    """RGB frames of a core's current state (module docstring).

    Args:
        panel_px: the target size of a panel's longer side [pixels]; a map cell becomes
            ``max(1, panel_px // max(ny, nx))`` pixels square.

    The renderer keeps caches keyed on the core's episode and maps; one renderer may render
    any number of cores (each change of episode rebuilds them). A deep copy is a fresh
    renderer (caches are not state).

    Attributes:
        layout: the :class:`Layout` of the last frame (None before the first).
    """

    def __init__(self, panel_px: int = 240) -> None:
        if not (isinstance(panel_px, (int, np.integer)) and panel_px >= 1):
            raise ValueError(f"panel_px must be an integer >= 1, got {panel_px!r}")
        self.panel_px = int(panel_px)
        self.layout: Layout | None = None
        self._layout_key: tuple | None = None
        self._background: np.ndarray | None = None
        self._episode: Any = None
        self._maps_key: tuple | None = None

    def __deepcopy__(self, memo: dict) -> FrameRenderer:
        return FrameRenderer(self.panel_px)

    # ---------------------------------------------------------------- public
    def render(self, core) -> np.ndarray:
        """The frame of ``core``'s current state.

        Args:
            core: a :class:`~lsrc_env.env.core.ScoutRoverCore` (any moment of an episode,
                right after ``reset`` too).

        Returns:
            (H, W, 3) uint8 RGB, a new array on every call (H, W: :attr:`layout`).
        """
        self._update_layout(core)
        if core.episode is not self._episode:
            self._start_episode(core)
        key = (id(core.mapper), core.mapper.n_measurements)
        fresh = self._update_trails(core)
        if key != self._maps_key:
            self._update_layers(core)
            self._maps_key = key
            self._repaint()
        else:
            for kind, local in fresh.items():
                self._paint(kind, local)
        return self._compose(core)

    # ---------------------------------------------------------------- layout and background
    def _panels_of(self, core) -> tuple[Panel, ...]:
        strength = ColourTable("viridis", *STRENGTH_RANGE_NCM3, log=True)
        unit = ColourTable("Reds", 0.0, 1.0)
        names = core.rover_names or [f"rover_{i} (virtual)" for i in range(len(core.rover_models))]
        risk = tuple(
            Panel("p_stuck", f"P(stuck) {name}\n{m.name} {m.payload_kg:g} kg", unit, "P(stuck)", i)
            for i, (name, m) in enumerate(zip(names, core.rover_models)))
        return (
            Panel("truth", "true strength α\n(simulation only)", strength, "α (N/cm³)"),
            Panel("mean", "estimated α\n(kriging mean)", strength, "α (N/cm³)"),
            Panel("std", "latent std\n(kriging)", ColourTable(
                "magma", 0.0, math.sqrt(core.cfg.map.signal_var)), "std (N/cm³)"),
            *risk,
            Panel("science", "science reward", ColourTable("cividis", 0.0, 1.0), "reward"),
            Panel("fitness", "model fitness R²", ColourTable("RdYlGn", 0.0, 1.0), "R²"),
        )

    def _update_layout(self, core) -> None:
        grid = core.grid
        # Cheap to compare: the grid, the scenario, the rovers and the std range.
        key = (grid.shape, grid.extent, core.field.name, core.cfg.map.signal_var,
               tuple(core.rover_names), tuple((m.name, m.payload_kg) for m in core.rover_models))
        if key == self._layout_key:
            return
        panels = self._panels_of(core)
        ny, nx = grid.shape
        s = max(1, self.panel_px // max(ny, nx))
        h, w = ny * s, nx * s
        left, right, top, bottom = 46, 64, 30, 34  # ticks + labels, colour bar, title, x axis
        title_h, legend_h = 22, 26
        cell_w, cell_h = left + w + right, top + h + bottom
        n = len(panels)
        # The column count whose frame is closest to 16:10, each empty slot counting as
        # much as a 65 % deviation from it.
        ncols = min(range(1, n + 1), key=lambda c: abs(math.log(
            (c * cell_w) / (math.ceil(n / c) * cell_h + title_h + legend_h) / 1.6))
            + 0.5 * (math.ceil(n / c) * c - n))
        nrows = math.ceil(n / ncols)
        width = -(-ncols * cell_w // 16) * 16
        height = -(-(title_h + nrows * cell_h + legend_h) // 16) * 16
        origins = tuple((title_h + (i // ncols) * cell_h + top, (i % ncols) * cell_w + left)
                        for i in range(n))
        self.layout = Layout(panels, origins, s, grid.shape, tuple(grid.extent), height, width,
                             (4, 8))
        self._background = _draw_background(self.layout)
        self._layout_key = key
        self._episode = None  # the layer buffers follow the layout

    # ---------------------------------------------------------------- per episode
    def _start_episode(self, core) -> None:
        lay = self.layout
        h, w = lay.panel_shape
        n = len(lay.panels)
        # The panels' pixels: the layers alone, the layers lightened halfway to white (under
        # the scouts' trails) and the composite of layers, obstacle boundaries and trails.
        self._layers = np.empty((n, h, w, 3), dtype=np.uint8)
        self._light = np.empty_like(self._layers)
        self._panels = np.empty_like(self._layers)
        self._stack = (np.arange(n) * (h * w))[:, None]  # panel p's pixel k: p·h·w + k
        self._in_frame = np.array([r0 * lay.width + c0 for r0, c0 in lay.origins],
                                  dtype=np.intp)[:, None]  # panel pixel (r, c): + r·W + c
        # The truth at each pixel centre (nearest cell of the field's own grid), once.
        xmin, xmax, ymin, ymax = lay.extent
        x = xmin + (np.arange(w) + 0.5) * (xmax - xmin) / w
        y = ymax - (np.arange(h) + 0.5) * (ymax - ymin) / h
        field = core.field
        iy, ix = field.grid.cell_index(np.stack(np.broadcast_arrays(
            x[None, :], y[:, None]), axis=-1))
        truth = lay.panel_index("truth")
        self._layers[truth] = lay.panels[truth].table.colours(field.alpha_ncm3[iy, ix])
        self._trails = {kind: np.zeros(h * w, dtype=bool) for kind in ("scout", "rover")}
        self._rows_drawn: dict[tuple[str, int], int] = {}
        self._boundaries = np.empty(0, dtype=np.intp)
        self._maps_key = None
        self._episode = core.episode

    # ---------------------------------------------------------------- layers
    def _write_layer(self, panel: int, values: np.ndarray) -> None:
        """Colour ``values`` (ny, nx) with the panel's table into its ``s × s`` blocks."""
        lay = self.layout
        ny, nx = lay.shape
        s = lay.scale
        table = lay.panels[panel].table
        rgb = _pixels(table.lut)[table.indices(values[::-1])]  # row 0 is the top (y max)
        # Columns by repeat, rows by broadcasting whole pixel rows (long inner loops).
        _pixels(self._layers[panel]).reshape(ny, s, nx * s)[...] = rgb.repeat(s, axis=1)[:, None]

    def _update_layers(self, core) -> None:
        lay = self.layout
        h, w = lay.panel_shape
        maps = map_layers(core)
        boundaries = []
        for i, panel in enumerate(lay.panels):
            if panel.key == "p_stuck":
                self._write_layer(i, maps.p_stuck[panel.rover])
                rows, cols = _boundary_pixels(maps.obstacle[panel.rover], lay.scale)
                boundaries.append(i * h * w + rows * w + cols)
            elif panel.key != "truth":
                self._write_layer(i, getattr(maps, panel.key))
        self._boundaries = np.concatenate(boundaries) if boundaries else np.empty(0, np.intp)
        np.right_shift(self._layers, 1, out=self._light)
        self._light += 128  # halfway to white

    # ---------------------------------------------------------------- trails
    def _update_trails(self, core) -> dict[str, np.ndarray]:
        """Rasterise the log rows added since the last frame; returns the panel pixels (flat
        ``r·w + c``) each kind's trail gained."""
        lay = self.layout
        h, w = lay.panel_shape
        fresh = {}
        for kind, agents in (("scout", core.scouts), ("rover", core.rovers)):
            new = []
            for i, agent in enumerate(agents):
                rows = agent.log.rows
                done = self._rows_drawn.get((kind, i), 0)
                if len(rows) == done:
                    continue
                # From the last point drawn (if any) through the new rows.
                xy = np.array([row[1:3] for row in rows[max(done - 1, 0):]], dtype=float)
                pr, pc = _polyline_pixels(*lay.panel_pixels(xy[:, 0], xy[:, 1]), h, w)
                new.append(pr * w + pc)
                if kind == "rover":  # two pixels wide: the rovers' tracks stand out
                    new.append(pr * w + np.minimum(pc + 1, w - 1))
                self._rows_drawn[(kind, i)] = len(rows)
            if new:
                local = np.unique(np.concatenate(new))
                local = local[~self._trails[kind][local]]
                self._trails[kind][local] = True
                fresh[kind] = local
        return fresh

    def _paint(self, kind: str, local: np.ndarray) -> None:
        """Paint trail pixels ``local`` (flat panel indices) of ``kind`` into every panel:
        rovers' on top, scouts' (the layer lightened halfway to white) under them."""
        if kind == "scout":
            local = local[~self._trails["rover"][local]]
            idx = (self._stack + local).ravel()
            _pixels(self._panels).reshape(-1)[idx] = _pixels(self._light).reshape(-1)[idx]
        else:
            _pixels(self._panels).reshape(-1)[(self._stack + local).ravel()] = _pixel(
                COLOURS["rover"])

    def _repaint(self) -> None:
        """The composite from the layers: obstacle boundaries, then every trail."""
        np.copyto(self._panels, self._layers)
        _pixels(self._panels).reshape(-1)[self._boundaries] = _pixel(COLOURS["outline"])
        for kind in ("scout", "rover"):
            self._paint(kind, np.flatnonzero(self._trails[kind]))

    # ---------------------------------------------------------------- composition
    def _compose(self, core) -> np.ndarray:
        lay = self.layout
        h, w = lay.panel_shape
        frame = self._background.copy()
        for p, (r0, c0) in enumerate(lay.origins):
            frame[r0:r0 + h, c0:c0 + w] = self._panels[p]
        flat = _pixels(frame).reshape(-1)
        goals, goal_colours = [], []
        for i, route in enumerate(core.routes_xy):  # routes of simulated and virtual rovers
            reached = core.rovers[i].goals_reached if i < len(core.rovers) else 0
            goals += list(route[1:])
            goal_colours += [COLOURS["goal_reached" if j < reached else "goal"]
                             for j in range(len(route) - 1)]
        self._stamp(flat, "goal", goals, goal_colours)
        self._stamp(flat, "scout", [s.pos_m for s in core.scouts],
                    [COLOURS["scout"]] * len(core.scouts))
        self._stamp(flat, "rover", [r.pos_m for r in core.rovers],
                    [COLOURS["rover_stuck" if r.stuck else "rover_done" if r.done else "rover"]
                     for r in core.rovers])
        self._draw_title(frame, core)
        return frame

    def _stamp(self, flat: np.ndarray, kind: str, points: list, colours: list) -> None:
        """Draw a marker of ``kind`` (outline, then fill) at each point [m] in every panel of
        the frame's pixels ``flat``."""
        if not points:
            return
        lay = self.layout
        h, w = lay.panel_shape
        xy = np.asarray(points, dtype=float).reshape(-1, 2)
        rows, cols = lay.panel_pixels(xy[:, 0], xy[:, 1])
        rows = np.floor(rows).astype(np.intp)[:, None]
        cols = np.floor(cols).astype(np.intp)[:, None]
        for (dy, dx), fill in zip(_STAMPS[kind], (False, True)):
            r, c = rows + dy, cols + dx  # (points, stamp pixels)
            keep = (r >= 0) & (r < h) & (c >= 0) & (c < w)
            idx = (self._in_frame + (r[keep] * lay.width + c[keep])).ravel()
            if fill:
                per_point = np.repeat(_pixels(np.asarray(colours, np.uint8)), keep.sum(axis=1))
                flat[idx] = np.tile(per_point, len(lay.panels))
            else:
                flat[idx] = _pixel(COLOURS["outline"])

    def _draw_title(self, frame: np.ndarray, core) -> None:
        lay = self.layout
        atlas = _glyph_atlas(14)
        states = []
        for name, r in zip(core.rover_names, core.rovers):
            state = "STUCK" if r.stuck else "done" if r.done else "driving"
            states.append(f"{name} {state} {r.goals_reached}/{len(r.goals_xy)} goals")
        text = (f"{core.field.name}   t = {core.t_s:.1f} s   step {core.cycle}   footsteps "
                f"{core.mapper.n_measurements}   " + "   ".join(states))
        r0, c0 = lay.title_origin
        chars = max(0, (lay.width - c0) // atlas.shape[2])
        pixels = _text_pixels(text[:chars], atlas)
        frame[r0:r0 + pixels.shape[0], c0:c0 + pixels.shape[1]] = pixels[..., None]


def _polyline_pixels(rows: np.ndarray, cols: np.ndarray, h: int, w: int
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Integer pixels (inside ``h × w``) along the polyline through float pixel coordinates
    ``(rows, cols)`` (k,), sampled at most half a pixel apart."""
    if len(rows) == 1:
        r, c = rows, cols
    else:
        dr, dc = np.diff(rows), np.diff(cols)
        n = np.maximum(np.ceil(2.0 * np.maximum(np.abs(dr), np.abs(dc))), 1).astype(np.intp)
        seg = np.repeat(np.arange(len(n)), n)
        frac = (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)) / np.repeat(n, n)
        r = np.append(rows[seg] + frac * dr[seg], rows[-1])
        c = np.append(cols[seg] + frac * dc[seg], cols[-1])
    ri = np.clip(np.floor(r), 0, h - 1).astype(np.intp)
    ci = np.clip(np.floor(c), 0, w - 1).astype(np.intp)
    return ri, ci


def _boundary_pixels(mask: np.ndarray, scale: int) -> tuple[np.ndarray, np.ndarray]:
    """Panel pixels ``(rows, cols)`` on the edge of the cells of ``mask`` (ny, nx) bool
    (upscaled by ``scale``, rows flipped so the top row is y max)."""
    up = np.repeat(np.repeat(mask[::-1], scale, axis=0), scale, axis=1)
    inner = up.copy()
    inner[1:] &= up[:-1]
    inner[:-1] &= up[1:]
    inner[:, 1:] &= up[:, :-1]
    inner[:, :-1] &= up[:, 1:]
    return np.nonzero(up & ~inner)


def _draw_background(lay: Layout) -> np.ndarray:
    """The static part of every frame: axes with metre ticks, titles, colour bars, legend."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.cm import ScalarMappable
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    dpi = 100.0
    H, W = lay.height, lay.width
    fig = Figure(figsize=(W / dpi, H / dpi), dpi=dpi, facecolor="white")
    canvas = FigureCanvasAgg(fig)
    h, w = lay.panel_shape
    xmin, xmax, ymin, ymax = lay.extent
    # The axes frame sits one pixel outside the panel, the limits widened to match, so the
    # map pixels (written later) cover the whole inside and the ticks stay exact.
    px_x, px_y = (xmax - xmin) / w, (ymax - ymin) / h
    first_col = min(c for _, c in lay.origins)
    for i, (panel, (r0, c0)) in enumerate(zip(lay.panels, lay.origins)):
        ax = fig.add_axes(((c0 - 1) / W, 1 - (r0 + h + 1) / H, (w + 2) / W, (h + 2) / H))
        ax.set_xlim(xmin - px_x, xmax + px_x)
        ax.set_ylim(ymin - px_y, ymax + px_y)
        ax.set_title(panel.title, fontsize=7, linespacing=1.0, pad=3)
        ax.tick_params(labelsize=6, length=2.5, pad=1.5)
        ax.set_facecolor("white")
        if c0 == first_col:
            ax.set_ylabel("y (m)", fontsize=7, labelpad=1)
        if not any(c == c0 and r > r0 for r, c in lay.origins[i + 1:]):  # none below
            ax.set_xlabel("x (m)", fontsize=7, labelpad=1)
        cax = fig.add_axes(((c0 + w + 6) / W, 1 - (r0 + h) / H, 9 / W, h / H))
        bar = fig.colorbar(ScalarMappable(norm=panel.table.norm(),
                                          cmap=panel.table.colormap()), cax=cax)
        bar.ax.tick_params(labelsize=6, length=2, pad=1)
        bar.set_label(panel.colourbar_label, fontsize=6, labelpad=1)
    rgb = lambda c: tuple(v / 255.0 for v in c)  # noqa: E731
    handles = [
        Line2D([], [], color=rgb(COLOURS["scout"]), marker="o", mec="k", lw=1, label="scout"),
        Line2D([], [], color=rgb(COLOURS["rover"]), marker="s", mec="k", lw=2, label="rover"),
        Line2D([], [], ls="", marker="s", mfc=rgb(COLOURS["rover_stuck"]), mec="k",
               label="rover stuck"),
        Line2D([], [], ls="", marker="s", mfc=rgb(COLOURS["rover_done"]), mec="k",
               label="rover done"),
        Line2D([], [], ls="", marker="D", mfc=rgb(COLOURS["goal"]), mec="k", label="goal"),
        Line2D([], [], ls="", marker="D", mfc=rgb(COLOURS["goal_reached"]), mec="k",
               label="goal reached"),
        Line2D([], [], color="k", lw=1, label="obstacle boundary"),
        Patch(facecolor=rgb(NO_DATA_RGB), edgecolor="k", lw=0.5, label="no data"),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=6.5,
               frameon=True, facecolor=(0.8, 0.8, 0.8), borderaxespad=0.2, handlelength=1.6,
               columnspacing=1.0)
    canvas.draw()
    buf = np.asarray(canvas.buffer_rgba())
    if buf.shape[:2] != (H, W):
        raise RuntimeError(f"background drawn at {buf.shape[:2]}, expected {(H, W)}")
    return np.ascontiguousarray(buf[..., :3])


# ------------------------------------------------------------------------------ env glue
def warn_no_render_mode(env_name: str) -> None:
    """Gymnasium's convention for ``render()`` without a render mode: a UserWarning, and the
    caller returns None."""
    warnings.warn(f"{env_name}.render() was called without a render mode; pass "
                  "render_mode='rgb_array' (or 'human') when making the environment",
                  UserWarning, stacklevel=3)


class SimTimeMetadata:
    """The ``metadata`` class attribute of an environment whose ``render_fps`` is its sim
    time, ``1 / dt_s`` of the instance's config (videos play in simulated time).

    Read on the class it is the static entries with the default config's rate; read on an
    instance that has its ``core``, a dict of the instance (created once, so edits to it
    stay), with ``render_fps = 1 / core.cfg.limits.dt_s``.

    Args:
        default_dt_s: the step of the default config [s] (the class-level rate).
        **static: the other entries (``render_modes``, ``name``, ...).
    """

    def __init__(self, default_dt_s: float, **static: Any) -> None:
        self.static = dict(static, render_fps=1.0 / default_dt_s)

    def __set_name__(self, owner: type, name: str) -> None:
        self._slot = f"_{name}_of_instance"

    def __get__(self, obj: Any, owner: type | None = None) -> dict:
        if obj is None:
            return self.static
        mine = obj.__dict__.get(self._slot)
        if mine is None:
            core = obj.__dict__.get("core")
            if core is None:  # inside the constructor, before the core exists
                return dict(self.static)
            mine = dict(self.static, render_fps=1.0 / core.cfg.limits.dt_s)
            obj.__dict__[self._slot] = mine
        return mine


def _display_available() -> bool:
    """Whether a window can open: on Linux an X or Wayland display (or an SDL driver the user
    chose), elsewhere always."""
    if not sys.platform.startswith("linux"):
        return True
    return any(os.environ.get(v) for v in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER"))


class _Window:
    """A window showing frames: pygame if installed, else an interactive matplotlib
    backend; ``kind`` is ``None`` where no window can open."""

    def __init__(self, title: str) -> None:
        self.title = title
        self.kind: str | None = None
        self._handle: Any = None
        if not _display_available():
            return
        try:
            os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
            import pygame  # noqa: F401

            self.kind = "pygame"
            return
        except ImportError:
            pass
        import matplotlib

        if matplotlib.get_backend().lower() not in {"agg", "cairo", "pdf", "pgf", "ps", "svg",
                                                    "template"}:
            self.kind = "matplotlib"

    def show(self, frame: np.ndarray, wait_s: float) -> None:
        """Show ``frame`` after ``wait_s`` seconds (the window's events keep running)."""
        if self.kind == "pygame":
            import pygame

            time.sleep(wait_s)
            h, w = frame.shape[:2]
            if self._handle is None or self._handle.get_size() != (w, h):
                pygame.display.init()
                self._handle = pygame.display.set_mode((w, h))
                pygame.display.set_caption(self.title)
            pygame.surfarray.blit_array(self._handle, frame.swapaxes(0, 1))
            pygame.display.flip()
            if any(e.type == pygame.QUIT for e in pygame.event.get()):
                self.close()
                self.kind = None  # closed by the user: stop showing
        elif self.kind == "matplotlib":
            import matplotlib.pyplot as plt

            if self._handle is None:
                fig = plt.figure(self.title, figsize=(frame.shape[1] / 100, frame.shape[0] / 100))
                ax = fig.add_axes((0, 0, 1, 1))
                ax.set_axis_off()
                self._handle = (fig, ax.imshow(frame))
                plt.show(block=False)
            else:
                self._handle[1].set_data(frame)
            self._handle[0].canvas.draw_idle()
            plt.pause(max(wait_s, 1e-3))

    def close(self) -> None:
        if self._handle is None:
            return
        if self.kind == "pygame":
            import pygame

            pygame.display.quit()
        elif self.kind == "matplotlib":
            import matplotlib.pyplot as plt

            plt.close(self._handle[0])
        self._handle = None


class Viewer:
    """An environment's rendering: frames for ``rgb_array``, a paced window for ``human``.

    Args:
        render_mode: ``"rgb_array"`` or ``"human"``.
        fps: the frame rate of ``human`` [1/s]: frames are shown at most this often (the
            environment's ``render_fps``, its sim time).
        title: the window title.
        panel_px: :class:`FrameRenderer`'s panel size.
    """

    def __init__(self, render_mode: str, fps: float, title: str = "lsrc_env",
                 panel_px: int = 240) -> None:
        if render_mode not in ("rgb_array", "human"):
            raise ValueError(f"render_mode must be 'rgb_array' or 'human', got {render_mode!r}")
        if not (math.isfinite(fps) and fps > 0):
            raise ValueError(f"fps must be finite and > 0, got {fps!r}")
        self.render_mode = render_mode
        self.fps = float(fps)
        self.title = title
        self.renderer = FrameRenderer(panel_px)
        self._window: _Window | None = None
        self._due_s = 0.0

    def __deepcopy__(self, memo: dict) -> Viewer:
        # A window cannot be copied; the copy opens its own when it first shows a frame.
        return Viewer(self.render_mode, self.fps, self.title, self.renderer.panel_px)

    def render(self, core) -> np.ndarray | None:
        """``rgb_array``: the frame (H, W, 3) uint8. ``human``: show it, at most ``fps``
        frames per wall-clock second, and return None."""
        if self.render_mode == "rgb_array":
            return self.renderer.render(core)
        if self._window is None:
            self._window = _Window(self.title)
            if self._window.kind is None:
                warnings.warn("render_mode='human' found no display (no DISPLAY or "
                              "WAYLAND_DISPLAY, or no pygame and a non-interactive matplotlib "
                              "backend): frames are not shown; use render_mode='rgb_array' "
                              "or `lsrc record` for a video", UserWarning, stacklevel=3)
        if self._window.kind is None:
            return None
        frame = self.renderer.render(core)
        now = time.perf_counter()
        wait = max(0.0, self._due_s - now)
        self._window.show(frame, wait)
        self._due_s = max(self._due_s, now) + 1.0 / self.fps
        return None

    def close(self) -> None:
        """Close the window, if one is open."""
        if self._window is not None:
            self._window.close()
            self._window = None
