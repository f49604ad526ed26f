"""Route-aware scout observations (``observation.route_aware``): the route window, the offset
to the nearest unmapped stretch of a route, the teammates, and that the default observation
is untouched."""

from __future__ import annotations

import copy
import math

import gymnasium as gym
import numpy as np
import pytest
from helpers import record_episode  # seeded random actions, every agent's obs and rewards
from hypothesis import given, settings
from hypothesis import strategies as st

from lsrc_env import scout_rover_v0
from lsrc_env.config import ConfigError
from lsrc_env.env.core import ScoutRoverCore
from lsrc_env.env.observer import ROUTE_HEAD
from lsrc_env.env.routes import current_routes
from lsrc_env.geometry import point_segment_distance
from lsrc_env.views.vector import ScoutCoverageVectorEnv

#: A window that covers the whole Ames LHS-1 map (16 x 24 cells) from any cell.
WHOLE = {"observation": {"route_aware": True, "window_cells": 49}}
TEAM = dict(config="ames_lhs1", n_rovers=2, overrides={"observation": {"window_cells": 5}})


def _virtual_core(**obs) -> ScoutRoverCore:
    return ScoutRoverCore("ames_lhs1", overrides={"observation": {**WHOLE["observation"],
                                                                  **obs}},
                          simulate_rovers=False)


def _route_distance(xy: np.ndarray, route: np.ndarray) -> float:
    """Brute force: distance from one point to a polyline."""
    return min(point_segment_distance(xy.tolist(), a.tolist(), b.tolist())
               for a, b in zip(route[:-1], route[1:]))


def _grid_windows(core: ScoutRoverCore, scout: str = "scout_0") -> dict[str, np.ndarray]:
    """The scout's window blocks cut to the map grid (the window covers it), and its header."""
    obs = core.observe(scout)
    parts = core.observation_layout(scout).split(obs)
    k = core.window
    iy, ix = core.episode.grid.cell_of(*core.episode.scouts[int(scout[-1])].pos_m.tolist())
    ny, nx = core.episode.grid.shape
    p = k // 2
    cut = (slice(p - iy, p - iy + ny), slice(p - ix, p - ix + nx))
    out = {name: v[cut] for name, v in parts.items() if name.startswith("map/")}
    out.update({name: float(v) for name, v in parts.items() if v.shape == ()})
    return out


def _expected_corridor(core: ScoutRoverCore, route: np.ndarray) -> np.ndarray:
    corridor = core.cfg.observation.route_corridor_m
    d = np.array([_route_distance(p, route) for p in np.array(core.episode.grid.xy)])
    return (d <= corridor).reshape(core.episode.grid.shape)


@pytest.mark.parametrize("plan", [None, [[3.5, 0.5], [3.5, 5.5], [0.5, 5.5]]])
def test_route_window_is_the_std_exactly_along_the_route(plan):
    core = _virtual_core()
    route = core.episode.routes_xy[0] if plan is None else np.array(plan)
    if plan is not None:
        core.set_plan("rover_0", plan)
    # Map a few footsteps on and off the route first, so the std is not 1 everywhere.
    core.survey("scout_0", [[0.5, 2.0], [2.0, 2.0], [2.0, 0.5]])
    w = _grid_windows(core)
    along = _expected_corridor(core, route)
    assert 10 < along.sum() < along.size - 10  # a corridor, not the whole field
    np.testing.assert_array_equal(w["map/route"] > 0, along)
    np.testing.assert_array_equal(w["map/route"][along], w["map/std"][along])
    assert w["map/std"].min() < 0.5  # the survey mapped cells: the std is not flat
    # Outside the field the route window reads 0 (the std window reads 1 there).
    k = core.window
    full = core.observation_layout("scout_0").split(core.observe("scout_0"))["map/route"]
    assert full.shape == (k, k) and full.sum() == pytest.approx(w["map/route"].sum(), rel=1e-6)


def test_route_offset_points_at_the_nearest_unmapped_stretch_and_moves_once_mapped():
    core = _virtual_core()
    diag = math.hypot(core.extent[1] - core.extent[0], core.extent[3] - core.extent[2])
    thr = core.cfg.observation.route_unmapped_std
    along = _expected_corridor(core, core.episode.routes_xy[0]).ravel()
    xy = np.array(core.episode.grid.xy)
    targets = []
    for _ in range(3):
        w = _grid_windows(core)
        pos = core.episode.scouts[0].pos_m
        unmapped = along & (w["map/std"].ravel() > thr)
        assert unmapped.any()
        nearest = xy[unmapped][np.argmin(np.hypot(*(xy[unmapped] - pos).T))]
        target = pos + diag * np.array([w["route_dx"], w["route_dy"]])
        np.testing.assert_allclose(target, nearest, atol=1e-5 * diag)
        targets.append(target)
        core.survey("scout_0", [target, target + [0.3, 0.3], target + [0.6, 0.6]])
        # Mapped: the target is no longer unmapped, and the offset points elsewhere.
        iy, ix = core.episode.grid.cell_of(*target.tolist())
        assert _grid_windows(core)["map/std"][iy, ix] <= thr
    assert min(np.hypot(*(targets[i] - targets[j])) for i in range(3) for j in range(i)) > 0.2


def test_route_offset_is_zero_once_the_whole_route_is_mapped():
    core = _virtual_core(route_unmapped_std=0.99)
    route = core.episode.routes_xy[0]
    legs = [np.linspace(a, b, 40) for a, b in zip(route[:-1], route[1:])]
    core.episode.scouts[0].budget_m = 1e3
    core.survey("scout_0", np.vstack(legs))
    w = _grid_windows(core)
    assert (w["route_dx"], w["route_dy"]) == (0.0, 0.0)
    assert w["map/route"].max() > 0  # the route is still there, only mapped


def test_teammates_are_the_nearest_other_scout_and_rover():
    ov = {"observation": {"route_aware": True}, "scouts": [{}, {}, {}]}
    env = scout_rover_v0.parallel_env("ames_lhs1", n_rovers=3, overrides=ov)
    env.reset(seed=1)
    core = env.core
    diag = math.hypot(core.extent[1] - core.extent[0], core.extent[3] - core.extent[2])
    scouts = [s.pos_m for s in core.episode.scouts]
    rovers = [r.pos_m for r in core.episode.rovers]
    for i in range(3):
        head = env.observation_layout(f"scout_{i}").split(core.observe(f"scout_{i}"))
        mate = min((p for j, p in enumerate(scouts) if j != i),
                   key=lambda p: np.hypot(*(p - scouts[i])))
        rover = min(rovers, key=lambda p: np.hypot(*(p - scouts[i])))
        np.testing.assert_allclose([head["scout_dx"], head["scout_dy"]],
                                   (mate - scouts[i]) / diag, atol=1e-6)
        np.testing.assert_allclose([head["rover_dx"], head["rover_dy"]],
                                   (rover - scouts[i]) / diag, atol=1e-6)
        assert np.hypot(head["scout_dx"], head["scout_dy"]) > 0


def test_a_moving_rover_s_route_starts_where_it_is_and_a_plan_replaces_it():
    env = scout_rover_v0.parallel_env("ames_lhs1", route_aware=True, overrides=WHOLE)
    env.reset(seed=0)
    core = env.core
    for _ in range(15):
        env.step({a: np.array([0.0, 0.0]) if a.startswith("scout") else np.array([1.0, 0.0])
                  for a in env.agents})
    r = core.episode.rovers[0]
    assert r.pos_m[0] > core.episode.routes_xy[0][0, 0] + 0.3  # it drove away from its start
    route = np.vstack([r.pos_m, r.goals_xy[r.goal_idx:]])
    np.testing.assert_array_equal(_grid_windows(core)["map/route"] > 0,
                                  _expected_corridor(core, route))
    plan = np.array([r.pos_m - [0.2, 0.0], r.pos_m, [r.pos_m[0], 5.5]])
    core.set_plan("rover_0", plan)
    np.testing.assert_array_equal(_grid_windows(core)["map/route"] > 0,
                                  _expected_corridor(core, plan[1:]))
    core.set_plan("rover_0", None)
    np.testing.assert_array_equal(_grid_windows(core)["map/route"] > 0,
                                  _expected_corridor(core, route))
    # A plan that stopped short of the goal, with the rover at its end: the straight line
    # again (the rest of the plan is one point, no route).
    core.set_plan("rover_0", np.array([r.pos_m - [0.5, 0.0], r.pos_m]))
    (shown,) = current_routes(core.episode)
    np.testing.assert_array_equal(shown, route)


def test_the_state_holds_the_route_channel_over_the_whole_map():
    """A centralised critic sees the routes too: ``state()`` gains ``map/route``, the scouts'
    route channel over the whole grid (equal to the window that covers the map), and the
    default state is unchanged."""
    core = _virtual_core()
    core.set_plan("rover_0", [[3.5, 0.5], [3.5, 5.5], [0.5, 5.5]])
    core.survey("scout_0", [[0.5, 2.0], [2.0, 2.0], [3.5, 2.0]])
    layout = core.state_layout()
    state = core.state()
    assert state.shape == (core.state_size(),) == (layout.size,)
    route = layout.split(state)["map/route"]
    assert route.shape == core.episode.grid.shape
    np.testing.assert_array_equal(route, _grid_windows(core)["map/route"])
    along = _expected_corridor(core, np.array([[3.5, 0.5], [3.5, 5.5], [0.5, 5.5]]))
    np.testing.assert_array_equal(route > 0, along)
    assert route[along].min() < 0.5  # the footstep on the plan mapped part of it
    plain = ScoutRoverCore("ames_lhs1", overrides={"observation": {"window_cells": 49}},
                           simulate_rovers=False)
    plain.survey("scout_0", [[0.5, 2.0], [2.0, 2.0], [3.5, 2.0]])
    assert "map/route" not in plain.state_layout().names
    assert plain.state_size() == core.state_size() - route.size
    np.testing.assert_array_equal(plain.state(), state[:plain.state_size()])


# ---------------------------------------------------------------- the default is untouched
@pytest.mark.parametrize("layout", ["per_role", "shared"])
def test_the_option_only_adds_blocks(layout):
    """Route on and off: the same episode, every block of the default layout equal to the
    bit, the route blocks added (scouts; in the shared layout 0 for rovers)."""
    envs = {on: scout_rover_v0.parallel_env(**TEAM, obs_layout=layout, route_aware=on)
            for on in (False, True)}
    off, on = (record_episode(envs[v], steps=40) for v in (False, True))
    for a in envs[False].possible_agents:
        plain, routed = envs[False].observation_layout(a), envs[True].observation_layout(a)
        scout = a.startswith("scout")
        added = [n for n in routed.names if n not in plain.names]
        assert added == ([*ROUTE_HEAD, "map/route"] if scout or layout == "shared" else [])
        np.testing.assert_array_equal(off[f"reward/{a}"], on[f"reward/{a}"])
        assert envs[True].observation_space(a).shape == (routed.size,)
        for o_off, o_on in zip(off[f"obs/{a}"], on[f"obs/{a}"], strict=True):
            assert envs[True].observation_space(a).contains(o_on)
            s_off, s_on = plain.split(o_off), routed.split(o_on)
            for name in plain.names:
                np.testing.assert_array_equal(s_off[name], s_on[name], err_msg=f"{a} {name}")
            if not scout and added:
                assert all(not np.any(s_on[n]) for n in added)
    # Not vacuous: the route blocks of the scout move during the episode.
    lay = envs[True].observation_layout("scout_0")
    scout = on["obs/scout_0"]
    assert np.ptp(scout[:, lay["route_dx"]]) > 0 and scout[:, lay["map/route"]].max() > 0


@pytest.mark.parametrize("layout", ["per_role", "shared"])
def test_route_aware_env_passes_the_pettingzoo_parallel_api_test(layout):
    from pettingzoo.test import parallel_api_test

    parallel_api_test(scout_rover_v0.parallel_env("ames_lhs1", obs_layout=layout,
                                                  route_aware=True, max_cycles=30),
                      num_cycles=30)


def test_scout_coverage_and_the_vector_env_see_the_virtual_routes():
    env = gym.make("lsrc/ScoutCoverage-v0", config="ames_lhs1", route_aware=True,
                   overrides={"observation": {"window_cells": 49}})
    obs, _ = env.reset(seed=0)
    core = env.unwrapped.core
    assert env.observation_space.shape == (5 + 6 + 5 * 49 * 49,)
    assert env.observation_space.contains(obs)
    np.testing.assert_array_equal(_grid_windows(core)["map/route"] > 0,
                                  _expected_corridor(core, core.episode.routes_xy[0]))
    for _ in range(10):
        obs, *_ = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
    venv = ScoutCoverageVectorEnv(2, config="ames_lhs1", route_aware=True, max_episode_steps=8)
    vobs, _ = venv.reset(seed=0)
    assert vobs.shape == (2, 5 + 6 + 5 * 11 * 11)
    lay = venv.envs[0].core.observation_layout("scout_0")
    for _ in range(8):
        assert venv.observation_space.contains(vobs) and (vobs[:, lay["map/route"]] > 0).any()
        vobs, *_ = venv.step(venv.action_space.sample())


def test_the_route_blocks_do_not_read_the_true_field():
    """The scout's observation is a function of the maps and the kinematics: swapping the
    true field under a copy of the episode changes none of it."""
    env = scout_rover_v0.parallel_env("ames_lhs1", n_rovers=2, route_aware=True)
    env.reset(seed=2)
    for _ in range(10):
        env.step({a: np.array([0.5, 0.8]) for a in env.agents})
    other = ScoutRoverCore("ames_lhs1")
    other.reset(seed=77)
    assert not np.array_equal(other.episode.field.alpha_ncm3, env.core.episode.field.alpha_ncm3)
    twin = copy.deepcopy(env)
    twin.core.episode.field = other.episode.field
    for a in ("scout_0", "rover_0"):
        np.testing.assert_array_equal(env.core.observe(a), twin.core.observe(a))
    truth = env.core.episode.field.alpha_at(env.core.episode.grid.xy).astype(np.float32)
    assert not np.isin(env.core.observe("scout_0"), truth).any()


def test_bad_route_options_and_plans_are_named():
    with pytest.raises(ConfigError, match=r"observation\.route_aware"):
        scout_rover_v0.parallel_env("ames_lhs1", route_aware="yes")
    with pytest.raises(ConfigError, match=r"observation\.route_corridor_m"):
        scout_rover_v0.parallel_env("ames_lhs1", overrides={
            "observation": {"route_aware": True, "route_corridor_m": -1.0}})
    with pytest.raises(ConfigError, match=r"observation\.route_unmapped_std"):
        scout_rover_v0.parallel_env("ames_lhs1", overrides={
            "observation": {"route_unmapped_std": 1.5}})
    core = _virtual_core()
    with pytest.raises(KeyError, match=r"unknown rover 'rover_5'"):
        core.set_plan("rover_5", [[0, 0], [1, 1]])
    with pytest.raises(ValueError, match=r"path_xy of rover_0 must be a finite \(k >= 2, 2\)"):
        core.set_plan("rover_0", [[0.0, 0.0]])
    with pytest.raises(ValueError, match=r"must be a finite"):
        core.set_plan("rover_0", [[0.0, 0.0], [np.nan, 1.0]])


@settings(max_examples=150, deadline=None)
@given(st.integers(1, 200), st.sampled_from([0.25, 0.3, 0.5, 1.0]), st.booleans(),
       st.integers(0, 2**32 - 1))
def test_the_corridor_kernel_marks_the_cells_the_distance_to_the_route_does(n, radius, snap,
                                                                           seed):
    """corridor_mask (each segment visits the cells near it) marks exactly the cells whose
    distance to the route is within the radius, also for routes through cell centres."""
    from lsrc_env.env.routes import corridor_mask
    from lsrc_env.geometry import polyline_distance
    from lsrc_env.mapping.maps import MapGrid

    rng = np.random.default_rng(seed)
    grid = MapGrid.from_extent(0.0, 10.0, 0.0, 8.0, 0.25)
    route = np.cumsum(rng.normal(0.0, 0.3, (n, 2)), axis=0) + rng.uniform(0.0, 8.0, 2)
    if snap:  # vertices on cell centres: distances tie with the radius
        route = np.round((route - 0.125) / 0.25) * 0.25 + 0.125
    expected = (polyline_distance(np.array(grid.xy), route) <= radius).reshape(grid.shape)
    np.testing.assert_array_equal(corridor_mask(grid.x_m, grid.y_m, [route], radius), expected)
