"""Where the benchmark's tasks run: this process, a local process pool, or Ray.

:func:`run_tasks` maps a picklable, module-level function over tasks and yields the results
as they finish (completion order: the caller sorts). Every backend calls the same function
on the same task, so the results do not depend on the backend; only wall-clock
measurements inside them do.

- ``local`` with one worker runs the tasks here, one after the other (easiest to debug);
  with more, in a pool of that many spawned processes (spawned, not forked: a fork of a
  process with threads, such as a progress bar's monitor, can deadlock).
- ``ray`` submits one Ray task per task (1 CPU each) to a Ray instance: the one already
  initialised in this process if any, else a cluster at ``address`` (``"auto"``, or
  ``"ray://host:10001"``), else a new local instance with ``workers`` CPUs. An instance this
  function started is shut down when it ends.

Closing the generator early (an error or Ctrl-C in the caller) stops the work: the pool's
processes are terminated, unfinished Ray tasks are cancelled.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
from collections.abc import Callable, Iterator, Sequence
from typing import Any

__all__ = ["BACKENDS", "RayStartError", "default_workers", "run_tasks"]

BACKENDS = ("local", "ray")


class RayStartError(ValueError):
    """Ray could not be started or joined (the message says which and Ray's reason)."""


def default_workers() -> int:
    """CPU cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover (not Linux)
        return os.cpu_count() or 1


def _ignore_sigint() -> None:
    # Ctrl-C is the caller's to handle: it terminates the pool (no traceback per worker).
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_tasks(fn: Callable[[Any], Any], tasks: Sequence[Any], backend: str = "local",
              workers: int | None = None, address: str | None = None) -> Iterator[Any]:
    """Yield ``fn(task)`` for every task, in completion order (see the module docstring).

    Args:
        fn: a module-level function (the pool and Ray import it by name in the workers).
        tasks: picklable task objects.
        backend: ``"local"`` or ``"ray"``.
        workers: processes (local) or CPUs of a new local Ray instance; default: the cores
            of this machine. Ignored when joining a Ray cluster.
        address: Ray cluster address (``backend="ray"`` only).

    Raises:
        ValueError: unknown backend, workers < 1, an address without the Ray backend, or
            Ray requested but not installed.
        RayStartError: Ray could not be started or its cluster joined (raised when the
            first result is asked for).
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise ValueError(f"workers must be a positive integer or None, got {workers!r}")
    if address is not None and backend != "ray":
        raise ValueError("a Ray address needs backend='ray'")
    workers = workers or default_workers()
    if backend == "ray":
        return _ray(fn, tasks, workers, address)
    return _local(fn, tasks, workers)


def _local(fn, tasks, workers) -> Iterator[Any]:
    if workers == 1 or len(tasks) <= 1:
        for task in tasks:
            yield fn(task)
        return
    pool = multiprocessing.get_context("spawn").Pool(min(workers, len(tasks)),
                                                     initializer=_ignore_sigint)
    try:
        yield from pool.imap_unordered(fn, tasks, chunksize=1)
        pool.close()  # let the workers exit by themselves: they release what they hold
    except BaseException:  # also GeneratorExit: the caller stopped early
        pool.terminate()
        raise
    finally:
        pool.join()


def _ray(fn, tasks, workers, address) -> Iterator[Any]:
    try:
        import ray
    except ImportError:
        raise ValueError("the ray backend needs Ray: pip install 'lsrc_env[ray]'") from None
    started = not ray.is_initialized()
    if started:
        try:
            ray.init(address=address, num_cpus=None if address else workers,
                     include_dashboard=False, logging_level=logging.WARNING)
        except Exception as err:  # Ray raises ConnectionError, RuntimeError, ValueError...
            where = f"join the Ray cluster at {address!r}" if address else "start a local Ray"
            raise RayStartError(f"could not {where}: {type(err).__name__}: "
                                f"{' '.join(str(err).split())[:300]}") from None
    try:
        remote = ray.remote(num_cpus=1)(fn)
        pending = [remote.remote(task) for task in tasks]
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                yield ray.get(done[0])
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)
    finally:
        if started:
            ray.shutdown()
