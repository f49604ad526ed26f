"""The ground truth of rover motion: terramechanics the planners' models do not share.

:class:`TerramechanicsTruth` is a :class:`~lsrc_env.env.dynamics.RoverDynamics`
(``truth.model: terramechanics``). Each rover is a :mod:`lsrc_env.terramechanics` vehicle: a
wheeled rover on Bekker/Wong–Reece rigid wheels, an RHex on C-legs, both on the paper's
App. A.2 soil at the TRUE strength under each contact. Per step:

1. the contacts (four wheels, or six legs) sit at their body-frame offsets, rotated by the
   rover's heading, around its position before the step: the ground is read under each;
2. the vehicle advances at the commanded speed over ``dt`` on those strengths: per-contact
   sinkage carries over from the last step (a rover that drove into soft ground is still in
   its ruts) and the realised speed is the command reduced by the truth's slip, zero where no
   progress is possible (a wheel at its axle, no drawbar balance, the motor torque limit, a
   high-centred RHex);
3. the rover moves along its command by the realised distance and turns to the command's
   heading (point-mass steering).

Immobilisation is then decided as for every truth model (no progress over the stuck
window). The risk models (:mod:`lsrc_env.risk`) the planners use are different physics (RFT,
rotary walking) fitted to the same hardware; they approximate this truth, so a plan can be
wrong because the model is wrong, not only because the map is.
"""

from __future__ import annotations

import math

import numpy as np

from lsrc_env.env.types import EpisodeState, RoverState
from lsrc_env.terramechanics import make_vehicle

__all__ = ["LAB_RHEX_HARDWARE", "TerramechanicsTruth", "truth_vehicle"]

#: The lab RHex (SPEC §5.1: 0.4 kg, 20.5 × 10.5 cm body, C-legs 8 cm in diameter and 1.1 cm
#: wide, 1 Hz) as terramechanics hardware; the body thickness (5 cm) is not in the paper.
LAB_RHEX_HARDWARE = dict(mass_kg=0.4, leg_radius_m=0.04, leg_width_m=0.011,
                         body_length_m=0.205, body_width_m=0.105, body_thickness_m=0.05)


def truth_vehicle(rover_type: str, payload_kg: float):
    """The terramechanics vehicle of a configured rover type (``wheeled``, ``rhex``,
    ``rhex_lab``) with its payload [kg]."""
    if rover_type == "rhex_lab":
        return make_vehicle("rhex", payload_kg, **LAB_RHEX_HARDWARE)
    return make_vehicle(rover_type, payload_kg)


class TerramechanicsTruth:
    """Rovers moved by terramechanics on the true ground under their contacts.

    Args:
        vehicles: one :mod:`lsrc_env.terramechanics` vehicle per rover (contact offsets,
            ``advance``, ``initial_state``).
    """

    name = "terramechanics"

    def __init__(self, vehicles: list) -> None:
        self.vehicles = vehicles
        self._offsets = [v.contact_offsets_m.tolist() for v in vehicles]
        self._v_max = [v.nominal_speed_mps for v in vehicles]

    def reset(self, state: EpisodeState) -> None:
        """Face each rover toward its first goal and settle it into the ground under it."""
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

    def move(self, rover: RoverState, i: int, target_xy: tuple[float, float], dt: float,
             alpha_ncm3: np.ndarray) -> tuple[float, float, float, tuple[float, float]]:
        px, py = rover.pos_m.tolist()
        dx, dy = target_xy[0] - px, target_xy[1] - py
        dist = math.hypot(dx, dy)
        # The command as far as the field edge allows (rounding can put it an ulp above
        # the vehicle's top speed).
        command = min(dist / dt, self._v_max[i])
        step = self.vehicles[i].advance(rover.contact, alpha_ncm3, command, dt)
        rover.contact = step.sinkage_m
        if dist > 1e-9:
            rover.heading_rad = math.atan2(dy, dx)
        ratio = step.speed_mps / command if command > 0 else 0.0
        torque = math.nan if step.torque_nm is None else float(step.torque_nm.mean())
        return (px + dx * ratio, py + dy * ratio, step.slip,
                (float(step.sinkage_m.mean()), torque))
