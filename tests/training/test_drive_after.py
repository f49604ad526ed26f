"""``rover_agent: drive_after``: cooperative training on the episode ``lsrc evaluate`` scores
(the rover stands and plans while the scout walks, then drives on the final map)."""

import numpy as np
import pytest
import yaml

from lsrc_env.config import ConfigError, resolve_config
from lsrc_env.training import evaluate as evaluate_module
from lsrc_env.training.adapter import ScoutRoleVecEnv, StandingRover
from lsrc_env.training.config import TrainConfig, env_config, load_train_config
from lsrc_env.training.envs import make_train_vec_env
from lsrc_env.training.evaluate import EvalSettings, evaluate_episode
from lsrc_env.training.imitation import make_expert
from lsrc_env.training.plots import plot_outcome_curves, read_outcomes
from lsrc_env.training.policies import load_policy
from tests.helpers import ROOT

TRAIN_CONFIG = ROOT / "configs" / "train_closed_loop.yaml"


def drive_after_data(recipe=TRAIN_CONFIG, **cooperative) -> dict:
    """The training config ``recipe`` as data, its rover standing and driving after the
    scout (``rover_agent: drive_after``, ``w_team: 0``) with ``cooperative`` on top."""
    data = yaml.safe_load(recipe.read_text())
    data["env"]["cooperative"].update(rover_agent="drive_after", w_team=0.0, **cooperative)
    return data


def drive_after_config(**cooperative) -> TrainConfig:
    """:func:`drive_after_data` of the closed-loop recipe on one field, validated."""
    data = drive_after_data(**cooperative)
    data["n_envs"] = 1
    return TrainConfig.model_validate(data)


def run_episode(venv, act) -> tuple[float, dict, int]:
    """One learner episode of a 1-field VecEnv: (return, the last info, steps)."""
    obs, total, steps = venv.reset(), 0.0, 0
    while True:
        obs, rew, done, info = venv.step(np.asarray([act(obs[0])], dtype=np.float32))
        total, steps = total + float(rew[0]), steps + 1
        if done[0]:
            return total, info[0], steps


def test_the_training_episode_is_the_one_lsrc_evaluate_scores(monkeypatch):
    """The route leader as the learner of a drive_after VecEnv: its rover's outcome (success,
    immobilised, goals) is what ``evaluate_episode`` reports for the same field at the
    training budget with the grid planner and the live route channel, and the outcome is in
    the learner's last reward."""
    cfg = drive_after_config(w_outcome=10.0)
    outcomes = []
    for episode in range(3):
        venv = make_train_vec_env(cfg).venv
        venv.slot_seeds._episode[0] = episode  # draw the stream's episode `episode`
        obs = venv.reset()
        seed = venv.last_seeds[0]
        env = venv.envs[0]
        rover = venv._scripted[0]["rover_0"]
        assert isinstance(rover, StandingRover)
        start = env.core.rover_state("rover_0").pos_m.copy()
        agent = make_expert("route_leader", env)
        moved, steps = False, 0
        while True:
            # float64 actions, as evaluate_episode passes them
            obs, rew, done, info = venv.step(np.asarray([agent.act(obs[0])], dtype=float))
            steps += 1
            if done[0]:
                break
            # The rover stands while the scout walks, and its plan is in the route channel.
            moved |= bool(np.linalg.norm(env.core.rover_state("rover_0").pos_m - start) > 0)
        assert not moved and steps <= cfg.env.max_episode_steps
        assert info[0]["TimeLimit.truncated"] is False
        monkeypatch.setattr(evaluate_module, "core_seed", lambda s: s)
        rows = evaluate_episode(env_config(cfg), load_policy("route_leader"), seed,
                                EvalSettings(budgets_m=(cfg.env.budget_m,), planner="grid",
                                             rover_plans="live"))
        assert info[0]["rover_success"] == rows[0]["rover_success"]
        assert info[0]["rover_stuck"] == rows[0]["rover_stuck"]
        outcomes.append((info[0]["rover_success"], info[0]["rover_stuck"]))
    assert len(set(outcomes)) > 1  # the fields differ: not a field-independent answer


def test_the_outcome_is_paid_in_the_last_reward_and_scales_with_w_outcome():
    """The same episodes with w_outcome 0 and 10: the returns differ by exactly 10 x the
    outcome (goals reached / goals - immobilised), and only at the last step."""
    results = {}
    for w in (0.0, 10.0):
        venv = make_train_vec_env(drive_after_config(w_outcome=w)).venv
        rng = np.random.default_rng(3)
        runs = []
        for _ in range(3):
            total, info, steps = run_episode(venv, lambda o, rng=rng: rng.uniform(-1, 1, 2))
            runs.append((total, info["rover_success"], info["rover_stuck"], steps))
        results[w] = runs
    for (t0, s0, k0, n0), (t1, s1, k1, n1) in zip(results[0.0], results[10.0], strict=True):
        assert (s0, k0, n0) == (s1, k1, n1)
        outcome = (t1 - t0) / 10.0
        # One rover of two goals: outcome in {-1, -0.5, 0, 0.5, 1}, 1 exactly on success.
        assert outcome == pytest.approx(round(outcome * 2) / 2, abs=1e-4)
        assert (outcome == pytest.approx(1.0, abs=1e-4)) == (s1 == 1.0)
        if k1 == 1.0:  # immobilised: goals reached / 2 - 1 <= 0
            assert outcome <= 1e-4
        else:
            assert outcome >= -1e-4
    assert {k for *_, k, _ in results[10.0]} | {s for _, s, *_ in results[10.0]}


def test_the_team_batch_gives_the_copies_drive_after_episodes():
    data = drive_after_data()
    out = {}
    for vec in ("batched", "copies"):
        data["env"]["vectorization"] = vec
        venv = make_train_vec_env(TrainConfig.model_validate(data)).venv
        venv.reset()
        rng = np.random.default_rng(0)
        rows = []
        while len(rows) < 3:
            obs, rew, done, info = venv.step(rng.uniform(-1, 1, (2, 2)).astype(np.float32))
            for i in np.flatnonzero(done):
                rows.append((i, float(rew[i]), info[i]["rover_success"], info[i]["rover_stuck"]))
        out[vec] = rows
    assert out["batched"] == out["copies"]


def test_drive_after_settings_are_checked(tmp_path):
    cfg = drive_after_config()
    assert env_config(cfg).limits.max_cycles > cfg.env.max_episode_steps  # room for the drive
    data = drive_after_data(w_outcome=-1)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match="w_outcome"):
        load_train_config(path)
    cfg_env = resolve_config("pockets", None)
    from lsrc_env.scout_rover_v0 import ScoutRoverParallelEnv

    for bad, match in ((dict(w_outcome=-1.0), "w_outcome"), (dict(rover_time_s=0.0),
                       "rover_time_s"), (dict(max_learner_steps=0), "max_learner_steps"),
                       (dict(w_plan=float("nan")), "w_plan"), (dict(gamma=0.0), "gamma")):
        with pytest.raises(ValueError, match=match):
            ScoutRoleVecEnv([lambda: ScoutRoverParallelEnv(config=cfg_env)],
                            rover_agent="drive_after", **bad)


def test_the_outcome_recipe_smoke_run_logs_the_rover_outcome(tmp_path):
    """``configs/train_outcome.yaml --smoke``: the monitor file has each training episode's
    rover outcome (0/1 columns), the model evaluates with the live route channel and grid
    planner it trained with, and its env leaves room for the drive."""
    import csv
    import subprocess
    import sys

    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, str(ROOT / "train.py"), "--config",
                           str(ROOT / "configs" / "train_outcome.yaml"), "--smoke",
                           "--no-progress", "--out", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = (out / "monitor_0.monitor.csv").read_text().splitlines()[1:]
    rows = list(csv.DictReader(lines))
    assert rows and {"rover_success", "rover_stuck"} <= set(rows[0])
    assert {float(r["rover_success"]) for r in rows} <= {0.0, 1.0}
    cfg = load_train_config(out / "config.yaml")
    assert cfg.env.cooperative.rover_agent == "drive_after"
    policy = load_policy(str(out / "final_model.zip"))
    assert policy.rover_plans == "live" and policy.rover_planner == "grid"
    assert policy.env_config.limits.max_cycles == env_config(cfg).limits.max_cycles
    assert policy.env_config.limits.max_cycles > cfg.env.max_episode_steps
    assert (out / "outcome_curve.png").stat().st_size > 10_000
    steps, success, stuck = read_outcomes(out)
    assert len(steps) == len(rows) and np.all(np.diff(steps) > 0)
    np.testing.assert_array_equal(success, [float(r["rover_success"]) for r in rows])


def test_outcome_curves_name_a_malformed_monitor_and_a_run_without_outcomes(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "monitor_0.monitor.csv").write_text('#{"t_start": 0}\nr,l,t\n1.0,10,0.1\n')
    assert len(read_outcomes(run)[0]) == 0
    with pytest.raises(ValueError, match="no rover outcomes"):
        plot_outcome_curves([run], tmp_path / "a.png")
    assert not (tmp_path / "a.png").exists()
    (run / "monitor_0.monitor.csv").write_text(
        '#{"t_start": 0}\nr,l,t,rover_success,rover_stuck\n1.0,10,0.1,yes,0\n')
    with pytest.raises(ValueError, match="monitor_0.monitor.csv.*not a number"):
        read_outcomes(run)


def test_the_expert_collection_reports_the_experts_own_outcomes():
    """collect_expert's ``episodes``: one entry per finished episode, its undiscounted return
    the sum of the rewards, its rover outcome 0/1 (the curves' start line)."""
    from lsrc_env.training.imitation import collect_expert

    venv = make_train_vec_env(drive_after_config()).venv
    episodes: list[dict] = []
    obs, act, ret = collect_expert(venv, "route_leader", 450, 1.0, progress=False,
                                   episodes=episodes)
    assert len(episodes) == 2  # ~200-step episodes of the route leader at full trot
    assert all(e["rover_success"] in (0.0, 1.0) and e["rover_stuck"] in (0.0, 1.0)
               for e in episodes)
    # With gamma = 1 the first step's return is the first episode's whole return.
    assert ret.shape == (450,)
    assert float(ret[0]) == pytest.approx(episodes[0]["return"], rel=1e-5)


# ------------------------------------------------------------------ plan shaping
class _Field:
    """A 1 m strip of 0.1 m cells, soft (0.1 N/cm³) for x in [0.5, 0.6]."""

    def __init__(self) -> None:
        self.x_m = np.arange(0.0, 1.0001, 0.1)
        self.y_m = np.arange(0.0, 0.3001, 0.1)
        self.alpha_ncm3 = np.full((len(self.y_m), len(self.x_m)), 3.0)
        self.alpha_ncm3[:, 5:7] = 0.1
        self.resolution_m = 0.1


def _hazard(clearance_m: float):
    """A TrueHazard of :class:`_Field` with a critical strength of 1 N/cm³."""
    from lsrc_env.env.belief import clearance_footprint, grow
    from lsrc_env.geometry import UniformGrid
    from lsrc_env.training.adapter import TrueHazard

    h = TrueHazard.__new__(TrueHazard)
    f = _Field()
    h.mask = grow(f.alpha_ncm3 < 1.0, clearance_footprint(clearance_m, f.resolution_m))
    h.grid = UniformGrid(f.x_m, f.y_m)
    return h


def test_plan_potential_is_the_outcome_of_stranding_at_the_first_true_hazard():
    from lsrc_env.planning.base import Path
    from lsrc_env.training.adapter import plan_potential

    hazard = _hazard(0.0)
    t = np.arange(11) * 1.0
    along = np.column_stack([np.arange(11) * 0.1, np.full(11, 0.1)])  # x 0 -> 1 m
    # Two goals at x = 0.3 (t 3) and x = 1.0 (t 10): stranded at x = 0.5 after the first.
    crossing = Path(t_s=t, xy=along, goals_reached=2, goals_total=2,
                    goal_times_s=np.array([3.0, 10.0]))
    assert plan_potential(crossing, hazard) == pytest.approx(0.5 - 1.0)
    # Stopping short of the soft strip: no hazard, both goals -> 1; one goal of two -> 0.5.
    short = Path(t_s=t[:5], xy=along[:5], goals_reached=2, goals_total=2,
                 goal_times_s=np.array([3.0, 4.0]))
    assert plan_potential(short, hazard) == 1.0
    half = Path(t_s=t[:5], xy=along[:5], goals_reached=1, goals_total=2,
                goal_times_s=np.array([3.0]))
    assert plan_potential(half, hazard) == 0.5
    # The clearance grows the strip to x = 0.3 (2 cells): stranded at the first goal's time.
    grown = _hazard(0.2)
    assert plan_potential(short, grown) == pytest.approx(0.0 - 1.0)
    assert plan_potential(None, hazard) == 0.0


def test_plan_shaping_telescopes_to_minus_the_first_potential():
    """With gamma = 1 the shaping over an episode sums to -w_plan x Φ(s0), whatever the scout
    did: the same episodes with and without it differ in return by exactly that, and the
    potential changes along the way (the signal is dense)."""
    returns, first, changes = {}, None, 0
    for w in (0.0, 20.0):
        d = drive_after_data(ROOT / "configs" / "train_outcome.yaml", w_plan=w)
        d["n_envs"], d["ppo"]["gamma"] = 1, 1.0
        venv = make_train_vec_env(TrainConfig.model_validate(d)).venv
        obs = venv.reset()
        if w:
            first = venv._potential[0]
        agent = make_expert("route_leader", venv.envs[0])
        total, last = 0.0, venv._potential[0]
        while True:
            obs, rew, done, info = venv.step(np.asarray([agent.act(obs[0])], dtype=float))
            total += float(rew[0])
            if done[0]:
                break
            changes += venv._potential[0] != last
            last = venv._potential[0]
        returns[w] = total
    assert returns[20.0] - returns[0.0] == pytest.approx(-20.0 * first, abs=1e-3)
    assert changes >= 1
