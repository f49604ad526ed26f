"""Compiled part of the one-measurement GP update (numba).

:func:`~lsrc_env.mapping.gp.add_point` runs once per footstep in the environment. The new
row v of ``L⁻¹ K(X, grid)`` is one BLAS GEMM and the triangular solves are BLAS ``dtpsv``
(a compiled substitution loop was measured slower than ``dtpsv`` from n ≈ 300 on); applying v
to the grid, ``w += c·v`` for the mean weights and ``var −= v²``, is four numpy passes over G
cells with a temporary, and one pass here. The floating-point operations are the numpy ones
(a product, then a sum), so the maps are unchanged to the bit.

``njit(cache=True)``: compiled on the first call in a process, cached to ``__pycache__``.
"""

from __future__ import annotations

import numba
import numpy as np

_njit = numba.njit(cache=True, error_model="numpy")


@_njit
def apply_row(w: np.ndarray, var: np.ndarray, v: np.ndarray, coef: np.ndarray) -> None:
    """``w[k] += coef[k]·v`` for every row k of the mean weights and ``var −= v²``, in place.

    Args:
        w: (r, G) mean weights, r = 1 or 2.
        var: (G,) latent variance.
        v: (G,) the new row of ``L⁻¹ K(X, grid)``.
        coef: (r,) what each row of ``w`` gains per unit of v
            (:meth:`~lsrc_env.mapping.gp.IncrementalGP._mean_coefficients`).
    """
    rows = w.shape[0]
    for j in range(v.shape[0]):
        vj = v[j]
        for k in range(rows):
            w[k, j] += coef[k] * vj
        var[j] -= vj * vj
