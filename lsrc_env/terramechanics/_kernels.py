"""Compiled kernels (numba) of the terramechanics truth: rim stress integrals, the steady
states that fill the vehicles' tables, the C-leg bearing, and one vehicle step.

The public functions of :mod:`~lsrc_env.terramechanics.wheel`,
:mod:`~lsrc_env.terramechanics.legs` and :mod:`~lsrc_env.terramechanics.vehicles` check
their arguments and call in here with float64 arrays and floats that are already valid.
Every kernel is ``njit(cache=True)``: compiled on first use in a process and cached to
``__pycache__``.
"""

from __future__ import annotations

import math

import numba
import numpy as np

_njit = numba.njit(cache=True, error_model="numpy")

# Gauss–Legendre nodes on [0, 1] for each of the two rim regions (behind and ahead of the
# maximum-stress angle). Forces agree with adaptive quadrature to < 1e-6 of the load over
# the tables' range (tested).
_N_RIM = 24
_RIM_X, _RIM_W = np.polynomial.legendre.leggauss(_N_RIM)
RIM_X = 0.5 * (_RIM_X + 1.0)
RIM_W = 0.5 * _RIM_W
# Nodes on [-1, 1] for the C-leg bearing integral (smooth after x = R sin t).
_N_LEG = 32
LEG_X, LEG_W = np.polynomial.legendre.leggauss(_N_LEG)

HALF_PI = 0.5 * math.pi

# Reasons of immobilisation returned by the step kernels.
MOBILE = 0
BEARING = 1  # a wheel and its belly share sunk to the axle without carrying the load
DRAWBAR = 2  # no slip below IMMOBILISED_SLIP at which the drawbar pull balances the resistance
TORQUE = 3  # the power-limited drives turn the rims at under 5 % of the command
HIGH_CENTRED = 4  # the strides no longer lift the body off its belly
THRUST = 5  # the stance legs cannot shear enough soil to overcome the resistance


#: The paper's immobilisation threshold (l.272-273): a rover whose slip reaches 95 % of its
#: command makes no progress. Slip is ``1 − v / v_command`` for both rovers.
IMMOBILISED_SLIP = 0.95
#: SCM drops the Bekker width term of a patch whose node hull is under this area [m²].
SCM_MIN_HULL_AREA_M2 = 1e-4


@_njit
def inv_bekker_width(width: float, length: float, grid: float) -> float:
    """SCM's ``1/b = P / (2A)`` of a ``width`` × ``length`` patch's node hull on a grid of
    spacing ``grid`` (0: the continuous patch); 0 for a hull under 1 cm² (no width term)."""
    w = width - grid
    ell = length - grid
    if w <= 0.0 or ell <= 0.0 or w * ell < SCM_MIN_HULL_AREA_M2:
        return 0.0
    return (w + ell) / (w * ell)


@_njit
def plate_modulus(k_phi: float, k_c: float, oob: float) -> float:
    """``max(k_c / b + k_φ, 0)`` with ``oob = 1/b`` (0: no width term)."""
    m = k_c * oob + k_phi
    return m if m > 0.0 else 0.0


@_njit
def rim_forces(k_phi: float, k_c: float, n: float, c: float, tan_phi: float, janosi_k: float,
               radius: float, width: float, b_fixed: float, grid: float, theta1: float,
               slip: float, c1: float, c2: float) -> tuple[float, float, float]:
    """Wong–Reece stresses integrated over a rigid rim's contact arc 0 <= θ <= θ1.

    Returns ``(vertical load [N], rim drawbar pull [N], driving torque [N m])``. The Bekker
    width is ``b_fixed`` if > 0, else SCM's of the footprint ``width`` × ``R sin θ1`` on a
    node grid of spacing ``grid``.
    """
    if theta1 <= 0.0:
        return 0.0, 0.0, 0.0
    if b_fixed > 0.0:
        oob = 1.0 / b_fixed
    else:
        oob = inv_bekker_width(width, radius * math.sin(theta1), grid)
    k = plate_modulus(k_phi, k_c, oob)
    theta_m = (c1 + c2 * slip) * theta1
    cos1 = math.cos(theta1)
    sin1 = math.sin(theta1)
    rn = radius ** n
    fz = 0.0
    fx = 0.0
    tq = 0.0
    for region in range(2):
        lo = theta_m if region == 0 else 0.0
        hi = theta1 if region == 0 else theta_m
        span = hi - lo
        if span <= 0.0:
            continue
        for q in range(_N_RIM):
            th = lo + span * RIM_X[q]
            w = span * RIM_W[q]
            if region == 0:
                th_eq = th
            else:
                # Wong–Reece rear region: the front profile mapped onto 0..θm.
                th_eq = theta1 - (th / theta_m) * (theta1 - theta_m)
            depth_ratio = math.cos(th_eq) - cos1
            if depth_ratio <= 0.0:
                sigma = 0.0
            elif n == 1.0:
                sigma = k * radius * depth_ratio
            else:
                sigma = k * rn * depth_ratio ** n
            j = radius * ((theta1 - th) - (1.0 - slip) * (sin1 - math.sin(th)))
            tau = (c + sigma * tan_phi) * (1.0 - math.exp(-j / janosi_k)) if j > 0.0 else 0.0
            ct = math.cos(th)
            st = math.sin(th)
            fz += w * (sigma * ct + tau * st)
            fx += w * (tau * ct - sigma * st)
            tq += w * tau
    return radius * width * fz, radius * width * fx, radius * radius * width * tq


@_njit
def belly_load(belly_k: float, belly_area: float, belly_clearance: float,
               sinkage: float) -> float:
    """Vertical force [N] on a flat belly of ``belly_area`` that clears a firm surface by
    ``belly_clearance`` when the wheels sink by ``sinkage`` (n = 1 plate, modulus
    ``belly_k``)."""
    d = sinkage - belly_clearance
    return belly_k * belly_area * d if d > 0.0 else 0.0


@_njit
def segment_integral(n: float, radius: float, sinkage: float) -> float:
    """``∫ d(x)ⁿ dx`` [m^(n+1)] over the chord of a circle of ``radius`` whose bottom is sunk
    to ``sinkage``, ``d(x) = z − R + √(R² − x²)`` (both halves: the lower segment)."""
    if sinkage <= 0.0:
        return 0.0
    t0 = math.acos(1.0 - sinkage / radius) if sinkage < radius else HALF_PI
    total = 0.0
    for q in range(_N_LEG):
        t = t0 * LEG_X[q]
        d = radius * math.cos(t) - radius + sinkage
        if d > 0.0:
            total += LEG_W[q] * d ** n * math.cos(t)
    return radius * t0 * total


@_njit
def wheel_front_length(radius: float, sinkage: float) -> float:
    """Contact length of a rigid rim from the bottom to the entry point,
    ``√(2Rz − z²)`` (R at the axle) [m]."""
    return 0.5 * leg_contact_length(radius, sinkage)


@_njit
def wheel_bearing(k_phi: float, k_c: float, n: float, radius: float, width: float,
                  grid: float, sinkage: float) -> float:
    """Bekker's rigid-wheel bearing [N]: the pressure ``k dⁿ`` under the front half of the
    rim's lower segment (no rebound behind the bottom), ``W k ∫₀^L d(x)ⁿ dx``, k the modulus
    of the W × L footprint."""
    length = wheel_front_length(radius, sinkage)
    k = plate_modulus(k_phi, k_c, inv_bekker_width(width, length, grid))
    return 0.5 * width * k * segment_integral(n, radius, sinkage)


@_njit
def wheel_sinkage(load: float, k_phi: float, k_c: float, n: float, radius: float,
                  width: float, grid: float, belly_k: float, belly_area: float,
                  belly_clearance: float) -> float:
    """Sinkage [m] at which a rim and the belly share it carries once sunk past the belly's
    clearance carry ``load``; -1 if even sunk to the axle they carry less."""
    if (wheel_bearing(k_phi, k_c, n, radius, width, grid, radius)
            + belly_load(belly_k, belly_area, belly_clearance, radius)) < load:
        return -1.0
    lo = 0.0
    hi = radius
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if (wheel_bearing(k_phi, k_c, n, radius, width, grid, mid)
                + belly_load(belly_k, belly_area, belly_clearance, mid)) >= load:
            hi = mid
        else:
            lo = mid
        if hi - lo < 1e-12 * radius:
            break
    return hi


@_njit
def wheel_forces(k_phi: float, k_c: float, n: float, c: float, tan_phi: float,
                 janosi_k: float, radius: float, width: float, grid: float, sinkage: float,
                 rim_load: float, slip: float) -> tuple[float, float, float]:
    """Bekker's method for a driven rigid wheel at ``sinkage`` carrying ``rim_load``:
    ``(thrust H [N], compaction resistance R_c [N], driving torque R·H [N m])``.

    ``H = (c W L + W_r tan φ)(1 − (1 − e^(−x))/x)``, ``x = s L / K`` (Janosi–Hanamoto over the
    footprint of length L, each point sheared by s·L on average), ``R_c = W k z^(n+1)/(n+1)``
    (the work of making the rut per unit length).
    """
    length = wheel_front_length(radius, sinkage)
    k = plate_modulus(k_phi, k_c, inv_bekker_width(width, length, grid))
    r_c = width * k * sinkage ** (n + 1.0) / (n + 1.0)
    x = slip * length / janosi_k
    h = (c * width * length + rim_load * tan_phi) * janosi_mobilisation(x)
    return h, r_c, radius * h


@_njit
def wheel_table(k_phi: np.ndarray, belly_k: np.ndarray, k_c: float, n: float, c: float,
                tan_phi: float, janosi_k: float, radius: float, width: float, grid: float,
                belly_area: float, belly_clearance: float, load: float, slips: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Steady states of a wheel and its share of the belly on a (soil, slip) grid at one load.

    Returns ``(sinkage [m], drawbar pull net of compaction and of the belly's sliding
    friction [N], torque [N m], bearing)``, each (len(k_phi), len(slips)). Where the unit
    cannot carry the load (``bearing`` False) the values are those of the rim sunk to its
    axle.
    """
    nu = k_phi.size
    ns = slips.size
    sink = np.empty((nu, ns))
    dp = np.empty((nu, ns))
    tq = np.empty((nu, ns))
    bearing = np.empty((nu, ns), dtype=np.bool_)
    for i in range(nu):
        z = wheel_sinkage(load, k_phi[i], k_c, n, radius, width, grid, belly_k[i],
                          belly_area, belly_clearance)
        ok = z >= 0.0
        if not ok:
            z = radius
        nb = belly_load(belly_k[i], belly_area, belly_clearance, z)
        rim = max(load - nb, 0.0)
        for j in range(ns):
            h, r_c, t = wheel_forces(k_phi[i], k_c, n, c, tan_phi, janosi_k, radius, width,
                                     grid, z, rim, slips[j])
            sink[i, j] = z
            dp[i, j] = h - r_c - tan_phi * nb
            tq[i, j] = t
            bearing[i, j] = ok
    return sink, dp, tq, bearing


@_njit
def crossing_slip(j: int, prev: float, total: float, resistance: float,
                  slip_step: float) -> float:
    """Slip at which a drawbar pull on the uniform slip grid, first >= ``resistance`` at
    index j (``prev`` at j - 1), reaches it (linear between the grid points)."""
    if j == 0:
        return 0.0
    return slip_step * (j - 1 + (resistance - prev) / (total - prev))


@_njit
def first_balance(dp_row: np.ndarray, slip_step: float, resistance: float) -> float:
    """Smallest slip at which ``dp_row`` (on the uniform slip grid) reaches
    ``resistance``; -1 if none on the grid."""
    for j in range(dp_row.size):
        if dp_row[j] >= resistance:
            return crossing_slip(j, dp_row[j - 1] if j > 0 else 0.0, dp_row[j], resistance,
                                 slip_step)
    return -1.0


@_njit
def leg_contact_length(radius: float, sinkage: float) -> float:
    """Surface chord of a C-leg circle's lower segment at ``sinkage``, ``2√(2Rz − z²)`` up to
    2R [m]."""
    if sinkage <= 0.0:
        return 0.0
    if sinkage >= radius:
        return 2.0 * radius
    return 2.0 * math.sqrt(sinkage * (2.0 * radius - sinkage))


@_njit
def leg_bearing(k_phi: float, k_c: float, n: float, radius: float, width: float,
                grid: float, sinkage: float) -> float:
    """Vertical force [N] the soil exerts on the lower segment of a C-leg's circle (radius
    R, width W) sunk to ``sinkage``: ``W k ∫ d(x)ⁿ dx`` over the submerged profile, k the
    modulus of the W × chord patch."""
    k = plate_modulus(k_phi, k_c, inv_bekker_width(width, leg_contact_length(radius, sinkage),
                                                   grid))
    return width * k * segment_integral(n, radius, sinkage)


@_njit
def leg_sinkage(load: float, k_phi: float, k_c: float, n: float, radius: float, width: float,
                grid: float) -> float:
    """Sinkage [m] at which a C-leg's circle carries ``load`` (inf if no depth does)."""
    hi = radius
    while leg_bearing(k_phi, k_c, n, radius, width, grid, hi) < load:
        hi *= 2.0
        if hi > 1e4:
            return math.inf
    lo = 0.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if leg_bearing(k_phi, k_c, n, radius, width, grid, mid) >= load:
            hi = mid
        else:
            lo = mid
        if hi - lo < 1e-12 * radius:
            break
    return hi


@_njit
def stride_fraction(sinkage: float, radius: float, hip_height: float) -> float:
    """Rotary walking's stride over its firm-ground 2R: the chord of the leg's circle
    (centre R above its bottom, sunk by ``sinkage``) at the resting hip height,
    ``√(1 − u²)``, ``u = (h + z − R)/R``; the full stride where u <= 0."""
    u = (hip_height + sinkage - radius) / radius
    if u <= 0.0:
        return 1.0
    if u >= 1.0:
        return 0.0
    return math.sqrt(1.0 - u * u)


@_njit
def janosi_mobilisation(x: float) -> float:
    """Mean of ``1 − e^(−j/K)`` over a contact sheared from 0 to ``x K``:
    ``1 − (1 − e^(−x)) / x``."""
    if x <= 1e-8:
        return 0.5 * x
    return 1.0 - (1.0 - math.exp(-x)) / x


@_njit
def shear_slip(resistance: float, thrust_max: float, shear_length: float,
               janosi_k: float) -> float:
    """Slip i in [0, 1] at which a foothold sheared over ``i · shear_length`` gives the
    thrust ``resistance`` out of ``thrust_max``; -1 if even i = 1 gives less."""
    if resistance <= 0.0:
        return 0.0
    x_max = shear_length / janosi_k
    target = resistance / thrust_max
    if janosi_mobilisation(x_max) < target:
        return -1.0
    lo = 0.0
    hi = x_max
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if janosi_mobilisation(mid) >= target:
            hi = mid
        else:
            lo = mid
    return hi / x_max


@_njit
def grid_position(alpha: float, log_alpha0: float, dlog_alpha: float, nu: int) -> float:
    """Fractional index of α on the tables' uniform log-α grid (clamped to its ends)."""
    if alpha <= 0.0:
        return 0.0
    f = (math.log(alpha) - log_alpha0) / dlog_alpha
    if f < 0.0:
        return 0.0
    if f > nu - 1:
        return nu - 1.0
    return f


@_njit
def lerp(values: np.ndarray, f: float) -> float:
    """``values`` (1-D) at fractional index f in [0, len - 1]."""
    i = int(f)
    if i >= values.size - 1:
        return values[values.size - 1]
    t = f - i
    return values[i] + t * (values[i + 1] - values[i])


@_njit
def invert_decreasing(values: np.ndarray, v: float) -> float:
    """Fractional index at which the non-increasing ``values`` reach ``v`` (the strongest
    index on a plateau; clamped to the ends)."""
    last = values.size - 1
    if v >= values[0]:
        lo = 0
        while lo < last and values[lo + 1] >= v:
            lo += 1
        return float(lo)
    if v <= values[last]:
        return float(last)
    lo = 0
    hi = last  # values[lo] > v >= values[hi]
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if values[mid] > v:
            lo = mid
        else:
            hi = mid
    return lo + (values[lo] - v) / (values[lo] - values[hi])


@_njit
def relax(sinkage: float, target: float, travel: float, length: float) -> float:
    """First-order relaxation of a sinkage toward ``target`` over ``travel`` [m] of
    rolling/stepping with relaxation length ``length`` [m]."""
    return target + (sinkage - target) * math.exp(-travel / length)


# Layout of the vehicles' packed constants (one float64 array per vehicle, so that a step
# passes few arguments: each costs the compiled dispatcher a type check).
P_LOG_ALPHA0 = 0  # log of the first table strength [ln(N/cm³)]
P_DLOG_ALPHA = 1  # log-strength step of the tables
P_MAX_COMMAND = 2  # largest command [m/s]
P_WEIGHT = 3  # weight with payload [N]
P_RADIUS = 4  # wheel or leg radius [m]
P_RELAX = 5  # wheel: shortest relaxation length; legs: the relaxation length [m]
P_TORQUE_LIMIT = 6  # wheel motor torque limit [N m]
P_F_BEARING = 7  # largest table index without wheel bearing (-1: none)
P_SLIP_STEP = 8  # step of the uniform slip grid of the wheel tables
P_WIDTH = 6  # leg width [m] (legs reuse the wheel-only slots)
P_COHESION = 7  # soil cohesion [Pa]
P_TAN_PHI = 8  # tan of the friction angle
P_JANOSI = 9  # Janosi shear modulus K [m]
P_HIP_HEIGHT = 10  # RHex: resting hip height [m]
N_PARAMS = 11

# Step errors (the caller raises).
BAD_ALPHA = -1  # NaN strength
BAD_COMMAND = -2  # command outside [0, max] or NaN
BAD_DT = -3  # dt negative or not finite
BAD_GRADE = -4  # |grade| >= π/2 or NaN


@_njit
def _check_step(alpha: np.ndarray, command: float, dt: float, grade: float,
                max_command: float) -> int:
    if not 0.0 <= command <= max_command:
        return BAD_COMMAND
    if not 0.0 <= dt < math.inf:
        return BAD_DT
    if not -HALF_PI < grade < HALF_PI:
        return BAD_GRADE
    for a in alpha:
        if a != a:
            return BAD_ALPHA
    return MOBILE


@_njit
def wheel_balance(f_eff: np.ndarray, resistance: float, tables: np.ndarray, ns: int,
                  slip_step: float, torque_limit: float, f_bearing: float,
                  torque: np.ndarray) -> tuple[float, int]:
    """Common slip of wheels driven at one rim speed, each at its effective table position.

    ``tables`` rows: 0 the reference sinkage, 1..ns the drawbar pull at slips
    ``j · slip_step``, ns+1..2ns the torque. Writes each wheel's driving torque into
    ``torque`` (at the balance, else at the largest slip; capped at the limit) and returns
    ``(slip against the command, reason)``. The drives are power-limited: where a wheel
    needs a torque T above the limit the common rim speed falls to ``limit / T`` of the
    command.
    """
    nc = f_eff.size
    slip = -1.0
    prev = 0.0
    for j in range(ns):
        total = 0.0
        for i in range(nc):
            total += lerp(tables[1 + j], f_eff[i])
        if total >= resistance:
            slip = crossing_slip(j, prev, total, resistance, slip_step)
            break
        prev = total
    js, ts = slip_index(slip if slip >= 0.0 else (ns - 1) * slip_step, ns, slip_step)
    rim_speed = 1.0
    buried = False
    for i in range(nc):
        if f_eff[i] <= f_bearing:
            buried = True
        t0 = lerp(tables[1 + ns + js], f_eff[i])
        t = t0 + ts * (lerp(tables[2 + ns + js], f_eff[i]) - t0)
        if t > torque_limit:
            if torque_limit / t < rim_speed:
                rim_speed = torque_limit / t
            t = torque_limit
        torque[i] = t
    if buried:
        return 1.0, BEARING
    if slip < 0.0:
        return 1.0, DRAWBAR
    slip = 1.0 - (1.0 - slip) * rim_speed
    if slip >= IMMOBILISED_SLIP:
        return 1.0, TORQUE
    return slip, MOBILE


@_njit
def slip_index(slip: float, ns: int, slip_step: float) -> tuple[int, float]:
    """Lower grid index and fraction of ``slip`` on the uniform slip grid."""
    x = slip / slip_step
    j = int(x)
    if j > ns - 2:
        j = ns - 2
    return j, x - j


@_njit
def wheeled_step(sinkage: np.ndarray, alpha: np.ndarray, command: float, dt: float,
                 grade: float, tables: np.ndarray, params: np.ndarray,
                 out: np.ndarray) -> tuple[float, int]:
    """One step of the wheeled vehicle (see :class:`~.vehicles.WheeledVehicle`).

    Writes the new sinkage into ``out[:c]`` and the torque into ``out[c:]`` (the caller
    allocates it: cheaper than returning compiled arrays) and returns ``(slip, reason)``;
    a negative reason is an argument error.
    """
    nc = sinkage.size
    new = out[:nc]
    torque = out[nc:]
    err = _check_step(alpha, command, dt, grade, params[P_MAX_COMMAND])
    if err != MOBILE:
        return 1.0, err
    sink_ref = tables[0]
    nu = sink_ref.size
    ns = (tables.shape[0] - 1) // 2
    radius = params[P_RADIUS]
    travel = command * dt
    f_eff = np.empty(nc)
    for i in range(nc):
        target = lerp(sink_ref, grid_position(alpha[i], params[P_LOG_ALPHA0],
                                              params[P_DLOG_ALPHA], nu))
        z = sinkage[i]
        zc = z if z < radius else radius
        length = math.sqrt(zc * (2.0 * radius - zc))
        if length < params[P_RELAX]:
            length = params[P_RELAX]
        z = relax(z, target, travel, length)
        z = 0.0 if z < 0.0 else (radius if z > radius else z)
        new[i] = z
        f_eff[i] = invert_decreasing(sink_ref, z)
    return wheel_balance(f_eff, params[P_WEIGHT] * math.sin(grade), tables, ns,
                         params[P_SLIP_STEP], params[P_TORQUE_LIMIT], params[P_F_BEARING],
                         torque)


@_njit
def wheeled_step_many(sinkage: np.ndarray, alpha: np.ndarray, command: np.ndarray, dt: float,
                      grade: np.ndarray, tables: np.ndarray, params: np.ndarray,
                      out: np.ndarray, slip: np.ndarray, reason: np.ndarray) -> None:
    """:func:`wheeled_step` of m vehicles of one kind: row k of ``sinkage``/``alpha``
    (m, c), ``command``/``grade`` (m,); writes row k of ``out`` (m, 2c), ``slip`` and
    ``reason`` (m,), each row what one call of :func:`wheeled_step` gives."""
    for k in range(sinkage.shape[0]):
        s, r = wheeled_step(sinkage[k], alpha[k], command[k], dt, grade[k], tables, params,
                            out[k])
        slip[k] = s
        reason[k] = r


@_njit
def wheeled_steady(alpha: np.ndarray, n_wheels: int, grade: float, tables: np.ndarray,
                   params: np.ndarray):
    """Steady state of the wheeled vehicle with every wheel on ground of strength α.

    Returns ``(slip (m,), sinkage (m,), torque (m,), reason (m,))`` for the m strengths;
    the sinkage is the reference (level, self-propelled) one that a step relaxes to.
    """
    m = alpha.size
    nu = tables.shape[1]
    ns = (tables.shape[0] - 1) // 2
    resistance = params[P_WEIGHT] * math.sin(grade)
    slip = np.empty(m)
    sinkage = np.empty(m)
    torque_out = np.empty(m)
    reason = np.empty(m, dtype=np.int64)
    f_eff = np.empty(n_wheels)
    torque = np.empty(n_wheels)
    for k in range(m):
        f = grid_position(alpha[k], params[P_LOG_ALPHA0], params[P_DLOG_ALPHA], nu)
        # The position a settled wheel's sinkage maps back to (as in a step).
        f = invert_decreasing(tables[0], lerp(tables[0], f))
        for i in range(n_wheels):
            f_eff[i] = f
        s, r = wheel_balance(f_eff, resistance, tables, ns, params[P_SLIP_STEP],
                             params[P_TORQUE_LIMIT], params[P_F_BEARING], torque)
        slip[k] = s
        reason[k] = r
        torque_out[k] = torque[0]
        sinkage[k] = lerp(tables[0], f)
    return slip, sinkage, torque_out, reason


@_njit
def stance(sinkage: np.ndarray, loads: np.ndarray, tripod: np.ndarray, which: int,
           resistance: float, radius: float, width: float, cohesion: float, tan_phi: float,
           janosi_k: float, hip_height: float) -> tuple[float, float, float]:
    """One tripod's stance (legs with ``tripod == which``): ``(advance over the firm-ground
    2R, stride fraction, shear slip)``; a shear slip of 1 where the legs cannot shear enough
    soil to overcome the resistance."""
    deepest = 0.0
    thrust = 0.0
    for i in range(sinkage.size):
        if tripod[i] != which:
            continue
        z = sinkage[i]
        if z > deepest:
            deepest = z
        thrust += cohesion * width * leg_contact_length(radius, z) + loads[i] * tan_phi
    stride = stride_fraction(deepest, radius, hip_height)
    i_shear = shear_slip(resistance, thrust, 2.0 * radius, janosi_k)
    if i_shear < 0.0:
        return 0.0, stride, 1.0
    return stride * (1.0 - i_shear), stride, i_shear


@_njit
def tripod_advance(sinkage: np.ndarray, loads: np.ndarray, tripod: np.ndarray,
                   resistance: float, params: np.ndarray) -> tuple[float, int]:
    """Advance per leg cycle as a fraction of the firm-ground advance, and the reason of
    immobilisation, of legs at ``sinkage`` in two alternating tripods (0 and 1), each in
    stance for half the cycle. Immobilised where the slip ``1 − advance`` reaches
    :data:`IMMOBILISED_SLIP`: "high_centred" if the strides (the body no longer lifted off
    its belly) did it, "thrust" if the shear slip on a grade did."""
    advance = 0.0
    stride = 0.0
    for t in range(2):
        a, f, _ = stance(sinkage, loads, tripod, t, resistance, params[P_RADIUS],
                         params[P_WIDTH], params[P_COHESION], params[P_TAN_PHI],
                         params[P_JANOSI], params[P_HIP_HEIGHT])
        advance += 0.5 * a
        stride += 0.5 * f
    if 1.0 - advance >= IMMOBILISED_SLIP:
        return 0.0, HIGH_CENTRED if 1.0 - stride >= IMMOBILISED_SLIP else THRUST
    return advance, MOBILE


@_njit
def rhex_step(sinkage: np.ndarray, alpha: np.ndarray, command: float, dt: float,
              grade: float, sink_tables: np.ndarray, legs: np.ndarray, params: np.ndarray,
              new: np.ndarray) -> tuple[float, int]:
    """One step of the RHex vehicle (see :class:`~.vehicles.RHexVehicle`).

    ``legs`` rows: load [N], load class (row of ``sink_tables``), tripod, per leg. Writes
    the new sinkage into ``new`` (c,) and returns ``(slip, reason)``; a negative reason is
    an argument error.
    """
    nc = sinkage.size
    err = _check_step(alpha, command, dt, grade, params[P_MAX_COMMAND])
    if err != MOBILE:
        return 1.0, err
    nu = sink_tables.shape[1]
    travel = command * dt
    for i in range(nc):
        target = lerp(sink_tables[int(legs[1, i])],
                      grid_position(alpha[i], params[P_LOG_ALPHA0], params[P_DLOG_ALPHA], nu))
        z = relax(sinkage[i], target, travel, params[P_RELAX])
        new[i] = z if z > 0.0 else 0.0
    advance, reason = tripod_advance(new, legs[0], legs[2], params[P_WEIGHT] * math.sin(grade),
                                     params)
    return 1.0 - advance, reason


@_njit
def rhex_step_many(sinkage: np.ndarray, alpha: np.ndarray, command: np.ndarray, dt: float,
                   grade: np.ndarray, sink_tables: np.ndarray, legs: np.ndarray,
                   params: np.ndarray, new: np.ndarray, slip: np.ndarray,
                   reason: np.ndarray) -> None:
    """:func:`rhex_step` of m vehicles of one kind (as :func:`wheeled_step_many`; ``new``
    (m, c))."""
    for k in range(sinkage.shape[0]):
        s, r = rhex_step(sinkage[k], alpha[k], command[k], dt, grade[k], sink_tables, legs,
                         params, new[k])
        slip[k] = s
        reason[k] = r


@_njit
def rhex_steady(alpha: np.ndarray, grade: float, sink_tables: np.ndarray, legs: np.ndarray,
                params: np.ndarray):
    """Steady state of the RHex vehicle with every leg on ground of strength α.

    Returns ``(slip (m,), sinkage (m, c), reason (m,))``.
    """
    m = alpha.size
    nc = legs.shape[1]
    nu = sink_tables.shape[1]
    resistance = params[P_WEIGHT] * math.sin(grade)
    slip = np.empty(m)
    sinkage = np.empty((m, nc))
    reason = np.empty(m, dtype=np.int64)
    for k in range(m):
        f = grid_position(alpha[k], params[P_LOG_ALPHA0], params[P_DLOG_ALPHA], nu)
        for i in range(nc):
            sinkage[k, i] = lerp(sink_tables[int(legs[1, i])], f)
        advance, r = tripod_advance(sinkage[k], legs[0], legs[2], resistance, params)
        slip[k] = 1.0 - advance
        reason[k] = r
    return slip, sinkage, reason
