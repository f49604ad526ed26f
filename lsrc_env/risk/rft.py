"""Wheeled rover traversal model: granular resistive force theory (RFT).

Generic RFT stresses (Li, Zhang & Goldman 2013) integrated over the leading rim of a rigid
wheel (Agarwal et al. 2019/2021), solved for the self-propelled steady state
``F_z = m g`` and ``F_x = 0`` (SPEC §5.2).

Sign convention (the derivation and the checks are in ``docs/physics/risk.md``). Rover frame:
x forward (the direction of travel), z up. A rim element at polar angle θ from the bottom
of the wheel (θ > 0 towards the front, leading rim 0 ≤ θ ≤ θ0) moves, in units of ωR, with
velocity ``(1 - s - cos θ, -sin θ)``. Li et al.'s angles are then

- attack angle ``β = +θ``: the element's tangent is tilted leading-edge-up by θ;
- intrusion angle ``γ = atan2(sin θ, 1 - s - cos θ)``: the direction of motion measured
  *downwards* from the forward horizontal (γ = π/2 is straight down, where the generic
  ``α_z(0, π/2) = 1``);

and the stresses per unit depth act as ``(σ_x, σ_z) = ζ (-α_x, α_z) |z|``: Li's α_x is
positive when it *opposes* the horizontal part of the motion. Only this reading makes the
generic stresses dissipative (their power is negative over the whole fitted (β, γ) domain);
the paper's literal ``β = -θ, γ = atan2(-sin θ, ·)`` gives soil forces that push a
non-slipping wheel forward and has no physical steady state; ``β = -θ`` with Li's γ gives
net thrust at every sinkage and slip, so no balance either.

Everything is dimensionless: forces in units of ``ζ R² ℓ``, torque in ``ζ R³ ℓ``; the
steady state depends only on ``W̃ = m g / (ζ R² ℓ)``. Maps use a table in W̃ built once
(:func:`wheel_steady_state`); :func:`wheel_steady_state_direct` solves the equations.

The scout's strength sets the material scaling, ``ζ = c α_z`` with c = 1 (paper:
"ζ ∝ α_z"; the generic flat-plate stress is 1 per unit ζ: :data:`ZETA_PER_ALPHA`), and a
rover is immobilised where its wheels sink to the axle (W̃ above the no-solution limit) or
where the steady axle torque exceeds its motor limit (:meth:`WheeledParams.critical_w_tilde`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.constants import g as G_MPS2
from scipy.interpolate import PchipInterpolator
from scipy.optimize import brentq

from lsrc_env.errors import check_payload_kg

__all__ = [
    "RFT_GENERIC_COEFFS",
    "ZETA_PER_ALPHA",
    "WheelForces",
    "WheelSteadyState",
    "WheeledParams",
    "alpha_x",
    "alpha_z",
    "max_w_tilde",
    "rim_angles",
    "slip_and_torque_ratio",
    "slip_and_torque_ratio_at",
    "w_tilde_at_torque_ratio",
    "wheel_forces",
    "wheel_steady_state",
    "wheel_steady_state_direct",
]

#: Generic Fourier coefficients of granular RFT (Li, Zhang & Goldman 2013; SPEC §5.2).
RFT_GENERIC_COEFFS = {
    "A00": 0.206, "A10": 0.169, "B11": 0.212, "B01": 0.358, "B-11": 0.055,
    "C11": -0.124, "C01": 0.253, "C-11": 0.007, "D10": 0.088,
}
_C = RFT_GENERIC_COEFFS

#: ζ / α_z: the RFT material scaling per unit scout strength (paper: "ζ ∝ α_z"). The generic
#: coefficients are normalised so that a flat plate pushed straight down meets
#: α_z(0, π/2) = 1.000 per unit ζ (Li, Zhang & Goldman 2013; SPEC §5.2), and that is what the
#: scout's toe measures: ζ = α_z, c = 1. Nothing here is fitted (docs/physics/calibration.md).
ZETA_PER_ALPHA = 1.0

# Gauss-Legendre order of the rim integral: with 128 nodes forces and torque agree with
# adaptive quadrature to < 1e-6 of F_z over 0 < θ0 ≤ π/2, 0 ≤ s ≤ 1 (tested); 64 nodes
# leave 2e-3 errors in the torque near the axle.
_N_QUAD = 128
_QUAD_X, _QUAD_W = np.polynomial.legendre.leggauss(_N_QUAD)
_QUAD_X = 0.5 * (_QUAD_X + 1.0)  # nodes on [0, 1]
_QUAD_W = 0.5 * _QUAD_W

_HALF_PI = 0.5 * np.pi
# Size of the uniform W̃ table (in W̃**(1/3), see _wheel_table) and of the θ0 samples it is
# interpolated from.
_TABLE_SIZE = 4097
_N_THETA0_SAMPLES = 600


def alpha_z(beta_rad, gamma_rad, zeta_ncm3=1.0):
    """Vertical RFT stress per unit depth, ``α_z(β, γ)`` (SPEC §5.2).

    Args:
        beta_rad: attack angle β [rad], any shape.
        gamma_rad: intrusion angle γ [rad] (π/2 = moving straight down), broadcastable.
        zeta_ncm3: material scaling ζ [N/cm³]; 1 gives the generic, dimensionless form.

    Returns:
        α_z in the units of ``zeta_ncm3`` (upward positive), broadcast shape.
    """
    b = np.asarray(beta_rad, dtype=float)
    g = np.asarray(gamma_rad, dtype=float)
    return zeta_ncm3 * (
        _C["A00"] + _C["A10"] * np.cos(2 * b) + _C["B11"] * np.sin(2 * b + g)
        + _C["B01"] * np.sin(g) + _C["B-11"] * np.sin(g - 2 * b)
    )


def alpha_x(beta_rad, gamma_rad, zeta_ncm3=1.0):
    """Horizontal RFT stress per unit depth, ``α_x(β, γ)`` (SPEC §5.2).

    Positive α_x opposes the horizontal component of the intruder's motion (see the module
    docstring); in the rover frame the horizontal stress is ``-α_x``.

    Args:
        beta_rad: attack angle β [rad], any shape.
        gamma_rad: intrusion angle γ [rad], broadcastable.
        zeta_ncm3: material scaling ζ [N/cm³]; 1 gives the generic, dimensionless form.

    Returns:
        α_x in the units of ``zeta_ncm3``, broadcast shape.
    """
    b = np.asarray(beta_rad, dtype=float)
    g = np.asarray(gamma_rad, dtype=float)
    return zeta_ncm3 * (
        _C["C11"] * np.cos(2 * b + g) + _C["C01"] * np.cos(g)
        + _C["C-11"] * np.cos(g - 2 * b) + _C["D10"] * np.sin(2 * b)
    )


def rim_angles(theta_rad, slip):
    """Li et al.'s attack and intrusion angles of a rim element of a driven wheel.

    Args:
        theta_rad: polar angle θ of the element from the bottom of the wheel [rad],
            positive towards the front.
        slip: slip ratio ``s = 1 - v / (ω R)``, broadcastable with ``theta_rad``.

    Returns:
        ``(beta_rad, gamma_rad)``: ``β = θ`` and ``γ = atan2(sin θ, 1 - s - cos θ)``.
    """
    theta = np.asarray(theta_rad, dtype=float)
    s = np.asarray(slip, dtype=float)
    gamma = np.arctan2(np.sin(theta), 1.0 - s - np.cos(theta))
    return np.broadcast_to(theta, gamma.shape), gamma


class WheelForces(NamedTuple):
    """Dimensionless rim forces of :func:`wheel_forces` (arrays of the broadcast shape).

    Attributes:
        fz: vertical force / (ζ R² ℓ), upward positive (supports the wheel load).
        fx: horizontal force / (ζ R² ℓ), forward positive (net thrust).
        torque: resistive torque about the axle / (ζ R³ ℓ); the motor supplies it.
    """

    fz: np.ndarray
    fx: np.ndarray
    torque: np.ndarray


def wheel_forces(theta0_rad, slip) -> WheelForces:
    """Integrate the RFT stresses over the leading rim ``0 ≤ θ ≤ θ0`` (paper Eq. force-torque).

    ``F̃_z = ∫ α_z (cos θ - cos θ0) dθ``, ``F̃_x = -∫ α_x (cos θ - cos θ0) dθ`` and
    ``τ̃ = ∫ (σ̃_x cos θ + σ̃_z sin θ) (cos θ - cos θ0) dθ`` with the angles of
    :func:`rim_angles` and the generic coefficients (ζ = 1).

    Args:
        theta0_rad: immersion angle θ0 [rad] in [0, π/2] (π/2: sunk to the axle).
        slip: slip ratio in [0, 1], broadcastable with ``theta0_rad``.

    Returns:
        :class:`WheelForces` of the broadcast shape.

    Raises:
        ValueError: if θ0 or the slip is outside its range.
    """
    theta0 = np.asarray(theta0_rad, dtype=float)
    s = np.asarray(slip, dtype=float)
    if not np.all((theta0 >= 0.0) & (theta0 <= _HALF_PI)):
        raise ValueError("theta0_rad must lie in [0, pi/2] (0: on the surface, pi/2: sunk "
                         "to the axle)")
    if not np.all((s >= 0.0) & (s <= 1.0)):
        raise ValueError("slip must lie in [0, 1]")
    t0 = theta0[..., None]
    theta = t0 * _QUAD_X
    # cos θ - cos θ0 written as a product: no cancellation for shallow sinkage.
    depth = 2.0 * np.sin(0.5 * (t0 + theta)) * np.sin(0.5 * (t0 - theta))
    beta, gamma = rim_angles(theta, s[..., None])
    sig_z = alpha_z(beta, gamma) * depth
    sig_x = -alpha_x(beta, gamma) * depth
    w = t0 * _QUAD_W
    return WheelForces(
        fz=np.sum(w * sig_z, axis=-1),
        fx=np.sum(w * sig_x, axis=-1),
        torque=np.sum(w * (sig_x * np.cos(theta) + sig_z * np.sin(theta)), axis=-1),
    )


class WheelSteadyState(NamedTuple):
    """Self-propelled steady state of a wheel for a dimensionless weight W̃.

    Floats for a scalar W̃, arrays of its shape otherwise. Where ``stuck`` (W̃ above the
    no-solution limit: the wheel sinks to its axle) ``slip`` is 1, ``theta0_rad`` is π/2,
    ``sinkage_over_r`` is 1 and ``torque_over_mgr`` keeps its value at the limit (the largest
    steady axle torque).

    Attributes:
        theta0_rad: immersion angle θ0 [rad].
        slip: slip ratio ``1 - v / (ω R)``.
        sinkage_over_r: sinkage / wheel radius, ``1 - cos θ0``.
        torque_over_mgr: axle torque / (wheel load × R).
        stuck: True where no steady state exists.
    """

    theta0_rad: np.ndarray | float
    slip: np.ndarray | float
    sinkage_over_r: np.ndarray | float
    torque_over_mgr: np.ndarray | float
    stuck: np.ndarray | bool


def _steady_slip(theta0_rad: float) -> float:
    """Slip at which the net thrust vanishes for the immersion angle θ0 (a scalar).

    F̃_x rises monotonically with slip at fixed θ0, negative at s = 0 (rolling resistance)
    and positive at s = 1 (spinning in place), so the root is unique and bracketed.
    """
    return brentq(lambda s: float(wheel_forces(theta0_rad, s).fx), 0.0, 1.0,
                  xtol=1e-14, rtol=1e-14)


@dataclass(frozen=True)
class _WheelTable:
    """Steady state on a uniform grid in ``c = W̃**(1/3)`` from 0 to the limit W̃."""

    w_max: float
    inv_dc: float
    slip: np.ndarray
    dslip: np.ndarray
    theta0: np.ndarray
    dtheta0: np.ndarray
    torque_ratio: np.ndarray
    dtorque_ratio: np.ndarray


@functools.lru_cache(maxsize=1)
def _wheel_table() -> _WheelTable:
    """Build the W̃ lookup table once (≈ 0.3 s): solve on θ0 samples, resample monotonically.

    Near W̃ → 0 the slip grows like W̃^0.7 and θ0 and the torque ratio like W̃^0.35, so
    the table is uniform in W̃^(1/3), where all three are close to linear.
    """
    # Denser samples at shallow sinkage, where W̃ (∝ θ0³) changes by orders of magnitude.
    theta0 = _HALF_PI * np.linspace(0.0, 1.0, _N_THETA0_SAMPLES + 1)[1:] ** 1.5
    slip = np.array([_steady_slip(t) for t in theta0])
    f = wheel_forces(theta0, slip)
    cbrt_w = np.concatenate([[0.0], np.cbrt(f.fz)])
    if not np.all(np.diff(cbrt_w) > 0):
        raise RuntimeError("steady-state W̃ is not monotone in θ0: RFT table cannot be built")
    grid = np.linspace(0.0, cbrt_w[-1], _TABLE_SIZE)

    def resample(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        v = PchipInterpolator(cbrt_w, np.concatenate([[0.0], values]))(grid)
        return v, np.append(np.diff(v), 0.0)

    s_tab, ds_tab = resample(slip)
    t_tab, dt_tab = resample(theta0)
    r_tab, dr_tab = resample(f.torque / f.fz)
    return _WheelTable(w_max=float(f.fz[-1]), inv_dc=(_TABLE_SIZE - 1) / cbrt_w[-1],
                       slip=s_tab, dslip=ds_tab, theta0=t_tab, dtheta0=dt_tab,
                       torque_ratio=r_tab, dtorque_ratio=dr_tab)


def max_w_tilde() -> float:
    """The no-solution limit W̃_max (θ0 = π/2): above it the wheel is immobilised."""
    return _wheel_table().w_max


def _as_w_tilde(w_tilde) -> np.ndarray:
    w = np.asarray(w_tilde, dtype=float)
    if not np.all(w >= 0.0):  # also rejects NaN
        raise ValueError("w_tilde must be >= 0 (m g / (zeta R^2 l)); use inf for zeta <= 0")
    return w


def _pack(w: np.ndarray, theta0, slip, ratio, stuck) -> WheelSteadyState:
    sinkage = 1.0 - np.cos(theta0)
    if w.ndim == 0:
        return WheelSteadyState(float(theta0), float(slip), float(sinkage), float(ratio),
                                bool(stuck))
    return WheelSteadyState(theta0, slip, sinkage, ratio, stuck)


def _table_position(w_tilde) -> tuple[_WheelTable, np.ndarray, np.ndarray, np.ndarray]:
    """(table, cell index, fraction within the cell, stuck) of W̃ in the cached table."""
    w = _as_w_tilde(w_tilde)
    tab = _wheel_table()
    pos = np.minimum(np.cbrt(w) * tab.inv_dc, _TABLE_SIZE - 1)
    i = pos.astype(np.intp)
    return tab, i, pos - i, w > tab.w_max


def _slip_and_ratio_at(tab: _WheelTable, i, frac, stuck) -> tuple[np.ndarray, np.ndarray]:
    slip = np.where(stuck, 1.0, tab.slip[i] + frac * tab.dslip[i])
    return slip, tab.torque_ratio[i] + frac * tab.dtorque_ratio[i]


def slip_and_torque_ratio(w_tilde, stuck=None) -> tuple[np.ndarray, np.ndarray]:
    """``(slip, torque_over_mgr)`` of :func:`wheel_steady_state` only (arrays): the part maps
    need, without the sinkage.

    Args:
        w_tilde: W̃ >= 0, any shape.
        stuck: where to report slip 1, broadcastable bool; default W̃ > W̃_max. A rover
            passes its own criterion (e.g. α < α* with the torque limit), so that the
            boundary of slip 1 is exactly its critical strength.
    """
    tab, i, frac, beyond = _table_position(w_tilde)
    return _slip_and_ratio_at(tab, i, frac, beyond if stuck is None else stuck)


def slip_and_torque_ratio_at(w_tilde: float, stuck: bool | None = None) -> tuple[float, float]:
    """:func:`slip_and_torque_ratio` of one W̃ in Python floats (the same values; a rover
    evaluates this at the true strength under it every step)."""
    if not w_tilde >= 0.0:  # also rejects NaN
        raise ValueError("w_tilde must be >= 0 (m g / (zeta R^2 l)); use inf for zeta <= 0")
    tab = _wheel_table()
    pos = min(float(np.cbrt(w_tilde)) * tab.inv_dc, float(_TABLE_SIZE - 1))  # numpy's cbrt
    i = int(pos)
    frac = pos - i
    if stuck is None:
        stuck = w_tilde > tab.w_max
    slip = 1.0 if stuck else float(tab.slip[i] + frac * tab.dslip[i])
    return slip, float(tab.torque_ratio[i] + frac * tab.dtorque_ratio[i])


def w_tilde_at_torque_ratio(torque_over_mgr: float) -> float:
    """The W̃ at which the steady axle torque reaches ``torque_over_mgr`` (× wheel load × R).

    The inverse of the table's torque ratio (strictly increasing in W̃, tested), in the
    table's own piecewise-linear interpolation, so that a look-up at the returned W̃ gives
    the ratio back.

    Args:
        torque_over_mgr: torque ratio >= 0.

    Returns:
        W̃ in [0, W̃_max]; ``inf`` if the ratio exceeds the largest steady torque ratio (the
        one at W̃_max: the torque never reaches it).

    Raises:
        ValueError: if the ratio is negative or NaN.
    """
    if not torque_over_mgr >= 0.0:
        raise ValueError(f"torque_over_mgr must be >= 0, got {torque_over_mgr!r}")
    tab = _wheel_table()
    if torque_over_mgr > tab.torque_ratio[-1]:
        return math.inf
    i = min(int(np.searchsorted(tab.torque_ratio, torque_over_mgr, side="right")) - 1,
            _TABLE_SIZE - 2)
    frac = (torque_over_mgr - tab.torque_ratio[i]) / tab.dtorque_ratio[i]
    return float(((i + frac) / tab.inv_dc) ** 3)


def wheel_steady_state(w_tilde) -> WheelSteadyState:
    """Steady state for the dimensionless weight ``W̃ = m g / (ζ R² ℓ)`` from the cached table.

    Linear interpolation on a 4097-point table (uniform in W̃^(1/3)) built once from
    direct solves; no nonlinear solve per call. Agrees with
    :func:`wheel_steady_state_direct` to ~1e-5 in slip and torque ratio.

    Args:
        w_tilde: W̃ >= 0, scalar or array (``inf`` for ground without strength).

    Returns:
        :class:`WheelSteadyState` of the input's shape.

    Raises:
        ValueError: if any W̃ is negative or NaN.
    """
    tab, i, frac, stuck = _table_position(w_tilde)
    slip, ratio = _slip_and_ratio_at(tab, i, frac, stuck)
    theta0 = tab.theta0[i] + frac * tab.dtheta0[i]
    return _pack(np.asarray(w_tilde), theta0, slip, ratio, stuck)


@functools.lru_cache(maxsize=1)
def _direct_limit() -> tuple[float, float]:
    """(W̃_max, torque ratio at W̃_max) solved directly at θ0 = π/2."""
    s = _steady_slip(_HALF_PI)
    f = wheel_forces(_HALF_PI, s)
    return float(f.fz), float(f.torque / f.fz)


def wheel_steady_state_direct(w_tilde) -> WheelSteadyState:
    """Steady state by solving ``F̃_z(θ0, s) = W̃``, ``F̃_x(θ0, s) = 0`` for every element.

    Nested bracketed root finding (the thrust root in s for each θ0, then W̃(θ0) = target),
    a few milliseconds per value: the reference for the table, not for maps.

    Args:
        w_tilde: W̃ >= 0, scalar or array.

    Returns:
        :class:`WheelSteadyState` of the input's shape (same conventions as
        :func:`wheel_steady_state`).

    Raises:
        ValueError: if any W̃ is negative or NaN.
    """
    w = _as_w_tilde(w_tilde)
    w_max, ratio_max = _direct_limit()
    flat = w.ravel()
    theta0 = np.full(flat.shape, _HALF_PI)
    slip = np.ones(flat.shape)
    ratio = np.full(flat.shape, ratio_max)
    for k, target in enumerate(flat):
        if target > w_max:
            continue
        if target == 0.0:
            theta0[k], slip[k], ratio[k] = 0.0, 0.0, 0.0
            continue

        def excess(t0: float, target: float = target) -> float:
            return float(wheel_forces(t0, _steady_slip(t0)).fz) - target

        theta0[k] = brentq(excess, 0.0, _HALF_PI, xtol=1e-14, rtol=1e-14)
        slip[k] = _steady_slip(theta0[k])
        ratio[k] = float(wheel_forces(theta0[k], slip[k]).torque) / target
    stuck = flat > w_max
    return _pack(w, theta0.reshape(w.shape), slip.reshape(w.shape),
                 ratio.reshape(w.shape), stuck.reshape(w.shape))


@dataclass(frozen=True)
class WheeledParams:
    """A rigid-wheeled rover with its load shared equally by its wheels.

    Attributes:
        chassis_mass_kg: rover mass without payload [kg].
        n_wheels: number of driven wheels sharing the load.
        wheel_radius_m: wheel radius R [m].
        wheel_width_m: wheel width ℓ [m].
        nominal_speed_mps: rim speed ωR [m/s], the speed at zero slip.
        torque_limit_nm: motor torque limit per wheel [N m]; a steady state that needs more
            is immobilisation.
        zeta_per_alpha: RFT material scaling per unit scout strength, ``ζ = c α_z``
            (default :data:`ZETA_PER_ALPHA`).
    """

    chassis_mass_kg: float
    n_wheels: int
    wheel_radius_m: float
    wheel_width_m: float
    nominal_speed_mps: float
    torque_limit_nm: float
    zeta_per_alpha: float = ZETA_PER_ALPHA

    def __post_init__(self) -> None:
        for name in ("chassis_mass_kg", "wheel_radius_m", "wheel_width_m",
                     "nominal_speed_mps", "zeta_per_alpha"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if not (isinstance(self.torque_limit_nm, (int, float)) and self.torque_limit_nm > 0):
            raise ValueError(f"torque_limit_nm must be a number > 0 (inf: no limit), got "
                             f"{self.torque_limit_nm!r}")
        if not (isinstance(self.n_wheels, (int, np.integer)) and self.n_wheels >= 1):
            raise ValueError(f"n_wheels must be an integer >= 1, got {self.n_wheels!r}")

    def wheel_load_n(self, payload_kg: float = 0.0) -> float:
        """Load per wheel, ``(chassis + payload) g / n_wheels`` [N]."""
        payload_kg = check_payload_kg(payload_kg)
        return (self.chassis_mass_kg + payload_kg) * G_MPS2 / self.n_wheels

    def w_tilde_times_alpha_ncm3(self, payload_kg: float = 0.0) -> float:
        """``W̃ · α_z = m g / (c R² ℓ)`` [N/cm³]: divide by the scout's strength α_z [N/cm³]
        to get W̃ (ζ = c α_z)."""
        r_cm = 100.0 * self.wheel_radius_m
        return self.wheel_load_n(payload_kg) / (
            self.zeta_per_alpha * r_cm * r_cm * 100.0 * self.wheel_width_m)

    def critical_w_tilde(self, payload_kg: float = 0.0) -> float:
        """W̃ above which the rover is immobilised: the no-solution limit W̃_max (the wheels
        sink to the axle), or the lower W̃ where the steady axle torque exceeds
        ``torque_limit_nm`` (the torque rises with W̃)."""
        ratio_limit = self.torque_limit_nm / (self.wheel_load_n(payload_kg) * self.wheel_radius_m)
        return min(max_w_tilde(), w_tilde_at_torque_ratio(ratio_limit))

    def torque_limited(self, payload_kg: float = 0.0) -> bool:
        """True if the motor torque limit, not the sinkage, sets the critical strength."""
        return self.critical_w_tilde(payload_kg) < max_w_tilde()

    def critical_alpha_ncm3(self, payload_kg: float = 0.0) -> float:
        """Strength below which the rover is immobilised (W̃ above
        :meth:`critical_w_tilde`: sunk to the axle, or above the torque limit) [N/cm³]."""
        return self.w_tilde_times_alpha_ncm3(payload_kg) / self.critical_w_tilde(payload_kg)
