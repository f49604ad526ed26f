"""Mutable per-agent state of a scout-rover episode (positions in metres, world frame)."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np


@dataclass
class ScoutState:
    """One legged scout.

    Attributes:
        pos_m: (2,) position.
        vel_mps: (2,) velocity of the last step.
        walked_m: distance walked so far.
        budget_m: distance the scout may walk in the episode.
        step_length_m: distance between footsteps (the gait's step length).
        to_next_step_m: distance left to the next footstep (a measurement is taken there).
        footsteps: number of footsteps measured.
        done: budget spent (terminated).
        trail_xy: positions after each env step and each survey waypoint (for plots).
    """

    pos_m: np.ndarray
    budget_m: float
    step_length_m: float
    vel_mps: np.ndarray = field(default_factory=lambda: np.zeros(2))
    walked_m: float = 0.0
    to_next_step_m: float = 0.0
    footsteps: int = 0
    done: bool = False
    trail_xy: list = field(default_factory=list)


@dataclass
class RoverState:
    """One rover.

    Attributes:
        pos_m: (2,) position.
        vel_mps: (2,) actual velocity of the last step (command reduced by the true slip).
        goals_xy: (k, 2) goals in visiting order.
        goal_idx: index of the current goal (== k when all are reached).
        stuck: immobilised (terminated).
        history: the last ``stuck_window_s / dt_s`` steps as rows (distance driven in m,
            commanded fraction of top speed as far as the field edge allows), for the
            immobilisation detector (a ``deque`` with ``maxlen``).
        trail: per-step rows (time_s, x, y, speed_mps, slip) for plots and scores; slip is
            the model's slip at the TRUE strength.
        max_slip: largest true slip experienced while commanded to move.
        path_length_m: distance driven so far.
        goal_times_s: time at which each goal was reached.
    """

    pos_m: np.ndarray
    goals_xy: np.ndarray
    vel_mps: np.ndarray = field(default_factory=lambda: np.zeros(2))
    goal_idx: int = 0
    stuck: bool = False
    history: deque = field(default_factory=lambda: deque(maxlen=20))
    trail: list = field(default_factory=list)
    max_slip: float = 0.0
    path_length_m: float = 0.0
    goal_times_s: list = field(default_factory=list)

    @property
    def done(self) -> bool:
        return self.stuck or self.goal_idx >= len(self.goals_xy)

    @property
    def goals_reached(self) -> int:
        return self.goal_idx
