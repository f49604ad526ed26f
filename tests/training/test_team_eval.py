"""Teams on held-out fields (lsrc_env.training.team_eval, ``lsrc evaluate-team``): the goals
each team gets, how targets and immobilisations are counted, the episode loop, the summary's
paired differences and the command's outputs and errors."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from lsrc_env.cli import main
from lsrc_env.missions.config import load_mission
from lsrc_env.training.seeds import Split, episode_seeds
from lsrc_env.training.team_eval import (
    FIELDS,
    _env,
    allocated_goals,
    episode_goals,
    heuristic_episode,
    learned_episode,
    targets_reached,
    team_summary,
)


@pytest.fixture(scope="module")
def team():
    return load_mission("team")


SEED = episode_seeds(Split.TEST, 1, run_seed=11)[0]


class StandStill:
    """A team policy that never moves."""

    def act(self, observations):
        return {a: np.zeros(2, dtype=np.float32) for a in observations}


class HeadForGoal:
    """A team policy that drives every rover straight at its current goal (from its
    observation's goal_dx, goal_dy) and keeps the scouts still."""

    def __init__(self, core):
        self.core = core

    def act(self, observations):
        acts = {}
        for a, obs in observations.items():
            if a.startswith("rover"):
                lay = self.core.observation_layout(a)
                d = np.array([obs[lay["goal_dx"]][0], obs[lay["goal_dy"]][0]])
                n = np.linalg.norm(d)
                acts[a] = (d / n if n > 0 else d).astype(np.float32)
            else:
                acts[a] = np.zeros(2, dtype=np.float32)
        return acts


def test_allocation_gives_each_goal_to_one_rover_the_nearer_one(team):
    env_cfg, mission = team
    core = _env(env_cfg, SEED).core
    goals = core.episode.rovers[0].goals_xy
    split = allocated_goals(core, mission.team.w_risk)
    given = np.vstack(list(split.values()))
    assert sorted(map(tuple, given.tolist())) == sorted(map(tuple, goals.tolist()))
    starts = {n: core.rover_state(n).pos_m for n in core.rover_names}
    for name, g in split.items():  # on the prior maps the cost is about the distance
        for p in g:
            d = {n: np.linalg.norm(p - s) for n, s in starts.items()}
            assert d[name] == min(d.values())


def test_every_mode_keeps_the_env_goals_and_targets_count_once(team):
    env_cfg, _ = team
    core = _env(env_cfg, SEED).core
    g = episode_goals(core, "every")
    assert len(g) == len(core.rover_names)
    assert all(np.array_equal(v, g["rover_0"]) for v in g.values())
    assert targets_reached(core, g) == 0
    for n in core.rover_names:  # both rovers reached the first goal: one target
        core.rover_state(n).goal_idx = 1
    counted = [core.rover_state(n).goals_reached for n in core.rover_names]
    assert counted == [1, 1]
    assert targets_reached(core, g) == 1
    core2 = _env(env_cfg, SEED).core
    g2 = episode_goals(core2, "allocated")
    for n in g2:
        core2.rover_state(n).goal_idx = 1
    assert targets_reached(core2, g2) == len(g2) == 2


def test_a_team_that_stands_still_reaches_nothing_until_the_episode_ends(team):
    env_cfg, _ = team
    from lsrc_env.config import merge_overrides

    cfg = merge_overrides(env_cfg, {"limits": {"max_cycles": 40}})
    e = learned_episode(cfg, StandStill(), SEED, "still", "allocated")
    assert (e.targets_reached, e.immobilised, e.rovers, e.targets_total) == (0, 0, 2, 2)
    assert e.time_s == pytest.approx(40 * cfg.limits.dt_s)


def test_actions_reach_the_rovers_and_goals_are_counted(team):
    env_cfg, _ = team
    from lsrc_env.config import merge_overrides

    cfg = merge_overrides(env_cfg, {"limits": {"max_cycles": 600}})
    env = _env(cfg, SEED)
    policy = HeadForGoal(env.core)
    e = learned_episode(cfg, policy, SEED, "straight", "allocated")
    # Straight at each goal, as the naive heuristic drives: a target is reached (a
    # stand-still team reaches none, above).
    assert e.targets_reached >= 1


def test_heuristic_team_reaches_the_goals_on_a_white_sands_field(team):
    env_cfg, mission = team
    e = heuristic_episode(env_cfg, mission, SEED, "grid", "allocated")
    assert e.targets_total == 2 and e.rovers == 2
    assert e.targets_reached == 2 and e.immobilised == 0  # the grid team on this field
    assert e.time_s < env_cfg.limits.max_cycles * env_cfg.limits.dt_s


def _row(policy, seed, share, stuck):
    return {"policy": policy, "seed": seed, "goals": "allocated", "targets_total": 2,
            "targets_reached": int(2 * share), "targets_share": share, "rovers": 2,
            "immobilised": int(2 * stuck), "immobilised_share": stuck, "time_s": 100.0,
            "budget_m": 400.0}


def test_summary_pairs_teams_on_the_same_fields():
    rows = [_row("heuristic_grid", s, 1.0, 0.0) for s in range(4)]
    rows += [_row("t_1", s, v, w) for s, v, w in
             zip(range(4), (0.5, 1.0, 0.0, 0.5), (0.5, 0.0, 0.5, 0.0))]
    rows += [_row("t_2", s, v, 0.0) for s, v in zip(range(4), (1.0, 1.0, 0.5, 0.5))]
    s = team_summary(rows, {"episodes": 4}, ["heuristic_grid"], {"t": ["t_1", "t_2"]},
                     {"t": 5})
    d = s["teams"]["t_1"]["targets_share"]["paired_vs_heuristic_grid"]
    assert d["diff"] == pytest.approx(-0.5) and d["n"] == 4
    assert d["ci_low"] == -1.0  # t: -0.5 ± 0.65, cut to [-1, 1]
    assert s["teams"]["t_1"]["immobilised"] == 2 and s["teams"]["t_1"]["rovers"] == 8
    stuck = s["teams"]["t_1"]["immobilised_share"]  # t: 0.25 ± 0.46, cut to [0, 1]
    assert stuck["mean"] == pytest.approx(0.25) and stuck["ci_low"] == 0.0
    assert stuck["ci_high"] == pytest.approx(0.25 + 3.182446 * 0.288675 / 2, abs=1e-4)
    agg = s["methods"]["t"]
    assert agg["runs_trained"] == 5 and agg["runs_shown"] == 2
    pooled = agg["by_budget"]["400"]["targets_share"]["paired_vs_heuristic_grid"]
    assert pooled["diff"] == pytest.approx((-0.5 + -0.25) / 2) and pooled["n"] == 8
    assert pooled["ci_low"] <= pooled["diff"] <= pooled["ci_high"]


def test_evaluate_team_writes_its_files_together(tmp_path, capsys):
    out = tmp_path / "et"
    assert main(["evaluate-team", "--episodes", "1", "--planners", "naive", "--max-cycles",
                 "60", "--eval-seed", "4", "--no-progress", "--out", str(out)]) == 0
    with (out / "team_evaluation.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == FIELDS and [r["policy"] for r in rows] == ["heuristic_naive"]
    assert rows[0]["seed"] == str(episode_seeds(Split.TEST, 1, run_seed=4)[0])
    summary = json.loads((out / "team_summary.json").read_text())
    assert summary["meta"]["eval_seed"] == 4 and "heuristic_naive" in summary["teams"]
    assert (out / "team_comparison.png").stat().st_size > 0
    assert "heuristic_naive" in capsys.readouterr().out


@pytest.mark.parametrize("argv, message", [
    (["--team", "bad"], "--team must be NAME=CHECKPOINT"),
    (["--team", "x={missing}"], "is not a checkpoint of lsrc train-rllib"),
    (["--team", "heuristic_grid={ckpt}"], "is a heuristic team's label"),
    (["--planners", "teleport"], "unknown planner 'teleport'"),
    (["--planners"], "nothing to evaluate"),
])
def test_evaluate_team_names_bad_input_and_writes_nothing(tmp_path, capsys, argv, message):
    ckpt = tmp_path / "ckpt"
    ckpt.mkdir()
    (ckpt / "lsrc_policies.json").write_text('{"policies": "per_role"}')
    argv = [a.format(missing=tmp_path / "none", ckpt=ckpt) for a in argv]
    out = tmp_path / "out"
    assert main(["evaluate-team", "--episodes", "1", *argv, "--out", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_rllib_curves_read_progress_and_name_a_malformed_file(tmp_path):
    from lsrc_env.training.plots import plot_rllib_curves, read_rllib_progress

    runs = []
    for k in (1, 2):
        d = tmp_path / f"seed{k}"
        d.mkdir()
        (d / "progress.csv").write_text(
            "iteration,timesteps,episode_return_mean,return_mean/scout,return_mean/rover\n"
            f"1,8000,1.0,0.5,{k}\n2,16000,2.0,1.5,\n")
        runs.append(d)
    p = read_rllib_progress(runs[1])
    assert p["timesteps"].tolist() == [8000, 16000]
    assert p["return_mean/rover"][0] == 2 and np.isnan(p["return_mean/rover"][1])
    fig = plot_rllib_curves(runs, tmp_path / "curves.png")
    assert [ax.get_title().split()[0] for ax in fig.axes] == ["scout", "rover"]
    assert len(fig.axes[1].lines) == 2 and (tmp_path / "curves.png").stat().st_size > 0
    (runs[0] / "progress.csv").write_text("iteration,timesteps\n1,lots\n")
    with pytest.raises(ValueError, match=r"seed1/progress.csv: column 'timesteps'"):
        read_rllib_progress(runs[0])


def test_other_scouts_beside_trained_rovers(team, monkeypatch):
    env_cfg, mission = team
    from lsrc_env.config import merge_overrides
    from lsrc_env.training import team_eval

    cfg = merge_overrides(env_cfg, {"limits": {"max_cycles": 30}})

    class WalkEast:  # a "trained" team whose scouts walk east and whose rovers stand
        def act(self, observations):
            return {a: np.array([1.0, 0.0] if a.startswith("scout") else [0.0, 0.0],
                                dtype=np.float32) for a in observations}

    cores = []
    real_env = team_eval._env

    def spy(c, s):
        env = real_env(c, s)
        cores.append(env.core)
        return env

    monkeypatch.setattr(team_eval, "_env", spy)
    for mode in ("own", "still", "boustrophedon"):
        e = learned_episode(cfg, WalkEast(), SEED, mode, "every", scouts=mode, mission=mission)
        assert e.targets_reached == 0 and e.time_s == pytest.approx(30 * cfg.limits.dt_s)
    walked = [sum(s.walked_m for s in c.episode.scouts) for c in cores]
    assert walked[0] > 1.0 and walked[1] == 0.0 and walked[2] > 1.0
    own, strips = (np.array([s.pos_m for s in c.episode.scouts]) for c in (cores[0], cores[2]))
    assert not np.allclose(own, strips)  # the strips are not the policy's walk east
    with pytest.raises(ValueError, match="scouts must be one of"):
        learned_episode(cfg, WalkEast(), SEED, "x", "every", scouts="teleport")
    with pytest.raises(ValueError, match="pass mission"):
        learned_episode(cfg, WalkEast(), SEED, "x", "every", scouts="boustrophedon")


def test_the_shipped_team_acts_as_its_card_says(team):
    """models/team_ippo: each team loads without Ray running and acts in the action box;
    seed 1's team on the first field of test stream 12 reaches both goals with no rover
    immobilised, as on every field of the card's table (60/60, 0/60)."""
    pytest.importorskip("ray.rllib")
    from pathlib import Path

    from lsrc_env.config import merge_overrides
    from lsrc_env.training.rllib import TeamPolicy

    env_cfg, _ = team
    root = Path(__file__).resolve().parents[2] / "models" / "team_ippo"
    teams = {p.name: TeamPolicy.from_checkpoint(p) for p in sorted(root.iterdir())}
    assert list(teams) == ["seed1", "seed2", "seed3"]
    env = _env(env_cfg, SEED)
    obs = {a: env.core.observe(a) for a in env.agents}
    for t in teams.values():
        assert t.policies == "per_role" and set(t.modules) == {"scout", "rover"}
        acts = t.act(obs)
        assert all(env.action_space(a).contains(acts[a]) for a in obs)
    cfg = merge_overrides(env_cfg, {"limits": {"max_cycles": 1000}})
    e = learned_episode(cfg, teams["seed1"], episode_seeds(Split.TEST, 1, run_seed=12)[0],
                        "seed1", "every")
    assert (e.targets_reached, e.immobilised) == (2, 0) and e.time_s < 100


def test_deadline_curve_follows_the_summaries_and_its_verdict_needs_every_heuristic():
    from lsrc_env.training.team_eval import deadline_curve, format_deadline_table

    def summary(shift):
        rows = [_row("heuristic_grid", s, 0.5, 0.0) for s in range(4)]
        rows += [_row("heuristic_naive", s, 0.5 + shift, 0.5) for s in range(4)]
        rows += [_row(f"t_{k}", s, 1.0, 0.0) for k in (1, 2) for s in range(4)]
        return team_summary(rows, {"episodes": 4, "max_cycles": 1}, ["heuristic_grid",
                            "heuristic_naive"], {"t": ["t_1", "t_2"]})

    early, late = summary(0.0), summary(0.5)  # at 100 s naive catches up with the team
    curve = deadline_curve({100.0: late, 50.0: early})
    assert curve["deadlines_s"] == [50.0, 100.0]
    assert set(curve["teams"]) == {"heuristic_grid", "heuristic_naive", "t"}  # runs pooled
    assert [p["mean"] for p in curve["teams"]["heuristic_naive"]["targets_share"]] == \
        [pytest.approx(0.5), pytest.approx(1.0)]
    assert curve["teams"]["t"]["targets_share"][0]["mean"] == pytest.approx(1.0)
    verdict = curve["verdict"]["t"]
    assert [v["beats_every_heuristic"] for v in verdict] == [True, False]
    assert verdict[1]["targets_share_vs"]["heuristic_grid"]["mean"] == pytest.approx(0.5)
    assert verdict[1]["targets_share_vs"]["heuristic_naive"]["mean"] == pytest.approx(0.0)
    assert "max_cycles" not in curve["meta"]
    text = format_deadline_table(curve)
    assert "50 s" in text and "beats every heuristic" in text


def test_evaluate_team_over_several_time_limits(tmp_path, capsys):
    """--max-cycles with several values: one folder per value, each the run of that value
    alone, and the curve over them; a team whose rovers never wait can only gain targets as
    the limit grows (the same episode, cut later)."""
    out = tmp_path / "dl"
    argv = ["evaluate-team", "--episodes", "2", "--planners", "grid:never", "grid",
            "--eval-seed", "4", "--no-progress"]
    assert main([*argv, "--max-cycles", "30", "60", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "targets reached and rovers immobilised by the episode's end" in printed
    assert main([*argv, "--max-cycles", "60", "--out", str(tmp_path / "one")]) == 0
    assert ((out / "cycles_60" / "team_evaluation.csv").read_text()
            == (tmp_path / "one" / "team_evaluation.csv").read_text())
    curve = json.loads((out / "team_deadlines.json").read_text())
    assert curve["deadlines_s"] == [15.0, 30.0] and curve["verdict"] == {}
    never = [p["mean"] for p in curve["teams"]["heuristic_grid_never"]["targets_share"]]
    assert never[0] <= never[1]
    assert (out / "team_deadlines.png").stat().st_size > 0
    assert main([*argv, "--max-cycles", "30", "30", "--out", str(tmp_path / "twice")]) == 2
    assert "a value is given twice" in capsys.readouterr().err
    assert not (tmp_path / "twice").exists()
