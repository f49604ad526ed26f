"""Benchmark: potential-field variants, naive and grid planners on 28 scenes; planner timings.

Scene table. 14 layouts on the 10 m × 15 m map, each rasterised at 0.05 m and 0.25 m cells
(a cell is an obstacle when its centre lies in a shape), 28 scenes and 52 goals in all:

- a 1 m-radius disc at (5, 7.5), approached along y = 7.5 + offset from (1, ·) to (9, ·) at
  offsets 0, 0.2, 0.4, 0.6 and 0.8 m (the straight line crosses the disc every time);
- a U trap open toward the start (bottom wall at x = 6, arms at y = 6 and 9), (1, 7.6) to
  (9, 7.5);
- a wall 0.3 m thick across the map at y = 7.5 with a 1 m gap centred at x = 5, from
  (3, 2) to (7, 13) (the straight line runs through the gap);
- a goal 0.5 m from the disc's edge, (5, 6), approached head-on from (5, 1);
- six random fields (seeds 0-5) of 10 discs, centres uniform in [2, 8] × [3, 12] m, radii
  uniform in [0.4, 0.8] m, start (1, 1), 3 goals uniform in [1, 9] × [1, 14] m with at least
  0.3 m clearance from every disc (so no goal cell is an obstacle at either resolution).

Each planner variant plans every scene ``--scene-repeats`` times (the outcomes must repeat
exactly). Reported: scenes whose path enters an obstacle cell (the path's samples looked up
in the obstacle map), scenes whose path leaves the map, stalled scenes, goals reached, and
the median over scenes of each scene's median ``Path.planning_time_s``.

Timing table. The same map with 9 discs (seed 3, radii uniform in [0.5, 0.9] m, at least 1 m
clearance from the start and the goals), start (1, 1) in a corner, goals (8.5, 5), (1.5, 9.5),
(8, 13.5), at 40 × 60, 100 × 150 and 200 × 300 cells; the median over ``--repeats`` plans of
each planner, naive as the baseline, all in this run. The grid planner with a speed map reads
speed_mps = min(1, 0.2 + 0.8 d / 1 m), d the distance to the nearest obstacle cell.

Goal clearance. The default potential field driven head-on at a goal 0.1-0.9 m below the
disc, from 0.5-5 m further below: whether it reaches the goal (within its 0.25 m tolerance)
or stalls. The static balance point of attraction and repulsion lies 0.82 m from an
obstacle; a rover arriving at speed can coast past it.

Grid planner. The share of a plan's time spent in each stage (graph, Dijkstra, string
pulling, fillets, time parametrisation; timing layout), and the path around a 2 m square,
(1, 7.7) to (9, 7.3), against the analytic taut string over the square's corners: sharp,
filleted, and with one string-pulling pass only.

BLAS is pinned to one thread (``_harness.pin_threads``). Run:
``OMP_NUM_THREADS=1 .venv/bin/python benchmarks/planner_scenes.py [--per-scene]`` (about
80 s on 2 shared cores; ``--quick``, one plan per scene and two per timing cell, for about
30 s: the same outcomes, which are deterministic, and rougher timings).
The last line is ``RESULT paper_entered=<k>/28 default_entered=<k>/28
default_goals=<k>/52 grid_goals=<k>/52``.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from unittest import mock

import numpy as np
from scipy import ndimage

from _harness import Stopwatch, median, parse_args, pin_threads, ratio, result
from lsrc_env.planning import (
    GridPlanner,
    NaivePlanner,
    Path,
    Planner,
    PlanningMaps,
    PotentialFieldPlanner,
)
from lsrc_env.planning import grid as grid_module

WIDTH_M, HEIGHT_M = 10.0, 15.0
SCENE_RESOLUTIONS_M = (0.05, 0.25)
TIMING_RESOLUTIONS_M = (0.25, 0.1, 0.05)
GOAL_CLEARANCE_M = 0.3  # > half a 0.25 m cell's diagonal: a goal cell is never an obstacle
TIMING_CLEARANCE_M = 1.0
GRID_STAGES = {"_grid_graph": "graph", "dijkstra": "Dijkstra", "_taut": "string pulling",
               "_fillet_radii": "fillets", "time_parametrise": "timing"}
CLEARANCES_M = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)
APPROACHES_M = (5.0, 2.0, 1.0, 0.5)

PF = PotentialFieldPlanner
VARIANTS: tuple[tuple[str, Planner], ...] = (
    ("paper law (unbounded F_att, margin 0, edges off)",
     PF(saturate_attraction=False, margin_m=0.0, keep_in_map=False)),
    ("unbounded F_att, margin 0", PF(saturate_attraction=False, margin_m=0.0)),
    ("saturated F_att, margin 0", PF(margin_m=0.0)),
    ("saturated F_att, margin 0.25 m", PF(margin_m=0.25)),
    ("default: saturated F_att, margin 0.5 m", PF()),
    ("unbounded F_att, margin 0.5 m", PF(saturate_attraction=False)),
    ("default, edges off (keep_in_map=False)", PF(keep_in_map=False)),
    ("default, stall window 5 s", PF(stall_window_s=5.0)),
    ("default, stall window 20 s", PF(stall_window_s=20.0)),
    ("naive", NaivePlanner()),
    ("grid", GridPlanner()),
)
PAPER, DEFAULT, GRID = VARIANTS[0][0], VARIANTS[4][0], VARIANTS[-1][0]


@dataclass(frozen=True)
class Disc:
    """A disc of radius ``r_m`` centred at (``cx_m``, ``cy_m``)."""

    cx_m: float
    cy_m: float
    r_m: float

    def covers(self, gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
        return (gx - self.cx_m) ** 2 + (gy - self.cy_m) ** 2 <= self.r_m**2

    def clearance_m(self, xy: np.ndarray) -> np.ndarray:
        """Distance (...) from points (..., 2) [m] to the disc, negative inside."""
        return np.hypot(xy[..., 0] - self.cx_m, xy[..., 1] - self.cy_m) - self.r_m


@dataclass(frozen=True)
class Box:
    """An axis-aligned rectangle [m]."""

    xmin_m: float
    xmax_m: float
    ymin_m: float
    ymax_m: float

    def covers(self, gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
        return (gx >= self.xmin_m) & (gx <= self.xmax_m) & (gy >= self.ymin_m) & (gy <= self.ymax_m)


@dataclass(frozen=True)
class Layout:
    """Resolution-free scene: obstacle shapes, start (2,) and goals (k, 2) [m]."""

    name: str
    shapes: tuple[Disc | Box, ...]
    start_xy: tuple[float, float]
    goals_xy: tuple[tuple[float, float], ...]

    def maps(self, resolution_m: float, with_speed: bool = False) -> PlanningMaps:
        """Planning maps with cells of ``resolution_m``; optionally the distance speed map."""
        x_m = np.arange(0.0, WIDTH_M, resolution_m) + resolution_m / 2
        y_m = np.arange(0.0, HEIGHT_M, resolution_m) + resolution_m / 2
        gx, gy = np.meshgrid(x_m, y_m)
        obstacle = np.zeros(gx.shape, dtype=bool)
        for shape in self.shapes:
            obstacle |= shape.covers(gx, gy)
        speed_mps = None
        if with_speed:
            distance_m = ndimage.distance_transform_edt(~obstacle) * resolution_m
            speed_mps = np.minimum(1.0, 0.2 + 0.8 * distance_m)
        return PlanningMaps(x_m, y_m, obstacle, speed_mps=speed_mps)


def random_discs(rng: np.random.Generator, n: int, radius_m: tuple[float, float],
                 lo_xy: tuple[float, float], hi_xy: tuple[float, float]) -> list[Disc]:
    centres = rng.uniform(lo_xy, hi_xy, size=(n, 2))
    radii = rng.uniform(*radius_m, n)
    return [Disc(float(cx), float(cy), float(r)) for (cx, cy), r in zip(centres, radii)]


def clearance_m(discs: list[Disc], xy: np.ndarray) -> np.ndarray:
    """Distance (...) from points (..., 2) [m] to the nearest disc (inf without discs)."""
    return np.min([d.clearance_m(xy) for d in discs], axis=0, initial=np.inf)


def random_field(seed: int) -> Layout:
    rng = np.random.default_rng(seed)
    discs = random_discs(rng, 10, (0.4, 0.8), (2.0, 3.0), (8.0, 12.0))
    goals: list[tuple[float, float]] = []
    while len(goals) < 3:
        goal = rng.uniform((1.0, 1.0), (9.0, 14.0))
        if clearance_m(discs, goal) >= GOAL_CLEARANCE_M:
            goals.append((float(goal[0]), float(goal[1])))
    return Layout(f"blobs seed {seed}", tuple(discs), (1.0, 1.0), tuple(goals))


def scene_layouts() -> list[Layout]:
    """The 14 layouts of the scene table (see the module docstring)."""
    disc = Disc(5.0, 7.5, 1.0)
    layouts = [Layout(f"disc offset {dy:.1f} m", (disc,), (1.0, 7.5 + dy), ((9.0, 7.5 + dy),))
               for dy in (0.0, 0.2, 0.4, 0.6, 0.8)]
    u_trap = (Box(5.85, 6.15, 5.85, 9.15), Box(4.0, 6.15, 8.85, 9.15), Box(4.0, 6.15, 5.85, 6.15))
    layouts.append(Layout("U trap", u_trap, (1.0, 7.6), ((9.0, 7.5),)))
    wall = (Box(0.0, 4.5, 7.35, 7.65), Box(5.5, WIDTH_M, 7.35, 7.65))
    layouts.append(Layout("1 m gap in a wall", wall, (3.0, 2.0), ((7.0, 13.0),)))
    layouts.append(Layout("goal 0.5 m from a disc", (disc,), (5.0, 1.0), ((5.0, 6.0),)))
    layouts += [random_field(seed) for seed in range(6)]
    return layouts


def timing_layout() -> Layout:
    """9 discs kept clear of the start and the goals (rejection sampling, seed 3)."""
    start, goals = (1.0, 1.0), ((8.5, 5.0), (1.5, 9.5), (8.0, 13.5))
    keep = np.array([start, *goals])
    rng = np.random.default_rng(3)
    discs: list[Disc] = []
    while len(discs) < 9:
        (disc,) = random_discs(rng, 1, (0.5, 0.9), (1.0, 1.0), (9.0, 14.0))
        if np.all(disc.clearance_m(keep) >= TIMING_CLEARANCE_M):
            discs.append(disc)
    return Layout("timing", tuple(discs), start, goals)


@dataclass(frozen=True)
class Outcome:
    entered: bool
    left_map: bool
    stalled: bool
    goals_reached: int
    goals_total: int
    planning_time_s: float


def outcome(path: Path, maps: PlanningMaps) -> Outcome:
    return Outcome(entered=bool(maps.sample(maps.obstacle, path.xy).any()),
                   left_map=not bool(maps.contains(path.xy).all()), stalled=path.stalled,
                   goals_reached=path.goals_reached, goals_total=path.goals_total,
                   planning_time_s=path.planning_time_s)


def plan(planner: Planner, layout: Layout, maps: PlanningMaps) -> Path:
    return planner.plan(np.array(layout.start_xy), np.array(layout.goals_xy), maps)


def scene_table(repeats: int, per_scene: bool) -> dict[str, list[Outcome]]:
    """Plan every scene with every variant ``repeats`` times; print the table.

    Returns each variant's outcomes in scene order, the plan time the median over repeats.
    """
    scenes = [(f"{layout.name} @ {res:g} m", layout, layout.maps(res))
              for res in SCENE_RESOLUTIONS_M for layout in scene_layouts()]
    results = {}
    for name, planner in VARIANTS:
        outs = []
        for _, layout, maps in scenes:
            runs = [outcome(plan(planner, layout, maps), maps) for _ in range(repeats)]
            if any(dataclasses.replace(r, planning_time_s=0.0)
                   != dataclasses.replace(runs[0], planning_time_s=0.0) for r in runs):
                raise SystemExit(f"{name} is not deterministic on {layout.name}")
            outs.append(dataclasses.replace(
                runs[0], planning_time_s=median(r.planning_time_s for r in runs)))
        results[name] = outs
    n, goals = len(scenes), sum(len(layout.goals_xy) for _, layout, _ in scenes)
    print(f"{n} scenes, {goals} goals; plan time: median over scenes of the median of "
          f"{repeats} plans")
    print(f"{'planner':<50} {'entered':>8} {'left map':>8} {'stalled':>8} {'goals':>7} "
          f"{'median plan':>11}")
    for name, outs in results.items():
        counts = " ".join(f"{sum(getattr(o, key) for o in outs):>5}/{n}"
                          for key in ("entered", "left_map", "stalled"))
        reached = sum(o.goals_reached for o in outs)
        median_ms = 1e3 * median(o.planning_time_s for o in outs)
        print(f"{name:<50} {counts} {reached:>4}/{goals} {median_ms:>8.1f} ms")
    if per_scene:
        print("\nper scene: goals reached, E = entered an obstacle, L = left the map, "
              "S = stalled; columns in the order of the table above")
        for i, (label, _, _) in enumerate(scenes):
            cells = []
            for outs in results.values():
                o = outs[i]
                flags = "E" * o.entered + "L" * o.left_map + "S" * o.stalled
                cells.append(f"{o.goals_reached}/{o.goals_total}{flags:<3}")
            print(f"{label:<32} " + " ".join(cells))
    return results


def timed(fn: Callable, spent_s: list[float]) -> Callable:
    """``fn`` that adds its wall time to ``spent_s[0]`` on every call."""
    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            spent_s[0] += time.perf_counter() - t0
    return wrapper


def grid_time_split(layout: Layout, maps: PlanningMaps) -> dict[str, float]:
    """Shares of one default grid plan's time spent in each of ``GRID_STAGES`` (functions of
    ``lsrc_env.planning.grid``, wrapped with timers for this plan), and the rest."""
    spent = {name: [0.0] for name in GRID_STAGES}
    with contextlib.ExitStack() as stack:
        for name, acc in spent.items():
            stack.enter_context(mock.patch.object(
                grid_module, name, timed(getattr(grid_module, name), acc)))
        total_s = plan(GridPlanner(), layout, maps).planning_time_s
    shares = {label: spent[name][0] / total_s for name, label in GRID_STAGES.items()}
    shares["rest"] = 1.0 - sum(shares.values())  # obstacle polygons, cost map, checks
    return shares


def timing_table(repeats: int) -> None:
    """Median plan time of each planner on the timing layout at three resolutions; print."""
    layout = timing_layout()
    planners = (("naive", NaivePlanner(), False), ("potential field", PF(), False),
                ("grid", GridPlanner(), False),
                ("grid + speed map", GridPlanner(use_speed_map=True), True))
    print(f"\ntimings: {len(layout.shapes)} discs, start {layout.start_xy}, goals "
          f"{list(layout.goals_xy)}; median of {repeats} plans [ms] (ratio to naive)")
    print(f"{'cells':<20} {'obstacles':>14} " + " ".join(f"{p[0]:>20}" for p in planners)
          + "   potential-field path")
    splits = []
    for res in TIMING_RESOLUTIONS_M:
        maps = {False: layout.maps(res), True: layout.maps(res, with_speed=True)}
        times, paths = [], []
        for _, planner, with_speed in planners:
            runs = [plan(planner, layout, maps[with_speed]) for _ in range(repeats)]
            times.append([p.planning_time_s for p in runs])
            paths.append(runs[0])
        ny, nx = maps[False].shape
        pf, pf_s = paths[1], median(times[1])
        cells = " ".join(f"{1e3 * median(t):>10.1f} ({ratio(t, times[0]):>5.0f}x)"
                         for t in times)
        print(f"{f'{nx} x {ny} ({res:g} m)':<20} {pf.info['n_obstacles']:>3} "
              f"({100 * maps[False].obstacle.mean():>4.1f}% cells) "
              f"{cells}   {pf.duration_s:.1f} s of motion, {pf.goals_reached}/"
              f"{pf.goals_total} goals, {pf.info['reason']}, "
              f"{1e6 * pf_s / len(pf.t_s):.0f} us/step")
        splits.append((f"{nx} x {ny}", grid_time_split(layout, maps[False])))
    print("\ngrid plan time by stage (one default plan each)")
    print(f"{'cells':<12}" + "".join(f"{label:>16}" for label in splits[0][1]))
    for cells_label, shares in splits:
        print(f"{cells_label:<12}" + "".join(f"{100 * v:>15.0f}%" for v in shares.values()))


def taut_string_table() -> None:
    """Grid path around a 2 m square against the analytic taut string (0.05 m cells)."""
    square = Box(4.0, 6.0, 6.5, 8.5)
    layout = Layout("square", (square,), (1.0, 7.7), ((9.0, 7.3),))
    maps = layout.maps(0.05)
    start, goal = layout.start_xy, layout.goals_xy[0]
    analytic_m = min(math.dist(start, (square.xmin_m, y)) + square.xmax_m - square.xmin_m
                     + math.dist((square.xmax_m, y), goal) for y in (square.ymin_m, square.ymax_m))
    print(f"\ngrid planner around a 2 m square, {start} to {goal}: analytic taut string "
          f"{analytic_m:.3f} m")
    sharp = plan(GridPlanner(max_fillet_radius_m=0.0), layout, maps).length_m()
    filleted = plan(GridPlanner(), layout, maps).length_m()
    with mock.patch.object(grid_module, "_TAUT_PASSES", 0):
        single = plan(GridPlanner(max_fillet_radius_m=0.0), layout, maps).length_m()
    for name, length_m in (("taut (4 passes), sharp corners", sharp),
                           ("taut (4 passes), filleted", filleted),
                           ("one string-pulling pass, sharp corners", single)):
        print(f"  {name:<40} {length_m:.3f} m  ({100 * (length_m / analytic_m - 1):+.2f} %)")


def clearance_table() -> None:
    """Default potential field toward a goal below the 1 m disc, head-on, at several
    clearances and approach lengths (0.05 m cells); print what became of each plan."""
    disc, clearances_m = Disc(5.0, 7.5, 1.0), CLEARANCES_M
    print("\ngoal clearance: default potential field, goal (5, 6.5 - c) below the disc at "
          "(5, 7.5), r = 1 m, start straight below it (0.05 m cells)")
    print(f"{'start below the goal':<22}" + "".join(f"{f'c={c:g} m':>9}" for c in clearances_m))
    for approach_m in APPROACHES_M:
        cells = []
        for c in clearances_m:
            goal_y = disc.cy_m - disc.r_m - c
            layout = Layout("clearance", (disc,), (disc.cx_m, goal_y - approach_m),
                            ((disc.cx_m, goal_y),))
            maps = layout.maps(0.05)
            o = outcome(plan(PF(), layout, maps), maps)
            cells.append("entered" if o.entered else "reached" if o.goals_reached else
                         "stalled" if o.stalled else "no")
        print(f"{f'{approach_m:g} m':<22}" + "".join(f"{c:>9}" for c in cells))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5,
                        help="plans per planner and grid in the timing table (median; default 5)")
    parser.add_argument("--scene-repeats", type=int, default=3,
                        help="plans per planner and scene in the scene table (median; outcomes "
                             "must repeat exactly; default 3)")
    parser.add_argument("--per-scene", action="store_true",
                        help="also print every scene's outcome for every planner")
    args = parse_args(parser, quick={"scene_repeats": 1, "repeats": 2})
    if min(args.repeats, args.scene_repeats) < 1:
        parser.error("--repeats and --scene-repeats must be >= 1")
    pin_threads(1)
    with Stopwatch() as sw:
        results = scene_table(args.scene_repeats, args.per_scene)
        timing_table(args.repeats)
        clearance_table()
        taut_string_table()
    print(f"\nwall time {sw.wall_s:.0f} s")

    def entered(name: str) -> str:
        return f"{sum(o.entered for o in results[name])}/{len(results[name])}"

    def goals(name: str) -> str:
        outs = results[name]
        return f"{sum(o.goals_reached for o in outs)}/{sum(o.goals_total for o in outs)}"

    result(paper_entered=entered(PAPER), default_entered=entered(DEFAULT),
           default_goals=goals(DEFAULT), grid_goals=goals(GRID))


if __name__ == "__main__":
    main()
