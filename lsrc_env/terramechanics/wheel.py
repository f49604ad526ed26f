"""Rigid wheel on Bekker soil: Wong–Reece stresses, Bekker's closed form, the steady state.

A rim of radius R and width W sunk to the entry angle θ1 (sinkage ``z = R (1 − cos θ1)``)
turns at ω and advances at ``v = ω R (1 − s)``. Over the contact arc 0 <= θ <= θ1
(θ from the bottom, positive ahead; no rebound behind the bottom, the rear angle is 0):

- normal stress (Wong & Reece 1967), with the maximum at ``θm = (c1 + c2 s) θ1``:
  ``σ(θ) = k (R (cos θ − cos θ1))ⁿ`` for θm <= θ <= θ1, and for 0 <= θ < θm the front
  profile mapped onto the rear region,
  ``σ(θ) = k (R (cos(θ1 − (θ/θm)(θ1 − θm)) − cos θ1))ⁿ``;
  ``c1 = 0.43, c2 = 0.32`` (Wong & Reece's values for sand; Wong, *Theory of Ground
  Vehicles*); k is the contact's bearing modulus (:mod:`~lsrc_env.terramechanics.soil`:
  ``max(k_c / b + k_φ, 0)`` with SCM's footprint width ``b = W L / (W + L)``,
  ``L = R sin θ1``, unless a fixed b is given);
- shear stress (Janosi–Hanamoto) with the shear displacement accumulated along the arc,
  ``j(θ) = R [(θ1 − θ) − (1 − s)(sin θ1 − sin θ)]``,
  ``τ(θ) = (c + σ tan φ)(1 − e^(−j/K))``;
- vertical load ``F_z = R W ∫ (σ cos θ + τ sin θ) dθ``, rim drawbar pull
  ``F_x = R W ∫ (τ cos θ − σ sin θ) dθ``, driving torque ``T = R² W ∫ τ dθ``.

Deep sinkage pushes soil ahead of the rim: the bulldozing resistance is the Rankine
passive force on the submerged front, ``R_b = W (½ γ z² K_p + 2 c z √K_p)``,
``K_p = tan²(45° + φ/2)``. Without it Wong–Reece rims sunk past ~0.3 R self-propel at zero
slip (the geometric part of j alone mobilises the shear), i.e. slip would *fall* as the
ground softens until the rim suddenly fails; with it slip rises toward immobilisation.

Steady state at a load: for each slip s the entry angle with ``F_z(θ1, s) = load``
(bisection; no solution below the axle means no bearing), then the smallest slip in
[0, :data:`MAX_SLIP`] at which ``F_x − R_b`` reaches the external resistance (a grade,
a towed load). No such slip, or a driving torque above the motor's limit there, means
immobilised.

Bekker's closed form for the sinkage of a rigid wheel of diameter D (small sinkage, the
rim taken as a parabola, only normal stresses on the front arc, b the wheel width):
``z = (3 W / ((3 − n)(k_c + b k_φ) √D))^(2/(2n+1))``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.optimize import brentq

from lsrc_env.terramechanics import _kernels as K
from lsrc_env.terramechanics.soil import BekkerSoil

__all__ = [
    "MAX_SLIP",
    "WONG_REECE_C1",
    "WONG_REECE_C2",
    "RimForces",
    "WheelSteadyState",
    "bulldozing_resistance_n",
    "rim_forces",
    "wheel_static_sinkage_m",
    "wheel_steady_state",
]

#: Wong & Reece (1967), sand: θm / θ1 = c1 + c2 s.
WONG_REECE_C1 = 0.43
WONG_REECE_C2 = 0.32
#: Largest slip at which a balance counts as progress: beyond it the rover digs in place.
MAX_SLIP = 0.98

#: Names of the immobilisation reasons (index = the kernels' reason code).
REASONS = ("", "bearing", "drawbar", "torque", "high_centred", "thrust")


def _positive(name: str, value) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return value


def _slip(value) -> float:
    value = float(value)
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"slip must be in [0, 1], got {value!r}")
    return value


def wheel_static_sinkage_m(load_n, width_m, diameter_m, k_c, k_phi, n):
    """Bekker's closed-form sinkage of a rigid wheel (vectorised).

    ``z = (3 W / ((3 − n)(k_c + b k_φ) √D))^(2/(2n+1))`` with b the wheel width.

    Args:
        load_n: wheel load W [N], >= 0.
        width_m: wheel width b [m], > 0.
        diameter_m: wheel diameter D [m], > 0.
        k_c: cohesive modulus [N/m^(n+1)].
        k_phi: frictional modulus [N/m^(n+2)].
        n: sinkage exponent, in (0, 3).

    Returns:
        Sinkage [m] of the broadcast shape (float for scalar input); inf where
        ``k_c + b k_φ <= 0`` (no bearing) and the load is positive.

    Raises:
        ValueError: for a negative or non-finite load, non-positive width or diameter, or
            n outside (0, 3).
    """
    w, b, d, kc, kphi, nn = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (
        load_n, width_m, diameter_m, k_c, k_phi, n)))
    if not np.all(np.isfinite(w) & (w >= 0)):
        raise ValueError("load_n must be finite and >= 0")
    if not np.all((b > 0) & np.isfinite(b)):
        raise ValueError("width_m must be finite and > 0")
    if not np.all((d > 0) & np.isfinite(d)):
        raise ValueError("diameter_m must be finite and > 0")
    if not np.all((nn > 0) & (nn < 3)):
        raise ValueError("n must be in (0, 3)")
    if not (np.all(np.isfinite(kc)) and np.all(np.isfinite(kphi))):
        raise ValueError("k_c and k_phi must be finite")
    stiffness = kc + b * kphi
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(stiffness > 0,
                     (3.0 * w / ((3.0 - nn) * np.where(stiffness > 0, stiffness, 1.0)
                                 * np.sqrt(d))) ** (2.0 / (2.0 * nn + 1.0)),
                     np.where(w > 0, np.inf, 0.0))
    return float(z) if z.ndim == 0 else z


class RimForces(NamedTuple):
    """Stress resultants of a rim (:func:`rim_forces`).

    Attributes:
        vertical_n: vertical load carried by the soil [N].
        drawbar_n: horizontal resultant of the rim stresses, forward positive [N]
            (bulldozing not included).
        torque_nm: driving torque the soil resists [N m].
    """

    vertical_n: float
    drawbar_n: float
    torque_nm: float


def _soil_args(soil: BekkerSoil) -> tuple[float, float, float, float, float, float]:
    s = soil.scalar()
    return (s.k_phi_npm_n2, s.k_c_npm_n1, s.n, s.cohesion_pa, float(s.tan_phi), s.janosi_k_m)


def rim_forces(soil: BekkerSoil, radius_m: float, width_m: float, sinkage_m: float,
               slip: float, *, c1: float = WONG_REECE_C1, c2: float = WONG_REECE_C2,
               bekker_b_m: float | None = None) -> RimForces:
    """Wong–Reece stresses of a driven rigid rim integrated over its contact arc.

    Args:
        soil: a scalar soil.
        radius_m: rim radius R [m].
        width_m: rim width W [m].
        sinkage_m: sinkage z in [0, R] [m] (θ1 = arccos(1 − z/R)).
        slip: slip s in [0, 1].
        c1, c2: the maximum-stress angle coefficients, ``θm = (c1 + c2 s) θ1``.
        bekker_b_m: fixed Bekker width b [m]; None uses the footprint's 2A/P.

    Returns:
        :class:`RimForces`.

    Raises:
        ValueError: for non-positive geometry, a sinkage outside [0, R], a slip outside
            [0, 1], or a non-scalar soil.
    """
    r = _positive("radius_m", radius_m)
    w = _positive("width_m", width_m)
    z = float(sinkage_m)
    if not 0.0 <= z <= r:
        raise ValueError(f"sinkage_m must be in [0, radius_m], got {sinkage_m!r}")
    b = 0.0 if bekker_b_m is None else _positive("bekker_b_m", bekker_b_m)
    theta1 = math.acos(1.0 - z / r)
    fz, fx, tq = K.rim_forces(*_soil_args(soil), r, w, b, theta1, _slip(slip), float(c1),
                              float(c2))
    return RimForces(fz, fx, tq)


def bulldozing_resistance_n(soil: BekkerSoil, width_m: float, sinkage_m: float) -> float:
    """Rankine passive resistance of the soil ahead of a rim, ``W (½γz²K_p + 2cz√K_p)`` [N].

    Args:
        soil: a scalar soil.
        width_m: rim width W [m], > 0.
        sinkage_m: sinkage z [m], >= 0.

    Returns:
        The resistance [N].
    """
    s = soil.scalar()
    z = float(sinkage_m)
    if not (math.isfinite(z) and z >= 0):
        raise ValueError(f"sinkage_m must be a finite number >= 0, got {sinkage_m!r}")
    return K.bulldozing(s.cohesion_pa, float(s.tan_phi), float(s.unit_weight_npm3),
                        _positive("width_m", width_m), z)


class WheelSteadyState(NamedTuple):
    """Steady state of one driven rigid wheel (:func:`wheel_steady_state`).

    Attributes:
        slip: slip in [0, 1]; 1 where immobilised.
        sinkage_m: sinkage [m] (at the balancing slip; at :data:`MAX_SLIP` where
            immobilised by the drawbar balance; the radius where it has no bearing).
        torque_nm: driving torque [N m] at that state.
        drawbar_n: net drawbar pull (rim stresses minus bulldozing) at that state [N].
        immobilised: True where the wheel makes no progress.
        reason: "" if mobile, else "bearing" (no sinkage within the rim carries the
            load), "drawbar" (no slip in [0, MAX_SLIP] balances the resistance) or
            "torque" (the balance needs more than the torque limit).
    """

    slip: float
    sinkage_m: float
    torque_nm: float
    drawbar_n: float
    immobilised: bool
    reason: str


def wheel_steady_state(soil: BekkerSoil, radius_m: float, width_m: float, load_n: float, *,
                       resistance_n: float = 0.0, torque_limit_nm: float = math.inf,
                       c1: float = WONG_REECE_C1, c2: float = WONG_REECE_C2,
                       bekker_b_m: float | None = None) -> WheelSteadyState:
    """Steady state of a driven rigid wheel: sinkage carrying the load, balancing slip.

    Solved directly (bisection in the entry angle, a scan and Brent's method in slip);
    milliseconds per call: the reference for the vehicles' tables.

    Args:
        soil: a scalar soil.
        radius_m: wheel radius R [m].
        width_m: wheel width W [m].
        load_n: vertical wheel load [N], > 0.
        resistance_n: external resistance the wheel must overcome (grade, towed load) [N];
            negative values (downhill) give slip 0.
        torque_limit_nm: motor torque limit [N m], > 0.
        c1, c2: maximum-stress angle coefficients.
        bekker_b_m: fixed Bekker width [m]; None uses the footprint's 2A/P.

    Returns:
        :class:`WheelSteadyState`.
    """
    r = _positive("radius_m", radius_m)
    w = _positive("width_m", width_m)
    load = _positive("load_n", load_n)
    resistance = float(resistance_n)
    if not math.isfinite(resistance):
        raise ValueError(f"resistance_n must be finite, got {resistance_n!r}")
    limit = float(torque_limit_nm)
    if not limit > 0:
        raise ValueError(f"torque_limit_nm must be > 0, got {torque_limit_nm!r}")
    s = soil.scalar()
    args = _soil_args(s)
    gamma = float(s.unit_weight_npm3)
    b = 0.0 if bekker_b_m is None else _positive("bekker_b_m", bekker_b_m)

    def state(slip: float) -> tuple[float, float, float, bool]:
        theta1 = K.rim_sinkage_angle(load, *args, r, w, b, slip, c1, c2)
        bearing = theta1 >= 0
        theta1 = theta1 if bearing else K.HALF_PI
        _, fx, tq = K.rim_forces(*args, r, w, b, theta1, slip, c1, c2)
        z = r * (1.0 - math.cos(theta1))
        return z, fx - K.bulldozing(s.cohesion_pa, args[4], gamma, w, z), tq, bearing

    z0, dp0, tq0, bearing0 = state(0.0)
    if not bearing0:
        return WheelSteadyState(1.0, z0, min(tq0, limit), dp0, True, "bearing")
    slips = np.linspace(0.0, MAX_SLIP, 197)
    excess = [dp0 - resistance]
    root = 0.0 if excess[0] >= 0 else None
    for k in range(1, slips.size):
        if root is not None:
            break
        excess.append(state(float(slips[k]))[1] - resistance)
        if excess[-1] >= 0:
            root = brentq(lambda x: state(x)[1] - resistance, float(slips[k - 1]),
                          float(slips[k]), xtol=1e-12)
    if root is None:
        z, dp, tq, _ = state(MAX_SLIP)
        return WheelSteadyState(1.0, z, min(tq, limit), dp, True, "drawbar")
    z, dp, tq, _ = state(root)
    if tq > limit:
        return WheelSteadyState(1.0, z, limit, dp, True, "torque")
    return WheelSteadyState(float(root), z, tq, dp, False, "")
