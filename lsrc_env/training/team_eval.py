"""Teams on held-out fields: a trained team (RLlib checkpoints) against the heuristic team.

One episode is one field of the team config (``configs/team.yaml``: two scouts, a wheeled
rover and an RHex), reset from a test-split seed (:mod:`lsrc_env.training.seeds`), and every
team plays that same episode:

- the **heuristic team**: the scouts walk their boustrophedon strips
  (:func:`~lsrc_env.missions.closed_loop.scout_strips`) while every rover with targets is a
  :class:`~lsrc_env.agents.closed_loop_rover.ClosedLoopRover` of one planner re-planning on
  the live maps (:func:`~lsrc_env.missions.closed_loop.closed_loop_team_run`);
- a **trained team**: one :class:`~lsrc_env.training.rllib.TeamPolicy` acting for every
  agent from its observation (each agent's mean action).

The targets are the episode's science goals. ``goals="every"`` sends every rover to every
goal in the env's order; ``goals="allocated"`` splits them among the rovers first, as the
team mission does and as the env does with ``science.goal_assignment: allocated``
(:meth:`~lsrc_env.env.core.ScoutRoverCore.allocate_goals`: risk-weighted path costs on each
rover's maps at the start, before any footstep: the targets are known, the ground not yet;
every rover gets at least one target). ``lsrc train-rllib --goals`` trains on either. Both
teams get the same goals.

Per episode: the distinct targets any rover reached, the rovers immobilised, and the time
until the last driving rover finished or the episode ended (``limits.max_cycles``). A team
of several trained runs is aggregated as :func:`~lsrc_env.training.evaluate.aggregates` does
for scouts (IQM and mean over runs × fields, paired differences on the same fields,
stratified-bootstrap intervals).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from lsrc_env.config import EnvConfig, merge_overrides
from lsrc_env.missions.config import TeamConfig

__all__ = ["FIELDS", "GOAL_MODES", "SCOUT_MODES", "SHARES", "TEAM_METRICS", "TeamEpisode",
           "allocated_goals", "csv_text", "deadline_curve", "episode_goals", "evaluate_teams",
           "format_deadline_table",
           "format_team_tables", "heuristic_episode", "heuristic_label", "heuristic_spec",
           "learned_episode", "play_learned_episode",
           "targets_reached", "team_summary"]

#: The risk weight of the allocation's path cost without a ``mission.team`` section.
W_RISK = TeamConfig().w_risk

#: How the episode's goals are given to the rovers (module docstring).
GOAL_MODES = ("every", "allocated")

#: Whose scouts walk with a trained team's rovers (:func:`learned_episode`).
SCOUT_MODES = ("own", "still", "boustrophedon")

#: The per-episode metrics aggregated over fields (and trained runs).
TEAM_METRICS = {"targets_share": "targets reached (share)",
                "immobilised_share": "rovers immobilised (share)",
                "time_s": "mission time [s]"}


#: The metrics that are shares in [0, 1] (their t intervals are cut to it).
SHARES = ("targets_share", "immobilised_share")


@dataclass(frozen=True)
class TeamEpisode:
    """One team's episode on one field (one row of ``team_evaluation.csv``).

    Attributes:
        policy: the team's label. seed: the field's episode seed. goals: the goal mode.
        targets_total: the episode's science goals. targets_reached: distinct goals any
        rover reached. targets_share: their ratio. rovers: rovers sent to at least one
        goal. immobilised: rovers immobilised (of every rover). immobilised_share:
        immobilised / rovers. time_s: until the last driving rover finished or the episode
        ended [s]. budget_m: the scouts' summed walking budget [m] (the rows' grouping key
        for :func:`~lsrc_env.training.evaluate.aggregates`).
    """

    policy: str
    seed: int
    goals: str
    targets_total: int
    targets_reached: int
    targets_share: float
    rovers: int
    immobilised: int
    immobilised_share: float
    time_s: float
    budget_m: float


def heuristic_spec(spec: str) -> tuple[str, str]:
    """A heuristic team's ``--planners`` entry as ``(planner, hold)``: ``"grid"`` is the
    grid planner's rovers holding before unknown ground as the mission's ``closed_loop``
    says; ``"grid:deadline"`` / ``"grid:never"`` override its ``hold``
    (:attr:`~lsrc_env.missions.config.ClosedLoopConfig.hold`: hold only while the rest of
    the plan fits before the episode's end; never hold). ``hold`` is ``""`` without a
    suffix.

    Raises:
        ValueError: an unknown hold mode (naming the allowed ones).
    """
    from lsrc_env.missions.config import HOLD_MODES

    planner, sep, hold = spec.partition(":")
    if sep and hold not in HOLD_MODES:
        raise ValueError(f"heuristic team {spec!r}: the hold after ':' must be one of "
                         f"{list(HOLD_MODES)}, got {hold!r}")
    return planner, hold


def heuristic_label(planner: str) -> str:
    """The label of the heuristic team of ``planner`` (an entry of ``--planners``, e.g.
    ``"grid"`` → ``heuristic_grid``, ``"grid:deadline"`` → ``heuristic_grid_deadline``)."""
    name, hold = heuristic_spec(planner)
    return f"heuristic_{name}" + (f"_{hold}" if hold else "")


def _w_risk(mission) -> float:
    """The allocation's risk weight: the mission's ``team.w_risk``, else :data:`W_RISK`."""
    return mission.team.w_risk if mission.team is not None else W_RISK


def _check_goal_mode(goals: str) -> None:
    if goals not in GOAL_MODES:
        raise ValueError(f"goals must be one of {list(GOAL_MODES)}, got {goals!r}")


def allocated_goals(core, w_risk: float = W_RISK) -> dict[str, np.ndarray]:
    """The episode's targets split among the rovers on their maps as they are now (at the
    start: before any footstep) and set as their goals: sequential rounds of a
    minimum-cost assignment of risk-weighted path costs, each metre weighted ``1 +
    w_risk`` · P(stuck), obstacles impassable, every rover given at least one target
    (:meth:`~lsrc_env.env.core.ScoutRoverCore.allocate_goals`, what the env does at reset
    with ``science.goal_assignment: allocated``). ``{rover: (k, 2) goals in visiting order
    [m]}``."""
    return core.allocate_goals(w_risk)


def episode_goals(core, goals: str, w_risk: float = W_RISK) -> dict[str, np.ndarray]:
    """Every rover's goals for ``goals`` mode (:data:`GOAL_MODES`), set in the env:
    ``every``, each rover every target of the episode; ``allocated``,
    :func:`allocated_goals`."""
    _check_goal_mode(goals)
    if goals == "allocated":
        return allocated_goals(core, w_risk)
    out = {n: core.targets_xy for n in core.rover_names}
    for name, g in out.items():
        core.set_goals(name, g)
    return out


def _goal_key(p) -> tuple[float, float]:
    """A goal (x, y) [m] as a set key (rounded to 1 µm: the same goal in two rovers' lists)."""
    return round(float(p[0]), 6), round(float(p[1]), 6)


def targets_reached(core, goals: dict[str, np.ndarray]) -> int:
    """Distinct goals reached by any rover of ``goals`` (each rover visits its goals in
    order, so its first ``goals_reached`` are the ones it reached)."""
    reached = set()
    for name in goals:
        r = core.rover_state(name)
        reached.update(map(_goal_key, np.asarray(r.goals_xy)[:r.goals_reached]))
    return len(reached)


def _episode_row(label: str, seed: int, goals_mode: str, core, goals: dict) -> TeamEpisode:
    total = len({_goal_key(p) for g in goals.values() for p in g})
    reached = targets_reached(core, goals)
    stuck = sum(bool(core.rover_state(n).stuck) for n in core.rover_names)
    budget = float(sum(s.budget_m for s in core.cfg.scouts))
    return TeamEpisode(
        policy=label, seed=int(seed), goals=goals_mode, targets_total=total,
        targets_reached=reached, targets_share=reached / total if total else math.nan,
        rovers=len(goals), immobilised=stuck,
        immobilised_share=stuck / len(goals) if goals else math.nan,
        time_s=float(core.episode.t_s), budget_m=budget)


def _env(env_cfg: EnvConfig, seed: int):
    from lsrc_env.views.pettingzoo import ScoutRoverParallelEnv

    env = ScoutRoverParallelEnv(config=env_cfg)
    env.reset(seed=int(seed))
    return env


def heuristic_episode(env_cfg: EnvConfig, mission, seed: int, planner: str = "grid",
                      goals: str = "allocated") -> TeamEpisode:
    """The heuristic team on field ``seed``: boustrophedon strips and closed-loop
    ``planner`` rovers (module docstring; ``planner`` may carry a hold mode,
    :func:`heuristic_spec`). ``mission``: the config's MissionConfig (its
    ``lane_spacing_m``, ``closed_loop`` and ``team.w_risk``)."""
    from lsrc_env.missions.closed_loop import closed_loop_scouts, closed_loop_team_run

    name, hold = heuristic_spec(planner)
    settings = (mission.closed_loop.model_copy(update={"hold": hold}) if hold
                else mission.closed_loop)
    env = _env(env_cfg, seed)
    core = env.core
    w_risk = _w_risk(mission)
    g = episode_goals(core, goals, w_risk)
    closed_loop_team_run(env, name, g, settings,
                         closed_loop_scouts(core, mission, "boustrophedon"))
    return _episode_row(heuristic_label(planner), seed, goals, core, g)


def learned_episode(env_cfg: EnvConfig, policy, seed: int, label: str,
                    goals: str = "allocated", w_risk: float = W_RISK, scouts: str = "own",
                    mission=None) -> TeamEpisode:
    """A trained team on field ``seed``: ``policy.act(obs)`` (a
    :class:`~lsrc_env.training.rllib.TeamPolicy`) for every agent every step until every
    rover has finished or the episode ends.

    ``scouts`` (:data:`SCOUT_MODES`): ``"own"`` (the team's scout policy), ``"still"`` (the
    scouts stand at their starts) or ``"boustrophedon"`` (the heuristic team's strips, which
    need ``mission``): what the trained rovers do behind other scouts.
    """
    core, g = play_learned_episode(env_cfg, policy, seed, goals, w_risk, scouts, mission)
    return _episode_row(label, seed, goals, core, g)


def play_learned_episode(env_cfg: EnvConfig, policy, seed: int, goals: str = "allocated",
                         w_risk: float = W_RISK, scouts: str = "own", mission=None
                         ) -> tuple[Any, dict[str, np.ndarray]]:
    """:func:`learned_episode`'s episode, returning the env's core at its end (the rovers'
    logs, e.g. to trace a miss) and each rover's goals instead of the row."""
    from lsrc_env.missions.closed_loop import closed_loop_scouts

    if scouts not in SCOUT_MODES:
        raise ValueError(f"scouts must be one of {list(SCOUT_MODES)}, got {scouts!r}")
    if scouts == "boustrophedon" and mission is None:
        raise ValueError("scouts='boustrophedon' walks the mission's strips: pass mission "
                         "(the config's MissionConfig, from load_mission)")
    env = _env(env_cfg, seed)
    core = env.core
    g = episode_goals(core, goals, w_risk)
    walkers = (dict(zip(core.scout_names, closed_loop_scouts(core, mission, "boustrophedon")))
               if scouts == "boustrophedon" else {})
    obs = {a: core.observe(a) for a in env.agents}
    still = np.zeros(2, dtype=np.float32)
    while any(r in env.agents for r in g):
        acts = policy.act({a: obs[a] for a in env.agents})
        if scouts != "own":
            for n in core.scout_names:
                if n in acts:
                    w = walkers.get(n)
                    acts[n] = (w.act(obs[n], core.estimated_maps(n))
                               if w is not None and not w.finished else still)
        obs, _, _, _, _ = env.step(acts)
    return core, g


def evaluate_teams(env_cfg: EnvConfig, mission, seeds: list[int], planners: list[str],
                   learned: dict[str, object], goals: str = "allocated",
                   max_cycles: int | None = None,
                   progress: Callable[[str], None] | None = None,
                   scouts: str = "own") -> list[dict]:
    """Every team on every field of ``seeds``: rows (dicts of :class:`TeamEpisode`).

    Args:
        env_cfg: the team config. mission: its MissionConfig.
        seeds: the fields' episode seeds (e.g. ``episode_seeds(Split.TEST, n, run_seed=K)``).
        planners: one heuristic team per planner (``"grid"``, ``"naive"``, ...).
        learned: ``{label: TeamPolicy}``: one trained team per entry.
        goals: :data:`GOAL_MODES`.
        max_cycles: the episode length (None: the config's ``limits.max_cycles``).
        progress: called with one line per finished episode (None: silent).
        scouts: whose scouts walk with the trained rovers (:data:`SCOUT_MODES`).
    """
    _check_goal_mode(goals)
    if max_cycles is not None:
        env_cfg = merge_overrides(env_cfg, {"limits": {"max_cycles": int(max_cycles)}})
    w_risk = _w_risk(mission)
    rows = []
    for k, seed in enumerate(seeds):
        for planner in planners:
            rows.append(asdict(heuristic_episode(env_cfg, mission, seed, planner, goals)))
        for label, policy in learned.items():
            rows.append(asdict(learned_episode(env_cfg, policy, seed, label, goals, w_risk,
                                               scouts, mission)))
        if progress is not None:
            done = [r for r in rows if r["seed"] == seed]
            progress(f"field {k + 1}/{len(seeds)}: " + ", ".join(
                f"{r['policy']} {r['targets_reached']}/{r['targets_total']}"
                + (f" ({r['immobilised']} stuck)" if r["immobilised"] else "")
                for r in done))
    return rows


#: The columns of ``team_evaluation.csv`` (the fields of :class:`TeamEpisode`).
FIELDS = list(TeamEpisode.__dataclass_fields__)


def csv_text(rows: list[dict]) -> str:
    """``rows`` as the text of a CSV file with the :data:`FIELDS` header."""
    from lsrc_env.training import evaluate

    return evaluate.csv_text(rows, FIELDS)


def _none(x):
    return None if isinstance(x, float) and not math.isfinite(x) else x


def team_summary(rows: list[dict], meta: dict, heuristics: list[str],
                 methods: dict[str, list[str]], trained: dict[str, int] | None = None) -> dict:
    """``team_summary.json``: per team (every label in the rows) the mean of each
    :data:`TEAM_METRICS` metric with its 95 % t interval over fields (a share's cut to
    [0, 1], a difference of shares to [-1, 1]), and its paired
    differences against each heuristic team on the same fields (95 % t intervals); per
    trained team of two or more runs, :func:`~lsrc_env.training.evaluate.aggregates` over
    its runs (IQM, mean, paired differences, stratified-bootstrap intervals)."""
    from lsrc_env.stats import t_interval
    from lsrc_env.training.evaluate import aggregates, paired

    teams: dict = {}
    for label in dict.fromkeys(r["policy"] for r in rows):
        mine = [r for r in rows if r["policy"] == label]
        entry: dict = {"episodes": len(mine),
                       "targets_reached": int(sum(r["targets_reached"] for r in mine)),
                       "targets_total": int(sum(r["targets_total"] for r in mine)),
                       "immobilised": int(sum(r["immobilised"] for r in mine)),
                       "rovers": int(sum(r["rovers"] for r in mine))}
        budget = mine[0]["budget_m"]
        for m in TEAM_METRICS:
            mean, lo, hi, n = t_interval([r[m] for r in mine])
            if m in SHARES:  # a share's interval is cut to [0, 1]
                lo, hi = max(lo, 0.0), min(hi, 1.0)
            entry[m] = {"mean": _none(mean), "ci_low": _none(lo), "ci_high": _none(hi),
                        "n": n}
            for h in heuristics:
                if h != label:
                    d = paired(rows, label, m, budget, h)
                    if m in SHARES:  # a difference of shares lies in [-1, 1]
                        d["ci_low"] = max(d["ci_low"], -1.0)
                        d["ci_high"] = min(d["ci_high"], 1.0)
                    entry[m][f"paired_vs_{h}"] = {k: _none(v) for k, v in d.items()}
        teams[label] = entry
    out = {"meta": meta, "heuristics": list(heuristics), "teams": teams, "methods": {}}
    for name, runs in methods.items():
        if len(runs) >= 2:
            out["methods"][name] = aggregates(rows, runs, heuristics,
                                              (trained or {}).get(name),
                                              metrics=tuple(TEAM_METRICS))
    return out


def format_team_tables(summary: dict) -> str:
    """The text tables of :func:`team_summary`: every team's means [95 % t CI], the paired
    differences against each heuristic team, and each trained team's aggregate over its
    runs."""
    from lsrc_env.training.evaluate import _table, format_aggregates

    def ci(d: dict, key: str = "mean", sign: str = "") -> str:
        if d.get(key) is None:
            return "n/a"
        if d.get("ci_low") is None:
            return f"{d[key]:{sign}.3f} ({d['n']})"
        return f"{d[key]:{sign}.3f} [{d['ci_low']:{sign}.2f}, {d['ci_high']:{sign}.2f}]"

    teams = summary["teams"]
    head = ["team", "targets", "targets share", "immobilised", "immobilised share",
            "time s"]
    lines = [[label, f"{e['targets_reached']}/{e['targets_total']}", ci(e["targets_share"]),
              f"{e['immobilised']}/{e['rovers']}", ci(e["immobilised_share"]),
              ci(e["time_s"])] for label, e in teams.items()]
    parts = [_table("teams on the same fields (means, 95 % t intervals over fields):", head,
                    lines)]
    for h in summary["heuristics"]:
        key = f"paired_vs_{h}"
        rows = [[label, ci(e["targets_share"][key], "diff", "+"),
                 ci(e["immobilised_share"][key], "diff", "+"),
                 ci(e["time_s"][key], "diff", "+")]
                for label, e in teams.items() if key in e["targets_share"]]
        if rows:
            parts.append(_table(f"paired differences against {h} (same fields):",
                                ["team", "Δtargets share", "Δimmobilised share", "Δtime s"],
                                rows))
    for name, agg in summary["methods"].items():
        parts.append(format_aggregates(name, agg))
    return "\n\n".join(parts)


def _point(d: dict, key: str = "mean") -> dict:
    return {"mean": d.get(key), "ci_low": d.get("ci_low"), "ci_high": d.get("ci_high")}


def deadline_curve(summaries: dict[float, dict]) -> dict:
    """``team_deadlines.json``: the teams of several :func:`team_summary` runs that differ
    only in the episode's end (``{deadline [s]: summary}``), as curves over the deadline.

    Per team (each label of the summaries that is not one run of a trained team of several
    runs, and each such trained team as its aggregate over runs) and metric
    (``targets_share``, ``immobilised_share``): one ``{mean, ci_low, ci_high}`` per deadline
    (t intervals over fields for one run, stratified-bootstrap intervals over runs × fields
    for an aggregate). Per trained team of several runs and deadline, ``verdict``: its
    paired differences in targets share against every heuristic team, and whether each
    interval's lower end is above 0 (``beats_every_heuristic``: all of them are).
    """
    deadlines = sorted(summaries)
    first = summaries[deadlines[0]]
    heuristics = list(first["heuristics"])
    runs = {r for m in first["methods"].values() for r in m["runs"]}
    curves: dict = {}
    for label in first["teams"]:
        if label in runs:
            continue
        curves[label] = {m: [_point(summaries[t]["teams"][label][m]) for t in deadlines]
                         for m in SHARES}
    verdict: dict = {}
    for name in first["methods"]:
        aggs = [next(iter(summaries[t]["methods"][name]["by_budget"].values()))
                for t in deadlines]
        curves[name] = {m: [_point(a[m]["mean"], "estimate") for a in aggs] for m in SHARES}
        verdict[name] = []
        for t, a in zip(deadlines, aggs):
            vs = {h: _point(a["targets_share"][f"paired_vs_{h}"], "diff") for h in heuristics}
            verdict[name].append({
                "deadline_s": t, "targets_share_vs": vs,
                "beats_every_heuristic": bool(vs) and all(
                    v["ci_low"] is not None and v["ci_low"] > 0 for v in vs.values())})
    return {"deadlines_s": deadlines, "heuristics": heuristics, "teams": curves,
            "verdict": verdict, "meta": {k: v for k, v in first["meta"].items()
                                         if k != "max_cycles"}}


def format_deadline_table(curve: dict) -> str:
    """The text table of :func:`deadline_curve`: per team and deadline, the targets share and
    the immobilised share (means [95 % intervals]), and each trained team's verdict."""
    from lsrc_env.training.evaluate import _table

    def ci(d: dict) -> str:
        if d["mean"] is None:
            return "n/a"
        if d["ci_low"] is None:
            return f"{d['mean']:.3f}"
        return f"{d['mean']:.3f} [{d['ci_low']:.2f}, {d['ci_high']:.2f}]"

    head = ["team", "metric", *[f"{t:g} s" for t in curve["deadlines_s"]]]
    rows = [[label, m.replace("_share", ""), *map(ci, c[m])]
            for label, c in curve["teams"].items() for m in SHARES]
    parts = [_table("targets reached and rovers immobilised by the episode's end:", head, rows)]
    for name, points in curve["verdict"].items():
        vrows = [[f"{p['deadline_s']:g} s", *[
            f"{v['mean']:+.3f} [{v['ci_low']:+.2f}, {v['ci_high']:+.2f}]"
            if v["ci_low"] is not None else "n/a" for v in p["targets_share_vs"].values()],
            "yes" if p["beats_every_heuristic"] else "no"] for p in points]
        parts.append(_table(f"{name}: paired Δ targets share against each heuristic team "
                            f"(stratified bootstrap over runs × fields):",
                            ["deadline", *curve["heuristics"], "beats every heuristic"], vrows))
    return "\n\n".join(parts)
