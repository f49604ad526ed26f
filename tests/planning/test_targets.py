"""Target allocation (lsrc_env.planning.targets) and the env's allocated goals
(``science.goal_assignment: allocated``)."""

from __future__ import annotations

import numpy as np
import pytest

from lsrc_env.config import ConfigError, load_config, merge_overrides
from lsrc_env.planning.base import PlanningMaps
from lsrc_env.planning.targets import split_goals

AXIS = np.arange(0.125, 10.0, 0.25)  # a 10 m x 10 m map at 0.25 m


def _maps(wall_x: tuple[float, float] | None = None) -> PlanningMaps:
    """Free ground, or with an obstacle band between x = wall_x[0] and wall_x[1] across the
    whole height (nothing crosses it)."""
    obstacle = np.zeros((AXIS.size, AXIS.size), dtype=bool)
    if wall_x is not None:
        obstacle[:, (AXIS > wall_x[0]) & (AXIS < wall_x[1])] = True
    return PlanningMaps(AXIS, AXIS, obstacle, p_stuck=np.zeros_like(obstacle, dtype=float))


def test_each_target_goes_to_one_rover_and_every_rover_has_one():
    starts = [[1.0, 1.0], [9.0, 1.0]]
    targets = [[8.5, 8.0], [1.5, 8.0], [8.0, 4.0]]
    goals = split_goals([_maps(), _maps()], starts, targets)
    assert [len(g) for g in goals] == [1, 2]
    assert goals[0].tolist() == [[1.5, 8.0]]
    assert goals[1].tolist() == [[8.0, 4.0], [8.5, 8.0]]  # the nearer first


def test_a_target_no_rover_can_reach_goes_to_the_rover_with_fewest_goals():
    # Rover 0 is walled in west of x = 3 (its own map), rover 1 east of x = 7 (its map):
    # the middle target is unreachable for both; rover 0 reaches one target, rover 1 two.
    starts = [[1.0, 1.0], [9.0, 1.0]]
    targets = [[1.0, 9.0], [8.5, 9.0], [9.0, 5.0], [5.0, 5.0]]
    maps = [_maps((3.0, 4.0)), _maps((6.0, 7.0))]
    goals = split_goals(maps, starts, targets)
    assert goals[0].tolist() == [[1.0, 9.0], [5.0, 5.0]]
    assert sorted(goals[1].tolist()) == [[8.5, 9.0], [9.0, 5.0]]


def test_fewer_targets_than_rovers_sends_the_spare_rover_to_its_nearest_target():
    goals = split_goals([_maps()] * 3, [[1.0, 1.0], [9.0, 1.0], [9.0, 9.0]],
                        [[2.0, 2.0], [8.0, 2.5]])
    assert [g.tolist() for g in goals] == [[[2.0, 2.0]], [[8.0, 2.5]], [[8.0, 2.5]]]


def test_split_goals_names_bad_input():
    with pytest.raises(ValueError, match="one map per rover: 1 maps for 2 starts"):
        split_goals([_maps()], [[1.0, 1.0], [2.0, 2.0]], [[5.0, 5.0]])
    with pytest.raises(ValueError, match="at least one target"):
        split_goals([_maps()], [[1.0, 1.0]], np.zeros((0, 2)))
    with pytest.raises(ValueError, match="targets_xy must be a finite"):
        split_goals([_maps()], [[1.0, 1.0]], [[np.nan, 1.0]])


# ---------------------------------------------------------------- in the env
def _team_env(config: str, seed: int, **science):
    from lsrc_env import scout_rover_v0

    env = scout_rover_v0.parallel_env(config=config, overrides={"science": science})
    obs, _ = env.reset(seed=seed)
    return env, obs


@pytest.mark.parametrize("config", ["team", "team_procedural"])
def test_allocated_goals_split_the_targets_the_every_mode_gives_every_rover(config):
    from lsrc_env.training.team_eval import allocated_goals

    for seed in (0, 5):
        every, _ = _team_env(config, seed)
        alloc, obs = _team_env(config, seed, goal_assignment="allocated")
        targets = every.core.targets_xy
        assert np.array_equal(alloc.core.targets_xy, targets)  # the same episode
        for n in every.core.rover_names:  # every: each rover all targets
            assert np.array_equal(every.core.rover_state(n).goals_xy, targets)
        given = {n: alloc.core.rover_state(n).goals_xy for n in alloc.core.rover_names}
        assert all(len(g) >= 1 for g in given.values())
        assert sorted(map(tuple, np.vstack(list(given.values())).tolist())) == sorted(
            map(tuple, targets.tolist()))  # each target once
        # The first observation is of the allocated goals, not of every target.
        for n in alloc.core.rover_names:
            assert np.array_equal(obs[n], alloc.core.observe(n))
            if not np.array_equal(given[n][0], targets[0]):
                assert not np.array_equal(obs[n], every.core.observe(n))
        # What the team evaluation's allocation gives on the every-mode env (and sets).
        split = allocated_goals(every.core)
        assert {n: g.tolist() for n, g in split.items()} == {
            n: g.tolist() for n, g in given.items()}
        for n in every.core.rover_names:
            assert np.array_equal(every.core.observe(n), obs[n])


def test_a_rover_reaching_a_target_it_was_not_given_scores_nothing():
    env, _ = _team_env("team", 0, goal_assignment="allocated")
    core = env.core
    g0 = core.rover_state("rover_0").goals_xy
    other = [t for t in core.targets_xy.tolist() if t not in g0.tolist()]
    assert other  # rover 1's target
    r = core.rover_state("rover_0")
    r.pos_m = np.array(other[0], dtype=float)
    env.step({a: np.zeros(2, dtype=np.float32) for a in env.agents})
    assert core.rover_state("rover_0").goals_reached == 0


def test_allocated_goals_need_a_target_per_rover():
    cfg = load_config("team_procedural")
    with pytest.raises(ConfigError, match="science.goal_assignment.*2 rovers need at least "
                                          "as many targets, got 1"):
        merge_overrides(cfg, {"science": {"goal_assignment": "allocated", "n_targets": 1}})
    with pytest.raises(ConfigError, match="goal_assignment"):
        merge_overrides(cfg, {"science": {"goal_assignment": "nearest"}})
