"""Exact kriging of N fields at once: the map update of a batched (VMAS-style) engine.

:class:`BatchedGP` holds N independent fields (leading axis N, e.g. N parallel environments),
each with M maps that share the footstep positions and the length scale (the strength map
and the fitness map of one footstep, as :class:`~lsrc_env.mapping.maps.StrengthMapper`), and
adds one footstep to any subset of the fields in one call. The model is
:class:`~lsrc_env.mapping.gp.IncrementalGP`'s (SPEC §4):

    k(a, b) = C · exp(−‖a − b‖² / (2 l²)) + nᵢ · [a = b],

per map its own C (``signal_var``), noise variance n (``noise_var``, or one per measurement)
and prior mean (a float, or ``"running"``: the mean of the field's data so far); the latent
posterior (white noise excluded) on the tensor grid ``x_m`` (nx,) × ``y_m`` (ny,) [m], maps
laid out (ny, nx) as :class:`~lsrc_env.mapping.maps.MapGrid`. The results equal
IncrementalGP's to round-off (tests: ≤ 1e-10 in mean and std at 1,600 footsteps, float64).

State of field i (capacity n_max measurements):

- positions (n_max, 2) [m] and the count nᵢ (kept on the host for both backends);
- per *factor* s an explicit inverse Cholesky factor ``L_s⁻¹`` of ``E + diag(rᵢ)``, with
  E = exp(−‖xᵢ − xⱼ‖²/(2l²)) the unit kernel and rᵢ = nᵢ / C the noise-to-signal ratio. The
  factor of map k is ``L_k = √C_k · L_s``, so maps whose ratios are equal (proportional
  kernels) are the *same* matrix: ``share_factor`` (auto-detected) gives them one factor
  (S ≤ M factors). The paper's strength (0.2/5 = 0.04) and fitness (0.0025/0.05 = 0.05)
  maps are not proportional and keep one factor each;
- per *row* r one vector ``ζ_r = L_s⁻¹ t_r`` with target t_r = y (values) and 1 for a
  running prior (IncrementalGP's L⁻¹y and L⁻¹1, times √C), or y − m for a fixed prior m
  (the combination ``L⁻¹y − m·L⁻¹1`` IncrementalGP accumulates);
- kernel factor tables Ex (n_max, nx), Ey (n_max, ny): on a tensor grid
  ``K(xⱼ, cell[iy, ix]) = C · Ey[j, iy] · Ex[j, ix]``;
- per row grid weights w_r (G,) and per map the latent variance (G,), G = nx·ny: the mean
  of map k is ``(m + w_y) − m·w_1`` (running prior m = data mean) or ``m + w`` (fixed m).

One footstep x with values yₖ (per field with n data, per factor s):

    e = exp(−‖X − x‖²/(2l²)) (n,)     u = L⁻¹ e     β = L⁻ᵀ u = (E + diag r)⁻¹ e
    l₂₂ = √(1 + r − uᵀu)             new row of L⁻¹ = [−βᵀ/l₂₂, 1/l₂₂] = γᵀ
    v = Σⱼ γⱼ Ey[j] ⊗ Ex[j]  (ny, nx)  the new row of L_s⁻¹ E(X, grid)
    per row r: a = (t − uᵀζ_r)/l₂₂,  ζ_r ← [ζ_r; a],  w_r += a·v
    per map k: var_k −= C_k · v²

(with C: c = √C·u is IncrementalGP's L⁻¹k, its γ is √C times this one and its a_y is this
a/√C, so a·v and C·v² are the same terms). ``u`` and ``β`` are one pass over the triangle
of L⁻¹ (row i: uᵢ = L[i, :i+1]·e, then β[:i+1] += uᵢ·L[i, :i+1] while the row is in L1), so
the factor is read from memory once, not twice. ``v`` is one GEMM ``(γ ⊙ Ey)ᵀ Ex``, (S·ny) ×
(n + 1) × nx per field with the S factors' γ stacked, run as numpy's stacked matmul on
groups of fields.

Backends. ``"numpy"``: the factor packed row by row (n_max(n_max + 1)/2 per factor, the
first n rows a contiguous prefix) and read by compiled loops (numba) over the fields, the
GEMM as ``np.matmul`` of a stack of fields. ``"torch"``: full square n_max × n_max factors
(``torch.matmul``-friendly, on any ``device``), u and β as two batched matrix-vector
products over the used (bucket × bucket) corner. Measured on this repository's 2-core AMD
EPYC (one thread, factors from memory, n = 400 and 800; ``benchmarks/batched_gp.py``,
2026-12-24): the packed fused pass reads 12 GB/s, near the memory bandwidth (``ndarray.sum``
15–16 GB/s), and takes 0.45–0.49 of the time of two BLAS matrix-vector products over the
full square; packed storage halves the memory. Full square is kept for torch only.

The bit rule (numpy backend). A field's results are bit-identical whether it is alone (N =
1) or in any batch, next to any other fields, masked or not. The compiled loops treat each
field on its own. BLAS results depend on the matrix shapes (blocking), so the GEMM's inner
dimension depends on the field's own n only: it is n + 1 rounded up to a multiple of
:data:`BLOCK` (padded rows of the weighted table are exact zeros, adding nothing) and fields
are grouped by that bucket, one ``np.matmul`` per bucket and group of fields (a loop over
buckets and groups, never over fields). numpy's stacked matmul calls BLAS once per matrix of
the stack, so a slice's result does not depend on the stack around it (tested). The torch
backend is not bitwise batch-independent; it equals the numpy backend to 1e-10 (float64).

Memory (:func:`batched_gp_bytes`, checked by the constructor against
:func:`lsrc_env.errors.check_memory`): per field and element (8 bytes float64, 4 float32)
``S·n_max(n_max + 1)/2`` (numpy) or ``S·n_max²`` (torch) for the factors, ``n_max_b·(nx +
ny)`` for the tables (n_max rounded up to the bucket), ``R·n_max`` for ζ, ``(R + M)·G`` for
the grid state, plus positions (float64) and small per-call buffers. N = 1024 fields ×
n_max = 400 × 2 maps on the shipped 40 × 60 grid, float64: 1.8 GiB (numpy), 3.1 GiB
(torch).

Cost of one footstep per field: the pass over the factor, 4·S·n²/2 bytes in float64 (memory
bound), and the GEMM, 2·S·ny·nx·(n + 1) flops (compute bound); everything else is O(n + G).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Literal

import numba
import numpy as np

from lsrc_env.errors import check_memory, shown
from lsrc_env.geometry import coordinate_axis
from lsrc_env.mapping.gp import MIN_DIAG_FRACTION, diagonal_term, kernel_exponent
from lsrc_env.mapping.maps import FITNESS_NOISE_VAR, FITNESS_PRIOR_MEAN, FITNESS_SIGNAL_VAR

__all__ = ["BLOCK", "NUMPY_WORK_BYTES", "TORCH_WORK_BYTES", "BatchedGP", "batched_gp_bytes"]

BLOCK = 16
"""The GEMM's inner dimension, n + 1, is rounded up to a multiple of this (the bucket): the
shapes BLAS sees then depend on a field's own count only (the bit rule), and fields in one
bucket share one stacked matmul. 16 keeps the padding at n = 100 to 11 % of the GEMM."""

NUMPY_WORK_BYTES = 4 * 1024**2
"""Work buffer of the numpy backend's GEMM [bytes]: the weighted tables, the gathered Ex
tables and the products of a group of fields. Groups are sized to fit; small enough that the
table a group writes is still in cache when the GEMM reads it."""

TORCH_WORK_BYTES = 64 * 1024**2
"""Bound on the temporaries of one group of fields in the torch backend [bytes]."""

_RATIO_RTOL = 1e-12  # noise/signal ratios this close count as equal (proportional kernels)
_KNOB = ("use fewer fields (n_fields), a smaller capacity, dtype float32, or a coarser map "
         "grid")
_KW = dict(cache=True, error_model="numpy")
# The reductions of the pass over L⁻¹ may be reassociated (vectorised) and fused: the order
# then depends on the row length only, i.e. on the field's own count (the bit rule holds).
_FAST = {"reassoc", "contract", "nsz"}


def _bucket(n_plus_1: np.ndarray | int) -> np.ndarray | int:
    """The GEMM width of fields holding ``n_plus_1`` − 1 measurements before the update."""
    return -(-n_plus_1 // BLOCK) * BLOCK


def _layout(n_maps: int, n_factors: int, running_maps: int) -> int:
    """Rows of ζ and w: two per running-prior map, one per fixed-prior map."""
    if not 0 <= running_maps <= n_maps or not 1 <= n_factors <= n_maps:
        raise ValueError(f"need 0 <= running_maps <= n_maps and 1 <= factors <= n_maps, got "
                         f"running_maps={running_maps}, factors={n_factors}, n_maps={n_maps}")
    return n_maps + running_maps


def _itemsize(dtype: Any) -> int:
    return np.dtype(_dtype_name(dtype)).itemsize


def _dtype_name(dtype: Any) -> str:
    """'float64' or 'float32' for a numpy/torch dtype or its name."""
    name = str(dtype).replace("torch.", "")
    if name in ("float64", "double", "<class 'numpy.float64'>"):
        return "float64"
    if name in ("float32", "float", "<class 'numpy.float32'>"):
        return "float32"
    raise ValueError(f"dtype must be float64 or float32, got {shown(dtype)}")


def _numpy_work_elements(capacity: int, nx: int, ny: int, n_factors: int) -> int:
    """Elements of the numpy backend's GEMM work buffer: NUMPY_WORK_BYTES, or one field at
    the widest bucket if that is more."""
    one = _group_elements(_bucket(capacity), nx, ny, n_factors)
    return max(one, NUMPY_WORK_BYTES // 8)


def _group_elements(width: int, nx: int, ny: int, n_factors: int) -> int:
    """Work elements of one field in a GEMM group of bucket ``width``: the weighted table
    (width × S·ny), the gathered Ex table (width × nx) and the product (S·ny × nx)."""
    return width * (n_factors * ny + nx) + n_factors * ny * nx


def _state_bytes(n_fields: int, capacity: int, nx: int, ny: int, n_maps: int, n_factors: int,
                 n_rows: int, itemsize: int, backend: str) -> float:
    """Bytes of every array a BatchedGP allocates (see :func:`batched_gp_bytes`)."""
    n, cap, g = float(n_fields), float(capacity), float(nx * ny)
    rows = float(_bucket(capacity))  # table rows: room for the widest bucket
    factor = cap * (cap + 1) / 2 if backend == "numpy" else cap * cap
    state = itemsize * n * (n_factors * factor + rows * (nx + ny) + n_rows * cap
                            + (n_rows + n_maps) * g)
    host = 8.0 * n * (2 * cap + n_maps + 1)  # positions and data sums (float64), counts
    if backend == "numpy":
        # Scratch of the pass (e, u, β, l₂₂), the per-field coefficients and l₂₂², and the
        # GEMM work buffer.
        scratch = 8.0 * ((1 + 2 * n_factors) * cap + n_factors
                         + n * (n_rows + n_factors))
        work = itemsize * float(_numpy_work_elements(capacity, nx, ny, n_factors))
        return state + host + scratch + work
    return state + host + 8.0 * n  # the counts' device copy


def batched_gp_bytes(n_fields: int, capacity: int, nx: int, ny: int, n_maps: int = 2,
                     dtype: Any = "float64", share_factor: bool = False, *,
                     running_maps: int | None = None, backend: str = "numpy") -> float:
    """Memory a :class:`BatchedGP` allocates [bytes]: its state and its preallocated buffers.

    Args:
        n_fields: N. capacity: n_max, measurements per field. nx, ny: grid axes' sizes.
        n_maps: M maps per field. dtype: float64 or float32 (positions are float64).
        share_factor: all maps share one factor (proportional kernels), else one per map.
        running_maps: maps with a running prior mean (two weight rows each, one otherwise);
            None: all of them (the upper bound).
        backend: ``"numpy"`` (packed factors) or ``"torch"`` (full square factors).

    Not included: the maps a read returns (N·M·G elements each) and, for torch, the
    temporaries of one update (at most about :data:`TORCH_WORK_BYTES` per group of fields);
    the constructor's memory check adds both.
    """
    if backend not in ("numpy", "torch"):
        raise ValueError(f"backend must be 'numpy' or 'torch', got {shown(backend)}")
    running = n_maps if running_maps is None else running_maps
    n_factors = 1 if share_factor else n_maps
    rows = _layout(n_maps, n_factors, running)
    return _state_bytes(n_fields, capacity, nx, ny, n_maps, n_factors, rows, _itemsize(dtype),
                        backend)


# ---------------------------------------------------------------------- compiled kernels
@numba.njit(fastmath=_FAST, **_KW)
def _cross_pass(packed: np.ndarray, e: np.ndarray, n: int, u: np.ndarray,
                beta: np.ndarray) -> float:
    """``u = L⁻¹ e`` and ``β = L⁻ᵀ u`` in one pass over the first n rows of a row-packed
    lower triangle (row i at i(i+1)/2); returns uᵀu. Each row is read from memory once: its
    dot product with e gives uᵢ, then β[:i+1] += uᵢ·row while the row is in L1."""
    for j in range(n):
        beta[j] = 0.0
    ss = 0.0
    row = 0
    for i in range(n):
        acc = 0.0
        for j in range(i + 1):
            acc += packed[row + j] * e[j]
        u[i] = acc
        ss += acc * acc
        for j in range(i + 1):
            beta[j] += acc * packed[row + j]
        row += i + 1
    return ss


@numba.njit(**_KW)
def _append(fields, xy, values, ratio, pos, counts, packed, zeta, ex, ey, ax, ay, scale,
            row_factor, row_one, row_value, row_offset, e, u, beta, l22, coef, l22sq):
    """Phase 1 of a footstep for the fields ``fields`` (their rows i of the per-call arrays):
    the pass over each factor, the new row of L⁻¹, the new entries of ζ and the kernel
    tables, the new position, all written in slot n (past the data: nothing changes until
    the counts do), and the weight coefficients ``coef[i]``. ``l22sq[i, s]`` is returned
    for the caller's check (> 0 unless the update is singular)."""
    n_factors = packed.shape[1]
    for i in range(fields.size):
        f = fields[i]
        n = counts[f]
        x = xy[i, 0]
        y = xy[i, 1]
        for j in range(n):
            dx = pos[f, j, 0] - x
            dy = pos[f, j, 1] - y
            e[j] = math.exp(scale * (dx * dx + dy * dy))
        base = n * (n + 1) // 2
        for s in range(n_factors):
            row = packed[f, s]
            ss = _cross_pass(row, e, n, u[s], beta[s])
            l22sq[i, s] = 1.0 + ratio[i, s] - ss
            l22[s] = math.sqrt(l22sq[i, s]) if l22sq[i, s] > 0.0 else math.nan
            for j in range(n):
                row[base + j] = -beta[s, j] / l22[s]
            row[base + n] = 1.0 / l22[s]
        for r in range(zeta.shape[1]):
            s = row_factor[r]
            dot = 0.0
            for j in range(n):
                dot += u[s, j] * zeta[f, r, j]
            target = 1.0 if row_one[r] else values[i, row_value[r]] - row_offset[r]
            a = (target - dot) / l22[s]
            zeta[f, r, n] = a
            coef[i, r] = a
        for ix in range(ax.size):
            d = ax[ix] - x
            ex[f, n, ix] = math.exp(scale * (d * d))
        for iy in range(ay.size):
            d = ay[iy] - y
            ey[f, n, iy] = math.exp(scale * (d * d))
        pos[f, n, 0] = x
        pos[f, n, 1] = y


@numba.njit(**_KW)
def _weighted_tables(fields, counts, packed, ex, ey, table, ex_block, gather):
    """Phase 2 inputs of the GEMM of a group of fields in one bucket (width = table rows):
    ``table[i, j, s·ny + iy] = γ_s[j] · Ey[j, iy]`` with γ_s the new row of factor s, zero
    past the new point; with ``gather`` also the Ex rows, zero-padded, into ``ex_block``."""
    n_factors = packed.shape[1]
    width = table.shape[1]
    ny = ey.shape[2]
    for i in range(fields.size):
        f = fields[i]
        n = counts[f]
        base = n * (n + 1) // 2
        for j in range(n + 1):
            for s in range(n_factors):
                g = packed[f, s, base + j]
                for iy in range(ny):
                    table[i, j, s * ny + iy] = g * ey[f, j, iy]
        table[i, n + 1:width, :] = 0.0
        if gather:
            ex_block[i, :n + 1, :] = ex[f, :n + 1, :]
            ex_block[i, n + 1:width, :] = 0.0


@numba.njit(**_KW)
def _grid_update(fields, slots, v, coef, w, var, signal_var, map_factor, row_factor):
    """Phase 2 result: ``w_r += a_r · v_s`` and ``var_k −= C_k · v_s²`` for the fields of a
    group, with v (group, S, G) the new rows of L_s⁻¹ E(X, grid)."""
    for i in range(fields.size):
        f = fields[i]
        slot = slots[i]
        for r in range(w.shape[1]):
            a = coef[slot, r]
            s = row_factor[r]
            for g in range(w.shape[2]):
                w[f, r, g] += a * v[i, s, g]
        for k in range(var.shape[1]):
            s = map_factor[k]
            c = signal_var[k]
            for g in range(var.shape[2]):
                vg = v[i, s, g]
                var[f, k, g] -= c * (vg * vg)


# ---------------------------------------------------------------------------- the model
def _floats(value, name: str, n_maps: int | None) -> list:
    """A per-map sequence as a list; a scalar (or a string) is one entry for every map."""
    if isinstance(value, str) or np.ndim(value) == 0:
        return [value] * (1 if n_maps is None else n_maps)
    items = list(value)
    if n_maps is not None and len(items) != n_maps:
        raise ValueError(f"{name} must have one entry per map ({n_maps}), got {len(items)}")
    return items


def _real(value, name: str, lower: float, allow_equal: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a real number, got {shown(value)}")
    value = float(value)
    if not math.isfinite(value) or value < lower or (value == lower and not allow_equal):
        raise ValueError(f"{name} must be finite and {'>=' if allow_equal else '>'} {lower:g}, "
                         f"got {shown(value)}")
    return value


def _count(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be a positive int, got {shown(value)}")
    return int(value)


class BatchedGP:
    """Exact incremental kriging of N fields × M maps on one tensor grid, batched.

    Args:
        x_m: (nx,) and y_m: (ny,) cell centres of the grid in metres (strictly increasing;
            e.g. ``MapGrid.x_m``, ``MapGrid.y_m``). Maps are (ny, nx).
        n_fields: N, the number of independent fields (environments).
        length_scale_m: RBF length scale l [m], shared by the maps (paper: 0.5).
        signal_var: (M,) C of each map in value units² (default: strength 5 (N/cm³)²,
            fitness 0.05, as :class:`~lsrc_env.mapping.maps.StrengthMapper`).
        noise_var: (M,) white-noise variance of a measurement of each map (>= 0; default
            0.2 (N/cm³)² and 0.0025), used where :meth:`add` gets no ``noise_var``.
        prior_mean: (M,) per map a float or ``"running"`` (the mean of the field's data so
            far; the mean map is NaN until the field's first measurement). Default:
            ``("running", 1.0)``.
        capacity: n_max, the most measurements a field holds (fixed: the memory is
            allocated up front).
        backend: ``"numpy"`` (compiled loops and BLAS; the bit rule of the module doc holds)
            or ``"torch"`` (``torch.matmul``; needs the ``rl`` extra).
        device: torch device for the torch backend (``"cpu"``, ``"cuda"``, ...); None: CPU.
            The numpy backend takes None or ``"cpu"``.
        dtype: float64 or float32 (a name, a numpy or a torch dtype): the factors, tables
            and maps. Positions and the data sums stay float64.
        share_factor: None: maps with equal noise-to-signal ratios (proportional kernels)
            share one factor (detected); False: one factor per map; True: all maps share
            one (an error unless all ratios are equal).

    Raises:
        ValueError: a bad argument (naming it). TooLargeError: the state would not fit in
            the memory limit (:func:`lsrc_env.errors.check_memory`).
    """

    def __init__(
        self,
        x_m: np.ndarray,
        y_m: np.ndarray,
        n_fields: int,
        length_scale_m: float = 0.5,
        signal_var: Sequence[float] = (5.0, FITNESS_SIGNAL_VAR),
        noise_var: Sequence[float] = (0.2, FITNESS_NOISE_VAR),
        prior_mean: Sequence[float | Literal["running"]] = ("running", FITNESS_PRIOR_MEAN),
        capacity: int = 256,
        backend: Literal["numpy", "torch"] = "numpy",
        device: Any = None,
        dtype: Any = "float64",
        share_factor: bool | None = None,
    ) -> None:
        self.x_m = coordinate_axis(x_m, "x_m", min_size=1, uniform=False)
        self.y_m = coordinate_axis(y_m, "y_m", min_size=1, uniform=False)
        self.n_fields = _count(n_fields, "n_fields")
        self.capacity = _count(capacity, "capacity")
        self.length_scale_m = _real(length_scale_m, "length_scale_m", 0.0, False)
        self._scale = kernel_exponent(self.length_scale_m)
        signal = _floats(signal_var, "signal_var", None)
        m = len(signal)
        if m < 1:
            raise ValueError("signal_var must have at least one entry (one per map)")
        self.n_maps = m
        self.signal_var = np.array([_real(c, f"signal_var[{k}]", 0.0, False)
                                    for k, c in enumerate(signal)])
        self.noise_var = np.array([_real(v, f"noise_var[{k}]", 0.0, True) for k, v in
                                   enumerate(_floats(noise_var, "noise_var", m))])
        priors = []
        for k, p in enumerate(_floats(prior_mean, "prior_mean", m)):
            if isinstance(p, str):
                if p != "running":
                    raise ValueError(f"prior_mean[{k}] must be a float or 'running', got "
                                     f"{shown(p)}")
                priors.append("running")
            else:
                priors.append(_real(p, f"prior_mean[{k}]", -math.inf, False))
        self.prior_mean = tuple(priors)
        if backend not in ("numpy", "torch"):
            raise ValueError(f"backend must be 'numpy' or 'torch', got {shown(backend)}")
        self.backend = backend
        self.dtype = np.dtype(_dtype_name(dtype))
        self._ratio = np.array([diagonal_term(float(v), float(c)) / c
                                for v, c in zip(self.noise_var, self.signal_var)])
        self._factors(share_factor)
        self._rows()
        if backend == "numpy":
            if device is not None and str(device) != "cpu":
                raise ValueError(f"the numpy backend runs on the CPU: device must be None or "
                                 f"'cpu', got {shown(device)}")
            self.device = None
        else:
            torch = _import_torch()
            self.device = torch.device("cpu" if device is None else device)
            self._tdtype = getattr(torch, self.dtype.name)
        nx, ny = self.x_m.size, self.y_m.size
        args = (self.n_fields, self.capacity, nx, ny, m, self.n_factors, self._n_rows,
                self.dtype.itemsize, backend)
        reads = self.dtype.itemsize * float(self.n_fields) * m * nx * ny
        work = 0.0 if backend == "numpy" else float(TORCH_WORK_BYTES)
        check_memory(_state_bytes(*args) + reads + work,
                     f"a BatchedGP of N = {self.n_fields} fields with capacity "
                     f"{self.capacity} ({m} maps on a {nx} x {ny} grid, {self.dtype.name})",
                     _KNOB)
        self._n = np.zeros(self.n_fields, dtype=np.int64)  # measurements per field (host)
        self._engine = (_NumpyEngine if backend == "numpy" else _TorchEngine)(self)
        self.reset()

    # ------------------------------------------------------------------ layout
    def _factors(self, share: bool | None) -> None:
        """Group the maps into factors: equal noise/signal ratios share one (unless False)."""
        ratio = self._ratio
        if share is not None and not isinstance(share, bool):
            raise TypeError(f"share_factor must be None, True or False, got {shown(share)}")
        same = [[k for k in range(self.n_maps)
                 if abs(ratio[k] - ratio[j]) <= _RATIO_RTOL * ratio[j]]
                for j in range(self.n_maps)]
        if share is True and len(same[0]) != self.n_maps:
            raise ValueError("share_factor=True needs proportional kernels (equal noise_var / "
                             f"signal_var for every map), got ratios {shown(ratio.tolist())}")
        factor_of = np.zeros(self.n_maps, dtype=np.int64)
        if share is False:
            factor_of[:] = np.arange(self.n_maps)
        else:
            leaders: list[int] = []
            for k in range(self.n_maps):
                lead = same[k][0]
                if lead == k:
                    leaders.append(k)
                factor_of[k] = leaders.index(lead)
        self.map_factor = factor_of
        self.n_factors = int(factor_of.max()) + 1
        self.share_factor = self.n_factors < self.n_maps
        self._factor_lead = np.array([int(np.flatnonzero(factor_of == s)[0])
                                      for s in range(self.n_factors)])

    def _rows(self) -> None:
        """ζ/w rows: (y, 1) per running map, (y − m) per fixed map."""
        row_map, row_one, row_offset = [], [], []
        self._map_rows: list[tuple[int, ...]] = []
        for k, p in enumerate(self.prior_mean):
            first = len(row_map)
            if p == "running":
                row_map += [k, k]
                row_one += [False, True]
                row_offset += [0.0, 0.0]
            else:
                row_map.append(k)
                row_one.append(False)
                row_offset.append(p)
            self._map_rows.append(tuple(range(first, len(row_map))))
        self._row_map = np.array(row_map, dtype=np.int64)
        self._row_one = np.array(row_one, dtype=np.bool_)
        self._row_offset = np.array(row_offset)
        self._row_factor = self.map_factor[self._row_map]
        self._n_rows = len(row_map)

    # ------------------------------------------------------------------ updates
    def add(self, mask, xy, values, noise_var=None) -> None:
        """Add one footstep to every field where ``mask`` is True, in one batched call.

        Args:
            mask: (N,) bool; fields where it is False are untouched (bit for bit).
            xy: (N, 2) footstep positions in metres (rows of masked-out fields are ignored
                and may hold anything, NaN included).
            values: (N, M) measured values, one per map (e.g. α in N/cm³ and R²).
            noise_var: (N, M) noise variance of each measurement in each map (>= 0), or
                None: each map's ``noise_var``.

            The arrays may be numpy arrays, or for the torch backend tensors on any device.

        Raises:
            ValueError: a wrong shape, a NaN/infinite or negative input of a masked field,
                a full field (naming it and the capacity), per-measurement noise that breaks
                the proportion of maps sharing a factor, or a numerically singular update.
                Nothing is added then.
        """
        fields = np.flatnonzero(self._mask(mask, (self.n_fields,)))
        if fields.size == 0:
            return
        self._check_room(fields, np.ones(fields.size, dtype=np.int64))
        self._engine.add(fields, *self._engine.inputs(fields, xy, values, noise_var))

    def add_many(self, mask, xy, values, noise_var=None) -> None:
        """Add k footsteps per field: :meth:`add` for steps 0, 1, ..., k − 1 (a loop over the
        k steps, never over fields). Every input is checked before the first step.

        Args:
            mask: (N,) bool (all k steps of a field, or none) or (N, k) bool per step.
            xy: (N, k, 2) positions [m]. values: (N, k, M). noise_var: (N, k, M) or None.

        Raises:
            ValueError: as :meth:`add`, naming a field without room for its steps. A
                numerically singular step stops the loop there (the earlier steps stay).
        """
        shape = tuple(getattr(xy, "shape", np.shape(xy)))
        if len(shape) != 3 or shape[0] != self.n_fields or shape[2] != 2:
            raise ValueError(f"xy must have shape (N, k, 2) = ({self.n_fields}, k, 2), got "
                             f"{shape}")
        k = shape[1]
        host = self._mask(mask, None)
        if host.shape == (self.n_fields,):
            host = np.repeat(host[:, None], k, axis=1)
        if host.shape != (self.n_fields, k):
            raise ValueError(f"mask must have shape (N,) = ({self.n_fields},) or (N, k) = "
                             f"({self.n_fields}, {k}), got {host.shape}")
        steps = host.sum(axis=1)
        self._check_room(np.flatnonzero(steps), steps[steps > 0])
        step = self._engine.inputs_many(host, xy, values, noise_var, k)
        for j in range(k):
            fields = np.flatnonzero(host[:, j])
            if fields.size:
                self._engine.add(fields, *step(j, fields))

    def reset(self, mask=None) -> None:
        """Forget the data of the fields where ``mask`` (N,) is True (None: every field):
        their maps return to the prior. Other fields are untouched."""
        fields = (np.arange(self.n_fields) if mask is None
                  else np.flatnonzero(self._mask(mask, (self.n_fields,))))
        if fields.size:
            self._n[fields] = 0
            self._engine.reset(fields)

    def select(self, indices) -> BatchedGP:
        """A new BatchedGP of ``len(indices)`` fields, copies of the fields ``indices``
        (repeats allowed; e.g. to clone environments), with the same settings and backend.

        Raises:
            ValueError: ``indices`` not a non-empty 1-D int array of fields.
            TooLargeError: the copy would not fit in the memory limit.
        """
        idx = np.asarray(indices)
        if idx.ndim != 1 or idx.size == 0 or idx.dtype.kind not in "iu":
            raise ValueError(f"indices must be a non-empty 1-D int array, got {shown(indices)}")
        if idx.min() < 0 or idx.max() >= self.n_fields:
            raise ValueError(f"indices must lie in [0, {self.n_fields}), got {shown(indices)}")
        new = BatchedGP(self.x_m, self.y_m, idx.size, self.length_scale_m,
                        self.signal_var.tolist(), self.noise_var.tolist(),
                        list(self.prior_mean), self.capacity, self.backend, self.device,
                        self.dtype.name, None if self.share_factor else False)
        idx = idx.astype(np.int64)
        new._n[:] = self._n[idx]
        self._engine.copy_to(new._engine, idx)
        return new

    # ------------------------------------------------------------------ checks
    def _mask(self, mask, shape: tuple[int, ...] | None) -> np.ndarray:
        """``mask`` as a host bool array (of ``shape``, unless None)."""
        if hasattr(mask, "detach"):
            mask = mask.detach().cpu().numpy()
        arr = np.asarray(mask)
        if arr.dtype != np.bool_:
            raise ValueError(f"mask must be a bool array, got dtype {arr.dtype}")
        if shape is not None and arr.shape != shape:
            raise ValueError(f"mask must have shape {shape}, got {arr.shape}")
        return arr

    def _check_room(self, fields: np.ndarray, steps: np.ndarray) -> None:
        """Refuse (before anything changes) steps that would overfill a field."""
        over = self._n[fields] + steps > self.capacity
        if over.any():
            i = int(np.flatnonzero(over)[0])
            f = int(fields[i])
            raise ValueError(f"field {f} is full: it holds {int(self._n[f])} measurements and "
                             f"{int(steps[i])} more would exceed its capacity of "
                             f"{self.capacity} (n_max; {int(over.sum())} field(s) affected); "
                             "construct the BatchedGP with a larger capacity or reset the "
                             "field")

    # ------------------------------------------------------------------ results
    @property
    def n(self) -> np.ndarray:
        """(N,) measurements per field (a copy, on the host)."""
        return self._n.copy()

    def mean(self, field: int | None = None):
        """Posterior mean, (N, M, ny, nx), or (M, ny, nx) for one ``field``, in each map's
        value units (N/cm³ for strength); NaN for a running prior without data. A numpy
        array, or a tensor on the device (torch backend)."""
        return self._engine.mean(self._field(field))

    def var(self, field: int | None = None):
        """Latent posterior variance (noise excluded, clipped at 0), shaped as :meth:`mean`,
        in value units²."""
        return self._engine.var(self._field(field))

    def std(self, field: int | None = None):
        """Latent posterior standard deviation √:meth:`var` in value units (√C far from
        the data)."""
        var = self.var(field)
        return var.sqrt() if hasattr(var, "sqrt") else np.sqrt(var)

    @staticmethod
    def to_numpy(array) -> np.ndarray:
        """A result (numpy array, or tensor on any device) as a numpy array."""
        if hasattr(array, "detach"):
            return array.detach().cpu().numpy()
        return np.asarray(array)

    @property
    def nbytes(self) -> int:
        """Bytes of the arrays the model holds: state, buffers and settings (cf.
        :func:`batched_gp_bytes`)."""
        return self._engine.nbytes() + sum(a.nbytes for a in vars(self).values()
                                           if isinstance(a, np.ndarray))

    def _field(self, field: int | None) -> slice:
        if field is None:
            return slice(None)
        if isinstance(field, bool) or not isinstance(field, (int, np.integer)) or not (
                0 <= field < self.n_fields):
            raise ValueError(f"field must be an int in [0, {self.n_fields}), got {shown(field)}")
        return slice(int(field), int(field) + 1)

    def _shape(self, arr, sl: slice):
        """(n, M, G) results as (N, M, ny, nx), or (M, ny, nx) for one field."""
        grid = (self.y_m.size, self.x_m.size)
        return arr.reshape((self.n_maps, *grid) if sl.start is not None
                           else (self.n_fields, self.n_maps, *grid))

    def __repr__(self) -> str:
        return (f"BatchedGP(N={self.n_fields}, maps={self.n_maps}, grid={self.y_m.size}x"
                f"{self.x_m.size}, capacity={self.capacity}, backend={self.backend!r}, "
                f"dtype={self.dtype.name}, factors={self.n_factors}, "
                f"signal_var={self.signal_var.tolist()}, noise_var={self.noise_var.tolist()}, "
                f"prior_mean={list(self.prior_mean)})")


def _import_torch():
    try:
        import torch
    except ImportError as err:  # torch is in the rl extra
        raise ImportError("backend='torch' needs PyTorch (pip install 'lsrc-env[rl]')") from err
    return torch


# ------------------------------------------------------------------ input checks (host)
def _first_bad(ok: np.ndarray, fields: np.ndarray) -> int:
    """The field of the first False entry of ``ok`` (entries in ``fields`` order)."""
    return int(fields[int(np.flatnonzero(~ok)[0])])


def _host(arr, shape: tuple[int, ...], name: str) -> np.ndarray:
    """An input as a float64 host array of ``shape``."""
    if hasattr(arr, "detach"):
        arr = arr.detach().cpu().numpy()
    out = np.asarray(arr, dtype=float)
    if out.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {out.shape}")
    return out


def _check_rows(xy: np.ndarray, values: np.ndarray, noise: np.ndarray | None,
                fields: np.ndarray) -> None:
    """The rows of masked fields: finite positions and values, finite noise >= 0."""
    for arr, name in ((xy, "xy"), (values, "values")):
        ok = np.isfinite(arr).all(axis=1)
        if not ok.all():
            raise ValueError(f"{name} of field {_first_bad(ok, fields)} contains NaN or "
                             "infinite entries")
    if noise is not None:
        ok = (np.isfinite(noise) & (noise >= 0.0)).all(axis=1)
        if not ok.all():
            raise ValueError(f"noise_var of field {_first_bad(ok, fields)} must be finite "
                             "and >= 0")


def _ratios(gp: BatchedGP, noise: np.ndarray | None, fields: np.ndarray) -> np.ndarray:
    """(rows, S) noise-to-signal ratio of each new measurement in each factor: from the
    per-measurement noise (rows, M), or the maps' own for None."""
    if noise is None:
        return np.repeat(gp._ratio[gp._factor_lead][None, :], fields.size, axis=0)
    ratio = diagonal_term(noise, gp.signal_var) / gp.signal_var
    lead = ratio[:, gp._factor_lead]
    shared = lead[:, gp.map_factor]
    ok = np.all(np.abs(ratio - shared) <= _RATIO_RTOL * shared, axis=1)
    if not ok.all():
        raise ValueError(f"maps sharing a factor (factor of each map: "
                         f"{gp.map_factor.tolist()}) need noise_var in proportion to "
                         f"signal_var, but field {_first_bad(ok, fields)}'s is not; construct "
                         "the BatchedGP with share_factor=False to give the maps independent "
                         "noise")
    return lead


def _singular(l22sq: np.ndarray, fields: np.ndarray) -> None:
    ok = np.all(l22sq > 0.0, axis=1)
    bad = int(np.flatnonzero(~ok)[0])
    raise ValueError(f"field {int(fields[bad])}: the update is numerically singular (1 + "
                     f"noise/signal - |L^-1 k|^2 = {float(l22sq[bad].min()):.3g} <= 0: the "
                     "point repeats data with noise_var ~ 0); nothing was added")


def _groups(widths: np.ndarray, per_field: int, budget: int):
    """Positions of the fields of each bucket in groups of at most ``budget // per_field(w)``
    (at least one): ``(width, positions)`` pairs, buckets in increasing width."""
    order = np.argsort(widths, kind="stable")
    for group in np.split(order, np.flatnonzero(np.diff(widths[order])) + 1):
        width = int(widths[group[0]])
        size = max(1, budget // per_field(width))
        for start in range(0, group.size, size):
            yield width, group[start: start + size]


class _NumpyEngine:
    """State and update of the numpy backend (packed factors, compiled loops, BLAS GEMM)."""

    def __init__(self, gp: BatchedGP) -> None:
        self.gp = gp
        n, cap, dt = gp.n_fields, gp.capacity, gp.dtype
        nx, ny, s, r, m = gp.x_m.size, gp.y_m.size, gp.n_factors, gp._n_rows, gp.n_maps
        self.pos = np.zeros((n, cap, 2))
        self.sum = np.zeros((n, m))  # sum of each map's values (running prior means)
        self.packed = np.zeros((n, s, cap * (cap + 1) // 2), dtype=dt)
        self.zeta = np.zeros((n, r, cap), dtype=dt)
        # Room for the widest bucket: the padded rows the GEMM reads (finite, weight 0).
        self.ex = np.zeros((n, _bucket(cap), nx), dtype=dt)
        self.ey = np.zeros((n, _bucket(cap), ny), dtype=dt)
        self.w = np.zeros((n, r, nx * ny), dtype=dt)
        self.latent = np.zeros((n, m, nx * ny), dtype=dt)
        # Scratch of the pass (float64 in both dtypes: sums of float32 entries stay exact
        # to float64), the weight coefficients and l₂₂² of the fields of one call.
        self.e = np.zeros(cap)
        self.u = np.zeros((s, cap))
        self.beta = np.zeros((s, cap))
        self.l22 = np.zeros(s)
        self.coef = np.zeros((n, r))
        self.l22sq = np.zeros((n, s))
        self.work = np.zeros(_numpy_work_elements(cap, nx, ny, s), dtype=dt)
        self.ax, self.ay = np.array(gp.x_m), np.array(gp.y_m)

    def nbytes(self) -> int:
        return sum(a.nbytes for a in vars(self).values() if isinstance(a, np.ndarray))

    # inputs ----------------------------------------------------------------
    def inputs(self, fields, xy, values, noise_var):
        gp = self.gp
        xy = _host(xy, (gp.n_fields, 2), "xy")[fields]
        values = _host(values, (gp.n_fields, gp.n_maps), "values")[fields]
        noise = None if noise_var is None else _host(
            noise_var, (gp.n_fields, gp.n_maps), "noise_var")[fields]
        _check_rows(xy, values, noise, fields)
        return xy, values, _ratios(gp, noise, fields)

    def inputs_many(self, mask, xy, values, noise_var, k):
        gp = self.gp
        xy = _host(xy, (gp.n_fields, k, 2), "xy")
        values = _host(values, (gp.n_fields, k, gp.n_maps), "values")
        noise = None if noise_var is None else _host(
            noise_var, (gp.n_fields, k, gp.n_maps), "noise_var")
        fi, si = np.nonzero(mask)
        _check_rows(xy[fi, si], values[fi, si], None if noise is None else noise[fi, si], fi)
        if noise is not None:
            _ratios(gp, noise[fi, si], fi)

        def step(j, fields):
            return (xy[fields, j], values[fields, j],
                    _ratios(gp, None if noise is None else noise[fields, j], fields))
        return step

    # update ----------------------------------------------------------------
    def add(self, fields, xy, values, ratio) -> None:
        """One footstep for ``fields`` (sorted; their rows of the checked inputs)."""
        gp = self.gp
        counts = gp._n
        _append(fields, xy, values, ratio, self.pos, counts, self.packed, self.zeta, self.ex,
                self.ey, self.ax, self.ay, gp._scale, gp._row_factor, gp._row_one,
                gp._row_map, gp._row_offset, self.e, self.u, self.beta, self.l22, self.coef,
                self.l22sq)
        l22sq = self.l22sq[: fields.size]
        if not np.all(l22sq > 0.0):
            _singular(l22sq, fields)  # nothing changed yet: only slots past the data
        s, ny, nx = gp.n_factors, gp.y_m.size, gp.x_m.size
        g = nx * ny
        for width, slots in _groups(_bucket(counts[fields] + 1),
                                    lambda w: _group_elements(w, nx, ny, s), self.work.size):
            idx = fields[slots]
            c = idx.size
            contiguous = int(idx[-1]) - int(idx[0]) + 1 == c
            table = self.work[: c * width * s * ny].reshape(c, width, s * ny)
            end = table.size
            if contiguous:  # the fields' own Ex tables, no copy
                ex_block = self.ex[idx[0]: idx[0] + c, :width]
            else:
                ex_block = self.work[end: end + c * width * nx].reshape(c, width, nx)
                end += ex_block.size
            v = self.work[end: end + c * s * g].reshape(c, s * ny, nx)
            _weighted_tables(idx, counts, self.packed, self.ex, self.ey, table, ex_block,
                             not contiguous)
            np.matmul(table.transpose(0, 2, 1), ex_block, out=v)
            _grid_update(idx, slots, v.reshape(c, s, g), self.coef, self.w, self.latent,
                         gp.signal_var, gp.map_factor, gp._row_factor)
        counts[fields] += 1
        self.sum[fields] += values

    def reset(self, fields) -> None:
        self.sum[fields] = 0.0
        self.w[fields] = 0.0
        self.latent[fields] = self.gp.signal_var.astype(self.gp.dtype)[None, :, None]

    def copy_to(self, other: _NumpyEngine, idx: np.ndarray) -> None:
        for name in ("pos", "sum", "packed", "zeta", "ex", "ey", "w", "latent"):
            np.take(getattr(self, name), idx, axis=0, out=getattr(other, name))

    # results ---------------------------------------------------------------
    def mean(self, sl: slice):
        gp = self.gp
        counts = gp._n[sl].astype(float)[:, None]
        with np.errstate(invalid="ignore", divide="ignore"):
            data_mean = self.sum[sl] / counts
        w = self.w[sl]
        out = np.empty((w.shape[0], gp.n_maps, w.shape[2]), dtype=gp.dtype)
        for k, rows in enumerate(gp._map_rows):
            if len(rows) == 2:
                m = data_mean[:, k: k + 1]
                out[:, k] = (m + w[:, rows[0]]) - m * w[:, rows[1]]
            else:
                out[:, k] = gp.prior_mean[k] + w[:, rows[0]]
        return gp._shape(out, sl)

    def var(self, sl: slice):
        return self.gp._shape(np.maximum(self.latent[sl], 0.0), sl)


class _TorchEngine:
    """State and update of the torch backend (full square factors, batched matmul)."""

    def __init__(self, gp: BatchedGP) -> None:
        torch = self.torch = _import_torch()
        self.gp = gp
        dev, dt = gp.device, gp._tdtype
        n, cap = gp.n_fields, gp.capacity
        nx, ny, s, r, m = gp.x_m.size, gp.y_m.size, gp.n_factors, gp._n_rows, gp.n_maps

        def zeros(*shape, dtype=dt):
            return torch.zeros(shape, dtype=dtype, device=dev)
        self.pos = zeros(n, cap, 2, dtype=torch.float64)
        self.sum = zeros(n, m, dtype=torch.float64)
        self.count = zeros(n, dtype=torch.int64)  # the counts on the device
        self.factor = zeros(n, s, cap, cap)
        self.zeta = zeros(n, r, cap)
        self.ex = zeros(n, _bucket(cap), nx)
        self.ey = zeros(n, _bucket(cap), ny)
        self.w = zeros(n, r, nx * ny)
        self.latent = zeros(n, m, nx * ny)

        def const(a, dtype=torch.float64):
            return torch.as_tensor(np.array(a), dtype=dtype, device=dev)
        self.ax, self.ay = const(gp.x_m), const(gp.y_m)
        self.signal = const(gp.signal_var, dt)
        self.map_factor = const(gp.map_factor, torch.int64)
        self.row_factor = const(gp._row_factor, torch.int64)
        self.row_map = const(gp._row_map, torch.int64)
        self.row_one = const(gp._row_one, torch.bool)
        self.row_offset = const(gp._row_offset)
        self.ratio = const(gp._ratio)

    def nbytes(self) -> int:
        return sum(t.element_size() * t.numel() for t in vars(self).values()
                   if isinstance(t, self.torch.Tensor))

    def _tensor(self, arr, shape: tuple[int, ...], name: str):
        t = self.torch.as_tensor(arr, dtype=self.torch.float64, device=self.gp.device)
        if tuple(t.shape) != shape:
            raise ValueError(f"{name} must have shape {shape}, got {tuple(t.shape)}")
        return t

    def _check(self, xy, values, noise, fields) -> None:
        """One device-side test of the rows of masked fields; the host checks name the
        problem if there is one."""
        torch = self.torch
        ok = torch.isfinite(xy).all() & torch.isfinite(values).all()
        if noise is not None:
            ok &= (torch.isfinite(noise) & (noise >= 0)).all()
        if not bool(ok):
            host = [None if a is None else a.cpu().numpy() for a in (xy, values, noise)]
            _check_rows(*host, fields)
            _ratios(self.gp, host[2], fields)

    def _ratio_rows(self, noise, fields):
        """(rows, S) float64 noise-to-signal ratios on the device (see :func:`_ratios`)."""
        gp = self.gp
        lead = self.torch.as_tensor(gp._factor_lead, device=gp.device)
        if noise is None:
            return self.ratio[lead].expand(fields.size, -1)
        if gp.share_factor:
            return self.torch.as_tensor(_ratios(gp, noise.cpu().numpy(), fields),
                                        device=gp.device)
        c = self.torch.as_tensor(gp.signal_var, device=gp.device)
        return (self.torch.maximum(noise, MIN_DIAG_FRACTION * c) / c)[:, lead]  # diagonal_term

    def inputs(self, fields, xy, values, noise_var):
        gp = self.gp
        idx = self.torch.as_tensor(fields, device=gp.device)
        xy = self._tensor(xy, (gp.n_fields, 2), "xy")[idx]
        values = self._tensor(values, (gp.n_fields, gp.n_maps), "values")[idx]
        noise = None if noise_var is None else self._tensor(
            noise_var, (gp.n_fields, gp.n_maps), "noise_var")[idx]
        self._check(xy, values, noise, fields)
        return xy, values, self._ratio_rows(noise, fields)

    def inputs_many(self, mask, xy, values, noise_var, k):
        gp = self.gp
        xy = self._tensor(xy, (gp.n_fields, k, 2), "xy")
        values = self._tensor(values, (gp.n_fields, k, gp.n_maps), "values")
        noise = None if noise_var is None else self._tensor(
            noise_var, (gp.n_fields, k, gp.n_maps), "noise_var")
        fi, si = np.nonzero(mask)
        ti, tj = (self.torch.as_tensor(a, device=gp.device) for a in (fi, si))
        self._check(xy[ti, tj], values[ti, tj], None if noise is None else noise[ti, tj], fi)

        def step(j, fields):
            idx = self.torch.as_tensor(fields, device=gp.device)
            nz = None if noise is None else noise[idx, j]
            return xy[idx, j], values[idx, j], self._ratio_rows(nz, fields)
        return step

    # update ----------------------------------------------------------------
    def _per_field(self, width: int) -> int:
        """Bytes of the temporaries of one field in a group of bucket ``width``."""
        gp = self.gp
        s, r, m = gp.n_factors, gp._n_rows, gp.n_maps
        g, cap = gp.x_m.size * gp.y_m.size, gp.capacity
        elements = (s * width * width + width * (2 * s * gp.y_m.size + gp.x_m.size)
                    + 4 * s * width + r * width + s * cap + 2 * (s + r + m) * g)
        return gp.dtype.itemsize * elements

    def add(self, fields, xy, values, ratio) -> None:
        torch, gp = self.torch, self.gp
        dev, dt, cap = gp.device, gp._tdtype, gp.capacity
        counts = gp._n
        s_ar = torch.arange(gp.n_factors, device=dev)
        r_ar = torch.arange(gp._n_rows, device=dev)
        pending = []
        # Phase 1: every group's new rows, with nothing written (so a singular update can
        # still be refused).
        for width, slots in _groups(_bucket(counts[fields] + 1), self._per_field,
                                    TORCH_WORK_BYTES):
            width = min(width, cap)  # (no bit rule here: the corner need not be padded)
            idx = fields[slots]
            c = idx.size
            sel = (slice(int(idx[0]), int(idx[0]) + c)
                   if int(idx[-1]) - int(idx[0]) + 1 == c
                   else torch.as_tensor(idx, device=dev))
            at = torch.as_tensor(slots, device=dev)
            n_b = torch.as_tensor(counts[idx], device=dev)
            cols = torch.arange(width, device=dev)
            valid = cols[None, :] < n_b[:, None]  # (c, width): the data, not the new point
            p = xy[at]  # (c, 2) float64
            d2 = ((self.pos[sel, :width] - p[:, None, :]) ** 2).sum(-1)
            e = torch.where(valid, torch.exp(gp._scale * d2), 0.0).to(dt)
            factor = self.factor[sel, :, :width, :width]
            # Row vector times matrix (uᵀ = eᵀ L⁻ᵀ, βᵀ = uᵀ L⁻¹), not matrix times column: on
            # the CPU (MKL) a batched (w × w) @ (w × 1) matmul is 4× slower (4 fields × 2
            # factors at w = 400: 1.96 against 0.47 ms; 800 footsteps of 4 fields: 6.7–9.4 s
            # against 3.5 s, 2026-12-24, 2-core EPYC, one thread).
            u = torch.matmul(e[:, None, None, :], factor.transpose(-1, -2)).squeeze(-2)
            u = torch.where(valid[:, None, :], u, 0.0)  # rows past the data may be stale
            beta = torch.matmul(u[..., None, :], factor).squeeze(-2)
            l22sq = (1.0 + ratio[at]).to(dt) - (u * u).sum(-1)  # (c, S)
            l22 = torch.sqrt(l22sq)
            new = torch.where((cols[None, :] == n_b[:, None])[:, None, :],
                              (1.0 / l22)[..., None], -beta / l22[..., None])  # (c, S, w)
            zeta = self.zeta[sel, :, :width]
            dot = (u[:, self.row_factor] * zeta).sum(-1)  # (c, R)
            target = torch.where(self.row_one[None, :], 1.0,
                                 values[at][:, self.row_map] - self.row_offset[None, :])
            a = (target.to(dt) - dot) / l22[:, self.row_factor]
            ex = torch.exp(gp._scale * (self.ax[None, :] - p[:, :1]) ** 2).to(dt)
            ey = torch.exp(gp._scale * (self.ay[None, :] - p[:, 1:]) ** 2).to(dt)
            pending.append((slots, sel, n_b, width, new, a, ex, ey, p, values[at], l22sq))
        l22sqs = [item[-1] for item in pending]
        if not bool(torch.stack([(q > 0).all() for q in l22sqs]).all()):
            order = np.concatenate([item[0] for item in pending])
            _singular(torch.cat(l22sqs).cpu().numpy(), fields[order])
        # Phase 2: write slot n, the GEMM and the grid state.
        for _, sel, n_b, width, new, a, ex, ey, p, vals, _ in pending:
            idx = (torch.arange(sel.start, sel.stop, device=dev) if isinstance(sel, slice)
                   else sel)
            c = idx.numel()
            rows = torch.zeros((c, gp.n_factors, cap), dtype=dt, device=dev)
            rows[..., :width] = new
            self.factor[idx[:, None], s_ar[None, :], n_b[:, None]] = rows
            self.zeta[idx[:, None], r_ar[None, :], n_b[:, None]] = a
            self.ex[idx, n_b] = ex
            self.ey[idx, n_b] = ey
            self.pos[idx, n_b] = p
            table = new[:, :, None, :] * self.ey[sel, :width].transpose(1, 2)[:, None]
            # One 3-D bmm over the S·ny rows: broadcasting Ex over the factors (a 4-D matmul)
            # expands and copies it first (20 % slower on the CPU).
            v = torch.bmm(table.reshape(c, -1, width), self.ex[sel, :width]).reshape(
                c, gp.n_factors, -1)
            dw = a[..., None] * v[:, self.row_factor]
            dvar = self.signal[None, :, None] * v[:, self.map_factor] ** 2
            if isinstance(sel, slice):
                self.w[sel] += dw
                self.latent[sel] -= dvar
            else:
                self.w.index_add_(0, idx, dw)
                self.latent.index_add_(0, idx, -dvar)
            self.sum.index_add_(0, idx, vals)
            self.count.index_add_(0, idx, torch.ones_like(idx))
        counts[fields] += 1

    def reset(self, fields) -> None:
        idx = self.torch.as_tensor(fields, device=self.gp.device)
        self.sum[idx] = 0.0
        self.count[idx] = 0
        self.w[idx] = 0.0
        self.latent[idx] = self.signal[None, :, None]

    def copy_to(self, other: _TorchEngine, idx: np.ndarray) -> None:
        at = self.torch.as_tensor(idx, device=self.gp.device)
        for name in ("pos", "sum", "count", "factor", "zeta", "ex", "ey", "w", "latent"):
            self.torch.index_select(getattr(self, name), 0, at, out=getattr(other, name))

    # results ---------------------------------------------------------------
    def mean(self, sl: slice):
        torch, gp = self.torch, self.gp
        counts = self.count[sl].to(torch.float64)[:, None]
        data_mean = torch.where(counts > 0, self.sum[sl] / counts.clamp(min=1), math.nan)
        w = self.w[sl]
        maps = []
        for k, rows in enumerate(gp._map_rows):
            if len(rows) == 2:
                m = data_mean[:, k: k + 1]
                maps.append((m + w[:, rows[0]]) - m * w[:, rows[1]])
            else:
                maps.append(gp.prior_mean[k] + w[:, rows[0]])
        return gp._shape(torch.stack(maps, dim=1).to(gp._tdtype), sl)

    def var(self, sl: slice):
        return self.gp._shape(self.latent[sl].clamp(min=0.0), sl)
