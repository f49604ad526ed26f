"""Teams: target assignment by risk-weighted path cost, payload split, the team config and
the team mission against one rover."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from helpers import drives_only_onto_known_ground

from lsrc_env.config import ConfigError, available_configs
from lsrc_env.missions.allocation import (
    allocate_payload,
    assign_targets,
    path_costs,
    payload_splits,
)
from lsrc_env.missions.config import load_mission
from lsrc_env.missions.teams import run_team_mission
from lsrc_env.planning.base import PlanningMaps


def _matrix_cost(cost):
    return lambda i, _from, targets: cost[i][None, :len(targets)]


@pytest.mark.parametrize("seed", range(5))
def test_one_round_assignment_is_the_brute_force_minimum(seed):
    rng = np.random.default_rng(seed)
    cost = rng.uniform(1, 10, (3, 3))
    if seed % 2:
        cost[rng.integers(3), rng.integers(3)] = np.inf  # one pair without a path
    a = assign_targets(_matrix_cost(cost), np.zeros((3, 2)), rng.uniform(0, 5, (3, 2)))
    best = min(sum(cost[i, p[i]] for i in range(3)) for p in itertools.permutations(range(3)))
    assert a.n_assigned == 3 and not a.unassigned
    assert a.total_cost == pytest.approx(best)
    assert sorted(t for ts in a.targets for t in ts) == [0, 1, 2]


def _open_maps(n=20, res=0.25):
    x = (np.arange(n) + 0.5) * res
    return PlanningMaps(x_m=x, y_m=x.copy(), obstacle=np.zeros((n, n), bool),
                        p_stuck=np.zeros((n, n)))


def test_path_cost_is_the_length_on_safe_ground_and_inf_behind_a_wall():
    maps = _open_maps()
    c = path_costs(maps, [[0.625, 0.625]], [[0.625, 3.625], [3.625, 0.625]])
    np.testing.assert_allclose(c, [[3.0, 3.0]])  # axis-aligned: the distance exactly
    wall = maps.obstacle.copy()
    wall[:, 8] = True  # a full-height wall at x = 2.125 m
    walled = PlanningMaps(x_m=maps.x_m, y_m=maps.y_m, obstacle=wall, p_stuck=maps.p_stuck)
    c = path_costs(walled, [[0.625, 0.625]], [[0.625, 3.625], [3.625, 0.625]])
    assert c[0, 0] == pytest.approx(3.0) and np.isinf(c[0, 1])
    risky = PlanningMaps(x_m=maps.x_m, y_m=maps.y_m, obstacle=maps.obstacle,
                         p_stuck=np.full(maps.shape, 0.2))
    assert path_costs(risky, [[0.625, 0.625]], [[0.625, 3.625]], w_risk=10)[0, 0] \
        == pytest.approx(3.0 * (1 + 10 * 0.2))


def test_assignment_on_maps_matches_brute_force_and_sequential_rounds_cover_the_rest():
    maps = _open_maps()
    starts = np.array([[0.5, 0.5], [4.5, 4.5]])
    targets = np.array([[0.5, 4.0], [4.5, 1.0], [2.5, 2.5]])

    def fn(i, p, t):
        return path_costs(maps, p, t)

    a = assign_targets(fn, starts, targets)
    first = path_costs(maps, starts, targets)
    best = min(first[0, i] + first[1, j] for i, j in itertools.permutations(range(3), 2))
    round1 = [ts[0] for ts in a.targets]
    assert first[0, round1[0]] + first[1, round1[1]] == pytest.approx(best)
    # Three targets, two rovers: a second round gives the third to one of them.
    assert sorted(t for ts in a.targets for t in ts) == [0, 1, 2] and a.n_assigned == 3


def test_payload_splits_respect_the_total_and_the_bounds():
    splits = payload_splits(40, 5, [(10, 30), (0, 25)])
    assert splits and all(sum(s) == pytest.approx(40) for s in splits)
    assert all(10 <= a <= 30 and 0 <= b <= 25 for a, b in splits)
    assert (15.0, 25.0) in splits and (30.0, 10.0) in splits and len(splits) == 4
    with pytest.raises(ValueError, match="cannot hold a total of 40 kg"):
        payload_splits(40, 5, [(0, 10), (0, 20)])
    with pytest.raises(ValueError, match="not a multiple of the step"):
        payload_splits(42, 5, [(0, 40), (0, 40)])
    with pytest.raises(ValueError, match="min <= max"):
        payload_splits(40, 5, [(30, 10), (0, 40)])


def test_payload_split_puts_no_rover_where_its_load_strands_it():
    # Two wheeled rovers in two halves of 0.14 N/cm^3 ground split by a soft wall: a wheeled
    # rover's model strands it there above ~25 kg (alpha* 0.130 at 20 kg, 0.149 at 30 kg), so
    # only the even split lets each reach the target in its half.
    n, res = 20, 0.25
    x = (np.arange(n) + 0.5) * res
    mean = np.full((n, n), 0.14)
    mean[:, 9:11] = 0.01
    std = np.full((n, n), 0.003)
    starts = [[0.5, 0.5], [4.5, 0.5]]
    targets = [[0.5, 4.5], [4.5, 4.5]]
    split = allocate_payload(mean, std, x, x, ["wheeled", "wheeled"], starts, targets,
                             40.0, 10.0, [(0, 40), (0, 40)])
    assert split.payload_kg == (20.0, 20.0)
    assert split.assignment.targets == [[0], [1]]
    reach = {s: k for s, k, _ in split.candidates}
    assert reach == {(0.0, 40.0): 1, (10.0, 30.0): 1, (20.0, 20.0): 2, (30.0, 10.0): 1,
                     (40.0, 0.0): 1}
    assert all(sum(s) == 40.0 for s in reach)


def test_team_config_validates_and_is_shipped():
    assert "team" in available_configs()
    env, mission = load_mission("team")
    assert len(env.scouts) == 2 and len(env.rovers) == 2
    assert len({r.type for r in env.rovers}) == 2 and env.science.n_targets == 4
    assert mission.team is not None and mission.team.payload_total_kg == 40.0
    with pytest.raises(ConfigError, match="payload_bounds_kg has 1"):
        load_mission("team", {"team": {"payload_total_kg": 40, "payload_bounds_kg": [[0, 40]]}})
    with pytest.raises(ConfigError, match="cannot hold a total"):
        load_mission("team", {"team": {"payload_total_kg": 40,
                                       "payload_bounds_kg": [[0, 10], [0, 10]]}})


@pytest.fixture(scope="module")
def team_out():
    env, mission = load_mission("team")
    return run_team_mission(env, 0, mission, progress=False)


def test_team_mission_allocates_and_reaches_more_targets_than_one_rover(team_out):
    team = team_out["team"]
    assert sum(team["payload_kg"]) == pytest.approx(40.0)
    assigned = sorted(t for ts in team["assignment"].values() for t in ts)
    assert sorted(assigned + team["unassigned"]) == list(range(len(team_out["targets_xy"])))
    assert len(team_out["targets_xy"]) == 4
    runs = {r.planner: r for r in team["runs"]}
    # Measured 2026-12-23 on White Sands seed 0 (potential field: team 4/4, one rover 1/4).
    pf = runs["potential_field"]
    assert pf.goals_reached > pf.single["goals_reached"]
    assert sum(r.goals_reached for r in runs.values()) > sum(
        r.single["goals_reached"] for r in runs.values())
    for r in runs.values():
        assert r.goals_reached == sum(p["goals_reached"] for p in r.per_rover)
        assert all(p["goals_reached"] <= len(p["targets"]) for p in r.per_rover)


def test_two_scouts_walk_disjoint_strips_that_cover_the_region(team_out):
    from lsrc_env.missions.scout_first import scout_strips
    from lsrc_env.planning.coverage import inset_region

    core = team_out["env"].core
    strips = scout_strips(core, team_out["mission"])
    xs = [(s.waypoints[:, 0].min(), s.waypoints[:, 0].max()) for s in strips]
    region = inset_region(core.extent, team_out["mission"].scout_region)
    assert len(strips) == 2 and xs[0][1] < xs[1][0]
    assert xs[0][0] == pytest.approx(region[0]) and xs[1][1] == pytest.approx(region[1])
    # Both scouts measured (their footsteps are in the team's log), each on its own strip.
    steps = core.episode.footsteps.table()
    for i, (lo, hi) in enumerate(xs):
        mine = steps["x_m"][steps["scout"] == i]
        assert len(mine) > 100
        assert np.median(mine) == pytest.approx(0.5 * (lo + hi), abs=1.0)


def test_team_closed_loop_rovers_replan_and_never_drive_onto_unknown_ground(monkeypatch):
    """``lsrc mission --config team --mode closed-loop``: both rovers drive at once as
    ClosedLoopRovers while the scouts map; each re-plans, and every step it drives arrives
    on ground known (std at most the threshold) on the maps it decided on; it holds (does
    not move) otherwise."""
    import lsrc_env.missions.closed_loop as cl
    from lsrc_env.missions.config import MissionConfig
    from lsrc_env.missions.run import run_mission

    seen, calls = {}, []
    act, team_run = cl.ClosedLoopRover.act, cl.closed_loop_team_run

    def spy_act(self, obs, maps):
        cmd = act(self, obs, maps)
        seen.setdefault(id(self), []).append((maps.x_m, maps.y_m, maps.std_ncm3.copy(),
                                              np.array(cmd)))
        return cmd

    def spy_run(env, planner, goals, *a, **kw):
        res, agents = team_run(env, planner, goals, *a, **kw)
        calls.append((env, goals, res, agents))
        return res, agents

    monkeypatch.setattr(cl.ClosedLoopRover, "act", spy_act)
    monkeypatch.setattr(cl, "closed_loop_team_run", spy_run)
    mission = load_mission("team")[1]
    mission = MissionConfig.model_validate(mission.model_dump() | {"planners": ["grid"]})
    out = run_mission("team", seed=0, out_dir=None, progress=False, mission=mission,
                      mode="closed-loop")
    (run,) = out["team"]["runs"]
    assert run.mode == "closed-loop" and run.scout == "boustrophedon"
    env, goals, res, agents = next(c for c in calls if len(c[1]) == 2)  # the team's run
    assert run.goals_reached == sum(r.goals_reached for r in res.values())
    for name, agent in agents.items():
        assert res[name].replans >= 1, name
        log = env.core.rover_state(name).log.table()
        xy = np.column_stack([log["x_m"], log["y_m"]])
        decisions = seen[id(agent)]
        assert len(xy) >= len(decisions) + 1
        moved, held = drives_only_onto_known_ground(xy, decisions, agent, name)
        assert moved > 10 and held > 10, (name, moved, held)
        assert not any(r.blind for r in agent.log), name
