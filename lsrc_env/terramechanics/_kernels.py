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
BEARING = 1  # a wheel sunk to its axle: no bearing within the rim
DRAWBAR = 2  # no slip in [0, s_max] at which the drawbar pull balances the resistance
TORQUE = 3  # the balancing slip needs more than the motor torque
HIGH_CENTRED = 4  # a stance leg sank past the belly clearance
THRUST = 5  # the stance legs cannot shear enough soil to overcome the resistance


@_njit
def plate_modulus(k_phi: float, k_c: float, b: float) -> float:
    """``max(k_c / b + k_φ, 0)``; b = 0 bears nothing unless k_c = 0."""
    if k_c == 0.0:
        return k_phi
    if b <= 0.0:
        return 0.0
    m = k_c / b + k_phi
    return m if m > 0.0 else 0.0


@_njit
def rim_forces(k_phi: float, k_c: float, n: float, c: float, tan_phi: float, janosi_k: float,
               radius: float, width: float, b_fixed: float, theta1: float, slip: float,
               c1: float, c2: float) -> tuple[float, float, float]:
    """Wong–Reece stresses integrated over a rigid rim's contact arc 0 <= θ <= θ1.

    Returns ``(vertical load [N], rim drawbar pull [N], driving torque [N m])``. The Bekker
    width is ``b_fixed`` if > 0, else the footprint's ``2A/P`` with length ``R sin θ1``.
    """
    if theta1 <= 0.0:
        return 0.0, 0.0, 0.0
    if b_fixed > 0.0:
        b = b_fixed
    else:
        length = radius * math.sin(theta1)
        b = length * width / (length + width)
    k = plate_modulus(k_phi, k_c, b)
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
def bulldozing(c: float, tan_phi: float, unit_weight: float, width: float,
               sinkage: float) -> float:
    """Rankine passive resistance of the soil ahead of a rim sunk by ``sinkage`` [N]."""
    if sinkage <= 0.0:
        return 0.0
    phi = math.atan(tan_phi)
    kp = math.tan(0.25 * math.pi + 0.5 * phi) ** 2
    return width * (0.5 * unit_weight * sinkage * sinkage * kp
                    + 2.0 * c * sinkage * math.sqrt(kp))


@_njit
def rim_sinkage_angle(load: float, k_phi: float, k_c: float, n: float, c_coh: float,
                      tan_phi: float, janosi_k: float, radius: float, width: float,
                      b_fixed: float, slip: float, c1: float, c2: float) -> float:
    """Entry angle θ1 at which the rim carries ``load`` at ``slip``; -1 if even θ1 = π/2
    (sunk to the axle) carries less."""
    fz_max = rim_forces(k_phi, k_c, n, c_coh, tan_phi, janosi_k, radius, width, b_fixed,
                        HALF_PI, slip, c1, c2)[0]
    if fz_max < load:
        return -1.0
    # Illinois (bracketed regula falsi): F_z rises from 0 (possibly flat while the footprint
    # is too narrow to bear) to fz_max; ~10 evaluations instead of bisection's ~45.
    a, fa = 0.0, -load
    b, fb = HALF_PI, fz_max - load
    side = 0
    for _ in range(200):
        c = (a * fb - b * fa) / (fb - fa)
        if not a < c < b:
            c = 0.5 * (a + b)
        fc = rim_forces(k_phi, k_c, n, c_coh, tan_phi, janosi_k, radius, width, b_fixed, c,
                        slip, c1, c2)[0] - load
        if fc >= 0.0:
            b, fb = c, fc
            if side == 1:
                fa *= 0.5
            side = 1
        else:
            a, fa = c, fc
            if side == -1:
                fb *= 0.5
            side = -1
        if fb <= 1e-12 * load or b - a < 1e-13:
            break
    return b


@_njit
def wheel_table(k_phi: np.ndarray, k_c: float, n: float, c: float, tan_phi: float,
                janosi_k: float, unit_weight: float, radius: float, width: float,
                b_fixed: float, load: float, slips: np.ndarray, c1: float,
                c2: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Steady rim states on a (soil, slip) grid at one load.

    Returns ``(sinkage [m], drawbar pull net of bulldozing [N], torque [N m], bearing)``,
    each (len(k_phi), len(slips)). Where the rim cannot carry the load (``bearing`` False)
    the values are those of the rim sunk to its axle, the chassis carrying the rest.
    """
    nu = k_phi.size
    ns = slips.size
    sink = np.empty((nu, ns))
    dp = np.empty((nu, ns))
    tq = np.empty((nu, ns))
    bearing = np.empty((nu, ns), dtype=np.bool_)
    for i in range(nu):
        for j in range(ns):
            th = rim_sinkage_angle(load, k_phi[i], k_c, n, c, tan_phi, janosi_k, radius,
                                   width, b_fixed, slips[j], c1, c2)
            bearing[i, j] = th >= 0.0
            if th < 0.0:
                th = HALF_PI
            _, fx, t = rim_forces(k_phi[i], k_c, n, c, tan_phi, janosi_k, radius, width,
                                  b_fixed, th, slips[j], c1, c2)
            z = radius * (1.0 - math.cos(th))
            sink[i, j] = z
            dp[i, j] = fx - bulldozing(c, tan_phi, unit_weight, width, z)
            tq[i, j] = t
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
def leg_bearing(k_phi: float, n: float, radius: float, width: float, sinkage: float) -> float:
    """Vertical force [N] the soil exerts on a C-leg's semicircular profile (radius R,
    width W) pressed to ``sinkage``: ``W k_φ ∫ d(x)ⁿ dx`` over the submerged profile."""
    if sinkage <= 0.0:
        return 0.0
    t0 = math.acos(1.0 - sinkage / radius) if sinkage < radius else HALF_PI
    total = 0.0
    for q in range(_N_LEG):
        t = t0 * LEG_X[q]
        d = radius * math.cos(t) - radius + sinkage
        if d > 0.0:
            total += LEG_W[q] * d ** n * math.cos(t)
    return width * k_phi * radius * t0 * total


@_njit
def leg_sinkage(load: float, k_phi: float, n: float, radius: float, width: float) -> float:
    """Sinkage [m] at which a C-leg's profile carries ``load``."""
    hi = radius
    while leg_bearing(k_phi, n, radius, width, hi) < load:
        hi *= 2.0
        if hi > 1e4:
            return math.inf
    lo = 0.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if leg_bearing(k_phi, n, radius, width, mid) >= load:
            hi = mid
        else:
            lo = mid
        if hi - lo < 1e-12 * radius:
            break
    return hi


@_njit
def leg_contact_length(radius: float, sinkage: float) -> float:
    """Surface chord of a C-leg's profile at ``sinkage``, ``2√(2Rz − z²)`` up to 2R [m]."""
    if sinkage <= 0.0:
        return 0.0
    if sinkage >= radius:
        return 2.0 * radius
    return 2.0 * math.sqrt(sinkage * (2.0 * radius - sinkage))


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
P_CLEARANCE = 10  # belly clearance [m]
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
    ``(slip, reason)``.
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
    over = False
    buried = False
    for i in range(nc):
        if f_eff[i] <= f_bearing:
            buried = True
        t0 = lerp(tables[1 + ns + js], f_eff[i])
        t = t0 + ts * (lerp(tables[2 + ns + js], f_eff[i]) - t0)
        if t > torque_limit:
            over = True
            t = torque_limit
        torque[i] = t
    if buried:
        return 1.0, BEARING
    if slip < 0.0:
        return 1.0, DRAWBAR
    if over:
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
           janosi_k: float, clearance: float) -> tuple[float, float, int]:
    """One tripod's stance (legs with ``tripod == which``): ``(stride fraction of the
    firm-ground 2R, shear slip, reason)``."""
    deepest = 0.0
    thrust = 0.0
    for i in range(sinkage.size):
        if tripod[i] != which:
            continue
        z = sinkage[i]
        if z > deepest:
            deepest = z
        thrust += cohesion * width * leg_contact_length(radius, z) + loads[i] * tan_phi
    if deepest >= clearance:
        return 0.0, 1.0, HIGH_CENTRED
    i_shear = shear_slip(resistance, thrust, 2.0 * radius, janosi_k)
    if i_shear < 0.0:
        return 0.0, 1.0, THRUST
    stride = 1.0 - deepest / (math.pi * radius)
    return (stride if stride > 0.0 else 0.0) * (1.0 - i_shear), i_shear, MOBILE


@_njit
def tripod_advance(sinkage: np.ndarray, loads: np.ndarray, tripod: np.ndarray,
                   resistance: float, params: np.ndarray) -> tuple[float, int]:
    """Advance per leg cycle as a fraction of the firm-ground advance, and the reason of
    immobilisation, of legs at ``sinkage`` in two alternating tripods (0 and 1): each
    stance is half the cycle; a tripod that cannot progress strands the rover (high-centred
    on it, or slipping in place every other half-cycle)."""
    advance = 0.0
    for t in range(2):
        fraction, _, reason = stance(sinkage, loads, tripod, t, resistance, params[P_RADIUS],
                                     params[P_WIDTH], params[P_COHESION], params[P_TAN_PHI],
                                     params[P_JANOSI], params[P_CLEARANCE])
        if reason != MOBILE:
            return 0.0, reason
        advance += 0.5 * fraction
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
