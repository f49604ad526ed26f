"""RHex-class legged rover: the rotary-walking model (Li et al. 2009; Qian et al. 2015).

On touchdown a C-leg intrudes until the soil force balances the weight plus the dynamic
load of the leg's rotation, then the sand solidifies and the leg rotates about its centre
(SPEC §5.1, paper Sec. "RHex rover"):

    z = m (g + R ω / Δt) / (n α_z R W),
    v = (2 R ω / π) · sqrt(1 - (z/R + h/R - 1)²),
    s = (2 R ω / π - v) / v,    high risk (immobilised) where s > 0.95.

The root's argument reaches 0 at ``z = 2R - h`` (no forward progress). On stiff ground
(``z < R - h``, possible when h < R) the formula taken literally gives v < v_max again,
i.e. slip would *rise* with strength. There the leg does not intrude deep enough to enter
the rotary-walking regime at all: it walks as on hard ground with a full stride, so we use
``v = v_max`` (depth clamped to ``R - h`` in the speed formula). Slip is then monotone
non-increasing in strength. The lab prototype's h and Δt are calibrated to the paper's lab
numbers; the full-scale rover carries them over (``lsrc_env.robots``,
``docs/physics/calibration.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.constants import g as G_MPS2

from lsrc_env.errors import check_payload_kg

__all__ = [
    "RHEX_MAX_SLIP",
    "RHexParams",
    "RHexPerformance",
    "critical_alpha_ncm3",
    "rhex_performance",
]

#: The paper's high-risk threshold: a RHex cell is impassable where slip > 0.95.
RHEX_MAX_SLIP = 0.95


@dataclass(frozen=True)
class RHexParams:
    """Geometry and gait of an RHex-class robot (SI units).

    Attributes:
        mass_kg: robot mass without payload [kg].
        leg_radius_m: C-leg radius R [m] (half the leg diameter).
        leg_width_m: C-leg width W [m]; the projected leg area is A = R W.
        gait_frequency_hz: leg rotation frequency f [Hz], ω = 2π f.
        n_stance_legs: legs in stance n (3 for an alternating tripod).
        hip_height_m: hip height h above the sand surface [m], 0 <= h < 2R.
        response_time_s: characteristic elastic response time Δt of the sand-leg
            interaction [s].
    """

    mass_kg: float
    leg_radius_m: float
    leg_width_m: float
    gait_frequency_hz: float
    n_stance_legs: int
    hip_height_m: float
    response_time_s: float

    def __post_init__(self) -> None:
        for name in ("mass_kg", "leg_radius_m", "leg_width_m", "gait_frequency_hz",
                     "response_time_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0 and np.isfinite(value)):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if not (isinstance(self.n_stance_legs, (int, np.integer)) and self.n_stance_legs >= 1):
            raise ValueError(f"n_stance_legs must be an integer >= 1, got "
                             f"{self.n_stance_legs!r}")
        h = self.hip_height_m
        if not (isinstance(h, (int, float)) and 0 <= h < 2 * self.leg_radius_m):
            raise ValueError(f"hip_height_m must be in [0, 2 * leg_radius_m), got {h!r}")

    @property
    def omega_rad_s(self) -> float:
        """Leg angular speed ω = 2π f [rad/s]."""
        return 2.0 * np.pi * self.gait_frequency_hz

    @property
    def max_speed_mps(self) -> float:
        """Full-stride speed ``2 R ω / π`` [m/s] (zero slip)."""
        return 2.0 * self.leg_radius_m * self.omega_rad_s / np.pi

    def stance_load_n(self, payload_kg: float = 0.0) -> float:
        """Vertical load the stance legs must support, ``m (g + R ω / Δt)`` [N]."""
        payload_kg = check_payload_kg(payload_kg)
        dynamic = self.leg_radius_m * self.omega_rad_s / self.response_time_s
        return (self.mass_kg + payload_kg) * (G_MPS2 + dynamic)

    @property
    def stance_area_cm2(self) -> float:
        """Projected area of the stance legs, ``n R W`` [cm²]."""
        return self.n_stance_legs * (100.0 * self.leg_radius_m) * (100.0 * self.leg_width_m)


class RHexPerformance(NamedTuple):
    """Output of :func:`rhex_performance` (floats for scalar input, else arrays).

    Attributes:
        depth_cm: leg intrusion depth z [cm] (inf on ground without strength).
        speed_mps: forward speed v [m/s] from the rotary-walking formula (0 where the
            root's argument is <= 0).
        slip: ``(v_max - v) / v`` (inf where v = 0).
        stuck: True where v = 0 or slip > :data:`RHEX_MAX_SLIP`.
    """

    depth_cm: np.ndarray | float
    speed_mps: np.ndarray | float
    slip: np.ndarray | float
    stuck: np.ndarray | bool


def rhex_performance(alpha_ncm3, params: RHexParams, payload_kg: float = 0.0) -> RHexPerformance:
    """Rotary-walking depth, speed, slip and immobilisation on ground of strength α_z.

    Args:
        alpha_ncm3: penetration resistance per unit area α_z [N/cm³], any shape; values
            <= 0 (no strength) give infinite depth and are stuck.
        params: robot parameters.
        payload_kg: payload mass added to ``params.mass_kg`` [kg].

    Returns:
        :class:`RHexPerformance` of the input's shape.

    Raises:
        ValueError: if α contains NaN or the payload is negative.
    """
    r_cm = 100.0 * params.leg_radius_m
    h_cm = 100.0 * params.hip_height_m
    load_n = params.stance_load_n(payload_kg)
    if isinstance(alpha_ncm3, (float, int)) and not isinstance(alpha_ncm3, bool):
        return _rhex_performance_at(float(alpha_ncm3), params, r_cm, h_cm, load_n)
    alpha = np.asarray(alpha_ncm3, dtype=float)
    if np.isnan(alpha).any():
        raise ValueError("alpha_ncm3 contains NaN")
    with np.errstate(divide="ignore"):
        depth_cm = np.where(alpha > 0, load_n / (params.stance_area_cm2 * alpha), np.inf)
    # Full stride on stiff ground: see the module docstring.
    u = (np.maximum(depth_cm, r_cm - h_cm) + h_cm - r_cm) / r_cm
    v_max = params.max_speed_mps
    speed = v_max * np.sqrt(np.maximum(1.0 - u * u, 0.0))
    with np.errstate(divide="ignore"):
        slip = np.where(speed > 0, (v_max - speed) / np.where(speed > 0, speed, 1.0), np.inf)
    stuck = slip > RHEX_MAX_SLIP
    if alpha.ndim == 0:
        return RHexPerformance(float(depth_cm), float(speed), float(slip), bool(stuck))
    return RHexPerformance(depth_cm, speed, slip, stuck)


def _rhex_performance_at(alpha: float, params: RHexParams, r_cm: float, h_cm: float,
                        load_n: float) -> RHexPerformance:
    """:func:`rhex_performance` of one strength in Python floats (the same values; a rover
    evaluates this at the true strength under it every step)."""
    if math.isnan(alpha):
        raise ValueError("alpha_ncm3 contains NaN")
    depth_cm = load_n / (params.stance_area_cm2 * alpha) if alpha > 0 else math.inf
    u = (max(depth_cm, r_cm - h_cm) + h_cm - r_cm) / r_cm
    v_max = params.max_speed_mps
    speed = v_max * math.sqrt(max(1.0 - u * u, 0.0))
    slip = (v_max - speed) / speed if speed > 0 else math.inf
    return RHexPerformance(depth_cm, speed, slip, slip > RHEX_MAX_SLIP)


def critical_alpha_ncm3(params: RHexParams, payload_kg: float = 0.0,
                        max_slip: float = RHEX_MAX_SLIP) -> float:
    """Strength below which the slip exceeds ``max_slip`` (closed form) [N/cm³].

    Slip s corresponds to ``u = z/R + h/R - 1 = sqrt(1 - 1/(1+s)²)``, so the critical depth
    is ``z* = R (1 + u) - h`` and ``α* = m (g + Rω/Δt) / (n R W z*)``. With
    ``max_slip=inf`` it is the strength of no forward progress (z* = 2R - h), the paper's
    "critical penetration resistance" of the lab prototype.

    Args:
        params: robot parameters.
        payload_kg: payload [kg].
        max_slip: slip threshold > 0 (default: the paper's 0.95).

    Returns:
        α* [N/cm³].
    """
    if not max_slip > 0:
        raise ValueError(f"max_slip must be > 0 (or inf), got {max_slip!r}")
    u = np.sqrt(1.0 - 1.0 / (1.0 + max_slip) ** 2)
    z_crit_cm = 100.0 * (params.leg_radius_m * (1.0 + u) - params.hip_height_m)
    if z_crit_cm <= 0:
        # Hip so high that even zero intrusion gives this much slip: stuck everywhere.
        return float("inf")
    return float(params.stance_load_n(payload_kg) / (params.stance_area_cm2 * z_crit_cm))
