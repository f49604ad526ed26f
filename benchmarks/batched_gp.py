"""The map update of N fields per footstep: N separate IncrementalGP pairs vs BatchedGP.

One timed call walks N fields through a whole footstep sequence from empty: n footsteps,
each added to every field's two maps (the paper's strength map, C = 5 (N/cm³)², n = 0.2,
l = 0.5 m, running prior; the fitness map as :class:`~lsrc_env.mapping.maps.StrengthMapper`
configures it, C = 0.05, n = 0.0025, the α length scale, prior 1.0) on the shipped 10 m ×
15 m field at 0.25 m (40 × 60 cells). Each field walks boustrophedon lanes 1 m apart
(``lsrc_env.planning.coverage``), a footstep every 0.1 m, with its own 2 cm jitter and its
own noisy field values. Contenders, interleaved in every round:

- ``pairs``: the current per-field path, N (strength, fitness) IncrementalGP pairs fed with
  ``add_point`` (what ``StrengthMapper.add`` runs per footstep), a loop over the fields;
- ``numpy``: one ``BatchedGP.add`` per footstep for all N fields (compiled loops, BLAS);
- ``torch64``, ``torch32``: the same with ``backend="torch"`` on ``--device`` (default CPU)
  in float64 and float32.

Floors, one field, timed alone at the same shapes along the same sequence (N fields cost N
times as much: the batch runs one product per field):

- ``row floor``: the dense update's product, per footstep and map a (1 × n+1) @ (n+1 × G)
  row product over a stored n × G kernel table (memory bound: it reads n·G doubles);
- ``GEMM floor``: the product both IncrementalGP and BatchedGP actually run on a tensor
  grid, per footstep one ((2·ny) × w) @ (w × nx) GEMM (w = n + 1 rounded up to
  ``batched.BLOCK``, as the numpy backend).

Medians over rounds, ratios against the baseline timed in the same run (speed-up = pairs /
contender; floor ratio = contender / (N × floor)). The maps after each sequence are compared
with the pairs' (max |Δ| over mean and std, both maps, every field). Memory per field from
:func:`~lsrc_env.mapping.batched.batched_gp_bytes` at n_max = 1,600. The last line is
``RESULT speedup_numpy_n16=… speedup_torch_n16=… floor_ratio_numpy=… gemm_ratio_numpy=…
max_abs_diff=… max_abs_diff_fp32=… bytes_per_field=…`` (N = 16 at its longest sequence;
max_abs_diff: float64 contenders against IncrementalGP over the whole run).

Run: ``OMP_NUM_THREADS=1 .venv/bin/python benchmarks/batched_gp.py [--quick] [--device cuda]``
(about 3 minutes on one thread; ``--quick``: seconds, to see that it runs).
"""

from __future__ import annotations

import argparse
from functools import partial

import numpy as np

from _harness import Stopwatch, median, parse_args, pin_threads, result, versions
from lsrc_env.mapping import batched
from lsrc_env.mapping.batched import BatchedGP, batched_gp_bytes
from lsrc_env.mapping.gp import IncrementalGP, add_point, storage_bytes
from lsrc_env.mapping.maps import (
    FITNESS_NOISE_VAR,
    FITNESS_PRIOR_MEAN,
    FITNESS_SIGNAL_VAR,
    MapGrid,
)
from lsrc_env.planning.coverage import boustrophedon_waypoints, inset_region

GRID = MapGrid.from_extent(0.0, 10.0, 0.0, 15.0, 0.25)  # the shipped field: 40 × 60 cells
LENGTH_M = 0.5
SIGNAL = (5.0, FITNESS_SIGNAL_VAR)
NOISE = (0.2, FITNESS_NOISE_VAR)
PRIOR = ("running", FITNESS_PRIOR_MEAN)
STEP_M, LANE_M, JITTER_M = 0.1, 1.0, 0.02
MEMORY_N_MAX = 1600
#: N -> sequence lengths n; sized for about 3 minutes on one thread of the 2-core EPYC.
PLAN = "1:100,400,800;16:100,400,600;64:100,200"
HEADLINE_N = 16
PASS_BYTES = 128 * 1024**2  # factors per pass measurement: far beyond the caches


def lane_walk(n: int, seed: int) -> np.ndarray:
    """(n, 2) footsteps [m]: the boustrophedon over the inset field, one every STEP_M along
    the lanes and turns, with a JITTER_M Gaussian jitter of its own (no two fields alike)."""
    way = boustrophedon_waypoints(inset_region((0.0, 10.0, 0.0, 15.0)), LANE_M)
    seg = np.diff(way, axis=0)
    along = np.concatenate([[0.0], np.cumsum(np.hypot(*seg.T))])
    s = np.arange(n) * STEP_M
    if s[-1] > along[-1]:
        raise ValueError(f"{n} footsteps at {STEP_M} m do not fit on the lanes "
                         f"({along[-1]:.0f} m)")
    xy = np.column_stack([np.interp(s, along, way[:, 0]), np.interp(s, along, way[:, 1])])
    return xy + np.random.default_rng(seed).normal(0.0, JITTER_M, xy.shape)


def footsteps(n_fields: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(N, n, 2) positions [m] and (N, n, 2) values (α [N/cm³], R²) of N fields."""
    xy = np.stack([lane_walk(n, seed) for seed in range(n_fields)])
    rng = np.random.default_rng(10_000 + n_fields)
    phase = rng.uniform(0.0, 2 * np.pi, (n_fields, 1))
    alpha = (1.5 + 0.6 * np.sin(0.7 * xy[..., 0] + phase) * np.cos(0.4 * xy[..., 1])
             + rng.normal(0.0, 0.3, xy.shape[:2]))
    r2 = np.clip(0.85 - 0.2 * np.cos(0.5 * xy[..., 0] + phase)
                 + rng.normal(0.0, 0.05, xy.shape[:2]), 0.0, 1.0)
    return xy, np.stack([alpha, r2], axis=-1)


# ------------------------------------------------------------------------- contenders
class Pairs:
    """N (strength, fitness) IncrementalGP pairs, fed one footstep at a time."""

    def __init__(self, n_fields: int, capacity: int) -> None:
        self.pairs = [tuple(IncrementalGP(GRID.xy, LENGTH_M, c, v, p, capacity=capacity)
                            for c, v, p in zip(SIGNAL, NOISE, PRIOR))
                      for _ in range(n_fields)]

    def run(self, xy: np.ndarray, values: np.ndarray) -> None:
        for pair in self.pairs:
            for gp in pair:
                gp.reset()
        for j in range(xy.shape[1]):
            for i, pair in enumerate(self.pairs):
                add_point(pair, float(xy[i, j, 0]), float(xy[i, j, 1]),
                          (float(values[i, j, 0]), float(values[i, j, 1])))

    def maps(self) -> tuple[np.ndarray, np.ndarray]:
        """(N, 2, ny, nx) mean and std."""
        shape = (len(self.pairs), 2, *GRID.shape)
        return (np.array([[gp.mean for gp in pair] for pair in self.pairs]).reshape(shape),
                np.array([[gp.std for gp in pair] for pair in self.pairs]).reshape(shape))


class Batched:
    """One BatchedGP of N fields, one ``add`` per footstep."""

    def __init__(self, n_fields: int, capacity: int, backend: str, dtype: str,
                 device: str | None) -> None:
        self.gp = BatchedGP(GRID.x_m, GRID.y_m, n_fields, LENGTH_M, SIGNAL, NOISE, PRIOR,
                            capacity, backend, device if backend == "torch" else None, dtype)
        self.mask = np.ones(n_fields, dtype=bool)
        self.sync = _synchronizer(self.gp)

    def run(self, xy: np.ndarray, values: np.ndarray) -> None:
        self.gp.reset()
        for j in range(xy.shape[1]):
            self.gp.add(self.mask, xy[:, j], values[:, j])
        self.sync()

    def maps(self) -> tuple[np.ndarray, np.ndarray]:
        return (BatchedGP.to_numpy(self.gp.mean()).astype(float),
                BatchedGP.to_numpy(self.gp.std()).astype(float))


def _synchronizer(gp: BatchedGP):
    """What waits for the device's queued work (a no-op on the CPU)."""
    if gp.device is not None and gp.device.type == "cuda":
        import torch
        return torch.cuda.synchronize
    return lambda: None


# ----------------------------------------------------------------------------- floors
class Floors:
    """The two products of one field's update along a sequence of n footsteps, alone."""

    def __init__(self, n: int) -> None:
        rng = np.random.default_rng(n)
        g, nx, ny = GRID.size, GRID.shape[1], GRID.shape[0]
        self.n = n
        self.table = rng.random((n, g))  # dense K(X, grid) rows
        self.coef = rng.random((2, n))
        self.row_out = np.empty(g)
        width = int(batched._bucket(n))
        self.weighted = rng.random((width, 2 * ny))  # (γ ⊙ Ey) of both maps' factors
        self.ex = rng.random((width, nx))
        self.gemm_out = np.empty((2 * ny, nx))

    def row(self) -> None:
        for j in range(self.n):
            for k in range(2):
                np.dot(self.coef[k, : j + 1], self.table[: j + 1], out=self.row_out)

    def gemm(self) -> None:
        for j in range(self.n):
            w = int(batched._bucket(j + 1))
            np.matmul(self.weighted[:w].T, self.ex[:w], out=self.gemm_out)


def pass_rates(n: int, rounds: int) -> dict[str, float]:
    """GB/s of the numpy backend's fused pass (``u = L⁻¹e``, ``β = L⁻ᵀu`` over a row-packed
    n × n triangle, read once) against two BLAS matrix-vector products over the full square,
    and ``ndarray.sum`` over the square (the memory bandwidth); bytes = the factor's. Each
    call visits PASS_BYTES of distinct factors, as a batch of fields does: from memory, not
    from cache."""
    rng = np.random.default_rng(n)
    copies = max(1, PASS_BYTES // (8 * n * n))
    square = np.tril(rng.random((copies, n, n))) / n
    rows, cols = np.tril_indices(n)
    packed = np.ascontiguousarray(square[:, rows, cols])  # row by row (the index is strided)
    e, u, beta = rng.random(n), np.empty(n), np.empty(n)

    def fused() -> None:
        for p in packed:
            batched._cross_pass(p, e, n, u, beta)

    def blas() -> None:
        for q in square:
            np.dot(q.T, np.dot(q, e), out=beta)

    def total() -> None:
        for q in square:
            q.sum()

    fused()  # compiled already: this warms the page tables
    t = timed_rounds({"packed": fused, "blas": blas, "sum": total}, rounds)
    nbytes = {"packed": packed.nbytes, "blas": 2 * square.nbytes, "sum": square.nbytes}
    return {k: nbytes[k] / median(v) / 1e9 for k, v in t.items()}


def timed_rounds(fns: dict, rounds: int) -> dict[str, list[float]]:
    """Seconds of each call, one per round, the functions in turn within a round."""
    times: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(rounds):
        for name, fn in fns.items():
            with Stopwatch() as sw:
                fn()
            times[name].append(sw.wall_s)
    return times


def plan_of(text: str) -> list[tuple[int, tuple[int, ...]]]:
    """``"N:n,n;N:n"`` -> [(N, (n, ...)), ...]."""
    out = []
    for part in text.split(";"):
        fields, _, sizes = part.partition(":")
        out.append((int(fields), tuple(int(s) for s in sizes.split(","))))
    return out


def bytes_per_field(backend: str, dtype: str) -> float:
    """Marginal bytes of one more field at n_max = MEMORY_N_MAX (the state grows linearly
    in N; the buffers shared by the fields are left out)."""
    nx, ny = GRID.shape[1], GRID.shape[0]
    args = (MEMORY_N_MAX, nx, ny, 2, dtype)
    return (batched_gp_bytes(2, *args, running_maps=1, backend=backend)
            - batched_gp_bytes(1, *args, running_maps=1, backend=backend))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--plan", default=PLAN, help=f"N:n,n;N:n,... (default {PLAN})")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds (default 3)")
    parser.add_argument("--device", default=None,
                        help="torch device of the torch contenders (default: CPU)")
    args = parse_args(parser, argv, quick={"plan": "1:50,100;4:50", "rounds": 2})
    plan = plan_of(args.plan)

    pin_threads(1)
    import torch
    torch.set_num_threads(1)
    print(f"torch: set_num_threads(1), {torch.get_num_threads()} thread")
    print(f"BatchedGP benchmark: grid {GRID.shape[1]} x {GRID.shape[0]} (G = {GRID.size}), "
          f"maps strength C={SIGNAL[0]} n={NOISE[0]} prior running, fitness C={SIGNAL[1]} "
          f"n={NOISE[1]} prior {PRIOR[1]}, l = {LENGTH_M} m; lanes {LANE_M} m apart, a "
          f"footstep every {STEP_M} m; torch device {args.device or 'cpu'}; "
          f"{versions('numpy', 'numba', 'torch')}")
    # Compile the numba kernels and warm torch before anything is timed.
    for backend in ("numpy", "torch"):
        warm = Batched(2, 32, backend, "float64", args.device)
        warm.run(*footsteps(2, 32))

    floors: dict[int, dict[str, float]] = {}
    for n in sorted({n for _, sizes in plan for n in sizes}):
        f = Floors(n)
        t = timed_rounds({"row": f.row, "gemm": f.gemm}, args.rounds)
        floors[n] = {k: median(v) for k, v in t.items()}

    print("\nthe pass over one factor (GB/s of the bytes each reads; time = bytes / rate):")
    print(f"{'n':>5} {'packed fused':>13} {'2 BLAS gemv':>12} {'ndarray.sum':>12} "
          f"{'packed time / BLAS time':>24}")
    for n in (400, 800):
        rate = pass_rates(n, args.rounds)
        t_packed, t_blas = n * (n + 1) / 2 * 8 / rate["packed"], 2 * n * n * 8 / rate["blas"]
        print(f"{n:>5} {rate['packed']:>13.1f} {rate['blas']:>12.1f} {rate['sum']:>12.1f} "
              f"{t_packed / t_blas:>24.2f}")

    names = ("pairs", "numpy", "torch64", "torch32")
    print(f"\nseconds per sequence (median of {args.rounds} interleaved rounds); speed-up = "
          "pairs / contender; floors: one field, x N")
    header = (f"{'N':>3} {'n':>4} | " + " ".join(f"{k + ' s':>9}" for k in names)
              + f" | {'x numpy':>7} {'x t64':>6} {'x t32':>6} | {'row fl s':>8} "
              f"{'gemm fl s':>9} {'np/row':>6} {'np/gemm':>7} | {'|d| f64':>8} {'|d| f32':>8}")
    print(header)
    print("-" * len(header))
    worst64 = worst32 = 0.0
    headline: dict[str, float] = {}
    for n_fields, sizes in plan:
        for n in sizes:
            xy, values = footsteps(n_fields, n)
            contenders = {"pairs": Pairs(n_fields, n),
                          "numpy": Batched(n_fields, n, "numpy", "float64", None),
                          "torch64": Batched(n_fields, n, "torch", "float64", args.device),
                          "torch32": Batched(n_fields, n, "torch", "float32", args.device)}
            t = timed_rounds({k: partial(c.run, xy, values) for k, c in contenders.items()},
                             args.rounds)
            med = {k: median(v) for k, v in t.items()}
            ref_mean, ref_std = contenders["pairs"].maps()
            diff = {}
            for k in names[1:]:
                mean, std = contenders[k].maps()
                diff[k] = max(float(np.abs(mean - ref_mean).max()),
                              float(np.abs(std - ref_std).max()))
            d64, d32 = max(diff["numpy"], diff["torch64"]), diff["torch32"]
            worst64, worst32 = max(worst64, d64), max(worst32, d32)
            row_fl, gemm_fl = n_fields * floors[n]["row"], n_fields * floors[n]["gemm"]
            speed = {k: med["pairs"] / med[k] for k in names[1:]}
            print(f"{n_fields:>3} {n:>4} | " + " ".join(f"{med[k]:>9.3f}" for k in names)
                  + f" | {speed['numpy']:>7.2f} {speed['torch64']:>6.2f} "
                  f"{speed['torch32']:>6.2f} | {row_fl:>8.3f} {gemm_fl:>9.3f} "
                  f"{med['numpy'] / row_fl:>6.2f} {med['numpy'] / gemm_fl:>7.2f} | "
                  f"{d64:>8.1e} {d32:>8.1e}", flush=True)
            headline_n = HEADLINE_N if any(f == HEADLINE_N for f, _ in plan) else plan[-1][0]
            if n_fields == headline_n:  # the last (longest) sequence of the headline N
                headline = {"N": n_fields, "n": n, "numpy": speed["numpy"],
                            "torch": speed["torch64"], "row": med["numpy"] / row_fl,
                            "gemm": med["numpy"] / gemm_fl}
            del contenders

    print(f"\nmemory per field at n_max = {MEMORY_N_MAX} (2 maps, fitness prior fixed; "
          "batched_gp_bytes, the marginal bytes of one more field):")
    mem = {(b, d): bytes_per_field(b, d) for b in ("numpy", "torch")
           for d in ("float64", "float32")}
    nx, ny = GRID.shape[1], GRID.shape[0]
    pair = 2 * storage_bytes(MEMORY_N_MAX, GRID.size, nx + ny)
    for (b, d), v in mem.items():
        print(f"  BatchedGP {b:<5} {d}: {v / 2**20:7.2f} MiB")
    print(f"  IncrementalGP pair (float64, packed L): {pair / 2**20:7.2f} MiB")
    print(f"headline: N = {headline['N']}, n = {headline['n']}; max |d| float64 (numpy, "
          f"torch) {worst64:.1e}, float32 (torch) {worst32:.1e} against IncrementalGP")
    result(**{f"speedup_numpy_n{headline['N']}": f"{headline['numpy']:.2f}",
              f"speedup_torch_n{headline['N']}": f"{headline['torch']:.2f}",
              "floor_ratio_numpy": f"{headline['row']:.3f}",
              "gemm_ratio_numpy": f"{headline['gemm']:.2f}",
              "max_abs_diff": f"{worst64:.2e}", "max_abs_diff_fp32": f"{worst32:.2e}",
              "bytes_per_field": f"{mem['numpy', 'float64']:.0f}"})


if __name__ == "__main__":
    main()
