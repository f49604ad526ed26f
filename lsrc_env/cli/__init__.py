"""The ``lsrc`` command line: one module per command.

Sub-commands (``lsrc <command> --help`` for each):

- ``estimate``  one penetrometer trace -> JSON with ``k_n_per_m``, ``alpha_ncm3``, ``r2``
- ``map``       a measurement log -> strength / uncertainty / fitness maps (.npz + .png)
- ``risk``      a map -> a rover's slip, speed, P(stuck), obstacles (.npz + .png)
- ``sweep``     a map -> high-risk area versus payload for one or more rovers (.csv + .png)
- ``science``   a map (+ hypothesis) -> science reward and targets (.npz + .png)
- ``mission``   the main job: scout -> map -> risk -> plan -> rover, results table and figures
- ``evaluate``  scout policies (learned, boustrophedon, random) on held-out fields
- ``evaluate-team``  trained teams (RLlib checkpoints) against the heuristic team
- ``bench``     ``lsrc bench planners``: planner x rover x scenario x seed sweeps (local or Ray)
- ``record``    an episode -> MP4/GIF video and/or Foxglove MCAP; a scout log -> MCAP
- ``train-rllib``  multi-agent PPO (RLlib) over the parallel env, local or on a Ray cluster

Errors in the input (malformed rows, unknown units, a missing toe area, bad keys or values,
a request too large for the memory limit) are reported on stderr in one line,
``lsrc <command>: error: ...``, naming the file and line, with exit status 2 and no
traceback; an interrupt (Ctrl-C) exits with 130. A command's output files appear together or
not at all: every destination is checked before the work (not a directory, not read-only, in
a writable folder), the files are written under temporary names beside their destinations
and renamed only when every one is complete, as one transaction (``lsrc_env.fileio``).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from lsrc_env.cli import (
    bench,
    estimate,
    evaluate,
    evaluate_team,
    mission,
    record,
    risk,
    rllib,
    science,
    sweep,
)
from lsrc_env.cli import map as map_command
from lsrc_env.cli._args import CLIError, Parser, integer_at_least
from lsrc_env.errors import one_line

__all__ = ["CLIError", "build_parser", "integer_at_least", "main"]

COMMANDS = (estimate, map_command, risk, sweep, science, mission, evaluate, evaluate_team, bench,
            record, rllib)


def build_parser() -> argparse.ArgumentParser:
    """The ``lsrc`` argument parser with every sub-command."""
    p = Parser(
        prog="lsrc", description="Scout-rover cooperation on regolith fields: sensing, maps, "
                                 "risk, science targets, missions and benchmarks. "
                                 "'lsrc COMMAND --help' describes each command.")
    from lsrc_env import __version__

    p.add_argument("--version", action="version", version=f"lsrc_env {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add_parser(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``lsrc`` with ``argv`` (default: ``sys.argv[1:]``) and return the exit status.

    Usage errors and input errors return 2 after printing one line
    ``lsrc <command>: error: ...`` on stderr: the library's ``ValueError`` family
    (``ConfigError``, ``FileFormatError``, ``TooLargeError``, ``MissionError``), ``TypeError``,
    ``OSError`` (a file that cannot be read or written, ``OutputError``) and ``MemoryError``;
    ``--help`` returns 0, an interrupt 130.
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as done:  # argparse has printed the usage error or the help
        return done.code if isinstance(done.code, int) else 2
    from lsrc_env import limit_blas_threads

    limit_blas_threads(1)  # many small products: threaded BLAS only adds synchronisation
    try:
        return int(args.func(args) or 0)
    except FileNotFoundError as err:
        msg = f"no such file: {err.filename}" if err.filename else str(err)
    except (CLIError, ValueError, TypeError, OSError) as err:
        msg = str(err) or type(err).__name__
    except MemoryError:
        msg = ("out of memory; lower the request (a coarser resolution, a smaller extent) or "
               "the limit LSRC_MEMORY_LIMIT_GIB so that it is refused before it is made")
    except KeyboardInterrupt:
        print(f"lsrc {args.command}: interrupted", file=sys.stderr)
        return 130
    print(f"lsrc {args.command}: error: {one_line(msg)}", file=sys.stderr)
    return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
