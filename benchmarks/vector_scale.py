"""N ScoutCoverage fields in one vector env vs N single envs, VMAS and its own floor, N = 1 … 1,024.

Contenders, over whole episodes (next-step autoreset, so every field runs its episodes to the
end and starts new ones) on the shipped coverage field (White Sands, 10 m × 15 m, map 40 × 60
cells at 0.25 m) with a 10 m scout budget (about 40 footsteps and 50-80 steps an episode:
the exact maps of N = 1,024 fields fit the memory limit; the shipped 400 m budget needs 21 MiB
of factors per field, see ``docs/batched.md``), uniform random actions in the unit square:

- ``lsrc_exact_<N>``: :class:`~lsrc_env.views.vector.ScoutCoverageVectorEnv` ``(N)``, the
  batched engine with exact kriging of every field (BatchedGP, numpy backend), one call per
  stage over the N fields, field-steps per second;
- ``lsrc_local_<N>``: the same vector env with the local mapper (``overrides={"map":
  {"method": "local"}}``), field-steps per second. The script asks the vector env what it
  would run: if ``backend="auto"`` gives the per-env loop, or the batched engine with a map
  backend that runs the local mapper, that is timed; if it gives the batched engine with
  exact maps (``BatchedMaps``/``LoopMaps``: the engine does not read ``map.method``, so its
  maps would be exact under the local label), the column times ``backend="loop"`` (N single
  envs with the local mapper, the vector env's per-env path) instead. The path that ran is
  printed (``local path: ...``);
- ``single``: independent :class:`~lsrc_env.views.gymnasium.ScoutCoverageEnv` instances
  (exact maps) stepped one after another (what N single envs cost: N times one env),
  field-steps per second (min(N, 16) envs are timed; the rate does not depend on N);
- ``glue``: the engine's time per field-step outside the map update and the autoresets
  (walk, ground read, press and fit, localisation, layers, rewards, windows and the vector
  API), measured in the same runs by timing ``engine.maps.update`` and
  ``engine.reset_fields``; ``reset``: the autoresets' time per field-step (drawing each new
  field from the scenario generator, per field Python: not batched); ``map``: the map
  update's (``engine.maps.update``) time per field-step;
- ``floor``: the map update's own matrix products at their shapes, timed alone. Of the
  update's work the one product BLAS runs is the GEMM of BatchedGP's numpy backend,
  ``np.matmul(table.transpose(0, 2, 1), ex_block)``: per footstep and group of fields of one
  bucket a stack of c products ((2·ny) × w) @ (w × nx), w = n + 1 rounded up to
  ``batched.BLOCK`` (the ``GEMM floor`` of ``benchmarks/batched_gp.py``, here at the shapes
  the episodes produce). During the timed vector-env run every call of the GP's update is
  recorded (the fields and their footstep counts n before the footstep); the groups are
  rebuilt afterwards as BatchedGP builds them (``batched._groups``, same work buffer), and
  after the run each distinct (w, c, layout) product is timed alone on buffers of that
  layout, the medians summed over the recorded calls: µs per field-step. The pass over the
  factor (``u = L⁻¹e``, ``β = L⁻ᵀu``, compiled, memory bound) and the rest of the update are
  not in the floor. ``floor_ratio_<N>`` = map update time / floor time, same run, same
  footsteps;
- VMAS ``sampling`` (``vmas.make_env("sampling", num_envs=N, max_steps=64)``, 3 agents,
  uniform random actions, the whole batch reset with ``env.reset()`` when its episodes end
  at the horizon), env-steps per second, on ``--device``; only if ``vmas`` is importable:
  VMAS is an optional benchmark dependency, not in the project's lock. To get the column,
  ``pip install vmas`` into the environment that runs the script, or beside it::

      .venv/bin/python -m pip install --target /tmp/vmas_pkgs --no-deps vmas \\
          "pyglet<=1.5.27" six gym gym-notices==0.0.8 cloudpickle
      PYTHONPATH=/tmp/vmas_pkgs OMP_NUM_THREADS=1 .venv/bin/python benchmarks/vector_scale.py

  (vmas 1.5.2 imports ``gym`` and ``pyglet`` at ``make_env``; torch comes from the venv.)
  Without it the script prints ``VMAS: not importable (...), column skipped`` and the
  RESULT line has ``vmas_<N>=nan``.

The per-env loop's memory estimate for N = 1,024 single envs with the local mapper is 5.3
GiB, over the default limit of 4 GiB (:func:`lsrc_env.errors.check_memory`; about 3 MiB per
env is resident, 3 GiB in all): the local column at N = 1,024 needs
``LSRC_MEMORY_LIMIT_GIB=8`` (else it is NaN and the output says why).

Interleaved rounds (every contender at every N once per round), medians over rounds, one
thread (BLAS, OpenMP and torch). The last line is ``RESULT lsrc_exact_1024=…
floor_exact_1024=… floor_ratio_1024=… glue_us_per_field_step=… lsrc_local_1024=…
vmas_1024=… single_env_steps_per_s=… map_us_per_field_step=… reset_us_per_field_step=…
lsrc_exact_<N>=… lsrc_local_<N>=… vmas_<N>=… speedup_<N>=…`` for every other N: rates in
field-steps/s (VMAS: env-steps/s), ``floor_exact``, ``glue``, ``map`` and ``reset`` in µs
per field-step, all of the largest N when its key has no N (the headline keys name 1024 when
it ran, else the largest N), ``speedup`` = lsrc exact / N single envs.

``--backend numpy`` (default) steps the batched engine of ``lsrc_env.batched`` (numpy);
``--backend torch`` steps the same vector env on the torch engine
(``ScoutCoverageVectorEnv(backend="torch", device=...)``,
:class:`~lsrc_env.batched.TorchScoutCoverage`); it stops with "torch engine not available"
where torch cannot be imported.
``--device`` (default ``cpu``) is passed to VMAS and to the torch engine.

Run: ``LSRC_MEMORY_LIMIT_GIB=8 OMP_NUM_THREADS=1 .venv/bin/python benchmarks/vector_scale.py
[--quick] [--device cuda] [--backend numpy|torch]`` (19 minutes on one thread of the shared
2 cores, 2026-12-24; ``--quick``: N = 1, 16, 64 and one short round, to see that it runs).
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import math
import time
from collections import Counter

import numpy as np

from _harness import median, parse_args, pin_threads, result, versions
from lsrc_env.batched.engine import BatchedScoutCoverage
from lsrc_env.batched.maps import BatchedMaps, LoopMaps
from lsrc_env.errors import TooLargeError, format_bytes
from lsrc_env.mapping import batched
from lsrc_env.views.gymnasium import ScoutCoverageEnv
from lsrc_env.views.vector import ScoutCoverageVectorEnv

KWARGS = dict(overrides={"scouts": [{"budget_m": 10.0}]})
LOCAL_KWARGS = dict(overrides={"scouts": [{"budget_m": 10.0}], "map": {"method": "local"}})
SINGLE_MAX = 16
VMAS_MAX_STEPS = 64  # VMAS sampling's horizon: about the lsrc episodes' 50-80 steps
TORCH_ENGINE = "lsrc_env.batched.torch_engine"
FLOOR_TARGET_S = 2e-3  # each distinct product is looped for about this long per repeat
FLOOR_REPEATS = 3
HEADLINE_N = 1024


# ------------------------------------------------------------------ the vector env (hook)
def make_vector(n: int, kwargs: dict, backend: str, device: str):
    """The vector env under test: ``backend="numpy"``, the batched engine
    (:class:`ScoutCoverageVectorEnv`, ``backend="batched"``); ``"torch"``, the same env on
    the torch engine (``backend="torch"``, :class:`~lsrc_env.batched.TorchScoutCoverage` on
    ``device``, float64)."""
    if backend == "numpy":
        return ScoutCoverageVectorEnv(n, **kwargs, backend="batched")
    torch_engine()
    return ScoutCoverageVectorEnv(n, **kwargs, backend="torch", device=device)


def torch_engine():
    """``lsrc_env.batched.torch_engine`` (and torch), or exit naming why it is not
    available."""
    try:
        return importlib.import_module(TORCH_ENGINE)
    except ImportError as err:
        raise SystemExit(f"--backend torch: torch engine not available ({TORCH_ENGINE} "
                         f"cannot be imported: {err})") from None


def local_vector(n: int) -> tuple[object, str]:
    """The vector env that runs the local mapper for N fields, and the path's name."""
    vec = ScoutCoverageVectorEnv(n, **LOCAL_KWARGS)  # backend="auto": what a user gets
    engine = getattr(vec, "engine", None)
    if engine is None:
        return vec, "per-env loop (backend='auto' picked it)"
    if isinstance(engine.maps, (BatchedMaps, LoopMaps)):
        # Exact maps whatever map.method says: time the path that runs the local mapper.
        del vec
        return (ScoutCoverageVectorEnv(n, **LOCAL_KWARGS, backend="loop"),
                "per-env loop, backend='loop' (backend='auto' gives the batched engine, "
                f"whose {type(engine.maps).__name__} are exact: it does not read map.method)")
    return vec, f"batched engine, {type(engine.maps).__name__} (backend='auto')"


# ------------------------------------------------------------------ instrumentation
def _timed(obj, name: str, spent: list, slot: int) -> None:
    """Wrap ``obj.name`` to add its wall time to ``spent[slot]``."""
    fn = getattr(obj, name)

    def timed(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            spent[slot] += time.perf_counter() - t0

    setattr(obj, name, timed)


class UpdateRecorder:
    """Records each call of a BatchedGP numpy engine's per-footstep ``add`` (the fields and
    their counts before the footstep), the time it takes to record in ``spent[slot]``."""

    def __init__(self, gp: batched.BatchedGP, spent: list, slot: int) -> None:
        self.gp, self.calls = gp, []
        eng = gp._engine
        add = eng.add

        def recorded(fields, *args):
            t0 = time.perf_counter()
            self.calls.append((fields.copy(), gp._n[fields].copy()))
            spent[slot] += time.perf_counter() - t0
            return add(fields, *args)

        eng.add = recorded

    def products(self) -> Counter:
        """(w, c, contiguous) -> how many stacked GEMMs of c fields at width w the recorded
        calls ran (``_NumpyEngine.add``'s grouping; contiguous: the fields' own Ex tables
        are read in place, else gathered into the work buffer)."""
        gp, eng = self.gp, self.gp._engine
        s, ny, nx = gp.n_factors, gp.y_m.size, gp.x_m.size
        out: Counter = Counter()
        for fields, counts in self.calls:
            for width, slots in batched._groups(
                    batched._bucket(counts + 1),
                    lambda w: batched._group_elements(w, nx, ny, s), eng.work.size):
                idx = fields[slots]
                contiguous = int(idx[-1]) - int(idx[0]) + 1 == idx.size
                out[int(width), int(idx.size), bool(contiguous)] += 1
        return out


def time_products(products: Counter, gp: batched.BatchedGP) -> float:
    """Seconds the recorded GEMMs take alone: each distinct product timed on buffers of the
    update's layout (the weighted table (c, w, S·ny) read transposed; Ex a slice of the
    fields' (c, bucket(n_max), nx) tables, or gathered (c, w, nx)), median of
    FLOOR_REPEATS, times its count, summed."""
    s, ny, nx = gp.n_factors, gp.y_m.size, gp.x_m.size
    rows = int(batched._bucket(gp.capacity))
    rng = np.random.default_rng(0)
    total = 0.0
    for (width, c, contiguous), count in products.items():
        table = rng.random((c, width, s * ny), dtype=gp.dtype)
        ex = (rng.random((c, rows, nx), dtype=gp.dtype)[:, :width] if contiguous
              else rng.random((c, width, nx), dtype=gp.dtype))
        out = np.empty((c, s * ny, nx), dtype=gp.dtype)
        lhs = table.transpose(0, 2, 1)
        t0 = time.perf_counter()
        np.matmul(lhs, ex, out=out)
        loops = max(1, int(FLOOR_TARGET_S / max(time.perf_counter() - t0, 1e-9)))
        per_call = []
        for _ in range(FLOOR_REPEATS):
            t0 = time.perf_counter()
            for _ in range(loops):
                np.matmul(lhs, ex, out=out)
            per_call.append((time.perf_counter() - t0) / loops)
        total += count * median(per_call)
    return total


# ------------------------------------------------------------------ contenders
def time_vector(n: int, steps: int, seed: int, backend: str = "numpy", device: str = "cpu"
                ) -> dict[str, float]:
    """The vector env over ``steps`` steps: ``rate`` (field-steps/s), µs per field-step of
    ``glue`` (outside the map update and the autoresets), ``reset``, ``map`` and ``floor``
    (the map update's GEMMs alone, NaN when the maps are not a numpy BatchedGP)."""
    vec = make_vector(n, KWARGS, backend, device)
    engine = vec.engine
    spent = [0.0, 0.0, 0.0]  # map update, autoresets, recording
    gp = getattr(engine.maps, "gp", None)
    recorder = None
    if isinstance(engine.maps, BatchedMaps) and gp.backend == "numpy":
        recorder = UpdateRecorder(gp, spent, 2)
    _timed(engine.maps, "update", spent, 0)
    _timed(engine, "reset_fields", spent, 1)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (steps, n, 2)).astype(np.float32)
    vec.reset(seed=seed)
    vec.step(actions[0])  # warm
    spent[:] = [0.0, 0.0, 0.0]
    if recorder is not None:
        recorder.calls.clear()
    t0 = time.perf_counter()
    for act in actions[1:]:
        vec.step(act)
    wall = time.perf_counter() - t0 - spent[2]  # without the recording
    field_steps = n * (steps - 1)
    update = spent[0] - spent[2]
    floor = (math.nan if recorder is None
             else time_products(recorder.products(), gp) / field_steps * 1e6)
    return {"rate": field_steps / wall,
            "glue": (wall - update - spent[1]) / field_steps * 1e6,
            "reset": spent[1] / field_steps * 1e6,
            "map": update / field_steps * 1e6,
            "floor": floor}


def time_local(n: int, steps: int, seed: int) -> tuple[float, str]:
    """(field-steps/s, path) of the vector env with the local mapper (NaN and the reason
    when its memory estimate is over the limit)."""
    try:
        vec, path = local_vector(n)
    except TooLargeError as err:
        return math.nan, f"skipped: {err}"
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (steps, n, 2)).astype(np.float32)
    vec.reset(seed=seed)
    vec.step(actions[0])  # warm
    t0 = time.perf_counter()
    for act in actions[1:]:
        vec.step(act)
    return n * (steps - 1) / (time.perf_counter() - t0), path


def time_singles(n: int, steps: int, seed: int) -> float:
    """Field-steps/s of min(n, SINGLE_MAX) single envs stepped one after another."""
    k = min(n, SINGLE_MAX)
    envs = [ScoutCoverageEnv(**KWARGS) for _ in range(k)]
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (steps, k, 2)).astype(np.float32)
    for i, env in enumerate(envs):
        env.reset(seed=seed + i)
    t0 = time.perf_counter()
    for act in actions:
        for i, env in enumerate(envs):
            _, _, term, trunc, _ = env.step(act[i])
            if term or trunc:
                env.reset()
    return k * steps / (time.perf_counter() - t0)


def vmas_missing() -> str | None:
    """Why VMAS's column is skipped (None: ``vmas`` and ``torch`` import)."""
    for name in ("torch", "vmas"):
        if importlib.util.find_spec(name) is None:
            return f"{name} is not importable"
    try:
        import vmas  # noqa: F401
    except Exception as err:  # noqa: BLE001 - any import failure skips the column
        return f"import vmas failed: {type(err).__name__}: {err}"
    return None


def time_vmas(n: int, steps: int, seed: int, device: str) -> float:
    """Env-steps/s of VMAS's ``sampling`` scenario (N envs, random actions, the batch reset
    when its episodes end at the horizon)."""
    import torch
    import vmas

    env = vmas.make_env("sampling", num_envs=n, device=device, continuous_actions=True,
                        max_steps=VMAS_MAX_STEPS, seed=seed)
    env.reset()
    gen = torch.Generator(device="cpu").manual_seed(seed)
    acts = [[(torch.rand(n, 2, generator=gen) * 2 - 1).to(device) for _ in env.agents]
            for _ in range(8)]
    sync = torch.cuda.synchronize if str(device).startswith("cuda") else (lambda: None)
    env.step(acts[0])  # warm
    env.reset()
    sync()
    t0 = time.perf_counter()
    for t in range(steps):
        _, _, dones, _ = env.step(acts[t % len(acts)])
        if bool(dones.all()):
            env.reset()
        elif bool(dones.any()):
            for i in torch.nonzero(dones).flatten().tolist():
                env.reset_at(i)
    sync()
    return n * steps / (time.perf_counter() - t0)


# ------------------------------------------------------------------ main
def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 16, 64, 256, 1024])
    parser.add_argument("--steps", type=int, default=150, help="steps per timed run")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--device", default="cpu",
                        help="torch device of VMAS and of the torch engine (default cpu)")
    parser.add_argument("--backend", choices=("numpy", "torch"), default="numpy",
                        help="the lsrc engine: numpy (lsrc_env.batched) or torch "
                             f"({TORCH_ENGINE}, when it exists)")
    args = parse_args(parser, argv, quick=dict(sizes=[1, 16, 64], steps=40, rounds=1))
    if args.backend == "torch":
        torch_engine()  # exits naming why, before anything is measured
    pin_threads(1)
    missing = vmas_missing()
    if missing is None or args.backend == "torch":
        import torch
        torch.set_num_threads(1)
    print(versions("numpy", "numba", "gymnasium")
          + ("" if missing else ", " + versions("torch", "vmas"))
          + f"; lsrc backend {args.backend}, device {args.device}")
    sizes = []
    for n in args.sizes:
        try:
            probe = BatchedScoutCoverage(n, **KWARGS)
        except TooLargeError as err:
            print(f"N = {n}: skipped ({err})")
            continue
        print(f"N = {n}: estimated memory {format_bytes(probe.estimate_bytes())}, "
              f"n_max = {probe.capacity} footsteps")
        del probe
        sizes.append(n)
    if missing:
        print(f"VMAS: not importable ({missing}), column skipped (vmas_<N>=nan; "
              "pip install vmas to get it)")
    # Warm the compiled kernels outside the timing.
    time_vector(2, 5, 0, args.backend, args.device)
    time_local(2, 5, 0)
    time_singles(1, 5, 0)
    if not missing:
        time_vmas(2, 5, 0, args.device)
    keys = ("vector", "glue", "reset", "map", "floor", "local", "single", "vmas")
    runs: dict[str, dict[int, list[float]]] = {k: {n: [] for n in sizes} for k in keys}
    paths: dict[int, str] = {}
    t_start = time.perf_counter()
    for r in range(args.rounds):
        for n in sizes:
            vec = time_vector(n, args.steps, 100 + r, args.backend, args.device)
            for key, name in (("vector", "rate"), ("glue", "glue"), ("reset", "reset"),
                              ("map", "map"), ("floor", "floor")):
                runs[key][n].append(vec[name])
            rate, paths[n] = time_local(n, args.steps, 100 + r)
            runs["local"][n].append(rate)
            runs["single"][n].append(time_singles(n, args.steps, 100 + r))
            if not missing:
                runs["vmas"][n].append(time_vmas(n, args.steps, 100 + r, args.device))
        print(f"round {r + 1}/{args.rounds} done ({time.perf_counter() - t_start:.0f} s)",
              flush=True)
    for path in sorted(set(paths.values())):
        print(f"local path: {path} (N = {', '.join(str(n) for n in sizes if paths[n] == path)})")

    def med(key: str, n: int) -> float:
        return median(runs[key][n]) if runs[key][n] else math.nan

    print(f"\n{'N':>6} {'lsrc exact':>11} {'lsrc local':>11} {'N single':>9} {'speed-up':>9} "
          f"{'VMAS':>9} | {'glue':>7} {'reset':>7} {'map':>7} {'floor':>7} {'map/floor':>9}")
    print(f"{'':>6} {'[field-steps/s]':>33} {'':>9} {'[env-st/s]':>9} | "
          f"{'[us per field-step]':>31}")
    for n in sizes:
        print(f"{n:>6} {med('vector', n):>11.0f} {med('local', n):>11.0f} "
              f"{med('single', n):>9.0f} {med('vector', n) / med('single', n):>9.2f} "
              f"{med('vmas', n):>9.0f} | {med('glue', n):>7.1f} {med('reset', n):>7.1f} "
              f"{med('map', n):>7.1f} {med('floor', n):>7.2f} "
              f"{med('map', n) / med('floor', n):>9.2f}")
    big = sizes[-1]
    head = HEADLINE_N if HEADLINE_N in sizes else big
    singles = [v for n in sizes for v in runs["single"][n]]
    floor_ratio = [m / f for m, f in zip(runs["map"][head], runs["floor"][head])]
    values: dict[str, object] = {
        f"lsrc_exact_{head}": round(med("vector", head), 1),
        f"floor_exact_{head}": round(med("floor", head), 3),
        f"floor_ratio_{head}": round(median(floor_ratio), 2),
        "glue_us_per_field_step": round(med("glue", head), 2),
        f"lsrc_local_{head}": round(med("local", head), 1),
        f"vmas_{head}": round(med("vmas", head), 1),
        "single_env_steps_per_s": round(median(singles), 1),
        "map_us_per_field_step": round(med("map", head), 2),
        "reset_us_per_field_step": round(med("reset", head), 2),
    }
    for n in sizes:
        if n != head:
            values[f"lsrc_exact_{n}"] = round(med("vector", n), 1)
            values[f"lsrc_local_{n}"] = round(med("local", n), 1)
            values[f"vmas_{n}"] = round(med("vmas", n), 1)
    for n in sizes:
        values[f"speedup_{n}"] = round(med("vector", n) / med("single", n), 2)
    print(f"\n(medians of {args.rounds} interleaved rounds, {args.steps} steps each; glue, "
          f"map, reset and floor keys without N at N = {head}; floor: the map update's "
          f"GEMMs alone at the recorded shapes; total {time.perf_counter() - t_start:.0f} s)")
    result(**values)


if __name__ == "__main__":
    main()
