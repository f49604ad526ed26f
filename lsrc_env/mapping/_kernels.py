"""The GP posterior mean from the incremental weights, compiled (numba), in one place.

:class:`~lsrc_env.mapping.gp.IncrementalGP` keeps mean weights ``w`` (r, G): for a running
prior r = 2 and the mean at cell j is ``(m + w[0, j]) − m·w[1, j]``; for a fixed prior r = 1
and it is ``m + w[0, j]``, with m the prior mean in effect. :func:`gp_mean_at` is that
formula for one cell (inlined into the environment's layer refresh, ``env/_layers.py``), and
:func:`gp_mean` the whole grid (``IncrementalGP.mean``); the operations are the numpy
expression's, in its order, so both give the same floats.
"""

from __future__ import annotations

import numba
import numpy as np

_KW = dict(cache=True, error_model="numpy")


@numba.njit(inline="always", **_KW)
def gp_mean_at(w: np.ndarray, prior: float, j: int) -> float:
    """Posterior mean at cell ``j`` from the weights ``w`` (r, G) and the prior mean m."""
    if w.shape[0] == 2:
        return (prior + w[0, j]) - prior * w[1, j]
    return prior + w[0, j]


@numba.njit(**_KW)
def gp_mean(w: np.ndarray, prior: float) -> np.ndarray:
    """(G,) posterior mean on the grid (:func:`gp_mean_at` at every cell)."""
    out = np.empty(w.shape[1])
    for j in range(w.shape[1]):
        out[j] = gp_mean_at(w, prior, j)
    return out
