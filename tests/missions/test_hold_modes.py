"""When a closed-loop rover holds before unknown ground (``mission.closed_loop.hold``):
whenever it is ahead (``unknown``, the default), only while the rest of the plan still fits
before the episode's end (``deadline``), or never (``never``)."""

from __future__ import annotations

import typing

import numpy as np
import pytest

from lsrc_env.agents.closed_loop_rover import HOLDS, ClosedLoopRover
from lsrc_env.config import ConfigError, merge_overrides
from lsrc_env.missions.closed_loop import closed_loop_scouts, closed_loop_team_run
from lsrc_env.missions.config import HOLD_MODES, ClosedLoopConfig, load_mission
from lsrc_env.training.seeds import Split, episode_seeds
from lsrc_env.training.team_eval import (
    _env,
    episode_goals,
    heuristic_episode,
    heuristic_label,
    heuristic_spec,
)

#: A development field of the team config (test split, stream 12): not the stream of the
#: time-limited evaluation in docs/learning.md (stream 16).
SEED = episode_seeds(Split.TEST, 1, run_seed=12)[0]


def _team(hold: str, max_cycles: int):
    env_cfg, mission = load_mission("team")
    env_cfg = merge_overrides(env_cfg, {"limits": {"max_cycles": max_cycles}})
    env = _env(env_cfg, SEED)
    core = env.core
    goals = episode_goals(core, "allocated", mission.team.w_risk)
    settings = mission.closed_loop.model_copy(update={"hold": hold})
    results, agents = closed_loop_team_run(env, "grid", goals, settings,
                                           closed_loop_scouts(core, mission, "boustrophedon"))
    return core, results, agents


def test_the_hold_modes_are_the_configs():
    assert HOLD_MODES == HOLDS == typing.get_args(ClosedLoopConfig.model_fields["hold"].annotation)
    assert ClosedLoopConfig().hold == "unknown"


def test_never_drives_from_the_first_step():
    core, results, agents = _team("never", 300)
    for name, agent in agents.items():
        assert not any(r.held for r in agent.log)
        assert agent.log[0].command > 0  # it moves at once
        assert results[name].held_s == 0.0
    # It drove over ground no scout had measured yet.
    assert sum(r.blind_s for r in results.values()) > 0


def test_deadline_holds_then_drives_for_good_in_time():
    core, results, agents = _team("deadline", 300)
    deadline = 300 * core.cfg.limits.dt_s
    for agent in agents.values():
        held = np.array([r.held for r in agent.log])
        assert held[:10].all()  # the scouts have not mapped its route yet: it waits
        first_go = int(np.argmin(held))
        assert not held[first_go:].any()  # once late it never holds again
        # It went when the plan's remaining time (doubled) no longer fitted.
        t_go = agent.log[first_go].t_s
        assert deadline - 30.0 < t_go < deadline
    # Measured 2026-12-25 on this field: both allocated targets reached within 150 s, none
    # immobilised, where the holding rovers reach none (next test).
    assert sum(r.goals_reached for r in results.values()) == 2
    assert not any(r.stuck for r in results.values())


def test_with_a_far_deadline_the_rover_holds_as_the_default_does():
    """1,000 steps (500 s) is past the end of this mission (about 240 s): the deadline rover
    never runs late and its every decision is the holding rover's."""
    _, res_u, ag_u = _team("unknown", 1000)
    _, res_d, ag_d = _team("deadline", 1000)
    for name in ag_u:
        assert [r.held for r in ag_u[name].log] == [r.held for r in ag_d[name].log]
        assert res_u[name] == res_d[name]
    assert any(r.held for a in ag_u.values() for r in a.log)


def test_heuristic_teams_with_a_time_limit():
    env_cfg, mission = load_mission("team")
    env_cfg = merge_overrides(env_cfg, {"limits": {"max_cycles": 300}})
    hold = heuristic_episode(env_cfg, mission, SEED, "grid", "allocated")
    late = heuristic_episode(env_cfg, mission, SEED, "grid:deadline", "allocated")
    assert (hold.policy, late.policy) == ("heuristic_grid", "heuristic_grid_deadline")
    assert hold.targets_reached < late.targets_reached
    assert hold.time_s == 150.0 and late.time_s <= 150.0  # the window: 300 steps of 0.5 s


def test_bad_hold_modes_are_named(capsys):
    with pytest.raises(ValueError, match=r"hold after ':' must be one of \['unknown', "
                                         r"'deadline', 'never'\], got 'wait'"):
        heuristic_spec("grid:wait")
    assert heuristic_spec("naive") == ("naive", "")
    assert heuristic_label("naive:never") == "heuristic_naive_never"
    with pytest.raises(ValueError, match="hold must be one of"):
        ClosedLoopRover("naive", [[1.0, 1.0]], 0.5, 0.25, 1.0, clock=lambda: 0.0,
                        mapping=lambda: True, hold="later")
    with pytest.raises(ValueError, match="hold='deadline' needs a finite deadline_s"):
        ClosedLoopRover("naive", [[1.0, 1.0]], 0.5, 0.25, 1.0, clock=lambda: 0.0,
                        mapping=lambda: True, hold="deadline")
    with pytest.raises(ValueError, match="deadline_margin must be a finite number >= 1"):
        ClosedLoopRover("naive", [[1.0, 1.0]], 0.5, 0.25, 1.0, clock=lambda: 0.0,
                        mapping=lambda: True, hold="deadline", deadline_s=10.0,
                        deadline_margin=0.5)
    with pytest.raises(ConfigError, match="hold"):
        load_mission({"scenario": {"name": "white_sands"},
                      "mission": {"closed_loop": {"hold": "wait"}}})
    from lsrc_env.cli import main as lsrc

    assert lsrc(["evaluate-team", "--episodes", "1", "--planners", "grid:wait"]) == 2
    assert "--planners: heuristic team 'grid:wait'" in capsys.readouterr().err
    assert lsrc(["evaluate-team", "--episodes", "1", "--planners", "grid:never",
                 "grid:never"]) == 2
    assert "given twice" in capsys.readouterr().err
