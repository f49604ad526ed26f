"""Frames of a scout-rover episode at video rate: numpy composition over a static background.

:class:`FrameRenderer` turns a :class:`~lsrc_env.env.core.ScoutRoverCore` into one
``(H, W, 3)`` uint8 RGB frame with a panel per layer: the TRUE strength (simulation only), the
estimated strength, the latent std, each configured rover's P(stuck) (one panel per rover,
its obstacle boundary in black), the science reward and the model fitness R². Every panel
shows the scouts' and rovers' trails and positions (a rover square turns red when it is
immobilised, green when it has reached every goal) and the goals (gold; green once reached).
A title line gives the scenario, time, step, footsteps and each rover's state.

How a frame is made (``docs/watching.md``; ``benchmarks/render_speed.py`` measures it):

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


@functools.cache
def _glyph_atlas_rgb(height_px: int) -> np.ndarray:
    """(95, height_px, w, 3) uint8: :func:`_glyph_atlas` as RGB (whole glyphs are copied)."""
    rgb = np.ascontiguousarray(np.repeat(_glyph_atlas(height_px)[..., None], 3, axis=-1))
    rgb.setflags(write=False)
    return rgb


def _text_pixels(text: str, atlas: np.ndarray) -> np.ndarray:
    """(h, len(text)·w, ...) image of ``text`` from ``atlas`` (95, h, w, ...), grey or RGB
    (unknown characters: ?)."""
    codes = np.frombuffer(text.encode("ascii", "replace"), dtype=np.uint8).astype(np.intp)
    codes -= _FIRST_GLYPH
    codes[(codes < 0) | (codes >= len(atlas))] = ord("?") - _FIRST_GLYPH
    glyphs = atlas[codes]  # (n, h, w, ...)
    return np.swapaxes(glyphs, 0, 1).reshape(atlas.shape[1], -1, *atlas.shape[3:])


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
#: Above this fraction of changed cells a map panel is redrawn whole, not cell by cell.
_DENSE_FRACTION = 0.25


def _pixels(rgb: np.ndarray) -> np.ndarray:
    """A C-contiguous (..., 3) uint8 array viewed as one 3-byte item per pixel, shape (...):
    fancy indexing then copies one item per pixel, many times faster than (k, 3) rows."""
    return rgb.view(_PIXEL)[..., 0]


def _pixel(colour: tuple[int, int, int]) -> np.ndarray:
    """One colour as a 3-byte pixel item."""
    return np.array(colour, dtype=np.uint8).view(_PIXEL)[0]


#: The overlay colours as pixel items (read per frame).
_PIXELS_OF = {c: _pixel(c) for c in COLOURS.values()}
_OUTLINE, _ROVER_TRAIL = _PIXELS_OF[COLOURS["outline"]], _PIXELS_OF[COLOURS["rover"]]


@dataclass(frozen=True)
class MapLayers:
    """The team's maps as displayed (frames, MCAP grids): NaN where there is no value.

    Attributes:
        mean, std: (ny, nx) kriging mean and latent std of α [N/cm³]; the mean is NaN
            everywhere while a running prior has no data.
        fitness: (ny, nx) model fitness R² in [0, 1].
        science: (ny, nx) science reward in [0, 1] (NaN without a mean).
        p_stuck: per configured rover, (ny, nx) P(stuck) (NaN without a mean).
        obstacle: per configured rover, (ny, nx) bool, what its planner avoids: the belief's
            obstacles (P(stuck) above ``risk.threshold`` or slopes above the rovers' limit,
            grown by ``risk.clearance_m``).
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
    data (observations must be finite); a display shows that there is no data instead. The
    obstacles are the belief's own (:attr:`~lsrc_env.env.belief.TeamBelief.risk`: P(stuck)
    over the threshold or too steep, grown by ``risk.clearance_m``), what the planners see.
    """
    mapper, belief = core.episode.mapper, core.belief
    mean, std = mapper.mean_map(), mapper.std_map()
    risk = belief.risk
    if np.isfinite(mean).all():
        science = belief.science_map()
        p_stuck = tuple(r.p_stuck for r in risk)
    else:
        mean = np.full_like(mean, np.nan)
        science = np.full_like(mean, np.nan)
        p_stuck = tuple(np.full_like(mean, np.nan) for _ in risk)
    return MapLayers(mean, std, mapper.fitness_map(), science, p_stuck,
                     tuple(r.obstacle for r in risk))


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
        fresh = self._update_trails(core)
        key = (id(core.episode.mapper), core.episode.mapper.n_measurements)
        if key != self._maps_key:
            self._update_layers(core)
            self._maps_key = key
        if len(fresh):
            self._paint_trails(fresh)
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
        grid = core.episode.grid
        # Cheap to compare: the grid, the scenario, the rovers and the std range.
        key = (grid.shape, grid.extent, core.episode.field.name, core.cfg.map.signal_var,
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
        ny, nx = lay.shape
        s = lay.scale
        # Index maps of a panel's flat pixel k = r·w + c: its map cell (rows from the top)
        # and its offset in the frame from the panel's origin; a cell's s × s pixels.
        r, c = np.divmod(np.arange(h * w), w)
        self._cell_of_pixel = (r // s) * nx + c // s
        self._frame_offset = r * lay.width + c
        self._origin = np.array([r0 * lay.width + c0 for r0, c0 in lay.origins], dtype=np.intp)
        block = (np.arange(s)[:, None] * w + np.arange(s)[None, :]).ravel()
        cr, cc = np.divmod(np.arange(ny * nx), nx)
        self._cell_pixels = (cr * s * w + cc * s)[:, None] + block  # (cells, s·s)
        self._stamp_offsets = {}
        for kind, parts in _STAMPS.items():
            self._stamp_offsets[kind] = [
                (dy, dx, (self._origin[:, None] + (dy * lay.width + dx)).ravel(),
                 int(max(np.abs(dy).max(), np.abs(dx).max()))) for dy, dx in parts]
        self._lut = [_pixels(p.table.lut) for p in lay.panels]
        self._lut_light = [_pixels(np.ascontiguousarray((p.table.lut >> 1) + 128))
                           for p in lay.panels]  # halfway to white, under the scouts' trails
        # Per panel: the colour-table index of every cell (the truth: of every pixel, the
        # field's nearest cell at the pixel centre, once); None until first drawn.
        self._indices: list[np.ndarray | None] = [None] * len(lay.panels)
        truth = lay.panel_index("truth")
        xmin, xmax, ymin, ymax = lay.extent
        x = xmin + (np.arange(w) + 0.5) * (xmax - xmin) / w
        y = ymax - (np.arange(h) + 0.5) * (ymax - ymin) / h
        iy, ix = core.episode.field.grid.cell_index(np.stack(np.broadcast_arrays(
            x[None, :], y[:, None]), axis=-1))
        self._truth = truth
        self._indices[truth] = lay.panels[truth].table.indices(
            core.episode.field.alpha_ncm3[iy, ix]).ravel()
        # Overlays as panel-pixel masks: each P(stuck) panel's obstacle boundary, the trails.
        self._obstacle: dict[int, np.ndarray] = {}
        self._boundary = [np.zeros(h * w, dtype=bool) if p.key == "p_stuck" else None
                          for p in lay.panels]
        self._trails = {kind: np.zeros(h * w, dtype=bool) for kind in ("scout", "rover")}
        self._rows_drawn: dict[tuple[str, int], int] = {}
        self._base = self._background.copy()  # the background with every panel painted
        self._base_flat = _pixels(self._base).reshape(-1)
        self._title: str | None = None
        self._repaint(truth, np.arange(h * w))
        self._maps_key = None
        self._episode = core.episode

    # ---------------------------------------------------------------- layers
    def _update_layers(self, core) -> None:
        """Recolour the cells whose colour changed and redraw the boundaries that moved."""
        lay = self.layout
        maps = map_layers(core)
        for p, panel in enumerate(lay.panels):
            if panel.key == "truth":
                continue
            values = maps.p_stuck[panel.rover] if panel.key == "p_stuck" else getattr(
                maps, panel.key)
            new = panel.table.indices(values[::-1]).ravel()  # row 0 is the top (y max)
            old = self._indices[p]
            changed = (np.arange(new.size) if old is None
                       else np.flatnonzero(new != old))
            self._indices[p] = new
            pixels = [self._cell_pixels[changed].ravel()]
            if panel.key == "p_stuck":
                mask = maps.obstacle[panel.rover]
                if not np.array_equal(mask, self._obstacle.get(p)):
                    self._obstacle[p] = mask.copy()
                    rows, cols = _boundary_pixels(mask, lay.scale)
                    edge = np.zeros_like(self._boundary[p])
                    edge[rows * lay.panel_shape[1] + cols] = True
                    pixels.append(np.flatnonzero(edge ^ self._boundary[p]))
                    self._boundary[p] = edge
            if len(changed) > _DENSE_FRACTION * new.size:
                self._write_panel(p)
            else:
                pixels = np.concatenate(pixels)
                if len(pixels):
                    self._repaint(p, pixels)

    def _write_panel(self, p: int) -> None:
        """Redraw all of map panel ``p``: its cells as ``s × s`` blocks (rows written by
        broadcasting, cheaper than a gather when most cells changed), then the overlays."""
        lay = self.layout
        ny, nx = lay.shape
        s = lay.scale
        h, w = lay.panel_shape
        r0, c0 = lay.origins[p]
        rows = self._lut[p][self._indices[p]].reshape(ny, nx).repeat(s, axis=1)  # (ny, w)
        region = _pixels(self._base)[r0:r0 + h, c0:c0 + w]
        for k in range(s):
            region[k::s] = rows
        overlays = [np.flatnonzero(self._trails["scout"]), np.flatnonzero(self._trails["rover"])]
        if self._boundary[p] is not None:
            overlays.append(np.flatnonzero(self._boundary[p]))
        self._repaint(p, np.concatenate(overlays))

    def _layer_indices(self, p: int, local: np.ndarray) -> np.ndarray:
        """Colour-table indices of panel ``p``'s layer at its pixels ``local``."""
        idx = self._indices[p]
        return idx[local] if p == self._truth else idx[self._cell_of_pixel[local]]

    def _repaint(self, p: int, local: np.ndarray) -> None:
        """Redraw panel ``p``'s pixels ``local`` (flat panel indices) in the base frame: the
        layer's colour, then its obstacle boundary, the scouts' trail (the layer lightened
        halfway to white) and the rovers' trail on top."""
        idx = self._layer_indices(p, local)
        colours = self._lut[p][idx]
        boundary = self._boundary[p]
        if boundary is not None:
            colours[boundary[local]] = _OUTLINE
        scout = self._trails["scout"][local]
        colours[scout] = self._lut_light[p][idx[scout]]
        colours[self._trails["rover"][local]] = _ROVER_TRAIL
        self._base_flat[self._origin[p] + self._frame_offset[local]] = colours

    def _paint_trails(self, local: np.ndarray) -> None:
        """Paint new trail pixels ``local`` (flat panel indices) into every panel: a trail
        covers the boundary, so only the layer's lightened colour (scouts) or the rovers'
        colour is needed."""
        on_rover = self._trails["rover"][local]
        rover, scout = local[on_rover], local[~on_rover]
        if len(rover):
            self._base_flat[(self._origin[:, None] + self._frame_offset[rover]).ravel()] = (
                _ROVER_TRAIL)
        if len(scout):
            offsets = self._frame_offset[scout]
            for p in range(len(self._origin)):
                self._base_flat[self._origin[p] + offsets] = self._lut_light[p][
                    self._layer_indices(p, scout)]

    # ---------------------------------------------------------------- trails
    def _update_trails(self, core) -> np.ndarray:
        """Rasterise the log rows added since the last frame into the trail masks; returns
        the panel pixels (flat ``r·w + c``) either trail gained."""
        lay = self.layout
        h, w = lay.panel_shape
        fresh = []
        for kind, agents in (("scout", core.episode.scouts), ("rover", core.episode.rovers)):
            starts, ends = [], []
            for i, agent in enumerate(agents):
                rows = agent.log.rows
                done = self._rows_drawn.get((kind, i), 0)
                if len(rows) == done:
                    continue
                # Segments from the last point drawn (if any) through the new rows; a lone
                # first point is a segment to itself.
                xy = [row[1:3] for row in rows[max(done - 1, 0):]]
                starts += xy[:-1] if len(xy) > 1 else xy
                ends += xy[1:] if len(xy) > 1 else xy
                self._rows_drawn[(kind, i)] = len(rows)
            if not starts:
                continue
            a, b = np.array(starts, dtype=float), np.array(ends, dtype=float)
            pr, pc = _segment_pixels(*lay.panel_pixels(a[:, 0], a[:, 1]),
                                     *lay.panel_pixels(b[:, 0], b[:, 1]), h, w)
            local = pr * w + pc
            if kind == "rover":  # two pixels wide: the rovers' tracks stand out
                local = np.concatenate([local, pr * w + np.minimum(pc + 1, w - 1)])
            local = local[~self._trails[kind][local]]  # repeats are harmless
            self._trails[kind][local] = True
            fresh.append(local)
        return np.concatenate(fresh) if fresh else np.empty(0, dtype=np.intp)

    # ---------------------------------------------------------------- composition
    def _compose(self, core) -> np.ndarray:
        self._draw_title(core)
        frame = self._base.copy()
        flat = _pixels(frame).reshape(-1)
        goals, goal_colours = [], []
        for i, route in enumerate(core.episode.routes_xy):  # routes of simulated and virtual rovers
            reached = core.episode.rovers[i].goals_reached if i < len(core.episode.rovers) else 0
            goals += list(route[1:])
            goal_colours += [COLOURS["goal_reached" if j < reached else "goal"]
                             for j in range(len(route) - 1)]
        self._stamp(flat, "goal", goals, goal_colours)
        self._stamp(flat, "scout", [s.pos_m for s in core.episode.scouts],
                    [COLOURS["scout"]] * len(core.episode.scouts))
        self._stamp(flat, "rover", [r.pos_m for r in core.episode.rovers],
                    [COLOURS["rover_stuck" if r.stuck else "rover_done" if r.done else "rover"]
                     for r in core.episode.rovers])
        return frame

    def _stamp(self, flat: np.ndarray, kind: str, points: list, colours: list) -> None:
        """Draw a marker of ``kind`` (outlines, then fills) at each point [m] in every panel
        of the frame's pixels ``flat``."""
        if not points:
            return
        lay = self.layout
        h, w = lay.panel_shape
        xmin, xmax, ymin, ymax = lay.extent
        sy, sx = h / (ymax - ymin), w / (xmax - xmin)  # as Layout.panel_pixels
        parts = self._stamp_offsets[kind]
        outlines, fills = [], []
        for (x, y), colour in zip(points, colours):
            r, c = math.floor((ymax - float(y)) * sy), math.floor((float(x) - xmin) * sx)
            for (dy, dx, offsets, reach), out in zip(parts, (outlines, fills)):
                if reach <= r < h - reach and reach <= c < w - reach:  # wholly inside
                    out.append((offsets + (r * lay.width + c), colour))
                else:  # clipped at the panel's edge
                    keep = (r + dy >= 0) & (r + dy < h) & (c + dx >= 0) & (c + dx < w)
                    at = (r + dy[keep]) * lay.width + (c + dx[keep])
                    out.append(((self._origin[:, None] + at).ravel(), colour))
        flat[np.concatenate([i for i, _ in outlines])] = _OUTLINE
        for idx, colour in fills:
            flat[idx] = _PIXELS_OF[colour]

    def _draw_title(self, core) -> None:
        """Write the title line into the base frame when its text changed (the whole line:
        the text padded with spaces to the frame's width)."""
        lay = self.layout
        atlas = _glyph_atlas_rgb(14)
        states = []
        for name, r in zip(core.rover_names, core.episode.rovers):
            state = "STUCK" if r.stuck else "done" if r.done else "driving"
            states.append(f"{name} {state} {r.goals_reached}/{len(r.goals_xy)} goals")
        ep = core.episode
        text = (f"{ep.field.name}   t = {ep.t_s:.1f} s   step {ep.cycle}   footsteps "
                f"{core.episode.mapper.n_measurements}   " + "   ".join(states))
        if text == self._title:
            return
        self._title = text
        r0, c0 = lay.title_origin
        chars = max(0, (lay.width - c0) // atlas.shape[2])
        rgb = _text_pixels(text[:chars].ljust(chars), atlas)
        self._base[r0:r0 + rgb.shape[0], c0:c0 + rgb.shape[1]] = rgb


def _segment_pixels(r0: np.ndarray, c0: np.ndarray, r1: np.ndarray, c1: np.ndarray, h: int,
                    w: int) -> tuple[np.ndarray, np.ndarray]:
    """Integer pixels (inside ``h × w``) along the segments from float pixel coordinates
    ``(r0, c0)`` to ``(r1, c1)`` (k,), sampled at most half a pixel apart, ends included."""
    dr, dc = r1 - r0, c1 - c0
    n = np.maximum(np.ceil(2.0 * np.maximum(np.abs(dr), np.abs(dc))), 1).astype(np.intp)
    seg = np.repeat(np.arange(len(n)), n)
    frac = (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)) / np.repeat(n, n)
    r = np.concatenate([r0[seg] + frac * dr[seg], r1])
    c = np.concatenate([c0[seg] + frac * dc[seg], c1])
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


@functools.lru_cache(maxsize=8)
def _draw_background(lay: Layout) -> np.ndarray:
    """The static part of every frame: axes with metre ticks, titles, colour bars, legend
    (read-only; drawn once per layout in a process: another env of the same layout reuses
    it)."""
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
    background = np.ascontiguousarray(buf[..., :3])
    background.setflags(write=False)
    return background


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
