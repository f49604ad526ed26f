"""The closed-loop learning task: firm rover starts, obstacle clearance, closed-loop rovers
inside cooperative training, models carrying their environment, and ``summary.json``."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from lsrc_env import scout_rover_v0
from lsrc_env.agents.policies import ModelPolicy
from lsrc_env.cli import main
from lsrc_env.config import resolve_config
from lsrc_env.env.belief import clearance_footprint, grow
from lsrc_env.geometry import polyline_distance
from lsrc_env.scenarios.base import START_CLEARANCE_M, firm_cells
from lsrc_env.training.config import env_config, load_train_config
from lsrc_env.training.evaluate import (
    check_observations,
    evaluation_config,
    paired,
    summary_json,
)
from lsrc_env.training.policies import load_policy, model_env_path

ROOT = Path(__file__).resolve().parents[2]
TRAIN_CONFIG = ROOT / "configs" / "train_closed_loop.yaml"


# ------------------------------------------------------------------ the task generator
def test_random_rover_starts_are_on_firm_ground():
    """On procedural fields (part of the ground below the RHex's critical strength) every random
    rover start has firm ground (twice its model's critical strength) all around it; a
    uniform point of the same box is often soft, so the check can fail."""
    env = scout_rover_v0.parallel_env("procedural")
    soft_box_points = 0
    for seed in range(12):
        env.reset(seed=seed)
        core = env.core
        firm = 2 * core.rover_models[0].critical_alpha_ncm3
        start = core.episode.rovers[0].pos_m
        f = core.episode.field
        near = (np.abs(f.x_m - start[0]) <= START_CLEARANCE_M + 1e-9)
        near_y = (np.abs(f.y_m - start[1]) <= START_CLEARANCE_M + 1e-9)
        assert f.alpha_ncm3[np.ix_(near_y, near)].min() >= firm, seed
        xmin, xmax, ymin, ymax = f.extent
        rng = np.random.default_rng(seed)
        pts = np.column_stack([rng.uniform(xmin + 1, xmax - 1, 50),
                               rng.uniform(ymin + 1, ymin + 3, 50)])
        soft_box_points += int((f.alpha_at(pts) < firm).sum())
    assert soft_box_points > 0.1 * 12 * 50


def test_firm_cells_leave_out_the_neighbours_of_soft_ground():
    from lsrc_env.terrain import RegolithField

    alpha = np.full((21, 21), 5.0)
    alpha[10, 10] = 0.1
    field = RegolithField(name="test", x_m=np.arange(21) * 0.1, y_m=np.arange(21) * 0.1,
                          alpha_ncm3=alpha)
    cells = firm_cells(field, 1.0, 0.3)
    d = np.max(np.abs(cells - [1.0, 1.0]), axis=1)  # Chebyshev distance to the soft cell
    assert d.min() > 0.3 - 1e-9 and len(cells) == 21 * 21 - 7 * 7


# ------------------------------------------------------------------ clearance
def test_clearance_footprint_is_a_disc_of_cells():
    assert clearance_footprint(0.0, 0.25) is None
    assert clearance_footprint(0.2, 0.25) is None  # less than a cell
    disc = clearance_footprint(0.5, 0.25)
    assert disc.shape == (5, 5) and disc.sum() == 13  # |dx|,|dy| <= 2 with dx²+dy² <= 4
    obstacle = np.zeros((9, 9), bool)
    obstacle[4, 4] = True
    grown = grow(obstacle, disc)
    assert grown.sum() == 13 and grown[4, 2] and grown[4, 6] and not grown[2, 2]


def test_clearance_grows_the_env_obstacles_and_nothing_else():
    plain = scout_rover_v0.parallel_env("pockets", overrides={"risk": {"clearance_m": 0.0}})
    wide = scout_rover_v0.parallel_env("pockets")  # clearance_m 0.5
    grown_seen = False
    for env in (plain, wide):
        env.reset(seed=4)
    # the same footsteps on both: walk the scout over a soft pocket region
    rng = np.random.default_rng(0)
    for _ in range(120):
        acts = {a: rng.uniform(-1, 1, 2) for a in plain.agents}
        plain.step(acts)
        wide.step({a: acts[a] for a in wide.agents})
    a, b = plain.core.estimated_maps("rover_0"), wide.core.estimated_maps("rover_0")
    np.testing.assert_array_equal(a.p_stuck, b.p_stuck)
    assert np.all(b.obstacle >= a.obstacle)
    expected = grow(a.obstacle, clearance_footprint(0.5, 0.25))
    np.testing.assert_array_equal(b.obstacle, expected)
    grown_seen = bool((b.obstacle & ~a.obstacle).any()) or not a.obstacle.any()
    assert grown_seen


# ------------------------------------------------------------------ the env's own loop
def make_closed_loop_vecenv(w_team=1.0, **kw):
    from lsrc_env.scout_rover_v0 import ScoutRoverParallelEnv
    from lsrc_env.training.adapter import ScoutRoleVecEnv

    cfg = resolve_config("pockets", None)
    return ScoutRoleVecEnv([lambda: ScoutRoverParallelEnv(config=cfg)], rover_planner="grid",
                           rover_agent="closed_loop", w_team=w_team, **kw)


def test_closed_loop_rover_drives_publishes_its_plan_and_holds_before_unknown_ground():
    venv = make_closed_loop_vecenv()
    obs = venv.reset()
    env = venv.envs[0]
    core = env.core
    start = core.rover_state("rover_0").pos_m.copy()
    # The scout stands still: nothing is mapped, the rover plans, publishes and holds.
    for _ in range(6):
        obs, rew, done, info = venv.step(np.zeros((1, 2), dtype=np.float32))
    assert core.episode.plans_xy[0] is not None and len(core.episode.plans_xy[0]) >= 2
    assert np.linalg.norm(core.rover_state("rover_0").pos_m - start) < 1e-6
    rover = venv._scripted[0]["rover_0"]
    assert rover.log and all(rec.held for rec in rover.log)
    head = env.observation_layout("scout_0").split(obs[0])
    # The scout is told where the unmapped stretch of the published route is.
    assert np.hypot(float(head["route_dx"]), float(head["route_dy"])) > 0


def test_closed_loop_rover_moves_once_its_route_is_mapped_and_pays_the_scout():
    """A scout that walks to the rover, then heads for the nearest unmapped stretch of its
    route (the ``rover_dx, rover_dy`` and ``route_dx, route_dy`` observations: what a
    learned scout can use) lets the rover drive;
    the learner's reward is its own plus w_team x the rover's."""
    venv = make_closed_loop_vecenv(w_team=1.0)
    obs = venv.reset()
    env = venv.envs[0]
    core = env.core
    layout = env.observation_layout("scout_0")
    xmin, xmax, ymin, ymax = core.episode.field.extent
    diag = np.hypot(xmax - xmin, ymax - ymin)  # the offsets are over the field diagonal
    start = core.rover_state("rover_0").pos_m.copy()
    team_terms, own = [], []
    for _ in range(200):
        head = layout.split(obs[0])
        d = np.array([float(head["rover_dx"]), float(head["rover_dy"])])
        if np.hypot(*d) * diag < 0.75:  # beside the rover: map its route ahead
            d = np.array([float(head["route_dx"]), float(head["route_dy"])])
        act = d / max(np.hypot(*d), 1e-9)
        obs, rew, done, info = venv.step(act.astype(np.float32)[None])
        team_terms.append(info[0]["rover_reward"])
        own.append(rew[0] - info[0]["rover_reward"])
        if done[0]:
            break
    moved = np.linalg.norm(core.rover_state("rover_0").pos_m - start)
    assert moved > 1.0
    assert any(t != 0 for t in team_terms) and any(o != 0 for o in own)


def test_train_config_closed_loop_validates_and_rejects_an_unknown_rover_agent():
    from lsrc_env.config import ConfigError
    from lsrc_env.training.config import train_config_from_dict

    cfg = load_train_config(TRAIN_CONFIG)
    assert cfg.env.mode == "cooperative" and cfg.env.cooperative.rover_agent == "closed_loop"
    assert env_config(cfg).observation.route_aware
    data = yaml.safe_load(TRAIN_CONFIG.read_text())
    data["env"]["cooperative"]["rover_agent"] = "teleport"
    with pytest.raises(ConfigError, match="rover_agent"):
        train_config_from_dict(data)


# ------------------------------------------------------------------ evaluation
class FakeModel:
    def __init__(self, n):
        import gymnasium

        self.observation_space = gymnasium.spaces.Box(-1, 1, (n,))


def test_evaluation_config_takes_the_models_environment_and_observation():
    pockets = resolve_config("pockets", None)
    model = ModelPolicy(FakeModel(3), "m", env_config=pockets)
    cfg, label = evaluation_config(None, [model, load_policy("boustrophedon")])
    assert cfg == pockets and "m" in label
    cfg, label = evaluation_config("white_sands", [model])
    assert cfg.scenario.name == "white_sands" and cfg.observation.route_aware
    assert evaluation_config(None, [load_policy("boustrophedon")])[1] == "procedural"
    other = ModelPolicy(FakeModel(3), "n", env_config=resolve_config("procedural", None))
    with pytest.raises(ValueError, match="different environments"):
        evaluation_config(None, [model, other])
    with pytest.raises(ValueError, match="observe differently"):
        evaluation_config("white_sands", [model, other])


def test_a_model_of_another_observation_shape_is_named():
    cfg = resolve_config("pockets", None)
    with pytest.raises(ValueError, match=r"model 'm' observes \(3,\) values"):
        check_observations([ModelPolicy(FakeModel(3), "m")], cfg)


def test_summary_json_pairs_rover_success_on_the_same_fields():
    rows = []
    for seed, (a, b) in enumerate([(1, 0), (1, 1), (0, 0), (1, 0), (1, 0)]):
        for policy, success in (("learned", a), ("boustrophedon", b)):
            rows.append({"policy": policy, "seed": seed, "budget_m": 40.0, "walked_m": 40.0,
                         "rmse_ncm3": 1.0, "mean_std_ncm3": 1.0, "route_recall": 0.5,
                         "route_recall_at_p": 0.5, "rover_success": float(success),
                         "rover_stuck": float(1 - success)})
    s = summary_json(rows, {"config": "x"})
    learned = s["policies"]["learned"]
    assert learned["rover_success"]["mean"] == pytest.approx(0.8)
    p = learned["paired_vs_boustrophedon"]
    assert p["diff"] == pytest.approx(0.6) and p["n"] == 5
    assert p["ci_low"] < 0.6 < p["ci_high"]
    assert p == {k: v for k, v in paired(rows, "learned", "rover_success", 40.0).items()}
    assert "paired_vs_boustrophedon" not in s["policies"]["boustrophedon"]
    json.dumps(s, allow_nan=False)  # strict JSON: NaN written as null


def test_evaluate_writes_summary_json_beside_the_csv(tmp_path, capsys):
    out = tmp_path / "ev"
    rc = main(["evaluate", "--policy", "greedy_ig", "boustrophedon", "--episodes", "2",
               "--budgets", "6", "--config", "pockets", "--rover-time-s", "20",
               "--out", str(out), "--no-progress"])
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    with open(out / "evaluation.csv") as fh:
        rows = list(csv.DictReader(fh))
    succ = {(r["policy"], r["seed"]): float(r["rover_success"]) for r in rows}
    diffs = [succ[("greedy_ig", s)] - succ[("boustrophedon", s)]
             for (p, s) in succ if p == "greedy_ig"]
    got = summary["policies"]["greedy_ig"]["paired_vs_boustrophedon"]
    assert got["diff"] == pytest.approx(np.mean(diffs)) and got["n"] == 2
    assert summary["config"] == "pockets" and summary["episodes"] == 2
    assert summary["rover_plans"] == "line"  # no model: the start->goals line
    assert summary["policies"]["boustrophedon"]["walked_m"] == pytest.approx(6.0, abs=0.3)


@pytest.fixture(scope="module")
def closed_loop_smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("cl_smoke")
    proc = subprocess.run([sys.executable, str(ROOT / "train.py"), "--config",
                           str(TRAIN_CONFIG), "--smoke", "--no-progress", "--out", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return out


def test_closed_loop_smoke_model_carries_its_environment(closed_loop_smoke, tmp_path, capsys):
    model = closed_loop_smoke / "final_model.zip"
    env_file = model_env_path(model)
    assert env_file.name == "final_model.env.yaml" and env_file.is_file()
    cfg = load_train_config(closed_loop_smoke / "config.yaml")
    assert resolve_config(str(env_file), None) == env_config(cfg)
    policy = load_policy(str(model))
    assert policy.env_config.observation.route_aware
    out = tmp_path / "ev"
    rc = main(["evaluate", "--policy", str(model), "boustrophedon", "--episodes", "1",
               "--budgets", "4", "--rover-time-s", "10", "--out", str(out), "--no-progress"])
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    assert "training environment" in summary["config"]
    assert summary["planner"] == "grid"  # the rovers' planner of its training config
    assert summary["rover_plans"] == "live"  # and its route channel: the closed-loop rover's
    assert set(summary["policies"]) == {"final_model", "boustrophedon"}
    # Without its env file the model meets the procedural default's observation: named.
    env_file.rename(tmp_path / "moved.yaml")
    assert main(["evaluate", "--policy", str(model), "--episodes", "1", "--budgets", "4",
                 "--out", str(tmp_path / "ev2"), "--no-progress"]) == 2
    assert "observes" in capsys.readouterr().err
    (tmp_path / "moved.yaml").rename(env_file)


def test_evaluation_planner_is_the_models_training_rovers_planner():
    from lsrc_env.training.evaluate import evaluation_planner

    grid = ModelPolicy(FakeModel(3), "a", rover_planner="grid")
    assert evaluation_planner(None, [grid, load_policy("boustrophedon")]) == "grid"
    assert evaluation_planner("naive", [grid]) == "naive"
    assert evaluation_planner(None, [load_policy("boustrophedon")]) == "potential_field"
    pf = ModelPolicy(FakeModel(3), "b", rover_planner="potential_field")
    with pytest.raises(ValueError, match="different rover planners"):
        evaluation_planner(None, [grid, pf])


class _RouteRecorder:
    """The route leader (it follows the route channel), recording what the channel shows."""

    def __init__(self) -> None:
        from lsrc_env.agents.policies import RouteLeaderPolicy

        self.inner = RouteLeaderPolicy()
        self.name = "recorder"
        self.routes: list[np.ndarray] = []

    def reset(self, context) -> None:
        self.inner.reset(context)
        self._slice = context.layout["map/route"]
        self.routes = []

    def act(self, obs, maps):
        self.routes.append(np.asarray(obs)[self._slice] > 0)  # the corridor in the window
        return self.inner.act(obs, maps)


#: A pockets field whose start->goals line crosses soft pockets (13 truly stranding cells
#: within 0.25 m of it).
CROSSED_SEED = 10


def test_live_rover_plans_change_what_a_route_following_scout_does():
    """``rover_plans="live"``: while the scout walks, the route channel is the corridor of
    the plans a closed-loop rover at its start makes on the live map (as in closed-loop
    training); ``"line"``: the start->goals corridor. A scout that follows the channel walks
    another path once the rover re-plans round a mapped pocket; a scout that does not read
    it (the boustrophedon) is scored exactly as before."""
    from lsrc_env.training.evaluate import EvalSettings, evaluate_episode

    cfg = resolve_config("pockets", None)
    seen, rows = {}, {}
    for mode in ("line", "live"):
        rec = _RouteRecorder()
        settings = EvalSettings(budgets_m=(12.0,), planner="grid", rover_time_s=5.0,
                                rover_plans=mode)
        rows[mode] = evaluate_episode(cfg, rec, CROSSED_SEED, settings)
        seen[mode] = rec.routes
    n = min(map(len, seen.values()))
    assert n > 20
    same = [np.array_equal(a, b) for a, b in zip(seen["line"][:n], seen["live"][:n])]
    assert same[0] and not all(same)  # the first plan is the line here; a re-plan is not
    base = [evaluate_episode(cfg, load_policy("boustrophedon"), CROSSED_SEED,
                             EvalSettings(budgets_m=(8.0,), planner="grid", rover_time_s=5.0,
                                          rover_plans=m)) for m in ("line", "live")]
    assert base[0] == base[1]
    with pytest.raises(ValueError, match="rover_plans must be one of line, live"):
        EvalSettings(rover_plans="plans")


def test_live_plans_are_published_and_replanned_round_mapped_pockets():
    """The live planner publishes a plan at its first call, and once the scout has mapped
    the line (crossing pockets) its next plan keeps clear of the pockets it mapped; the
    rover does not move."""
    from lsrc_env.training.evaluate import EvalSettings, _live_planner, true_critical_alpha_ncm3

    env = scout_rover_v0.ScoutRoverParallelEnv(config=resolve_config("pockets", None))
    obs, _ = env.reset(seed=CROSSED_SEED)
    core = env.core
    assert _live_planner(core, "rover_0", EvalSettings(planner="grid")) is None
    plan = _live_planner(core, "rover_0", EvalSettings(planner="grid", rover_plans="live"))
    plan(obs)
    first = core.episode.plans_xy[0].copy()
    route = core.episode.routes_xy[0]
    xy = np.array(core.episode.grid.xy)
    on_line = polyline_distance(xy, route) <= 0.25
    bad = xy[on_line & (core.episode.field.alpha_at(xy) < true_critical_alpha_ncm3(core, 0))]
    assert len(bad) >= 5  # scoring only: the stranding cells on the line

    def closest(path):  # metres from the path to the nearest of those cells
        return float(np.min(np.hypot(*(path[:, None, :] - bad[None, :, :]).T)))

    assert closest(first) < 0.25  # on unmapped ground the plan runs through a pocket
    pts = np.vstack([np.linspace(a, b, int(np.hypot(*(b - a)) / 0.3) + 2)
                     for a, b in zip(route[:-1], route[1:])])
    start = core.rover_state("rover_0").pos_m.copy()
    core.survey("scout_0", pts)  # the scout maps the line
    plan({a: core.observe(a) for a in env.agents})
    second = core.episode.plans_xy[0]
    assert closest(second) > 0.25 + closest(first)
    assert np.array_equal(core.rover_state("rover_0").pos_m, start)


def test_a_bad_rover_plans_option_is_named(capsys):
    rc = main(["evaluate", "--policy", "boustrophedon", "--episodes", "1", "--rover-plans",
               "plans", "--no-progress"])
    assert rc == 2
    assert "--rover-plans: invalid choice: 'plans'" in capsys.readouterr().err


def test_evaluation_rover_plans_default_to_what_the_models_trained_with():
    from lsrc_env.training.evaluate import evaluation_rover_plans

    live = ModelPolicy(FakeModel(3), "a", rover_plans="live")
    line = ModelPolicy(FakeModel(3), "b", rover_plans="line")
    assert evaluation_rover_plans(None, [live, load_policy("boustrophedon")]) == "live"
    assert evaluation_rover_plans("line", [live]) == "line"
    assert evaluation_rover_plans(None, [load_policy("greedy_ig")]) == "line"
    with pytest.raises(ValueError, match="different route channels"):
        evaluation_rover_plans(None, [live, line])
    for path in MODELS:  # closed-loop and drive_after training: live plans
        assert load_policy(str(path)).rover_plans == "live", path.name


# ------------------------------------------------------------------ the shipped models
#: The closed-loop family (models/coverage_scale has its own card and test:
#: tests/training/test_train_scale.py).
MODELS = sorted((ROOT / "models").glob("closed_loop_seed*.zip"))
#: The recipe (training config) of each family of shipped models, by file-name prefix.
RECIPES = {"closed_loop_seed": TRAIN_CONFIG}


def test_shipped_models_carry_their_environment_and_are_on_the_card():
    """Every model in models/ has its env and training config beside it, is named on its
    folder's card, observes what its environment's scout observes, was trained by its
    family's shipped recipe (only the seed and the output folder differ), and its
    environment is still the one that recipe builds (a changed pockets.yaml or training
    config without retrained models fails here)."""
    assert len([p for p in MODELS if p.parent == ROOT / "models"]) >= 3
    for path in MODELS:
        card = (path.parent / "README.md").read_text(encoding="utf-8")
        assert path.stem in card, path.name
        prefix = path.stem.rstrip("0123456789")
        recipe = load_train_config(RECIPES[prefix])
        trained = load_train_config(path.with_suffix(".train.yaml"))
        mine = trained.model_dump(exclude={"out_dir"})
        theirs = recipe.model_dump(exclude={"out_dir"})
        theirs.update(seed=mine["seed"])
        assert mine == theirs, path.name
        assert mine["seed"] == int(path.stem[len(prefix):])
        policy = load_policy(str(path))
        assert policy.rover_planner == "grid"
        assert policy.env_config == env_config(recipe), path.name
        check_observations([policy], policy.env_config)
        env = scout_rover_v0.ScoutRoverParallelEnv(config=policy.env_config)
        obs, _ = env.reset(seed=0)
        act = policy.act(obs["scout_0"], env.core.estimated_maps("scout_0"))
        assert act.shape == (2,) and np.all(np.abs(act) <= 1 + 1e-6)


# ------------------------------------------------------------------ route leader, imitation
def test_route_leader_heads_for_the_rover_then_along_the_unmapped_route():
    from lsrc_env.agents.route_leader import RouteLeaderScout

    env = scout_rover_v0.parallel_env("pockets")
    obs, _ = env.reset(seed=2)
    layout = env.observation_layout("scout_0")
    leader = RouteLeaderScout(layout, diagonal_m=10 * np.sqrt(2))
    head = layout.split(obs["scout_0"])
    to_rover = np.array([float(head["rover_dx"]), float(head["rover_dy"])])
    act = leader.act(obs["scout_0"])
    np.testing.assert_allclose(act, to_rover / np.hypot(*to_rover))
    assert not leader.joined
    # Beside the rover it follows route_dx, route_dy from then on.
    o = obs["scout_0"].copy()
    o[layout["rover_dx"]] = 0.01
    o[layout["rover_dy"]] = 0.0
    o[layout["route_dx"]] = 0.0
    o[layout["route_dy"]] = -0.2
    np.testing.assert_allclose(leader.act(o), [0.0, -1.0])
    assert leader.joined
    plain = scout_rover_v0.parallel_env("procedural")
    plain.reset(seed=0)
    with pytest.raises(ValueError, match="route-aware"):
        RouteLeaderScout(plain.observation_layout("scout_0"), 10.0)


def test_imitation_fits_the_policy_to_the_expert(tmp_path):
    """After the warm start the PPO policy's mean action is close to the route leader's on
    steps it was not fitted on (an untrained policy is not), and its std is the configured
    one."""
    import torch
    from stable_baselines3 import PPO

    from lsrc_env.training.imitation import collect_expert, pretrain_policy

    venv = make_closed_loop_vecenv()
    obs, act, ret = collect_expert(venv, "route_leader", 600, 0.99, progress=False)
    assert obs.shape == (600, venv.observation_space.shape[0]) and act.shape == (600, 2)
    np.testing.assert_allclose(np.hypot(*act[np.hypot(*act.T) > 0].T), 1.0, atol=1e-5)
    assert np.isfinite(ret).all()
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, seed=0, device="cpu",
                policy_kwargs={"net_arch": [64, 64]})

    def mse(o, a):
        with torch.no_grad():
            mean = model.policy.get_distribution(torch.as_tensor(o)).distribution.mean
        return float(((mean.numpy() - a) ** 2).mean())

    moving = np.flatnonzero(np.hypot(*act.T) > 0)  # it stands still once the rover is done
    assert len(moving) > 100
    idx = np.random.default_rng(0).permutation(moving)
    fit, held = idx[:-50], idx[-50:]
    before = mse(obs[held], act[held])
    losses = pretrain_policy(model, obs[fit], act[fit], ret[fit], epochs=60,
                             learning_rate=1e-3, log_std=-1.0, progress=False)
    after = mse(obs[held], act[held])
    assert after < 0.5 * before and losses["action_mse"] < after + 0.2
    np.testing.assert_allclose(model.policy.log_std.detach().numpy(), -1.0)


def test_pretrain_needs_cooperative_ppo():
    from lsrc_env.config import ConfigError
    from lsrc_env.training.config import train_config_from_dict

    data = yaml.safe_load(TRAIN_CONFIG.read_text())
    assert data["pretrain"]["expert"] == "route_leader"
    data["env"]["mode"] = "coverage"
    with pytest.raises(ConfigError, match="pretrain.expert"):
        train_config_from_dict(data)
