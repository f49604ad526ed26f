"""The truth's soil: Bekker pressure–sinkage, Mohr–Coulomb and Janosi shear at field strength α.

One soil law serves every contact of every rover (wheel rims, C-legs, a wheeled chassis'
belly): the normal stress at depth d under a contact patch of Bekker width b is

    σ = k dⁿ,   k = max(k_c / b + k_φ, 0),

with b as Project Chrono's SCM computes it (``SCMTerrain.cpp``): ``1/b = P / (2A)`` of the
convex hull of the patch's grid nodes, and ``1/b = 0`` (no width term) for a hull under
1 cm². A W × L patch on nodes Δ apart has a hull of expected extents ``(W − Δ)⁺ × (L − Δ)⁺``
(a segment of length W on a grid of spacing Δ, at a random offset, spans W − Δ between its
first and last node); Δ = 0 is the continuous patch, ``b = W L / (W + L)``. The shear
strength is ``c + σ tan φ``, mobilised by a shear displacement j as ``1 − e^(−j/K)``.

Two named soils (``truth.soil`` in a config):

``bekker`` (default): the physically consistent reading of the paper's App. A.2.
    - k_φ = α · 10⁶ N/m³ and n = 1 (App. A.2; the penetrometer's linear force–depth law,
      SPEC §3: a plate pushed straight down meets p = α z whatever its size);
    - k_c = 0: with k_c ≠ 0 a toe of Bekker width b reads ``α = k_c/b + k_φ``, so two toes
      of different size read different α. The paper's two toes (Traveler, 12.7 mm, b = 6.35
      mm; Spirit, 8.6 cm², b ≈ 16.5 mm) read the sifted and raked cells alike
      (0.51 vs 0.60, 1.34 vs 1.21 N/cm³, paper l.118 and l.128): ``|k_c| (1/b_T − 1/b_S)``
      ≤ 0.13 N/cm³, i.e. |k_c| ≲ 1.3 kN/m², which moves a wheel's k by ≤ 0.02 N/cm³. The
      twin's −100 kN/m² would make the Traveler read 9.7 N/cm³ below the scout;
    - c = 1.3 kPa, φ = 31.1° (App. A.2: LETE sand's, Wong, *Theory of Ground Vehicles*,
      Table 2.3, the values Project Chrono's ``SynSCMTerrain.cpp`` quotes with LETE's
      k_c = +102 kN/m^(n+1)), K = 1.2 cm (App. A.2);
    - SCM's node grid Δ = 0: the continuous patch (with k_c = 0 the width term vanishes).

``chrono_twin``: the lab's public SCM twin verbatim, a named sensitivity case
    (QianLabUSC/kinematic_soft_terrain_simulator, ``VariableSoilParams::Set`` and the RHex
    run's ``SCMTerrain::Initialize``): k_φ = α · 10⁶, **k_c = −100 kN/m²**, n = 1,
    **c = 1.6 kPa** (the paper says 1.3), φ = 31.1°, K = 1.2 cm, mesh resolution
    **Δ = 3 cm**, and its cell values (``lsrc_env.scenarios.ames_chrono``). With k_c < 0 a
    patch narrower than ``b₀ = 0.1 m / α`` [α in N/cm³] bears nothing (SCM: the yield
    stress comes out tensile, is applied once, and the node is released by its
    uni-laterality check): the modulus is clamped at 0. A C-leg narrower than the grid
    covers one row of nodes, whose hull has no area, so SCM drops its width term.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "SOILS",
    "BekkerSoil",
    "SoilModel",
    "bearing_limit_alpha_ncm3",
    "bekker_width_m",
    "get_soil_model",
    "plate_modulus_npm3",
    "soil_from_alpha",
]

#: Hull area below which SCM drops the width term (``1/b = 0``) [m²].
SCM_MIN_HULL_AREA_M2 = 1e-4


def _finite(name: str, value, *, positive: bool = False, nonnegative: bool = False) -> None:
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if positive and not np.all(arr > 0):
        raise ValueError(f"{name} must be > 0, got {value!r}")
    if nonnegative and not np.all(arr >= 0):
        raise ValueError(f"{name} must be >= 0, got {value!r}")


@dataclass(frozen=True)
class SoilModel:
    """A named mapping from field strength α [N/cm³] to a Bekker–Mohr–Coulomb–Janosi soil.

    Attributes:
        name: registry key (``truth.soil``).
        k_phi_per_ncm3: k_φ [N/m^(n+2)] per unit of α [N/cm³].
        k_c_npm_n1: cohesive modulus k_c [N/m^(n+1)] (negative allowed).
        n: sinkage exponent.
        cohesion_pa: Mohr–Coulomb cohesion c [Pa].
        friction_angle_deg: friction angle φ [deg].
        janosi_k_m: Janosi–Hanamoto shear deformation modulus K [m].
        grid_m: SCM node spacing Δ for the Bekker width [m]; 0: the continuous patch.
        source: where the numbers come from (one line).
    """

    name: str
    k_phi_per_ncm3: float
    k_c_npm_n1: float
    n: float
    cohesion_pa: float
    friction_angle_deg: float
    janosi_k_m: float
    grid_m: float
    source: str

    def __post_init__(self) -> None:
        _finite("k_phi_per_ncm3", self.k_phi_per_ncm3, positive=True)
        _finite("k_c_npm_n1", self.k_c_npm_n1)
        _finite("n", self.n, positive=True)
        _finite("cohesion_pa", self.cohesion_pa, nonnegative=True)
        _finite("janosi_k_m", self.janosi_k_m, positive=True)
        _finite("grid_m", self.grid_m, nonnegative=True)
        if not 0.0 <= self.friction_angle_deg < 90.0:
            raise ValueError(f"friction_angle_deg must be in [0, 90), got "
                             f"{self.friction_angle_deg!r}")

    @property
    def tan_phi(self) -> float:
        """tan φ."""
        return math.tan(math.radians(self.friction_angle_deg))

    def soil(self, alpha_ncm3) -> BekkerSoil:
        """The soil at field strength α (vectorised).

        Args:
            alpha_ncm3: field strength α [N/cm³], > 0, any shape.

        Returns:
            :class:`BekkerSoil` whose ``k_phi_npm_n2`` has the input's shape (a float for
            scalar input), the other fields this model's constants.

        Raises:
            ValueError: if α is not finite and > 0.
        """
        alpha = np.asarray(alpha_ncm3, dtype=float)
        _finite("alpha_ncm3", alpha, positive=True)
        k_phi = self.k_phi_per_ncm3 * alpha
        return BekkerSoil(
            k_c_npm_n1=self.k_c_npm_n1, k_phi_npm_n2=float(k_phi) if k_phi.ndim == 0 else k_phi,
            n=self.n, cohesion_pa=self.cohesion_pa,
            friction_angle_deg=self.friction_angle_deg, janosi_k_m=self.janosi_k_m,
            grid_m=self.grid_m)


#: The named soils (module docstring).
SOILS: dict[str, SoilModel] = {
    "bekker": SoilModel(
        name="bekker", k_phi_per_ncm3=1.0e6, k_c_npm_n1=0.0, n=1.0, cohesion_pa=1.3e3,
        friction_angle_deg=31.1, janosi_k_m=1.2e-2, grid_m=0.0,
        source="paper App. A.2 (k_phi, n, c, phi, K); k_c = 0 from the two toes' agreement"),
    "chrono_twin": SoilModel(
        name="chrono_twin", k_phi_per_ncm3=1.0e6, k_c_npm_n1=-100.0e3, n=1.0,
        cohesion_pa=1.6e3, friction_angle_deg=31.1, janosi_k_m=1.2e-2, grid_m=0.03,
        source="QianLabUSC/kinematic_soft_terrain_simulator VariableSoilParams::Set, "
               "SCM mesh 0.03 m"),
}


def get_soil_model(name: str) -> SoilModel:
    """The named soil model.

    Raises:
        ValueError: an unknown name (the message lists the known ones).
    """
    try:
        return SOILS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown soil {name!r}; allowed: {', '.join(SOILS)}") from None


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
        grid_m: SCM node spacing Δ for the Bekker width of a patch [m], >= 0 (0: the
            continuous patch).
    """

    k_c_npm_n1: float | np.ndarray
    k_phi_npm_n2: float | np.ndarray
    n: float | np.ndarray
    cohesion_pa: float | np.ndarray
    friction_angle_deg: float | np.ndarray
    janosi_k_m: float | np.ndarray
    grid_m: float = 0.0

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
        _finite("grid_m", self.grid_m, nonnegative=True)

    @property
    def tan_phi(self) -> float | np.ndarray:
        """tan φ of the friction angle."""
        return np.tan(np.radians(self.friction_angle_deg))

    def scalar(self) -> BekkerSoil:
        """This soil with every field a Python float.

        Raises:
            ValueError: if a field holds more than one value.
        """
        values = {}
        for name in ("k_c_npm_n1", "k_phi_npm_n2", "n", "cohesion_pa", "friction_angle_deg",
                     "janosi_k_m", "grid_m"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.size != 1:
                raise ValueError(f"{name} holds {arr.size} values; a scalar soil needs one")
            values[name] = float(arr.reshape(()))
        return BekkerSoil(**values)


def soil_from_alpha(alpha_ncm3, model: str = "bekker") -> BekkerSoil:
    """The named soil at field strength α (vectorised): ``get_soil_model(model).soil(α)``.

    Args:
        alpha_ncm3: field strength α [N/cm³], > 0, any shape.
        model: ``"bekker"`` (default) or ``"chrono_twin"`` (:data:`SOILS`).

    Raises:
        ValueError: if α is not finite and > 0, or the model is unknown.
    """
    return get_soil_model(model).soil(alpha_ncm3)


def bekker_width_m(width_m, length_m, grid_m: float = 0.0):
    """Bekker width b of a W × L contact patch as SCM computes it (vectorised) [m].

    ``b = 2A/P = w l / (w + l)`` of the node hull, whose extents are ``w = (W − Δ)⁺``,
    ``l = (L − Δ)⁺`` on a grid of spacing Δ (``grid_m``; 0: ``w = W``, ``l = L``); 0 where
    the hull is under 1 cm², which SCM reads as ``1/b = 0`` (no width term).

    Args:
        width_m: patch width W [m], >= 0, any shape.
        length_m: patch length L [m], >= 0, broadcastable.
        grid_m: node spacing Δ [m], >= 0.
    """
    grid = float(grid_m)
    if not (math.isfinite(grid) and grid >= 0):
        raise ValueError(f"grid_m must be a finite number >= 0, got {grid_m!r}")
    w = np.maximum(np.asarray(width_m, dtype=float) - grid, 0.0)
    ell = np.maximum(np.asarray(length_m, dtype=float) - grid, 0.0)
    if np.any(np.isnan(w)) or np.any(np.isnan(ell)):
        raise ValueError("width_m and length_m must not be NaN")
    area = w * ell
    with np.errstate(invalid="ignore", divide="ignore"):
        b = np.where(area >= SCM_MIN_HULL_AREA_M2, area / np.where(w + ell > 0, w + ell, 1.0),
                     0.0)
    return float(b) if b.ndim == 0 else b


def plate_modulus_npm3(soil: BekkerSoil, b_m):
    """Bearing modulus of a contact patch, ``max(k_c / b + k_φ, 0)`` [N/m^(n+2)].

    A contact on which the Bekker modulus is negative bears nothing (module docstring).

    Args:
        soil: the soil (fields broadcast against ``b_m``).
        b_m: the patch's Bekker width b [m], >= 0; b = 0 is SCM's ``1/b = 0`` (a patch
            whose hull has no area): the modulus is k_φ.

    Returns:
        The modulus, >= 0, of the broadcast shape (a float for scalar input).
    """
    b = np.asarray(b_m, dtype=float)
    if np.any(b < 0) or np.any(np.isnan(b)):
        raise ValueError("b_m must be >= 0")
    k_c = np.asarray(soil.k_c_npm_n1, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        width_term = np.where(b > 0, k_c / np.where(b > 0, b, 1.0), 0.0)
    modulus = np.maximum(width_term + soil.k_phi_npm_n2, 0.0)
    return float(modulus) if modulus.ndim == 0 else modulus


def bearing_limit_alpha_ncm3(b_m: float, model: str = "chrono_twin") -> float:
    """Field strength below which a patch of Bekker width b bears nothing,
    ``α₀ = −k_c / (b · k_φ per α)`` [N/cm³] (0 for a soil with k_c >= 0)."""
    if not (math.isfinite(b_m) and b_m > 0):
        raise ValueError(f"b_m must be a finite number > 0, got {b_m!r}")
    soil = get_soil_model(model)
    return max(-soil.k_c_npm_n1 / (b_m * soil.k_phi_per_ncm3), 0.0)
