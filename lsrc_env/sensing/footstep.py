"""Simulated scout footsteps: the force–depth trace of one penetration.

Physics (SPEC §3). The soil resists a flat toe with f = A·α_z·z_s (z_s: soil penetration below
the surface), optionally with a brittle surface crust (a force peak, then a drop when it breaks)
or a second layer below a depth (a bilinear response). The probing leg is position-controlled:
its kinematic toe depth z descends at the gait's penetration speed until it reaches the gait's
depth limit or the force reaches its force limit, holds, then retracts. The toe is a spring in
series with the soil, so the kinematic depth the robot measures is

    z = z_s + δ_toe(f),

the soil penetration plus the toe's own deformation: on stiff ground the toe deforms, the depth
is overestimated and the strength underestimated (the paper's tamped-region bias).

Toe model. Spirit's toe is a rubber hemisphere, modelled as an elastomer shell: stiff until
it buckles (the dome flattens and inverts) and much softer after that, so its deformation is
bilinear in force, smoothed over ``buckling_width_n`` around the buckling load:

    δ(f) = f/k₁ + (1/k₂ − 1/k₁)·s·[softplus((f − f_b)/s) − softplus(−f_b/s)].

On soft ground the depth-limited press ends before the force reaches f_b and the toe barely
deforms, so soft regions are measured well; on stiff ground most of the stroke goes into the
buckled toe and the reading saturates near 2 N/cm³. A force-only law needs this softening:
a linear spring that explains the tamped reading reads raked ground too soft. The parameters
are calibrated (``docs/physics/sensing.md``) to the paper's Ames scout readings; the implied
deformation (~2 cm at 60 N) lumps every series compliance the leg kinematics does not see.

Noise: white force noise (the force is estimated from motor currents), white depth noise
(kinematics), and a per-step offset of the ground plane estimated from the stance toes. Pass
``rng=None`` for the noise-free trace (calibration, monotonicity checks).

Between-press variability (``Gait.press_strength_cv``). Repeated presses into one
preparation do not meet the same ground: the packing of the few cm³ under the toe differs from
press to press, and the real Traveler slopes of one preparation scatter by 11–14 % while the
stick-slip noise inside one press explains only 2–5 % of that
(``docs/physics/sensing.md``). Each press therefore sees the soil's strength times a packing
factor m, log-normal with mean 1 and coefficient of variation c = ``press_strength_cv``:

    α_press = m·α,  m = exp(s·ξ − s²/2),  s² = ln(1 + c²),  ξ ~ N(0, 1),

one standard normal drawn before the press (the crust, a cemented layer with its own field, is
not scaled). Every gait of :data:`GAITS` carries :data:`CALIBRATED_PRESS_STRENGTH_CV`,
calibrated to the real traces' between-press scatter (the factor is the ground's, not the
leg's, so both gaits take it; trot's extra scatter is in its sensor noise); with c = 0 nothing
is drawn and the traces are those of the sensor noise alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from lsrc_env.sensing import _kernels
from lsrc_env.sensing.estimator import (
    ForceDepthTrace,
    PenetrationEstimate,
    _fit_press,
    estimate_penetration,
)

__all__ = [
    "CALIBRATED_PRESS_STRENGTH_CV",
    "GAITS",
    "SPIRIT_TOE",
    "TRAVELER_PRESS",
    "TRAVELER_TOE",
    "ForceDepthTrace",
    "Gait",
    "RegolithFieldLike",
    "Toe",
    "apparent_alpha_ncm3",
    "measure_footstep",
    "measure_footsteps",
    "measure_ground",
    "simulate_footstep",
]


@dataclass(frozen=True)
class Toe:
    """A toe: contact area plus its force–deformation law (see the module docstring).

    Attributes:
        name: label.
        area_cm2: projected contact area A [cm²] used to turn slopes into α.
        stiffness_n_per_cm: stiffness k₁ before buckling [N/cm]; ``inf`` is rigid.
        buckling_force_n: force f_b at which the shell buckles [N]; ``inf``: never.
        post_buckling_stiffness_n_per_cm: stiffness k₂ after buckling [N/cm], ≤ k₁ (unused
            when the toe never buckles).
        buckling_width_n: force range s over which buckling sets in [N], > 0.
    """

    name: str
    area_cm2: float
    stiffness_n_per_cm: float = math.inf
    buckling_force_n: float = math.inf
    post_buckling_stiffness_n_per_cm: float = math.inf
    buckling_width_n: float = 1.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.area_cm2) and self.area_cm2 > 0):
            raise ValueError(f"area_cm2 must be finite and > 0, got {self.area_cm2}")
        if not self.stiffness_n_per_cm > 0:
            raise ValueError(f"stiffness_n_per_cm must be > 0 (inf: rigid), got "
                             f"{self.stiffness_n_per_cm}")
        if not self.buckling_force_n > 0:
            raise ValueError(f"buckling_force_n must be > 0 (inf: never), got "
                             f"{self.buckling_force_n}")
        if math.isfinite(self.buckling_force_n) and not (
            0 < self.post_buckling_stiffness_n_per_cm <= self.stiffness_n_per_cm
        ):
            raise ValueError(
                "post_buckling_stiffness_n_per_cm must be in (0, stiffness_n_per_cm="
                f"{self.stiffness_n_per_cm}], got {self.post_buckling_stiffness_n_per_cm}"
            )
        if not (math.isfinite(self.buckling_width_n) and self.buckling_width_n > 0):
            raise ValueError(f"buckling_width_n must be finite and > 0, got "
                             f"{self.buckling_width_n}")
        # Python floats whatever was passed (the compiled kernels take one argument type);
        # the law's kernel arguments (k₁, f_b, k₂, s) packed once.
        law = ("stiffness_n_per_cm", "buckling_force_n", "post_buckling_stiffness_n_per_cm",
               "buckling_width_n")
        for name in ("area_cm2", *law):
            object.__setattr__(self, name, float(getattr(self, name)))
        object.__setattr__(self, "_law", tuple(getattr(self, name) for name in law))

    def deformation_cm(self, force_n: np.ndarray) -> np.ndarray:
        """Toe compression δ(f) [cm] under normal force ``force_n`` [N] (≥ 0), same shape."""
        f = np.asarray(force_n, dtype=float)
        return _kernels.toe_deformations_cm(f.ravel(), *self._law).reshape(f.shape)


SPIRIT_TOE = Toe(
    name="spirit_rubber",
    area_cm2=8.6,
    stiffness_n_per_cm=400.0,
    buckling_force_n=30.0,
    post_buckling_stiffness_n_per_cm=14.0,
    buckling_width_n=2.0,
)
"""Spirit's rubber toe, ≈ 8.6 cm² (SPEC §3); its law is calibrated to the Ames scout bias."""

TRAVELER_TOE = Toe(name="traveler", area_cm2=1.266)
"""Traveler's 12.7 mm diameter flat penetrometer toe (π·0.635² ≈ 1.266 cm², the lab's value),
effectively rigid."""

CALIBRATED_PRESS_STRENGTH_CV = 0.113
"""Calibrated ``Gait.press_strength_cv``: the between-press scatter of the real Traveler slopes
of the loose preparation (its three presses, ``GB_V0565_1``–``3``: CV 0.114, the simulated
press's own scatter, 0.012, removed in quadrature). The dense preparation's three presses
are the held-out half: simulated at this value their CV is 0.107 against the real 0.141
(``benchmarks/sensing_calibration.py``, ``docs/physics/calibration.md``)."""


@dataclass(frozen=True)
class Gait:
    """How a scout walks and presses its probing toe.

    Attributes:
        name: registry key.
        speed_mps: mean walking speed while sensing [m/s].
        step_length_m: distance walked between two measured footsteps [m].
        penetration_speed_mps: toe descent speed during the press [m/s].
        sample_rate_hz: force and position sample rate [Hz].
        force_noise_n: std of the white force noise [N].
        depth_noise_m: std of the white depth noise [m].
        ground_plane_noise_m: std of the per-step ground-plane offset [m].
        max_force_n: the press stops when the force reaches this [N].
        max_depth_m: the press stops at this kinematic depth [m].
        approach_m: height above the ground at which recording starts [m].
        hold_s: time held at the end of the press before retracting [s].
        press_strength_cv: coefficient of variation c of the per-press packing factor on
            the soil's strength (dimensionless, ≥ 0; module docstring): each noisy press sees
            m·α with m log-normal, E[m] = 1, CV(m) = c. Default: the value calibrated on the
            real Traveler repeats (:data:`CALIBRATED_PRESS_STRENGTH_CV`); 0: no factor and
            no extra random number (the sensor noise alone).
    """

    name: str
    speed_mps: float
    step_length_m: float
    penetration_speed_mps: float
    sample_rate_hz: float
    force_noise_n: float
    depth_noise_m: float
    ground_plane_noise_m: float
    max_force_n: float
    max_depth_m: float
    approach_m: float
    hold_s: float
    press_strength_cv: float = CALIBRATED_PRESS_STRENGTH_CV

    def __post_init__(self) -> None:
        positive = ("speed_mps", "step_length_m", "penetration_speed_mps", "sample_rate_hz",
                    "max_force_n", "max_depth_m", "approach_m")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"Gait.{name} must be finite and > 0, got {value}")
        non_negative = ("force_noise_n", "depth_noise_m", "ground_plane_noise_m", "hold_s",
                        "press_strength_cv")
        for name in non_negative:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"Gait.{name} must be finite and >= 0, got {value}")
        # Python floats whatever was passed: the compiled kernels take one argument type.
        for name in (*positive, *non_negative):
            object.__setattr__(self, name, float(getattr(self, name)))
        # σ of ln m, once per gait rather than per press.
        object.__setattr__(self, "_log_sigma", math.sqrt(math.log1p(self.press_strength_cv**2)))


GAITS: dict[str, Gait] = {
    # Three legs support while the probing leg presses vertically at 8 cm/s (paper, Methods).
    # ~2.4 s per step of 12 cm: the Ames zig-zag (4 lanes of 6 m plus 3 m of turns, 27 m)
    # gives ~225 footsteps, the paper's "more than 200 steps".
    "crawl_n_sense": Gait(
        name="crawl_n_sense",
        speed_mps=0.05,
        step_length_m=0.12,
        penetration_speed_mps=0.08,
        sample_rate_hz=500.0,
        force_noise_n=1.0,
        depth_noise_m=0.0005,
        ground_plane_noise_m=0.003,
        max_force_n=80.0,
        max_depth_m=0.04,
        approach_m=0.015,
        hold_s=0.05,
    ),
    # Sensing during a normal trot: the stance leg loads in ~0.1 s while the body moves, so
    # fewer samples, noisier motor-current forces and a worse ground-plane estimate. In a
    # trot two legs carry the 12 kg body and the stance peak reaches about its weight
    # (~120 N); the leg's travel into the ground is about 5 cm.
    "trot_walk": Gait(
        name="trot_walk",
        speed_mps=0.4,
        step_length_m=0.25,
        penetration_speed_mps=0.3,
        sample_rate_hz=500.0,
        force_noise_n=2.0,
        depth_noise_m=0.0015,
        ground_plane_noise_m=0.01,
        max_force_n=120.0,
        max_depth_m=0.05,
        approach_m=0.015,
        hold_s=0.02,
    ),
}


TRAVELER_PRESS = Gait(
    name="traveler_press",
    # Traveler presses in place on the bench: the walking fields are placeholders.
    speed_mps=0.1,
    step_length_m=0.1,
    # The lab's protocol (data README, settings rows): 1 cm/s to 4 cm, 3 s hold
    # (``delay_after_down``). The traces themselves descend at ~1.9 cm/s to ~9.6 cm; simulated
    # that way the between-press CV is the same (benchmarks/sensing_calibration.py).
    penetration_speed_mps=0.01,
    max_depth_m=0.04,
    max_force_n=100.0,
    sample_rate_hz=460.0,  # the traces' 456–467 Hz
    # The real force is constant to the last digit while the leg is still and moves in ~0.2 N
    # increments during a press: no white noise beyond that resolution. Its in-press
    # fluctuation is a smooth stick-slip oscillation (~0.2 s) whose slope error (2–5 %) is
    # part of the between-press scatter the packing factor is calibrated to.
    force_noise_n=0.2,
    depth_noise_m=0.0001,  # the encoder's ~0.15 mm steps
    # Depth is measured from the leg's start height; the estimator finds the contact itself.
    ground_plane_noise_m=0.0,
    approach_m=0.015,
    hold_s=3.0,
    press_strength_cv=0.0,  # explicit: the reference press without the factor
)
"""The Traveler leg penetrometer's press (``TRAVELER_TOE``), without between-press
variability; ``replace(TRAVELER_PRESS, press_strength_cv=CALIBRATED_PRESS_STRENGTH_CV)`` is
the press the calibration compares with the real traces."""


def _gait(gait: str | Gait) -> Gait:
    if isinstance(gait, Gait):
        return gait
    if isinstance(gait, str) and gait in GAITS:
        return GAITS[gait]
    raise ValueError(f"gait must be a Gait or one of {sorted(GAITS)}, got {gait!r}")


def _finite_nonneg(value: float, name: str) -> float:
    value = float(value)
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be finite and >= 0, got {value}")
    return value


def _ground(alpha_ncm3: float, crust_strength_ncm2: float, crust_thickness_cm: float
            ) -> tuple[float, float, float]:
    """Validated ``(alpha, crust strength, crust thickness)`` of the ground under a toe."""
    alpha = float(alpha_ncm3)
    if not (math.isfinite(alpha) and alpha > 0):
        raise ValueError(f"alpha_ncm3 must be finite and > 0, got {alpha_ncm3}")
    sigma_c = _finite_nonneg(crust_strength_ncm2, "crust_strength_ncm2")
    h_c = _finite_nonneg(crust_thickness_cm, "crust_thickness_cm")
    if sigma_c > 0 and h_c == 0:
        raise ValueError("crust_thickness_cm must be > 0 when crust_strength_ncm2 > 0")
    return alpha, sigma_c, h_c


def simulate_footstep(
    alpha_ncm3: float,
    rng: np.random.Generator | None,
    gait: str | Gait = "crawl_n_sense",
    toe: Toe = SPIRIT_TOE,
    crust_strength_ncm2: float = 0.0,
    crust_thickness_cm: float = 0.0,
    *,
    layer_alpha_ncm3: float | None = None,
    layer_depth_cm: float = 0.0,
) -> ForceDepthTrace:
    """Force–depth trace of one press: approach, contact, press, hold, retract.

    Args:
        alpha_ncm3: true penetration resistance per unit area of the (upper) soil [N/cm³], > 0.
        rng: source of the sensor noise and, if the gait has one, the packing factor; None
            gives the noise-free trace.
        gait: a :class:`Gait` or a key of :data:`GAITS`.
        toe: the toe (area and compliance).
        crust_strength_ncm2: breaking stress of a brittle surface crust [N/cm²]; 0: none.
        crust_thickness_cm: crust thickness [cm], > 0 when there is a crust.
        layer_alpha_ncm3: α below ``layer_depth_cm`` [N/cm³] for a bilinear (layered)
            response; None: homogeneous.
        layer_depth_cm: depth of the layer interface [cm].

    Returns:
        The trace as measured: depth (kinematic, including the toe's deformation, relative to
        the estimated ground plane) and force, with noise unless ``rng`` is None.

    Raises:
        ValueError: non-positive or non-finite strength, a crust without thickness, an unknown
            gait, bad layer parameters.
    """
    g = _gait(gait)
    if not isinstance(toe, Toe):
        raise TypeError(f"toe must be a Toe, got {type(toe).__name__}")
    alpha, sigma_c, h_c = _ground(alpha_ncm3, crust_strength_ncm2, crust_thickness_cm)
    if layer_alpha_ncm3 is not None:
        layer_alpha_ncm3 = float(layer_alpha_ncm3)
        if not (math.isfinite(layer_alpha_ncm3) and layer_alpha_ncm3 > 0):
            raise ValueError(f"layer_alpha_ncm3 must be finite and > 0, got {layer_alpha_ncm3}")
    layer_depth_cm = _finite_nonneg(layer_depth_cm, "layer_depth_cm")
    depth_m, force_n = _press(alpha, rng, g, toe, sigma_c, h_c, layer_alpha_ncm3,
                              layer_depth_cm)
    t_s = np.arange(depth_m.size) / g.sample_rate_hz
    return ForceDepthTrace(t_s=t_s, depth_m=depth_m, force_n=force_n)


def _press(alpha: float, rng: np.random.Generator | None, g: Gait, toe: Toe, sigma_c: float,
           h_c: float, layer_alpha_ncm3: float | None, layer_depth_cm: float
           ) -> tuple[np.ndarray, np.ndarray]:
    """``(depth_m, force_n)`` (T,) of :func:`simulate_footstep` from validated arguments.

    With ``rng`` and ``g.press_strength_cv > 0`` one standard normal is drawn first for the
    press's packing factor on the soil (upper and lower layer alike); then the compiled press
    (:func:`~lsrc_env.sensing._kernels.press_trace`), then the sensor noise, 2T + 1 standard
    normals from one ``rng`` call (force, depth, ground plane). The packing factor comes first
    because it sets the press's length T when the force limit stops it."""
    layered = layer_alpha_ncm3 is not None
    if rng is not None and g.press_strength_cv > 0:
        s = g._log_sigma
        packing = math.exp(s * float(rng.standard_normal()) - 0.5 * s * s)
        alpha *= packing
        if layered:
            layer_alpha_ncm3 *= packing
    depth_m, force_n = _kernels.press_trace(
        alpha, toe.area_cm2, *toe._law, sigma_c, h_c, layered,
        layer_alpha_ncm3 if layered else 0.0, layer_depth_cm, g.max_depth_m, g.max_force_n,
        g.penetration_speed_mps, g.sample_rate_hz, g.approach_m, g.hold_s)
    if rng is not None:
        noise = rng.standard_normal(2 * depth_m.size + 1)
        _kernels.add_noise(depth_m, force_n, noise, g.force_noise_n, g.depth_noise_m,
                           g.ground_plane_noise_m)
    return depth_m, force_n


def apparent_alpha_ncm3(
    alpha_ncm3: np.ndarray | float,
    gait: str | Gait = "crawl_n_sense",
    toe: Toe = SPIRIT_TOE,
) -> np.ndarray:
    """The noise-free reading α̂ of the estimator on a simulated press, for each true α.

    This is the sensor's calibration curve (the systematic bias of the toe and the gait).

    Args:
        alpha_ncm3: (...) true strengths [N/cm³], > 0.
        gait: a :class:`Gait` or a key of :data:`GAITS`.
        toe: the toe.

    Returns:
        (...) apparent strengths [N/cm³].
    """
    alpha = np.asarray(alpha_ncm3, dtype=float)
    out = np.empty_like(alpha)
    for idx, a in np.ndenumerate(alpha):
        trace = simulate_footstep(float(a), None, gait=gait, toe=toe)
        out[idx] = estimate_penetration(trace.depth_m, trace.force_n, toe.area_cm2).alpha_ncm3
    return out


class RegolithFieldLike(Protocol):
    """What :func:`measure_footstep` needs of a ``terrain.fields.RegolithField``."""

    def alpha_at(self, xy: np.ndarray) -> np.ndarray: ...

    def crust_at(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...


def measure_footstep(
    field: RegolithFieldLike,
    xy: np.ndarray,
    rng: np.random.Generator | None,
    gait: str | Gait = "crawl_n_sense",
    toe: Toe = SPIRIT_TOE,
) -> PenetrationEstimate:
    """Simulate one footstep at ``xy`` on ``field`` and estimate α̂ and R² from it.

    Args:
        field: the true regolith field (``alpha_at``, ``crust_at``).
        xy: (2,) toe position ``(x, y)`` [m].
        rng: generator of the sensor noise and packing factor; None: noise-free.
        gait: a :class:`Gait` or a key of :data:`GAITS`.
        toe: the toe.

    Returns:
        The estimate of this footstep.
    """
    point = np.asarray(xy, dtype=float)
    if point.shape != (2,):
        raise ValueError(f"xy must have shape (2,), got {point.shape}")
    g = _gait(gait)
    if not isinstance(toe, Toe):
        raise TypeError(f"toe must be a Toe, got {type(toe).__name__}")
    strength, thickness = field.crust_at(point)
    return _measure_at(float(field.alpha_at(point)), float(strength), float(thickness), rng, g,
                       toe)


def measure_footsteps(
    field: RegolithFieldLike,
    xy: np.ndarray,
    rng: np.random.Generator | None,
    gait: str | Gait = "crawl_n_sense",
    toe: Toe = SPIRIT_TOE,
) -> list[PenetrationEstimate]:
    """:func:`measure_footstep` at k points in order, with one field lookup for all of them.

    The sensor noise is drawn from ``rng`` footstep by footstep, so the estimates equal k
    calls of :func:`measure_footstep` in the same order. The environment calls this once per
    scout and step: the simulated press and the fit skip the argument checks of
    :func:`simulate_footstep` and :func:`estimate_penetration` (the trace is finite by
    construction) and give the same values.

    Args:
        field: the true regolith field (``alpha_at``, ``crust_at``).
        xy: (k, 2) toe positions ``(x, y)`` [m].
        rng: generator of the sensor noise and packing factor; None: noise-free.
        gait: a :class:`Gait` or a key of :data:`GAITS`.
        toe: the toe.

    Returns:
        The k estimates, in the order of ``xy``.
    """
    points = np.asarray(xy, dtype=float)
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError(f"xy must have shape (k, 2), got {points.shape}")
    g = _gait(gait)
    if not isinstance(toe, Toe):
        raise TypeError(f"toe must be a Toe, got {type(toe).__name__}")
    if points.shape[0] == 0:
        return []
    strength, thickness = field.crust_at(points)
    return measure_ground(field.alpha_at(points), strength, thickness, rng, g, toe)


def measure_ground(
    alpha_ncm3: np.ndarray,
    crust_strength_ncm2: np.ndarray,
    crust_thickness_cm: np.ndarray,
    rng: np.random.Generator | None,
    gait: str | Gait = "crawl_n_sense",
    toe: Toe = SPIRIT_TOE,
) -> list[PenetrationEstimate]:
    """:func:`measure_footsteps` on ground already read from the field: one footstep per
    entry of the (k,) arrays, in order (for callers that look the field up once for several
    purposes, as the environment does for its footsteps and rovers).

    Raises:
        ValueError: non-positive or non-finite α, a negative crust, a crust without
            thickness, an unknown gait.
    """
    g = _gait(gait)
    if not isinstance(toe, Toe):
        raise TypeError(f"toe must be a Toe, got {type(toe).__name__}")
    return [_measure_at(a, s, h, rng, g, toe) for a, s, h in
            zip(np.asarray(alpha_ncm3, dtype=float).tolist(),
                np.asarray(crust_strength_ncm2, dtype=float).tolist(),
                np.asarray(crust_thickness_cm, dtype=float).tolist())]


def _measure_at(alpha_ncm3: float, crust_strength_ncm2: float, crust_thickness_cm: float,
                rng: np.random.Generator | None, g: Gait, toe: Toe) -> PenetrationEstimate:
    """Simulate and fit one footstep on ground read from the field (checked here)."""
    alpha, sigma_c, h_c = _ground(alpha_ncm3, crust_strength_ncm2, crust_thickness_cm)
    depth_m, force_n = _press(alpha, rng, g, toe, sigma_c, h_c, None, 0.0)
    return _fit_press(depth_m, force_n, toe.area_cm2)
