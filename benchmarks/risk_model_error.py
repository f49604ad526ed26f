"""How well do the planners' risk models predict what the terramechanics truth does?

Predicted against realised slip and immobilisation over many traverses in
``scout_rover_v0``: every scenario (``white_sands``, ``ames_lhs1``, ``ames_chrono``,
``procedural``, their shipped configs), both rover types, several seeds. Per scenario and seed
a scout maps the field as in the mission (the config's gait, localisation and boustrophedon
lanes, walked as one scripted ``survey``), with four wheeled and four RHex rovers waiting at random
starts on ground the truth lets them leave. Then, from copies of the scouted state, every
rover drives (a) straight at full command to a goal 2-6 m away in a random direction and
(b) to the same goal on the potential-field plan of the ESTIMATED maps
(``lsrc_env.agents.PlannedRover``). Payloads: each scenario's own rover at its config's
payload, the other type at the paper's (wheeled 60 kg, Fig. 4B; RHex 40 kg).

Per traverse step (its start position, one sample; a rover standing still after a step
without progress adds no further samples) three predictions of the same risk model
(``lsrc_env.risk``) at the rover's position:

- **scout map**: ``env.estimated_maps(rover)`` (P(stuck) under the kriging posterior, slip);
- **true map**: the model on the true strength there (std 0, so P(stuck) is 0 or 1). The
  models take α as the physical penetration resistance (ζ = α for RFT; the lab's constants
  for rotary walking) and nothing in them is fitted to the truth, so this is the model's own
  error, without the map's;
- **reading**: the model on the scout's noise-free reading of the ground (a Crawl N' Sense
  press without noise, ``lsrc_env.sensing.measure_footstep(..., rng=None)``, crusts
  included): the best any scout map can converge to (the toe reads stiff ground low);
- **footprint** variants of the first two: the worst P(stuck) over the rover's contact points
  (its four wheels or six legs at its heading), instead of at its centre. The planners and
  the env treat the rover as a point; the truth strands it on the softest ground under any
  contact, so this separates what the point costs from what the model's physics costs.

Realised (the truth, from the env's infos and rover log): the step's slip, and whether the
rover ends the traverse immobilised with this step's start under its body (within half its
length of where it stopped: the ground it is stranded on, not the firm ground it crossed
before). Slip is compared in the truth's convention, 1 - speed / nominal speed (for RHex the
rotary-walking model's own slip, (v_max - v) / v, is another quantity), where the rover
moved. Reported per scenario x rover and overall: Brier score of P(stuck), the base rate's
(always predicting the stuck rate: ȳ(1 − ȳ)) and the Brier skill score against it,
``1 − Brier / base`` (> 0: better than the constant); the ROC AUC of P(stuck) (the chance
that a step the rover ends stranded on is ranked above one it is not, ties half); slip mean
absolute error; the false-safe rate (steps predicted safe, P(stuck) < 0.5, on which the
rover was immobilised) and the share of immobilisations that happened where the map said
safe; a reliability diagram (binned predicted P(stuck) against observed frequency) and
predicted against realised slip in ``docs/img/reliability.png``.

BLAS/OpenMP pinned to one thread. Seeds 0-7 by default (512 traverses, ~12,000 steps):
77 s of CPU, 94 s wall on 2 shared, loaded cores (2026-12-23; 177 s of CPU and 9.4 min wall
on 2026-12-18); ``--quick``: seed 0
only (54 s of CPU), to see that it runs, not for its figures (no figure drawn).
``--truth risk_model`` runs the same in a world where the risk model is the truth.

Run: ``OMP_NUM_THREADS=1 .venv/bin/python benchmarks/risk_model_error.py [--seeds 8]
[--quick] [--truth terramechanics|risk_model]``
Last line: ``RESULT brier_true_map=... brier_scout_map=... bss_true_map=... bss_scout_map=...
immob_called_safe_true_map=... immob_called_safe_scout_map=... auc_true_map=... slip_mae=...
false_safe_rate=...`` (the last two on the scout's map).
"""

from __future__ import annotations

import argparse
import copy
import functools
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from scipy import ndimage

from _harness import Stopwatch, parse_args, pin_threads, result
from lsrc_env import scout_rover_v0
from lsrc_env.agents import PlannedRover
from lsrc_env.config import resolve_config
from lsrc_env.fileio import atomic_write
from lsrc_env.missions.config import load_mission
from lsrc_env.missions.scout_first import boustrophedon_scout
from lsrc_env.robots import get_rover, make_vehicle
from lsrc_env.sensing import measure_footstep

FIGURE = Path(__file__).resolve().parent.parent / "docs" / "img" / "reliability.png"
#: The scenarios, each run with its shipped config of the same name.
SCENARIOS = ("white_sands", "ames_lhs1", "ames_chrono", "procedural")
#: The paper's payloads [kg] (wheeled: Fig. 4B; RHex: Fig. 4C-D's lighter run), for the rover
#: type a scenario's config does not drive.
PAPER_PAYLOAD_KG = {"wheeled": 60.0, "rhex": 40.0}
ROVER_TYPES = ("wheeled", "rhex")
ROVERS_PER_TYPE = 4
THRESHOLD = 0.5
GOAL_M = (2.0, 6.0)  # straight-line distance of a traverse's goal [m]
#: The predictors of P(stuck), in the order of the tables; the first three predict slip too.
PREDICTORS = ("scout", "true", "read", "scout_fp", "true_fp")
SLIP_PREDICTORS = PREDICTORS[:3]
N_BINS = 10


@dataclass
class Samples:
    """Per traverse step: predictions and what the truth did (one list per column)."""

    group: list = field(default_factory=list)        # (scenario, rover type)
    kind: list = field(default_factory=list)         # "straight" | "planned"
    p: dict = field(default_factory=lambda: {k: [] for k in PREDICTORS})
    slip: dict = field(default_factory=lambda: {k: [] for k in SLIP_PREDICTORS})
    slip_real: list = field(default_factory=list)
    moved: list = field(default_factory=list)
    stuck_here: list = field(default_factory=list)
    # One entry per immobilisation: P(stuck) of each predictor where the rover stopped.
    events: list = field(default_factory=list)
    traverses: list = field(default_factory=list)    # (group, kind, stuck, goal reached)

    def arrays(self) -> dict:
        out = {"group": np.array(self.group, dtype=object), "kind": np.array(self.kind),
               "slip_real": np.array(self.slip_real), "moved": np.array(self.moved),
               "y": np.array(self.stuck_here, dtype=float)}
        for k in PREDICTORS:
            out[f"p_{k}"] = np.array(self.p[k])
        for k in SLIP_PREDICTORS:
            out[f"slip_{k}"] = np.array(self.slip[k])
        return out


@functools.cache
def scenario_payloads(scenario: str) -> dict[str, float]:
    """Payload per rover type [kg]: the config's first rover at its own payload, the other
    type at the paper's."""
    rover = load_mission(scenario)[0].rovers[0]
    return {**PAPER_PAYLOAD_KG, rover.type: float(rover.payload_kg)}


def starts_and_goals(field_, rover_type: str, payload_kg: float, n: int,
                     rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``n`` starts on ground the truth lets the rover leave (a body length of mobile ground
    around it) and a goal for each, 2-6 m away in a random direction inside the field."""
    vehicle = make_vehicle(rover_type, payload_kg)
    hw = vehicle.hardware
    length_m = getattr(hw, "chassis_length_m", None) or hw.body_length_m
    mobile = ~np.asarray(vehicle.steady_state(field_.alpha_ncm3).immobilised).reshape(
        field_.alpha_ncm3.shape)
    dx = float(field_.x_m[1] - field_.x_m[0])
    clear = ndimage.distance_transform_edt(mobile) * dx >= length_m
    xmin, xmax, ymin, ymax = field_.extent
    margin = 0.3 + 0.5 * length_m
    yy, xx = np.meshgrid(field_.y_m, field_.x_m, indexing="ij")
    inside = (xx > xmin + margin) & (xx < xmax - margin) & (yy > ymin + margin) & (
        yy < ymax - margin)
    pool = np.column_stack([xx[clear & inside], yy[clear & inside]])
    if len(pool) == 0:
        # No such ground: the most clearly mobile points (the rover may be stranded at once).
        depth = ndimage.distance_transform_edt(mobile)[inside]
        pool = np.column_stack([xx[inside], yy[inside]])[np.argsort(depth)[-50:]]
    starts, goals = [], []
    for _ in range(n):
        s = pool[rng.integers(len(pool))]
        for _ in range(200):
            theta = rng.uniform(-math.pi, math.pi)
            g = s + rng.uniform(*GOAL_M) * np.array([math.cos(theta), math.sin(theta)])
            if xmin + margin < g[0] < xmax - margin and ymin + margin < g[1] < ymax - margin:
                break
        starts.append(s)
        goals.append(g)
    return np.array(starts), np.array(goals)


def scouted_env(scenario: str, seed: int, truth: str):
    """The scenario's env with 4 + 4 rovers at random mobile starts, after the scout's walk;
    the rovers' goals; their models."""
    payloads = scenario_payloads(scenario)
    env_cfg, mission = load_mission(scenario)
    probe = scout_rover_v0.parallel_env(config=env_cfg)
    probe.reset(seed=seed)
    truth_field = probe.core.episode.field  # the field depends on the seed only, not on the rovers
    rng = np.random.default_rng([seed, SCENARIOS.index(scenario)])
    rovers, goals, types = [], [], []
    for rover_type in ROVER_TYPES:
        s, g = starts_and_goals(truth_field, rover_type, payloads[rover_type], ROVERS_PER_TYPE,
                                rng)
        rovers += [{"type": rover_type, "payload_kg": payloads[rover_type],
                    "start_xy": p.tolist()} for p in s]
        goals += list(g)
        types += [rover_type] * ROVERS_PER_TYPE
    cfg = resolve_config(env_cfg, {"rovers": rovers, "truth": {"model": truth},
                                   "limits": {"max_cycles": env_cfg.limits.max_cycles + 2000}})
    env = scout_rover_v0.parallel_env(config=cfg)
    env.reset(seed=seed)
    assert np.array_equal(env.core.episode.field.alpha_ncm3, truth_field.alpha_ncm3)
    # The mission's boustrophedon (lanes and region of the config's mission section), walked
    # as one scripted survey: the same footsteps and exact posterior as walking it step by
    # step, at a fraction of the cost.
    scout = env.core.scout_names[0]
    walk = boustrophedon_scout(env.core, scout, mission.lane_spacing_m, mission.scout_region)
    env.core.survey(scout, walk.waypoints)
    models = [get_rover(t, payloads[t]) for t in types]
    return env, goals, types, models


def predict(model, alpha_ncm3: float) -> tuple[float, float]:
    """(P(stuck), slip as 1 - speed / nominal) of ``model`` on a known strength (std 0)."""
    speed = float(model.speed_mps(alpha_ncm3))
    return float(alpha_ncm3 < model.critical_alpha_ncm3), 1.0 - speed / model.nominal_speed_mps


def contact_points(offsets_m: np.ndarray, xy: np.ndarray, heading_rad: float) -> np.ndarray:
    """(c, 2) the contacts of a rover at ``xy`` facing ``heading_rad`` [m]."""
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    return xy + offsets_m @ np.array([[c, s], [-s, c]])


def drive(env, goals: list, types: list, models: list, kind: str, scenario: str,
          out: Samples) -> None:
    """Drive every rover of a scouted env copy to its goal (``kind``: straight at full
    command, or the potential-field plan) and append its samples to ``out``."""
    core = env.core
    names = list(core.rover_names)
    dt = core.cfg.limits.dt_s
    field_ = core.episode.field  # the truth: scoring only
    agents = {}
    offsets = [make_vehicle(t, m.payload_kg).contact_offsets_m for t, m in zip(types, models)]
    for name, goal, model in zip(names, goals, models):
        core.set_goals(name, np.asarray([goal]))
        if kind == "planned":
            agents[name] = PlannedRover("potential_field", [goal], model.nominal_speed_mps,
                                        max_step_m=model.nominal_speed_mps * dt)
    rows = {name: [] for name in names}  # per step: sample index into ``out``
    last_xy = {name: None for name in names}
    driving = set(names)
    obs = {a: core.observe(a) for a in env.agents}
    longest_s = max(GOAL_M) * 3.0 / min(m.nominal_speed_mps for m in models)
    for _ in range(int(math.ceil((longest_s + core.cfg.limits.stuck_window_s) / dt))):
        driving &= set(env.agents)
        if not driving:
            break
        actions = {a: np.zeros(2, dtype=np.float32) for a in env.agents}
        recorded = {}
        for name in sorted(driving):
            maps = env.estimated_maps(name)
            if kind == "planned":
                act = agents[name].act(obs[name], maps)
                if agents[name].finished:  # the plan ended short of the goal: it waits
                    driving.discard(name)
                    continue
            else:
                pos = core.rover_state(name).pos_m
                d = goals[names.index(name)] - pos
                act = d / max(np.hypot(*d), 1e-9)
            actions[name] = np.asarray(act, dtype=np.float32)
            state = core.rover_state(name)
            xy = state.pos_m.copy()
            if last_xy[name] is not None and np.array_equal(xy, last_xy[name]):
                continue  # standing still after a step without progress: the same sample
            # The contacts as the truth places them for this step: at the heading before it.
            contacts = contact_points(offsets[names.index(name)], xy, state.heading_rad)
            cells = core.episode.grid.cell_index(contacts)
            iy, ix = core.episode.grid.cell_of(*xy.tolist())
            recorded[name] = (xy, contacts, float(maps.p_stuck[iy, ix]),
                              float(maps.p_stuck[cells].max()), float(maps.speed_mps[iy, ix]))
        obs, _, _, _, infos = env.step(actions)
        for name, (xy, contacts, p_scout, p_scout_fp, speed_scout) in recorded.items():
            i = names.index(name)
            model = models[i]
            out.p["scout"].append(p_scout)
            out.p["scout_fp"].append(p_scout_fp)
            out.slip["scout"].append(1.0 - speed_scout / model.nominal_speed_mps)
            reading = measure_footstep(field_, xy, None, gait="crawl_n_sense").alpha_ncm3
            for k, alpha in (("true", float(field_.alpha_at(xy))), ("read", reading)):
                p, s = predict(model, alpha)
                out.p[k].append(p)
                out.slip[k].append(s)
            weakest = float(field_.alpha_at(contacts).min())
            out.p["true_fp"].append(predict(model, weakest)[0])
            info = infos[name]
            out.slip_real.append(float(info["slip"]))
            out.moved.append(float(info["speed_mps"]) > 0.0)
            out.group.append((scenario, types[i]))
            out.kind.append(kind)
            out.stuck_here.append(False)
            rows[name].append((len(out.slip_real) - 1, xy))
            last_xy[name] = xy
    for name in names:
        r = core.rover_state(name)
        i = names.index(name)
        out.traverses.append(((scenario, types[i]), kind, bool(r.stuck), r.goals_reached > 0))
        if not r.stuck or not rows[name]:
            continue
        reach_m = 0.5 * body_length_m(types[i], models[i].payload_kg)
        for j, xy in rows[name]:
            out.stuck_here[j] = bool(np.hypot(*(xy - r.pos_m)) <= reach_m)
        last = rows[name][-1][0]
        out.events.append(((scenario, types[i]), {k: out.p[k][last] for k in PREDICTORS}))


def body_length_m(rover_type: str, payload_kg: float) -> float:
    hw = make_vehicle(rover_type, payload_kg).hardware
    return getattr(hw, "chassis_length_m", None) or hw.body_length_m


def roc_auc(p: np.ndarray, y: np.ndarray) -> float:
    """ROC AUC of scores ``p`` for labels ``y`` (Mann–Whitney: ties count half); NaN
    without both classes."""
    pos, neg = p[y == 1], p[y == 0]
    if not pos.size or not neg.size:
        return math.nan
    order = np.argsort(np.concatenate([pos, neg]), kind="mergesort")
    values = np.concatenate([pos, neg])[order]
    ranks = np.empty(values.size)
    # Mean ranks of tied values.
    _, start, counts = np.unique(values, return_index=True, return_counts=True)
    for s0, c in zip(start, counts):
        ranks[order[s0:s0 + c]] = s0 + 0.5 * (c + 1)
    return float((ranks[:pos.size].sum() - pos.size * (pos.size + 1) / 2)
                 / (pos.size * neg.size))


def scores(a: dict, mask: np.ndarray, k: str) -> dict:
    """Brier and its skill against the base rate, ROC AUC, slip MAE (where the rover moved)
    and the false-safe rate of predictor ``k``."""
    p, y = a[f"p_{k}"][mask], a["y"][mask]
    moved = a["moved"][mask]
    safe = p < THRESHOLD
    brier = float(np.mean((p - y) ** 2)) if p.size else math.nan
    base = float(y.mean() * (1 - y.mean())) if p.size else math.nan
    out = {"brier": brier, "bss": 1.0 - brier / base if base > 0 else math.nan,
           "auc": roc_auc(p, y),
           "false_safe": float(y[safe].mean()) if safe.any() else math.nan}
    if k in SLIP_PREDICTORS:
        err = np.abs(a[f"slip_{k}"][mask] - a["slip_real"][mask])[moved]
        out["slip_mae"] = float(err.mean()) if err.size else math.nan
    return out


def print_tables(s: Samples) -> dict:
    a = s.arrays()
    groups = sorted(set(s.group))
    rows = [(g, np.array([x == g for x in s.group])) for g in groups]
    rows.append((("overall", "all"), np.ones(len(s.group), dtype=bool)))
    print("\nP(stuck) per scenario x rover. Predictors: scout = the scout's map, true = the "
          "model on the true strength (the perfect map), read = the model on the scout's "
          "noise-free reading, *_fp = the worst over the rover's contacts. stuck_steps: steps "
          "the rover ends up stranded on; brier_base: the Brier score of always predicting "
          "the group's stuck rate; bss: 1 - brier / brier_base; auc: ROC AUC; where_safe: "
          "immobilisations at a position predicted safe (P < 0.5)")
    print("  scenario     rover    payload  traverses  stuck  steps  stuck_steps  "
          "brier scout/true/read/scout_fp/true_fp  brier_base  bss scout/true  "
          "auc scout/true  false_safe scout/true/read/scout_fp/true_fp  "
          "where_safe scout/true/scout_fp/true_fp")
    overall, table = {}, []
    for g, mask in rows:
        trav = [t for t in s.traverses if g[0] == "overall" or t[0] == g]
        events = [e for e in s.events if g[0] == "overall" or e[0] == g]
        sc = {k: scores(a, mask, k) for k in PREDICTORS}
        y = a["y"][mask]
        payload = "-" if g[0] == "overall" else f"{scenario_payloads(g[0])[g[1]]:.0f} kg"
        where_safe = "/".join(str(sum(e[1][k] < THRESHOLD for e in events))
                              for k in ("scout", "true", "scout_fp", "true_fp"))

        def joined(key, keys=PREDICTORS, sc=sc):
            return "/".join(f"{sc[k][key]:.3f}" for k in keys)

        print(f"  {g[0]:11s}  {g[1]:7s}  {payload:>7s}  {len(trav):9d}  "
              f"{sum(t[2] for t in trav):5d}  {int(mask.sum()):5d}  {int(y.sum()):11d}  "
              f"{joined('brier'):>38s}  {y.mean() * (1 - y.mean()):10.3f}  "
              f"{joined('bss', ('scout', 'true')):>14s}  "
              f"{joined('auc', ('scout', 'true')):>14s}  "
              f"{joined('false_safe'):>43s}  {where_safe} of {len(events)}")
        table.append((g, payload, mask, sc))
        if g[0] == "overall":
            overall = sc
            overall["called_safe"] = {k: sum(e[1][k] < THRESHOLD for e in events)
                                      / max(len(events), 1) for k in PREDICTORS}
            overall["events"] = len(events)
    print("\nSlip (truth convention, 1 - speed / nominal) where the rover moved: mean absolute "
          "error and mean slip")
    print("  scenario     rover    payload  steps_moved  mae scout/true/read  "
          "mean realised  mean predicted scout/true")
    for g, payload, mask, sc in table:
        moved = mask & a["moved"]
        print(f"  {g[0]:11s}  {g[1]:7s}  {payload:>7s}  {int(moved.sum()):11d}  "
              + "/".join(f"{sc[k]['slip_mae']:.3f}" for k in SLIP_PREDICTORS)
              + f"  {a['slip_real'][moved].mean():13.3f}  "
              f"{a['slip_scout'][moved].mean():.3f}/{a['slip_true'][moved].mean():.3f}")
    for kind in ("straight", "planned"):
        mask = a["kind"] == kind
        sc = {k: scores(a, mask, k) for k in PREDICTORS}
        trav = [t for t in s.traverses if t[1] == kind]
        print(f"  {kind} traverses: {len(trav)}, immobilised {sum(t[2] for t in trav)}, "
              f"goal reached {sum(t[3] for t in trav)}; "
              f"steps {int(mask.sum())}; brier scout {sc['scout']['brier']:.3f}, true "
              f"{sc['true']['brier']:.3f}; slip_mae scout {sc['scout']['slip_mae']:.3f}, true "
              f"{sc['true']['slip_mae']:.3f}; false_safe scout {sc['scout']['false_safe']:.3f}")
    print("\nReliability of P(stuck) (all steps; bins of predicted P): steps / observed "
          "frequency")
    print("  bin      scout: mean_predicted  steps  observed  |  wheeled       rhex"
          "          |  scout_fp: steps  observed")
    y = a["y"]
    rover = np.array([g[1] for g in s.group])
    for b in range(N_BINS):
        lo, hi = b / N_BINS, (b + 1) / N_BINS
        cells = []
        for k in ("scout", "scout_fp"):
            p = a[f"p_{k}"]
            inb = (p >= lo) & ((p < hi) if b < N_BINS - 1 else (p <= hi))
            cells.append((p, inb))
        p, inb = cells[0]
        per = [f"{int((inb & (rover == t)).sum()):5d} / " + (
            f"{y[inb & (rover == t)].mean():.3f}" if (inb & (rover == t)).any() else "  -  ")
            for t in ROVER_TYPES]
        obs = f"{p[inb].mean():21.3f}  {int(inb.sum()):5d}  {y[inb].mean():8.3f}" if \
            inb.any() else f"{'-':>21s}  {0:5d}  {'-':>8s}"
        fp_p, fp_inb = cells[1]
        fp = f"{int(fp_inb.sum()):15d}  " + (f"{y[fp_inb].mean():8.3f}" if fp_inb.any()
                                              else f"{'-':>8s}")
        print(f"  {lo:.1f}-{hi:.1f}  {obs}  |  {per[0]:>12s}  {per[1]:>12s}  |  {fp}")
    for k in ("true", "read", "true_fp"):
        pk = a[f"p_{k}"]
        hit = y[pk == 1].mean() if (pk == 1).any() else math.nan
        print(f"  {k} (P is 0 or 1): predicted stuck on {int((pk == 1).sum())} steps, observed "
              f"{hit:.3f}; predicted free on {int((pk == 0).sum())}, observed "
              f"{y[pk == 0].mean():.3f}")
    return overall


def save_figure(path: Path, s: Samples, truth: str) -> None:
    a = s.arrays()
    rover = np.array([g[1] for g in s.group])
    fig = Figure(figsize=(12.0, 5.8))
    grid = fig.add_gridspec(2, 2, height_ratios=(3.0, 1.2), width_ratios=(1.0, 1.0),
                            hspace=0.08, wspace=0.25, bottom=0.1)
    ax, ax_n = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[1, 0])
    ax.plot([0, 1], [0, 1], color="0.6", lw=1, ls="--", label="perfectly reliable")
    edges = np.linspace(0.0, 1.0, N_BINS + 1)
    everyone = np.ones(len(rover), dtype=bool)
    width = 1.0 / N_BINS / 4.0
    for j, (label, k, mask, colour, style) in enumerate((
            ("scout map, wheeled", "scout", rover == "wheeled", "tab:red", "o-"),
            ("scout map, RHex", "scout", rover == "rhex", "tab:blue", "o-"),
            ("scout map, all", "scout", everyone, "k", "o-"),
            ("scout map, all, worst contact", "scout_fp", everyone, "0.45", "s--"))):
        p, y = a[f"p_{k}"][mask], a["y"][mask]
        idx = np.clip(np.digitize(p, edges[1:-1]), 0, N_BINS - 1)
        xs, ys, ns = [], [], np.bincount(idx, minlength=N_BINS)
        for b in range(N_BINS):
            if ns[b]:
                xs.append(p[idx == b].mean())
                ys.append(y[idx == b].mean())
        ax.plot(xs, ys, style, color=colour, label=label, ms=5)
        ax_n.bar(edges[:-1] + (j + 0.5) * width, np.maximum(ns, 0.8), width=width,
                 color=colour, alpha=0.8)
    for k, marker, colour, label in (
            ("true", "D", "tab:green", "perfect map (true strength), centre"),
            ("true_fp", "P", "tab:green", "perfect map, worst contact"),
            ("read", "^", "tab:olive", "noise-free crawling reading, centre")):
        p, y = a[f"p_{k}"], a["y"]
        ax.plot([0, 1], [y[p == 0].mean(), y[p == 1].mean() if (p == 1).any() else np.nan],
                marker, color=colour, ms=10, mec="k", label=label, ls="none")
    ax.set(xlim=(-0.03, 1.03), ylim=(-0.03, 1.03), ylabel="observed frequency immobilised",
           title=f"Reliability of P(stuck) ({truth} truth; {len(rover)} traverse steps)")
    ax.set_xticklabels([])
    ax.legend(loc="upper left", fontsize=7, framealpha=0.9)
    ax_n.set(yscale="log", xlim=(-0.03, 1.03), xlabel="predicted P(stuck)", ylabel="steps")
    ax_s = fig.add_subplot(grid[:, 1])
    moved = a["moved"]
    for t, colour in (("wheeled", "tab:red"), ("rhex", "tab:blue")):
        m = moved & (rover == t)
        ax_s.plot(a["slip_real"][m], a["slip_scout"][m], ".", color=colour, ms=3, alpha=0.4,
                  label=f"{t}: scout map")
        ax_s.plot(a["slip_real"][m], a["slip_true"][m], "x", color=colour, ms=4, alpha=0.4,
                  label=f"{t}: perfect map")
    ax_s.plot([0, 1], [0, 1], color="0.6", lw=1, ls="--")
    ax_s.set(xlim=(-0.02, 1.02), ylim=(-0.02, 1.02), xlabel="realised slip (truth)",
             ylabel="predicted slip (1 - speed / nominal)",
             title="Slip where the rover moved")
    ax_s.legend(fontsize=7, loc="lower right")
    FigureCanvasAgg(fig)
    atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=110))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=8, help="seeds 0..N-1 per scenario")
    p.add_argument("--truth", choices=("terramechanics", "risk_model"),
                   default="terramechanics")
    p.add_argument("--figure", type=Path, default=None,
                   help=f"where to draw the figure (default: {FIGURE.name} in docs/img on a "
                        "full terramechanics run, none for --quick or another truth)")
    args = parse_args(p, quick={"seeds": 1})
    figure = args.figure or (FIGURE if not args.quick and args.truth == "terramechanics"
                             else None)
    pin_threads(1)
    samples = Samples()
    print(f"truth.model: {args.truth}; seeds 0-{args.seeds - 1}; {ROVERS_PER_TYPE} wheeled + "
          f"{ROVERS_PER_TYPE} RHex rovers per scenario and seed, straight and planned")
    print("  scenario     seed  footsteps  scout_s  drive_s  steps_so_far")
    with Stopwatch() as total:
        for scenario in SCENARIOS:
            for seed in range(args.seeds):
                with Stopwatch() as scouting:
                    env, goals, types, models = scouted_env(scenario, seed, args.truth)
                with Stopwatch() as driving:
                    for kind in ("straight", "planned"):
                        drive(copy.deepcopy(env), goals, types, models, kind, scenario,
                              samples)
                print(f"  {scenario:11s}  {seed:4d}  {len(env.footstep_log()):9d}  "
                      f"{scouting.wall_s:7.1f}  {driving.wall_s:7.1f}  "
                      f"{len(samples.group):12d}", flush=True)
    print(f"  total: {total.wall_s:.0f} s wall, {total.cpu_s:.0f} s CPU")
    overall = print_tables(samples)
    if figure is not None:
        save_figure(figure, samples, args.truth)
        print(f"\nwrote {figure}")
    safe = overall["called_safe"]
    print(f"\nImmobilisations called safe (P < {THRESHOLD}) at the rover's centre: scout map "
          f"{safe['scout']:.3f}, true map {safe['true']:.3f}, reading {safe['read']:.3f} "
          f"(of {overall['events']}); ROC AUC scout {overall['scout']['auc']:.3f}, "
          f"true {overall['true']['auc']:.3f}")
    result(brier_true_map=f"{overall['true']['brier']:.4f}",
           brier_scout_map=f"{overall['scout']['brier']:.4f}",
           bss_true_map=f"{overall['true']['bss']:.4f}",
           bss_scout_map=f"{overall['scout']['bss']:.4f}",
           immob_called_safe_true_map=f"{safe['true']:.4f}",
           immob_called_safe_scout_map=f"{safe['scout']:.4f}",
           auc_true_map=f"{overall['true']['auc']:.4f}",
           slip_mae=f"{overall['scout']['slip_mae']:.4f}",
           false_safe_rate=f"{overall['scout']['false_safe']:.4f}")


if __name__ == "__main__":
    main()
