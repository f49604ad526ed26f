"""Benchmarks a planner paper can cite: ``lsrc bench planners``.

Every planner × rover × scenario × seed: the scout maps each scenario × seed × rover once,
each registered planner plans on that estimated map and its rover is driven on the TRUE
field; one CSV row per run, a summary with 95 % confidence intervals, plots. Runs go to a
local process pool or to Ray with identical rows, and an interrupted sweep resumes.

- :mod:`~lsrc_env.bench.sweep`: the spec (:class:`SweepSpec`), one cell
  (:func:`run_cell`), the sweep (:func:`run_sweep`).
- :mod:`~lsrc_env.bench.metrics`: the row schema (:data:`COLUMNS`) and the run metrics.
- :mod:`~lsrc_env.bench.backends`: this process, a process pool, Ray.
- :mod:`~lsrc_env.bench.store`: the durable, resumable ``runs.csv``.
- :mod:`~lsrc_env.bench.report`: Wilson and t intervals, the summary table, plots.
"""

from lsrc_env.bench.backends import BACKENDS, run_tasks
from lsrc_env.bench.metrics import COLUMNS, KEY_COLUMNS, WALL_CLOCK_COLUMNS
from lsrc_env.bench.report import summarise, t_interval, wilson_interval, write_report
from lsrc_env.bench.sweep import (
    Cell,
    Plugin,
    RoverSpec,
    Scenario,
    SweepResult,
    SweepSpec,
    run_cell,
    run_sweep,
)

__all__ = [
    "BACKENDS",
    "COLUMNS",
    "KEY_COLUMNS",
    "WALL_CLOCK_COLUMNS",
    "Cell",
    "Plugin",
    "RoverSpec",
    "Scenario",
    "SweepResult",
    "SweepSpec",
    "run_cell",
    "run_sweep",
    "run_tasks",
    "summarise",
    "t_interval",
    "wilson_interval",
    "write_report",
]
