"""Artificial potential-field planner (paper, Methods; SPEC §7).

The thresholded risk map becomes obstacle polygons. Each obstacle repels the rover with
F_rep = k_rep / D² · n̂ from its closest boundary point; the current goal attracts it with
F_att = k_att (p_goal − p). The rover is a unit point mass: the summed force is clamped to
the acceleration limit, integrated into the velocity, the speed clamped, and the velocity
integrated into the position, every dt. Goals are taken one at a time in the given order.

Two additions to the paper's law keep the rover out of obstacles (see ``docs/physics/
planning.md`` for the measurements): the attraction is saturated at the acceleration limit
(which leaves free-space motion unchanged), and D is measured from a margin equal to the
stopping distance v_max²/(2 a_max) around each obstacle. Both can be switched off.

Potential fields have local minima and oscillate between close obstacles (Koren &
Borenstein 1991). A stall is declared when the distance to the current goal has not
shrunk by ``stall_progress_m`` for ``stall_window_s``: this covers a rover at rest in a
trap, one oscillating in a narrow gap and one orbiting a goal it cannot settle on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lsrc_env.planning.base import Path, Planner, PlanningMaps, check_positive, register_planner
from lsrc_env.planning.obstacles import ObstacleSet

__all__ = ["PotentialFieldPlanner"]


@register_planner("potential_field")
@dataclass(frozen=True)
class PotentialFieldPlanner(Planner):
    """Potential-field planner with the paper's parameters as defaults.

    Args:
        k_rep: repulsion gain [m³/s²] (paper: 0.1).
        k_att: attraction gain [1/s²] (paper: 1).
        max_speed_mps: speed limit (paper: 1 m/s).
        max_accel_mps2: acceleration limit (paper: 1 m/s²).
        dt_s: integration step (paper: 0.01 s).
        goal_tolerance_m: a goal counts as reached within this distance [m].
        saturate_attraction: clamp |F_att| to ``max_accel_mps2`` before adding the
            repulsion. The summed force is clamped to that limit anyway, so free-space
            motion is unchanged; but with the paper's unbounded k_att (p_goal − p) a goal
            d metres away drowns the repulsion until D < sqrt(k_rep / (k_att d)) (0.1 m at
            d = 10 m), too late for the rover to stop. False gives the paper's law.
        margin_m: D is measured from a boundary this much outside each obstacle [m] (n̂
            still from the true boundary, so inside the margin it points away from the
            obstacle). None (default) uses the stopping distance from full speed,
            max_speed² / (2 max_accel) = 0.5 m with the paper's limits: the rover can then
            brake to rest inside the margin. 0 gives the paper's geometry.
        influence_m: obstacles with D greater than this do not repel [m]; None (default,
            as in the paper) lets every obstacle repel.
        min_distance_m: floor on D [m] (on or inside the margin, and for a rover inside
            an obstacle, which is pushed toward the nearest boundary point).
        stall_window_s: stall when no progress for this long [s].
        stall_progress_m: progress toward the current goal that resets the stall clock [m].
        time_limit_s: the path ends (not stalled, ``info["reason"] == "time_limit"``) after
            this much simulated time [s].
        keep_in_map: the map's edges repel like obstacle boundaries (same law and margin):
            beyond the scouted map nothing is known, so it is treated as impassable (the
            environment's observations read P(stuck) = 1 there). False lets the path leave.

    The path's ``info`` holds ``reason`` ("complete", "stall" or "time_limit"),
    ``n_obstacles`` and ``stall_goal`` (index of the goal it stalled on, or None).
    """

    k_rep: float = 0.1
    k_att: float = 1.0
    max_speed_mps: float = 1.0
    max_accel_mps2: float = 1.0
    dt_s: float = 0.01
    goal_tolerance_m: float = 0.25
    saturate_attraction: bool = True
    margin_m: float | None = None
    influence_m: float | None = None
    min_distance_m: float = 1e-3
    stall_window_s: float = 10.0
    stall_progress_m: float = 0.1
    time_limit_s: float = 600.0
    keep_in_map: bool = True

    def __post_init__(self) -> None:
        check_positive(k_rep=self.k_rep, k_att=self.k_att, max_speed_mps=self.max_speed_mps,
                       max_accel_mps2=self.max_accel_mps2, dt_s=self.dt_s,
                       goal_tolerance_m=self.goal_tolerance_m,
                       min_distance_m=self.min_distance_m, stall_window_s=self.stall_window_s,
                       stall_progress_m=self.stall_progress_m, time_limit_s=self.time_limit_s)
        if self.influence_m is not None:
            check_positive(influence_m=self.influence_m)
        if self.margin_m is not None and not (math.isfinite(self.margin_m)
                                              and self.margin_m >= 0):
            raise ValueError(f"margin_m must be None or a finite number >= 0, got "
                             f"{self.margin_m!r}")

    @property
    def effective_margin_m(self) -> float:
        """The margin in use [m]: ``margin_m``, or the stopping distance if that is None."""
        if self.margin_m is None:
            return self.max_speed_mps**2 / (2.0 * self.max_accel_mps2)
        return self.margin_m

    def _plan(self, start_xy: np.ndarray, goals_xy: np.ndarray, maps: PlanningMaps) -> Path:
        return self.simulate(start_xy, goals_xy, ObstacleSet.from_maps(maps, self.min_distance_m),
                             bounds=maps.extent if self.keep_in_map else None)

    def repulsion(self, xy: np.ndarray, obstacles: ObstacleSet) -> np.ndarray:
        """Total repulsive force (..., 2) [m/s² per unit mass] at points (..., 2) [m]."""
        distance, normal, _ = obstacles.closest_boundary(xy, self.effective_margin_m)
        gain = self.k_rep / distance**2
        if self.influence_m is not None:
            gain = np.where(distance <= self.influence_m, gain, 0.0)
        return np.sum(gain[..., None] * normal, axis=-2)

    def edge_repulsion(self, px: float, py: float,
                       bounds: tuple[float, float, float, float]) -> tuple[float, float]:
        """Force [m/s² per unit mass] from the four edges of ``bounds`` (xmin, xmax, ymin,
        ymax) at (px, py): k_rep / D² inward, D measured from the margin as for obstacles."""
        xmin, xmax, ymin, ymax = bounds
        margin, floor = self.effective_margin_m, self.min_distance_m

        def push(d: float) -> float:
            return self.k_rep / max(d - margin, floor) ** 2

        return push(px - xmin) - push(xmax - px), push(py - ymin) - push(ymax - py)

    def simulate(self, start_xy: np.ndarray, goals_xy: np.ndarray, obstacles: ObstacleSet,
                 bounds: tuple[float, float, float, float] | None = None) -> Path:
        """Run the point mass from rest at ``start_xy`` (2,) through ``goals_xy`` (k, 2) [m]
        among ``obstacles`` (and, if given, inside ``bounds`` = (xmin, xmax, ymin, ymax),
        whose edges repel); see the class docstring. Inputs are assumed validated."""
        dt, a_max, v_max = self.dt_s, self.max_accel_mps2, self.max_speed_mps
        n_max = int(math.ceil(self.time_limit_s / dt)) + 1
        window = int(round(self.stall_window_s / dt))
        xy = np.empty((n_max, 2))
        px, py = float(start_xy[0]), float(start_xy[1])
        vx = vy = 0.0
        xy[0] = px, py
        goal_times: list[float] = []
        goals = np.asarray(goals_xy, dtype=float).tolist()  # Python floats in the loop
        n_goals = len(goals)
        goal = 0
        ref_dist = math.inf  # distance to the goal when progress was last made
        ref_step = 0
        reason = "time_limit"
        i = 0
        while True:
            gx, gy = goals[goal]
            dist = math.hypot(gx - px, gy - py)
            if dist <= self.goal_tolerance_m:
                goal_times.append(i * dt)
                goal += 1
                if goal == n_goals:
                    reason = "complete"
                    break
                ref_dist, ref_step = math.inf, i
                continue
            if dist < ref_dist - self.stall_progress_m or math.isinf(ref_dist):
                ref_dist, ref_step = dist, i
            elif i - ref_step >= window:
                reason = "stall"
                break
            if i + 1 == n_max:
                break
            fx, fy = self.repulsion(np.array([px, py]), obstacles)
            if bounds is not None:
                ex, ey = self.edge_repulsion(px, py, bounds)
                fx, fy = fx + ex, fy + ey
            ax, ay = self.k_att * (gx - px), self.k_att * (gy - py)
            if self.saturate_attraction and self.k_att * dist > a_max:
                ax, ay = ax * a_max / (self.k_att * dist), ay * a_max / (self.k_att * dist)
            ax, ay = ax + fx, ay + fy
            a = math.hypot(ax, ay)
            if a > a_max:
                ax, ay = ax * a_max / a, ay * a_max / a
            vx, vy = vx + ax * dt, vy + ay * dt
            v = math.hypot(vx, vy)
            if v > v_max:
                vx, vy = vx * v_max / v, vy * v_max / v
            px, py = px + vx * dt, py + vy * dt
            i += 1
            xy[i] = px, py
        xy = xy[: i + 1]
        stalled = reason == "stall"
        return Path(t_s=np.arange(i + 1) * dt, xy=xy, goals_reached=len(goal_times),
                    goals_total=n_goals, stalled=stalled,
                    stall_xy=xy[ref_step:].mean(axis=0) if stalled else None,
                    goal_times_s=np.array(goal_times),
                    info={"reason": reason, "n_obstacles": len(obstacles),
                          "stall_goal": goal if stalled else None})
