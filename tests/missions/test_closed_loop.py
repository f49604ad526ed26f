"""Closed-loop missions: scouts and rover at the same time, re-planning on the live map and
holding before unknown ground; ``--mode both`` compares them with the scout-first workflow."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import drives_only_onto_known_ground

from lsrc_env.agents.closed_loop_rover import ClosedLoopRover
from lsrc_env.missions.closed_loop import closed_loop_run
from lsrc_env.missions.config import load_mission
from lsrc_env.missions.run import run_mission
from lsrc_env.missions.scout_first import MissionError, scout_strips, scouted_episode
from lsrc_env.scout_rover_v0 import ScoutRoverParallelEnv


@pytest.fixture(scope="module")
def both(tmp_path_factory):
    out_dir = tmp_path_factory.mktemp("both")
    out = run_mission("white_sands", seed=0, out_dir=out_dir, progress=False, figures=False,
                      mode="both")
    return out, json.loads((out_dir / "results.json").read_text())


def test_results_json_holds_both_modes_for_every_planner(both):
    out, record = both
    assert record["mode"] == "both"
    modes = {(r["mode"], r["planner"]) for r in record["comparison"]}
    planners = out["mission"].planners
    assert modes == {(m, p) for m in ("scout-first", "closed-loop") for p in planners}
    keys = {"goals_reached", "goals_total", "immobilised", "mission_time_s",
            "scout_distance_m", "replans"}
    assert all(keys <= set(r) for r in record["comparison"])
    assert [r["planner"] for r in record["closed_loop"]] == planners
    # The scout-first rows are the scout-first runs, whose mission time adds the scouting.
    scouting_s = out["env"].core.episode.t_s
    for run, row in zip(record["runs"], record["comparison"]):
        assert row["mode"] == "scout-first" and row["planner"] == run["planner"]
        assert row["mission_time_s"] == pytest.approx(scouting_s + run["time_s"])


def test_closed_loop_replans_and_finishes_before_scout_first(both):
    out, _ = both
    rows = {(r["mode"], r["planner"]): r for r in out["comparison"]}
    for planner in out["mission"].planners:
        assert rows["closed-loop", planner]["replans"] >= 1
    # Measured 2026-12-23 on White Sands seed 0: the safe rover reaches both targets in
    # 573 s in closed loop, against 760 s of scouting + 43 s of driving scout-first.
    cl, sf = rows["closed-loop", "potential_field"], rows["scout-first", "potential_field"]
    assert cl["goals_reached"] == cl["goals_total"] == 2 and not cl["immobilised"]
    assert cl["mission_time_s"] < sf["mission_time_s"]
    assert cl["scout_distance_m"] < sf["scout_distance_m"]


def test_scout_first_record_is_unchanged_by_the_new_modes(tmp_path):
    out = run_mission("white_sands", seed=0, out_dir=tmp_path, progress=False, figures=False)
    record = json.loads((tmp_path / "results.json").read_text())
    assert "mode" not in record and "closed_loop" not in record
    assert not {"closed_loop", "team"} & set(record["mission"])
    assert out["closed_loop"] == []




def test_rover_never_drives_onto_unknown_ground(monkeypatch):
    """Every step the rover drives, the ground where it arrives was known (std at most the
    threshold) on the map it decided on, and it holds (does not move) otherwise."""
    env_cfg, mission = load_mission("white_sands")
    _, rover, targets, _ = scouted_episode(env_cfg, 0, progress=False, mission=mission)
    seen = []
    act = ClosedLoopRover.act

    def spy(self, obs, maps):
        cmd = act(self, obs, maps)
        seen.append((maps.x_m, maps.y_m, maps.std_ncm3.copy(), np.array(cmd)))
        return cmd

    monkeypatch.setattr(ClosedLoopRover, "act", spy)
    env = ScoutRoverParallelEnv(config=env_cfg)
    env.reset(seed=0)
    res, agent = closed_loop_run(env, rover, "potential_field", targets, mission.closed_loop,
                                 scout_strips(env.core, mission))
    log = env.core.rover_state(rover).log.table()
    xy = np.column_stack([log["x_m"], log["y_m"]])
    assert len(xy) == len(seen) + 1  # the start, then one row per step
    moved, held = drives_only_onto_known_ground(xy, seen, agent, rover)
    assert moved > 50 and held > 10  # it both drove and waited for the scout
    assert res.blind_s == 0.0 and not any(r.blind for r in agent.log)
    assert res.held_s == pytest.approx(held * env.core.cfg.limits.dt_s)


def test_bad_modes_and_settings_are_named():
    with pytest.raises(ValueError, match="mode must be one of scout-first, closed-loop, both"):
        run_mission("white_sands", out_dir=None, progress=False, mode="loop")
    with pytest.raises(ValueError, match="lookahead_m must be a finite number > 0"):
        ClosedLoopRover("naive", [[1.0, 1.0]], 0.5, 0.25, 1.0, lookahead_m=0.0,
                        clock=lambda: 0.0, mapping=lambda: True)
    env = ScoutRoverParallelEnv(config="white_sands")
    env.reset(seed=0)
    env.step({a: np.zeros(2) for a in env.agents})
    mission = load_mission("white_sands")[1]
    with pytest.raises(ValueError, match="one agent per scout"):
        closed_loop_run(env, "rover_0", "naive", np.array([[1.0, 1.0]]), mission.closed_loop,
                        [])
    with pytest.raises(ValueError, match="freshly reset env"):
        closed_loop_run(env, "rover_0", "naive", np.array([[1.0, 1.0]]), mission.closed_loop,
                        scout_strips(env.core, mission))


def test_cli_names_the_modes(capsys):
    from lsrc_env.cli import main as lsrc

    assert lsrc(["mission", "--mode", "loop", "--out", "o"]) == 2
    assert "invalid choice: 'loop'" in capsys.readouterr().err


def test_every_closed_loop_plan_is_the_route_the_env_shows():
    """Each (re-)plan reaches ``core.set_plan``: the env's route (what the route-aware scouts
    see) is the rest of that plan, not the straight start->goal line, which it leaves by
    more than 0.5 m on a detour; a plan of fewer than 2 points and the done rover clear it."""
    from lsrc_env.env.routes import current_routes
    from lsrc_env.geometry import polyline_distance

    env_cfg, mission = load_mission("white_sands")
    _, rover, targets, _ = scouted_episode(env_cfg, 0, progress=False, mission=mission)
    env = ScoutRoverParallelEnv(config=env_cfg)
    env.reset(seed=0)
    core = env.core
    set_plan, seen = core.set_plan, []

    def spy(name, xy):
        set_plan(name, xy)
        r = core.rover_state(name)
        straight = np.vstack([r.pos_m, r.goals_xy[r.goal_idx:]])
        seen.append((None if xy is None else np.array(xy), current_routes(core.episode),
                     straight, r.done))

    core.set_plan = spy
    res, agent = closed_loop_run(env, rover, "grid", targets, mission.closed_loop,
                                 scout_strips(core, mission))
    assert res.replans >= 1
    published = [s for s in seen if not s[3]]  # before the rover was done
    assert len(published) == len(agent.plans)
    detour = 0.0
    for (xy, routes, straight, _), plan in zip(published, agent.plans):
        if len(plan.xy) < 2:
            assert xy is None and np.allclose(routes[0], straight)  # no plan: the line
            continue
        assert xy is not None and np.array_equal(xy, plan.xy)
        (route,) = routes
        assert np.array_equal(route, plan.xy[-len(route):])  # the rest of the plan
        detour = max(detour, float(polyline_distance(route, straight).max()))
    # Measured 2026-12-23: the grid plans leave the straight line by up to 1.8 m.
    assert detour > 0.5
    assert seen[-1][3] and seen[-1][0] is None and current_routes(core.episode) == []


def _plan_distances(kind: str):
    """White Sands seed 0, grid rover in closed loop with ``kind`` scouts: each footstep's
    distance to the nearest of the rover's plans (until the mission ended), and the result."""
    from lsrc_env.geometry import polyline_distance
    from lsrc_env.missions.closed_loop import closed_loop_scouts

    env_cfg, mission = load_mission("white_sands")
    _, rover, targets, _ = scouted_episode(env_cfg, 0, progress=False, mission=mission)
    env = ScoutRoverParallelEnv(config=env_cfg)
    env.reset(seed=0)
    res, agent = closed_loop_run(env, rover, "grid", targets, mission.closed_loop,
                                 closed_loop_scouts(env.core, mission, kind), scout=kind)
    steps = env.core.episode.footsteps.table()
    during = steps["t_s"] <= res.mission_time_s
    xy = np.column_stack([steps["x_m"], steps["y_m"]])[during]
    plans = [p.xy for p in agent.plans if len(p.xy) >= 2]
    return np.min([polyline_distance(xy, p) for p in plans], axis=0), res


def test_greedy_scout_walks_closer_to_the_rover_plans_than_the_boustrophedon():
    d_greedy, res_greedy = _plan_distances("greedy_ig")
    d_boustro, res_boustro = _plan_distances("boustrophedon")
    assert res_greedy.scout == "greedy_ig" and res_boustro.scout == "boustrophedon"
    assert len(d_greedy) > 100 and len(d_boustro) > 100
    # Measured 2026-12-24: mean 1.72 m against 3.46 m (2.46 against 3.39 before the new truth
    # and the counter-based sensor noise).
    assert d_greedy.mean() < d_boustro.mean() - 0.5


def test_route_led_scout_in_results_and_its_errors(tmp_path):
    env_cfg, mission = load_mission("white_sands")
    grid_only = mission.model_copy(update={"planners": ["grid"]})
    out = run_mission(env_cfg, seed=0, out_dir=tmp_path, progress=False, figures=False,
                      mission=grid_only, mode="closed-loop", scout="greedy_ig")
    record = json.loads((tmp_path / "results.json").read_text())
    assert record["scout"] == "greedy_ig"
    assert [r["scout"] for r in record["closed_loop"]] == ["greedy_ig"]
    assert [r["scout"] for r in record["comparison"]] == ["greedy_ig"]
    assert out["closed_loop"][0].goals_total == len(out["targets_xy"])
    with pytest.raises(MissionError, match="needs --mode closed-loop or both"):
        run_mission("white_sands", out_dir=None, progress=False, scout="greedy_ig")
    with pytest.raises(ValueError, match="scout must be one of boustrophedon, greedy_ig"):
        run_mission("white_sands", out_dir=None, progress=False, mode="closed-loop",
                    scout="random")
