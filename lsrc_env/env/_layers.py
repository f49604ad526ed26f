"""Compiled refresh of the observation layers (numba): one pass over the map grid.

After each footstep the core turns the two GPs' weights into the float64 mean and std maps
(from which P(stuck) is read) and the float32 mean, std and fitness channels of the padded
observation layers. As numpy that is ~20 whole-grid operations, each a pass over memory and a
call's overhead; here it is one loop (:func:`refresh_layers`), numpy's ``log10`` of the
clamped mean (vectorised; a scalar ``log10`` in the loop cost five times as much), and one
loop writing channel 0 (:func:`write_log_channel`). The floating-point operations are those
of the numpy expressions, in the same order (``(m + w_y) − m·w_1``, ``√max(var, 0)``, clamp,
log10, affine map), so the layers equal :class:`~lsrc_env.mapping.gp.IncrementalGP`'s
``mean`` and ``std`` and :meth:`~lsrc_env.mapping.maps.StrengthMapper.fitness_map` to the bit.

``njit(cache=True)``: compiled on first call in a process and cached to ``__pycache__``.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from lsrc_env.mapping._kernels import gp_mean_at

_KW = dict(cache=True, error_model="numpy")
_njit = numba.njit(**_KW)

#: log10 α range [log10 N/cm³] mapped onto [-1, 1] in channel 0 of the observations.
LOG_ALPHA_RANGE = (-2.0, 2.0)


@numba.njit(inline="always", **_KW)
def _unit_range(log_alpha: float, log_lo: float, scale: float) -> float:
    """``(log10 α − log_lo) · scale − 1``: log10 α onto [−1, 1] (scale = 2/(log_hi − log_lo))."""
    log_alpha -= log_lo
    log_alpha *= scale
    log_alpha -= 1.0
    return log_alpha


def normalised_log_alpha(alpha_ncm3: float) -> float:
    """Channel 0's value of one strength [N/cm³]: α clamped to :data:`LOG_ALPHA_RANGE`, log10,
    onto [−1, 1]; the floats of the grid pass (:func:`refresh_layers` clamps, numpy's
    ``log10``, :func:`write_log_channel`)."""
    lo, hi = LOG_ALPHA_RANGE
    clamped = np.array([min(max(float(alpha_ncm3), 10.0**lo), 10.0**hi)])
    np.log10(clamped, out=clamped)
    return float(_unit_range(clamped[0], lo, 2.0 / (hi - lo)))


@numba.njit(inline="always", **_KW)
def _gp_mean(w: np.ndarray, prior: float, j: int) -> float:
    """GP mean at cell ``j`` (:func:`~lsrc_env.mapping._kernels.gp_mean_at`); 1 without a
    prior (a running prior before the first footstep)."""
    if math.isnan(prior):
        return 1.0
    return gp_mean_at(w, prior, j)


@_njit
def refresh_layers(w_alpha: np.ndarray, var_alpha: np.ndarray, prior_alpha: float,
                   w_fitness: np.ndarray, prior_fitness: float, inv_sqrt_signal_var: float,
                   log_lo: float, log_hi: float, mean_out: np.ndarray, std_out: np.ndarray,
                   var_out: np.ndarray, clamped_out: np.ndarray, padded: np.ndarray,
                   pad: int) -> bool:
    """Write the map layers of the current GP weights; returns whether every std is > 0.

    Channel 0 is finished by ``np.log10(clamped_out, out=clamped_out)`` and
    :func:`write_log_channel`.

    Args:
        w_alpha: (r, G) strength-GP mean weights, r = 2 for a running prior (``[w_y, w_1]``:
            mean = (m + w_y) − m·w_1) or 1 for a fixed prior (mean = m + w_y).
        var_alpha: (G,) strength-GP latent variance (may hold round-off below 0).
        prior_alpha: the prior mean m in effect [N/cm³]; NaN (a running prior before the first
            footstep) reads 1 N/cm³ everywhere.
        w_fitness: (r, G) fitness-GP weights, as ``w_alpha``: R² = clip(mean, 0, 1).
        prior_fitness: the fitness prior in effect (NaN reads 1: no footstep yet).
        inv_sqrt_signal_var: 1/√C of the strength GP (channel 1 is min(std/√C, 1)).
        log_lo, log_hi: log10 α range mapped onto [−1, 1] in channel 0.
        mean_out, std_out: (ny, nx) float64 mean [N/cm³] and latent std maps (G = ny·nx,
            row-major), written.
        var_out: (G,) float64 max(var, 0), written.
        clamped_out: (G,) float64 mean clamped to [10^log_lo, 10^log_hi], written.
        padded: (4, ny + 2·pad, nx + 2·pad) float32 layers; channels 1–2 of the interior are
            written (std/√C clipped to 1, fitness), the border and channels 0, 3 are left
            alone.
        pad: border width in cells.
    """
    ny, nx = mean_out.shape
    return refresh_block(w_alpha, var_alpha, prior_alpha, w_fitness, prior_fitness,
                         inv_sqrt_signal_var, log_lo, log_hi, mean_out, std_out, var_out,
                         clamped_out, padded, pad, 0, ny, 0, nx)


@_njit
def write_log_channel(log_alpha: np.ndarray, log_lo: float, log_hi: float, padded: np.ndarray,
                      pad: int) -> None:
    """Channel 0 of the interior: ``(log10 α − log_lo) · 2/(log_hi − log_lo) − 1`` (float32).

    Args:
        log_alpha: (G,) log10 of the clamped mean, row-major over (ny, nx).
        log_lo, log_hi: the log10 range mapped onto [−1, 1].
        padded: (4, ny + 2·pad, nx + 2·pad) layers, channel 0 of the interior written.
        pad: border width in cells.
    """
    write_log_block(log_alpha, log_lo, log_hi, padded, pad, 0, padded.shape[1] - 2 * pad, 0,
                    padded.shape[2] - 2 * pad)


@_njit
def refresh_block(w_alpha: np.ndarray, var_alpha: np.ndarray, prior_alpha: float,
                  w_fitness: np.ndarray, prior_fitness: float, inv_sqrt_signal_var: float,
                  log_lo: float, log_hi: float, mean_out: np.ndarray, std_out: np.ndarray,
                  var_out: np.ndarray, clamped_out: np.ndarray, padded: np.ndarray,
                  pad: int, iy0: int, iy1: int, ix0: int, ix1: int) -> bool:
    """:func:`refresh_layers` on the cells of rows ``iy0:iy1`` and columns ``ix0:ix1`` only
    (the same floating-point operations per cell); returns whether every std there is > 0.

    For a local mapper, whose footstep changes the weights of a few tiles: the other cells
    keep their values. ``clamped_out`` is written at the block's flat indices.
    """
    nx = mean_out.shape[1]
    a_lo, a_hi = 10.0**log_lo, 10.0**log_hi
    positive = True
    for iy in range(iy0, iy1):
        for ix in range(ix0, ix1):
            j = iy * nx + ix
            v = var_alpha[j]
            v = v if v > 0.0 else 0.0
            positive = positive and v > 0.0
            mean, std, clamped, s, f = cell_layers(w_alpha, prior_alpha, w_fitness,
                                                   prior_fitness, v, j, inv_sqrt_signal_var,
                                                   a_lo, a_hi)
            mean_out[iy, ix] = mean
            std_out[iy, ix] = std
            var_out[j] = v
            clamped_out[j] = clamped
            padded[1, pad + iy, pad + ix] = s
            padded[2, pad + iy, pad + ix] = f
    return positive


@numba.njit(inline="always", **_KW)
def cell_layers(w_alpha: np.ndarray, prior_alpha: float, w_fitness: np.ndarray,
                prior_fitness: float, var: float, j: int, inv_sqrt_signal_var: float,
                alpha_lo: float, alpha_hi: float) -> tuple[float, float, float, float, float]:
    """Map cell ``j``'s layers from the GPs' weights and its variance ``var`` = max(var, 0):
    ``(mean [N/cm³], latent std, mean clamped to [alpha_lo, alpha_hi], min(std/√C, 1),
    fitness clipped to [0, 1])`` — the floats every refresh and the batched engine's windows
    compute per cell."""
    mean = _gp_mean(w_alpha, prior_alpha, j)
    std = math.sqrt(var)
    t = mean if mean > alpha_lo else alpha_lo
    s = std * inv_sqrt_signal_var
    f = _gp_mean(w_fitness, prior_fitness, j)
    f = f if f > 0.0 else 0.0
    return (mean, std, t if t < alpha_hi else alpha_hi, s if s < 1.0 else 1.0,
            f if f < 1.0 else 1.0)


@_njit
def write_log_block(log_alpha: np.ndarray, log_lo: float, log_hi: float, padded: np.ndarray,
                    pad: int, iy0: int, iy1: int, ix0: int, ix1: int) -> None:
    """:func:`write_log_channel` on rows ``iy0:iy1`` and columns ``ix0:ix1`` of the
    interior (``log_alpha``: (G,), read at the block's flat indices)."""
    nx = padded.shape[2] - 2 * pad
    scale = 2.0 / (log_hi - log_lo)
    for iy in range(iy0, iy1):
        for ix in range(ix0, ix1):
            padded[0, pad + iy, pad + ix] = _unit_range(log_alpha[iy * nx + ix], log_lo, scale)
