"""Rigid wheel on Bekker soil: Bekker's method (the truth's wheel), Wong–Reece rim stresses
(the reference integral), Bekker's closed form.

**Bekker's method** (Bekker 1969, *Introduction to Terrain-Vehicle Systems*; Wong, *Theory
of Ground Vehicles*, Ch. 2 and 4), the wheel of the truth. A rigid rim of radius R and width
W carries its load on the pressure ``k dⁿ`` under the front half of its lower segment (the
rim sunk so that its bottom is at depth z; no rebound behind the bottom):
``F(z) = W k ∫₀^L d(x)ⁿ dx``, ``d(x) = z − R + √(R² − x²)``, ``L = √(2Rz − z²)`` the
contact length, k the soil's modulus of the W × L footprint
(:mod:`~lsrc_env.terramechanics.soil`: the one law of every contact, b as SCM computes it).
It is the C-leg's bearing (:mod:`~lsrc_env.terramechanics.legs`) on one half of the
segment. Driven at slip s it develops the Janosi–Hanamoto thrust of a footprint of length L,
``H(s) = (c W L + W_r tan φ)(1 − (1 − e^(−x))/x)``, ``x = s L / K``, and pays the compaction
resistance of the rut it makes, ``R_c = W k z^(n+1)/(n+1)``; the drawbar pull is
``H − R_c`` and the driving torque ``R H``. H rises with slip, so the balancing slip rises
continuously as the ground softens, and the rover is immobilised where it reaches
:data:`MAX_SLIP`, the paper's 95 % (l.272–273). Bekker's method has no slip sinkage and no
bulldozing term is added: Bekker's bulldozing (a Rankine wall ahead of the rim) is a
correction for large sinkage that no measurement here constrains.

**The chassis belly** (:class:`Belly`). A wheel that sinks past the chassis' ground
clearance rests the belly on the soil: the belly is a flat plate bearing
``k_b · A · (z − clearance)`` (n = 1; k_b the soil's modulus of the belly's patch) and
sliding with the soil's friction, a drag ``tan φ`` times what it bears. A smooth plate on dry
granular soil has no adhesion (Wong, *Theory of Ground Vehicles*, Ch. 2: the interface
strength is ``c_a + σ tan δ``; c_a = 0, δ = φ taken as its upper bound), so the drag grows
from zero as the belly takes load off the wheel, whose thrust falls with it.

**Wong–Reece** (:func:`rim_forces`, a reference: the benchmark and tests compare Bekker's
closed form with it). Over the contact arc 0 <= θ <= θ1 (θ from the bottom, positive ahead):
normal stress with its maximum at ``θm = (c1 + c2 s) θ1``, ``σ(θ) = k (R (cos θ − cos θ1))ⁿ``
ahead of θm and the front profile mapped onto the rear region behind it (``c1 = 0.43,
c2 = 0.32``, Wong & Reece's values for sand); shear ``τ = (c + σ tan φ)(1 − e^(−j/K))`` with
``j(θ) = R [(θ1 − θ) − (1 − s)(sin θ1 − sin θ)]``; ``F_z = R W ∫ (σ cos θ + τ sin θ) dθ``,
``F_x = R W ∫ (τ cos θ − σ sin θ) dθ``, ``T = R² W ∫ τ dθ``. Sunk past ~0.3 R its drawbar
pull peaks at a slip of 0.2–0.4 and falls beyond (the stress maximum moves forward with
slip): its steady slip cannot approach the 95 % threshold, it jumps from that peak to a
spin-out, which is why the truth uses Bekker's method.

Bekker's closed form for the sinkage of a rigid wheel of diameter D (small sinkage, the rim
taken as a parabola, only normal stresses on the front arc, b the wheel width):
``z = (3 W / ((3 − n)(k_c + b k_φ) √D))^(2/(2n+1))``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.optimize import brentq

from lsrc_env.terramechanics import _kernels as K
from lsrc_env.terramechanics.soil import BekkerSoil, bekker_width_m, plate_modulus_npm3

__all__ = [
    "MAX_SLIP",
    "WONG_REECE_C1",
    "WONG_REECE_C2",
    "Belly",
    "RimForces",
    "WheelSteadyState",
    "rim_forces",
    "wheel_static_sinkage_m",
    "wheel_steady_state",
]

#: Wong & Reece (1967), sand: θm / θ1 = c1 + c2 s.
WONG_REECE_C1 = 0.43
WONG_REECE_C2 = 0.32
#: Slip at which a rover is immobilised (the paper's 95 %): a balance needs less.
MAX_SLIP = K.IMMOBILISED_SLIP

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
        drawbar_n: horizontal resultant of the rim stresses, forward positive [N].
        torque_nm: driving torque the soil resists [N m].
    """

    vertical_n: float
    drawbar_n: float
    torque_nm: float


def _soil_args(soil: BekkerSoil) -> tuple[float, float, float, float, float, float]:
    s = soil.scalar()
    return (s.k_phi_npm_n2, s.k_c_npm_n1, s.n, s.cohesion_pa, float(s.tan_phi), s.janosi_k_m)


class Belly(NamedTuple):
    """The flat bottom of a wheeled chassis (module docstring), SI units.

    Attributes:
        length_m: belly length L_b [m], > 0.
        width_m: belly width W_b [m], > 0.
        clearance_m: its height above a firm surface [m], > 0.
        share: the fraction of it one wheel carries, in (0, 1] (a quarter on four wheels).
    """

    length_m: float
    width_m: float
    clearance_m: float
    share: float = 1.0

    @property
    def area_m2(self) -> float:
        """The area this wheel's share covers [m²]."""
        return self.length_m * self.width_m * self.share

    def modulus_npm3(self, soil: BekkerSoil):
        """The soil's modulus of the whole belly's patch [N/m³] (vectorised over the soil)."""
        return plate_modulus_npm3(soil, bekker_width_m(self.width_m, self.length_m,
                                                        float(np.max(soil.grid_m))))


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
    s = soil.scalar()
    fz, fx, tq = K.rim_forces(*_soil_args(s), r, w, b, s.grid_m, theta1, _slip(slip),
                              float(c1), float(c2))
    return RimForces(fz, fx, tq)


class WheelSteadyState(NamedTuple):
    """Steady state of one driven rigid wheel (:func:`wheel_steady_state`).

    Attributes:
        slip: ``1 − v / (ω R)`` in [0, 1]; 1 where immobilised.
        sinkage_m: sinkage [m] (the radius where the wheel has no bearing).
        torque_nm: driving torque [N m] at that state (capped at the motor limit).
        drawbar_n: net drawbar pull (thrust minus compaction and the belly's sliding
            friction) at that state [N].
        belly_n: the load the belly share carries [N] (0 without a belly).
        immobilised: True where the wheel makes no progress.
        reason: "" if mobile, else "bearing" (no sinkage within the rim carries the
            load), "drawbar" (no slip below MAX_SLIP balances the resistance) or
            "torque" (the drive's power at the motor's torque limit leaves less than 5 %
            of the command).
    """

    slip: float
    sinkage_m: float
    torque_nm: float
    drawbar_n: float
    belly_n: float
    immobilised: bool
    reason: str


def wheel_steady_state(soil: BekkerSoil, radius_m: float, width_m: float, load_n: float, *,
                       resistance_n: float = 0.0, torque_limit_nm: float = math.inf,
                       belly: Belly | None = None) -> WheelSteadyState:
    """Steady state of a driven rigid wheel by Bekker's method (module docstring).

    The sinkage carries the load (bisection), then the smallest slip in [0, MAX_SLIP] at
    which the drawbar pull reaches the resistance (a scan and Brent's method): the
    reference for the vehicles' tables.

    **Torque limit.** The drive is power-limited (a ~400 W per side drive gives the torque
    limit at the nominal rim speed): where the balance needs a torque T above the limit, the
    rim turns at ``limit / T`` of its command, and the wheel's slip against its command is
    ``1 − (1 − s) · limit / T``; immobilised ("torque") where that reaches MAX_SLIP.

    Args:
        soil: a scalar soil.
        radius_m: wheel radius R [m].
        width_m: wheel width W [m].
        load_n: vertical load on the wheel and its belly share [N], > 0.
        resistance_n: external resistance the wheel must overcome (grade, towed load) [N];
            negative values (downhill) give slip 0.
        torque_limit_nm: motor torque limit [N m], > 0.
        belly: the chassis belly share this wheel carries once sunk past its clearance
            (None: no belly).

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
    kphi, kc, n, c, tan_phi, janosi = _soil_args(s)
    if belly is None:
        belly_k, area, clearance = 0.0, 0.0, r
    else:
        belly_k, area, clearance = float(belly.modulus_npm3(s)), belly.area_m2, belly.clearance_m
    z = K.wheel_sinkage(load, kphi, kc, n, r, w, s.grid_m, belly_k, area, clearance)
    bearing = z >= 0
    z = z if bearing else r
    nb = K.belly_load(belly_k, area, clearance, z)
    rim = max(load - nb, 0.0)

    def state(slip: float) -> tuple[float, float]:
        h, r_c, tq = K.wheel_forces(kphi, kc, n, c, tan_phi, janosi, r, w, s.grid_m, z, rim,
                                    slip)
        return h - r_c - tan_phi * nb, tq

    if not bearing:
        dp, tq = state(MAX_SLIP)
        return WheelSteadyState(1.0, z, min(tq, limit), dp, nb, True, "bearing")
    slips = np.linspace(0.0, MAX_SLIP, 191)
    root = 0.0 if state(0.0)[0] >= resistance else None
    for k in range(1, slips.size):
        if root is not None:
            break
        if state(float(slips[k]))[0] >= resistance:
            root = brentq(lambda x: state(x)[0] - resistance, float(slips[k - 1]),
                          float(slips[k]), xtol=1e-12)
    if root is None:
        dp, tq = state(MAX_SLIP)
        return WheelSteadyState(1.0, z, min(tq, limit), dp, nb, True, "drawbar")
    dp, tq = state(root)
    if tq > limit:
        slip = 1.0 - (1.0 - root) * limit / tq
        if slip >= MAX_SLIP:
            return WheelSteadyState(1.0, z, limit, dp, nb, True, "torque")
        return WheelSteadyState(slip, z, limit, dp, nb, False, "")
    return WheelSteadyState(float(root), z, tq, dp, nb, False, "")
