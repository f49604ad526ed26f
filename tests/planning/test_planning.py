"""Planning: paper parameters, obstacle geometry against shapely, avoidance, traps, limits."""

import dataclasses
import math
import pickle

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from lsrc_env.planning import (
    GridPlanner,
    NaivePlanner,
    ObstacleSet,
    Path,
    Planner,
    PlanningMaps,
    PotentialFieldPlanner,
    available_planners,
    get_planner,
    grid_polygons,
    register_planner,
    time_parametrise,
)

RES_M = 0.05
X_M = np.arange(0.0, 10.0, RES_M) + RES_M / 2  # the paper's 10 m x 15 m White Sands transect
Y_M = np.arange(0.0, 15.0, RES_M) + RES_M / 2
GX, GY = np.meshgrid(X_M, Y_M)


def make_maps(obstacle, **layers):
    return PlanningMaps(X_M, Y_M, obstacle, **layers)


def disc(cx=5.0, cy=7.5, r=1.0):
    return (GX - cx) ** 2 + (GY - cy) ** 2 <= r**2


def u_trap():
    """A U open toward -x (the start side): bottom wall at x = 6, arms at y = 6 and 9."""
    bottom = (np.abs(GX - 6.0) <= 0.15) & (np.abs(GY - 7.5) <= 1.65)
    arms = ((np.abs(GY - 9.0) <= 0.15) | (np.abs(GY - 6.0) <= 0.15)) & (GX >= 4.0) & (GX <= 6.15)
    return bottom | arms


def blobs(seed, n=8):
    rng = np.random.default_rng(seed)
    centres = rng.uniform([2.0, 3.0], [8.0, 12.0], size=(n, 2))
    radii = rng.uniform(0.4, 0.8, n)
    occupied = np.zeros(GX.shape, dtype=bool)
    for (cx, cy), r in zip(centres, radii, strict=True):
        occupied |= disc(cx, cy, r)
    return occupied


def entered(maps, path):
    return bool(maps.sample(maps.obstacle, path.xy).any())


def speeds_and_accels(path):
    """Finite-difference speed (T-1,) and acceleration (T-1,) norms, starting at rest."""
    dt = np.diff(path.t_s)[:, None]
    v = np.vstack([[0.0, 0.0], np.diff(path.xy, axis=0) / dt])
    a = np.diff(v, axis=0) / dt
    return np.linalg.norm(v[1:], axis=1), np.linalg.norm(a, axis=1)


# --- the paper's parameters -------------------------------------------------------------


def test_potential_field_defaults_are_the_papers():
    pf = PotentialFieldPlanner()
    assert (pf.k_rep, pf.k_att, pf.max_speed_mps, pf.max_accel_mps2, pf.dt_s) == (
        0.1, 1.0, 1.0, 1.0, 0.01)
    # The default margin is the stopping distance from full speed at full braking.
    assert pf.effective_margin_m == pytest.approx(0.5)
    for planner in (NaivePlanner(), GridPlanner()):
        assert (planner.max_speed_mps, planner.max_accel_mps2, planner.dt_s) == (1.0, 1.0, 0.01)


def test_registry_holds_the_three_planners():
    assert {"potential_field", "naive", "grid"} <= set(available_planners())
    assert isinstance(get_planner("potential_field"), PotentialFieldPlanner)
    assert get_planner("grid", w_risk=3.0).w_risk == 3.0
    with pytest.raises(ValueError, match="unknown planner 'astar'.*naive"):
        get_planner("astar")


# --- obstacle geometry ------------------------------------------------------------------


def test_grid_polygons_are_the_exact_union_of_occupied_cells():
    occupied = blobs(seed=1) | u_trap()
    polygons = grid_polygons(occupied, X_M, Y_M)
    _, n_components = ndimage.label(occupied, structure=np.ones((3, 3)))
    assert len(polygons) == n_components
    assert sum(p.area for p in polygons) == pytest.approx(occupied.sum() * RES_M**2)
    # Every occupied cell centre lies inside, every free one outside.
    inside = shapely.contains_xy(shapely.union_all(polygons), GX, GY)
    assert np.array_equal(inside, occupied)


def test_cells_touching_at_a_corner_are_one_obstacle():
    occupied = np.zeros(GX.shape, dtype=bool)
    occupied[10, 10] = occupied[11, 11] = True
    occupied[50:52, 50:52] = True
    assert len(grid_polygons(occupied, X_M, Y_M)) == 2


SHAPES = [shapely.Point(3.0, 4.0).buffer(1.2),
          shapely.Polygon([(5, 5), (9, 5), (5, 6.5)]),  # acute corners
          shapely.box(1, 9, 4, 13).difference(shapely.box(2, 10, 3, 12))]  # with a hole
OBSTACLES = ObstacleSet(SHAPES + grid_polygons(blobs(seed=2), X_M, Y_M))


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(-1, 11), st.floats(-1, 16)), min_size=1, max_size=50))
def test_closest_boundary_matches_shapely(points):
    xy = np.array(points)
    distance, normal, inside = OBSTACLES.closest_boundary(xy)
    for i, poly in enumerate(OBSTACLES.polygons):
        ref_inside = shapely.contains_xy(poly, xy[:, 0], xy[:, 1])
        ref_dist = shapely.distance(shapely.points(xy), poly.boundary)
        clear = ref_dist > 1e-6  # on the boundary itself, inside/outside is a convention
        assert np.array_equal(inside[clear, i], ref_inside[clear])
        out = ~ref_inside & clear
        assert np.allclose(distance[out, i], np.maximum(ref_dist[out], 1e-3))
        assert np.allclose(distance[ref_inside & clear, i], OBSTACLES.min_distance_m)
        assert np.allclose(np.linalg.norm(normal[:, i], axis=1), 1.0)
        # Stepping the true distance along -n (outside) or +n (inside) lands on the boundary.
        sign = np.where(ref_inside, 1.0, -1.0)[:, None]
        foot = xy + sign * ref_dist[:, None] * normal[:, i]
        assert np.allclose(shapely.distance(shapely.points(foot), poly.boundary), 0.0,
                           atol=1e-9)


def test_inside_point_is_pushed_toward_the_nearest_boundary():
    square = ObstacleSet([shapely.box(0, 0, 2, 2)])
    distance, normal, inside = square.closest_boundary(np.array([1.8, 1.0]))
    assert inside[0] and distance[0] == square.min_distance_m > 0
    assert np.allclose(normal[0], [1.0, 0.0])
    # The margin shortens D but the direction stays that from the true boundary.
    d_margin, n_margin, _ = square.closest_boundary(np.array([2.6, 1.0]), margin_m=0.5)
    assert d_margin[0] == pytest.approx(0.1) and np.allclose(n_margin[0], [1.0, 0.0])


# --- potential field --------------------------------------------------------------------


def test_potential_field_avoids_a_disc_between_start_and_goal():
    maps = make_maps(disc())
    start, goal = np.array([1.0, 8.0]), np.array([[9.0, 7.5]])
    path = PotentialFieldPlanner().plan(start, goal, maps)
    assert path.success and path.info["reason"] == "complete"
    assert np.linalg.norm(path.xy[-1] - goal[0]) <= 0.25
    assert not entered(maps, path)
    # The straight line does cross the disc: the detour is the planner's doing.
    assert entered(maps, NaivePlanner().plan(start, goal, maps))


def test_the_papers_unbounded_law_overshoots_into_the_disc():
    """Why the defaults add a saturated attraction and a stopping-distance margin."""
    paper = PotentialFieldPlanner(saturate_attraction=False, margin_m=0.0)
    assert entered(make_maps(disc()), paper.plan([1.0, 8.0], [[9.0, 7.5]], make_maps(disc())))


def test_potential_field_reports_a_stall_in_a_u_trap():
    maps = make_maps(u_trap())
    path = PotentialFieldPlanner().plan([1.0, 7.6], [[9.0, 7.5]], maps)
    assert path.stalled and path.goals_reached == 0 and path.info["reason"] == "stall"
    assert path.duration_s < 60.0  # caught by the stall detector, not the time limit
    # It is stuck inside the U's mouth, in front of the bottom wall.
    assert 4.0 < path.stall_xy[0] < 6.0 and 6.0 < path.stall_xy[1] < 9.0
    assert not entered(maps, path)


def test_potential_field_orbiting_is_a_stall_not_a_time_limit():
    """Undamped, the point mass can circle a goal it approaches sideways at speed (in free
    space: the map edges do not repel here)."""
    pf = PotentialFieldPlanner(goal_tolerance_m=0.01, saturate_attraction=False,
                               keep_in_map=False)
    path = pf.plan([1.0, 2.0], [[5.0, 2.0], [5.0, 2.6]], make_maps(np.zeros(GX.shape, bool)))
    assert path.goals_reached == 1 and path.stalled and path.info["reason"] == "stall"


def test_potential_field_keeps_the_path_inside_the_map():
    """An obstacle just inside the edge deflects the paper's law off the map; with the map
    edges repelling (the default) the rover goes round on the map side and still arrives."""
    maps = make_maps(disc(5.0, 1.3, 0.6))
    start, goal = [1.0, 0.7], [[9.0, 0.7]]
    loose = PotentialFieldPlanner(keep_in_map=False).plan(start, goal, maps)
    assert loose.xy[:, 1].min() < 0.0  # leaves the map (y < 0)
    kept = PotentialFieldPlanner().plan(start, goal, maps)
    xmin, xmax, ymin, ymax = maps.extent
    assert kept.success and not entered(maps, kept)
    assert np.all((kept.xy[:, 0] >= xmin) & (kept.xy[:, 0] <= xmax))
    assert np.all((kept.xy[:, 1] >= ymin) & (kept.xy[:, 1] <= ymax))


def test_potential_field_pushes_out_a_rover_starting_inside_an_obstacle():
    maps = make_maps(disc())
    path = PotentialFieldPlanner().plan([5.0, 6.65], [[5.0, 3.0]], maps)
    inside = maps.sample(maps.obstacle, path.xy)
    assert inside[0] and not inside[-1] and path.success
    left = int(np.argmin(inside))
    assert np.all(inside[:left]) and not np.any(inside[left:])  # out once, never back


# --- naive ------------------------------------------------------------------------------


def test_naive_goes_straight_through_and_is_time_optimal():
    maps = make_maps(disc())
    start, goals = np.array([1.0, 7.5]), np.array([[9.0, 7.5], [9.0, 12.5]])
    path = NaivePlanner().plan(start, goals, maps)
    assert path.success and entered(maps, path)
    # On the segments, and exactly at each goal when it says so.
    on_first = np.abs(path.xy[:, 1] - 7.5) < 1e-9
    on_second = np.abs(path.xy[:, 0] - 9.0) < 1e-9
    assert np.all(on_first | on_second)
    assert np.allclose(path.position_at(path.goal_times_s), goals, atol=1e-9)
    # Bang-bang with a stop at each goal: each leg of L metres takes L/v + v/a at least.
    lower = (8.0 + 1.0) + (5.0 + 1.0)
    assert lower <= path.duration_s <= 1.03 * lower
    assert path.length_m() == pytest.approx(13.0, abs=1e-6)


# --- grid -------------------------------------------------------------------------------


def test_grid_finds_the_shortest_way_around_a_square():
    square = (np.abs(GX - 5.0) < 1.0) & (np.abs(GY - 7.5) < 1.0)  # cells of x, y in 4..6, 6.5..8.5
    maps = make_maps(square)
    start, goal = np.array([1.0, 7.7]), np.array([9.0, 7.3])
    path = GridPlanner().plan(start, goal[None], maps)
    # Taut string over the two near corners of the square, analytically.
    below = (math.dist(start, (4, 6.5)) + 2.0 + math.dist((6, 6.5), goal))
    above = (math.dist(start, (4, 8.5)) + 2.0 + math.dist((6, 8.5), goal))
    assert path.success and not entered(maps, path)
    assert path.length_m() == pytest.approx(min(below, above), rel=0.01)


def test_grid_detours_around_risk_only_when_weighted():
    risky = np.where((np.abs(GX - 5.0) < 0.5) & (GY < 8.0), 0.8, 0.0)  # a risky band, gap above
    maps = make_maps(np.zeros(GX.shape, dtype=bool), p_stuck=risky)
    start, goal = [1.0, 5.0], [[9.0, 5.0]]
    cautious = GridPlanner(w_risk=10.0).plan(start, goal, maps)
    bold = GridPlanner(w_risk=0.0).plan(start, goal, maps)

    def risk(path):
        return float(maps.sample(risky, path.resample(0.05).xy).sum())

    assert risk(cautious) == 0.0 < risk(bold)
    assert bold.length_m() == pytest.approx(8.0, rel=1e-3)
    assert cautious.length_m() > 8.0


def test_grid_returns_the_partial_path_when_a_goal_is_walled_off():
    ring = disc(7.0, 10.0, 1.5) & ~disc(7.0, 10.0, 1.0)
    maps = make_maps(ring)
    goals = np.array([[3.0, 3.0], [7.0, 10.0], [2.0, 12.0]])
    path = GridPlanner().plan([1.0, 1.0], goals, maps)
    assert path.goals_reached == 1 and path.goals_total == 3 and not path.success
    assert path.info["reason"] == "goal 1 unreachable"
    assert np.allclose(path.xy[-1], goals[0])
    # With obstacles merely expensive, it goes in.
    assert GridPlanner(obstacle_cost_per_m=100.0).plan([1.0, 1.0], goals, maps).success


def test_grid_leaves_a_start_cell_marked_as_obstacle():
    maps = make_maps(disc())
    path = GridPlanner().plan([5.0, 6.6], [[5.0, 3.0]], maps)
    inside = maps.sample(maps.obstacle, path.xy)
    left = int(np.argmin(inside))
    assert path.success and inside[0] and np.all(inside[:left]) and not np.any(inside[left:])
    # The way out is the shortest: straight down through the 0.1 m to the disc's edge.
    assert np.linalg.norm(path.xy[left] - path.xy[0]) < 0.15


def test_grid_respects_the_speed_map():
    speed = np.full(GX.shape, 0.3)
    maps = make_maps(np.zeros(GX.shape, dtype=bool), speed_mps=speed)
    path = GridPlanner(use_speed_map=True).plan([1.0, 1.0], [[8.0, 12.0]], maps)
    v, _ = speeds_and_accels(path)
    assert v.max() <= 0.3 + 1e-9
    assert path.duration_s >= path.length_m() / 0.3
    with pytest.raises(ValueError, match="speed_mps"):
        GridPlanner(use_speed_map=True).plan([1.0, 1.0], [[8.0, 12.0]],
                                             make_maps(np.zeros(GX.shape, dtype=bool)))


# --- every planner ----------------------------------------------------------------------

PLANNERS = [NaivePlanner(), PotentialFieldPlanner(), GridPlanner()]


@pytest.mark.parametrize("planner", PLANNERS, ids=lambda p: p.name)
@pytest.mark.parametrize("seed", [0, 1])
def test_speed_and_acceleration_limits_hold(planner, seed):
    maps = make_maps(blobs(seed))
    path = planner.plan([0.5, 0.5], [[9.5, 5.0], [1.0, 10.0], [9.0, 14.5]], maps)
    assert np.allclose(np.diff(path.t_s), 0.01)
    v, a = speeds_and_accels(path)
    assert v.max() <= 1.0 + 1e-9 and a.max() <= 1.0 + 1e-9
    assert path.length_m() > 1.0  # a stalled potential-field path counts too


@pytest.mark.parametrize("planner", PLANNERS, ids=lambda p: p.name)
def test_goals_are_visited_in_the_given_order(planner):
    maps = make_maps(np.zeros(GX.shape, dtype=bool))
    goals = np.array([[8.0, 2.0], [2.0, 6.0], [8.0, 10.0], [2.0, 13.0]])
    path = planner.plan([1.0, 1.0], goals, maps)
    assert path.success and path.goals_reached == 4
    assert np.all(np.diff(path.goal_times_s) > 0)
    at_goal = path.position_at(path.goal_times_s)
    assert np.all(np.linalg.norm(at_goal - goals, axis=1) <= 0.25 + 1e-9)
    # Reversing the order visits the same places in the opposite order.
    back = planner.plan([1.0, 1.0], goals[::-1], maps)
    assert np.all(np.linalg.norm(back.position_at(back.goal_times_s) - goals[::-1],
                                 axis=1) <= 0.25 + 1e-9)


@pytest.mark.parametrize("planner", PLANNERS, ids=lambda p: p.name)
def test_planners_pickle_and_report_planning_time(planner):
    assert pickle.loads(pickle.dumps(planner)) == planner
    path = planner.plan([1.0, 1.0], [[3.0, 3.0]], make_maps(np.zeros(GX.shape, dtype=bool)))
    assert path.planning_time_s > 0


def test_a_custom_planner_plugs_in_through_the_registry():
    @register_planner("test_straight_slow")
    @dataclasses.dataclass(frozen=True)
    class StraightSlow(Planner):
        speed_mps: float = 0.5

        def _plan(self, start_xy, goals_xy, maps):
            vertices = np.vstack([start_xy, goals_xy])
            return time_parametrise(vertices, np.zeros(len(vertices)), self.speed_mps, 1.0,
                                    0.01, goals_total=len(goals_xy))

    assert "test_straight_slow" in available_planners()
    planner = get_planner("test_straight_slow", speed_mps=0.25)
    assert planner.name == "test_straight_slow"
    path = planner.plan([1.0, 1.0], [[4.0, 5.0]], make_maps(np.zeros(GX.shape, dtype=bool)))
    assert path.success and path.planning_time_s > 0
    assert speeds_and_accels(path)[0].max() <= 0.25 + 1e-9
    with pytest.raises(ValueError, match="start_xy must be finite"):
        planner.plan([np.nan, 1.0], [[4.0, 5.0]], make_maps(np.zeros(GX.shape, dtype=bool)))

    class Other(Planner):
        def _plan(self, start_xy, goals_xy, maps):
            raise NotImplementedError

    with pytest.raises(ValueError, match="already registered"):
        register_planner("test_straight_slow")(Other)
    with pytest.raises(TypeError, match="Planner subclasses"):
        register_planner("not_a_planner")(dict)


# --- clear errors -----------------------------------------------------------------------


@pytest.mark.parametrize(("start", "goals", "match"), [
    ([1.0, 1.0], [2.0, 2.0], r"goals_xy must have shape \(k, 2\); wrap"),
    ([1.0, 1.0], [[2.0, 2.0, 0.0]], r"goals_xy must have shape \(k, 2\)"),
    ([1.0, 1.0], np.zeros((0, 2)), r"k >= 1"),
    ([np.nan, 1.0], [[2.0, 2.0]], "start_xy must be finite"),
    ([1.0, 1.0, 1.0], [[2.0, 2.0]], r"start_xy must have shape \(2,\)"),
    ([1.0, 1.0], [[2.0, np.inf]], "goals_xy must be finite"),
    ([-3.0, 1.0], [[2.0, 2.0]], "start_xy .* outside the map extent"),
    ([1.0, 1.0], [[2.0, 2.0], [20.0, 2.0]], r"goals_xy rows \[1\] lie outside"),
])
def test_bad_plan_inputs_are_named(start, goals, match):
    maps = make_maps(np.zeros(GX.shape, dtype=bool))
    for planner in PLANNERS:
        with pytest.raises(ValueError, match=match):
            planner.plan(start, goals, maps)


def test_bad_maps_are_named():
    free = np.zeros(GX.shape, dtype=bool)
    with pytest.raises(ValueError, match=r"obstacle must have shape \(len\(y_m\), len\(x_m\)\)"):
        PlanningMaps(X_M, Y_M, free.T)
    with pytest.raises(TypeError, match="obstacle must be a bool array"):
        PlanningMaps(X_M, Y_M, free.astype(float))
    with pytest.raises(ValueError, match="p_stuck must have the obstacle map's shape"):
        PlanningMaps(X_M, Y_M, free, p_stuck=np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"p_stuck must be finite and within \[0.0, 1.0\]"):
        PlanningMaps(X_M, Y_M, free, p_stuck=np.full(GX.shape, 1.5))
    with pytest.raises(ValueError, match="x_m must be uniformly spaced"):
        PlanningMaps(np.r_[X_M[:-1], X_M[-1] + 1.0], Y_M, free)
    with pytest.raises(TypeError, match="maps must be a PlanningMaps"):
        NaivePlanner().plan([1.0, 1.0], [[2.0, 2.0]], {"obstacle": free})


@pytest.mark.parametrize(("cls", "kwargs", "match"), [
    (PotentialFieldPlanner, {"k_rep": -0.1}, "k_rep must be a positive"),
    (PotentialFieldPlanner, {"dt_s": 0.0}, "dt_s must be a positive"),
    (PotentialFieldPlanner, {"margin_m": -1.0}, "margin_m must be None or"),
    (GridPlanner, {"w_risk": math.nan}, "w_risk must be a finite number >= 0"),
    (GridPlanner, {"obstacle_cost_per_m": 0.0}, "obstacle_cost_per_m must be a positive"),
    (NaivePlanner, {"max_speed_mps": math.inf}, "max_speed_mps must be a positive"),
])
def test_bad_planner_parameters_are_named(cls, kwargs, match):
    with pytest.raises(ValueError, match=match):
        cls(**kwargs)
    with pytest.raises(TypeError):
        cls(no_such_option=1)


# --- Path helpers -----------------------------------------------------------------------


def test_path_length_and_resample():
    t = np.array([0.0, 1.0, 3.0])
    path = Path(t_s=t, xy=np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 0.0]]), goals_reached=1,
                goals_total=1, goal_times_s=np.array([3.0]))
    assert path.length_m() == pytest.approx(9.0)
    fine = path.resample(0.5)
    assert fine.t_s[0] == 0.0 and fine.t_s[-1] == 3.0 and np.allclose(np.diff(fine.t_s), 0.5)
    assert fine.length_m() == pytest.approx(9.0)
    assert np.allclose(fine.position_at(2.0), [3.0, 2.0])
    with pytest.raises(ValueError, match="t_s must be strictly increasing"):
        Path(t_s=t[::-1], xy=path.xy, goals_reached=0, goals_total=1)
    with pytest.raises(ValueError, match="goals_reached must be in"):
        Path(t_s=t, xy=path.xy, goals_reached=2, goals_total=1)
    with pytest.raises(ValueError, match="dt_s must be a positive"):
        path.resample(0.0)


@pytest.mark.parametrize("seed", range(4))
def test_compiled_segment_costs_are_the_sampled_points_to_the_bit(seed):
    from lsrc_env.planning import grid as gp

    rng = np.random.default_rng(seed)
    x_m = np.arange(37) * 0.25 + 0.125
    y_m = np.arange(23) * 0.25 - 1.0
    maps = PlanningMaps(x_m, y_m, np.zeros((23, 37), bool))
    cost = rng.uniform(1.0, 50.0, (23, 37))
    # Segments inside, across and beyond the grid (clipped to the edge cells as sample does).
    # Short batches (fewer than 8 samples a segment), and long ones (over 128 and 1,024
    # samples: numpy's pairwise sums split them).
    for spread, count in ((0.05, 3), (3.0, 40), (12.0, 17), (80.0, 5)):
        a = rng.uniform(-2.0, 11.0, (count, 2))
        b = a + rng.normal(0.0, spread, (count, 2))
        ref = np.linalg.norm(b - a, axis=1) * maps.sample(
            cost, gp._points_on(a, b, maps)).mean(axis=1)
        np.testing.assert_array_equal(gp._segment_costs(a, b, maps, cost), ref)
    for n in (1, 7, 8, 9, 127, 128, 129, 300, 1031, 4099):
        v = rng.uniform(0.0, 100.0, n)
        assert gp._pairwise_sum(v) == v.sum()
