"""The batched engine's compiled passes (numba): each a loop over the fields it is given.

Every pass does, per field, the operations of the single env's code for that field, so a
field's floats do not depend on the others in its batch: no reduction runs across fields.
The numpy calls between the passes (``log10``, ``ndtr``) are elementwise.

- :func:`step_scouts`: the action clipped to the unit disc, then one step of the scout
  (:func:`lsrc_env.env._scout_kernels.move`): its footsteps are appended to the step's
  flat footstep arrays, in field order.
- :func:`refresh_var`: every cell's max(var, 0) of the fields whose maps changed (the info
  reward's sum) and the std > 0 flag.
- :func:`fill_border`: channel 0's border (the prior's value).
- :func:`observe_maps`: the header and the mean, std and fitness windows of each field's
  scout into its row of the observation batch, computed from the maps' weights for the
  cells read (the single env's refresh floats per cell), and the mean and std windows behind
  P(stuck); :meth:`~lsrc_env.batched.engine.BatchedScoutCoverage.field_maps` computes a
  whole field's maps.
"""

from __future__ import annotations

import numba
import numpy as np

from lsrc_env.env._layers import _unit_range, cell_layers
from lsrc_env.env._scout_kernels import move, unit_disc

__all__ = ["fill_border", "observe_maps", "refresh_var", "step_scouts"]

_KW = dict(cache=True, error_model="numpy")


@numba.njit(**_KW)
def step_scouts(fields: np.ndarray, actions: np.ndarray, pos: np.ndarray, vel: np.ndarray,
                walked: np.ndarray, budget: np.ndarray, to_next: np.ndarray,
                footsteps: np.ndarray, done: np.ndarray, off_field: np.ndarray,
                command: np.ndarray, step_length_m: float, speed_mps: float, dt_s: float,
                xmin: float, xmax: float, ymin: float, ymax: float, out_field: np.ndarray,
                out_x: np.ndarray, out_y: np.ndarray, out_walked: np.ndarray,
                out_index: np.ndarray) -> int:
    """Step the scouts of ``fields`` (ascending) by their ``actions`` (N, 2) rows; returns
    F, the footsteps written to ``out_*[:F]`` (field, position, odometer, footstep index).

    State arrays (N, ...) are updated in place: position, velocity, odometer, budget spent
    (``done``), distance to the next footstep, footstep count, whether the command left the
    field and the command in the unit disc (the effort term's).
    """
    f = 0
    for i in fields:
        ax, ay = unit_disc(actions[i, 0], actions[i, 1])
        command[i, 0], command[i, 1] = ax, ay
        px, py = pos[i, 0], pos[i, 1]
        qx, qy, walked[i], to_next[i], n, spent, off = move(
            ax, ay, px, py, speed_mps, dt_s, xmin, xmax, ymin, ymax, budget[i], walked[i],
            to_next[i], step_length_m, out_x, out_y, out_walked, f)
        for k in range(n):
            out_field[f + k] = i
            out_index[f + k] = footsteps[i] + k
        footsteps[i] += n
        f += n
        pos[i, 0], pos[i, 1] = qx, qy
        vel[i, 0], vel[i, 1] = (qx - px) / dt_s, (qy - py) / dt_s
        off_field[i] = off
        if spent:
            done[i] = True
    return f


@numba.njit(**_KW)
def fill_border(fields: np.ndarray, log_prior: np.ndarray, log_lo: float, log_hi: float,
                layers: np.ndarray) -> None:
    """Channel 0 of ``layers[i]`` filled with the normalised log10 prior of field i
    (``log_prior[k]``: log10 of its clamped prior, for ``fields[k]``), as
    :func:`~lsrc_env.env._layers.normalised_log_alpha` computes it."""
    scale = 2.0 / (log_hi - log_lo)
    for k in range(fields.size):
        layers[fields[k], 0, :, :] = np.float32(_unit_range(log_prior[k], log_lo, scale))


@numba.njit(**_KW)
def refresh_var(fields: np.ndarray, var_alpha: np.ndarray, var_out: np.ndarray,
                std_positive: np.ndarray) -> None:
    """What a step needs of every cell of the fields whose maps changed: ``var_out[i]`` =
    max(var, 0) of the strength GP (the info reward's sum) and whether every std is > 0
    (``refresh_layers``' floats and flag); the mean, std and fitness are read for the
    windows only (:func:`observe_maps`)."""
    for k in range(fields.size):
        i = fields[k]
        positive = True
        for j in range(var_alpha.shape[1]):
            v = var_alpha[i, j]
            v = v if v > 0.0 else 0.0
            positive = positive and v > 0.0
            var_out[i, j] = v
        std_positive[i] = positive


@numba.njit(**_KW)
def observe_maps(fields: np.ndarray, pos: np.ndarray, vel: np.ndarray, walked: np.ndarray,
                 budget: np.ndarray, norm: np.ndarray, speed_mps: float, shared: bool,
                 x0: float, y0: float, dx: float, dy: float, nx: int, ny: int,
                 w_alpha: np.ndarray, prior_alpha: np.ndarray, var: np.ndarray,
                 w_fitness: np.ndarray, prior_fitness: np.ndarray, inv_sqrt_signal_var: float,
                 log_lo: float, log_hi: float, layers: np.ndarray, k: int, channels: int,
                 head: int, obs: np.ndarray, mean_w: np.ndarray, std_w: np.ndarray,
                 clamped_w: np.ndarray, cells: np.ndarray) -> None:
    """The observation of each field's scout (the single env's ``Observer.observe``), its
    windows' layers computed from the maps' weights for the k·k cells each window reads
    (:func:`~lsrc_env.env._layers.cell_layers`, the single env's refresh per cell), so the
    windows are the single env's to the bit.

    Border cells (outside the map) read channel 0 from ``layers`` (the prior's value), 1 for
    std and fitness, mean −inf and std 1 (P(stuck) 1). Channel 0 of map cells is finished by
    the caller (numpy's ``log10`` of ``clamped_w``, the clamped mean; 1 on the border).

    Args:
        w_alpha, w_fitness: (N, r, G) the GPs' mean weights; prior_alpha, prior_fitness: (N,)
            the priors in effect (NaN reads 1). var: (N, G) max(var, 0) (:func:`refresh_var`).
        layers: (N, 4, *P) float32, read for channel 0's border (and channel 3 when
            ``channels`` is 4: no virtual rover).
        mean_w, std_w, clamped_w: (n, k, k) float64, row ``r`` for ``fields[r]``, written.
    """
    cx, sx, cy, sy = norm[0], norm[1], norm[2], norm[3]
    pad = k // 2
    a_lo, a_hi = 10.0**log_lo, 10.0**log_hi
    for r in range(fields.size):
        i = fields[r]
        px, py = pos[i, 0], pos[i, 1]
        values = ((px - cx) / sx, (py - cy) / sy, vel[i, 0] / speed_mps,
                  vel[i, 1] / speed_mps, 1.0 - walked[i] / budget[i])
        row = obs[i]
        start = 0
        if shared:
            row[0], row[1] = 1.0, 0.0
            start = 2
            row[7], row[8], row[9] = 0.0, 0.0, 0.0
        for j in range(5):
            row[start + j] = np.float32(min(max(values[j], -1.0), 1.0))
        ix = min(max(round((px - x0) / dx), 0), nx - 1)
        iy = min(max(round((py - y0) / dy), 0), ny - 1)
        cells[r, 0], cells[r, 1] = iy, ix
        kk = k * k
        wa, wf, pa, pf = w_alpha[i], w_fitness[i], prior_alpha[i], prior_fitness[i]
        for a in range(k):
            my = iy + a - pad
            for b in range(k):
                mx = ix + b - pad
                q = a * k + b
                if 0 <= my < ny and 0 <= mx < nx:
                    j = my * nx + mx
                    mean, std, clamped, s, f = cell_layers(wa, pa, wf, pf, var[i, j], j,
                                                           inv_sqrt_signal_var, a_lo, a_hi)
                    mean_w[r, a, b] = mean
                    std_w[r, a, b] = std
                    clamped_w[r, a, b] = clamped
                    row[head + kk + q] = s
                    row[head + 2 * kk + q] = f
                    if channels == 4:
                        row[head + 3 * kk + q] = layers[i, 3, iy + a, ix + b]
                else:
                    mean_w[r, a, b] = -np.inf
                    std_w[r, a, b] = 1.0
                    clamped_w[r, a, b] = 1.0
                    row[head + q] = layers[i, 0, iy + a, ix + b]
                    row[head + kk + q] = 1.0
                    row[head + 2 * kk + q] = 1.0
                    if channels == 4:
                        row[head + 3 * kk + q] = 1.0
