"""Baseline agents: the boustrophedon covers its region, planned rovers reach goals, and no
agent is ever handed the true field (recorded inputs and a static import check)."""

from __future__ import annotations

import ast
import dataclasses
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import UniformField
from hypothesis import given, settings
from hypothesis import strategies as st

from agents import (
    BoustrophedonScout,
    RandomAgent,
    boustrophedon_waypoints,
    grid_rover,
    naive_rover,
    potential_field_rover,
)
from lsrc_env import scout_rover_v0
from lsrc_env.env.core import EstimatedMaps
from lsrc_env.planning.coverage import inset_region
from lsrc_env.terrain.fields import RegolithField

AGENTS_DIR = Path(__file__).parents[2] / "agents"
BASELINES_DIR = Path(__file__).parents[2] / "lsrc_env" / "agents"


def _lane_distance(points: np.ndarray, waypoints: np.ndarray) -> np.ndarray:
    """Distance from each point (n, 2) to the nearest segment of the zig-zag."""
    d = np.full(len(points), np.inf)
    for a, b in zip(waypoints[:-1], waypoints[1:]):
        ab = b - a
        t = np.clip((points - a) @ ab / max(float(ab @ ab), 1e-12), 0.0, 1.0)
        d = np.minimum(d, np.linalg.norm(points - (a + t[:, None] * ab), axis=1))
    return d


# ---------------------------------------------------------------- boustrophedon
def test_boustrophedon_lanes_alternate_and_span_the_region():
    wp = boustrophedon_waypoints((0.0, 4.0, 1.0, 7.0), 1.0)
    assert wp.shape == (10, 2)  # 5 lanes at x = 0, 1, 2, 3, 4
    np.testing.assert_allclose(wp[::2, 0], [0, 1, 2, 3, 4])
    np.testing.assert_allclose(wp[:, 1], [1, 7, 7, 1, 1, 7, 7, 1, 1, 7])
    along_x = boustrophedon_waypoints((0.0, 4.0, 1.0, 7.0), 2.0, along="x")
    np.testing.assert_allclose(along_x[::2, 1], [1, 3, 5, 7])
    np.testing.assert_allclose(along_x[:4, 0], [0, 4, 4, 0])


@settings(max_examples=30, deadline=None)
@given(x0=st.floats(-5, 5), y0=st.floats(-5, 5), w=st.floats(0.3, 12), h=st.floats(0.3, 12),
       spacing=st.floats(0.2, 3.0), along=st.sampled_from(["x", "y"]))
def test_boustrophedon_covers_every_point_of_its_region(x0, y0, w, h, spacing, along):
    region = (x0, x0 + w, y0, y0 + h)
    wp = boustrophedon_waypoints(region, spacing, along)
    assert (wp[:, 0] >= x0 - 1e-9).all() and (wp[:, 0] <= x0 + w + 1e-9).all()
    assert (wp[:, 1] >= y0 - 1e-9).all() and (wp[:, 1] <= y0 + h + 1e-9).all()
    u, v = np.meshgrid(np.linspace(0, 1, 15), np.linspace(0, 1, 15))
    pts = np.column_stack([x0 + w * u.ravel(), y0 + h * v.ravel()])
    offsets = np.unique(wp[:, 0] if along == "y" else wp[:, 1])
    gap = float(np.diff(offsets).max()) if len(offsets) > 1 else 0.0
    across = w if along == "y" else h
    # Lanes are never farther apart than requested, so no point of the region is farther
    # than half a spacing from the walk.
    assert gap <= spacing + 1e-9
    assert _lane_distance(pts, wp).max() <= min(spacing, across) / 2 + 1e-9


def test_boustrophedon_lanes_are_at_most_the_requested_spacing_apart():
    wp = boustrophedon_waypoints((0.0, 3.5, 0.0, 6.0), 1.0)
    assert np.diff(np.unique(wp[:, 0])).max() <= 1.0 + 1e-9


def test_boustrophedon_rejects_bad_arguments():
    with pytest.raises(ValueError, match="region must be"):
        boustrophedon_waypoints((1.0, 0.0, 0.0, 1.0), 1.0)
    with pytest.raises(ValueError, match="lane_spacing_m must be finite and > 0"):
        boustrophedon_waypoints((0.0, 1.0, 0.0, 1.0), 0.0)
    with pytest.raises(ValueError, match="along must be 'x' or 'y'"):
        boustrophedon_waypoints((0.0, 1.0, 0.0, 1.0), 0.5, along="z")


def test_boustrophedon_scout_walks_every_lane_and_finishes_in_the_env():
    env = scout_rover_v0.parallel_env(overrides={"scenario": {"name": "ames_lhs1"},
                                                 "rovers": []})
    obs, _ = env.reset(seed=0)
    core = env.core
    region = inset_region(core.extent)
    step_m = core.gaits[0].speed_mps * core.cfg.limits.dt_s
    scout = BoustrophedonScout(region, lane_spacing_m=1.0, max_step_m=step_m)
    steps = 0
    while not scout.finished and env.agents:
        obs, *_ = env.step({"scout_0": scout.act(obs["scout_0"], env.estimated_maps("scout_0"))})
        steps += 1
    assert scout.finished and "scout_0" in env.agents  # done before the budget ran out
    trail = np.asarray(core.episode.scouts[0].trail_xy)
    # It passed through every lane end, in order, and walked no more than the zig-zag.
    hits = [int(np.argmin(np.linalg.norm(trail - w, axis=1))) for w in scout.waypoints]
    assert hits == sorted(hits)
    assert all(np.linalg.norm(trail[h] - w) < 0.05 for h, w in zip(hits, scout.waypoints))
    walked = core.episode.scouts[0].walked_m
    assert scout.length_m - 0.1 < walked < scout.length_m * 1.02 + 0.5
    # Its footsteps cover the region: every map cell inside is near a measurement.
    xy = core.episode.grid.xy
    inside = ((xy[:, 0] >= region[0]) & (xy[:, 0] <= region[1])
              & (xy[:, 1] >= region[2]) & (xy[:, 1] <= region[3]))
    feet = core.episode.mapper.measurements[:, :2]
    gap = np.min(np.linalg.norm(xy[inside, None, :] - feet[None], axis=2), axis=1)
    lane_gap = (region[1] - region[0]) / (len(scout.waypoints) // 2 - 1)
    assert gap.max() <= (lane_gap / 2 + core.gaits[0].step_length_m / 2
                         + core.episode.grid.x_m[1] / 2)


# ---------------------------------------------------------------- planned rovers, random
@pytest.mark.parametrize("make", [potential_field_rover, naive_rover, grid_rover])
def test_planned_rovers_reach_their_goals_from_observations_and_maps(make):
    goals = np.array([[6.0, 5.0], [9.0, 8.0]])
    ov = {"scouts": [], "rovers": [{"type": "wheeled", "start_xy": [2.0, 4.0]}],
          "science": {"targets_xy": goals.tolist()}, "map": {"prior_mean": 3.0}}
    env = scout_rover_v0.parallel_env(overrides=ov, field_generator=UniformField(3.0))
    obs, _ = env.reset(seed=0)
    model = env.core.rover_models[0]
    rover = make(goals, model.nominal_speed_mps,
                 max_step_m=model.nominal_speed_mps * env.core.cfg.limits.dt_s)
    infos = {}
    for _ in range(200):
        if not env.agents:
            break
        obs, _, _, _, infos = env.step({"rover_0": rover.act(obs["rover_0"],
                                                             env.estimated_maps("rover_0"))})
        rover.notify_goal_reached(infos["rover_0"]["goals_reached"])
    assert infos["rover_0"]["goals_reached"] == 2 and not infos["rover_0"]["stuck"]


def test_random_agent_is_seeded_and_inside_the_action_box():
    a, b, c = RandomAgent(seed=1), RandomAgent(seed=1), RandomAgent(seed=2)
    acts = np.array([a.act(None, None) for _ in range(200)])
    np.testing.assert_array_equal(acts, [b.act(None, None) for _ in range(200)])
    assert not np.allclose(acts, [c.act(None, None) for _ in range(200)])
    assert acts.shape == (200, 2) and np.abs(acts).max() <= 1.0
    a.reset()
    np.testing.assert_array_equal(a.act(None, None), acts[0])


# ---------------------------------------------------------------- no agent sees the truth
class Recorder:
    """Wraps an agent and keeps everything it is handed."""

    def __init__(self, agent) -> None:
        self.agent = agent
        self.seen: list[tuple] = []

    def act(self, obs, maps):
        self.seen.append((obs, maps))
        return self.agent.act(obs, maps)

    def __getattr__(self, name):
        return getattr(self.agent, name)


def _leaves(obj):
    """Every object reachable from what an agent was handed (dataclass fields, containers)."""
    yield obj
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        for f in dataclasses.fields(obj):
            yield from _leaves(getattr(obj, f.name))
    elif isinstance(obj, (list, tuple)):
        for x in obj:
            yield from _leaves(x)
    elif isinstance(obj, dict):
        for x in obj.values():
            yield from _leaves(x)


def test_no_agent_is_handed_the_true_field():
    ov = {"scenario": {"name": "ames_lhs1"},
          "scouts": [{"gait": "trot_walk"}, {"gait": "trot_walk"}],
          "rovers": [{"type": "wheeled"}, {"type": "rhex"}, {"type": "wheeled"},
                     {"type": "rhex", "payload_kg": 40.0}]}
    env = scout_rover_v0.parallel_env(overrides=ov, max_cycles=120)
    obs, _ = env.reset(seed=2)
    core = env.core
    truth = core.episode.field
    region = inset_region(truth.extent)
    v = [m.nominal_speed_mps for m in core.rover_models]
    goals = [r.goals_xy for r in core.episode.rovers]
    agents = {
        "scout_0": Recorder(BoustrophedonScout(region, 1.0, max_step_m=0.2)),
        "scout_1": Recorder(RandomAgent(seed=0)),
        "rover_0": Recorder(potential_field_rover(goals[0], v[0], replan_every=30)),
        "rover_1": Recorder(naive_rover(goals[1], v[1], replan_every=30)),
        "rover_2": Recorder(grid_rover(goals[2], v[2], replan_every=30)),
        "rover_3": Recorder(RandomAgent(seed=1)),
    }
    while env.agents:
        acts = {a: agents[a].act(obs[a], env.estimated_maps(a)) for a in env.agents}
        obs, _, _, _, infos = env.step(acts)
        for a in env.agents:
            if a.startswith("rover") and hasattr(agents[a].agent, "notify_goal_reached"):
                agents[a].notify_goal_reached(infos[a]["goals_reached"])
    assert all(len(r.seen) > 10 for r in agents.values())

    true_arrays = [a for a in (truth.alpha_ncm3, truth.crust_strength_ncm2,
                               truth.crust_thickness_cm, truth.elevation_m) if a is not None]
    true_values = truth.alpha_ncm3.ravel()
    true_on_grid = truth.alpha_at(core.episode.grid.xy).reshape(core.episode.grid.shape)
    n_arrays = 0
    for name, rec in agents.items():
        for obs_a, maps in rec.seen:
            assert isinstance(obs_a, np.ndarray) and isinstance(maps, EstimatedMaps)
            for leaf in _leaves((obs_a, maps)):
                assert leaf is not truth and not isinstance(leaf, RegolithField), name
                assert leaf is None or isinstance(leaf, (np.ndarray, int, tuple, EstimatedMaps))
                if not isinstance(leaf, np.ndarray):
                    continue
                n_arrays += 1
                for t in true_arrays:
                    assert leaf is not t and not np.shares_memory(leaf, t), name
                    assert leaf.shape != t.shape or not np.allclose(leaf, t), name
                if leaf.dtype.kind == "f":
                    # No handed value is a value of the true field (to the bit) ...
                    assert not np.isin(leaf, true_values).any(), name
                    # ... nor the truth sampled at the map cells.
                    assert leaf.shape != true_on_grid.shape or not np.allclose(
                        leaf, true_on_grid, rtol=1e-3), name
    assert n_arrays > 1000


FORBIDDEN = ("lsrc_env.terrain", "lsrc_env.sensing", "lsrc_env.env.core")


def test_agents_source_does_not_import_the_truth():
    """Statically: no module of the baselines (lsrc_env/baselines/, re-exported by agents/)
    imports the terrain (the true field), the sensing simulator or the env core, nor reaches
    into an env's ``core``/``field``."""
    files = sorted(AGENTS_DIR.glob("*.py")) + sorted(BASELINES_DIR.glob("*.py"))
    assert len(files) >= 10
    for path in files:
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            else:
                names = []
            for n in names:
                assert not n.startswith(FORBIDDEN), f"{path.name} imports {n}"
            if isinstance(node, ast.Attribute):
                assert node.attr not in ("core", "field", "alpha_ncm3"), (
                    f"{path.name}:{node.lineno} reads .{node.attr}")


def test_importing_the_agents_does_not_load_the_truth_modules():
    code = ("import sys, agents, agents.base, agents.boustrophedon, agents.planned_rover, "
            "agents.random_agent, lsrc_env.agents; "
            "print(sorted(m for m in sys.modules if m.startswith("
            f"{FORBIDDEN!r})))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=AGENTS_DIR.parent)
    assert out.stdout.strip() == "[]"


def test_position_decoding_matches_the_env():
    env = scout_rover_v0.parallel_env(overrides={"scenario": {"name": "ames_chrono"}})
    obs, _ = env.reset(seed=0)
    from agents.base import position_from_obs

    for a in env.agents:
        pos = position_from_obs(obs[a], env.estimated_maps(a))
        ep = env.core.episode
        true_pos = (ep.scouts[0] if a == "scout_0" else ep.rovers[0]).pos_m
        assert math.dist(pos, true_pos) < 1e-5


@pytest.mark.parametrize("planner", ["naive", "potential_field"])
def test_a_planned_rover_starting_on_soft_ground_is_immobilised(planner):
    """A plan starts at rest; the follower must still ask for the speed the plan wants next,
    so a rover held at slip 1 by the TRUE ground is declared immobilised (it once sat there
    at 20 % command until the time limit)."""
    from helpers import UniformField

    from agents import PlannedRover
    from lsrc_env.robots import get_rover

    crit = get_rover("wheeled", 60.0).critical_alpha_ncm3
    ov = {"scouts": [], "rovers": [{"type": "wheeled", "payload_kg": 60.0,
                                    "start_xy": [2.0, 5.0]}],
          "science": {"targets_xy": [[15.0, 5.0]]}, "map": {"prior_mean": 5.0}}
    env = scout_rover_v0.parallel_env(overrides=ov, field_generator=UniformField(0.5 * crit))
    obs, _ = env.reset(seed=0)
    model = env.core.rover_models[0]
    rover = PlannedRover(planner, [[15.0, 5.0]], model.nominal_speed_mps,
                         max_step_m=model.nominal_speed_mps * env.core.cfg.limits.dt_s)
    window = int(env.core.cfg.limits.stuck_window_s / env.core.cfg.limits.dt_s)
    for _ in range(window + 5):
        if "rover_0" not in env.agents:
            break
        obs, _, terms, _, infos = env.step(
            {"rover_0": rover.act(obs["rover_0"], env.estimated_maps("rover_0"))})
    assert terms["rover_0"] and infos["rover_0"]["stuck"]


def _spur_path():
    """Out along y = 1 to goal 0 at (3, 1) at the end of a spur, back 5 cm further north to
    (2, 1.05), up to goal 1 at (2, 3): 0.35 m/s, 0.01 s samples, a 1 s wait at each goal."""
    from lsrc_env.planning.base import Path

    def leg(a, b):
        n = int(round(math.dist(a, b) / 0.0035))
        return np.linspace(a, b, n + 1)[1:]

    pts, goal_idx = [np.array([[1.0, 1.0]])], []
    for a, b, goal in (((1, 1), (3, 1), True), ((3, 1), (2, 1.05), False),
                       ((2, 1.05), (2, 3), True)):
        pts.append(leg(np.array(a, float), np.array(b, float)))
        if goal:
            goal_idx.append(sum(len(p) for p in pts) - 1)
            pts.append(np.repeat(pts[-1][-1:], 100, axis=0))  # waits 1 s
    xy = np.vstack(pts)
    t = np.arange(len(xy)) * 0.01
    return Path(t_s=t, xy=xy, goals_reached=2, goals_total=2, goal_times_s=t[goal_idx])


def test_a_planned_rover_reaches_a_goal_at_the_end_of_a_spur(monkeypatch):
    """A path to a goal at the end of a dead end, then back beside the way in: a rover that
    slips sideways must still get within the goal tolerance (0.2 m) before it turns (the
    closest-point progress search jumped onto the way back 0.45 m short of the goal, and
    the rover reached neither goal; on a pockets field it turned 0.86 m short)."""
    from lsrc_env.agents import planned_rover as pr
    from lsrc_env.planning.base import PlanningMaps

    path = _spur_path()

    class Fixed:
        name = "fixed"

        def plan(self, start, goals, maps):
            return path

    goals = np.array([[3.0, 1.0], [2.0, 3.0]])
    x = np.arange(0.125, 5.0, 0.25)
    maps = PlanningMaps(x, x, np.zeros((len(x), len(x)), dtype=bool))
    pos = np.array([1.0, 1.0])
    monkeypatch.setattr(pr, "position_from_obs", lambda obs, maps: pos.copy())
    rover = pr.PlannedRover(Fixed(), goals, 0.35, max_step_m=0.175, goal_tolerance_m=0.2)
    reached, closest = 0, math.inf
    for _ in range(200):
        # The ground pushes the rover 3 cm north a step (slip): it tracks beside the path.
        pos = pos + rover.act(None, maps) * 0.175 + [0.0, 0.03]
        closest = min(closest, math.dist(pos, goals[0]))
        while reached < 2 and math.dist(pos, goals[reached]) <= 0.2:  # the env's count
            reached += 1
        rover.notify_goal_reached(reached)
    assert closest <= 0.2 and reached == 2
    # Without the env's tolerance the follower keeps tracking to the path's end as before.
    assert pr.PlannedRover(Fixed(), goals, 0.35).goal_tolerance_m == 0
