"""The ground truth of rover motion: terramechanics the planners' models do not share.

:class:`TerramechanicsTruth` is a :class:`~lsrc_env.env.dynamics.RoverDynamics`
(``truth.model: terramechanics``). Each rover is a :mod:`lsrc_env.terramechanics` vehicle: a
wheeled rover on Bekker rigid wheels (and its chassis belly once they sink past its ground
clearance), an RHex on rotary-walking C-legs, both on one soil law (``truth.soil``:
``bekker`` or ``chrono_twin``) at the TRUE strength under each contact. Per step:

1. the contacts (four wheels, or six legs) sit at their body-frame offsets, rotated by the
   rover's heading, around its position before the step: the ground is read under each;
2. the vehicle advances at the commanded speed over ``dt`` on those strengths: per-contact
   sinkage carries over from the last step (a rover that drove into soft ground is still in
   its ruts) and the realised speed is the command reduced by the truth's slip, zero where no
   progress is possible (slip at the paper's 95 %: a wheel at its axle, no drawbar balance,
   drives stalled at their torque limit, an RHex whose legs no longer lift its body);
3. the rover moves along its command by the realised distance and turns to the command's
   heading (point-mass steering).

**Grades.** Where the field has an elevation, the vehicle climbs the grade along its
command, ``atan(∇h · û)`` (∇h the surface gradient at the rover's cell, central
differences as the slope map's; û the command's direction): uphill it must also overcome
``M g sin(grade)`` (:meth:`advance`'s ``grade_rad``), downhill that force helps it.

**Crusts.** A brittle surface crust (breaking stress σ_c [N/cm²], thickness h_c [cm]) carries
a contact whose ground pressure stays below σ_c: the contact then meets ground at least as
strong as the crust, α_eff = max(α, σ_c / h_c); a contact pressing harder breaks through to
the sand beneath (α). The pressure is the contact's load over its footprint on the crust:
its width times the chord of the rim where it bends the crust by its thickness,
2·√(h_c (2R − h_c)). A loaded wheel (≈ 2 N/cm² at 60 kg) rides on the White Sands crusts
(≈ 19 N/cm²); a C-leg carrying half an RHex's weight on 2.75 cm (≈ 15–20 N/cm²) punches
through the weaker ones. The sensor sees the same crust with its own toe
(:mod:`lsrc_env.sensing.footstep`); the risk models see only the map.

Immobilisation is then decided as for every truth model (no progress over the stuck
window). The risk models (:mod:`lsrc_env.risk`) the planners use are different physics (RFT,
rotary walking with its own constants) of the same hardware, fitted to nothing here; they
approximate this truth, so a plan can be wrong because the model is wrong, not only because
the map is.
"""

from __future__ import annotations

import math

import numpy as np

from lsrc_env.env.types import EpisodeState, RoverState

__all__ = ["TerramechanicsTruth"]

def _mean(values: np.ndarray) -> float:
    """Mean of a few contacts' values, summed in order from 0 as numpy's ``mean`` does below
    eight elements (the same bits), without its per-call overhead."""
    total = 0.0
    items = values.tolist()
    for v in items:
        total += v
    return total / len(items)


def _central_difference(z: np.ndarray, iy: int, ix: int, axis: int, n: int,
                        res: float) -> float:
    """``np.gradient(z, res)[axis][iy, ix]`` (the same floats): the central difference
    inside, the one-sided one on the first and last cell of the axis."""
    i = ix if axis else iy
    if n < 2:
        return 0.0
    lo, hi, span = (i - 1, i + 1, 2.0 * res) if 0 < i < n - 1 else \
        ((0, 1, res) if i == 0 else (n - 2, n - 1, res))
    a = z.item(iy, lo) if axis else z.item(lo, ix)
    b = z.item(iy, hi) if axis else z.item(hi, ix)
    return (b - a) / span


class TerramechanicsTruth:
    """Rovers moved by terramechanics on the true ground under their contacts.

    Args:
        vehicles: one truth vehicle per rover (a robot's
            :meth:`~lsrc_env.robots.base.Robot.truth_vehicle`: ``contact_offsets_m``,
            ``crust_pressure_ncm2``, ``initial_state``, ``advance``, ``nominal_speed_mps``).
    """

    name = "terramechanics"

    def __init__(self, vehicles: list) -> None:
        self.vehicles = vehicles
        self._offsets = [v.contact_offsets_m.tolist() for v in vehicles]
        self._v_max = [v.nominal_speed_mps for v in vehicles]
        self._gradient = None

    def reset(self, state: EpisodeState) -> None:
        """Face each rover toward its first goal, settle it into the ground under it, and
        take the field's surface gradient (for the grades)."""
        field = state.field
        if field.elevation_m is None:
            self._gradient = None
        else:
            # The surface gradient is taken where a rover is (grade_rad), not stored for
            # every cell: at 1 km two gradient grids as lists held 244 MiB.
            self._gradient = (field.elevation_m, float(field.x_m[0]), float(field.y_m[0]),
                              float(field.resolution_m), field.shape)
        for i, r in enumerate(state.rovers):
            if len(r.goals_xy):
                gx, gy = r.goals_xy[0].tolist()
                px, py = r.pos_m.tolist()
                r.heading_rad = math.atan2(gy - py, gx - px)
            alpha = state.field.alpha_at(np.array(self.contact_points(r, i)))
            r.contact = self.vehicles[i].initial_state(alpha)

    def n_contacts(self, i: int) -> int:
        return len(self._offsets[i])

    def contact_points(self, rover: RoverState, i: int) -> list[list[float]]:
        px, py = rover.pos_m.tolist()
        c, s = math.cos(rover.heading_rad), math.sin(rover.heading_rad)
        return [[px + c * ox - s * oy, py + s * ox + c * oy] for ox, oy in self._offsets[i]]

    def effective_alpha(self, i: int, alpha_ncm3: np.ndarray, crust_strength_ncm2: np.ndarray,
                        crust_thickness_cm: np.ndarray) -> np.ndarray:
        """(c,) the strength rover ``i``'s contacts meet [N/cm³]: α, or under a crust that
        holds their pressure, at least the crust's σ_c / h_c (module docstring)."""
        strengths = crust_strength_ncm2.tolist()
        if not any(strengths):
            return alpha_ncm3
        vehicle = self.vehicles[i]
        out = alpha_ncm3.copy()
        for j, (sigma, h) in enumerate(zip(strengths, crust_thickness_cm.tolist())):
            if sigma > 0 and h > 0 and vehicle.crust_pressure_ncm2(j, h) < sigma:
                out[j] = max(out[j], sigma / h)
        return out

    def grade_rad(self, px: float, py: float, dx: float, dy: float, dist: float) -> float:
        """Grade along the direction ``(dx, dy)`` (length ``dist``) at ``(px, py)`` [rad],
        uphill positive; 0 on a flat field or without a direction."""
        if self._gradient is None or dist <= 1e-12:
            return 0.0
        z, x0, y0, res, (ny, nx) = self._gradient
        ix = min(max(int(round((px - x0) / res)), 0), nx - 1)
        iy = min(max(int(round((py - y0) / res)), 0), ny - 1)
        gx = _central_difference(z, iy, ix, 1, nx, res)
        gy = _central_difference(z, iy, ix, 0, ny, res)
        return math.atan((gx * dx + gy * dy) / dist)

    def move(self, rover: RoverState, i: int, target_xy: tuple[float, float], dt: float,
             ground: tuple[np.ndarray, np.ndarray, np.ndarray]
             ) -> tuple[float, float, float, tuple[float, float]]:
        job = self.begin_move(rover, i, target_xy, dt, ground)
        return self.end_move(rover, i, job, self.advance_job(i, job))

    # The step in three parts, so that a batch of fields steps the vehicles of one kind in
    # one compiled call (advance_jobs) between the per-rover parts; move() is the three.
    def begin_move(self, rover: RoverState, i: int, target_xy: tuple[float, float], dt: float,
                   ground: tuple[np.ndarray, np.ndarray, np.ndarray]) -> tuple:
        """Rover ``i``'s step up to its vehicle's physics: ``(state, alpha, command, dt,
        grade, px, py, dx, dy, dist)`` (the contacts' sinkage and effective strength, the
        command [m/s], the grade [rad], the position and the move asked for)."""
        alpha_ncm3 = self.effective_alpha(i, *ground)
        px, py = rover.pos_m.tolist()
        dx, dy = target_xy[0] - px, target_xy[1] - py
        dist = math.hypot(dx, dy)
        # The command as far as the field edge allows (rounding can put it an ulp above
        # the vehicle's top speed).
        command = min(dist / dt, self._v_max[i])
        grade = self.grade_rad(px, py, dx, dy, dist)
        return rover.contact, alpha_ncm3, command, dt, grade, px, py, dx, dy, dist

    def advance_job(self, i: int, job: tuple):
        """Rover ``i``'s vehicle on one :meth:`begin_move` job: its ``AdvanceResult``."""
        return self.vehicles[i].advance(*job[:5])

    def advance_jobs(self, i: int, jobs: list[tuple]) -> list:
        """:meth:`advance_job` of many jobs of rover ``i``'s vehicle kind (from this or other
        fields' truths with :meth:`~lsrc_env.terramechanics.vehicles.WheeledVehicle.same_kernel`
        vehicles) in one compiled call, each result the same to the bit."""
        dt = jobs[0][3]
        if any(job[3] != dt for job in jobs):
            raise ValueError("advance_jobs steps jobs of one dt_s; got several")
        states = np.array([job[0] for job in jobs])
        alphas = np.array([job[1] for job in jobs])
        commands = np.array([job[2] for job in jobs])
        grades = np.array([job[4] for job in jobs])
        return self.vehicles[i].advance_many(states, alphas, commands, dt, grades)

    def end_move(self, rover: RoverState, i: int, job: tuple, step
                 ) -> tuple[float, float, float, tuple[float, float]]:
        """The rest of the step after the vehicle's physics ``step``: the new sinkage and
        heading; returns :meth:`move`'s ``(x, y, slip, (mean sinkage, mean torque))``."""
        _, _, command, _, _, px, py, dx, dy, dist = job
        rover.contact = step.sinkage_m
        if dist > 1e-9:
            rover.heading_rad = math.atan2(dy, dx)
        ratio = step.speed_mps / command if command > 0 else 0.0
        torque = math.nan if step.torque_nm is None else _mean(step.torque_nm)
        return (px + dx * ratio, py + dy * ratio, step.slip, (_mean(step.sinkage_m), torque))
