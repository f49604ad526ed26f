"""Scout evaluation on held-out fields: map quality, hazard detection and rover success.

``lsrc evaluate --policy MODEL.zip|boustrophedon|random|greedy_ig [...] --episodes N [--config C]
[--budgets 10 20 30 40] [--out DIR]``

Each episode runs ``scout_rover_v0`` on the field of one test-split seed
(:mod:`lsrc_env.training.seeds`; never drawn in training), with the same field, starts and
goals as ``ScoutCoverage-v0`` would have for that seed. The scout walks under the policy
while the rovers wait; each time its walked distance reaches a budget the maps are scored:

- ``rmse_ncm3``: RMSE of the estimated mean against the true strength at the map cells;
  ``mean_std_ncm3``: the mean latent std of the map;
- hazard detection: estimated obstacles (P(stuck) of the rover's model on the scout's map
  above ``risk.threshold``) against the true obstacles (the TRUE strength through the same
  rover model: α < α*), as ``recall``/``precision`` over the whole field and
  ``route_recall``/``route_precision`` within ``corridor_m`` of the rover's start->goal
  route (the rover-relevant area); ``route_recall_at_p`` is the largest route recall of
  any P(stuck) threshold whose route precision is at least ``min_precision`` (recall at the
  same precision for every policy). Slopes are left out of both sides (known beforehand);
- ``rover_success``: from a copy of the env at that moment, the rover plans on the scout's
  map (``planner``, default the paper's potential field) and drives on the true field
  (:func:`lsrc_env.missions.scout_first.rover_run`); success is every goal reached without
  being stuck.

- ``rover_stuck``: that run ended immobilised (the immobilised share).

The truth is read only for scoring. Writes ``evaluation.csv`` (one row per policy, episode
and budget) and ``comparison.png`` (together: both or neither), and prints mean ± 95 % CI
per policy and budget, the paired differences against every built-in scout evaluated
(:func:`format_paired`) and, for a method given as several trained runs, the aggregates over
its runs (:func:`aggregates`: IQM and paired differences with stratified-bootstrap
intervals). Policies are told apart by name (:func:`policy_labels`); a run's ``method``
column names the method it belongs to.
"""

from __future__ import annotations

import copy
import csv
import io
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from lsrc_env.agents.policies import ScoutPolicy
from lsrc_env.config import EnvConfig, merge_overrides
from lsrc_env.errors import shown
from lsrc_env.geometry import polyline_distance
from lsrc_env.missions.scout_first import rover_run
from lsrc_env.stats import BOOTSTRAP_REPS, stratified_bootstrap, t_interval, wilson_interval
from lsrc_env.training.seeds import core_seed
from lsrc_env.views.pettingzoo import ScoutRoverParallelEnv

__all__ = ["BASELINES", "EpisodeTrace", "EvalSettings", "aggregates", "baselines_of",
           "check_observations", "csv_text", "evaluate", "evaluate_episode",
           "evaluation_config", "evaluation_planner", "format_aggregates", "format_paired",
           "format_summary", "interval", "is_baseline", "method_of", "paired",
           "policy_labels", "pooled", "recall_at_precision", "summarise", "summary_json"]

#: Columns of ``evaluation.csv``.
FIELDS = ("policy", "method", "split", "episode", "seed", "budget_m", "walked_m", "reached",
          "footsteps", "rmse_ncm3", "mean_std_ncm3", "hazard_cells", "recall", "precision",
          "route_hazard_cells", "route_detected_cells", "route_hits", "route_recall",
          "route_precision", "route_recall_at_p",
          "rover_success", "rover_stuck", "rover_goals", "rover_time_s")

#: Metrics in the printed table and the figure, with their labels.
SUMMARY_METRICS = {
    "rmse_ncm3": "map RMSE (N/cm³)",
    "mean_std_ncm3": "mean latent std (N/cm³)",
    "route_recall": "hazard recall, route corridor",
    "route_recall_at_p": "route recall at precision ≥ p",
    "rover_success": "rover success rate",
    "rover_stuck": "rover immobilised share",
}


#: What the scouts' route channel shows during an evaluation episode (:class:`EvalSettings`).
ROVER_PLANS = ("line", "live")


@dataclass(frozen=True)
class EvalSettings:
    """How episodes are scored.

    Attributes:
        budgets_m: walked distances (m, increasing) at which the maps are scored; the
            scout's budget is set to the largest.
        planner: the rover's planner for the success test.
        rover_time_s: time the rover is given to reach its goals.
        corridor_m: half-width of the route corridor (m).
        min_precision: precision target of ``route_recall_at_p``.
        max_scout_steps_factor: a policy gets this many times the full-speed step count
            of the largest budget before the remaining budgets are scored as reached.
        rover_index: which configured rover plans on the scout's map.
        rover_plans: what the scouts' route channel shows while the scout walks: ``"line"``,
            the rover's start→goals line; ``"live"``, the plans of a closed-loop rover
            standing at its start
            (:func:`~lsrc_env.missions.closed_loop.closed_loop_rover`, default
            :class:`~lsrc_env.missions.config.ClosedLoopConfig`): it plans on the scout's live map
            and re-plans when the risk along its route changes, publishing every plan
            (``core.set_plan``), as the rover of closed-loop training
            (``rover_agent: closed_loop``) does.
    """

    budgets_m: tuple[float, ...] = (10.0, 20.0, 30.0, 40.0)
    planner: str = "potential_field"
    rover_time_s: float = 120.0
    corridor_m: float = 1.0
    min_precision: float = 0.9
    max_scout_steps_factor: float = 3.0
    rover_index: int = 0
    rover_plans: str = "line"

    def __post_init__(self) -> None:
        b = np.asarray(self.budgets_m, dtype=float)
        if b.ndim != 1 or len(b) == 0 or not np.all(np.isfinite(b)) or np.any(b <= 0) or \
                np.any(np.diff(b) <= 0):
            raise ValueError(f"budgets_m must be positive, finite and increasing, got "
                             f"{self.budgets_m}")
        for name in ("rover_time_s", "corridor_m", "max_scout_steps_factor"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (isinstance(value, int | float | np.number)
                                               and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {shown(value)}")
        if self.rover_plans not in ROVER_PLANS:
            raise ValueError(f"rover_plans must be one of {', '.join(ROVER_PLANS)}, got "
                             f"{shown(self.rover_plans)}")
        if not 0 < self.min_precision <= 1:
            raise ValueError(f"min_precision must be in (0, 1], got {self.min_precision}")
        from lsrc_env.planning import available_planners

        if self.planner not in available_planners():
            raise ValueError(f"unknown planner {self.planner!r}; registered: "
                             f"{', '.join(available_planners())}")


def recall_at_precision(scores: np.ndarray, truth: np.ndarray, min_precision: float) -> float:
    """Largest recall over thresholds ``scores >= t`` whose precision is >= ``min_precision``.

    Args:
        scores: (n,) detection scores (here P(stuck)); ties share a threshold.
        truth: (n,) bool, the true positives.
        min_precision: in (0, 1].

    Returns:
        The recall in [0, 1]; 0 if no threshold is precise enough; NaN without positives.
    """
    scores = np.asarray(scores, dtype=float).ravel()
    truth = np.asarray(truth, dtype=bool).ravel()
    if scores.shape != truth.shape:
        raise ValueError(f"scores {scores.shape} and truth {truth.shape} must match")
    positives = int(truth.sum())
    if positives == 0:
        return math.nan
    order = np.argsort(-scores, kind="stable")
    s, t = scores[order], truth[order]
    tp = np.cumsum(t)
    fp = np.cumsum(~t)
    last = np.r_[s[1:] != s[:-1], True]  # the last index of each tie group is a threshold
    precision = tp[last] / (tp[last] + fp[last])
    ok = precision >= min_precision
    return float(tp[last][ok].max() / positives) if ok.any() else 0.0


def _ratio(num: int, den: int) -> float:
    return num / den if den else math.nan


def true_critical_alpha_ncm3(core, rover_index: int) -> float:
    """The TRUE strength below which rover ``rover_index`` is stranded on uniform ground
    [N/cm³]: the terramechanics truth's (``truth.model: terramechanics``), else its risk
    model's (the truth is the model)."""
    dyn = core.rover_dynamics
    if hasattr(dyn, "vehicles"):
        return float(dyn.vehicles[rover_index].critical_alpha_ncm3())
    return float(core.rover_models[rover_index].critical_alpha_ncm3)


def episode_config(env_cfg: EnvConfig, settings: EvalSettings) -> EnvConfig:
    """``env_cfg`` with the scout's budget at the largest budget and room for the rover run."""
    from lsrc_env.sensing.footstep import GAITS

    step_m = GAITS[env_cfg.scouts[0].gait].speed_mps * env_cfg.limits.dt_s
    scout_steps = math.ceil(settings.max_scout_steps_factor * settings.budgets_m[-1] / step_m)
    rover_steps = math.ceil(settings.rover_time_s / env_cfg.limits.dt_s)
    scouts = [s.model_dump() for s in env_cfg.scouts]
    scouts[0]["budget_m"] = float(settings.budgets_m[-1])
    return merge_overrides(env_cfg, {"scouts": scouts, "limits": {
        "max_cycles": scout_steps + rover_steps + 10}})


@dataclass(frozen=True)
class EpisodeTrace:
    """What one evaluated episode looked like, for figures (the truth for display only).

    Attributes:
        policy: policy name. extent: (xmin, xmax, ymin, ymax) m.
        log10_alpha: (ny, nx) log10 of the true strength [N/cm³] at the field cells.
        trail_xy: (T, 2) the scout's positions. route_xy: (k+1, 2) rover start and goals.
        true_obstacle, detected: (my, mx) bool at the map cells, at the largest budget.
    """

    policy: str
    extent: tuple[float, float, float, float]
    log10_alpha: np.ndarray
    trail_xy: np.ndarray
    route_xy: np.ndarray
    true_obstacle: np.ndarray
    detected: np.ndarray


def _live_planner(core, rover: str, settings: EvalSettings):
    """With ``settings.rover_plans == "live"``: a callable (of the step's observations) that
    lets a closed-loop rover standing at its start plan on the live maps and publish its
    plans (its command is dropped: the rover drives after the scout), returning whether it
    published a new plan; else None."""
    if settings.rover_plans != "live":
        return None
    from lsrc_env.agents.closed_loop_rover import StandingRover
    from lsrc_env.missions.closed_loop import closed_loop_rover
    from lsrc_env.missions.config import ClosedLoopConfig

    agent = StandingRover(closed_loop_rover(core, rover, settings.planner, ClosedLoopConfig(),
                                            mapping=lambda: True))
    return lambda obs: agent.plan(obs[rover], core.estimated_maps(rover))


def evaluate_episode(env_cfg: EnvConfig, policy: ScoutPolicy, seed: int,
                     settings: EvalSettings = EvalSettings(),
                     traces: list[EpisodeTrace] | None = None) -> list[dict]:
    """Score one episode of ``policy`` on the field of episode seed ``seed``.

    Args:
        env_cfg: the environment (one scout and at least one rover; see
            :func:`episode_config` for what is changed).
        policy: the scout policy.
        seed: an episode seed (a ``ScoutCoverage-v0`` reset seed).
        settings: budgets and scoring settings.
        traces: if given, an :class:`EpisodeTrace` of the episode is appended.

    Returns:
        One dict per budget with the :data:`FIELDS` (``policy``, ``split``, ``episode``
        left for the caller).
    """
    cfg = episode_config(env_cfg, settings)
    if not cfg.scouts or not cfg.rovers:
        raise ValueError("evaluation needs a config with at least one scout and one rover")
    env = ScoutRoverParallelEnv(config=cfg)
    obs, _ = env.reset(seed=core_seed(seed))
    core = env.core
    scout = core.scout_names[0]
    ri = settings.rover_index
    if not 0 <= ri < len(cfg.rovers):
        raise ValueError(f"rover_index {ri} names no rover (the config has {len(cfg.rovers)})")
    rover = core.rover_names[ri]
    thr = cfg.risk.threshold
    # Scoring only: the true strength at the map cells and where the truth physics strands
    # this rover (below the ground truth's critical strength; with the risk-model truth, its
    # model's).
    truth = core.episode.field.alpha_at(core.episode.grid.xy).reshape(core.episode.grid.shape)
    true_obstacle = truth < true_critical_alpha_ncm3(core, ri)
    corridor = (polyline_distance(core.episode.grid.xy, core.episode.routes_xy[ri])
                <= settings.corridor_m).reshape(core.episode.grid.shape)
    route_truth = true_obstacle[corridor]
    goals = core.rover_state(rover).goals_xy.copy()

    def score(budget: float) -> dict:
        maps = core.estimated_maps(rover)
        detected = maps.p_stuck > thr  # the strength part of the obstacle map (no slopes)
        hit = detected & true_obstacle
        route_det = detected[corridor]
        run, _ = rover_run(copy.deepcopy(env), rover, settings.planner, goals,
                           settings.rover_time_s, progress=False)
        s = core.episode.scouts[0]
        return {
            "seed": seed, "budget_m": budget, "walked_m": s.walked_m,
            "reached": bool(s.walked_m >= budget - 1e-6), "footsteps": s.footsteps,
            "rmse_ncm3": float(np.sqrt(np.mean((maps.mean_ncm3 - truth) ** 2))),
            "mean_std_ncm3": float(maps.std_ncm3.mean()),
            "hazard_cells": int(true_obstacle.sum()),
            "recall": _ratio(int(hit.sum()), int(true_obstacle.sum())),
            "precision": _ratio(int(hit.sum()), int(detected.sum())),
            "route_hazard_cells": int(route_truth.sum()),
            "route_detected_cells": int(route_det.sum()),
            "route_hits": int((route_det & route_truth).sum()),
            "route_recall": _ratio(int((route_det & route_truth).sum()), int(route_truth.sum())),
            "route_precision": _ratio(int((route_det & route_truth).sum()),
                                      int(route_det.sum())),
            "route_recall_at_p": recall_at_precision(maps.p_stuck[corridor], route_truth,
                                                     settings.min_precision),
            "rover_success": float(run.goals_reached == run.goals_total and not run.stuck),
            "rover_stuck": float(run.stuck), "rover_goals": run.goals_reached,
            "rover_time_s": run.time_s,
        }

    policy.reset(core.episode_context(scout, seed))
    step_m = core.gaits[0].speed_mps * cfg.limits.dt_s
    max_steps = math.ceil(settings.max_scout_steps_factor * settings.budgets_m[-1] / step_m)
    pending = list(settings.budgets_m)
    rows: list[dict] = []
    planning = _live_planner(core, rover, settings)
    for _ in range(max_steps + 1):
        if planning is not None and rover in env.agents and planning(obs):
            obs[scout] = core.observe(scout)  # a new plan shows in the route channel at once
        while pending and core.episode.scouts[0].walked_m >= pending[0] - 1e-6:
            rows.append(score(pending.pop(0)))
        if not pending or scout not in env.agents:
            break
        acts = {a: np.zeros(2) for a in env.agents}
        acts[scout] = np.asarray(policy.act(obs[scout], core.estimated_maps(scout)), dtype=float)
        obs, *_ = env.step(acts)
    rows += [score(b) for b in pending]  # budgets the policy never walked (reached=False)
    if traces is not None:
        traces.append(EpisodeTrace(
            policy=policy.name, extent=core.episode.field.extent,
            log10_alpha=np.log10(core.episode.field.alpha_ncm3),
            trail_xy=np.asarray(core.episode.scouts[0].trail_xy),
            route_xy=core.episode.routes_xy[ri].copy(),
            true_obstacle=true_obstacle, detected=core.estimated_maps(rover).p_stuck > thr))
    return rows


def evaluate(policies: list[ScoutPolicy], env_cfg: EnvConfig, seeds: list[int],
             settings: EvalSettings = EvalSettings(), split: str = "test",
             progress: bool = True, traces: list[EpisodeTrace] | None = None) -> list[dict]:
    """Every policy on every seed (the same fields for all); rows of :data:`FIELDS`.

    ``traces``, if given, receives the :class:`EpisodeTrace` of each policy's first episode.
    A row's ``method`` is the policy's ``method`` attribute (the recipe a trained run
    belongs to, :func:`method_of`), else its name.

    Raises:
        ValueError: two policies with the same name (their rows would be pooled as one; see
            :func:`policy_labels`).
    """
    names = [p.name for p in policies]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ValueError(f"policies must have distinct names (rows are labelled by them), got "
                         f"{', '.join(map(repr, twice))} more than once")
    rows = []
    bar = tqdm(total=len(policies) * len(seeds), desc="evaluating", unit="episode",
               disable=not progress)
    for policy in policies:
        for k, seed in enumerate(seeds):
            for row in evaluate_episode(env_cfg, policy, seed, settings,
                                        traces=traces if k == 0 else None):
                rows.append({"policy": policy.name, "method": method_of(policy),
                             "split": split, "episode": k, **row})
            bar.update(1)
    bar.close()
    return rows


#: Metrics bounded to [0, 1] (their t intervals are clipped) and binary ones (Wilson).
_BOUNDED = {"recall", "precision", "route_recall", "route_precision", "route_recall_at_p"}
_BINARY = {"rover_success", "rover_stuck"}


def interval(values, metric: str, confidence: float = 0.95) -> tuple[float, float, float, int]:
    """Mean and confidence interval of one metric over episodes (NaNs left out).

    Binary metrics (rover success) get the Wilson score interval; the others Student's t
    over episodes, clipped at 0 (every metric is non-negative) and at 1 for ratios.

    Returns:
        ``(mean, low, high, n)``; NaNs when n = 0 (and for the t bounds when n = 1).
    """
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    n = len(v)
    if n == 0:
        return math.nan, math.nan, math.nan, 0
    mean = float(v.mean())
    if metric in _BINARY:
        lo, hi = wilson_interval(int(round(v.sum())), n, confidence)
        return mean, lo, hi, n
    mean, lo, hi, n = t_interval(v, confidence)
    if n < 2:
        return mean, lo, hi, n
    # Every metric here is >= 0; ratios are also <= 1.
    return mean, max(lo, 0.0), (min(hi, 1.0) if metric in _BOUNDED else hi), n


def pooled(rows: list[dict]) -> tuple[float, float]:
    """Route recall and precision over all cells of ``rows`` (hits / hazards, hits /
    detections): stable where single episodes hold few hazards."""
    hits = sum(r["route_hits"] for r in rows)
    return (_ratio(hits, sum(r["route_hazard_cells"] for r in rows)),
            _ratio(hits, sum(r["route_detected_cells"] for r in rows)))


def summarise(rows: list[dict], metrics=tuple(SUMMARY_METRICS)) -> dict:
    """``{policy: {metric: (budgets (B,), mean (B,), low (B,), high (B,))}}`` (95 %)."""
    out: dict = {}
    for policy in dict.fromkeys(r["policy"] for r in rows):
        mine = [r for r in rows if r["policy"] == policy]
        budgets = sorted({r["budget_m"] for r in mine})
        out[policy] = {}
        for m in (*metrics, "walked_m"):
            cis = np.array([interval([r[m] for r in mine if r["budget_m"] == b], m)[:3]
                            for b in budgets]).reshape(len(budgets), 3)
            out[policy][m] = (np.array(budgets), *cis.T)
    return out


def format_summary(rows: list[dict], metrics=tuple(SUMMARY_METRICS)) -> str:
    """A text table: one line per policy and budget; each metric as mean [95 % CI] over
    episodes ((n): episodes where it is defined, if not all), then the pooled route recall
    and precision."""
    head = ["policy", "budget_m", "walked_m", *metrics, "pooled_route_recall",
            "pooled_route_precision"]
    lines = []
    for policy in dict.fromkeys(r["policy"] for r in rows):
        mine = [r for r in rows if r["policy"] == policy]
        for b in sorted({r["budget_m"] for r in mine}):
            at = [r for r in mine if r["budget_m"] == b]
            cells = [policy, f"{b:g}", f"{np.mean([r['walked_m'] for r in at]):.1f}"]
            for m in metrics:
                mean, lo, hi, n = interval([r[m] for r in at], m)
                text = "n/a" if n == 0 else f"{mean:.3f} [{lo:.2f}, {hi:.2f}]"
                cells.append(text + ("" if n in (0, len(at)) else f" ({n})"))
            cells += [f"{v:.3f}" for v in pooled(at)]
            lines.append(cells)
    widths = [max(len(h), *(len(c[j]) for c in lines)) for j, h in enumerate(head)]
    fmt = lambda cells: "  ".join(c.rjust(w) for c, w in zip(cells, widths))  # noqa: E731
    return "\n".join([fmt(head), fmt(["-" * w for w in widths]), *map(fmt, lines)])


#: Metrics compared episode by episode against each baseline (same fields).
PAIRED_METRICS = ("route_recall", "route_recall_at_p", "rover_success", "rover_stuck")
#: The built-in scouts of ``lsrc evaluate --policy``: the baselines every other policy is
#: paired against (``boustrophedon:SPACING_M``, named ``boustrophedon_<S>m``, is one too).
BASELINES = ("route_leader", "greedy_ig", "random", "boustrophedon")
#: Metrics aggregated over the trained runs of a method (:func:`aggregates`).
AGGREGATE_METRICS = {"rover_success": "rover success", "rover_stuck": "immobilised"}


def is_baseline(name: str) -> bool:
    """Whether ``name`` is the name of a built-in scout (:data:`BASELINES`)."""
    return name in BASELINES or re.fullmatch(r"boustrophedon_[0-9.eE+-]+m", name) is not None


def baselines_of(rows: list[dict]) -> list[str]:
    """The built-in scouts among the rows' policies, in the order they were evaluated."""
    return [p for p in dict.fromkeys(r["policy"] for r in rows) if is_baseline(p)]


def method_of(policy) -> str:
    """The method a policy's rows belong to: its ``method`` attribute, else its name."""
    return getattr(policy, "method", None) or policy.name


def _baselines(rows: list[dict], baselines) -> list[str]:
    if baselines is None:
        return baselines_of(rows)
    return [baselines] if isinstance(baselines, str) else list(baselines)


def _paired_table(rows: list[dict], baseline: str, metrics) -> str:
    base = {(r["seed"], r["budget_m"]): r for r in rows if r["policy"] == baseline}
    others = [p for p in dict.fromkeys(r["policy"] for r in rows) if p != baseline]
    if not base or not others:
        return ""
    head = ["policy", "budget_m", *(f"Δ{m}" for m in metrics)]
    lines = []
    for policy in others:
        mine = [r for r in rows if r["policy"] == policy and (r["seed"], r["budget_m"]) in base]
        for b in sorted({r["budget_m"] for r in mine}):
            cells = [policy, f"{b:g}"]
            for m in metrics:
                d = paired(rows, policy, m, b, baseline)
                if d["n"] < 2:
                    cells.append("n/a")
                    continue
                cells.append(f"{d['diff']:+.3f} [{d['ci_low']:+.2f}, {d['ci_high']:+.2f}] "
                             f"({d['n']})")
            lines.append(cells)
    return _table(f"paired differences against {baseline} (same fields):", head, lines)


def _table(title: str, head: list[str], lines: list[list[str]]) -> str:
    widths = [max(len(h), *(len(c[j]) for c in lines)) for j, h in enumerate(head)]
    fmt = lambda cells: "  ".join(c.rjust(w) for c, w in zip(cells, widths))  # noqa: E731
    return "\n".join([title, fmt(head), fmt(["-" * w for w in widths]), *map(fmt, lines)])


def format_paired(rows: list[dict], baselines=None, metrics=PAIRED_METRICS) -> str:
    """Paired differences (policy − baseline) on the same fields, one table per baseline:
    mean [95 % t CI] (n) per policy and budget.

    Args:
        rows: evaluation rows.
        baselines: a baseline's name or several (default: every built-in scout evaluated,
            :func:`baselines_of`); one not evaluated gets no table.
        metrics: the metrics compared.

    Returns:
        The tables, a blank line apart; empty if no baseline was evaluated.
    """
    tables = [_paired_table(rows, b, metrics) for b in _baselines(rows, baselines)]
    return "\n\n".join(t for t in tables if t)


def policy_labels(specs: list[str], names: list[str]) -> list[str]:
    """A distinct label per ``lsrc evaluate --policy`` spec, for the rows, tables and figure.

    Args:
        specs: the ``--policy`` arguments (``MODEL.zip`` paths, ``boustrophedon``, ...).
        names: the names of the policies loaded from them (``ScoutPolicy.name``).

    A model file is labelled by its name without ``.zip``; models that share a file name
    (``a/final_model.zip b/final_model.zip``, the usual layout of training runs) by the
    shortest tail of their paths that tells them apart (``a/final_model``,
    ``b/final_model``). Other specs keep their policy's name.

    Raises:
        ValueError: the same policy given twice (the same model file, or two specs of the
            same built-in policy).
    """
    if len(specs) != len(names):
        raise ValueError(f"one name per spec: {len(specs)} specs, {len(names)} names")
    from lsrc_env.training.policies import is_model_path

    paths = [Path(s).resolve() if is_model_path(s) else None for s in specs]
    labels = [p.stem if p is not None else n for p, n in zip(paths, names)]
    for label in set(labels):
        group = [i for i, lab in enumerate(labels) if lab == label]
        if len(group) == 1:
            continue
        files = [paths[i] for i in group if paths[i] is not None]
        if len(group) - len(files) > 1 or len(set(files)) < len(files):
            raise ValueError(f"policy {label!r} is given twice ("
                             f"{' and '.join(specs[i] for i in group)})")
        # A tail of two parts or more holds a '/', so it is no built-in policy's name.
        stems = [f.with_suffix("").parts for f in files]
        depth = next(k for k in range(2, max(map(len, stems)) + 1)
                     if len({"/".join(parts[-k:]) for parts in stems}) == len(stems))
        for i in group:
            if paths[i] is not None:
                labels[i] = "/".join(paths[i].with_suffix("").parts[-depth:])
    return labels


def csv_text(rows: list[dict], fields: list[str] | None = None) -> str:
    """``rows`` as the text of a CSV file with the ``fields`` header (default
    :data:`FIELDS`)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=FIELDS if fields is None else fields,
                       lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def evaluation_config(config: str | None, policies: list) -> tuple[EnvConfig, str]:
    """The env config an evaluation runs on, and its label.

    A trained model carries the environment it learned in (``ModelPolicy.env_config``, from
    ``NAME.env.yaml`` beside ``NAME.zip``). Without ``config`` the models' environment is
    used (they must agree), or ``procedural`` when no model carries one; with ``config``
    (a YAML path or a shipped name: the world and the task) the models' ``observation``
    section replaces the config's, since what a policy observes belongs to the policy.

    Raises:
        ValueError: models trained in different environments (without ``config``) or with
            different observation settings.
    """
    from lsrc_env.config import resolve_config

    carried = [(p.name, p.env_config) for p in policies
               if getattr(p, "env_config", None) is not None]
    if config is None:
        if not carried:
            return resolve_config("procedural", None), "procedural"
        first = carried[0][1]
        other = [n for n, c in carried if c != first]
        if other:
            raise ValueError(f"models {carried[0][0]!r} and {other[0]!r} were trained in "
                             f"different environments: pass --config to evaluate them on one")
        return first, f"{carried[0][0]}'s training environment"
    cfg = resolve_config(config, None)
    if carried:
        obs = carried[0][1].observation
        other = [n for n, c in carried if c.observation != obs]
        if other:
            raise ValueError(f"models {carried[0][0]!r} and {other[0]!r} observe differently "
                             f"(observation settings); evaluate them separately")
        cfg = merge_overrides(cfg, {"observation": obs.model_dump()})
    return cfg, config


def evaluation_planner(planner: str | None, policies: list) -> str:
    """The rover's planner: ``planner`` if given, else the planner the models' rovers
    trained with (they must agree), else the paper's ``potential_field``.

    Raises:
        ValueError: models trained with different rover planners (without ``planner``).
    """
    return _from_models(planner, policies, "rover_planner", "potential_field",
                        "rover planners", "--planner")


def evaluation_rover_plans(rover_plans: str | None, policies: list) -> str:
    """The route channel's content (:attr:`EvalSettings.rover_plans`): ``rover_plans`` if
    given, else what the models' route channel showed in training (they must agree), else
    ``"line"``.

    Raises:
        ValueError: models trained with different route channels (without ``rover_plans``).
    """
    return _from_models(rover_plans, policies, "rover_plans", "line", "route channels",
                        "--rover-plans")


def _from_models(given, policies: list, attr: str, default: str, what: str, option: str):
    """``given`` if not None, else the models' ``attr`` (they must agree: a ValueError
    naming each model's ``what`` and the ``option`` to pass), else ``default``."""
    if given is not None:
        return given
    used = {p.name: getattr(p, attr) for p in policies if getattr(p, attr, None) is not None}
    if len(set(used.values())) > 1:
        raise ValueError(f"the models trained with different {what} "
                         f"({', '.join(f'{n}: {v}' for n, v in used.items())}): pass {option}")
    return next(iter(used.values()), default)


def check_observations(policies: list, env_cfg: EnvConfig) -> None:
    """Raise ValueError naming a model whose observation shape is not the scout's in
    ``env_cfg`` (a model trained with other observation settings)."""
    models = [p for p in policies if getattr(p, "model", None) is not None]
    if not models:
        return
    env = ScoutRoverParallelEnv(config=env_cfg)
    want = env.observation_space(env.possible_agents[0]).shape
    for p in models:
        have = tuple(p.model.observation_space.shape)
        if have != tuple(want):
            raise ValueError(f"model {p.name!r} observes {have} values, the scout of this "
                             f"config {tuple(want)}: it was trained with other observation "
                             f"settings (observation.route_aware, window_cells, layout); "
                             f"evaluate it on its own config or with its NAME.env.yaml beside it")


def paired(rows: list[dict], policy: str, metric: str, budget: float,
           baseline: str = "boustrophedon") -> dict:
    """Paired difference ``policy − baseline`` of ``metric`` at ``budget`` on the same
    fields: ``{diff, ci_low, ci_high, n}`` (95 % t interval over episodes; NaN bounds for
    n < 2)."""
    base = {r["seed"]: r[metric] for r in rows
            if r["policy"] == baseline and r["budget_m"] == budget}
    d = [r[metric] - base[r["seed"]] for r in rows
         if r["policy"] == policy and r["budget_m"] == budget and r["seed"] in base]
    mean, lo, hi, n = t_interval(d)
    return {"diff": mean, "ci_low": lo, "ci_high": hi, "n": n}


def _nan_none(x):
    return None if isinstance(x, float) and not math.isfinite(x) else x


def _runs_text(shown_runs: int, trained: int | None) -> str:
    return f"{shown_runs} shown" if trained is None else f"{trained} trained, {shown_runs} shown"


def aggregates(rows: list[dict], runs: list[str], baselines=None, trained: int | None = None,
               metrics=tuple(AGGREGATE_METRICS), confidence: float = 0.95,
               reps: int = BOOTSTRAP_REPS) -> dict:
    """The aggregate figures of one method over its trained runs (Agarwal et al. 2021).

    Per budget and metric: the interquartile mean (:func:`~lsrc_env.stats.iqm`) and the
    mean of the outcomes pooled over runs × fields, each with the 95 % percentile interval
    of a stratified bootstrap that resamples the fields within each run
    (:func:`~lsrc_env.stats.stratified_bootstrap`); and against each baseline the mean of
    the per-field differences (each run's outcome minus the baseline's on the same field,
    pooled over runs × fields) with the same bootstrap. The intervals are over fields with
    these runs fixed: they do not resample the trained runs.

    Args:
        rows: evaluation rows holding the runs' and the baselines' rows.
        runs: the policy labels of the method's runs.
        baselines: as :func:`format_paired`'s.
        trained: how many runs the recipe trained (``runs`` may show fewer); None: not said.
        metrics: the metrics aggregated (each defined on every field).

    Returns:
        ``{"runs": runs, "runs_shown": k, "runs_trained": trained, "by_budget": {"40":
        {metric: {"iqm": {estimate, ci_low, ci_high, n}, "mean": {...}, "paired_vs_<b>":
        {diff, ci_low, ci_high, n}, ...}}}}`` (NaN as None).
    """
    base_names = [b for b in _baselines(rows, baselines) if b not in runs]
    by_budget: dict = {}
    for b in sorted({r["budget_m"] for r in rows if r["policy"] in runs}):
        at = {run: {r["seed"]: r for r in rows if r["policy"] == run and r["budget_m"] == b}
              for run in runs}
        entry = {}
        for m in metrics:
            strata = [[r[m] for r in fields.values()] for fields in at.values()]
            out = {}
            for stat in ("iqm", "mean"):
                est, lo, hi, n = stratified_bootstrap(strata, stat, confidence, reps)
                out[stat] = {"estimate": _nan_none(est), "ci_low": _nan_none(lo),
                             "ci_high": _nan_none(hi), "n": n}
            for base in base_names:
                ref = {r["seed"]: r[m] for r in rows
                       if r["policy"] == base and r["budget_m"] == b}
                diffs = [[r[m] - ref[s] for s, r in fields.items() if s in ref]
                         for fields in at.values()]
                if not any(diffs):
                    continue
                est, lo, hi, n = stratified_bootstrap(diffs, "mean", confidence, reps)
                out[f"paired_vs_{base}"] = {"diff": _nan_none(est), "ci_low": _nan_none(lo),
                                            "ci_high": _nan_none(hi), "n": n}
            entry[m] = out
        by_budget[f"{b:g}"] = entry
    return {"runs": list(runs), "runs_shown": len(runs), "runs_trained": trained,
            "by_budget": by_budget}


def format_aggregates(method: str, agg: dict) -> str:
    """A text table of :func:`aggregates`: per budget and metric, IQM and mean over runs ×
    fields and the paired mean difference against each baseline, each [95 % stratified
    bootstrap CI] (n: runs × fields)."""
    bases = list(dict.fromkeys(k[len("paired_vs_"):] for e in agg["by_budget"].values()
                               for v in e.values() for k in v if k.startswith("paired_vs_")))
    head = ["method", "budget_m", "metric", "IQM", "mean", *(f"Δmean vs {b}" for b in bases)]

    def ci(d: dict, key: str, sign: str) -> str:
        if d[key] is None:
            return "n/a"
        if d["ci_low"] is None:
            return f"{d[key]:{sign}.3f} ({d['n']})"
        return f"{d[key]:{sign}.3f} [{d['ci_low']:{sign}.2f}, {d['ci_high']:{sign}.2f}] ({d['n']})"

    lines = []
    for b, entry in agg["by_budget"].items():
        for m, v in entry.items():
            cells = [method, b, AGGREGATE_METRICS.get(m, m), ci(v["iqm"], "estimate", ""),
                     ci(v["mean"], "estimate", "")]
            cells += [ci(v[f"paired_vs_{base}"], "diff", "+") if f"paired_vs_{base}" in v
                      else "n/a" for base in bases]
            lines.append(cells)
    title = (f"{method} over its runs ({_runs_text(agg['runs_shown'], agg['runs_trained'])}: "
             f"{', '.join(agg['runs'])}); IQM and mean over runs × fields, paired mean "
             f"differences on the same fields, 95 % stratified-bootstrap intervals (fields "
             f"resampled within each run):")
    return _table(title, head, lines)


def summary_json(rows: list[dict], meta: dict, baselines=None,
                 methods: dict[str, list[str]] | None = None,
                 trained: dict[str, int] | None = None) -> dict:
    """``summary.json`` of an evaluation.

    Per policy and budget: the summary metrics (:data:`SUMMARY_METRICS`, the rover success
    rate and immobilised share with Wilson 95 % CIs, the others with t CIs), the distance
    walked, and against each baseline evaluated (every built-in scout by default) but
    itself, paired on the same fields (95 % t intervals over fields), ``paired_vs_<b>`` of
    rover success and ``paired_immobilised_vs_<b>`` of the immobilised share, each
    ``{diff, ci_low, ci_high, n}``. The top-level ``policies`` entry holds the largest
    budget's figures; ``by_budget`` every budget's.

    ``methods`` (``{name: [its runs' policy labels]}``) adds ``methods``: for each method of
    two runs or more, :func:`aggregates` (``trained``: ``{name: runs trained}``).
    """
    names = list(dict.fromkeys(r["policy"] for r in rows))
    bases = [b for b in _baselines(rows, baselines) if b in names]
    by_budget: dict = {}
    for b in sorted({r["budget_m"] for r in rows}):
        entry = {}
        for name in names:
            at = [r for r in rows if r["policy"] == name and r["budget_m"] == b]
            if not at:
                continue
            out: dict = {"episodes": len(at),
                         "walked_m": float(np.mean([r["walked_m"] for r in at]))}
            for m in SUMMARY_METRICS:
                mean, lo, hi, n = interval([r[m] for r in at], m)
                out[m] = {"mean": _nan_none(mean), "ci_low": _nan_none(lo),
                          "ci_high": _nan_none(hi), "n": n}
            for base in bases:
                if base == name:
                    continue
                for key, m in ((f"paired_vs_{base}", "rover_success"),
                               (f"paired_immobilised_vs_{base}", "rover_stuck")):
                    out[key] = {k: _nan_none(v) for k, v in paired(rows, name, m, b,
                                                                   base).items()}
            entry[name] = out
        by_budget[f"{b:g}"] = entry
    last = list(by_budget)[-1] if by_budget else None
    trained = trained or {}
    agg = {name: aggregates(rows, runs, bases, trained.get(name))
           for name, runs in (methods or {}).items() if len(runs) >= 2}
    return {**meta, "baseline": "boustrophedon" if "boustrophedon" in bases else None,
            "baselines": bases,
            "budget_m": float(last) if last is not None else None,
            "policies": by_budget[last] if last is not None else {},
            "by_budget": by_budget, "methods": agg}
