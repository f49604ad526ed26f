"""The paper's Chrono twin (Fig. 4C-E) in the environment, on the terramechanics truth.

``scout_rover_v0`` with the shipped ``ames_chrono`` config (the 12 m x 18 m twin of the Ames
testbed: every 1 m cell of Table A.1 a uniform 3 m x 3 m cell; ``truth.model:
terramechanics``), the RHex rover (27.4 kg) with a payload:

- (C) 80 kg and (D) 40 kg, driven at full command straight east along the row
  y = 3-6 m (Ames y = 1-2 m: tamped 4.93 -> raked 1.04 -> sifted 0.30 -> 0.28 N/cm³), the
  one row whose strength falls cell by cell, as the paper's "across high-, medium-, and
  low-strength regions" describes; the row y = 0-3 m (4.17 -> 1.16 -> 0.31 -> 0.74) and a
  60 kg run are printed beside it. Constant commands through ``env.step``, the motion read
  from ``env.rover_log``; the env declares the rover immobilised (no 5 cm in 10 s);
- (E) 80 kg on the paper's safe route: a trot-walking scout maps the twin first (the
  mission's ``scouted_episode``), then the potential-field plan on the ESTIMATED maps
  (``PlannedRover`` through the mission's ``rover_run``) takes the rover to the config's
  two tamped goals; the grid planner (A* on the same risk) and the naive straight line from
  the same scouted state are printed beside it.

Each straight run also says where the planners' risk model strands the rover on a perfect
map: the true cells, and the crawling scout's noise-free reading of them.

Writes ``docs/img/chrono_twin.png`` (the twin with the paths; position and speed against
time for C, D, E, as the paper's figure). BLAS/OpenMP pinned to one thread; ~15 s.

Run: ``OMP_NUM_THREADS=1 .venv/bin/python benchmarks/chrono_twin.py [--seed 0]``
Last line: ``RESULT rhex80_straight=<class where stuck, or crossed> rhex40_straight=<...>
rhex80_safe=<goals reached>/<goals> rhex80_grid=<goals reached>/<goals>`` (safe: the potential
field, the paper's planner).
"""

from __future__ import annotations

import argparse
import copy
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure

from _harness import pin_threads, result
from lsrc_env import scout_rover_v0
from lsrc_env.fileio import atomic_write
from lsrc_env.missions.scout_first import rover_run, scouted_episode
from lsrc_env.robots import get_rover
from lsrc_env.scenarios.ames_lhs1 import AMES_LHS1_TABLE_NCM3
from lsrc_env.sensing import apparent_alpha_ncm3
from lsrc_env.terrain.procedural import AMES_PREPARATIONS, preparation_of

CONFIG = "ames_chrono"
FIGURE = Path(__file__).resolve().parent.parent / "docs" / "img" / "chrono_twin.png"
CELL_M = 3.0
#: The straight runs: (Ames table row, the twin's y of its centre line [m]).
ROWS = ((1, 4.5), (0, 1.5))
START_X_M, END_X_M = 1.0, 11.5
AMES = np.asarray(AMES_LHS1_TABLE_NCM3, dtype=float)
CLASS_COLOURS = {"sifted": "#4c72b0", "raked": "#dd8452", "tamped": "#8c8c8c"}


def class_at(env, xy) -> str:
    """The preparation of the TRUE twin cell under ``xy`` (scoring only)."""
    return preparation_of(float(env.core.episode.field.alpha_at(np.asarray(xy, dtype=float)))).name


def model_stuck_cell(row: int, payload_kg: float, read: bool) -> str:
    """Where the risk model strands the rover along a table row on a perfect map: the first
    cell whose strength (``read``: its noise-free crawling reading) is below the model's α*
    (or "none")."""
    ground = apparent_alpha_ncm3(AMES[row], gait="crawl_n_sense") if read else AMES[row]
    stuck = ground < get_rover("rhex", payload_kg).critical_alpha_ncm3
    if not stuck.any():
        return "none"
    k = int(np.argmax(stuck))
    return f"x {CELL_M * k:.0f}-{CELL_M * (k + 1):.0f} m {preparation_of(AMES[row, k]).name}"


def straight_run(payload_kg: float, y_m: float, seed: int) -> dict:
    """Drive the RHex east along ``y_m`` at full command until immobilised or at the end."""
    overrides = {"rovers": [{"type": "rhex", "payload_kg": payload_kg,
                             "start_xy": [START_X_M, y_m]}],
                 "science": {"targets_xy": [[END_X_M, y_m]]}}
    env = scout_rover_v0.parallel_env(config=CONFIG, overrides=overrides)
    env.reset(seed=seed)
    east = np.array([1.0, 0.0], dtype=np.float32)
    infos: dict = {}
    while "rover_0" in env.agents:
        actions = {a: np.zeros(2, dtype=np.float32) for a in env.agents}
        actions["rover_0"] = east
        _, _, _, _, infos = env.step(actions)
    log = env.rover_log("rover_0").table()
    info = infos["rover_0"]
    end = (log["x_m"][-1], log["y_m"][-1])
    outcome = class_at(env, end) if info["stuck"] else "crossed"
    return {"log": log, "stuck": info["stuck"], "outcome": outcome, "end_xy": end,
            "alpha_end": float(env.core.episode.field.alpha_at(np.asarray(end))),
            "max_slip": info["max_slip"]}


def planned_runs(seed: int) -> tuple[dict, dict, object]:
    """The scouted twin, then the potential-field, the grid and the naive plan from the
    same state."""
    snapshot, rover, targets, time_left_s = scouted_episode(CONFIG, seed, progress=False)
    t0 = snapshot.core.episode.t_s
    runs = {}
    for planner in ("potential_field", "grid", "naive"):
        env = copy.deepcopy(snapshot)
        res, agent = rover_run(env, rover, planner, targets, time_left_s, progress=False)
        log = env.rover_log(rover).table(from_s=t0)
        log["t_s"] = log["t_s"] - t0
        end = (log["x_m"][-1], log["y_m"][-1])
        runs[planner] = {"log": log, "result": res, "path": agent.plans[0],
                         "outcome": class_at(env, end) if res.stuck else "-",
                         "end_xy": end}
    return runs, {"targets": targets, "footsteps": len(snapshot.footstep_log()),
                  "scout_s": t0}, snapshot


def print_tables(straight: dict, runs: dict, scouting: dict) -> None:
    print(f"\nStraight runs (RHex 27.4 kg + payload, full command east from x = {START_X_M} m; "
          "paper: 80 kg immobilised in medium strength, 40 kg crosses it and fails in the "
          "low-strength region)")
    print("  row (twin y)                     payload_kg  outcome   stopped_at_x_m  "
          "alpha_there  time_s  max_slip  model: true cells | their reading")
    for (row, y_m), by_payload in straight.items():
        label = " -> ".join(f"{v:.2f}" for v in AMES[row])
        for payload, run in by_payload.items():
            x_end = f"{run['end_xy'][0]:.2f}" if run["stuck"] else "-"
            alpha = f"{run['alpha_end']:.2f}" if run["stuck"] else "-"
            print(f"  y {y_m - 1.5:.0f}-{y_m + 1.5:.0f} m: {label:23s}  {payload:10.0f}  "
                  f"{run['outcome']:8s}  {x_end:>14s}  {alpha:>11s}  "
                  f"{run['log']['t_s'][-1]:6.1f}  {run['max_slip']:8.3f}  "
                  f"{model_stuck_cell(row, payload, False)} | "
                  f"{model_stuck_cell(row, payload, True)}")
    print(f"\nPlanned runs (RHex 80 kg after the scout: {scouting['footsteps']} footsteps, "
          f"{scouting['scout_s']:.0f} s; goals {np.round(scouting['targets'], 2).tolist()})")
    print("  planner          goals  stuck  stuck_in  time_s  path_m  max_slip  mean_v_mps")
    for planner, run in runs.items():
        r = run["result"]
        stuck = "yes" if r.stuck else "no"
        print(f"  {planner:15s}  {r.goals_reached}/{r.goals_total}    {stuck:5s}"
              f"  {run['outcome']:8s}  {r.time_s:6.1f}  {r.path_length_m:6.2f}  "
              f"{r.max_slip:8.3f}  {r.mean_speed_mps:10.3f}")


def save_figure(path: Path, snapshot, straight_row: dict, safe: dict) -> None:
    """The twin's classes with the three paths; position and speed against time."""
    field = snapshot.core.episode.field
    names = [p.name for p in sorted(AMES_PREPARATIONS, key=lambda p: p.low_ncm3)]
    lows = [p.low_ncm3 for p in sorted(AMES_PREPARATIONS, key=lambda p: p.low_ncm3)]
    classes = np.clip(np.digitize(field.alpha_ncm3, lows[1:]), 0, len(names) - 1)
    runs = {"C: 80 kg, straight": straight_row[80.0]["log"],
            "D: 40 kg, straight": straight_row[40.0]["log"],
            "E: 80 kg, potential field": safe["log"]}
    fig = Figure(figsize=(13.0, 8.5))
    grid = fig.add_gridspec(3, 3, width_ratios=(1.0, 1.4, 1.4), wspace=0.3, hspace=0.45)
    ax_map = fig.add_subplot(grid[:, 0])
    x0, x1, y0, y1 = snapshot.core.extent
    ax_map.imshow(classes, origin="lower", extent=(x0, x1, y0, y1),
                  cmap=ListedColormap([CLASS_COLOURS[n] for n in names]), vmin=-0.5,
                  vmax=len(names) - 0.5, interpolation="nearest")
    for (iy, ix), alpha in np.ndenumerate(AMES):
        ax_map.text(CELL_M * (ix + 0.5), CELL_M * (iy + 0.5), f"{alpha:.2f}", ha="center",
                    va="center", fontsize=7, color="white")
    # C and D share the row: D is drawn wide beneath C so that both stay visible.
    for colour, width, (label, log) in zip(("k", "m", "c"), (2, 6, 2), runs.items()):
        ax_map.plot(log["x_m"], log["y_m"], color=colour, lw=width, label=label,
                    zorder=3 if width == 2 else 2)
        ax_map.plot(log["x_m"][-1], log["y_m"][-1], "x" if "straight" in label else "o",
                    color=colour, ms=9, mew=2)
    targets = np.asarray(safe["targets"])
    ax_map.plot(targets[:, 0], targets[:, 1], "*", color="gold", mec="k", ms=14, label="goals")
    ax_map.set(xlabel="x [m]", ylabel="y [m]", title="Chrono twin (classes: " +
               ", ".join(f"{n} {c}" for n, c in zip(names, ("blue", "orange", "grey"))) + ")")
    ax_map.title.set_fontsize(8)
    ax_map.legend(loc="upper center", bbox_to_anchor=(0.5, -0.06), fontsize=8, ncol=1)
    for k, (label, log) in enumerate(runs.items()):
        ax_pos, ax_v = fig.add_subplot(grid[k, 1]), fig.add_subplot(grid[k, 2])
        # The ground class under the rover centre, as bands along the time axis.
        for t_a, t_b, x, y in zip(log["t_s"][:-1], log["t_s"][1:], log["x_m"][1:],
                                  log["y_m"][1:]):
            colour = CLASS_COLOURS[class_at(snapshot, (x, y))]
            for ax in (ax_pos, ax_v):
                ax.axvspan(t_a, t_b, color=colour, alpha=0.25, lw=0)
        ax_pos.plot(log["t_s"], log["x_m"], "k-", label="x")
        ax_pos.plot(log["t_s"], log["y_m"], "k--", label="y")
        ax_pos.set(ylabel="position [m]", title=label)
        ax_pos.legend(fontsize=7, loc="upper left")
        ax_v.plot(log["t_s"], log["speed_mps"], "k-")
        ax_v.set(ylabel="speed [m/s]", ylim=(-0.02, 0.4), title=label)
        if k == len(runs) - 1:
            ax_pos.set_xlabel("time [s]")
            ax_v.set_xlabel("time [s]")
    fig.suptitle("RHex (27.4 kg) in the Chrono twin on the terramechanics truth: background "
                 "= class of the ground under the rover", fontsize=10)
    FigureCanvasAgg(fig)
    atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=110))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seed", type=int, default=0, help="episode seed (scout noise)")
    p.add_argument("--figure", type=Path, default=FIGURE)
    args = p.parse_args()
    pin_threads(1)
    straight = {(row, y_m): {payload: straight_run(payload, y_m, args.seed)
                             for payload in ((80.0, 60.0, 40.0) if row == 1 else (80.0, 40.0))}
                for row, y_m in ROWS}
    runs, scouting, snapshot = planned_runs(args.seed)
    print_tables(straight, runs, scouting)
    safe = {**runs["potential_field"], "targets": scouting["targets"]}
    save_figure(args.figure, snapshot, straight[ROWS[0]], safe)
    print(f"\nwrote {args.figure}")
    r, grid = runs["potential_field"]["result"], runs["grid"]["result"]
    result(rhex80_straight=straight[ROWS[0]][80.0]["outcome"],
           rhex40_straight=straight[ROWS[0]][40.0]["outcome"],
           rhex80_safe=f"{r.goals_reached}/{r.goals_total}",
           rhex80_grid=f"{grid.goals_reached}/{grid.goals_total}")


if __name__ == "__main__":
    main()
