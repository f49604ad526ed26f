"""Many footsteps' press and fit in one compiled call, with counter-based sensor noise.

:func:`press_and_fit` measures F footsteps (of one scout or of N fields at once): for each
one the nugget factor under the toe, the press's packing factor, the simulated press
(:func:`~lsrc_env.sensing._kernels.press_trace`), its sensor noise
(:func:`~lsrc_env.sensing._kernels.add_noise`) and the penetration fit
(:func:`~lsrc_env.sensing._kernels.fit_press`): the kernels of
:func:`~lsrc_env.sensing.footstep.measure_ground`, called from one loop instead of one
Python call each. The random numbers are not drawn from a ``numpy.random.Generator``
stream but read from :mod:`lsrc_env.random` at the footstep's counter (episode key, scout,
footstep index, stream), so a footstep's reading depends only on (key, scout, footstep
index, ground) and the batch it is measured in changes nothing.

Per footstep, in this order (each normal from its own stream, normal 0 unless noted):

1. the nugget: α ← α·exp(s_n·z − s_n²/2), s_n the field's ``nugget_sigma_log`` (none if 0);
2. the packing factor: α ← α·exp(s·ξ − s²/2), s = √ln(1 + c²) of the gait's
   ``press_strength_cv`` c (none if c = 0; the crust is not scaled);
3. the press, then the noise: normals 0 … 2T of the trace stream (force, depth, plane);
4. the fit: α̂ = k / 100 / A, floored at ``floor_ncm3`` (the scout's "no measurable
   resistance" reading), and R².

These are the formulas of the per-footstep path (``footstep._press``, the environment's
nugget), so for the same normals the readings are the same floats
(``tests/sensing/test_batched.py`` checks this against ``measure_ground`` fed the same
numbers).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from lsrc_env.random import (
    STREAM_NUGGET,
    STREAM_PACKING,
    STREAM_TRACE,
    fill_normals,
    normal_at,
)
from lsrc_env.sensing import _kernels
from lsrc_env.sensing.estimator import _END_FRACTION, _MIN_POINTS, _ONSET_FRACTION, _fit_error
from lsrc_env.sensing.footstep import Gait, Toe

__all__ = ["BAD_ALPHA", "BAD_CRUST", "CRUST_WITHOUT_THICKNESS", "press_and_fit",
           "press_parameters"]

# Ground statuses (below 0; 0 and above are the fit's FIT_* statuses).
BAD_ALPHA = -1
BAD_CRUST = -2
CRUST_WITHOUT_THICKNESS = -3

_KW = dict(cache=True, error_model="numpy")


def press_parameters(gait: Gait, toe: Toe) -> np.ndarray:
    """The gait's press and noise and the toe's law packed for :func:`press_and_fit`: (15,)
    float64 ``[area, k₁, f_b, k₂, s, max_depth_m, max_force_n, penetration_speed_mps,
    sample_rate_hz, approach_m, hold_s, log_sigma, force_noise_n, depth_noise_m,
    ground_plane_noise_m]`` (``log_sigma``: σ of ln m of the packing factor, 0 for none)."""
    log_sigma = gait._log_sigma if gait.press_strength_cv > 0 else 0.0
    return np.array([toe.area_cm2, *toe._law, gait.max_depth_m, gait.max_force_n,
                     gait.penetration_speed_mps, gait.sample_rate_hz, gait.approach_m,
                     gait.hold_s, log_sigma, gait.force_noise_n, gait.depth_noise_m,
                     gait.ground_plane_noise_m], dtype=float)


@numba.njit(**_KW)
def _press_and_fit(alpha: np.ndarray, crust_strength: np.ndarray, crust_thickness: np.ndarray,
                   k0: np.ndarray, k1: np.ndarray, index: np.ndarray, lane: np.ndarray,
                   nugget_sigma: np.ndarray, p: np.ndarray, floor_ncm3: float,
                   alpha_out: np.ndarray, r2_out: np.ndarray, status: np.ndarray,
                   extra: np.ndarray) -> None:
    area = p[0]
    log_sigma = p[11]
    for f in range(alpha.size):
        a = alpha[f]
        s_n = nugget_sigma[f]
        if s_n > 0:
            z = normal_at(k0[f], k1[f], index[f], STREAM_NUGGET, lane[f], 0)
            a *= math.exp(s_n * z - 0.5 * s_n * s_n)
        sigma_c, h_c = crust_strength[f], crust_thickness[f]
        alpha_out[f] = r2_out[f] = math.nan
        if not (math.isfinite(a) and a > 0):
            status[f] = BAD_ALPHA
            continue
        if not (math.isfinite(sigma_c) and sigma_c >= 0 and math.isfinite(h_c) and h_c >= 0):
            status[f] = BAD_CRUST
            continue
        if sigma_c > 0 and h_c == 0:
            status[f] = CRUST_WITHOUT_THICKNESS
            continue
        if log_sigma > 0:
            xi = normal_at(k0[f], k1[f], index[f], STREAM_PACKING, lane[f], 0)
            a *= math.exp(log_sigma * xi - 0.5 * log_sigma * log_sigma)
        depth_m, force_n = _kernels.press_trace(
            a, area, p[1], p[2], p[3], p[4], sigma_c, h_c, False, 0.0, 0.0, p[5], p[6], p[7],
            p[8], p[9], p[10])
        noise = np.empty(2 * depth_m.size + 1)
        fill_normals(noise, k0[f], k1[f], index[f], STREAM_TRACE, lane[f])
        _kernels.add_noise(depth_m, force_n, noise, p[12], p[13], p[14])
        code, k, r2, _, _, _, extra[f, 0], extra[f, 1] = _kernels.fit_press(
            depth_m, force_n, 0.0, _ONSET_FRACTION, _END_FRACTION, _MIN_POINTS)
        status[f] = code
        if code == _kernels.FIT_OK:
            reading = k / 100.0 / area
            alpha_out[f] = max(reading, floor_ncm3)
            r2_out[f] = r2


def press_and_fit(alpha_ncm3: np.ndarray, crust_strength_ncm2: np.ndarray,
                  crust_thickness_cm: np.ndarray, k0: np.ndarray, k1: np.ndarray,
                  index: np.ndarray, lane: np.ndarray, nugget_sigma_log: np.ndarray,
                  parameters: np.ndarray, floor_ncm3: float = 0.0
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Measure F footsteps on the TRUE ground under them (module docstring).

    Args:
        alpha_ncm3, crust_strength_ncm2, crust_thickness_cm: (F,) float64 ground under each
            toe (strength [N/cm³], crust strength [N/cm²] and thickness [cm]).
        k0, k1: (F,) uint64, the Philox key words of each footstep's episode
            (:func:`lsrc_env.random.split_key`).
        index: (F,) int64 footstep index (the scout's footsteps before this one).
        lane: (F,) int64 the scout of its team (0 for a single scout).
        nugget_sigma_log: (F,) float64 σ of the log-normal nugget under the toe (0: none).
        parameters: :func:`press_parameters` of the gait and toe (one for all F).
        floor_ncm3: smallest strength reported [N/cm³].

    Returns:
        ``(alpha_hat_ncm3 (F,), r2 (F,))``.

    Raises:
        ValueError: a non-positive or non-finite α (after the nugget), a negative crust, a
            crust without thickness, or a trace the fit cannot read (the first such
            footstep, as :func:`~lsrc_env.sensing.footstep.measure_ground` raises it).
    """
    n = alpha_ncm3.shape[0]
    alpha_out, r2_out = np.empty(n), np.empty(n)
    status = np.empty(n, dtype=np.int64)
    extra = np.zeros((n, 2))
    _press_and_fit(alpha_ncm3, crust_strength_ncm2, crust_thickness_cm, k0, k1, index, lane,
                   nugget_sigma_log, parameters, float(floor_ncm3), alpha_out, r2_out, status,
                   extra)
    if n and status.any():
        f = int(np.flatnonzero(status)[0])
        code = int(status[f])
        where = f"footstep {f} (index {int(index[f])})"
        if code == BAD_ALPHA:
            raise ValueError(f"alpha_ncm3 must be finite and > 0, got {alpha_ncm3[f]} at "
                             f"{where}")
        if code == BAD_CRUST:
            raise ValueError(f"crust_strength_ncm2 and crust_thickness_cm must be finite and "
                             f">= 0, got {crust_strength_ncm2[f]}, {crust_thickness_cm[f]} at "
                             f"{where}")
        if code == CRUST_WITHOUT_THICKNESS:
            raise ValueError(f"crust_thickness_cm must be > 0 when crust_strength_ncm2 > 0 "
                             f"({where})")
        raise ValueError(f"{_fit_error(code, extra[f, 0], extra[f, 1], _MIN_POINTS)} ({where})")
    return alpha_out, r2_out
