"""The ``lsrc`` command line.

Sub-commands (``lsrc <command> --help`` for each):

- ``estimate``  one penetrometer trace -> JSON with ``k_n_per_m``, ``alpha_ncm3``, ``r2``
- ``map``       a measurement log -> strength / uncertainty / fitness maps (.npz + .png)
- ``risk``      a map -> a rover's slip, speed, P(stuck), obstacles (.npz + .png)
- ``sweep``     a map -> high-risk area versus payload for one or more rovers (.csv + .png)
- ``science``   a map (+ hypothesis) -> science reward and targets (.npz + .png)
- ``mission``   the main job: scout -> map -> risk -> plan -> rover, results table and figures
- ``evaluate``  scout policies (learned, boustrophedon, random) on held-out fields
- ``bench``     ``lsrc bench planners``: planner x rover x scenario x seed sweeps (local or Ray)

Errors in the input (malformed rows, unknown units, a missing toe area, bad keys or values)
are reported on stderr as ``lsrc <command>: error: ...`` naming the file and line, with exit
status 2. A command's output files appear together or not at all: they are written under
temporary names beside their destinations and renamed only when every one is complete.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import os
import sys
import tempfile
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import numpy as np

#: Largest GP problem ``lsrc map`` builds: measurements × grid cells. The update keeps an
#: (n, G) float64 matrix per GP (two GPs with R²), so this bounds memory to ~0.8 GB.
MAX_GP_ENTRIES = 50_000_000


class CLIError(Exception):
    """A user-facing error: printed without a traceback."""


# --------------------------------------------------------------------------- argument types
def _number(name: str, allowed: str, ok: Callable[[float], bool]) -> Callable[[str], float]:
    """argparse type: a finite float for which ``ok`` holds (``allowed`` says which)."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not (math.isfinite(value) and ok(value)):
            raise argparse.ArgumentTypeError(f"{name} must be {allowed}, got {text!r}")
        return value

    return parse


def _positive(name: str) -> Callable[[str], float]:
    return _number(name, "a positive finite number", lambda v: v > 0)


def _non_negative(name: str) -> Callable[[str], float]:
    return _number(name, "a finite number >= 0", lambda v: v >= 0)


def integer_at_least(name: str, minimum: int = 0) -> Callable[[str], int]:
    """argparse type: an integer >= ``minimum``; the error names the option."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{name} must be >= {minimum}, got {text!r}")
        return value

    return parse


def _out_path(suffix: str) -> Callable[[str], Path]:
    """argparse type: an output file ending in ``suffix`` inside an existing folder."""
    def parse(text: str) -> Path:
        path = Path(text)
        if path.suffix != suffix:
            raise argparse.ArgumentTypeError(f"output must end in {suffix}, got {text!r}")
        if not path.parent.is_dir():
            raise argparse.ArgumentTypeError(f"output folder {str(path.parent)!r} does not "
                                             "exist")
        return path

    return parse


# --------------------------------------------------------------------------- output files
@contextmanager
def _staged(*destinations: Path) -> Iterator[tuple[Path, ...]]:
    """Temporary files beside ``destinations``, renamed onto them only if the block succeeds.

    On any failure inside the block (also after some outputs are complete) every temporary
    file is removed and existing files at the destinations are left untouched.

    Yields:
        One temporary path per destination, in the same folder (so the rename is atomic).
    """
    staged: list[Path] = []
    try:
        for dest in destinations:
            fd, tmp = tempfile.mkstemp(dir=dest.parent, prefix=f".{dest.name}.", suffix=".tmp")
            os.close(fd)
            staged.append(Path(tmp))
        yield tuple(staged)
        from lsrc_env.mapping.maps import default_file_mode

        mode = default_file_mode()  # mkstemp makes owner-only files
        for tmp, dest in zip(staged, destinations):
            os.chmod(tmp, mode)
            os.replace(tmp, dest)
    finally:
        for tmp in staged:
            tmp.unlink(missing_ok=True)


def _save_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    # A file handle, because np.savez appends ".npz" to a path that lacks it.
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


def _read_strength_map(path: Path) -> dict[str, np.ndarray]:
    """``x``, ``y``, ``mean``, ``std`` and, if present, ``fitness`` of a strength-map npz.

    Any npz with these keys works (``lsrc map`` writes them): ``mean`` finite [N/cm³],
    ``std`` finite and >= 0 [N/cm³], ``fitness`` in [0, 1].
    """
    from lsrc_env.mapping.maps import MapFileError, read_map_arrays

    arrays = read_map_arrays(path, ("mean", "std"), ("fitness",))
    checks = {"mean": ("finite", np.isfinite(arrays["mean"])),
              "std": ("finite and >= 0", arrays["std"] >= 0)}
    if "fitness" in arrays:
        checks["fitness"] = ("in [0, 1]", (arrays["fitness"] >= 0) & (arrays["fitness"] <= 1))
    for key, (allowed, ok) in checks.items():
        if not np.all(ok):
            raise MapFileError(f"{path}: key {key!r} must be {allowed} everywhere")
    return arrays


def _cell_area_m2(x_m: np.ndarray, y_m: np.ndarray) -> float:
    """Area of one map cell [m²] (an axis of one cell counts as 1 m wide)."""
    dx = float(x_m[1] - x_m[0]) if x_m.size > 1 else 1.0
    dy = float(y_m[1] - y_m[0]) if y_m.size > 1 else 1.0
    return dx * dy


# --------------------------------------------------------------------------- estimate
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


# --------------------------------------------------------------------------- map
def _map_extent(extent: list[float] | None, bbox: tuple[float, float, float, float],
                resolution_m: float) -> tuple[float, float, float, float]:
    """``--extent`` checked, or the data's bounding box.

    An axis along which the data spread less than one cell gets three cells centred on
    the data, so a single footstep or a straight transect still makes a 2-D map.
    """
    if extent is not None:
        xmin, xmax, ymin, ymax = extent
        if not (all(math.isfinite(v) for v in extent) and xmin < xmax and ymin < ymax):
            raise CLIError(f"--extent needs finite XMIN < XMAX and YMIN < YMAX, got "
                           f"{' '.join(f'{v:g}' for v in extent)}")
        return xmin, xmax, ymin, ymax
    out = []
    for lo, hi in (bbox[:2], bbox[2:]):
        if hi - lo < resolution_m:
            mid = 0.5 * (lo + hi)
            lo, hi = mid - 1.5 * resolution_m, mid + 1.5 * resolution_m
        out += [lo, hi]
    return out[0], out[1], out[2], out[3]


def cmd_map(args: argparse.Namespace) -> int:
    """Krige a measurement log into MAP.npz (x, y, mean, std[, fitness], gp_* settings) and
    MAP.png; optionally with R²-weighted footstep noise and fitted GP hyperparameters."""
    from lsrc_env.mapping.hyperparameters import MAX_FIT_POINTS, fit_hyperparameters
    from lsrc_env.mapping.maps import MapGrid, StrengthMapper, r2_noise_scale
    from lsrc_env.mapping.plots import save_map_figure
    from lsrc_env.sensing.logs import read_measurement_log

    log = read_measurement_log(args.log, toe_area_cm2=args.toe_area_cm2)
    if args.noise_from_r2 and not log.has_r2:
        raise CLIError(f"--noise-from-r2 needs R^2 values; {args.log} has none")
    if args.fit_hyperparameters and len(log) < 2:
        raise CLIError(f"--fit-hyperparameters needs at least 2 measurements; {args.log} has "
                       f"{len(log)}")
    xmin, xmax, ymin, ymax = _map_extent(args.extent, log.bounding_box(), args.resolution)
    # Checked before the grid exists: building a too-large grid is already the problem.
    nx, ny = (max(1, round(width / args.resolution)) for width in (xmax - xmin, ymax - ymin))
    if nx * ny * len(log) > MAX_GP_ENTRIES:
        raise CLIError(f"{nx} x {ny} cells for {len(log)} measurements is too large (cells x "
                       f"measurements > {MAX_GP_ENTRIES:.0e}); use a coarser --resolution or "
                       "a smaller --extent")
    grid = MapGrid.from_extent(xmin, xmax, ymin, ymax, args.resolution)
    prior = float(np.mean(log.alpha_ncm3)) if args.prior_mean is None else args.prior_mean
    fit = None
    if args.fit_hyperparameters:
        # Fitted before the maps are built: StrengthMapper.fit_hyperparameters would build
        # them twice. Above MAX_FIT_POINTS a seeded random subset is fitted (O(n³)).
        fit = fit_hyperparameters(
            log.xy_m, log.alpha_ncm3, prior_mean=prior, n_restarts=args.fit_restarts,
            noise_scale=r2_noise_scale(log.r2) if args.noise_from_r2 else None,
            subsample=True, max_points=MAX_FIT_POINTS)
        mapper = StrengthMapper(grid, *fit.fitted.as_tuple(), prior_mean=prior,
                                noise_from_r2=args.noise_from_r2)
        mapper.hyperparameter_fit = fit
    else:
        mapper = StrengthMapper(grid, prior_mean=prior, noise_from_r2=args.noise_from_r2)
    mapper.add_measurements(log.xy_m, log.alpha_ncm3, log.r2)
    png = args.out.with_suffix(".png")
    with _staged(args.out, png) as (npz_tmp, png_tmp):
        mapper.save_npz(npz_tmp)
        save_map_figure(png_tmp, grid.x_m, grid.y_m, mapper.mean_map(), mapper.std_map(),
                        fitness=mapper.fitness_map() if log.has_r2 else None,
                        points_xy=log.xy_m, title=f"{args.log.name}: {len(log)} footsteps")
    conversion = ("" if log.toe_area_cm2 is None
                  else f", slopes converted with a {log.toe_area_cm2:g} cm^2 toe")
    fitness = (f", fitness from {int(np.isfinite(log.r2).sum())} R^2 values" if log.has_r2
               else ", no R^2 (no fitness map)")
    print(f"wrote {args.out} and {png}: {len(log)} measurements ({log.kind} log{conversion}"
          f"{fitness}); grid {grid.shape[1]} x {grid.shape[0]} cells over x {xmin:g}..{xmax:g}"
          f" m, y {ymin:g}..{ymax:g} m; prior mean {prior:.3f} N/cm^3")
    if args.noise_from_r2:
        print(f"footstep noise weighted by R^2: noise_var / max(R^2, {mapper.r2_noise_floor:g})"
              " (unknown R^2: noise_var)")
    if fit is not None:
        print(f"GP hyperparameters fitted by maximum marginal likelihood: {fit.summary()}")
    return 0


# --------------------------------------------------------------------------- risk
def cmd_risk(args: argparse.Namespace) -> int:
    """A rover's risk maps (slip, speed, P(stuck), obstacle[, torque]) as RISK.npz + .png."""
    from lsrc_env.risk import get_rover, risk_maps
    from lsrc_env.risk.plots import save_risk_figure

    m = _read_strength_map(args.map)
    rover = get_rover(args.rover, args.payload_kg)
    risk = risk_maps(m["mean"], m["std"], rover, threshold=args.threshold)
    arrays = {"x": m["x"], "y": m["y"], "slip": risk.slip, "speed_mps": risk.speed_mps,
              "p_stuck": risk.p_stuck, "obstacle": risk.obstacle.astype(bool),
              "rover": np.array(args.rover), "payload_kg": np.array(args.payload_kg),
              "threshold": np.array(args.threshold),
              "critical_alpha_ncm3": np.array(risk.critical_alpha_ncm3)}
    if risk.torque_nm is not None:
        arrays["torque_nm"] = risk.torque_nm
    png = args.out.with_suffix(".png")
    with _staged(args.out, png) as (npz_tmp, png_tmp):
        _save_npz(npz_tmp, arrays)
        save_risk_figure(png_tmp, m["x"], m["y"], risk,
                         title=f"{args.map.name}: {args.rover} + {args.payload_kg:g} kg, "
                               f"α* = {risk.critical_alpha_ncm3:.3g} N/cm³")
    area_m2 = float(risk.obstacle.sum()) * _cell_area_m2(m["x"], m["y"])
    torque = ("" if risk.torque_nm is None
              else f", max axle torque {float(np.max(risk.torque_nm)):.1f} N m")
    print(f"wrote {args.out} and {png}: {args.rover} with {args.payload_kg:g} kg payload, "
          f"critical strength {risk.critical_alpha_ncm3:.3f} N/cm^3; obstacles (P(stuck) > "
          f"{args.threshold:g}) on {100 * risk.obstacle.mean():.1f} % of the map "
          f"({area_m2:.2f} m^2); slip median {float(np.median(risk.slip)):.3f}{torque}")
    return 0


# --------------------------------------------------------------------------- sweep
SWEEP_COLUMNS = ("rover", "payload_kg", "critical_alpha_ncm3", "risk_area_fraction",
                 "risk_area_m2")


def cmd_sweep(args: argparse.Namespace) -> int:
    """High-risk area versus payload on a map's mean strength: SWEEP.csv + SWEEP.png."""
    from lsrc_env.risk import get_rover, payload_sweep
    from lsrc_env.risk.plots import save_payload_sweep_figure

    m = _read_strength_map(args.map)
    payloads = np.unique(np.asarray(args.payload_kg, dtype=float))
    rovers = list(dict.fromkeys(args.rover))
    map_area_m2 = m["mean"].size * _cell_area_m2(m["x"], m["y"])
    sweeps = {name: payload_sweep(m["mean"], name, payloads, slip_threshold=args.slip_threshold)
              for name in rovers}
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(SWEEP_COLUMNS)
    for name, (kg, fraction) in sweeps.items():
        for p, f in zip(kg, fraction):
            crit = get_rover(name, float(p)).critical_alpha_ncm3
            w.writerow([name, repr(float(p)), repr(crit), repr(float(f)),
                        repr(float(f) * map_area_m2)])
    png = args.out.with_suffix(".png")
    rule = ("immobilised" if args.slip_threshold is None
            else f"immobilised or slip > {args.slip_threshold:g}")
    with _staged(args.out, png) as (csv_tmp, png_tmp):
        csv_tmp.write_text(buf.getvalue(), encoding="utf-8")
        save_payload_sweep_figure(png_tmp, sweeps,
                                  title=f"{args.map.name}: high-risk area ({rule}) vs payload")
    print(f"wrote {args.out} and {png}: {', '.join(rovers)} at {payloads.size} payloads "
          f"({payloads[0]:g}-{payloads[-1]:g} kg), high-risk = {rule} at the map's mean")
    for name, (_kg, fraction) in sweeps.items():
        print(f"  {name}: {' '.join(f'{100 * f:.1f}%' for f in fraction)}")
    return 0


# --------------------------------------------------------------------------- science
def _save_science_figure(path: Path, x_m: np.ndarray, y_m: np.ndarray, reward: np.ndarray,
                         targets_xy: np.ndarray, title: str) -> None:
    """PNG of the reward map (cells, metres) with the targets numbered best first."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from lsrc_env.mapping.maps import MapGrid, atomic_write

    fig = Figure(figsize=(5.5, 4.6), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    extent = MapGrid(x_m, y_m).extent
    image = ax.imshow(reward, origin="lower", extent=extent, cmap="cividis",
                      interpolation="nearest")
    fig.colorbar(image, ax=ax, label="science reward [-]", shrink=0.85)
    ax.plot(targets_xy[:, 0], targets_xy[:, 1], "*", ms=13, color="gold", mec="k", mew=0.6)
    centre_x, centre_y = 0.5 * (extent[0] + extent[1]), 0.5 * (extent[2] + extent[3])
    for rank, (tx, ty) in enumerate(targets_xy, start=1):
        # Label towards the middle of the map so targets at its edge keep their number.
        right, up = tx <= centre_x, ty <= centre_y
        ax.annotate(str(rank), (tx, ty), xytext=(6 if right else -6, 6 if up else -6),
                    textcoords="offset points", ha="left" if right else "right",
                    va="bottom" if up else "top", color="white", fontweight="bold")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=120))


def cmd_science(args: argparse.Namespace) -> int:
    """Science reward map and targets: SCI.npz (x, y, reward, targets, ...) + SCI.png."""
    from lsrc_env.mapping.maps import MapFileError, read_map_arrays
    from lsrc_env.science import load_hypothesis_npz, science_reward, select_targets

    m = _read_strength_map(args.map)
    hypothesis = hypothesis_std = None
    if args.hypothesis is not None:
        hypothesis, hypothesis_std = load_hypothesis_npz(args.hypothesis).on_grid(m["x"],
                                                                                  m["y"])
    reward = science_reward(m["mean"], m["std"], fitness=m.get("fitness"),
                            hypothesis=hypothesis, hypothesis_std=hypothesis_std)
    mask = None
    if args.risk is not None:
        risk = read_map_arrays(args.risk, ("obstacle",))
        if not (np.array_equal(risk["x"], m["x"]) and np.array_equal(risk["y"], m["y"])):
            raise MapFileError(f"{args.risk}: its grid (x, y) differs from {args.map}'s; make "
                               "it with lsrc risk --map " + str(args.map))
        mask = risk["obstacle"] == 0
    targets = select_targets(reward, m["x"], m["y"], args.n_targets, args.min_spacing_m, mask)
    iy = np.searchsorted(m["y"], targets[:, 1])
    ix = np.searchsorted(m["x"], targets[:, 0])
    arrays = {"x": m["x"], "y": m["y"], "reward": reward, "targets": targets,
              "target_reward": reward[iy, ix]}
    terms = ["information"] + (["fitness"] if "fitness" in m else []) + (
        ["discrepancy"] if hypothesis is not None else [])
    png = args.out.with_suffix(".png")
    with _staged(args.out, png) as (npz_tmp, png_tmp):
        _save_npz(npz_tmp, arrays)
        _save_science_figure(png_tmp, m["x"], m["y"], reward, targets,
                             title=f"{args.map.name}: science reward ({', '.join(terms)})")
    listed = "; ".join(f"({tx:.2f}, {ty:.2f}) reward {r:.3f}"
                       for (tx, ty), r in zip(targets, arrays["target_reward"]))
    print(f"wrote {args.out} and {png}: reward from {', '.join(terms)}; {len(targets)} "
          f"target(s) [m]: {listed or 'none'}")
    return 0


# --------------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    """The ``lsrc`` argument parser with every sub-command."""
    from lsrc_env.risk.maps import ROVER_PRESETS

    p = argparse.ArgumentParser(prog="lsrc", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)

    e = sub.add_parser("estimate", help="penetration resistance of one penetrometer trace")
    e.add_argument("--trace", required=True, type=Path, help="Traveler trace CSV")
    e.add_argument("--toe-area-cm2", type=_positive("--toe-area-cm2"), default=None,
                   help="toe contact area in cm^2 (default: Traveler's 1.266)")
    e.set_defaults(func=cmd_estimate)

    from lsrc_env.mapping.hyperparameters import MAX_FIT_POINTS

    m = sub.add_parser("map", help="kriging maps from a measurement log")
    m.add_argument("--log", required=True, type=Path,
                   help="scout export (x,y,z,value,uncertainty,unit,source_name,unix_time) or "
                        "headered CSV x,y,alpha_ncm3[,r2]")
    m.add_argument("--toe-area-cm2", type=_positive("--toe-area-cm2"), default=None,
                   help="toe area for raw N/m slopes (default for scout exports: Spirit's "
                        "8.6 cm^2; required for a headered k_n_per_m column)")
    m.add_argument("--extent", type=float, nargs=4, metavar=("XMIN", "XMAX", "YMIN", "YMAX"),
                   help="map extent in metres (default: the data's bounding box)")
    m.add_argument("--resolution", type=_positive("--resolution"), default=0.1,
                   help="map cell size in metres (default 0.1)")
    m.add_argument("--prior-mean", type=_positive("--prior-mean"), default=None,
                   help="GP prior mean in N/cm^3 (default: the mean of the data)")
    m.add_argument("--noise-from-r2", action="store_true",
                   help="weight each footstep's noise variance by its fit: noise_var / "
                        "max(R^2, 0.1) (default: the same noise for every footstep)")
    m.add_argument("--fit-hyperparameters", action="store_true",
                   help="fit the GP length scale, signal and noise variance to the log by "
                        "maximum marginal likelihood (default: the paper's 0.5 m, 5, 0.2); "
                        f"above {MAX_FIT_POINTS} footsteps a random subset is fitted")
    m.add_argument("--fit-restarts", type=integer_at_least("--fit-restarts"), default=3,
                   help="optimiser restarts of --fit-hyperparameters besides the start from "
                        "the paper's values (default 3)")
    m.add_argument("--out", required=True, type=_out_path(".npz"),
                   help="output MAP.npz (+ MAP.png beside it)")
    m.set_defaults(func=cmd_map)

    r = sub.add_parser("risk", help="a rover's traversal-risk maps from a strength map")
    r.add_argument("--map", required=True, type=Path, help="MAP.npz with x, y, mean, std")
    r.add_argument("--rover", required=True, choices=list(ROVER_PRESETS))
    r.add_argument("--payload-kg", type=_non_negative("--payload-kg"), default=0.0,
                   help="payload in kg (default 0)")
    r.add_argument("--threshold", default=0.5,
                   type=_number("--threshold", "in [0, 1]", lambda v: 0 <= v <= 1),
                   help="P(stuck) above which a cell is an obstacle (default 0.5)")
    r.add_argument("--out", required=True, type=_out_path(".npz"),
                   help="output RISK.npz (+ RISK.png beside it)")
    r.set_defaults(func=cmd_risk)

    s = sub.add_parser("sweep", help="high-risk area versus payload (payload sweep)")
    s.add_argument("--map", required=True, type=Path, help="MAP.npz with x, y, mean, std")
    s.add_argument("--rover", nargs="+", choices=list(ROVER_PRESETS),
                   default=["rhex", "wheeled"], help="rovers (default: rhex wheeled)")
    s.add_argument("--payload-kg", nargs="+", type=_non_negative("--payload-kg"),
                   default=[float(kg) for kg in range(0, 101, 10)],
                   help="payloads in kg (default 0 10 ... 100)")
    s.add_argument("--slip-threshold", default=None,
                   type=_number("--slip-threshold", "in [0, 1)", lambda v: 0 <= v < 1),
                   help="also count cells whose slip exceeds this (default: only "
                        "immobilised cells)")
    s.add_argument("--out", required=True, type=_out_path(".csv"),
                   help="output SWEEP.csv (+ SWEEP.png beside it)")
    s.set_defaults(func=cmd_sweep)

    c = sub.add_parser("science", help="science reward map and targets")
    c.add_argument("--map", required=True, type=Path,
                   help="MAP.npz with x, y, mean, std[, fitness]")
    c.add_argument("--hypothesis", type=Path, default=None,
                   help="hypothesis npz: x, y, mean[, std] in the map's units (N/cm^3)")
    c.add_argument("--risk", type=Path, default=None,
                   help="RISK.npz of the same map: no targets on its obstacles")
    c.add_argument("--n-targets", type=integer_at_least("--n-targets"), default=3,
                   help="number of targets (default 3)")
    c.add_argument("--min-spacing-m", type=_non_negative("--min-spacing-m"), default=1.0,
                   help="minimum distance between targets in metres (default 1.0)")
    c.add_argument("--out", required=True, type=_out_path(".npz"),
                   help="output SCI.npz (+ SCI.png beside it)")
    c.set_defaults(func=cmd_science)

    from lsrc_env import bench, mission
    from lsrc_env.training import evaluate

    mission.register(sub)
    evaluate.register(sub)
    bench.register(sub)

    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``lsrc`` with ``argv`` (default: ``sys.argv[1:]``) and return the exit status.

    Usage errors and input errors return 2 after printing ``lsrc <command>: error: ...`` on
    stderr; ``--help`` returns 0.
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
        msg = f"no such file: {err.filename}"
    except (CLIError, ValueError, OSError) as err:
        msg = str(err)
    print(f"lsrc {args.command}: error: {msg}", file=sys.stderr)
    return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
