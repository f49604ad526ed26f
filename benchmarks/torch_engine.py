"""The torch engine against the numpy engine: field-steps per second at N = 1 … 256.

Both engines step N ScoutCoverage fields (:class:`~lsrc_env.batched.engine.BatchedScoutCoverage`,
numpy and numba; :class:`~lsrc_env.batched.torch_engine.TorchScoutCoverage`, torch tensors
on ``--device``) over whole episodes on the shipped coverage field (White Sands, map 40 × 60
cells) with a 10 m scout budget (50–80 steps an episode), uniform random actions in the unit
square, the finished fields reset after each step (``reset_fields``: per field on the host
in both). The timed runs include those resets.

- ``numpy_<N>``, ``torch_<device>_<N>``: field-steps per second;
- ``ratio_<N>``: torch / numpy (above 1: torch is faster);
- ``press_us_<N>``: of the torch engine's time, µs per field-step in the host press and
  fit (the numba kernel; 0 with ``--press device``, the press and fit as tensor code).

``--press`` is the engine's ``press`` (``auto``: the host kernel on the CPU, tensor code on a
GPU).

Interleaved rounds (both engines at every N once per round), medians over rounds, one
thread (``torch.set_num_threads(1)`` too). On a GPU the clock is read after
``torch.cuda.synchronize()``.

Run: ``OMP_NUM_THREADS=1 .venv/bin/python benchmarks/torch_engine.py [--device cuda]
[--press device] [--quick]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

import lsrc_env.batched.torch_engine as torch_engine
from _harness import median, parse_args, pin_threads, result, versions
from lsrc_env.batched import BatchedScoutCoverage, TorchScoutCoverage

KWARGS = dict(overrides={"scouts": [{"budget_m": 10.0}]})


def _host(x) -> np.ndarray:
    return x.detach().cpu().numpy() if isinstance(x, torch.Tensor) else np.asarray(x)


def run(engine, steps: int, seed: int, sync) -> float:
    """Field-steps/s of ``engine`` over ``steps`` steps (finished fields reset after each)."""
    n = engine.num_fields
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (steps, n, 2))
    engine.reset(seed=seed)
    engine.step(actions[0])  # warm
    sync()
    t0 = time.perf_counter()
    for act in actions[1:]:
        engine.step(act)
        done = np.flatnonzero(_host(engine.finished()))
        if done.size:
            engine.reset_fields(done)
    sync()
    return n * (steps - 1) / (time.perf_counter() - t0)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 16, 64, 256])
    parser.add_argument("--steps", type=int, default=120, help="steps per timed run")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--press", default="auto", choices=["auto", "host", "device"])
    args = parse_args(parser, argv, quick=dict(sizes=[1, 16], steps=30, rounds=1))
    pin_threads(1)
    torch.set_num_threads(1)
    print(versions("numpy", "numba", "torch"), f"device {args.device}, press {args.press}")
    cuda = torch.device(args.device).type == "cuda"

    def sync():
        if cuda:
            torch.cuda.synchronize()

    press = [0.0]
    inner = torch_engine.press_and_fit

    def timed_press(*a, **k):
        t0 = time.perf_counter()
        try:
            return inner(*a, **k)
        finally:
            press[0] += time.perf_counter() - t0
    torch_engine.press_and_fit = timed_press
    engines = {n: (BatchedScoutCoverage(n, **KWARGS),
                   TorchScoutCoverage(n, device=args.device, press=args.press,
                                      **KWARGS)) for n in args.sizes}
    run(engines[args.sizes[0]][0], 5, 0, sync)  # warm the kernels
    run(engines[args.sizes[0]][1], 5, 0, sync)
    rates = {k: {n: [] for n in args.sizes} for k in ("numpy", "torch", "press")}
    t_start = time.perf_counter()
    for r in range(args.rounds):
        for n in args.sizes:
            a, b = engines[n]
            rates["numpy"][n].append(run(a, args.steps, 100 + r, sync))
            press[0] = 0.0
            rates["torch"][n].append(run(b, args.steps, 100 + r, sync))
            rates["press"][n].append(press[0] / (n * (args.steps - 1)) * 1e6)
        print(f"round {r + 1}/{args.rounds} done ({time.perf_counter() - t_start:.0f} s)")
    dev = args.device.replace(":", "")
    print(f"\n{'N':>5} {'numpy [field-steps/s]':>22} {'torch ' + args.device:>18} "
          f"{'torch/numpy':>12} {'host press [us/field-step]':>27}")
    values: dict[str, object] = {}
    for n in args.sizes:
        a, b = median(rates["numpy"][n]), median(rates["torch"][n])
        p = median(rates["press"][n])
        print(f"{n:>5} {a:>22.0f} {b:>18.0f} {b / a:>12.3f} {p:>27.1f}")
        values[f"torch_{dev}_{n}"] = round(b, 1)
        values[f"numpy_{n}"] = round(a, 1)
        values[f"ratio_{n}"] = round(b / a, 3)
        values[f"press_us_{n}"] = round(p, 1)
    print(f"\n(medians of {args.rounds} interleaved rounds, {args.steps} steps each; total "
          f"{time.perf_counter() - t_start:.0f} s)")
    result(**values)


if __name__ == "__main__":
    main()
