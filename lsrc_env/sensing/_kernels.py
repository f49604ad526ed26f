"""Compiled per-footstep kernels (numba): the simulated press and the penetration fit.

A footstep's press and fit are ~70 numpy operations on ~130–400 samples, each costing its call
overhead rather than its arithmetic; compiled loops remove that overhead. These kernels are
the only implementation of the algorithms: the public functions of
:mod:`~lsrc_env.sensing.footstep` and :mod:`~lsrc_env.sensing.estimator` validate their
arguments, draw the sensor noise and raise the errors, then call in here with float64 arrays
and Python scalars that are already checked.

The loops repeat the numpy expressions they replaced operation for operation (the same
floats), except the fit's five weighted sums, which are sequential here and were BLAS dot
products before (round-off, ~1e-16 relative).

Every kernel is ``njit(cache=True)``: compiled on its first call in a process (not at import)
and cached to ``__pycache__``, so later processes only load the machine code.
``error_model="numpy"``: a float division by zero gives inf or nan as it did in numpy (the
hinge fit relies on it) instead of raising ZeroDivisionError.
"""

from __future__ import annotations

import math

import numba
import numpy as np

_njit = numba.njit(cache=True, error_model="numpy")

N_GRID = 257  # soil-depth samples of the force law (≤ 0.16 mm apart over a 4 cm stroke)
# Granular unloading is nearly elastic and much stiffer than loading (most of the penetration
# is plastic); only the retract's end of the trace depends on this ratio.
UNLOAD_STIFFNESS_RATIO = 10.0
RETRACT_CM = 0.5  # recorded part of the retract
CRUST_REFERENCE_DIAMETER_CM = 1.27  # Traveler's toe, with which crust strengths are measured
# A brittle crust loses its load over this fraction of its thickness once it breaks.
CRUST_DROP_FRACTION = 0.25
_LOGE2 = math.log(2.0)

# Fit statuses: 0 is an estimate, the others name why the trace has no loading phase to fit
# (the estimator turns them into ValueErrors).
FIT_OK = 0
FIT_NO_RISE = 1  # depth never increases before its deepest point (extra: -, -)
FIT_RETREAT = 2  # depth retreats during loading (extra: retreat, rise [m])
FIT_NO_FORCE = 3  # force never positive during loading
FIT_ABOVE_END = 4  # force above the end threshold from the first loading sample
FIT_TOO_SHORT = 5  # loading phase shorter than min_points (extra: its length, -)
FIT_FLAT = 6  # depth constant within the fit window

# Phase location (see the estimator's module docstring).
_MAX_SMOOTH = 51  # running mean of ~1 % of the record, 3 to 51 samples
MAX_RETREAT_FRACTION = 0.25
_START_TOLERANCE = 0.01
_ONSET_SIGMAS = 3.0
_MAD_TO_SIGMA = 1.4826  # σ of a Gaussian per unit median absolute deviation


@_njit
def _softplus(x: float) -> float:
    """log(1 + eˣ) as ``np.logaddexp(0.0, x)`` evaluates it (the same float)."""
    if x == 0.0:
        return _LOGE2
    if x < 0.0:
        return math.log1p(math.exp(x))
    return x + math.log1p(math.exp(-x))


@_njit
def _buckling_terms(stiffness_n_per_cm: float, buckling_force_n: float,
                    post_buckling_stiffness_n_per_cm: float, buckling_width_n: float
                    ) -> tuple[float, float]:
    """``((1/k₂ − 1/k₁)·s, _softplus(−f_b/s))``: the force-independent parts of δ(f), computed
    once per press rather than per force (0, 0 for a toe that never buckles)."""
    if not math.isfinite(buckling_force_n):
        return 0.0, 0.0
    s = buckling_width_n
    extra = 1.0 / post_buckling_stiffness_n_per_cm - 1.0 / stiffness_n_per_cm
    return extra * s, _softplus(-buckling_force_n / s)


@_njit
def _deformation(force_n: float, stiffness_n_per_cm: float, buckling_force_n: float,
                 buckling_width_n: float, extra_s: float, offset: float) -> float:
    """δ(f) [cm] from the toe's law and its :func:`_buckling_terms` ``extra_s``, ``offset``."""
    delta = force_n / stiffness_n_per_cm
    if math.isfinite(buckling_force_n):
        delta = delta + extra_s * (_softplus((force_n - buckling_force_n) / buckling_width_n)
                                   - offset)
    return delta


@_njit
def toe_deformations_cm(force_n: np.ndarray, stiffness_n_per_cm: float,
                        buckling_force_n: float, post_buckling_stiffness_n_per_cm: float,
                        buckling_width_n: float) -> np.ndarray:
    """Toe compression δ(f) [cm] of each force of a (T,) array [N], (T,): the law in the
    footstep module docstring; ``inf`` stiffness: rigid, ``inf`` buckling force: never."""
    extra_s, offset = _buckling_terms(stiffness_n_per_cm, buckling_force_n,
                                      post_buckling_stiffness_n_per_cm, buckling_width_n)
    out = np.empty(force_n.size)
    for i in range(force_n.size):
        out[i] = _deformation(force_n[i], stiffness_n_per_cm, buckling_force_n,
                              buckling_width_n, extra_s, offset)
    return out


@_njit
def press_trace(alpha_ncm3: float, area_cm2: float, stiffness_n_per_cm: float,
                buckling_force_n: float, post_buckling_stiffness_n_per_cm: float,
                buckling_width_n: float, crust_strength_ncm2: float, crust_thickness_cm: float,
                layered: bool, layer_alpha_ncm3: float, layer_depth_cm: float,
                max_depth_m: float, max_force_n: float, penetration_speed_mps: float,
                sample_rate_hz: float, approach_m: float, hold_s: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free ``(depth_m, force_n)`` (T,) of one press: approach, press, hold, retract.

    Arguments are the validated ground (α, crust, optional layer), the toe's area and law and
    the gait's press parameters (see ``Toe``, ``Gait`` and ``simulate_footstep``).
    """
    # Force and kinematic depth as functions of the soil penetration, on a grid that ends
    # where either limit must have stopped the press (the soil alone, without the crust, then
    # carries the force limit), so stiff ground is resolved as finely as soft ground.
    max_depth_cm = 100.0 * max_depth_m
    weakest = min(alpha_ncm3, layer_alpha_ncm3) if layered else alpha_ncm3
    soil_max_cm = min(max_depth_cm, 1.001 * max_force_n / (weakest * area_cm2))
    spacing_cm = soil_max_cm / (N_GRID - 1)  # as np.linspace spaces its points
    crusted = crust_strength_ncm2 > 0
    peak_n = 0.0
    if crusted:
        # The strengths are Traveler yield forces per its toe area; a crust fails in punching
        # shear along the toe's rim, so the breaking force scales with the toe's diameter.
        diameter_cm = 2.0 * math.sqrt(area_cm2 / math.pi)
        peak_n = (crust_strength_ncm2 * math.pi / 4.0 * CRUST_REFERENCE_DIAMETER_CM
                  * diameter_cm)
    h = crust_thickness_cm
    extra_s, offset = _buckling_terms(stiffness_n_per_cm, buckling_force_n,
                                      post_buckling_stiffness_n_per_cm, buckling_width_n)
    force = np.empty(N_GRID)
    kin_cm = np.empty(N_GRID)
    n_kept = 0
    reached_cm = -math.inf
    for i in range(N_GRID):
        soil_cm = soil_max_cm if i == N_GRID - 1 else i * spacing_cm
        if layered:
            upper = min(soil_cm, layer_depth_cm)
            f = area_cm2 * (alpha_ncm3 * upper + layer_alpha_ncm3 * (soil_cm - upper))
        else:
            f = alpha_ncm3 * area_cm2 * soil_cm
        if crusted:
            # Elastic up to its breaking stress as the toe pushes through the crust's
            # thickness, then a brittle drop.
            if soil_cm <= h:
                f = f + peak_n * soil_cm / h
            else:
                f = f + peak_n * max(1.0 - (soil_cm - h) / (CRUST_DROP_FRACTION * h), 0.0)
        kin = soil_cm + _deformation(f, stiffness_n_per_cm, buckling_force_n, buckling_width_n,
                                     extra_s, offset)
        # The leg only moves down: where the toe springs back faster than the soil yields (a
        # crust breaking under a loaded toe) the state snaps to the next point the leg
        # reaches. Without a crust the force, hence the depth, only increases.
        if not crusted or i == 0 or kin > reached_cm:
            force[n_kept] = f
            kin_cm[n_kept] = kin
            n_kept += 1
        reached_cm = max(reached_cm, kin)

    stop_cm = max_depth_cm
    for i in range(1, n_kept):  # force[0] = 0 < max_force_n
        if force[i] >= max_force_n:
            t = (max_force_n - force[i - 1]) / (force[i] - force[i - 1])
            stop_cm = min(stop_cm, kin_cm[i - 1] + t * (kin_cm[i] - kin_cm[i - 1]))
            break

    # Time grid: contact (kinematic depth 0) falls exactly on a sample, so the noise-free
    # trace's onset does not jitter with α.
    step_cm = 100.0 * penetration_speed_mps / sample_rate_hz
    n_approach = math.ceil(100.0 * approach_m / step_cm)
    n_press = math.ceil(stop_cm / step_cm)
    n_hold = round(hold_s * sample_rate_hz)
    # A fixed retract length keeps the record length, hence the estimator's smoothing width
    # and the noise-free reading, continuous in α.
    n_retract = math.ceil(RETRACT_CM / step_cm)
    n_p = n_approach + n_press + 1
    n = n_p + n_hold + n_retract
    depth_m = np.empty(n)
    force_n = np.empty(n)
    j = 0  # kin_cm[j] <= depth < kin_cm[j + 1] (the depths only increase)
    for i in range(n_p):
        depth_cm = min((i - n_approach) * step_cm, stop_cm)
        # np.interp(depth_cm, kin_cm, force, left=0.0), as numpy interpolates
        if depth_cm < kin_cm[0]:
            f = 0.0
        elif depth_cm >= kin_cm[n_kept - 1]:
            f = force[n_kept - 1]
        else:
            while kin_cm[j + 1] <= depth_cm:
                j += 1
            if kin_cm[j] == depth_cm:
                f = force[j]
            else:
                slope = (force[j + 1] - force[j]) / (kin_cm[j + 1] - kin_cm[j])
                f = slope * (depth_cm - kin_cm[j]) + force[j]
        depth_m[i] = depth_cm / 100.0
        force_n[i] = f
    f_end = force_n[n_p - 1]
    unload_n_per_cm = UNLOAD_STIFFNESS_RATIO * alpha_ncm3 * area_cm2  # elastic unloading [N/cm]
    rebound_cm = _deformation(f_end, stiffness_n_per_cm, buckling_force_n, buckling_width_n,
                              extra_s, offset) + f_end / unload_n_per_cm
    rebound_cm = max(rebound_cm, 1e-9)
    for i in range(n_p, n_p + n_hold):
        depth_m[i] = stop_cm / 100.0
        force_n[i] = f_end
    for k in range(1, n_retract + 1):
        retract_cm = stop_cm - step_cm * k
        i = n_p + n_hold + k - 1
        depth_m[i] = retract_cm / 100.0
        force_n[i] = max(1.0 - (stop_cm - retract_cm) / rebound_cm, 0.0) * f_end
    return depth_m, force_n


@_njit
def add_noise(depth_m: np.ndarray, force_n: np.ndarray, noise: np.ndarray,
              force_noise_n: float, depth_noise_m: float, ground_plane_noise_m: float) -> None:
    """Add sensor noise in place to a (T,) trace from (2T + 1,) standard normals: white force
    noise from ``noise[:T]``, white depth noise from ``noise[T:2T]`` and one ground-plane
    offset from ``noise[2T]`` (stds in N and m)."""
    n = depth_m.size
    plane_m = ground_plane_noise_m * noise[2 * n]
    for i in range(n):
        force_n[i] += noise[i] * force_noise_n
        depth_m[i] = (depth_m[i] + noise[n + i] * depth_noise_m) + plane_m


@_njit
def _running_mean(x: np.ndarray, width: int) -> np.ndarray:
    """Centred running mean over odd ``width`` samples, edge values repeated, (T,): the
    difference of one cumulative sum of the padded signal."""
    half = width // 2
    n = x.size
    c = np.empty(n + 2 * half)
    acc = 0.0
    for i in range(n + 2 * half):
        acc += x[min(max(i - half, 0), n - 1)]
        c[i] = acc
    out = np.empty(n)
    out[0] = c[width - 1] / width
    for i in range(1, n):
        out[i] = (c[width - 1 + i] - c[i - 1]) / width
    return out


@_njit
def _hinge_onset(z: np.ndarray, f: np.ndarray, w: np.ndarray, last: int) -> tuple[int, float]:
    """Contact onset of the hinge model f = 0 for z < z₀, f = k·(z − z₀) for z ≥ z₀.

    Minimises the weighted SSE over k and a continuous z₀ no deeper than ``z[last]`` and no
    shallower than ``z[0]``. Partition j (samples j… in contact) allows z₀ in
    [z[j−1], z[j]]; its best z₀ is the unconstrained line's zero crossing clipped to that
    interval, and the SSE is continuous in z₀, so the onset moves smoothly with the data.
    All partitions in O(n) from reverse cumulative sums of w, wz, wz², wf, wfz, wf².

    Returns:
        (j, z₀): the first sample in contact and the onset depth.
    """
    m = w.size
    z_ref = z[0]  # the sums below lose less precision near the origin
    s_w = s_z = s_zz = s_f = s_fz = s_ff = 0.0
    sums = np.empty((6, last + 1))
    for i in range(m - 1, -1, -1):
        zi = z[i] - z_ref
        wz = w[i] * zi
        wf = w[i] * f[i]
        s_w += w[i]
        s_z += wz
        s_zz += wz * zi
        s_f += wf
        s_fz += wf * zi
        s_ff += wf * f[i]
        if i <= last:
            sums[0, i] = s_w
            sums[1, i] = s_z
            sums[2, i] = s_zz
            sums[3, i] = s_f
            sums[4, i] = s_fz
            sums[5, i] = s_ff
    before = 0.0  # SSE of the samples before the partition (f = 0 there)
    best_j, best_cost, best_z0 = 0, math.inf, 0.0
    for i in range(last + 1):
        s_w, s_z, s_zz = sums[0, i], sums[1, i], sums[2, i]
        s_f, s_fz, s_ff = sums[3, i], sums[4, i], sums[5, i]
        slope = (s_w * s_fz - s_z * s_f) / (s_w * s_zz - s_z * s_z)
        crossing = (s_z * slope - s_f) / (s_w * slope)
        hi = z[i] - z_ref
        lo = z[i - 1] - z_ref if i > 0 else hi
        z0 = crossing if math.isfinite(crossing) and slope > 0 else hi
        z0 = min(max(z0, lo), hi)
        num = s_fz - z0 * s_f
        den = s_zz - 2.0 * z0 * s_z + z0 * z0 * s_w
        gain = num * num / den if den > 0 else 0.0
        cost = before + s_ff - gain
        if cost < best_cost:
            best_j, best_cost, best_z0 = i, cost, z0
        before += w[i] * f[i] * f[i]
    return best_j, best_z0 + z_ref


@_njit
def _select(x: np.ndarray, k: int) -> float:
    """The k-th smallest entry of ``x`` (0-based), reordering ``x`` in place (Hoare's
    selection: O(n) on average, against O(n log n) for a sort; the same value)."""
    lo, hi = 0, x.size - 1
    while lo < hi:
        pivot = x[(lo + hi) // 2]
        i, j = lo, hi
        while i <= j:
            while x[i] < pivot:
                i += 1
            while x[j] > pivot:
                j -= 1
            if i <= j:
                x[i], x[j] = x[j], x[i]
                i += 1
                j -= 1
        if k <= j:
            hi = j
        elif k >= i:
            lo = i
        else:
            return x[k]
    return x[k]


@_njit
def fit_press(z: np.ndarray, f: np.ndarray, onset_force_n: float, onset_fraction: float,
              end_fraction: float, min_points: int
              ) -> tuple[int, float, float, int, int, float, float, float]:
    """Penetration fit of one trace (the estimator's module docstring, steps 1–4).

    Args:
        z: (T,) finite depth [m], T ≥ ``min_points``. f: (T,) finite force [N].
        onset_force_n: absolute onset threshold [N]; 0: ``onset_fraction``·F_max instead.
        onset_fraction, end_fraction, min_points: checked thresholds.

    Returns:
        ``(status, k_n_per_m, r2, i_start, i_end, depth0_m, extra1, extra2)``: status
        :data:`FIT_OK` or the FIT_* code of why the trace cannot be fitted (the extras carry
        the numbers its message quotes).
    """
    n = z.size
    # Smoothed copies only locate the phases; the fit uses the raw samples.
    width = min(max(n // 100, 3), _MAX_SMOOTH) | 1
    zs = _running_mean(z, width)
    fs = _running_mean(f, width)

    i_top = int(np.argmax(zs))
    lowest = zs[: i_top + 1].min()
    rise = zs[i_top] - lowest
    if not rise > 0:
        return FIT_NO_RISE, 0.0, 0.0, 0, 0, 0.0, 0.0, 0.0
    # A hold at the top of the stroke is not part of the approach.
    start_level = lowest + _START_TOLERANCE * rise
    i_a = i_top
    while zs[i_a] > start_level:
        i_a -= 1
    retreat = 0.0
    top = -math.inf
    f_max = -math.inf
    for i in range(i_a, i_top + 1):
        top = max(top, zs[i])
        retreat = max(retreat, top - zs[i])
        f_max = max(f_max, fs[i])
    if retreat > MAX_RETREAT_FRACTION * rise:
        return FIT_RETREAT, 0.0, 0.0, 0, 0, 0.0, retreat, rise
    if not f_max > 0:
        return FIT_NO_FORCE, 0.0, 0.0, 0, 0, 0.0, 0.0, 0.0

    # End of loading: the last sample below end_fraction·F_max, and where the level is
    # crossed towards the next sample (its weight in the fit).
    n_load = i_top - i_a + 1
    level = end_fraction * f_max
    i_end = n_load - 1
    while i_end >= 0 and not fs[i_a + i_end] < level:
        i_end -= 1
    if i_end < 0:
        return FIT_ABOVE_END, 0.0, 0.0, 0, 0, 0.0, 0.0, 0.0
    frac = 0.0
    if i_end + 1 < n_load and fs[i_a + i_end + 1] > fs[i_a + i_end]:
        frac = (level - fs[i_a + i_end]) / (fs[i_a + i_end + 1] - fs[i_a + i_end])
    stop = i_end + 2 if frac > 0 else i_end + 1
    w = np.ones(stop)
    w[i_end + 1:] = frac

    f_on = onset_fraction * f_max if onset_force_n <= 0 else min(onset_force_n, 0.5 * f_max)
    # A threshold inside the noise band would fire during the approach and force the onset
    # too early; white-noise σ from the median sample-to-sample difference (robust to the
    # signal).
    step = np.abs(f[1:] - f[:-1])
    step_median = _select(step, step.size // 2)
    noise_n = _MAD_TO_SIGMA * step_median / math.sqrt(2.0 * width)
    f_on = min(max(f_on, _ONSET_SIGMAS * noise_n), 0.5 * f_max)
    i_det = 0
    while i_det < n_load and not fs[i_a + i_det] >= f_on:
        i_det += 1
    if i_det == n_load:
        i_det = 0
    last_onset = min(i_det, i_end + 1 - min_points)
    if last_onset < 0:
        return FIT_TOO_SHORT, 0.0, 0.0, 0, 0, 0.0, float(i_end + 1), 0.0
    j, z0 = _hinge_onset(z[i_a: i_a + stop], f[i_a: i_a + stop], w, last_onset)

    # Least squares through the onset over j..stop, weighted, and its R².
    s_w = s_uu = s_uf = s_f = 0.0
    for i in range(j, stop):
        u = z[i_a + i] - z0
        wu = w[i] * u
        s_w += w[i]
        s_uu += wu * u
        s_uf += wu * f[i_a + i]
        s_f += w[i] * f[i_a + i]
    if not s_uu > 0:
        return FIT_FLAT, 0.0, 0.0, 0, 0, 0.0, 0.0, 0.0
    k = s_uf / s_uu
    mean = s_f / s_w
    ss_tot = ss_res = 0.0
    for i in range(j, stop):
        fi = f[i_a + i]
        dev = fi - mean
        res = fi - k * (z[i_a + i] - z0)
        ss_tot += w[i] * dev * dev
        ss_res += w[i] * res * res
    r2 = 1.0 - ss_res / ss_tot if ss_tot > 0 else 0.0
    return FIT_OK, k, r2, i_a + j, i_a + i_end, z0, 0.0, 0.0
