"""RHex-class C-legs on Bekker soil: intrusion to a bearing sinkage, then a shortened stride.

**Contact geometry.** In mid-stance a C-leg presents the soil its lower half: a semicircle
of radius R (the leg's radius, 8.75 cm on the full-scale rover) and width W (2.75 cm). Pressed
to sinkage z the submerged profile has depth ``d(x) = z − R + √(R² − x²)`` over the surface
chord (contact length) ``L = 2√(2Rz − z²)`` for z <= R and ``L = 2R`` deeper; contact
width W. The soil bears it with the penetration modulus (soil module: legs are narrow
intruders, Bekker's width term does not apply):

    F(z) = W k_φ ∫ d(x)ⁿ dx,      for n = 1:  F = k_φ W A(z),

A(z) the submerged area of the profile (a circular segment, then a half disc plus a
rectangle 2R (z − R)). The stance sinkage solves ``F(z) = load`` (statically, the leg
pressed vertically: Li et al.'s intrusion phase, after which the sand under the leg
solidifies and the leg rotates).

**Stride.** On firm ground a stance advances the body 2R (the preset's ``v = 2Rω/π``: two
stances of a half turn per cycle). The leg's rim moves at Rω; before it bears it must
intrude the sinkage z, which takes a rotation of ``z / R`` of the stance's half turn π, so

    stride = 2R (1 − z / (π R)) (1 − i),

where the tripod's deepest leg sets z (the body is carried once all three bear) and i is
the shear slip below. This is not the rotary-walking formula of the risk model (SPEC §5.1):
there the chord of the hip's circle shrinks with depth and vanishes at 2R − h; here the
loss is linear in the intrusion and the rover fails by high-centring instead.

**Thrust and shear slip.** A stance leg's foothold is sheared over ``i · 2R``; with
Janosi–Hanamoto over the footprint the tripod's thrust is
``H(i) = Σ (c W L_k + W_k tan φ) · (1 − (1 − e^(−x))/x)``, ``x = 2R i / K``. It must
overcome the external resistance (a grade); on level ground i = 0. If even i = 1 gives
less: immobilised ("thrust").

**Immobilisation by high-centring.** The hips sit at mid-thickness of the body and a C-leg
reaches a diameter 2R below its hip, so the belly clears the ground by ``2R − t/2``
(t the body thickness: 11.5 cm on the full-scale rover). A stance leg sunk deeper rests the
body on the soil: the legs cannot lift it out and the rover is immobilised.

Load sharing: a tripod (front and rear leg on one side, middle leg on the other) under a
centred body is statically determinate: the middle leg carries half the weight, the others
a quarter each.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from lsrc_env.terramechanics import _kernels as K
from lsrc_env.terramechanics.soil import BekkerSoil, soil_from_alpha
from lsrc_env.terramechanics.wheel import REASONS

__all__ = [
    "TRIPOD_LOAD_SHARES",
    "TripodStance",
    "c_leg_bearing_n",
    "c_leg_contact_length_m",
    "c_leg_sinkage_m",
    "tripod_stance",
]

#: Load shares of the (front, middle, rear) legs of a tripod under a centred body.
TRIPOD_LOAD_SHARES = (0.25, 0.5, 0.25)


def _geometry(radius_m, width_m) -> tuple[float, float]:
    r, w = float(radius_m), float(width_m)
    if not (math.isfinite(r) and r > 0):
        raise ValueError(f"radius_m must be a finite number > 0, got {radius_m!r}")
    if not (math.isfinite(w) and w > 0):
        raise ValueError(f"width_m must be a finite number > 0, got {width_m!r}")
    return r, w


def c_leg_bearing_n(soil: BekkerSoil, radius_m: float, width_m: float, sinkage_m):
    """Vertical force the soil exerts on a C-leg pressed to ``sinkage_m`` (vectorised).

    Args:
        soil: the soil (k_φ and n are used; fields broadcast against the sinkage).
        radius_m: leg radius R [m].
        width_m: leg width W [m].
        sinkage_m: sinkage z [m], >= 0, any shape.

    Returns:
        Force [N] of the broadcast shape (float for scalar input).
    """
    r, w = _geometry(radius_m, width_m)
    z, kphi, n = np.broadcast_arrays(np.asarray(sinkage_m, dtype=float),
                                     np.asarray(soil.k_phi_npm_n2, dtype=float),
                                     np.asarray(soil.n, dtype=float))
    if not np.all(np.isfinite(z) & (z >= 0)):
        raise ValueError("sinkage_m must be finite and >= 0")
    out = np.array([K.leg_bearing(float(k), float(e), r, w, float(d))
                    for d, k, e in zip(z.ravel(), kphi.ravel(), n.ravel())]).reshape(z.shape)
    return float(out) if out.ndim == 0 else out


def c_leg_sinkage_m(load_n, soil: BekkerSoil, radius_m: float, width_m: float):
    """Sinkage at which a C-leg's profile carries ``load_n`` (vectorised).

    Args:
        load_n: leg load [N], >= 0, any shape.
        soil: the soil (fields broadcast against the load).
        radius_m: leg radius R [m].
        width_m: leg width W [m].

    Returns:
        Sinkage [m] of the broadcast shape (float for scalar input).
    """
    r, w = _geometry(radius_m, width_m)
    load, kphi, n = np.broadcast_arrays(np.asarray(load_n, dtype=float),
                                        np.asarray(soil.k_phi_npm_n2, dtype=float),
                                        np.asarray(soil.n, dtype=float))
    if not np.all(np.isfinite(load) & (load >= 0)):
        raise ValueError("load_n must be finite and >= 0")
    out = np.array([K.leg_sinkage(float(f), float(k), float(e), r, w) if f > 0 else 0.0
                    for f, k, e in zip(load.ravel(), kphi.ravel(), n.ravel())])
    out = out.reshape(load.shape)
    return float(out) if out.ndim == 0 else out


def c_leg_contact_length_m(radius_m: float, sinkage_m):
    """Surface chord of a C-leg's profile, ``2√(2Rz − z²)`` up to 2R [m] (vectorised)."""
    r = float(radius_m)
    if not (math.isfinite(r) and r > 0):
        raise ValueError(f"radius_m must be a finite number > 0, got {radius_m!r}")
    z = np.asarray(sinkage_m, dtype=float)
    if not np.all(np.isfinite(z) & (z >= 0)):
        raise ValueError("sinkage_m must be finite and >= 0")
    zc = np.minimum(z, r)
    out = 2.0 * np.sqrt(zc * (2.0 * r - zc))
    return float(out) if out.ndim == 0 else out


class TripodStance(NamedTuple):
    """One tripod's stance (:func:`tripod_stance`).

    Attributes:
        sinkage_m: (3,) sinkage of the front, middle and rear leg [m].
        stride_fraction: the stance's advance over the firm-ground stride 2R, in [0, 1]
            (0 where immobilised).
        shear_slip: the shear slip i in [0, 1] (1 where immobilised).
        immobilised: True where the stance makes no progress.
        reason: "" if mobile, else "high_centred" or "thrust".
    """

    sinkage_m: np.ndarray
    stride_fraction: float
    shear_slip: float
    immobilised: bool
    reason: str


def tripod_stance(alpha_ncm3, body_weight_n: float, *, leg_radius_m: float,
                  leg_width_m: float, belly_clearance_m: float,
                  resistance_n: float = 0.0) -> TripodStance:
    """A tripod's stance on the ground under each of its legs, in the twin's soil.

    Args:
        alpha_ncm3: (3,) field strength under the front, middle and rear leg [N/cm³].
        body_weight_n: weight of the rover with payload [N], shared 1/4, 1/2, 1/4.
        leg_radius_m: C-leg radius R [m].
        leg_width_m: C-leg width W [m].
        belly_clearance_m: sinkage at which the body rests on the soil [m].
        resistance_n: external resistance (grade) the stance must overcome [N].

    Returns:
        :class:`TripodStance`.

    Raises:
        ValueError: for a strength array not of shape (3,) or not > 0, or bad geometry.
    """
    alpha = np.asarray(alpha_ncm3, dtype=float)
    if alpha.shape != (3,):
        raise ValueError(f"alpha_ncm3 must have shape (3,) (front, middle, rear leg), got "
                         f"{alpha.shape}")
    r, w = _geometry(leg_radius_m, leg_width_m)
    weight = float(body_weight_n)
    if not (math.isfinite(weight) and weight > 0):
        raise ValueError(f"body_weight_n must be a finite number > 0, got {body_weight_n!r}")
    clearance = float(belly_clearance_m)
    if not (math.isfinite(clearance) and clearance > 0):
        raise ValueError(f"belly_clearance_m must be > 0, got {belly_clearance_m!r}")
    soil = soil_from_alpha(alpha)
    loads = weight * np.asarray(TRIPOD_LOAD_SHARES)
    sinkage = np.asarray(c_leg_sinkage_m(loads, soil, r, w), dtype=float)
    tan_phi = float(np.tan(np.radians(soil.friction_angle_deg)))
    fraction, i_shear, reason = K.stance(sinkage, loads, np.zeros(3, dtype=np.int64), 0,
                                         float(resistance_n), r, w, float(soil.cohesion_pa),
                                         tan_phi, float(soil.janosi_k_m), clearance)
    if reason != K.MOBILE:
        return TripodStance(sinkage, 0.0, 1.0, True, REASONS[reason])
    return TripodStance(sinkage, fraction, i_shear, False, "")
