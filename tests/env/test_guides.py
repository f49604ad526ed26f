"""Planner guides in the rovers' observations (``observation.rover_guide``)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from helpers import assert_rover_entries_only_added

from lsrc_env.config import ConfigError, resolve_config
from lsrc_env.env.core import ScoutRoverCore
from lsrc_env.env.guides import GUIDE_HEAD, RoverGuides
from lsrc_env.env.types import RoverState
from lsrc_env.mapping.maps import MapGrid

GUIDED = {"observation": {"rover_guide": True}, "limits": {"max_cycles": 400}}


def _world(obstacle: np.ndarray, start=(5.0, 1.0), goal=(5.0, 9.0)):
    """A 10 m x 10 m map with the given obstacle cells, one rover and one goal (no field:
    the guide reads only the rover's estimated risk maps and its kinematics)."""
    grid = MapGrid.from_extent(0.0, 10.0, 0.0, 10.0, 0.25)
    assert obstacle.shape == grid.shape
    rover = RoverState(pos_m=np.array(start), goals_xy=np.array([goal]))
    state = SimpleNamespace(grid=grid, rovers=[rover], t_s=0.0)
    risk = SimpleNamespace(obstacle=obstacle, p_stuck=obstacle * 0.9)
    return state, SimpleNamespace(risk=[risk]), grid


def _wall(grid: MapGrid, gap_x: tuple[float, float] | None) -> np.ndarray:
    """An east-west wall at y in [4.5, 5.5] m, open for x in ``gap_x``."""
    yy, xx = np.meshgrid(grid.y_m, grid.x_m, indexing="ij")
    wall = (yy > 4.5) & (yy < 5.5)
    if gap_x is not None:
        wall &= ~((xx > gap_x[0]) & (xx < gap_x[1]))
    return wall


def test_guide_leads_round_a_wall_through_its_gap():
    grid = MapGrid.from_extent(0.0, 10.0, 0.0, 10.0, 0.25)
    state, belief, _ = _world(_wall(grid, gap_x=(0.5, 2.0)))
    guides = RoverGuides(1, lookahead_m=1.0, replan_s=5.0)
    diag = np.hypot(10.0, 10.0)
    dx, dy, clear = guides.head(state, belief, 0, diag)
    # The goal is straight north; the only way is through the gap far to the west. The
    # point lies 1 m along the route (a chain of cells: at most 1 m away as the crow flies).
    assert clear == 1.0
    assert dx < 0 and 0.7 < np.hypot(dx, dy) * diag <= 1.0 + 1e-9
    plan = guides.plan_xy(0)
    crossing = plan[np.abs(plan[:, 1] - 5.0) < 0.5]
    assert crossing.size and crossing[:, 0].max() < 2.0
    # Walking towards the guide point reaches the goal through the gap (cutting its corners
    # by less than a cell: the point lies 1 m ahead on a plan that hugs the wall).
    rover, walked = state.rovers[0], []
    for step in range(200):
        state.t_s = 0.5 * step
        dx, dy, _ = guides.head(state, belief, 0, diag)
        v = np.array([dx, dy]) * diag
        rover.pos_m = rover.pos_m + 0.25 * v / max(np.linalg.norm(v), 1e-9)
        walked.append(rover.pos_m)
        if np.linalg.norm(rover.pos_m - rover.goals_xy[0]) < 0.3:
            break
    assert np.linalg.norm(rover.pos_m - rover.goals_xy[0]) < 0.3
    walked = np.array(walked)
    in_wall = walked[np.abs(walked[:, 1] - 5.0) < 0.5]
    assert in_wall.size and in_wall[:, 0].max() < 2.25


def test_a_closed_wall_still_guides_and_says_so():
    grid = MapGrid.from_extent(0.0, 10.0, 0.0, 10.0, 0.25)
    state, belief, _ = _world(_wall(grid, gap_x=None))
    dx, dy, clear = RoverGuides(1).head(state, belief, 0, np.hypot(10.0, 10.0))
    assert clear == 0.0
    assert dy > 0  # through the wall at its least bad: towards the goal


def test_replans_on_time_and_on_a_new_goal_not_on_a_second_read():
    grid = MapGrid.from_extent(0.0, 10.0, 0.0, 10.0, 0.25)
    state, belief, _ = _world(np.zeros(grid.shape, dtype=bool))
    state.rovers[0].goals_xy = np.array([[5.0, 4.0], [8.0, 8.0]])
    guides = RoverGuides(1, replan_s=5.0)
    for t, expect in ((0.0, 1), (0.0, 1), (4.5, 1), (5.0, 2), (5.5, 2)):
        state.t_s = t
        guides.head(state, belief, 0, 14.0)
        assert guides.plans_made == expect, t
    state.rovers[0].goal_idx = 1
    guides.head(state, belief, 0, 14.0)
    assert guides.plans_made == 3
    assert np.allclose(guides.plan_xy(0)[-1], [8.0, 8.0], atol=0.2)
    state.rovers[0].goals_xy = np.array([[5.0, 4.0], [2.0, 8.0]])  # set_goals mid-episode
    guides.head(state, belief, 0, 14.0)
    assert guides.plans_made == 4 and np.allclose(guides.plan_xy(0)[-1], [2.0, 8.0])
    state.rovers[0].goal_idx = 2  # every goal reached: done, zeros, no plan
    assert guides.head(state, belief, 0, 14.0) == [0.0, 0.0, 0.0]
    assert guides.plans_made == 4


def test_layout_and_observations_with_and_without_the_guide():
    plain = ScoutRoverCore("team_procedural", {"limits": {"max_cycles": 400}})
    guided = ScoutRoverCore("team_procedural", GUIDED)
    lay = guided.observation_layout("rover_1")
    names = lay.names
    assert names[7:10] == list(GUIDE_HEAD) and names[:7] == plain.observation_layout(
        "rover_1").names[:7]
    assert guided.obs_size("rover_0") == plain.obs_size("rover_0") + 3
    assert guided.obs_size("scout_0") == plain.obs_size("scout_0")  # scouts unchanged

    def entries(g):
        assert np.all(np.abs(g[:2]) <= 1) and g[2] in (0.0, 1.0)

    assert_rover_entries_only_added(plain, guided, np.s_[7:10], steps=40, seed=4,
                                    check_added=entries)


def test_guide_points_along_the_rovers_own_plan_in_the_env():
    core = ScoutRoverCore("team_procedural", GUIDED)
    core.reset(seed=2)
    lay = core.observation_layout("rover_0")
    diag = np.hypot(*np.ptp(np.array(core.extent).reshape(2, 2), axis=1))
    obs = core.observe("rover_0")
    plan = core.observer.guides.plan_xy(0)
    r = core.rover_state("rover_0")
    point = r.pos_m + diag * np.array([obs[lay["guide_dx"]][0], obs[lay["guide_dy"]][0]])
    assert np.min(np.linalg.norm(plan - point, axis=1)) < 1e-3  # a point of the plan
    assert np.allclose(plan[-1], r.goals_xy[r.goal_idx], atol=0.2)  # to the current goal


def test_shared_layout_gives_scouts_zeros():
    core = ScoutRoverCore("team_procedural", {"observation": {"rover_guide": True,
                                                              "layout": "shared"}})
    core.reset(seed=0)
    lay = core.observation_layout("scout_0")
    assert lay.names[10:13] == list(GUIDE_HEAD)
    assert np.all(core.observe("scout_0")[lay["guide_dx"].start:lay["guide_clear"].stop] == 0)
    assert core.obs_size("scout_0") == core.obs_size("rover_0")


@pytest.mark.parametrize("bad, key", [({"rover_guide": "yes"}, "rover_guide"),
                                       ({"guide_lookahead_m": 0.0}, "guide_lookahead_m"),
                                       ({"guide_replan_s": -1.0}, "guide_replan_s")])
def test_bad_guide_settings_are_named(bad, key):
    with pytest.raises(ConfigError, match=key):
        resolve_config("team_procedural", {"observation": bad})


def test_guides_refuse_bad_intervals():
    with pytest.raises(ValueError, match="guide_replan_s"):
        RoverGuides(1, replan_s=float("nan"))


def test_batched_engine_names_the_shared_guide():
    from lsrc_env.batched.engine import BatchedScoutCoverage

    cfg = resolve_config("procedural", {"observation": {"rover_guide": True,
                                                        "layout": "shared"}})
    assert "rover_guide" in BatchedScoutCoverage.unsupported(cfg)
    per_role = resolve_config("procedural", {"observation": {"rover_guide": True}})
    assert BatchedScoutCoverage.unsupported(per_role) is None  # scouts' observation as ever


def test_flat_keyword_turns_the_guide_on_and_is_validated():
    from lsrc_env import scout_rover_v0

    env = scout_rover_v0.parallel_env("team_procedural", rover_guide=True)
    obs, _ = env.reset(seed=3)
    assert obs["rover_0"].shape == env.observation_space("rover_0").shape == (494,)
    assert env.observation_layout("rover_0").names[7:10] == list(GUIDE_HEAD)
    with pytest.raises(ConfigError, match="rover_guide"):
        scout_rover_v0.parallel_env("team_procedural", rover_guide="yes")


def test_team_guided_is_team_procedural_with_the_guide_and_allocated_goals():
    # The config extends its base (base:) by a few keys: it is the base with those keys.
    guided = resolve_config("team_guided", None).model_dump()
    base = resolve_config("team_procedural", {
        "observation": {"rover_guide": True}, "science": {"goal_assignment": "allocated"}})
    assert guided == base.model_dump()
