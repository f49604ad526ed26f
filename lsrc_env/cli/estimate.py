"""``lsrc estimate``: one penetrometer trace -> JSON with ``k_n_per_m``, ``alpha_ncm3``, ``r2``."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from lsrc_env.cli._args import (
    CLIError,
    positive,
)


def add_parser(sub) -> None:
    """Add ``lsrc estimate`` to the command line's sub-parsers."""
    e = sub.add_parser("estimate", help="penetration resistance of one penetrometer trace")
    e.add_argument("--trace", required=True, type=Path, help="Traveler trace CSV")
    e.add_argument("--toe-area-cm2", type=positive("--toe-area-cm2"), default=None,
                   help="toe contact area in cm^2 (default: Traveler's 1.266)")
    e.set_defaults(func=cmd_estimate)


def cmd_estimate(args: argparse.Namespace) -> int:
    """Print the penetration estimate of one Traveler trace as one JSON object."""
    from lsrc_env.sensing.estimator import estimate_penetration, read_traveler_trace
    from lsrc_env.sensing.footstep import TRAVELER_TOE

    # The trace format is Traveler's, so its toe is the default.
    area = TRAVELER_TOE.area_cm2 if args.toe_area_cm2 is None else args.toe_area_cm2
    trace = read_traveler_trace(args.trace)
    try:
        est = estimate_penetration(trace.depth_m, trace.force_n, toe_area_cm2=area)
    except ValueError as err:
        raise CLIError(f"{args.trace}: no penetration found: {err}") from None
    if not (math.isfinite(est.alpha_ncm3) and est.alpha_ncm3 > 0):
        raise CLIError(f"{args.trace}: the strength k / 100 / A is not a finite positive "
                       f"number with a {area:g} cm^2 toe (k = {est.k_n_per_m:g} N/m); check "
                       "--toe-area-cm2")
    out = {
        "trace": str(args.trace),
        "toe_area_cm2": area,
        "k_n_per_m": est.k_n_per_m,
        "alpha_ncm3": est.alpha_ncm3,
        "r2": est.r2 if math.isfinite(est.r2) else None,
        "n_points": est.n_points,
        "t_start_s": float(trace.t_s[est.i_start]),
        "t_end_s": float(trace.t_s[est.i_end]),
    }
    print(json.dumps(out, allow_nan=False))
    return 0
