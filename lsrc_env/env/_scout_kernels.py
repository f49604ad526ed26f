"""Compiled scout kinematics (numba): the walk and the footstep localisation, one place.

:class:`~lsrc_env.env.dynamics.ScoutDynamics` (one episode, any number of scouts) and the
batched engine (:mod:`lsrc_env.batched`, N fields) both walk and localise through these
functions, so a field of the batch and a single episode take the same floats:

- :func:`walk`: straight toward a target until it is reached or the budget is spent, a
  footstep every step length on the way (the first at the start of a fresh walk);
- :func:`move`: one step's command (clipped to the unit disc, as
  :func:`~lsrc_env.env.actions.unit_disc`) times the gait speed for ``dt``, the target kept
  inside the field (as :func:`~lsrc_env.env.dynamics.clamp_xy`), then :func:`walk`;
- :func:`localise`: where the scouts believe their footsteps are, an Ornstein–Uhlenbeck error
  per axis in walking time, its normals read from :mod:`lsrc_env.random` at the footstep's
  counter (stream ``STREAM_LOCALISATION``), so they do not depend on the batch.

The norm is ``np.hypot`` (numba's is the C library's, as numpy's), not ``math.hypot``
(CPython's own, which rounds differently in the last bit).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from lsrc_env.random import STREAM_LOCALISATION, normal_pair

__all__ = ["EDGE_M", "BUDGET_TOLERANCE_M", "localise", "move", "walk"]

#: Agents stay this far inside the field edge [m].
EDGE_M = 1e-6
#: A scout whose odometer is within this of its budget has spent it [m].
BUDGET_TOLERANCE_M = 1e-9

_KW = dict(cache=True, error_model="numpy")


@numba.njit(**_KW)
def walk(px: float, py: float, tx: float, ty: float, budget_m: float, walked_m: float,
         to_next_m: float, step_length_m: float, xs: np.ndarray, ys: np.ndarray,
         ws: np.ndarray, start: int) -> tuple[float, float, float, float, int, bool]:
    """Walk from ``(px, py)`` straight toward ``(tx, ty)`` until it is reached or the budget
    is spent, noting a footstep whenever the distance to the next one is covered.

    Args:
        px, py: the scout's position [m]. tx, ty: the target [m] (inside the field).
        budget_m, walked_m: its walking budget and odometer [m].
        to_next_m: distance left to its next footstep [m]. step_length_m: its gait's.
        xs, ys, ws: footstep outputs (position [m] and odometer at the footstep [m]),
            written from ``start`` on (room for every footstep the walk can make).
        start: first free entry of the outputs.

    Returns:
        ``(qx, qy, walked_m, to_next_m, n, spent)``: the new position, odometer and distance
        to the next footstep, the footsteps noted, and whether this walk spent the budget
        (False when the scout did not move).
    """
    sx, sy = tx - px, ty - py
    length = np.hypot(sx, sy)
    dist = min(length, budget_m - walked_m)
    if dist <= 0:
        return px, py, walked_m, to_next_m, 0, False
    ux, uy = sx / length, sy / length
    along = 0.0
    n = 0
    while to_next_m <= dist - along:
        along += to_next_m
        j = start + n
        if j >= xs.size:
            raise ValueError("walk: the footstep buffer is too small for this walk")
        xs[j] = px + ux * along
        ys[j] = py + uy * along
        ws[j] = walked_m + along
        n += 1
        to_next_m = step_length_m
    to_next_m -= dist - along
    walked_m += dist
    return (px + ux * dist, py + uy * dist, walked_m, to_next_m, n,
            walked_m >= budget_m - BUDGET_TOLERANCE_M)


@numba.njit(inline="always", **_KW)
def unit_disc(x: float, y: float) -> tuple[float, float]:
    """:func:`lsrc_env.env.actions.unit_disc` (clipped to [-1, 1]², then to the disc)."""
    x, y = min(max(x, -1.0), 1.0), min(max(y, -1.0), 1.0)
    n = np.hypot(x, y)
    if n > 1.0:
        return x / n, y / n
    return x, y


@numba.njit(inline="always", **_KW)
def clamp(xmin: float, xmax: float, ymin: float, ymax: float, x: float, y: float
          ) -> tuple[float, float, bool]:
    """:func:`lsrc_env.env.dynamics.clamp_xy`: ``(x, y)`` kept :data:`EDGE_M` inside the
    extent, and whether it had to be moved."""
    qx = min(max(x, xmin + EDGE_M), xmax - EDGE_M)
    qy = min(max(y, ymin + EDGE_M), ymax - EDGE_M)
    return qx, qy, qx != x or qy != y


@numba.njit(**_KW)
def move(ax: float, ay: float, px: float, py: float, speed_mps: float, dt_s: float,
         xmin: float, xmax: float, ymin: float, ymax: float, budget_m: float,
         walked_m: float, to_next_m: float, step_length_m: float, xs: np.ndarray,
         ys: np.ndarray, ws: np.ndarray, start: int
         ) -> tuple[float, float, float, float, int, bool, bool]:
    """One step of a scout at the command ``(ax, ay)`` (inside the unit disc) times
    ``speed_mps`` for ``dt_s`` [s], the target kept inside the field (:func:`walk` for the
    arguments). Returns :func:`walk`'s tuple and whether the command left the field."""
    tx, ty, off_field = clamp(xmin, xmax, ymin, ymax, px + ax * speed_mps * dt_s,
                              py + ay * speed_mps * dt_s)
    qx, qy, walked_m, to_next_m, n, spent = walk(px, py, tx, ty, budget_m, walked_m,
                                                 to_next_m, step_length_m, xs, ys, ws, start)
    return qx, qy, walked_m, to_next_m, n, spent, off_field


@numba.njit(**_KW)
def localise(xs: np.ndarray, ys: np.ndarray, walked_m: np.ndarray, index: np.ndarray,
             owner: np.ndarray, lane: np.ndarray, k0: np.ndarray, k1: np.ndarray,
             sigma_m: np.ndarray, tau_s: np.ndarray, speed_mps: np.ndarray,
             error_m: np.ndarray, error_walked_m: np.ndarray, out: np.ndarray) -> None:
    """Believed positions of F footsteps, in order: the true ``(xs, ys)`` plus the error of
    the scout ``owner[f]`` (a row of the state arrays), which evolves footstep by footstep:
    ``e ← e·ρ + σ·√(1 − ρ²)·z``, ρ = exp(−Δt/τ) over the walking time Δt since its last
    footstep (ρ = 0 for τ = 0: independent), z normals 0 and 1 of the localisation stream at
    footstep ``index[f]`` of scout ``lane[f]`` under the key ``(k0[f], k1[f])``. σ = 0: exact,
    the error untouched.

    Args:
        xs, ys, walked_m, index, owner, lane, k0, k1: (F,) per footstep.
        sigma_m, tau_s, speed_mps: per state row (σ [m], τ [s], gait speed [m/s]).
        error_m: (rows, 2) each row's last error, updated. error_walked_m: (rows,) the
            odometer at that error, updated.
        out: (F, 2) the believed positions, written.
    """
    for f in range(xs.size):
        i = owner[f]
        sigma, tau = sigma_m[i], tau_s[i]
        if sigma == 0.0:
            out[f, 0], out[f, 1] = xs[f], ys[f]
            continue
        dt = (walked_m[f] - error_walked_m[i]) / speed_mps[i]
        rho = math.exp(-dt / tau) if tau > 0 else 0.0
        c = sigma * math.sqrt(1.0 - rho * rho)
        z0, z1 = normal_pair(k0[f], k1[f], index[f], STREAM_LOCALISATION, lane[f])
        e0 = error_m[i, 0] * rho + c * z0
        e1 = error_m[i, 1] * rho + c * z1
        error_m[i, 0], error_m[i, 1] = e0, e1
        error_walked_m[i] = walked_m[f]
        out[f, 0], out[f, 1] = xs[f] + e0, ys[f] + e1
