"""How the robots move and sense: the scouts' walk and footsteps, the rovers' ground truth.

**Scouts** (:class:`ScoutDynamics`): a scout walks its command times its gait's speed,
straight, inside the field; it measures at every footstep it passes (a footstep every step
length): a simulated force–depth press at the TRUE ground there, then the estimator
(:func:`lsrc_env.sensing.batched.press_and_fit`, the kernels of
:func:`~lsrc_env.sensing.footstep.measure_ground`). Where the field has a nugget
(``meta["nugget_sigma_log"]``: ground varying at the toe's scale, below the field's cells),
each press meets the field's strength times a log-normal factor of that spread. The walk and
the localisation are the compiled kernels of :mod:`lsrc_env.env._scout_kernels`, shared with
the batched engine (:mod:`lsrc_env.batched`). Every random number of a footstep (nugget,
packing factor, trace noise, localisation) is a counter-based normal
(:mod:`lsrc_env.random`) at (the episode's key, the scout, its footstep index, the stream):
a footstep's reading does not depend on how many numbers were drawn before it.

**Rovers** (:class:`RoverDynamics`): what a rover really does on the TRUE ground under it is
the environment's ground truth, one swappable part. A model names where it reads the ground
(:meth:`RoverDynamics.contact_points`, e.g. its wheels or legs) and turns that ground and a
command into motion (:meth:`RoverDynamics.move`). The planners' risk models
(:mod:`lsrc_env.risk`) only approximate it. :class:`RiskModelTruth` is the world in which the
truth IS the planners' model (the rover moves at the slip its own risk model gives at the
true strength under its centre): useful to separate map error from model error.

The rovers' bookkeeping, the same whatever the truth (:class:`RoverDrive`): the command's
target inside the field, the truth model's move, the log, the odometer and largest slip,
goals reached along the step's segment (:func:`advance_goals`) and immobilisation
(:func:`immobilised`).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from lsrc_env.env import _scout_kernels
from lsrc_env.env._scout_kernels import EDGE_M
from lsrc_env.env.types import EpisodeState, RoverState
from lsrc_env.geometry import point_segment_distance
from lsrc_env.random import split_key
from lsrc_env.risk.maps import RoverModel
from lsrc_env.sensing.batched import press_and_fit, press_parameters
from lsrc_env.sensing.footstep import SPIRIT_TOE, Gait

__all__ = ["EDGE_M", "Footsteps", "RiskModelTruth", "RoverDrive", "RoverDynamics",
           "ScoutDynamics", "advance_goals", "clamp_xy", "goal_distance", "immobilised"]

#: Smallest strength a footstep reports [N/cm³]: on very soft ground the press's forces are
#: a few newtons, and the noise can tilt the fitted slope to zero or below; the scout then
#: reports "no measurable resistance" at this floor (the observations' log-α floor).
MIN_READING_NCM3 = 0.01


def clamp_xy(extent: tuple[float, float, float, float], x: float, y: float
             ) -> tuple[float, float, bool]:
    """``(x, y)`` moved inside ``extent`` (by :data:`EDGE_M`), in Python floats, and whether
    it had to be moved."""
    xmin, xmax, ymin, ymax = extent
    qx = min(max(x, xmin + EDGE_M), xmax - EDGE_M)
    qy = min(max(y, ymin + EDGE_M), ymax - EDGE_M)
    return qx, qy, qx != x or qy != y


@dataclass
class Footsteps:
    """Footsteps noted during one step (or one survey), not yet measured or mapped."""

    xy: list = field(default_factory=list)
    scout: list = field(default_factory=list)  # index of the scout that made each footstep
    alpha_ncm3: list = field(default_factory=list)
    r2: list = field(default_factory=list)
    walked_m: list = field(default_factory=list)  # scout odometer at each footstep
    index: list = field(default_factory=list)  # the scout's footsteps before each one


class ScoutDynamics:
    """The scouts' walk, footstep sensing and footstep localisation.

    Args:
        gaits: one :class:`~lsrc_env.sensing.footstep.Gait` per scout (speed, step length,
            press and noise).
        position_noise: per scout ``(σ [m], τ [s])`` of its footstep localisation error, an
            Ornstein–Uhlenbeck process in time per axis (τ = 0: independent per footstep;
            σ = 0: exact, no random number drawn).
    """

    def __init__(self, gaits: list[Gait],
                 position_noise: list[tuple[float, float]] | None = None) -> None:
        self.gaits = gaits
        self.position_noise = position_noise or [(0.0, 0.0)] * len(gaits)
        self._press = [press_parameters(g, SPIRIT_TOE) for g in gaits]
        self._sigma = np.array([float(s) for s, _ in self.position_noise])
        self._tau = np.array([float(t) for _, t in self.position_noise])
        self._speed = np.array([g.speed_mps for g in gaits])

    def speed_mps(self, i: int) -> float:
        """Scout ``i``'s top speed (its gait's) [m/s]."""
        return self.gaits[i].speed_mps

    def walk(self, state: EpisodeState, i: int, tx: float, ty: float,
             steps: Footsteps) -> None:
        """Walk scout ``i`` straight toward ``(tx, ty)`` (inside the field) until it is reached
        or the budget is spent, noting a footstep every step length on the way
        (:func:`lsrc_env.env._scout_kernels.walk`)."""
        s = state.scouts[i]
        px, py = s.pos_m.tolist()
        buf = self._buffer(s, abs(tx - px) + abs(ty - py))
        self._walked(s, i, steps, buf, _scout_kernels.walk(
            px, py, tx, ty, s.budget_m, s.walked_m, s.to_next_step_m, s.step_length_m, *buf, 0))

    @staticmethod
    def _buffer(s, reach_m: float) -> np.ndarray:
        """(3, n) footstep outputs of a walk of at most ``reach_m`` [m] by scout ``s``: room
        for every footstep of the shorter of that and its budget left."""
        left = min(reach_m, max(s.budget_m - s.walked_m, 0.0))
        return np.empty((3, int(left / s.step_length_m) + 2))

    @staticmethod
    def _walked(s, i: int, steps: Footsteps, buf: np.ndarray, out: tuple) -> None:
        """Take the kernel's walk ``out`` into scout ``s`` and its footsteps into ``steps``."""
        qx, qy, s.walked_m, s.to_next_step_m, n, spent = out[:6]
        if n:
            xs, ys, ws = buf[:, :n].tolist()
            steps.xy += zip(xs, ys)
            steps.scout += [i] * n
            steps.walked_m += ws
            steps.index += range(s.footsteps, s.footsteps + n)
            s.footsteps += n
        s.pos_m = np.array([qx, qy])
        if spent:
            s.done = True

    def move(self, state: EpisodeState, i: int, act: np.ndarray, dt: float,
             extent: tuple[float, float, float, float], steps: Footsteps) -> bool:
        """One step of scout ``i`` at ``act`` (unit disc) × gait speed for ``dt`` [s], its
        footsteps noted in ``steps``; True if the command left the field
        (:func:`lsrc_env.env._scout_kernels.move`)."""
        s = state.scouts[i]
        ax, ay = act.tolist()
        v = self.gaits[i].speed_mps
        px, py = s.pos_m.tolist()
        buf = self._buffer(s, (abs(ax) + abs(ay)) * v * dt)
        out = _scout_kernels.move(ax, ay, px, py, v, dt, *extent, s.budget_m, s.walked_m,
                                  s.to_next_step_m, s.step_length_m, *buf, 0)
        self._walked(s, i, steps, buf, out)
        qx, qy = out[0], out[1]
        s.vel_mps = np.array([(qx - px) / dt, (qy - py) / dt])
        s.log.append(state.t_s + dt, qx, qy, s.walked_m, s.footsteps)
        return out[6]

    def localise(self, state: EpisodeState, steps: Footsteps) -> list[tuple[float, float]]:
        """Where the scouts believe the noted footsteps are: the true positions plus each
        scout's localisation error, updated footstep by footstep in order
        (:func:`lsrc_env.env._scout_kernels.localise`)."""
        feet = len(steps.xy)
        if not feet or not self._sigma.any():
            return list(steps.xy)
        xy = np.array(steps.xy)
        owner = np.array(steps.scout, dtype=np.int64)
        k0, k1 = split_key(state.sensor_key)
        error = np.array([s.position_error_m for s in state.scouts], dtype=float)
        error_walked = np.array([s.error_walked_m for s in state.scouts], dtype=float)
        out = np.empty((feet, 2))
        _scout_kernels.localise(xy[:, 0].copy(), xy[:, 1].copy(),
                                np.array(steps.walked_m, dtype=float),
                                np.array(steps.index, dtype=np.int64), owner, owner,
                                np.full(feet, k0), np.full(feet, k1), self._sigma, self._tau,
                                self._speed, error, error_walked, out)
        for i in set(steps.scout):
            s = state.scouts[i]
            s.position_error_m, s.error_walked_m = error[i], float(error_walked[i])
        return list(zip(*out.T.tolist()))

    def measure(self, state: EpisodeState, steps: Footsteps, alpha: np.ndarray,
                strength: np.ndarray, thickness: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Measure the TRUE ground (strength [N/cm³], crust strength [N/cm²] and thickness
        [cm], each (k,)) at the noted footsteps: one simulated press and fit each, its noise
        at the footstep's counter (module docstring). The arrays may go on past the
        footsteps (the rovers' contact points); that rest is returned."""
        feet = len(steps.xy)
        if feet:
            nugget = float(state.field.meta.get("nugget_sigma_log", 0.0))
            k0, k1 = split_key(state.sensor_key)
            start = 0
            for i, run in itertools.groupby(steps.scout):
                stop = start + len(list(run))
                m = stop - start
                a, r2 = press_and_fit(
                    np.ascontiguousarray(alpha[start:stop], dtype=float),
                    np.ascontiguousarray(strength[start:stop], dtype=float),
                    np.ascontiguousarray(thickness[start:stop], dtype=float),
                    np.full(m, k0), np.full(m, k1),
                    np.array(steps.index[start:stop], dtype=np.int64),
                    np.full(m, i, dtype=np.int64), np.full(m, nugget), self._press[i],
                    MIN_READING_NCM3)
                steps.alpha_ncm3 += a.tolist()
                steps.r2 += r2.tolist()
                start = stop
        return alpha[feet:], strength[feet:], thickness[feet:]


@runtime_checkable
class RoverDynamics(Protocol):
    """A ground-truth model of rover motion: the part another physics replaces.

    A model is configured for the episode's rovers (one locomotion model each) and acts on
    :class:`~lsrc_env.env.types.RoverState` objects. Per step the environment asks each
    moving rover for its :meth:`contact_points`, reads the TRUE strength there (one batched
    read for the whole step), and calls :meth:`move`.

    Optionally a model splits :meth:`move` into ``begin_move`` (the same arguments; returns
    a job), ``advance_job(i, job)`` (the physics) and ``end_move(rover, i, job, result)``
    (returns what :meth:`move` returns), and offers ``advance_jobs(i, jobs)``: the physics of
    many jobs of rover ``i``'s kind in one call. A batch of fields
    (:class:`~lsrc_env.views.team_batch.ScoutRoverBatchEnv`) then steps every field's rover
    of a slot at once (:class:`~lsrc_env.env.truth.TerramechanicsTruth` does this); a model
    with :meth:`move` alone is stepped rover by rover.
    """

    name: str

    def reset(self, state: EpisodeState) -> None:
        """Set up the per-rover truth state (``RoverState.contact``) of a new episode."""

    def n_contacts(self, i: int) -> int:
        """How many ground points rover ``i`` reads per step."""

    def contact_points(self, rover: RoverState, i: int) -> list[list[float]]:
        """Where rover ``i`` reads the ground this step: ``n_contacts(i)`` points ``[x, y]``
        [m] (world frame), from its pose before the step."""

    def move(self, rover: RoverState, i: int, target_xy: tuple[float, float], dt: float,
             ground: tuple[np.ndarray, np.ndarray, np.ndarray]
             ) -> tuple[float, float, float, tuple[float, float]]:
        """Advance rover ``i`` toward ``target_xy`` (where its command would take it on firm
        ground, inside the field) over ``dt`` [s] on the TRUE ground under its contacts:
        ``ground = (alpha_ncm3, crust_strength_ncm2, crust_thickness_cm)``, each
        (n_contacts,).

        Returns:
            ``(x, y, slip, extra)``: the position reached [m], the slip in [0, 1] (1 = no
            progress), and model detail for the log as ``(sinkage_m, torque_nm)`` (NaN where
            the model does not resolve it).
        """


class RiskModelTruth:
    """The truth is the planner's own risk model: each rover moves at the slip its risk
    model gives at the TRUE strength under its centre (``truth.model: risk_model``).

    Args:
        models: one :class:`~lsrc_env.risk.maps.RoverModel` per rover.
    """

    name = "risk_model"

    def __init__(self, models: list[RoverModel]) -> None:
        self.models = models
        self._v_max = [m.nominal_speed_mps for m in models]

    def reset(self, state: EpisodeState) -> None:
        pass

    def n_contacts(self, i: int) -> int:
        return 1

    def contact_points(self, rover: RoverState, i: int) -> list[list[float]]:
        return [rover.pos_m.tolist()]

    def move(self, rover: RoverState, i: int, target_xy: tuple[float, float], dt: float,
             ground: tuple[np.ndarray, np.ndarray, np.ndarray]
             ) -> tuple[float, float, float, tuple[float, float]]:
        perf = self.models[i].performance(float(ground[0][0]))
        px, py = rover.pos_m.tolist()
        ratio = perf.speed_mps / self._v_max[i]
        qx, qy = px + (target_xy[0] - px) * ratio, py + (target_xy[1] - py) * ratio
        torque = math.nan if perf.torque_nm is None else perf.torque_nm
        return qx, qy, perf.slip, (math.nan, torque)


class RoverDrive:
    """One step of a rover on the TRUE ground, with the bookkeeping every truth shares.

    Args:
        truth: the ground-truth model (a :class:`RoverDynamics`).
        top_speed_mps: per rover the speed of a full command [m/s].
        goal_tolerance_m: a goal counts as reached within this distance [m].
        stuck_min_progress_m: the immobilisation detector's least progress over its window.
    """

    def __init__(self, truth: RoverDynamics, top_speed_mps: list[float],
                 goal_tolerance_m: float, stuck_min_progress_m: float) -> None:
        self.truth = truth
        self._split = all(hasattr(truth, m) for m in ("begin_move", "advance_job", "end_move"))
        self.top_speed_mps = top_speed_mps
        self.goal_tolerance_m = goal_tolerance_m
        self.stuck_min_progress_m = stuck_min_progress_m

    def step(self, state: EpisodeState, i: int, act: np.ndarray, dt: float,
             extent: tuple[float, float, float, float],
             ground: tuple[np.ndarray, np.ndarray, np.ndarray]) -> tuple[float, int, bool]:
        """Move rover ``i`` by its command ``act`` (unit disc) for ``dt`` [s] on the ground
        under its contacts (strength, crust strength and thickness, each (c,)).

        Returns:
            ``(progress_m, goals_reached, immobilised)``: metres gained toward the current
            goal, goals reached on the step's segment, and whether the rover was
            immobilised by this step.
        """
        job = self.begin(state, i, act, dt, extent, ground)
        return self.end(state, job, self.advance(state, job))

    # The step in three parts (begin, the truth's physics, end), so that a batch of fields
    # can run the physics of all its rovers at once (lsrc_env.views.team_batch).
    def begin(self, state: EpisodeState, i: int, act: np.ndarray, dt: float,
              extent: tuple[float, float, float, float],
              ground: tuple[np.ndarray, np.ndarray, np.ndarray]) -> tuple:
        """:meth:`step` up to the truth's physics: a job for :meth:`advance` and :meth:`end`
        (with a truth that splits its move, :meth:`split`, the truth's own job inside)."""
        r = state.rovers[i]
        v_max = self.top_speed_mps[i]
        # Where the command takes the rover on firm ground (the field edge stops it); the
        # truth model decides how much of that the ground allows.
        ax, ay = act.tolist()
        px, py = r.pos_m.tolist()
        fx, fy, _ = clamp_xy(extent, px + ax * v_max * dt, py + ay * v_max * dt)
        inner = (self.truth.begin_move(r, i, (fx, fy), dt, ground) if self.split()
                 else ((fx, fy), dt, ground))
        return i, ax, ay, px, py, fx, fy, dt, inner

    def split(self) -> bool:
        """Whether the truth steps in parts (``begin_move``, ``advance_job``, ``end_move``:
        :class:`~lsrc_env.env.truth.TerramechanicsTruth`); other truths move whole."""
        return self._split

    def advance(self, state: EpisodeState, job: tuple):
        """The truth's physics of one :meth:`begin` job."""
        i, inner = job[0], job[-1]
        if self.split():
            return self.truth.advance_job(i, inner)
        return self.truth.move(state.rovers[i], i, *inner)

    def end(self, state: EpisodeState, job: tuple, result) -> tuple[float, int, bool]:
        """The rest of :meth:`step` after the truth's physics gave ``result``; returns what
        :meth:`step` returns."""
        i, ax, ay, px, py, fx, fy, dt, inner = job
        r = state.rovers[i]
        v_max = self.top_speed_mps[i]
        qx, qy, slip, (sinkage, torque) = (self.truth.end_move(r, i, inner, result)
                                           if self.split() else result)
        r.pos_m = np.array([qx, qy])
        r.vel_mps = np.array([(qx - px) / dt, (qy - py) / dt])
        step_m = math.hypot(qx - px, qy - py)
        r.path_length_m += step_m
        if math.hypot(ax, ay) > 0.05:
            r.max_slip = max(r.max_slip, slip)
        r.log.append(state.t_s, qx, qy, step_m / dt, slip, sinkage, torque)
        # What the ground let the rover do against what its command (minus the edge) asked.
        r.history.append((step_m, math.hypot(fx - px, fy - py) / (v_max * dt)))
        dist = goal_distance(r)
        progress = r.prev_goal_dist_m - dist
        goals = advance_goals(r, (px, py), (qx, qy), state.t_s, self.goal_tolerance_m)
        if goals:
            r.history.clear()
        r.prev_goal_dist_m = dist if not goals else goal_distance(r)
        stuck = False
        if not r.done and immobilised(r, self.stuck_min_progress_m):
            r.stuck = stuck = True
        return progress, goals, stuck


def advance_goals(rover: RoverState, p0: tuple[float, float], p1: tuple[float, float],
                  t_s: float, tolerance_m: float) -> int:
    """Count the goals reached on the step's segment ``p0``–``p1`` (a goal counts when the
    segment passes within ``tolerance_m``: no overshooting), in order; returns how many."""
    reached = 0
    while (rover.goal_idx < len(rover.goals_xy) and point_segment_distance(
            rover.goals_xy[rover.goal_idx].tolist(), p0, p1) <= tolerance_m):
        rover.goal_idx += 1
        rover.goal_times_s.append(t_s)
        reached += 1
    return reached


def goal_distance(rover: RoverState) -> float:
    """Distance [m] from the rover to its current goal (0 once every goal is reached)."""
    if rover.goal_idx >= len(rover.goals_xy):
        return 0.0
    gx, gy = rover.goals_xy[rover.goal_idx].tolist()
    px, py = rover.pos_m.tolist()
    # np.hypot, not math.hypot: they round differently in the last bit, and recorded
    # episodes are compared to the bit across versions.
    return float(np.hypot(gx - px, gy - py))


def immobilised(rover: RoverState, min_progress_m: float) -> bool:
    """Sustained near-zero motion over the window while commanded firmly.

    Motion is the distance driven (summed over steps), not the net displacement: a rover that
    turns back and forth on firm ground is badly steered, not immobilised. The command counts
    as far as the field edge lets it: pushing against the edge is not immobilisation either.
    """
    h = rover.history
    if len(h) < h.maxlen:
        return False
    if sum(row[0] for row in h) >= min_progress_m:
        return False  # a moving rover: decided by the first sum alone
    return sum(row[1] for row in h) / len(h) >= 0.5
