"""Bekker–Mohr–Coulomb–Janosi soil, and the paper's mapping from field strength (App. A.2).

The paper's Chrono SCM twin of the Ames testbed sets, in every cell, from the Traveler
strength α [N/cm³]:

    k_φ = α · 10⁶ N/m^(n+2),  k_c = −100 · 10³ N/m^(n+1),  n = 1,
    c = 1.3 · 10³ Pa,  φ = 31.1°,  K = 1.2 · 10⁻² m

(the cohesion, friction angle and shear modulus are those of LETE sand). With n = 1, k_φ in
SI equals α in SI: a plate of any width *without* the Bekker width term has the
penetration law p = α z that the penetrometer measures (SPEC §3).

**Bekker's width term and negative bearing.** The pressure–sinkage law is
``p = (k_c / b + k_φ) zⁿ``. SCM computes the width of each contact patch as
``b = 2 A / P`` (area over half the perimeter of the convex hull of the patch's grid
nodes; a W × L rectangle gives ``W L / (W + L)``, a long strip its width, a disc its
radius: Bekker's conventions in the limits). With the twin's negative k_c the modulus
``k_c / b + k_φ = (α − 0.1 m / b) · 10⁶`` is negative on every contact narrower than
``b₀ = −k_c / k_φ = 0.1 m / α`` [α in N/cm³]. Two cases, handled differently:

- *Plate-like contacts (wheel rims).* A soil cannot pull a contact down: where the
  modulus is ≤ 0 it bears nothing and the contact sinks until its footprint is wide
  enough (SCM: the yield stress comes out tensile, is applied once, after which the
  elastic trial is negative and the node is released by its uni-laterality check). We
  clamp the modulus at 0 (:func:`plate_modulus_npm3`). A wheel whose axle-deep footprint
  is still narrower than b₀ has no bearing at all: it is immobilised.
- *Narrow intruders (C-legs, the penetrometer itself).* α is measured with a 12.7 mm
  toe (b = 6.35 mm); read literally, the width term would give that toe the modulus
  α − 15.7 N/cm³ < 0 on every Ames cell, i.e. the measurement that defines α could not
  exist. The soil demonstrably bears narrow intruders with the penetration modulus
  ``k_φ``. SCM too drops the term (``1/b = 0``) for patches it cannot resolve as a plate
  (hull area below 1 cm²: on a grid coarser than a leg's width, the leg's patch is a
  single row of nodes, whose hull has no area). And the twin's RHex crossed
  1–4 N/cm³ ground with 40 kg: with the width term its 2.75 cm legs (b ≤ 2.75 cm) would
  have had no bearing below 3.6 N/cm³. Legs therefore bear with ``k_φ`` alone.

References: Bekker (1969) *Introduction to Terrain-Vehicle Systems*; Wong, *Theory of
Ground Vehicles*; Project Chrono SCM
(``SCMTerrain.cpp``: contact-patch ``1/b = P / (2A)``, zero for patches under 1 cm²;
uni-lateral normal stress); the paper, App. A.2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.constants import g as G_MPS2

__all__ = [
    "LHS1_DENSITY_KGPM3",
    "TWIN_COHESION_PA",
    "TWIN_FRICTION_ANGLE_DEG",
    "TWIN_JANOSI_K_M",
    "TWIN_K_C",
    "TWIN_K_PHI_PER_NCM3",
    "TWIN_N",
    "BekkerSoil",
    "bearing_limit_alpha_ncm3",
    "footprint_width_m",
    "plate_modulus_npm3",
    "soil_from_alpha",
]

#: App. A.2: k_φ [N/m^(n+2)] per unit of field strength [N/cm³] ("matrix_value × 10⁶").
TWIN_K_PHI_PER_NCM3 = 1.0e6
#: App. A.2: cohesive modulus k_c [N/m^(n+1)] of every cell.
TWIN_K_C = -100.0e3
#: App. A.2: sinkage exponent n.
TWIN_N = 1.0
#: App. A.2: Mohr–Coulomb cohesion c [Pa].
TWIN_COHESION_PA = 1.3e3
#: App. A.2: Mohr–Coulomb friction angle φ [deg].
TWIN_FRICTION_ANGLE_DEG = 31.1
#: App. A.2: Janosi–Hanamoto shear deformation modulus K [m].
TWIN_JANOSI_K_M = 1.2e-2
#: Bulk density of LHS-1 between its loose (~1.3 g/cm³) and compacted (~1.7 g/cm³) states
#: [kg/m³]. Only the weight term of the bulldozing resistance uses it (small next to the
#: cohesion term at the sinkages that matter).
LHS1_DENSITY_KGPM3 = 1.5e3


def _finite(name: str, value, *, positive: bool = False, nonnegative: bool = False) -> None:
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if positive and not np.all(arr > 0):
        raise ValueError(f"{name} must be > 0, got {value!r}")
    if nonnegative and not np.all(arr >= 0):
        raise ValueError(f"{name} must be >= 0, got {value!r}")


@dataclass(frozen=True)
class BekkerSoil:
    """A Bekker–Mohr–Coulomb–Janosi soil (SI units); fields may be arrays of one shape.

    Attributes:
        k_c_npm_n1: cohesive modulus k_c [N/m^(n+1)] (negative values allowed: see the
            module docstring).
        k_phi_npm_n2: frictional modulus k_φ [N/m^(n+2)], > 0.
        n: sinkage exponent, > 0.
        cohesion_pa: Mohr–Coulomb cohesion c [Pa], >= 0.
        friction_angle_deg: Mohr–Coulomb friction angle φ [deg], in [0, 90).
        janosi_k_m: Janosi–Hanamoto shear deformation modulus K [m], > 0.
        density_kgpm3: bulk density ρ [kg/m³], >= 0 (bulldozing only).
    """

    k_c_npm_n1: float | np.ndarray
    k_phi_npm_n2: float | np.ndarray
    n: float | np.ndarray
    cohesion_pa: float | np.ndarray
    friction_angle_deg: float | np.ndarray
    janosi_k_m: float | np.ndarray
    density_kgpm3: float | np.ndarray = LHS1_DENSITY_KGPM3

    def __post_init__(self) -> None:
        _finite("k_c_npm_n1", self.k_c_npm_n1)
        _finite("k_phi_npm_n2", self.k_phi_npm_n2, positive=True)
        _finite("n", self.n, positive=True)
        _finite("cohesion_pa", self.cohesion_pa, nonnegative=True)
        _finite("friction_angle_deg", self.friction_angle_deg, nonnegative=True)
        if not np.all(np.asarray(self.friction_angle_deg, dtype=float) < 90.0):
            raise ValueError(f"friction_angle_deg must be in [0, 90), got "
                             f"{self.friction_angle_deg!r}")
        _finite("janosi_k_m", self.janosi_k_m, positive=True)
        _finite("density_kgpm3", self.density_kgpm3, nonnegative=True)

    @property
    def tan_phi(self) -> float | np.ndarray:
        """tan φ of the friction angle."""
        return np.tan(np.radians(self.friction_angle_deg))

    @property
    def unit_weight_npm3(self) -> float | np.ndarray:
        """Unit weight γ = ρ g [N/m³]."""
        return self.density_kgpm3 * G_MPS2

    def scalar(self) -> BekkerSoil:
        """This soil with every field a Python float.

        Raises:
            ValueError: if a field holds more than one value.
        """
        values = {}
        for name in ("k_c_npm_n1", "k_phi_npm_n2", "n", "cohesion_pa", "friction_angle_deg",
                     "janosi_k_m", "density_kgpm3"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.size != 1:
                raise ValueError(f"{name} holds {arr.size} values; a scalar soil needs one")
            values[name] = float(arr.reshape(()))
        return BekkerSoil(**values)


def soil_from_alpha(alpha_ncm3) -> BekkerSoil:
    """The paper's App. A.2 soil at field strength α (vectorised).

    Args:
        alpha_ncm3: field strength α [N/cm³], > 0, any shape.

    Returns:
        :class:`BekkerSoil` with ``k_phi_npm_n2 = α · 10⁶`` of the input's shape (a float
        for scalar input) and the twin's constant k_c, n, c, φ, K.

    Raises:
        ValueError: if α is not finite and > 0.
    """
    alpha = np.asarray(alpha_ncm3, dtype=float)
    _finite("alpha_ncm3", alpha, positive=True)
    k_phi = TWIN_K_PHI_PER_NCM3 * alpha
    return BekkerSoil(
        k_c_npm_n1=TWIN_K_C, k_phi_npm_n2=float(k_phi) if k_phi.ndim == 0 else k_phi,
        n=TWIN_N, cohesion_pa=TWIN_COHESION_PA, friction_angle_deg=TWIN_FRICTION_ANGLE_DEG,
        janosi_k_m=TWIN_JANOSI_K_M)


def footprint_width_m(width_m, length_m):
    """SCM's Bekker width of a W × L rectangular footprint, ``b = 2A/P = W L / (W + L)`` [m].

    Args:
        width_m: footprint width W [m], >= 0, any shape.
        length_m: footprint length L [m], >= 0, broadcastable.

    Returns:
        b [m] (0 where W + L = 0).
    """
    w = np.asarray(width_m, dtype=float)
    ell = np.asarray(length_m, dtype=float)
    total = w + ell
    with np.errstate(invalid="ignore", divide="ignore"):
        b = np.where(total > 0, w * ell / np.where(total > 0, total, 1.0), 0.0)
    return float(b) if b.ndim == 0 else b


def plate_modulus_npm3(soil: BekkerSoil, b_m):
    """Bearing modulus of a plate-like contact, ``max(k_c / b + k_φ, 0)`` [N/m^(n+2)].

    A contact on which the Bekker modulus is negative bears nothing (module docstring).

    Args:
        soil: the soil (fields broadcast against ``b_m``).
        b_m: the contact's Bekker width b [m], >= 0; b = 0 bears nothing when k_c < 0 and
            is the k_φ limit when k_c = 0.

    Returns:
        The modulus, >= 0, of the broadcast shape (a float for scalar input).
    """
    b = np.asarray(b_m, dtype=float)
    if np.any(b < 0) or np.any(np.isnan(b)):
        raise ValueError("b_m must be >= 0")
    k_c = np.asarray(soil.k_c_npm_n1, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        width_term = np.where(k_c == 0, 0.0, k_c / np.where(b > 0, b, 0.0))
    modulus = np.maximum(width_term + soil.k_phi_npm_n2, 0.0)
    modulus = np.where(np.isnan(modulus), 0.0, modulus)
    return float(modulus) if modulus.ndim == 0 else modulus


def bearing_limit_alpha_ncm3(b_m: float) -> float:
    """Field strength below which a plate of Bekker width b has no bearing in the twin's
    soil, ``α₀ = −k_c / (b · 10⁶)`` [N/cm³]."""
    if not (math.isfinite(b_m) and b_m > 0):
        raise ValueError(f"b_m must be a finite number > 0, got {b_m!r}")
    return -TWIN_K_C / (b_m * TWIN_K_PHI_PER_NCM3)
