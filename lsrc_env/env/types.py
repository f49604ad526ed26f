"""The state of one scout-rover episode, and the typed logs it keeps.

:class:`EpisodeState` is everything that changes during an episode (Jumanji style): the true
field, the team's maps, every agent's state, the clock and the random streams. The parts of
the environment (``generator``, ``dynamics``, ``belief``, ``observer``, ``reward``) are
configured once and act on it. Positions are metres in the world frame (x east, y north).

Logs are append-only tables with named columns (:class:`Log`): a rover's drive
(:class:`RoverLog`), a scout's walk (:class:`ScoutLog`) and the team's footsteps
(:class:`FootstepLog`). Rows are appended as tuples (cheap on the per-step path); read them
by column name (``log.column("slip")``, ``log.last("speed_mps")``) or as one dict of arrays
(``log.table()``).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

if TYPE_CHECKING:  # annotations only: the agents read EpisodeContext without the truth's types
    from lsrc_env.mapping.maps import MapGrid, StrengthMapper
    from lsrc_env.terrain.fields import RegolithField

__all__ = ["EpisodeContext", "EpisodeState", "FootstepLog", "Log", "RoverLog", "RoverState",
           "ScoutLog", "ScoutState"]


class Log:
    """An append-only table with named columns (subclasses name them in ``COLUMNS``).

    Attributes:
        rows: the rows, each a tuple of floats in ``COLUMNS`` order.
    """

    COLUMNS: ClassVar[tuple[str, ...]] = ()
    UNITS: ClassVar[dict[str, str]] = {}

    def __init__(self) -> None:
        self.rows: list[tuple] = []

    def append(self, *values: float) -> None:
        """Add one row (values in ``COLUMNS`` order)."""
        self.rows.append(values)

    def __len__(self) -> int:
        return len(self.rows)

    def _col(self, name: str) -> int:
        try:
            return self.COLUMNS.index(name)
        except ValueError:
            raise KeyError(f"no column {name!r} in {type(self).__name__}; columns are "
                           f"{list(self.COLUMNS)}") from None

    def last(self, name: str) -> float:
        """The last row's value of column ``name``.

        Raises:
            KeyError: unknown column. IndexError: the log is empty.
        """
        if not self.rows:
            raise IndexError(f"{type(self).__name__} is empty")
        return self.rows[-1][self._col(name)]

    def column(self, name: str) -> np.ndarray:
        """Column ``name`` as a float array (len(self),)."""
        j = self._col(name)
        return np.array([row[j] for row in self.rows], dtype=float)

    def table(self, after_s: float | None = None, from_s: float | None = None
              ) -> dict[str, np.ndarray]:
        """Every column as an array, ``{name: (T,)}``; with ``after_s`` only the rows whose
        time ``t_s`` is later than it, with ``from_s`` those at or after it [s]."""
        data = np.array(self.rows, dtype=float).reshape(len(self.rows), len(self.COLUMNS))
        t = data[:, self._col("t_s")] if (after_s, from_s) != (None, None) else None
        if after_s is not None:
            data, t = data[t > after_s], t[t > after_s]
        if from_s is not None:
            data = data[t >= from_s]
        return {name: data[:, j].copy() for j, name in enumerate(self.COLUMNS)}

    def __repr__(self) -> str:
        return f"{type(self).__name__}({len(self)} rows: {', '.join(self.COLUMNS)})"


class RoverLog(Log):
    """One row per step of a rover (and one at reset): where it was and what the ground did.

    Columns: ``t_s`` time [s], ``x_m``, ``y_m`` position after the step, ``speed_mps`` the
    speed it really made, ``slip`` in [0, 1] (1 = no progress) from the ground-truth physics,
    ``sinkage_m`` mean sinkage of its contacts and ``torque_nm`` drive torque per wheel (NaN
    where the truth model does not resolve them).
    """

    COLUMNS = ("t_s", "x_m", "y_m", "speed_mps", "slip", "sinkage_m", "torque_nm")
    UNITS = {"t_s": "s", "x_m": "m", "y_m": "m", "speed_mps": "m/s", "slip": "1",
             "sinkage_m": "m", "torque_nm": "N m"}


class ScoutLog(Log):
    """One row after each env step and each survey waypoint of a scout (and one at reset).

    Columns: ``t_s`` time [s], ``x_m``, ``y_m`` position, ``walked_m`` odometer,
    ``footsteps`` footsteps measured so far.
    """

    COLUMNS = ("t_s", "x_m", "y_m", "walked_m", "footsteps")
    UNITS = {"t_s": "s", "x_m": "m", "y_m": "m", "walked_m": "m", "footsteps": "1"}


class FootstepLog(Log):
    """One row per mapped footstep of the team, in mapping order.

    Columns: ``t_s`` time of the footstep [s], ``x_m``, ``y_m`` where the robot believes it
    stepped, ``alpha_ncm3`` the estimated strength α̂ [N/cm³], ``r2`` the fit's R², ``scout``
    the index of the scout that measured it.
    """

    COLUMNS = ("t_s", "x_m", "y_m", "alpha_ncm3", "r2", "scout")
    UNITS = {"t_s": "s", "x_m": "m", "y_m": "m", "alpha_ncm3": "N/cm³", "r2": "1",
             "scout": "index"}


@dataclass
class ScoutState:
    """One legged scout.

    Attributes:
        pos_m: (2,) position.
        budget_m: distance the scout may walk in the episode.
        step_length_m: distance between footsteps (the gait's step length).
        vel_mps: (2,) velocity of the last step.
        walked_m: distance walked so far.
        to_next_step_m: distance left to the next footstep (a measurement is taken there).
        footsteps: number of footsteps measured.
        done: budget spent (terminated).
        log: its :class:`ScoutLog`.
        position_error_m: (2,) the localisation error of its last footstep (believed − true).
        error_walked_m: the odometer at that footstep (the error decorrelates with time).
    """

    pos_m: np.ndarray
    budget_m: float
    step_length_m: float
    vel_mps: np.ndarray = field(default_factory=lambda: np.zeros(2))
    walked_m: float = 0.0
    to_next_step_m: float = 0.0
    footsteps: int = 0
    done: bool = False
    log: ScoutLog = field(default_factory=ScoutLog)
    position_error_m: np.ndarray = field(default_factory=lambda: np.zeros(2))
    error_walked_m: float = 0.0

    @property
    def trail_xy(self) -> np.ndarray:
        """(T, 2) the positions of :attr:`log`."""
        return np.array([row[1:3] for row in self.log.rows], dtype=float).reshape(-1, 2)


@dataclass
class RoverState:
    """One rover.

    Attributes:
        pos_m: (2,) position.
        goals_xy: (k, 2) goals in visiting order.
        vel_mps: (2,) actual velocity of the last step (what the true ground allowed).
        goal_idx: index of the current goal (== k when all are reached).
        stuck: immobilised (terminated).
        history: the last ``stuck_window_s / dt_s`` steps as rows (distance driven in m,
            commanded fraction of top speed as far as the field edge allows), for the
            immobilisation detector (a ``deque`` with ``maxlen``).
        log: its :class:`RoverLog`.
        max_slip: largest true slip experienced while commanded to move.
        path_length_m: distance driven so far.
        goal_times_s: time at which each goal was reached.
        prev_goal_dist_m: distance to the current goal after the last step (progress reward).
        heading_rad: direction of travel (x east = 0, counter-clockwise) [rad].
        contact: the ground-truth model's per-rover state (e.g. the sinkage of each contact),
            owned by the env's rover dynamics.
    """

    pos_m: np.ndarray
    goals_xy: np.ndarray
    vel_mps: np.ndarray = field(default_factory=lambda: np.zeros(2))
    goal_idx: int = 0
    stuck: bool = False
    history: deque = field(default_factory=lambda: deque(maxlen=20))
    log: RoverLog = field(default_factory=RoverLog)
    max_slip: float = 0.0
    path_length_m: float = 0.0
    goal_times_s: list = field(default_factory=list)
    prev_goal_dist_m: float = 0.0
    heading_rad: float = 0.0
    contact: Any = None

    @property
    def done(self) -> bool:
        return self.stuck or self.goal_idx >= len(self.goals_xy)

    @property
    def goals_reached(self) -> int:
        return self.goal_idx


@dataclass
class EpisodeState:
    """Everything that changes during one episode.

    Attributes:
        field: the TRUE regolith field (physics and scoring only; never handed to agents).
        grid: the map grid over the field's extent.
        mapper: the team's kriging maps (strength and fitness GPs).
        scouts: one :class:`ScoutState` per scout.
        rovers: one :class:`RoverState` per simulated rover (none for virtual rovers).
        routes_xy: per configured rover (simulated or virtual) its route, (k + 1, 2): start,
            then its goals.
        plans_xy: per configured rover the plan it follows, (m, 2), or None (the scouts'
            route layer reads it: :mod:`lsrc_env.env.routes`).
        sensor_key: the 64-bit key of the episode's counter-based footstep noise (nugget,
            packing, trace noise, localisation: :mod:`lsrc_env.random`).
        footsteps: the team's :class:`FootstepLog`.
        slope_deg: (ny, nx) surface inclination at the map cells (LiDAR, known before
            scouting).
        route_weight: (G,) per map cell its weight in the scout reward (1 + ``w_route`` near
            a rover's route: :func:`lsrc_env.env.reward.route_weights`); route_norm: the
            signal variance times their sum (the reward's 100 %).
        t_s: simulated time [s]; cycle: env steps taken.
    """

    field: RegolithField
    grid: MapGrid
    mapper: StrengthMapper
    scouts: list[ScoutState]
    rovers: list[RoverState]
    routes_xy: list[np.ndarray]
    sensor_key: int
    slope_deg: np.ndarray
    footsteps: FootstepLog = field(default_factory=FootstepLog)
    plans_xy: list = field(default_factory=list)
    route_weight: np.ndarray = field(default_factory=lambda: np.ones(0))
    route_norm: float = 1.0
    t_s: float = 0.0
    cycle: int = 0


@dataclass(frozen=True, eq=False)
class EpisodeContext:
    """What an agent knows when an episode starts (handed to ``Agent.reset``; never the truth).

    Attributes:
        config: the episode's :class:`~lsrc_env.config.EnvConfig` (public settings).
        maps: the agent's :class:`~lsrc_env.env.belief.EstimatedMaps` before the first step.
        seed: the episode seed (a randomised agent may draw from it), or None.
        max_step_m: the distance the agent covers in one step at full command [m].
        layout: its :class:`~lsrc_env.env.observer.ObservationLayout` (named blocks).
        routes_xy: the rovers' routes, each (k + 1, 2) metres: start, then its goals (the
            mission's task, not the ground).
    """

    config: Any
    maps: Any
    seed: int | None
    max_step_m: float
    layout: Any
    routes_xy: tuple = ()
