"""Observations and the global state, with a named layout of every block.

Every entry comes from the scout-built maps (:class:`~lsrc_env.env.belief.TeamBelief`) and
the agents' own kinematics; none from the true field. Layouts (all float32 in [-1, 1]):

- scout: ``x, y, vx, vy, budget_left``, then four k×k egocentric map windows;
- rover: ``x, y, vx, vy, goal_dx, goal_dy, goals_left``, then the same windows with its own
  P(stuck) in the fourth;
- state: per agent ``x, y, vx, vy, alive``, then the four map channels at map resolution.

With ``observation.layout: shared`` every agent has one layout instead, so that one policy
can serve scouts and rovers (parameter sharing) and no index means two things:
``is_scout, is_rover`` (a one-hot role flag), ``x, y, vx, vy, budget_left, goal_dx,
goal_dy, goals_left`` (the union of the role headers, 0 where the agent's role has no such
value: ``budget_left`` for rovers, the goal entries for scouts), then the same windows.

With ``observation.route_aware`` a scout's header gains :data:`ROUTE_HEAD` (``route_dx,
route_dy``: the offset to the nearest unmapped cell of a rover route; ``scout_dx, scout_dy``
and ``rover_dx, rover_dy``: to the nearest other scout and the nearest rover, a virtual
rover at its start; each by the field diagonal, 0 when there is none) after its own, and its
windows a fifth, ``map/route`` (:mod:`lsrc_env.env.routes`: the std channel inside the
corridor of the rovers' current routes, 0 elsewhere and outside the field). In the shared
layout every agent has these blocks, 0 for a rover. Rovers' per-role layout is unchanged.

With ``observation.rover_guide`` a rover's header gains :data:`~lsrc_env.env.guides.GUIDE_HEAD`
(``guide_dx, guide_dy``: the offset to a point ahead on a grid plan to its current goal on
its estimated maps; ``guide_clear``: whether that plan avoids its obstacles;
:mod:`lsrc_env.env.guides`) after its own header, before any route blocks; in the shared
layout every agent has them, 0 for a scout.

With ``observation.rover_approach_m`` (a distance A [m]) a rover's header gains
:data:`APPROACH_HEAD` after those: ``near_dx, near_dy``, the goal offset by max(distance, A)
(a unit vector farther than A, in proportion inside it, so the last metres are as legible as
the first; by the field diagonal they are a few hundredths), and with the guide also
``guide_ux, guide_uy``, the guide offset by max(its length, the look-ahead). In the shared
layout every agent has them, 0 for a scout.

Positions are normalised by the field half-extent, velocities by the agent's top speed, goal
vectors by the field diagonal (the approach entries as above). Windows are channel-major
(``mean``: log10 α over [-2, 2] onto [-1, 1]; ``std``: latent std / √C; ``fitness``: R²;
``p_stuck``), centred on the agent's map cell; outside the field they read the prior
strength, full uncertainty, fitness 1 and P(stuck) 1. :meth:`Observer.layout` names each
block and its slice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lsrc_env.env.belief import MAP_CHANNELS, N_MAP_CHANNELS, TeamBelief
from lsrc_env.env.guides import GUIDE_HEAD, RoverGuides
from lsrc_env.env.routes import RouteLayer
from lsrc_env.env.types import EpisodeState
from lsrc_env.geometry import UniformGrid

__all__ = ["APPROACH_HEAD", "GUIDE_UNIT_HEAD", "LAYOUTS", "ROUTE_HEAD", "ObsBlock",
           "ObservationLayout", "Observer"]

SCOUT_HEAD = ("x", "y", "vx", "vy", "budget_left")
ROVER_HEAD = ("x", "y", "vx", "vy", "goal_dx", "goal_dy", "goals_left")
#: The shared layout's header: the role flag, then the union of the role headers.
SHARED_HEAD = ("is_scout", "is_rover", "x", "y", "vx", "vy", "budget_left", "goal_dx",
               "goal_dy", "goals_left")
#: What ``observation.route_aware`` adds to a scout's header.
ROUTE_HEAD = ("route_dx", "route_dy", "scout_dx", "scout_dy", "rover_dx", "rover_dy")
#: What ``observation.rover_approach_m`` adds to a rover's header (module docstring) ...
APPROACH_HEAD = ("near_dx", "near_dy")
#: ... and, with the guide, after those.
GUIDE_UNIT_HEAD = ("guide_ux", "guide_uy")
#: Observation layouts (``observation.layout`` of the config).
LAYOUTS = ("per_role", "shared")
_HEAD_DOC = {
    "x": "x position / field half-width (centred)",
    "y": "y position / field half-height (centred)",
    "vx": "x velocity / top speed", "vy": "y velocity / top speed",
    "budget_left": "1 - walked / walking budget",
    "goal_dx": "current goal x offset / field diagonal",
    "goal_dy": "current goal y offset / field diagonal",
    "goals_left": "1 - goals reached / goals",
    "alive": "1 while the agent acts",
    "is_scout": "1 for a scout, 0 for a rover", "is_rover": "1 for a rover, 0 for a scout",
    "route_dx": "nearest unmapped route cell x offset / field diagonal (0: none)",
    "route_dy": "nearest unmapped route cell y offset / field diagonal (0: none)",
    "scout_dx": "nearest other scout x offset / field diagonal (0: none)",
    "scout_dy": "nearest other scout y offset / field diagonal (0: none)",
    "rover_dx": "nearest rover x offset / field diagonal (0: none)",
    "rover_dy": "nearest rover y offset / field diagonal (0: none)",
    "guide_dx": "guide point (ahead on the rover's plan) x offset / field diagonal",
    "guide_dy": "guide point (ahead on the rover's plan) y offset / field diagonal",
    "guide_clear": "1: the rover's plan avoids its obstacles; 0: it crosses them, or done",
    "near_dx": "current goal x offset / max(distance, rover_approach_m) (0: none)",
    "near_dy": "current goal y offset / max(distance, rover_approach_m) (0: none)",
    "guide_ux": "guide point x offset / max(its distance, guide_lookahead_m)",
    "guide_uy": "guide point y offset / max(its distance, guide_lookahead_m)",
}
_ROUTE_DOC = "estimated std / sqrt(signal variance) in the rovers' route corridor, else 0"
#: What the shared layout holds where an agent's role has no such value.
_SHARED_ONLY = {"budget_left": "rover: 0", "goal_dx": "scout: 0", "goal_dy": "scout: 0",
                "goals_left": "scout: 0"}
_MAP_DOC = {
    "mean": "estimated strength: log10 α over [-2, 2] onto [-1, 1]",
    "std": "latent std / sqrt(signal variance), clipped to 1",
    "fitness": "estimated model fitness R²",
    "p_stuck": "estimated P(stuck) (own rover; scouts and state: worst rover)",
}


@dataclass(frozen=True)
class ObsBlock:
    """One named block of an observation or state vector.

    Attributes:
        name: e.g. ``"x"``, ``"map/mean"``, ``"rover_0/vx"``.
        start, stop: its slice of the vector.
        shape: the block's shape (``()`` for a scalar, ``(k, k)`` for a window).
        description: what it holds and how it is normalised.
    """

    name: str
    start: int
    stop: int
    shape: tuple[int, ...]
    description: str

    @property
    def slice(self) -> slice:
        return slice(self.start, self.stop)


@dataclass(frozen=True)
class ObservationLayout:
    """The named blocks of a vector, in order; ``layout["map/mean"]`` is that block's slice.

    Attributes:
        blocks: the blocks, contiguous from 0 to :attr:`size`.
    """

    blocks: tuple[ObsBlock, ...]

    @property
    def size(self) -> int:
        return self.blocks[-1].stop if self.blocks else 0

    @property
    def names(self) -> list[str]:
        return [b.name for b in self.blocks]

    def __getitem__(self, name: str) -> slice:
        for b in self.blocks:
            if b.name == name:
                return b.slice
        raise KeyError(f"no block {name!r}; blocks are {self.names}")

    def split(self, vector: np.ndarray) -> dict[str, np.ndarray]:
        """``{name: value}`` of a vector of this layout (scalars as 0-d arrays, windows
        reshaped)."""
        v = np.asarray(vector)
        if v.shape != (self.size,):
            raise ValueError(f"vector must have shape ({self.size},), got {v.shape}")
        return {b.name: v[b.slice].reshape(b.shape) for b in self.blocks}

    @classmethod
    def build(cls, parts: list[tuple[str, tuple[int, ...], str]]) -> ObservationLayout:
        blocks, start = [], 0
        for name, shape, doc in parts:
            stop = start + math.prod(shape)
            blocks.append(ObsBlock(name, start, stop, shape, doc))
            start = stop
        return cls(tuple(blocks))


class Observer:
    """Builds observations and the state from an episode (module docstring).

    Args:
        window_cells: k, the side of the map windows (odd).
        scout_speeds_mps: each scout's top speed; rover_speeds_mps: each rover's.
        rover_risk_index: per rover, the index of its critical strength among the distinct
            ones (:attr:`TeamBelief.critical_alpha`); scouts read the worst of them.
        layout: ``"per_role"`` (scout and rover headers differ) or ``"shared"`` (one header
            with a role flag for every agent; module docstring).
        route_aware: add the route blocks to the scouts' observations (module docstring).
        route_corridor_m, route_unmapped_std: the route layer's corridor half-width [m] and
            unmapped threshold (:class:`~lsrc_env.env.routes.RouteLayer`).
        rover_guide: add the guide entries to the rovers' observations (module docstring);
            guide_lookahead_m, guide_replan_s: their look-ahead along the plan [m] and the
            time between plans [s] (:class:`~lsrc_env.env.guides.RoverGuides`).
        rover_approach_m: add the approach entries to the rovers' observations, with this
            approach distance [m] (module docstring); None: none.

    Raises:
        ValueError: an unknown ``layout``, or a route corridor or threshold, or a guide
            look-ahead or re-plan interval, or an approach distance, out of range.
    """

    def __init__(self, window_cells: int, scout_speeds_mps: list[float],
                 rover_speeds_mps: list[float], rover_risk_index: list[int],
                 layout: str = "per_role", route_aware: bool = False,
                 route_corridor_m: float = 1.0, route_unmapped_std: float = 0.5,
                 rover_guide: bool = False, guide_lookahead_m: float = 1.0,
                 guide_replan_s: float = 5.0, rover_approach_m: float | None = None) -> None:
        if layout not in LAYOUTS:
            raise ValueError(f"observation layout must be one of {list(LAYOUTS)}, got "
                             f"{layout!r}")
        if rover_approach_m is not None and not (math.isfinite(rover_approach_m)
                                                 and rover_approach_m > 0):
            raise ValueError(f"rover_approach_m must be a finite number > 0 or None, got "
                             f"{rover_approach_m!r}")
        self.approach_m = None if rover_approach_m is None else float(rover_approach_m)
        self.route_aware = bool(route_aware)
        self.routes = (RouteLayer(window_cells, route_corridor_m, route_unmapped_std)
                       if self.route_aware else None)
        self.guides = (RoverGuides(len(rover_speeds_mps), guide_lookahead_m, guide_replan_s)
                       if rover_guide else None)
        self.layout_mode = layout
        self.shared = layout == "shared"
        self.window = window_cells
        self.scout_speeds = scout_speeds_mps
        self.rover_speeds = rover_speeds_mps
        self.rover_risk_index = rover_risk_index
        self._norm = (0.0, 1.0, 0.0, 1.0, 1.0)
        self.cells: UniformGrid | None = None

    def reset(self, state: EpisodeState) -> None:
        """Take the episode's map grid (cell lookup) and field extent (normalisation:
        centre, half-extent, diagonal)."""
        self.cells: UniformGrid = state.grid
        xmin, xmax, ymin, ymax = state.field.extent
        self._norm = (0.5 * (xmin + xmax), 0.5 * (xmax - xmin), 0.5 * (ymin + ymax),
                      0.5 * (ymax - ymin), math.hypot(xmax - xmin, ymax - ymin))
        if self.routes is not None:
            self.routes.reset(state)
        if self.guides is not None:
            self.guides.reset(state)

    # ------------------------------------------------------------------ layouts
    def layout(self, scout: bool) -> ObservationLayout:
        """The layout of a scout's (``scout``) or a rover's observation (in the shared
        layout the same for both)."""
        k = self.window
        if self.shared:
            head = [(h, (), _HEAD_DOC[h] + (f" ({_SHARED_ONLY[h]})" if h in _SHARED_ONLY
                                            else "")) for h in SHARED_HEAD]
        else:
            head = [(h, (), _HEAD_DOC[h]) for h in (SCOUT_HEAD if scout else ROVER_HEAD)]
        if self._guided(scout):
            note = " (scout: 0)" if self.shared else ""
            head += [(h, (), _HEAD_DOC[h] + note) for h in GUIDE_HEAD]
        if self._approached(scout):
            note = " (scout: 0)" if self.shared else ""
            head += [(h, (), _HEAD_DOC[h] + note) for h in self._approach_head()]
        routed = self._routed(scout)
        if routed:
            note = " (rover: 0)" if self.shared else ""
            head += [(h, (), _HEAD_DOC[h] + note) for h in ROUTE_HEAD]
        windows = [(f"map/{c}", (k, k), _MAP_DOC[c]) for c in MAP_CHANNELS]
        if routed:
            windows.append(("map/route", (k, k), _ROUTE_DOC
                            + (" (rover: 0)" if self.shared else "")))
        return ObservationLayout.build(head + windows)

    def _guided(self, scout: bool) -> bool:
        """Whether a scout's (``scout``) or a rover's observation has the guide entries."""
        return self.guides is not None and (not scout or self.shared)

    def _approached(self, scout: bool) -> bool:
        """Whether a scout's (``scout``) or a rover's observation has the approach entries."""
        return self.approach_m is not None and (not scout or self.shared)

    def _approach_head(self) -> tuple[str, ...]:
        """The approach entries' names (with the guide's unit vector when guided)."""
        return APPROACH_HEAD + (GUIDE_UNIT_HEAD if self.guides is not None else ())

    def _routed(self, scout: bool) -> bool:
        """Whether a scout's (``scout``) or a rover's observation has the route blocks."""
        return self.route_aware and (scout or self.shared)

    def state_layout(self, agents: list[str], grid_shape: tuple[int, int]
                     ) -> ObservationLayout:
        """The layout of the global state for ``agents`` (scouts first, then rovers)."""
        per_agent = ("x", "y", "vx", "vy", "alive")
        route = [("map/route", grid_shape, _ROUTE_DOC)] if self.route_aware else []
        return ObservationLayout.build(
            [(f"{a}/{h}", (), _HEAD_DOC[h]) for a in agents for h in per_agent]
            + [(f"map/{c}", grid_shape, _MAP_DOC[c]) for c in MAP_CHANNELS] + route)

    def state_size(self, n_agents: int, grid_shape: tuple[int, int]) -> int:
        """Length of the global state (:meth:`state_layout`)."""
        ny, nx = grid_shape
        return 5 * n_agents + (N_MAP_CHANNELS + self.route_aware) * ny * nx

    def obs_size(self, scout: bool) -> int:
        """Length of a scout's (``scout``) or a rover's observation vector."""
        head = len(SHARED_HEAD if self.shared else SCOUT_HEAD if scout else ROVER_HEAD)
        head += len(GUIDE_HEAD) * self._guided(scout)
        head += len(self._approach_head()) * self._approached(scout)
        if self._routed(scout):
            return head + len(ROUTE_HEAD) + (N_MAP_CHANNELS + 1) * self.window**2
        return head + N_MAP_CHANNELS * self.window**2

    # ------------------------------------------------------------------ vectors
    def observe(self, state: EpisodeState, belief: TeamBelief, scout: bool, i: int,
                out: np.ndarray | None = None) -> np.ndarray:
        """Observation of scout or rover ``i`` (float32, every entry in [-1, 1]).

        ``out``: a float32 array of :meth:`obs_size` to fill (e.g. a row of a batch buffer)
        instead of a new one; it is returned.
        """
        cx, sx, cy, sy, diag = self._norm
        k = self.window
        if scout:
            s = state.scouts[i]
            vmax = self.scout_speeds[i]
            px, py = s.pos_m.tolist()
            vx, vy = s.vel_mps.tolist()
            head = [(px - cx) / sx, (py - cy) / sy, vx / vmax, vy / vmax,
                    1.0 - s.walked_m / s.budget_m]
            if self.shared:
                head = [1.0, 0.0, *head, 0.0, 0.0, 0.0]
            risks = range(len(belief.critical_alpha))  # the worst rover's risk
        else:
            r = state.rovers[i]
            vmax = self.rover_speeds[i]
            px, py = r.pos_m.tolist()
            vx, vy = r.vel_mps.tolist()
            gx = gy = 0.0  # the goal offset [m]
            if r.goal_idx < len(r.goals_xy):
                gx, gy = r.goals_xy[r.goal_idx].tolist()
                gx, gy = gx - px, gy - py
            head = [(px - cx) / sx, (py - cy) / sy, vx / vmax, vy / vmax, gx / diag,
                    gy / diag, 1.0 - r.goal_idx / max(len(r.goals_xy), 1)]
            if self.shared:
                head = [0.0, 1.0, *head[:4], 0.0, *head[4:]]
            risks = (self.rover_risk_index[i],)
        guided = self._guided(scout)
        if guided:
            ox, oy, clear = (self.guides.offset(state, belief, i) if not scout
                             else (0.0, 0.0, 0.0))  # the guide point's offset [m]
            head += [ox / diag, oy / diag, clear]
        if self._approached(scout):
            if scout:
                head += [0.0] * len(self._approach_head())
            else:
                near = max(math.hypot(gx, gy), self.approach_m)
                head += [gx / near, gy / near]
                if guided:
                    ahead = max(math.hypot(ox, oy), self.guides.lookahead_m)
                    head += [ox / ahead, oy / ahead]
        routed = self._routed(scout)
        if routed:
            head += (self._route_head(state, belief, i, px, py, diag) if scout
                     else [0.0] * len(ROUTE_HEAD))
        iy, ix = self.cells.cell_of(px, py)
        size = len(head) + (N_MAP_CHANNELS + routed) * k * k
        if out is None:
            out = np.empty(size, dtype=np.float32)
        elif out.shape != (size,) or out.dtype != np.float32:
            raise ValueError(f"out must be a float32 array of shape ({size},), got "
                             f"{out.dtype} {out.shape}")
        # Clipping in float64 and then rounding to float32 is rounding and then clipping (±1
        # are float32 numbers), so the list is clipped in Python.
        out[:len(head)] = [min(max(h, -1.0), 1.0) for h in head]
        # Window k×k centred on the agent's cell: the layers are padded by k // 2.
        win = out[len(head):len(head) + N_MAP_CHANNELS * k * k].reshape(N_MAP_CHANNELS, k, k)
        belief.sync_window(iy, ix)
        win[:] = belief.padded[:, iy:iy + k, ix:ix + k]
        if routed:
            route = out[len(head) + N_MAP_CHANNELS * k * k:].reshape(k, k)
            route[:] = self.routes.window_at(iy, ix) if scout else 0.0
        if len(risks) == 1:
            win[3] = belief.risk_window(risks[0], iy, ix)
        elif risks:  # rounding to float32 commutes with max
            win[3] = np.max([belief.risk_window(u, iy, ix) for u in risks], axis=0)
        return out

    def _route_head(self, state: EpisodeState, belief: TeamBelief, i: int, px: float,
                    py: float, diag: float) -> list[float]:
        """Scout ``i``'s :data:`ROUTE_HEAD` entries at ``(px, py)`` (unclipped)."""
        self.routes.update(state, belief)
        head = list(self.routes.nearest_unmapped(px, py) or (0.0, 0.0))
        for others in ([s.pos_m for j, s in enumerate(state.scouts) if j != i],
                       [r.pos_m for r in state.rovers] if state.rovers
                       else [route[0] for route in state.routes_xy]):
            if others:
                d = np.asarray(others, dtype=float) - (px, py)
                j = int(np.argmin(np.einsum("ij,ij->i", d, d)))
                head += [float(d[j, 0]), float(d[j, 1])]
            else:
                head += [0.0, 0.0]
        return [v / diag for v in head]

    def state(self, state: EpisodeState, belief: TeamBelief) -> np.ndarray:
        """Global view for centralised critics (:meth:`state_layout`)."""
        cx, sx, cy, sy, _ = self._norm
        rows = []
        for i, s in enumerate(state.scouts):
            v = self.scout_speeds[i]
            rows += [(s.pos_m[0] - cx) / sx, (s.pos_m[1] - cy) / sy, s.vel_mps[0] / v,
                     s.vel_mps[1] / v, float(not s.done)]
        for i, r in enumerate(state.rovers):
            v = self.rover_speeds[i]
            rows += [(r.pos_m[0] - cx) / sx, (r.pos_m[1] - cy) / sy, r.vel_mps[0] / v,
                     r.vel_mps[1] / v, float(not r.done)]
        parts = [np.clip(np.asarray(rows, dtype=np.float32), -1, 1), belief.state_maps().ravel()]
        if self.routes is not None:  # the route channel over the whole map
            self.routes.update(state, belief)
            parts.append(self.routes.grid().ravel())
        return np.concatenate(parts).astype(np.float32)
