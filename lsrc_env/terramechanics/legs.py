"""RHex-class C-legs on Bekker soil: rotary walking in one geometry, the leg's circle.

**The geometry** (rotary walking: Li, Umbanhowar, Komsuoglu, Koditschek & Goldman 2009,
PNAS 106:3029; Qian et al. 2015; the paper's Eq. 4, validated on its lab RHex). A C-leg is
a half circle of radius R (8.75 cm on the full-scale rover) and width W, the hip at one end.
In a stance the leg sinks until the soil carries its share of the weight, the sand under it
solidifies, and the leg pivots about the centre C of its circle: the hip, which lies on that
circle, swings over C from behind to ahead of it. Every quantity of the stance comes from
that one circle, sunk so that its bottom is at depth z (C at height R − z):

- **bearing**: pivoting, the arc sweeps the circle's lower segment, so the sand that must
  solidify, and bears it, is that segment: ``F(z) = W k ∫ d(x)ⁿ dx``,
  ``d(x) = z − R + √(R² − x²)`` over the surface chord ``L = 2√(2Rz − z²)`` (2R deeper);
  for n = 1, ``F = k W A(z)``, A the submerged area (a circular segment, then half a disc
  plus a rectangle 2R (z − R)); k the soil's modulus of the W × L patch
  (:mod:`~lsrc_env.terramechanics.soil`, b as SCM computes it, as for a wheel's footprint).
  The stance sinkage solves ``F(z) = load``.
- **stride**: between stances the body rests on its belly, the hips at mid-thickness, so
  the resting hip height is ``h = t/2`` (t the body thickness: 12 cm, h = 6 cm on the
  full-scale rover; the hips sit at mid-body on RHex-class robots). The pivot lifts the body
  while the hip is above h and advances it by the chord of the circle at that height,
  ``2R √(1 − u²)``, ``u = (h + z − R)/R``; the full stride 2R where u <= 0 (the hip rests
  below C: the leg walks as on firm ground). The nominal speed is two strides per cycle,
  ``4 R f``.
- **immobilisation**: as the ground softens u → 1: the circle's top sinks to the resting
  hip height, the legs no longer lift the body off its belly ("high_centred"). Slip
  ``1 − √(1 − u²)`` reaches the paper's 95 % (l.272–273) continuously on the way.

This is the rotary-walking model's kinematics with nothing fitted: where the risk model
(SPEC §5.1) has the intrusion ``m (g + Rω/Δt) / (n α R W)`` of an equivalent flat plate
R × W loaded by a fitted dynamic factor and a hip height fitted to the lab robot, the truth
has the segment's bearing under each leg's own load share and the body's geometry.

**Thrust and shear slip** (on grades). A stance leg's foothold is sheared over ``i · 2R``;
with Janosi–Hanamoto over the footprint the tripod's thrust is
``H(i) = Σ (c W L_k + W_k tan φ) · (1 − (1 − e^(−x))/x)``, ``x = 2R i / K``. It must
overcome the external resistance (a grade); on level ground i = 0. If even i = 1 gives
less: immobilised ("thrust").

Load sharing: a tripod (front and rear leg on one side, middle leg on the other) under a
centred body is statically determinate: the middle leg carries half the weight, the others
a quarter each; the deepest leg (the middle one on uniform ground) sets the tripod's stride.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from lsrc_env.terramechanics import _kernels as K
from lsrc_env.terramechanics.soil import BekkerSoil, soil_from_alpha
from lsrc_env.terramechanics.wheel import MAX_SLIP

__all__ = [
    "TRIPOD_LOAD_SHARES",
    "TripodStance",
    "c_leg_bearing_n",
    "c_leg_contact_length_m",
    "c_leg_sinkage_m",
    "stride_fraction",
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
    """Vertical force the soil exerts on a C-leg's circle sunk to ``sinkage_m`` (vectorised).

    Args:
        soil: the soil (k_φ, k_c, n and the grid are used; fields broadcast against the
            sinkage).
        radius_m: leg radius R [m].
        width_m: leg width W [m].
        sinkage_m: sinkage z [m], >= 0, any shape.

    Returns:
        Force [N] of the broadcast shape (float for scalar input).
    """
    r, w = _geometry(radius_m, width_m)
    z, kphi, kc, n = np.broadcast_arrays(np.asarray(sinkage_m, dtype=float),
                                         np.asarray(soil.k_phi_npm_n2, dtype=float),
                                         np.asarray(soil.k_c_npm_n1, dtype=float),
                                         np.asarray(soil.n, dtype=float))
    if not np.all(np.isfinite(z) & (z >= 0)):
        raise ValueError("sinkage_m must be finite and >= 0")
    grid = float(np.max(soil.grid_m))
    out = np.array([K.leg_bearing(float(k), float(c), float(e), r, w, grid, float(d))
                    for d, k, c, e in zip(z.ravel(), kphi.ravel(), kc.ravel(), n.ravel())]
                   ).reshape(z.shape)
    return float(out) if out.ndim == 0 else out


def c_leg_sinkage_m(load_n, soil: BekkerSoil, radius_m: float, width_m: float):
    """Sinkage at which a C-leg's circle carries ``load_n`` (vectorised).

    Args:
        load_n: leg load [N], >= 0, any shape.
        soil: the soil (fields broadcast against the load).
        radius_m: leg radius R [m].
        width_m: leg width W [m].

    Returns:
        Sinkage [m] of the broadcast shape (float for scalar input).
    """
    r, w = _geometry(radius_m, width_m)
    load, kphi, kc, n = np.broadcast_arrays(np.asarray(load_n, dtype=float),
                                            np.asarray(soil.k_phi_npm_n2, dtype=float),
                                            np.asarray(soil.k_c_npm_n1, dtype=float),
                                            np.asarray(soil.n, dtype=float))
    if not np.all(np.isfinite(load) & (load >= 0)):
        raise ValueError("load_n must be finite and >= 0")
    grid = float(np.max(soil.grid_m))
    out = np.array([K.leg_sinkage(float(f), float(k), float(c), float(e), r, w, grid)
                    if f > 0 else 0.0
                    for f, k, c, e in zip(load.ravel(), kphi.ravel(), kc.ravel(), n.ravel())])
    out = out.reshape(load.shape)
    return float(out) if out.ndim == 0 else out


def c_leg_contact_length_m(radius_m: float, sinkage_m):
    """Surface chord of a C-leg circle's lower segment, ``2√(2Rz − z²)`` up to 2R [m]
    (vectorised)."""
    r = float(radius_m)
    if not (math.isfinite(r) and r > 0):
        raise ValueError(f"radius_m must be a finite number > 0, got {radius_m!r}")
    z = np.asarray(sinkage_m, dtype=float)
    if not np.all(np.isfinite(z) & (z >= 0)):
        raise ValueError("sinkage_m must be finite and >= 0")
    zc = np.minimum(z, r)
    out = 2.0 * np.sqrt(zc * (2.0 * r - zc))
    return float(out) if out.ndim == 0 else out


def stride_fraction(sinkage_m, radius_m: float, hip_height_m: float):
    """Rotary walking's stride over its firm-ground 2R (module docstring), vectorised:
    ``√(1 − u²)``, ``u = (h + z − R)/R``, 1 where u <= 0, 0 where u >= 1.

    Args:
        sinkage_m: depth z of the leg circle's bottom [m], >= 0, any shape.
        radius_m: leg radius R [m].
        hip_height_m: resting hip height h [m], in [0, 2R).
    """
    r, h = float(radius_m), float(hip_height_m)
    if not (math.isfinite(r) and r > 0):
        raise ValueError(f"radius_m must be a finite number > 0, got {radius_m!r}")
    if not (math.isfinite(h) and 0 <= h < 2 * r):
        raise ValueError(f"hip_height_m must be in [0, 2 radius_m), got {hip_height_m!r}")
    z = np.asarray(sinkage_m, dtype=float)
    if not np.all(np.isfinite(z) & (z >= 0)):
        raise ValueError("sinkage_m must be finite and >= 0")
    out = np.vectorize(K.stride_fraction, otypes=[float])(z, r, h)
    return float(out) if out.ndim == 0 else out


class TripodStance(NamedTuple):
    """One tripod's stance (:func:`tripod_stance`).

    Attributes:
        sinkage_m: (3,) sinkage of the front, middle and rear leg [m].
        stride_fraction: the stance's stride over the firm-ground 2R, in [0, 1].
        shear_slip: the shear slip i in [0, 1] (1 where the legs cannot shear enough).
        slip: ``1 − stride_fraction · (1 − shear_slip)``, 1 where immobilised.
        immobilised: True where the slip reaches :data:`~lsrc_env.terramechanics.wheel.MAX_SLIP`.
        reason: "" if mobile, else "high_centred" or "thrust".
    """

    sinkage_m: np.ndarray
    stride_fraction: float
    shear_slip: float
    slip: float
    immobilised: bool
    reason: str


def tripod_stance(alpha_ncm3, body_weight_n: float, *, leg_radius_m: float,
                  leg_width_m: float, hip_height_m: float, resistance_n: float = 0.0,
                  soil: str = "bekker") -> TripodStance:
    """A tripod's stance on the ground under each of its legs.

    Args:
        alpha_ncm3: (3,) field strength under the front, middle and rear leg [N/cm³].
        body_weight_n: weight of the rover with payload [N], shared 1/4, 1/2, 1/4.
        leg_radius_m: C-leg radius R [m].
        leg_width_m: C-leg width W [m].
        hip_height_m: resting hip height h [m] (half the body thickness).
        resistance_n: external resistance (grade) the stance must overcome [N].
        soil: the soil model (``"bekker"`` or ``"chrono_twin"``).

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
    h = float(hip_height_m)
    if not (math.isfinite(h) and 0 <= h < 2 * r):
        raise ValueError(f"hip_height_m must be in [0, 2 leg_radius_m), got {hip_height_m!r}")
    s = soil_from_alpha(alpha, soil)
    loads = weight * np.asarray(TRIPOD_LOAD_SHARES)
    sinkage = np.asarray(c_leg_sinkage_m(loads, s, r, w), dtype=float)
    tan_phi = float(np.tan(np.radians(s.friction_angle_deg)))
    advance, stride, i_shear = K.stance(sinkage, loads, np.zeros(3, dtype=np.int64), 0,
                                        float(resistance_n), r, w, float(s.cohesion_pa),
                                        tan_phi, float(s.janosi_k_m), h)
    slip = 1.0 - advance
    if slip >= MAX_SLIP:
        reason = "high_centred" if 1.0 - stride >= MAX_SLIP else "thrust"
        return TripodStance(sinkage, stride, i_shear, 1.0, True, reason)
    return TripodStance(sinkage, stride, i_shear, slip, False, "")
