"""What every benchmark script shares: thread pinning, timing, ratios and the RESULT line.

- :func:`pin_threads` pins the BLAS and OpenMP pools to one thread (threadpoolctl for the
  libraries already loaded, the environment variables for those loaded later and for
  child processes) and prints the setting, so a table says how it was measured.
- :class:`Stopwatch`, :func:`loops_for` and :func:`interleaved` time code; :func:`median`
  is the statistic every table reports (robust to the odd slow repeat on shared cores).
- :func:`speedup` and :func:`ratio` compare medians with a baseline measured in the same
  run, never with a number from another run or machine.
- :func:`parse_args` adds ``--quick`` (fewer repeats) to the scripts that take minutes.
- :func:`result` prints the last line, ``RESULT key=value ...``, that scripts and notes
  quote.

The scripts run as ``python benchmarks/<name>.py``, which puts this folder on ``sys.path``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from importlib import metadata
from typing import TextIO

THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def pin_threads(n: int = 1, file: TextIO | None = None) -> str:
    """Pin this process's BLAS/OpenMP thread pools, and its children's, to ``n`` threads.

    The project's linear algebra is many small products; on 2 shared cores extra threads
    only synchronise, and a pool size left to chance makes runs incomparable.

    Args:
        n: threads per pool.
        file: where the setting is printed (default stdout).

    Returns:
        The setting as printed: each pool threadpoolctl found, then the variables.
    """
    from threadpoolctl import threadpool_info, threadpool_limits

    for var in THREAD_VARIABLES:
        os.environ[var] = str(n)
    threadpool_limits(limits=n)
    pools = ", ".join(sorted({f"{p['internal_api']}={p['num_threads']}"
                              for p in threadpool_info()})) or "none loaded yet"
    setting = (f"threads: BLAS/OpenMP pinned to {n} (threadpoolctl: {pools}; "
               + ", ".join(f"{v}={os.environ[v]}" for v in THREAD_VARIABLES) + ")")
    print(setting, file=file or sys.stdout, flush=True)
    return setting


def parse_args(parser: argparse.ArgumentParser, argv: Sequence[str] | None = None,
               quick: Mapping[str, object] | None = None) -> argparse.Namespace:
    """``parser.parse_args(argv)``, with a ``--quick`` flag when ``quick`` is given.

    ``--quick`` swaps in the ``quick`` defaults (destination name -> value): the same
    measurement with fewer repeats, to see that a slow script runs, not for its figures.
    Options given explicitly still win.
    """
    if quick:
        parser.add_argument("--quick", action="store_true",
                            help="short run: " + ", ".join(f"{k.replace('_', '-')}={v}"
                                                           for k, v in quick.items()))
        known, _ = parser.parse_known_args(argv)
        if known.quick:
            parser.set_defaults(**quick)
    return parser.parse_args(argv)


def versions(*distributions: str) -> str:
    """``"name version, ..."`` of installed distributions (what a table was measured on)."""
    return ", ".join(f"{d} {metadata.version(d)}" for d in distributions)


class Stopwatch:
    """Wall-clock and process CPU seconds of a ``with`` block (``wall_s``, ``cpu_s``).

    CPU time is what load from other processes on a shared machine distorts least.
    """

    wall_s: float
    cpu_s: float

    def __enter__(self) -> Stopwatch:
        self._wall0, self._cpu0 = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc: object) -> None:
        self.wall_s = time.perf_counter() - self._wall0
        self.cpu_s = time.process_time() - self._cpu0


def median(values: Iterable[float]) -> float:
    return float(statistics.median(values))


def loops_for(fn: Callable[[], object], target_s: float = 0.1) -> int:
    """Calls of ``fn`` that take about ``target_s`` (at least one); the call warms up too."""
    t0 = time.perf_counter()
    fn()
    once_s = time.perf_counter() - t0
    return max(1, int(target_s / max(once_s, 1e-9)))


def interleaved(fns: Mapping[str, Callable[[], object]], repeats: int,
                target_s: float = 0.1) -> dict[str, list[float]]:
    """Seconds per call of each of ``fns``, one value per repeat.

    Within a repeat each function runs in turn, looped to last about ``target_s``, so load
    from other processes hits all of them alike.
    """
    loops = {name: loops_for(fn, target_s) for name, fn in fns.items()}
    times: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            n = loops[name]
            t0 = time.perf_counter()
            for _ in range(n):
                fn()
            times[name].append((time.perf_counter() - t0) / n)
    return times


def speedup(baseline_s: Sequence[float], contender_s: Sequence[float]) -> float:
    """How many times faster the contender ran: median(baseline) / median(contender).

    Both samples must come from the same run (interleaved where possible).
    """
    return median(baseline_s) / median(contender_s)


def ratio(values: Sequence[float], baseline: Sequence[float]) -> float:
    """median(values) / median(baseline), both from the same run (for rates: how many
    times as fast; for times: how many times as long)."""
    return median(values) / median(baseline)


def result(**values: object) -> str:
    """Print the final ``RESULT key=value ...`` line, keys in the order given.

    A ``str`` value is printed as given (the caller's format); a float with 6 significant
    digits. Values may not contain whitespace: the line is parsed by splitting on it.
    """
    fields = []
    for key, value in values.items():
        text = f"{value:.6g}" if isinstance(value, float) else str(value)
        if not text or any(c.isspace() for c in text):
            raise ValueError(f"RESULT value of {key!r} must be non-empty without spaces: "
                             f"{text!r}")
        fields.append(f"{key}={text}")
    line = "RESULT " + " ".join(fields)
    print(line, flush=True)
    return line
