"""The ``lsrc`` command line.

Sub-commands (``lsrc <command> --help`` for each):

- ``estimate``  one penetrometer trace -> JSON with ``k_n_per_m``, ``alpha_ncm3``, ``r2``
- ``map``       a measurement log -> strength / uncertainty / fitness maps (.npz + .png)
- ``risk``      a map -> a rover's slip, speed, P(stuck), obstacles (.npz + .png)
- ``science``   a map (+ hypothesis) -> science reward and targets (.npz + .png)
- ``mission``   the main job: scout -> map -> risk -> plan -> rover, results table and figures

Errors in the input (malformed rows, unknown units, bad keys) are reported on stderr as
``lsrc <command>: error: ...`` naming the file and line, with exit status 2; no partial output
file is left behind.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np


class CLIError(Exception):
    """A user-facing error: printed without a traceback."""


def _positive(name: str) -> Callable[[str], float]:
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not (math.isfinite(value) and value > 0):
            raise argparse.ArgumentTypeError(f"{name} must be positive and finite, got {text!r}")
        return value

    return parse


def _npz_path(text: str) -> Path:
    p = Path(text)
    if p.suffix != ".npz":
        raise argparse.ArgumentTypeError(f"output must end in .npz, got {text!r}")
    return p


# --------------------------------------------------------------------------- estimate
def cmd_estimate(args: argparse.Namespace) -> int:
    from lsrc_env.sensing.estimator import estimate_penetration, read_traveler_trace
    from lsrc_env.sensing.footstep import TRAVELER_TOE

    area = args.toe_area_cm2 if args.toe_area_cm2 is not None else TRAVELER_TOE.area_cm2
    trace = read_traveler_trace(args.trace)
    est = estimate_penetration(trace.depth_m, trace.force_n, toe_area_cm2=area)
    out = {
        "trace": str(args.trace),
        "toe_area_cm2": area,
        "k_n_per_m": est.k_n_per_m,
        "alpha_ncm3": est.alpha_ncm3,
        "r2": est.r2,
        "n_points": est.n_points,
        "t_start_s": float(trace.t_s[est.i_start]),
        "t_end_s": float(trace.t_s[est.i_end]),
    }
    print(json.dumps(out))
    return 0


# --------------------------------------------------------------------------- map
def cmd_map(args: argparse.Namespace) -> int:
    from lsrc_env.mapping.maps import MapGrid, StrengthMapper
    from lsrc_env.mapping.plots import save_map_figure
    from lsrc_env.sensing.logs import read_measurement_log

    log = read_measurement_log(args.log, toe_area_cm2=args.toe_area_cm2)
    if args.extent is not None:
        xmin, xmax, ymin, ymax = args.extent
        if not (xmax > xmin and ymax > ymin):
            raise CLIError(f"--extent needs XMIN < XMAX and YMIN < YMAX, got {args.extent}")
    else:
        xmin, xmax, ymin, ymax = log.bounding_box()
        # A log along one line still needs a 2-D map: pad a degenerate box by one cell.
        if xmax - xmin < args.resolution:
            xmin, xmax = xmin - args.resolution, xmax + args.resolution
        if ymax - ymin < args.resolution:
            ymin, ymax = ymin - args.resolution, ymax + args.resolution
    grid = MapGrid.from_extent(xmin, xmax, ymin, ymax, args.resolution)
    prior = float(np.mean(log.alpha_ncm3)) if args.prior_mean is None else args.prior_mean
    mapper = StrengthMapper(grid, prior_mean=prior)
    r2 = log.r2 if log.has_r2 else None
    mapper.add_measurements(log.xy_m, log.alpha_ncm3, r2)
    png = args.out.with_suffix(".png")
    mapper.save_npz(args.out)
    save_map_figure(
        png, grid.x_m, grid.y_m, mapper.mean_map(), mapper.std_map(),
        fitness=mapper.fitness_map() if r2 is not None else None, points_xy=log.xy_m,
        title=f"{Path(args.log).name}: {len(log)} footsteps",
    )
    print(f"wrote {args.out} and {png} ({len(log)} measurements, grid {grid.shape[1]} x "
          f"{grid.shape[0]} at {args.resolution} m, prior mean {prior:.3f} N/cm^3)")
    return 0


# --------------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="lsrc", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)

    e = sub.add_parser("estimate", help="penetration resistance of one penetrometer trace")
    e.add_argument("--trace", required=True, type=Path, help="Traveler trace CSV")
    e.add_argument("--toe-area-cm2", type=_positive("--toe-area-cm2"), default=None,
                   help="toe contact area in cm^2 (default: Traveler's 1.266)")
    e.set_defaults(func=cmd_estimate)

    m = sub.add_parser("map", help="kriging maps from a measurement log")
    m.add_argument("--log", required=True, type=Path,
                   help="scout export (x,y,z,value,uncertainty,unit,source_name,unix_time) or "
                        "headered CSV x,y,alpha_ncm3[,r2]")
    m.add_argument("--toe-area-cm2", type=_positive("--toe-area-cm2"), default=8.6,
                   help="toe area for raw N/m slopes (default: Spirit's 8.6 cm^2)")
    m.add_argument("--extent", type=float, nargs=4, metavar=("XMIN", "XMAX", "YMIN", "YMAX"),
                   help="map extent in metres (default: the data's bounding box)")
    m.add_argument("--resolution", type=_positive("--resolution"), default=0.1,
                   help="map cell size in metres (default 0.1)")
    m.add_argument("--prior-mean", type=_positive("--prior-mean"), default=None,
                   help="GP prior mean in N/cm^3 (default: the mean of the data)")
    m.add_argument("--out", required=True, type=_npz_path, help="output MAP.npz (+ .png beside)")
    m.set_defaults(func=cmd_map)

    from lsrc_env import mission

    mission.register(sub)

    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from lsrc_env.config import ConfigError
    from lsrc_env.sensing.logs import LogFormatError

    try:
        return int(args.func(args) or 0)
    except (CLIError, LogFormatError, ConfigError, FileNotFoundError, ValueError) as err:
        msg = str(err) if not isinstance(err, FileNotFoundError) else (
            f"no such file: {err.filename}")
        print(f"lsrc {args.command}: error: {msg}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
