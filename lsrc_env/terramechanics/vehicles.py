"""Vehicle-level truth for the environment: wheeled and RHex rovers on the true field.

Each vehicle has contacts (wheels or legs) at fixed body-frame offsets; the environment
reads the true strength under every contact and calls :meth:`advance` once per step. The
per-contact state is the contact's **sinkage** [m]. It carries over between steps and
relaxes toward the steady sinkage of the ground under the contact,

    z ← z_ss(α) + (z − z_ss(α)) · exp(−Δx / ℓ),

with Δx the commanded travel of the rim or legs in the step (``command_speed · dt``: a
wheel spinning in place digs in, a parked rover keeps its ruts) and ℓ the distance over
which the contact meets new soil: a wheel's contact length at its current sinkage,
``√(z (2R − z))`` (at least 5 mm), or a leg's foothold spacing, one cycle's stride 4R.

Both vehicles stand on one soil law (:mod:`~lsrc_env.terramechanics.soil`, the
``soil`` argument: ``"bekker"`` or ``"chrono_twin"``) at the field strength under each
contact; slip is ``1 − v / v_command`` for both, and a rover is immobilised where it reaches
the paper's 95 % (:data:`~lsrc_env.terramechanics.wheel.MAX_SLIP`), which it approaches
continuously as the ground softens.

**Wheeled** (fixed axles, four driven wheels at one rim speed, each carrying a quarter of
the weight and a quarter of the chassis belly). A wheel's forces are those of its steady
state at the strength that would hold it at its current sinkage (the *effective* strength: a
wheel still in the deep rut of soft ground meets firm ground with the resistance of its rut).
The four wheels share one slip s: the smallest at which their summed net drawbar pull
(Bekker's method minus the belly's sliding friction, :mod:`~lsrc_env.terramechanics.wheel`)
reaches the grade resistance ``M g sin(grade)``. Immobilised: a wheel and its belly share
sunk to the axle without carrying the load ("bearing"), no slip below 95 % balances
("drawbar"), or a wheel needs more than the motor torque ("torque"). Realised speed
``command · (1 − s)``.

**RHex** (six C-legs in two alternating tripods, :mod:`~lsrc_env.terramechanics.legs`:
rotary walking in the geometry of the leg's circle). Each leg's sinkage relaxes toward the
stance sinkage under its own load share (middle legs 1/2, front and rear 1/4 of the weight);
each tripod's stride is the chord of its deepest leg's circle at the resting hip height, and
shear slip on a grade shortens it; speed ``command · (stride_A + stride_B)/2`` as a fraction
of the firm-ground stride, slip ``1 −`` that fraction. Immobilised: the strides no longer
lift the body off its belly ("high_centred") or the tripods cannot shear enough soil
("thrust").

Both vehicles precompute their steady states on a log-α grid at construction (cached per
hardware, payload and soil), so one step is a few table look-ups in a compiled kernel.
Quasi-static: slip does not depend on the commanded speed.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np
from scipy.constants import g as G_MPS2

from lsrc_env.errors import check_payload_kg
from lsrc_env.terramechanics import _kernels as K
from lsrc_env.terramechanics.legs import TRIPOD_LOAD_SHARES
from lsrc_env.terramechanics.soil import get_soil_model
from lsrc_env.terramechanics.wheel import MAX_SLIP, REASONS, Belly

__all__ = [
    "ALPHA_TABLE_NCM3",
    "AdvanceResult",
    "RHexHardware",
    "RHexVehicle",
    "SteadyState",
    "StraightRun",
    "WheeledHardware",
    "WheeledVehicle",
    "drive_straight",
]

#: Range and size of the vehicles' log-α tables [N/cm³]; strengths outside are clamped to
#: the ends (below: immobilised everywhere; above: the firm-ground limit).
ALPHA_TABLE_NCM3 = (0.02, 500.0, 241)
_LOG_ALPHA0 = math.log(ALPHA_TABLE_NCM3[0])
_DLOG_ALPHA = (math.log(ALPHA_TABLE_NCM3[1]) - _LOG_ALPHA0) / (ALPHA_TABLE_NCM3[2] - 1)
_SLIPS = np.linspace(0.0, MAX_SLIP, 50)
_MIN_WHEEL_RELAX_M = 0.005


def _grade(grade_rad) -> float:
    grade = float(grade_rad)
    if not -0.5 * math.pi < grade < 0.5 * math.pi:
        raise ValueError(f"grade_rad must be in (-pi/2, pi/2), got {grade_rad!r}")
    return grade


def _check_fields(obj, names: tuple[str, ...]) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


@dataclass(frozen=True)
class WheeledHardware:
    """A fixed-axle four-wheel rover (SI units).

    Attributes:
        chassis_mass_kg: mass without payload [kg].
        wheel_radius_m: rigid wheel radius R [m].
        wheel_width_m: wheel width W [m].
        chassis_length_m: outer length (x) of the rover, wheels included [m].
        chassis_width_m: outer width (y) of the rover, wheels included [m].
        nominal_speed_mps: rim speed ωR at full command [m/s].
        torque_limit_nm: motor torque limit per wheel [N m].
        belly_length_m: length of the chassis' flat bottom [m].
        belly_width_m: width of the chassis' flat bottom [m].
        belly_clearance_m: its height above a firm surface (the ground clearance) [m],
            below the wheel radius.
    """

    chassis_mass_kg: float
    wheel_radius_m: float
    wheel_width_m: float
    chassis_length_m: float
    chassis_width_m: float
    nominal_speed_mps: float
    torque_limit_nm: float
    belly_length_m: float
    belly_width_m: float
    belly_clearance_m: float

    def __post_init__(self) -> None:
        _check_fields(self, tuple(f.name for f in fields(self)))
        if self.chassis_length_m <= 2 * self.wheel_radius_m:
            raise ValueError("chassis_length_m must exceed the wheel diameter")
        if self.chassis_width_m <= 2 * self.wheel_width_m:
            raise ValueError("chassis_width_m must exceed twice the wheel width")
        if self.belly_clearance_m >= self.wheel_radius_m:
            raise ValueError("belly_clearance_m must be below the wheel radius")

    def belly(self, n_wheels: int = 4) -> Belly:
        """The belly share one of ``n_wheels`` wheels carries."""
        return Belly(self.belly_length_m, self.belly_width_m, self.belly_clearance_m,
                     1.0 / n_wheels)


@dataclass(frozen=True)
class RHexHardware:
    """An RHex-class rover with six C-legs in alternating tripods (SI units).

    Attributes:
        mass_kg: mass without payload [kg].
        leg_radius_m: C-leg radius R [m] (half its diameter).
        leg_width_m: C-leg width W [m].
        body_length_m: body length (x) [m].
        body_width_m: body width (y) [m]; the legs turn just outside it.
        body_thickness_m: body thickness [m]; the hips sit at mid-thickness.
        gait_frequency_hz: leg cycles per second at full command [Hz].
    """

    mass_kg: float
    leg_radius_m: float
    leg_width_m: float
    body_length_m: float
    body_width_m: float
    body_thickness_m: float
    gait_frequency_hz: float

    def __post_init__(self) -> None:
        _check_fields(self, tuple(f.name for f in fields(self)))
        if self.body_thickness_m >= 4 * self.leg_radius_m:
            raise ValueError("body_thickness_m must be below twice the leg diameter (the "
                             "resting hip height below the leg's reach)")
        if self.body_length_m <= 2 * self.leg_radius_m:
            raise ValueError("body_length_m must exceed the leg diameter")

    @property
    def nominal_speed_mps(self) -> float:
        """Firm-ground speed, a stride 2R per stance, two stances per cycle: ``4 R f``."""
        return 4.0 * self.leg_radius_m * self.gait_frequency_hz

    @property
    def resting_hip_height_m(self) -> float:
        """Hip height when the body rests on its belly, ``thickness/2`` [m]."""
        return 0.5 * self.body_thickness_m


class AdvanceResult(NamedTuple):
    """One step of a vehicle (:meth:`WheeledVehicle.advance`, :meth:`RHexVehicle.advance`).

    Attributes:
        speed_mps: realised forward speed [m/s] (0 where immobilised).
        slip: ``1 − speed / command`` in [0, 1] (1 where immobilised).
        sinkage_m: (c,) sinkage of every contact after the step [m]: the next state.
        torque_nm: (c,) driving torque per wheel [N m] (capped at the motor limit), None
            for legs.
        immobilised: True where no progress is possible.
        reason: "" if mobile, else "bearing", "drawbar", "torque", "high_centred" or
            "thrust".
    """

    speed_mps: float
    slip: float
    sinkage_m: np.ndarray
    torque_nm: np.ndarray | None
    immobilised: bool
    reason: str


class SteadyState(NamedTuple):
    """Steady state on uniform ground, one entry per strength (``steady_state``).

    Attributes:
        slip: (m,) slip in [0, 1], 1 where immobilised.
        sinkage_m: (m, c) sinkage of every contact [m]: the level-ground steady sinkage
            a step relaxes to (the slip-sinkage of a grade is not carried in the state).
        torque_nm: (m,) driving torque per wheel [N m], None for legs.
        immobilised: (m,) bool.
        reason: (m,) str, "" where mobile.
    """

    slip: np.ndarray
    sinkage_m: np.ndarray
    torque_nm: np.ndarray | None
    immobilised: np.ndarray
    reason: np.ndarray


def rim_pressure_ncm2(load_n: float, radius_cm: float, width_cm: float,
                      thickness_cm: float) -> float:
    """Ground pressure [N/cm²] of a rim (a wheel or a C-leg) of ``radius_cm`` and
    ``width_cm`` carrying ``load_n`` on a crust ``thickness_cm`` thick: the load over its
    width times the chord where it bends the crust by its thickness, 2·√(h (2R − h))."""
    chord_cm = 2.0 * math.sqrt(thickness_cm * max(2.0 * radius_cm - thickness_cm, thickness_cm))
    return load_n / (width_cm * chord_cm)


def _alpha_grid() -> np.ndarray:
    lo, hi, n = ALPHA_TABLE_NCM3
    return np.geomspace(lo, hi, n)


_F64 = np.dtype(np.float64)


def _params(**values: float) -> np.ndarray:
    """The kernels' packed constants (``_kernels.P_*`` slots), read-only."""
    params = np.zeros(K.N_PARAMS)
    for name, value in values.items():
        params[getattr(K, "P_" + name.upper())] = value
    params.setflags(write=False)
    return params


class _Vehicle:
    """What both vehicles share: contacts, state checks, the step's argument checks."""

    name: str
    payload_kg: float
    contact_offsets_m: np.ndarray

    @property
    def n_contacts(self) -> int:
        """Number of contacts c."""
        return self.contact_offsets_m.shape[0]

    @property
    def total_mass_kg(self) -> float:
        """Mass with payload [kg]."""
        raise NotImplementedError

    @property
    def nominal_speed_mps(self) -> float:
        """Largest command (firm-ground speed at zero slip) [m/s]."""
        raise NotImplementedError

    def _as_array(self, value, name: str) -> np.ndarray:
        """``value`` as a (c,) float64 array."""
        arr = np.asarray(value, dtype=np.float64)
        if arr.shape != self._shape:
            what = "strength" if name == "alpha_ncm3" else "sinkage"
            raise ValueError(f"{name} must have shape {self._shape} (one {what} per "
                             f"contact), got {arr.shape}")
        return arr

    def same_kernel(self, other) -> bool:
        """Whether ``other`` steps exactly as this vehicle does (the same kind, hardware,
        payload and soil: the same compiled tables), so one :meth:`advance_many` call can
        step both."""
        return (type(other) is type(self) and other.hardware == self.hardware
                and other.payload_kg == self.payload_kg and other.soil == self.soil)

    def advance_many(self, states: np.ndarray, alpha_ncm3: np.ndarray,
                     command_speed_mps: np.ndarray, dt_s: float, grade_rad: np.ndarray
                     ) -> list[AdvanceResult]:
        """m vehicles of this kind, one step each, in one compiled call: row k is
        ``advance(states[k], alpha_ncm3[k], command_speed_mps[k], dt_s, grade_rad[k])``
        to the bit.

        Args:
            states: (m, c) float64 sinkage [m]. alpha_ncm3: (m, c) float64 strength under
                each contact [N/cm³]. command_speed_mps: (m,) float64 [m/s]. dt_s: the step
                [s]. grade_rad: (m,) float64 [rad].

        Returns:
            m :class:`AdvanceResult` (their ``sinkage_m``/``torque_nm`` are rows of one
            array).

        Raises:
            ValueError: another shape, or the first row whose arguments :meth:`advance`
                refuses (its message).
        """
        m, c = command_speed_mps.shape[0], self._shape[0]
        for name, arr, shape in (("states", states, (m, c)), ("alpha_ncm3", alpha_ncm3, (m, c)),
                                 ("grade_rad", grade_rad, (m,))):
            if arr.shape != shape or arr.dtype != _F64:
                raise ValueError(f"{name} must be a float64 array of shape {shape}, got "
                                 f"{arr.dtype} {arr.shape}")
        slip, reason = np.empty(m), np.empty(m, dtype=np.int64)
        out = self._step_many(np.ascontiguousarray(states), np.ascontiguousarray(alpha_ncm3),
                              np.ascontiguousarray(command_speed_mps, dtype=_F64),
                              float(dt_s), np.ascontiguousarray(grade_rad), slip, reason)
        commands, slips, reasons = command_speed_mps.tolist(), slip.tolist(), reason.tolist()
        for k, code in enumerate(reasons):
            if code < 0:
                self._raise_step_error(code, commands[k], dt_s, grade_rad[k].item())
        return [self._result(commands[k], slips[k], out[k], reasons[k]) for k in range(m)]

    def _raise_step_error(self, code: int, command_speed_mps, dt_s, grade_rad) -> None:
        if code == K.BAD_ALPHA:
            raise ValueError("alpha_ncm3 contains NaN")
        if code == K.BAD_COMMAND:
            raise ValueError(f"command_speed_mps must be in [0, {self.nominal_speed_mps:g}], "
                             f"got {command_speed_mps!r}")
        if code == K.BAD_DT:
            raise ValueError(f"dt_s must be a finite number >= 0, got {dt_s!r}")
        raise ValueError(f"grade_rad must be in (-pi/2, pi/2), got {grade_rad!r}")

    def critical_alpha_ncm3(self, grade_rad: float = 0.0) -> float:
        """Strength below which the rover is immobilised on uniform ground [N/cm³]
        (the largest immobilised strength of a fine scan, to 0.5 %)."""
        lo, hi, _ = ALPHA_TABLE_NCM3
        alpha = np.geomspace(lo, hi, 2200)
        stuck = self.steady_state(alpha, grade_rad).immobilised
        if not stuck.any():
            return 0.0
        return float(alpha[np.flatnonzero(stuck)[-1]])

    def steady_state(self, alpha_ncm3, grade_rad: float = 0.0) -> SteadyState:
        """Steady state with every contact on ground of strength α (vectorised)."""
        raise NotImplementedError

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(hardware={self.hardware!r}, "
                f"payload_kg={self.payload_kg!r}, soil={self.soil!r})")


class _WheelTables(NamedTuple):
    packed: np.ndarray  # (1 + 2 ns, nu): reference sinkage, drawbar pull, torque
    f_bearing: float  # largest grid index without bearing (-1: none)


@functools.lru_cache(maxsize=64)
def _wheel_tables(hardware: WheeledHardware, payload_kg: float, soil: str) -> _WheelTables:
    """Per-wheel steady states on the (log α, slip) grid: net drawbar pull, torque and
    sinkage at each slip, and the self-propelled sinkage on uniform ground (the target of
    the relaxation and the key of the effective strength)."""
    alpha = _alpha_grid()
    model = get_soil_model(soil)
    ground = model.soil(alpha)
    belly = hardware.belly()
    load = (hardware.chassis_mass_kg + payload_kg) * G_MPS2 / 4.0
    sink, dp, tq, bearing = K.wheel_table(
        ground.k_phi_npm_n2, np.asarray(belly.modulus_npm3(ground), dtype=float), model.k_c_npm_n1,
        model.n, model.cohesion_pa, model.tan_phi, model.janosi_k_m, hardware.wheel_radius_m,
        hardware.wheel_width_m, model.grid_m, belly.area_m2, belly.clearance_m, load, _SLIPS)
    sink_ref = np.empty(alpha.size)
    no_bearing = np.zeros(alpha.size, dtype=bool)
    for u in range(alpha.size):
        s = K.first_balance(dp[u], _SLIPS[1], 0.0)
        j = _SLIPS.size - 1 if s < 0 else min(int(np.searchsorted(_SLIPS, s)), _SLIPS.size - 1)
        sink_ref[u] = sink[u, -1] if s < 0 else np.interp(s, _SLIPS, sink[u])
        no_bearing[u] = not bearing[u, j]
    if np.any(np.diff(sink_ref) > 1e-12):
        raise RuntimeError("steady sinkage is not monotone in strength; the table cannot "
                           "be inverted (report this hardware)")
    packed = np.ascontiguousarray(np.vstack([sink_ref[None, :], dp.T, tq.T]))
    packed.setflags(write=False)
    return _WheelTables(packed, float(np.flatnonzero(no_bearing)[-1]) if no_bearing.any()
                        else -1.0)


class WheeledVehicle(_Vehicle):
    """Fixed-axle four-wheel rover on the true field (module docstring).

    Args:
        hardware: the rover (the robots' numbers: :mod:`lsrc_env.robots.wheeled`).
        payload_kg: payload [kg], >= 0.
        soil: the soil model, ``"bekker"`` (default) or ``"chrono_twin"``.
    """

    name = "wheeled"

    def __init__(self, hardware: WheeledHardware, payload_kg: float = 0.0,
                 soil: str = "bekker"):
        self.hardware = hardware
        self.payload_kg = check_payload_kg(payload_kg)
        self.soil = get_soil_model(soil).name
        self._tables = _wheel_tables(hardware, self.payload_kg, self.soil)
        self._packed = self._tables.packed
        x = 0.5 * hardware.chassis_length_m - hardware.wheel_radius_m
        y = 0.5 * (hardware.chassis_width_m - hardware.wheel_width_m)
        #: (4, 2) wheel contacts (front-left, front-right, rear-left, rear-right) in the
        #: body frame (x forward, y left) [m]: under each wheel centre.
        self.contact_offsets_m = np.array([[x, y], [x, -y], [-x, y], [-x, -y]])
        self.contact_offsets_m.setflags(write=False)
        self._shape = (4,)
        self._params = _params(
            log_alpha0=_LOG_ALPHA0, dlog_alpha=_DLOG_ALPHA,
            max_command=hardware.nominal_speed_mps, weight=self.total_mass_kg * G_MPS2,
            radius=hardware.wheel_radius_m, relax=_MIN_WHEEL_RELAX_M,
            torque_limit=hardware.torque_limit_nm, f_bearing=self._tables.f_bearing,
            slip_step=_SLIPS[1])

    @property
    def total_mass_kg(self) -> float:
        """Chassis plus payload [kg]."""
        return self.hardware.chassis_mass_kg + self.payload_kg

    @property
    def nominal_speed_mps(self) -> float:
        """Rim speed at full command [m/s]."""
        return self.hardware.nominal_speed_mps

    @property
    def wheel_load_n(self) -> float:
        """Vertical load per wheel on level ground [N]."""
        return self.total_mass_kg * G_MPS2 / 4.0

    def crust_pressure_ncm2(self, j: int, thickness_cm: float) -> float:
        """Ground pressure [N/cm²] of wheel ``j`` on a crust ``thickness_cm`` thick (what
        the crust must carry): :func:`rim_pressure_ncm2` of its load, radius and width."""
        hw = self.hardware
        return rim_pressure_ncm2(self.wheel_load_n, 100.0 * hw.wheel_radius_m,
                                 100.0 * hw.wheel_width_m, thickness_cm)

    def initial_state(self, alpha_ncm3=None) -> np.ndarray:
        """Sinkage of the wheels at placement: (4,) [m].

        Args:
            alpha_ncm3: (4,) strength under the wheels: the rover is set down and settles
                to their steady sinkage. None: on the surface (sinkage 0), it settles
                within a few millimetres of rolling.
        """
        if alpha_ncm3 is None:
            return np.zeros(self.n_contacts)
        return self.steady_state(self._as_array(alpha_ncm3, "alpha_ncm3")).sinkage_m[:, 0]

    def advance(self, state, alpha_ncm3, command_speed_mps: float, dt_s: float,
                grade_rad: float = 0.0) -> AdvanceResult:
        """One step on the true field.

        Args:
            state: (4,) sinkage [m] from :meth:`initial_state` or the previous result.
            alpha_ncm3: (4,) true strength under each wheel [N/cm³] (<= 0: no strength).
            command_speed_mps: commanded rim speed ωR in [0, nominal_speed_mps] [m/s].
            dt_s: step length [s], >= 0.
            grade_rad: slope along the heading, uphill positive [rad].

        Returns:
            :class:`AdvanceResult` (``sinkage_m`` is the next state).

        Raises:
            ValueError: wrong shapes, a NaN strength, or a command, dt or grade out of
                range.
        """
        # The common case (float64 arrays of the right shape) costs attribute checks only;
        # float() keeps the compiled kernel to one specialisation.
        if not (type(state) is np.ndarray and state.dtype == _F64 and state.shape == (4,)):
            state = self._as_array(state, "state")
        if not (type(alpha_ncm3) is np.ndarray and alpha_ncm3.dtype == _F64
                and alpha_ncm3.shape == (4,)):
            alpha_ncm3 = self._as_array(alpha_ncm3, "alpha_ncm3")
        command = float(command_speed_mps)
        out = np.empty(8)
        slip, reason = K.wheeled_step(state, alpha_ncm3, command, float(dt_s), float(grade_rad),
                                      self._packed, self._params, out)
        if reason < 0:
            self._raise_step_error(reason, command_speed_mps, dt_s, grade_rad)
        return self._result(command, slip, out, reason)

    def _step_many(self, states, alpha, commands, dt, grades, slip, reason) -> np.ndarray:
        out = np.empty((commands.shape[0], 8))
        K.wheeled_step_many(states, alpha, commands, dt, grades, self._packed, self._params,
                            out, slip, reason)
        return out

    @staticmethod
    def _result(command: float, slip: float, row: np.ndarray, reason: int) -> AdvanceResult:
        return AdvanceResult(command * (1.0 - slip), slip, row[:4], row[4:], reason != 0,
                             REASONS[reason])

    def steady_state(self, alpha_ncm3, grade_rad: float = 0.0) -> SteadyState:
        """Steady state with all four wheels on ground of strength α (vectorised).

        Args:
            alpha_ncm3: strengths [N/cm³], any shape (flattened to m values).
            grade_rad: slope along the heading [rad].

        Returns:
            :class:`SteadyState` (sinkage (m, 4), the same for every wheel).
        """
        alpha = np.asarray(alpha_ncm3, dtype=np.float64).ravel()
        if np.isnan(alpha).any():
            raise ValueError("alpha_ncm3 contains NaN")
        slip, sink, torque, reason = K.wheeled_steady(alpha, 4, _grade(grade_rad),
                                                      self._packed, self._params)
        return SteadyState(slip, np.repeat(sink[:, None], 4, axis=1), torque,
                           reason != K.MOBILE, np.asarray(REASONS)[reason])


@functools.lru_cache(maxsize=64)
def _leg_tables(hardware: RHexHardware, payload_kg: float, soil: str) -> np.ndarray:
    model = get_soil_model(soil)
    ground = model.soil(_alpha_grid())
    weight = (hardware.mass_kg + payload_kg) * G_MPS2
    loads = (weight * TRIPOD_LOAD_SHARES[0], weight * TRIPOD_LOAD_SHARES[1])
    table = np.array([[K.leg_sinkage(load, float(kphi), model.k_c_npm_n1, model.n,
                                     hardware.leg_radius_m, hardware.leg_width_m, model.grid_m)
                       for kphi in ground.k_phi_npm_n2] for load in loads])
    table.setflags(write=False)
    return table


class RHexVehicle(_Vehicle):
    """RHex-class rover with six C-legs in alternating tripods on the true field.

    Args:
        hardware: the rover (the robots' numbers: :mod:`lsrc_env.robots.rhex`).
        payload_kg: payload [kg], >= 0.
        soil: the soil model, ``"bekker"`` (default) or ``"chrono_twin"``.
    """

    name = "rhex"
    #: Legs in contact order: front-left, middle-left, rear-left, front-right,
    #: middle-right, rear-right. Tripod 0 = FL, MR, RL; tripod 1 = FR, ML, RR.
    LEGS = ("front_left", "middle_left", "rear_left", "front_right", "middle_right",
            "rear_right")
    _TRIPOD = np.array([0, 1, 0, 1, 0, 1], dtype=np.int64)
    _LOAD_CLASS = np.array([0, 1, 0, 0, 1, 0], dtype=np.int64)  # 0: front/rear, 1: middle

    def __init__(self, hardware: RHexHardware, payload_kg: float = 0.0,
                 soil: str = "bekker"):
        self.hardware = hardware
        self.payload_kg = check_payload_kg(payload_kg)
        self.soil = get_soil_model(soil).name
        self._sink = _leg_tables(hardware, self.payload_kg, self.soil)
        x = 0.5 * hardware.body_length_m - hardware.leg_radius_m
        y = 0.5 * (hardware.body_width_m + hardware.leg_width_m)
        #: (6, 2) leg footprints in the body frame (x forward, y left) [m]: under each hip.
        self.contact_offsets_m = np.array([[x, y], [0.0, y], [-x, y], [x, -y], [0.0, -y],
                                           [-x, -y]])
        self.contact_offsets_m.setflags(write=False)
        self._shape = (6,)
        weight = self.total_mass_kg * G_MPS2
        # Per leg: stance load [N], its row of the sinkage table, its tripod.
        self._legs = np.vstack([weight * np.asarray(TRIPOD_LOAD_SHARES)[[0, 1, 2, 0, 1, 2]],
                                self._LOAD_CLASS, self._TRIPOD]).astype(np.float64)
        self._legs.setflags(write=False)
        model = get_soil_model(self.soil)
        self._params = _params(
            log_alpha0=_LOG_ALPHA0, dlog_alpha=_DLOG_ALPHA,
            max_command=hardware.nominal_speed_mps, weight=weight,
            radius=hardware.leg_radius_m, relax=4.0 * hardware.leg_radius_m,
            width=hardware.leg_width_m, cohesion=model.cohesion_pa, tan_phi=model.tan_phi,
            janosi=model.janosi_k_m, hip_height=hardware.resting_hip_height_m)

    @property
    def total_mass_kg(self) -> float:
        """Robot plus payload [kg]."""
        return self.hardware.mass_kg + self.payload_kg

    @property
    def nominal_speed_mps(self) -> float:
        """Firm-ground speed at the full gait frequency [m/s]."""
        return self.hardware.nominal_speed_mps

    @property
    def leg_loads_n(self) -> np.ndarray:
        """(6,) stance load of each leg on level ground [N]."""
        return self._legs[0].copy()

    def crust_pressure_ncm2(self, j: int, thickness_cm: float) -> float:
        """Ground pressure [N/cm²] of leg ``j`` (order :attr:`LEGS`) on a crust
        ``thickness_cm`` thick: :func:`rim_pressure_ncm2` of its stance load, radius and
        width."""
        hw = self.hardware
        return rim_pressure_ncm2(float(self._legs[0, j]), 100.0 * hw.leg_radius_m,
                                 100.0 * hw.leg_width_m, thickness_cm)

    def initial_state(self, alpha_ncm3=None) -> np.ndarray:
        """Sinkage of the legs at placement: (6,) [m].

        Args:
            alpha_ncm3: (6,) strength under the legs: settled to their stance sinkage.
                None: on the surface (sinkage 0); the legs settle within a few cycles.
        """
        if alpha_ncm3 is None:
            return np.zeros(self.n_contacts)
        alpha = self._as_array(alpha_ncm3, "alpha_ncm3")
        return np.array([self.steady_state(a).sinkage_m[0, i] for i, a in enumerate(alpha)])

    def advance(self, state, alpha_ncm3, command_speed_mps: float, dt_s: float,
                grade_rad: float = 0.0) -> AdvanceResult:
        """One step on the true field.

        Args:
            state: (6,) leg sinkage [m] from :meth:`initial_state` or the previous result.
            alpha_ncm3: (6,) true strength under each leg (order :attr:`LEGS`) [N/cm³].
            command_speed_mps: commanded firm-ground speed in [0, nominal_speed_mps]
                (the gait frequency scales with it) [m/s].
            dt_s: step length [s], >= 0.
            grade_rad: slope along the heading, uphill positive [rad].

        Returns:
            :class:`AdvanceResult` (``torque_nm`` None; ``sinkage_m`` is the next state).

        Raises:
            ValueError: wrong shapes, a NaN strength, or a command, dt or grade out of
                range.
        """
        if not (type(state) is np.ndarray and state.dtype == _F64 and state.shape == (6,)):
            state = self._as_array(state, "state")
        if not (type(alpha_ncm3) is np.ndarray and alpha_ncm3.dtype == _F64
                and alpha_ncm3.shape == (6,)):
            alpha_ncm3 = self._as_array(alpha_ncm3, "alpha_ncm3")
        command = float(command_speed_mps)
        new = np.empty(6)
        slip, reason = K.rhex_step(state, alpha_ncm3, command, float(dt_s), float(grade_rad),
                                   self._sink, self._legs, self._params, new)
        if reason < 0:
            self._raise_step_error(reason, command_speed_mps, dt_s, grade_rad)
        return self._result(command, slip, new, reason)

    def _step_many(self, states, alpha, commands, dt, grades, slip, reason) -> np.ndarray:
        new = np.empty((commands.shape[0], 6))
        K.rhex_step_many(states, alpha, commands, dt, grades, self._sink, self._legs,
                         self._params, new, slip, reason)
        return new

    @staticmethod
    def _result(command: float, slip: float, row: np.ndarray, reason: int) -> AdvanceResult:
        return AdvanceResult(command * (1.0 - slip), slip, row, None, reason != 0,
                             REASONS[reason])

    def steady_state(self, alpha_ncm3, grade_rad: float = 0.0) -> SteadyState:
        """Steady state with all six legs on ground of strength α (vectorised).

        Args:
            alpha_ncm3: strengths [N/cm³], any shape (flattened to m values).
            grade_rad: slope along the heading [rad].

        Returns:
            :class:`SteadyState` (sinkage (m, 6) in :attr:`LEGS` order; torque None).
        """
        alpha = np.asarray(alpha_ncm3, dtype=np.float64).ravel()
        if np.isnan(alpha).any():
            raise ValueError("alpha_ncm3 contains NaN")
        slip, sink, reason = K.rhex_steady(alpha, _grade(grade_rad), self._sink, self._legs,
                                           self._params)
        return SteadyState(slip, sink, None, reason != K.MOBILE, np.asarray(REASONS)[reason])


class StraightRun(NamedTuple):
    """A straight run of a vehicle (:func:`drive_straight`), T steps.

    Attributes:
        t_s: (T,) time at the end of each step [s].
        x_m: (T,) body position along the line [m].
        speed_mps: (T,) realised speed [m/s].
        slip: (T,) slip.
        sinkage_m: (T, c) contact sinkage [m].
        immobilised: (T,) bool.
        stuck_x_m: body position where the run first made no progress, None if it never
            did.
        reason: the first immobilisation's reason ("" if none).
    """

    t_s: np.ndarray
    x_m: np.ndarray
    speed_mps: np.ndarray
    slip: np.ndarray
    sinkage_m: np.ndarray
    immobilised: np.ndarray
    stuck_x_m: float | None
    reason: str


def drive_straight(vehicle: _Vehicle, alpha_along_x, x_start_m: float, x_end_m: float, *,
                   dt_s: float = 0.05, t_max_s: float = 600.0,
                   command_speed_mps: float | None = None) -> StraightRun:
    """Drive a vehicle forward along +x over ground of strength ``alpha_along_x(x)``,
    stepping :meth:`advance` until it reaches ``x_end_m``, stops (no progress), or
    ``t_max_s`` passes. The vehicle starts settled on the ground under it (a Chrono-twin
    style straight-line run, paper Fig. 4C–D).

    Args:
        vehicle: a :class:`WheeledVehicle` or :class:`RHexVehicle`.
        alpha_along_x: callable mapping positions (c,) [m] to strengths (c,) [N/cm³].
        x_start_m: start of the body [m].
        x_end_m: end of the line [m], > x_start_m.
        dt_s: step [s], > 0.
        t_max_s: time limit [s], > 0.
        command_speed_mps: command [m/s] (default: the vehicle's nominal speed).

    Returns:
        :class:`StraightRun`.
    """
    if not x_end_m > x_start_m:
        raise ValueError(f"x_end_m must exceed x_start_m, got {x_start_m!r}, {x_end_m!r}")
    if not (dt_s > 0 and t_max_s > 0):
        raise ValueError(f"dt_s and t_max_s must be > 0, got {dt_s!r}, {t_max_s!r}")
    command = vehicle.nominal_speed_mps if command_speed_mps is None else command_speed_mps
    offsets = vehicle.contact_offsets_m[:, 0]
    x = float(x_start_m)
    state = vehicle.initial_state(alpha_along_x(x + offsets))
    rows = []
    stuck_x, first_reason = None, ""
    for k in range(int(math.ceil(t_max_s / dt_s))):
        res = vehicle.advance(state, alpha_along_x(x + offsets), command, dt_s)
        state = res.sinkage_m
        x += res.speed_mps * dt_s
        rows.append(((k + 1) * dt_s, x, res.speed_mps, res.slip, state, res.immobilised))
        if res.immobilised:
            stuck_x, first_reason = x, res.reason
            break
        if x >= x_end_m:
            break
    t, xs, v, slip, sink, stuck = zip(*rows)
    return StraightRun(np.array(t), np.array(xs), np.array(v), np.array(slip),
                       np.array(sink), np.array(stuck), stuck_x, first_reason)
