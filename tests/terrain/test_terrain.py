"""Tests of lsrc_env.terrain: the field contract, the paper's scenarios, procedural fields."""

import csv
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage

from lsrc_env.robots import get_rover, make_vehicle
from lsrc_env.scenarios import SCENARIOS, make_scenario
from lsrc_env.scenarios.ames_lhs1 import AMES_LHS1_TABLE_NCM3
from lsrc_env.scenarios.white_sands import (
    WHITE_SANDS_START_PAD_M,
    WHITE_SANDS_START_XY,
    white_sands_layout,
)
from lsrc_env.terrain import (
    CellPatchwork,
    Crusts,
    Elevation,
    GaussianRandomField,
    GridSpec,
    Layered,
    RegolithField,
    SoftPockets,
    gaussian_random_field,
)
from lsrc_env.terrain.procedural import (
    AMES_PREPARATIONS,
    LOOSE_SAND_ALPHA_NCM3,
    WHITE_SANDS_ALPHA_NCM3,
    WHITE_SANDS_CRUST_STRENGTH_NCM2,
    WHITE_SANDS_CRUST_THICKNESS_CM,
    WHITE_SANDS_NUGGET_SIGMA_LOG,
    WHITE_SANDS_SPATIAL_SIGMA_LOG,
    preparation_of,
)

TRAVELER_TOE_CM2 = 1.266


def plane_field(nx=7, ny=5, step=0.5, x0=1.0, y0=-2.0, **kwargs):
    """α = 3 + 0.4 x + 0.7 y on a small grid (positive over it)."""
    x = x0 + step * np.arange(nx)
    y = y0 + step * np.arange(ny)
    alpha = 3.0 + 0.4 * x[None, :] + 0.7 * y[:, None]
    return RegolithField(name="plane", x_m=x, y_m=y, alpha_ncm3=alpha, **kwargs)


def cell_means(field, cell_m):
    ny, nx = (round(n * field.resolution_m / cell_m) for n in field.shape)
    return np.array([[field.cell_mean(ix * cell_m, (ix + 1) * cell_m, iy * cell_m,
                                      (iy + 1) * cell_m) for ix in range(nx)]
                     for iy in range(ny)])


def segment(a, b, n=2001):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a + (b - a) * np.linspace(0.0, 1.0, n)[:, None]


def grid_index(field, xy):
    return (int(round((xy[1] - field.y_m[0]) / field.resolution_m)),
            int(round((xy[0] - field.x_m[0]) / field.resolution_m)))


# ---------------------------------------------------------------------------------------------
# RegolithField
# ---------------------------------------------------------------------------------------------


def test_alpha_at_is_exact_at_cell_centres_and_bilinear_between():
    field = make_scenario("ames_lhs1", rng=3)
    iy, ix = np.meshgrid(np.arange(field.shape[0]), np.arange(field.shape[1]), indexing="ij")
    centres = np.stack([field.x_m[ix], field.y_m[iy]], axis=-1)
    np.testing.assert_allclose(field.alpha_at(centres), field.alpha_ncm3, rtol=1e-12)
    # Midway between four centres the bilinear value is their mean; a quarter of the way
    # along one edge it is the 3:1 blend of the two ends.
    a = field.alpha_ncm3
    mid = np.array([field.x_m[10] + 0.5 * field.resolution_m,
                    field.y_m[20] + 0.5 * field.resolution_m])
    assert field.alpha_at(mid) == pytest.approx(a[20:22, 10:12].mean(), rel=1e-12)
    quarter = np.array([field.x_m[10] + 0.25 * field.resolution_m, field.y_m[20]])
    assert field.alpha_at(quarter) == pytest.approx(0.75 * a[20, 10] + 0.25 * a[20, 11],
                                                    rel=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(1.0, 4.0), st.floats(-2.0, 0.0)), min_size=1, max_size=20))
def test_bilinear_reproduces_a_plane_inside_the_grid(points):
    field = plane_field()
    xy = np.array(points)
    np.testing.assert_allclose(field.alpha_at(xy), 3.0 + 0.4 * xy[:, 0] + 0.7 * xy[:, 1],
                               rtol=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.floats(-50.0, 50.0), st.floats(-50.0, 50.0))
def test_points_outside_clamp_to_the_nearest_edge(x, y):
    field = plane_field()
    clamped = np.clip([x, y], [field.x_m[0], field.y_m[0]], [field.x_m[-1], field.y_m[-1]])
    assert field.alpha_at(np.array([x, y])) == pytest.approx(field.alpha_at(clamped), rel=1e-12)
    assert field.alpha_ncm3.min() <= field.alpha_at(np.array([x, y])) <= field.alpha_ncm3.max()


def test_lookups_keep_the_leading_shape():
    field = make_scenario("white_sands")
    xy = np.random.default_rng(0).uniform(0.0, 10.0, (3, 4, 2))
    assert field.alpha_at(xy).shape == (3, 4)
    assert field.slope_at(xy).shape == (3, 4)
    strength, thickness = field.crust_at(xy)
    assert strength.shape == thickness.shape == (3, 4)
    assert np.ndim(field.alpha_at(np.array([1.0, 2.0]))) == 0


def test_geometry_properties():
    field = plane_field()
    assert field.shape == (5, 7)
    assert field.resolution_m == pytest.approx(0.5)
    np.testing.assert_allclose(field.extent, (0.75, 4.25, -2.25, 0.25))
    # The default prior is the field-wide mean.
    assert field.prior_mean_ncm3 == pytest.approx(field.alpha_ncm3.mean())


def test_slope_of_a_plane_and_of_a_flat_field():
    x = 0.1 * np.arange(30)
    y = 0.1 * np.arange(20)
    grade = (0.2, -0.15)
    elevation = 100.0 + grade[0] * x[None, :] + grade[1] * y[:, None]
    field = RegolithField(name="ramp", x_m=x, y_m=y, alpha_ncm3=np.ones((20, 30)),
                          elevation_m=elevation)
    expected = np.degrees(np.arctan(np.hypot(*grade)))
    np.testing.assert_allclose(field.slope_deg(), expected, rtol=1e-9)
    assert field.slope_at(np.array([1.0, 1.0])) == pytest.approx(expected, rel=1e-9)
    assert np.all(plane_field().slope_deg() == 0.0)


def test_crust_at_without_crusts_is_zero_and_with_crusts_interpolates():
    field = plane_field()
    strength, thickness = field.crust_at(np.array([[2.0, -1.0]]))
    assert np.all(strength == 0) and np.all(thickness == 0)
    crust = np.zeros(field.shape)
    crust[2, 3] = 8.0
    field = plane_field(crust_strength_ncm2=crust, crust_thickness_cm=crust / 8.0)
    point = np.array([field.x_m[3] + 0.25, field.y_m[2]])
    strength, thickness = field.crust_at(point)
    assert strength == pytest.approx(4.0) and thickness == pytest.approx(0.5)


def test_cell_mean_partitions_the_cells():
    field = make_scenario("white_sands", rng=1)
    halves = [field.cell_mean(0, 5, 0, 15), field.cell_mean(5, 10, 0, 15)]
    assert np.mean(halves) == pytest.approx(field.alpha_ncm3.mean(), rel=1e-12)
    with pytest.raises(ValueError, match="no cell centre"):
        field.cell_mean(20, 21, 0, 1)


def test_arrays_are_read_only_copies():
    alpha = np.full((3, 4), 2.0)
    field = RegolithField(name="f", x_m=np.arange(4.0), y_m=np.arange(3.0), alpha_ncm3=alpha)
    alpha[0, 0] = 99.0
    assert field.alpha_ncm3[0, 0] == 2.0
    with pytest.raises(ValueError):
        field.alpha_ncm3[0, 0] = 1.0
    # replace() re-validates.
    with pytest.raises(ValueError, match="alpha_ncm3"):
        replace(field, alpha_ncm3=np.zeros((3, 4)))


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"x_m": np.array([0.0, 1.0, 3.0, 4.0])}, "x_m must be uniformly spaced"),
    ({"x_m": np.array([3.0, 2.0, 1.0, 0.0])}, "x_m must be strictly increasing"),
    ({"x_m": np.array([0.0, 0.5, 1.0, 1.5])}, "same spacing"),
    ({"y_m": np.array([[0.0, 1.0, 2.0]])}, "y_m must be a 1-D array"),
    ({"alpha_ncm3": np.full((3, 5), 1.0)}, r"alpha_ncm3 must have shape \(ny, nx\) = \(3, 4\)"),
    ({"alpha_ncm3": np.full((3, 4), -1.0)}, "alpha_ncm3 must be > 0"),
    ({"alpha_ncm3": np.full((3, 4), np.nan)}, "alpha_ncm3 must be finite"),
    ({"crust_strength_ncm2": np.zeros((3, 4))}, "given together"),
    ({"elevation_m": np.full((3, 4), np.inf)}, "elevation_m must be finite"),
    ({"prior_mean_ncm3": 0.0}, "prior_mean_ncm3 must be finite and > 0"),
])
def test_invalid_fields_are_rejected_naming_the_argument(kwargs, message):
    args = {"name": "f", "x_m": np.arange(4.0), "y_m": np.arange(3.0),
            "alpha_ncm3": np.ones((3, 4))} | kwargs
    with pytest.raises(ValueError, match=message):
        RegolithField(**args)


def test_invalid_types_and_points_are_rejected():
    with pytest.raises(TypeError, match="name"):
        RegolithField(name=3, x_m=np.arange(4.0), y_m=np.arange(3.0), alpha_ncm3=np.ones((3, 4)))
    with pytest.raises(TypeError, match="prior_mean_ncm3"):
        plane_field(prior_mean_ncm3="high")
    field = plane_field()
    with pytest.raises(ValueError, match=r"xy must have shape \(\.\.\., 2\)"):
        field.alpha_at(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="xy must be finite"):
        field.alpha_at(np.array([np.nan, 0.0]))


# ---------------------------------------------------------------------------------------------
# NASA Ames LHS-1 and its Chrono twin
# ---------------------------------------------------------------------------------------------


def test_ames_table_is_the_papers():
    assert AMES_LHS1_TABLE_NCM3.shape == (6, 4)
    # Paper: "penetration resistance per unit area ranging from 0.28 to 8.38 N/cm³".
    assert AMES_LHS1_TABLE_NCM3.min() == 0.28 and AMES_LHS1_TABLE_NCM3.max() == 8.38
    assert AMES_LHS1_TABLE_NCM3[0, 0] == 4.17 and AMES_LHS1_TABLE_NCM3[5, 2] == 8.38
    names = [[preparation_of(v).name for v in row] for row in AMES_LHS1_TABLE_NCM3]
    assert sum(row.count("tamped") for row in names) == 9
    assert sum(row.count("sifted") for row in names) == 7


@pytest.mark.parametrize(("seed", "resolution_m"), [(0, None), (5, 0.1), (9, 0.125)])
def test_ames_cell_means_equal_the_table(seed, resolution_m):
    field = make_scenario("ames_lhs1", rng=seed, resolution_m=resolution_m)
    assert field.extent == pytest.approx((0.0, 4.0, 0.0, 6.0))
    np.testing.assert_allclose(cell_means(field, 1.0), AMES_LHS1_TABLE_NCM3, rtol=1e-10)
    assert field.prior_mean_ncm3 == pytest.approx(AMES_LHS1_TABLE_NCM3.mean())


def test_ames_cells_vary_with_the_traveler_cv_of_their_preparation():
    field = make_scenario("ames_lhs1", rng=2)
    expected = {"tamped": 1.79 / 5.07, "raked": 0.35 / 1.34, "sifted": 0.47 / 0.51}
    px = round(1.0 / field.resolution_m)
    for iy, ix in np.ndindex(AMES_LHS1_TABLE_NCM3.shape):
        cell = field.alpha_ncm3[iy * px:(iy + 1) * px, ix * px:(ix + 1) * px]
        prep = field.meta["preparation"][iy, ix]
        assert cell.std() / cell.mean() == pytest.approx(expected[prep], rel=1e-6)
    # The sifted cells have the heaviest tail: soft spots well below their cell mean.
    sifted = field.meta["preparation"] == "sifted"
    assert np.all(AMES_LHS1_TABLE_NCM3[sifted] < 1.0)


def test_ames_texture_is_spatially_correlated_at_the_short_length_scale():
    field = make_scenario("ames_lhs1", rng=4)
    log_alpha = np.log(field.alpha_ncm3)
    px = round(1.0 / field.resolution_m)
    lags = {}
    for lag in (1, 3, 10):  # 5 cm, 15 cm (the texture length scale), 50 cm
        corr = []
        for iy, ix in np.ndindex(AMES_LHS1_TABLE_NCM3.shape):
            cell = log_alpha[iy * px:(iy + 1) * px, ix * px:(ix + 1) * px]
            a, b = cell[:, :-lag].ravel(), cell[:, lag:].ravel()
            corr.append(np.corrcoef(a, b)[0, 1])
        lags[lag] = np.mean(corr)
    assert lags[1] > 0.8
    assert 0.35 < lags[3] < 0.75
    assert abs(lags[10]) < 0.2


def test_ames_surface_is_flat_with_the_lidar_height_std():
    field = make_scenario("ames_lhs1", rng=1)
    assert field.elevation_m.std() == pytest.approx(0.0166, rel=1e-9)
    assert field.slope_deg().max() < 15.0


def test_chrono_is_the_3x_scaled_twin():
    chrono = make_scenario("ames_chrono")
    lhs1 = make_scenario("ames_lhs1")
    assert chrono.extent == pytest.approx((0.0, 12.0, 0.0, 18.0))
    np.testing.assert_allclose(cell_means(chrono, 3.0), cell_means(lhs1, 1.0), rtol=1e-10)
    # Each 3 m cell is uniform (the SCM terrain is parameterised by the cell averages).
    centres = np.stack(np.meshgrid(3.0 * np.arange(4) + 1.5, 3.0 * np.arange(6) + 1.5), -1)
    np.testing.assert_allclose(chrono.alpha_at(centres), AMES_LHS1_TABLE_NCM3, rtol=1e-12)
    inner = chrono.alpha_at(centres + np.array([1.2, -1.2]))
    np.testing.assert_allclose(inner, AMES_LHS1_TABLE_NCM3, rtol=1e-12)
    assert np.array_equal(chrono.meta["preparation"], lhs1.meta["preparation"])
    assert chrono.prior_mean_ncm3 == lhs1.prior_mean_ncm3


# ---------------------------------------------------------------------------------------------
# White Sands: calibration from the real trials
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def white_sands_trials(data_dir):
    with open(data_dir / "white_sands" / "penetration_aggregate.csv", newline="") as handle:
        rows = [row for row in csv.DictReader(handle) if row["avgStiffness"]]
    return {key: np.array([float(row[key]) for row in rows])
            for key in ("avgStiffness", "avgYield", "avgStickSlip")}


def test_white_sands_trials_are_the_documented_ones(white_sands_trials):
    alpha = white_sands_trials["avgStiffness"] / 100.0 / TRAVELER_TOE_CM2
    assert alpha.size == 95
    assert np.median(alpha) == pytest.approx(17.5, abs=0.1)
    assert np.percentile(alpha, 5) == pytest.approx(3.5, abs=0.05)
    assert alpha.min() == pytest.approx(0.86, abs=0.01)


def test_white_sands_strength_calibration_recomputes_from_the_csv(white_sands_trials):
    log_alpha = np.log(white_sands_trials["avgStiffness"] / 100.0 / TRAVELER_TOE_CM2)
    assert WHITE_SANDS_ALPHA_NCM3.median == pytest.approx(np.exp(log_alpha.mean()), rel=2e-3)
    assert WHITE_SANDS_ALPHA_NCM3.sigma_log == pytest.approx(log_alpha.std(ddof=1), rel=2e-3)


def test_white_sands_crust_calibration_recomputes_from_the_csv(white_sands_trials):
    stress = white_sands_trials["avgYield"] / TRAVELER_TOE_CM2
    q25, q50, q75 = np.percentile(stress, [25, 50, 75])
    assert WHITE_SANDS_CRUST_STRENGTH_NCM2.median == pytest.approx(q50, rel=2e-3)
    # Quartiles of a normal score: ±0.6745.
    assert WHITE_SANDS_CRUST_STRENGTH_NCM2.sigma_log == pytest.approx(
        np.log(q75 / q25) / (2 * 0.6744897501960817), rel=2e-3)
    tear_cm = 100.0 * np.median(white_sands_trials["avgStickSlip"])
    assert WHITE_SANDS_CRUST_THICKNESS_CM == pytest.approx(tear_cm, rel=5e-3)


def test_loose_sand_class_lies_in_the_lab_loose_range():
    # Paper: fluidised bed 0.039-0.204 N/cm³; Traveler loose glass beads 39-41 N/m -> 0.31.
    low, high = (LOOSE_SAND_ALPHA_NCM3.from_scores(z) for z in (-1.645, 1.645))
    assert 0.039 < low < high < 0.204
    assert high < 40.0 / 100.0 / TRAVELER_TOE_CM2


# ---------------------------------------------------------------------------------------------
# White Sands: layout (the mission must reproduce the paper's naive-vs-safe result)
# ---------------------------------------------------------------------------------------------


# "Firm" for the layout tests: ground the White Sands mission's rover (wheeled, 60 kg) can
# drive on in the terramechanics truth and in its planners' model alike: above both critical
# strengths, or under a crust, which carries a wheel (≈ 2 N/cm² of ground pressure against
# ≈ 19 N/cm² of breaking stress).
FIRM_NCM3 = max(make_vehicle("wheeled", 60.0).critical_alpha_ncm3(),
                get_rover("wheeled", 60.0).critical_alpha_ncm3)


def _passable(field, xy):
    """Whether the wheeled rover can drive at points (..., 2) of a field (truth, above)."""
    strength, _ = field.crust_at(xy)
    return (field.alpha_at(xy) >= FIRM_NCM3) | (strength > 0)


@pytest.fixture(scope="module")
def white_sands():
    return make_scenario("white_sands", rng=0)


def test_white_sands_extent_elevation_and_metadata(white_sands):
    assert white_sands.extent == pytest.approx((0.0, 10.0, 0.0, 15.0))
    assert white_sands.elevation_m.min() == pytest.approx(1184.0, abs=0.1)
    assert white_sands.elevation_m.max() == pytest.approx(1189.0, abs=0.15)
    start = np.array(WHITE_SANDS_START_XY)
    assert start.shape == (2,) and 1.0 < start[0] < 3.0 and 0.5 < start[1] < 1.5
    assert white_sands.meta["crust_centres_xy"].shape == (2, 2)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_loose_tongue_blocks_the_straight_segment_between_targets(seed):
    field = make_scenario("white_sands", rng=seed)
    t1, t2 = field.meta["crust_centres_xy"]
    along = field.alpha_at(segment(t1, t2))
    length_m = np.linalg.norm(t2 - t1)
    assert np.mean(along < 0.2) * length_m >= 2.0
    # ... while the first leg, start -> target 1, is firm all the way.
    assert _passable(field, segment(np.array(WHITE_SANDS_START_XY), t1)).all()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_firm_detour_connects_start_and_both_targets(seed):
    field = make_scenario("white_sands", rng=seed)
    labels, _ = ndimage.label((field.alpha_ncm3 >= FIRM_NCM3) | (field.crust_strength_ncm2 > 0))
    points = [np.array(WHITE_SANDS_START_XY), *field.meta["crust_centres_xy"]]
    components = {labels[grid_index(field, p)] for p in points}
    assert len(components) == 1 and 0 not in components


def test_the_detour_corridor_is_at_least_2_m_wide_and_below_15_degrees(white_sands):
    x, y = np.meshgrid(white_sands.x_m, white_sands.y_m)
    layout = white_sands_layout(x, y)
    firm = layout.median_alpha_ncm3 >= FIRM_NCM3
    # Clearance to loose ground or the transect's edge; >= 1 m on both sides = 2 m wide.
    clearance_m = ndimage.distance_transform_edt(np.pad(firm, 1))[1:-1, 1:-1]
    clearance_m *= white_sands.resolution_m
    corridor = clearance_m >= 1.0
    labels, _ = ndimage.label(corridor)
    points = [np.array(WHITE_SANDS_START_XY), *white_sands.meta["crust_centres_xy"]]
    components = {labels[grid_index(white_sands, p)] for p in points}
    assert len(components) == 1 and 0 not in components
    component = labels == components.pop()
    assert white_sands.slope_deg()[component].max() < 15.0
    # The straight segment between the targets leaves the corridor.
    t1, t2 = white_sands.meta["crust_centres_xy"]
    cells = np.array([grid_index(white_sands, p) for p in segment(t1, t2, 200)])
    assert not component[cells[:, 0], cells[:, 1]].all()


def test_slip_face_is_steep_and_loose(white_sands):
    x, y = np.meshgrid(white_sands.x_m, white_sands.y_m)
    layout = white_sands_layout(x, y)
    slope = white_sands.slope_deg()
    assert 30.0 < slope.max() < 36.0  # gypsum sand's angle of repose
    # Ground steeper than the rover limit is slip face: past its toe's grading zone it is
    # fully loose, and all firm interdune stays below 15°.
    assert np.all(layout.looseness[slope > 15.0] > 0.0)
    assert np.all(layout.looseness[slope > 20.0] > 0.9)
    assert slope[layout.looseness == 0.0].max() < 15.0
    assert np.median(white_sands.alpha_ncm3[slope > 15.0]) < 0.2


def test_crust_patches_sit_at_the_targets_on_firm_interdune(white_sands):
    strength, thickness = white_sands.crust_at(white_sands.meta["crust_centres_xy"])
    assert np.all(strength > 0)
    np.testing.assert_allclose(thickness, WHITE_SANDS_CRUST_THICKNESS_CM)
    assert white_sands.crust_at(np.array(WHITE_SANDS_START_XY))[0] == 0.0
    x, y = np.meshgrid(white_sands.x_m, white_sands.y_m)
    crusted = white_sands.crust_thickness_cm > 0
    assert np.all(white_sands_layout(x, y).looseness[crusted] == 0.0)
    assert 2.0 < crusted.sum() * white_sands.resolution_m**2 < 6.0  # two ~0.8 m-radius discs


def test_white_sands_firm_ground_follows_the_calibrated_log_normal(white_sands):
    x, y = np.meshgrid(white_sands.x_m, white_sands.y_m)
    # The plain interdune: not loose, no crust, off the start pad.
    start = np.array(WHITE_SANDS_START_XY)
    firm = ((white_sands_layout(x, y).looseness == 0.0) & (white_sands.crust_thickness_cm == 0)
            & (np.hypot(x - start[0], y - start[1]) > WHITE_SANDS_START_PAD_M))
    log_alpha = np.log(white_sands.alpha_ncm3[firm])
    # One field holds ~30 m² / (2π·0.3²) ≈ 50 correlation areas: loose tolerances. The field
    # carries the spatial part of the trials' spread; the nugget (between repeated presses at
    # one flag) is left to the presses.
    assert np.exp(np.median(log_alpha)) == pytest.approx(WHITE_SANDS_ALPHA_NCM3.median, rel=0.3)
    assert log_alpha.std() == pytest.approx(WHITE_SANDS_SPATIAL_SIGMA_LOG, rel=0.2)
    assert white_sands.meta["nugget_sigma_log"] == WHITE_SANDS_NUGGET_SIGMA_LOG


def test_white_sands_nugget_is_the_real_repeat_scatter(data_dir):
    import collections

    with open(data_dir / "white_sands" / "penetration_aggregate.csv", newline="") as handle:
        rows = [r for r in csv.DictReader(handle) if r.get("avgStiffness")]
    by_flag = collections.defaultdict(list)
    for r in rows:
        by_flag[(r["locations"], r["flagNums"])].append(np.log(float(r["avgStiffness"])))
    repeats = [np.array(v) for v in by_flag.values() if len(v) > 1]
    dof = sum(len(v) - 1 for v in repeats)
    pooled = np.sqrt(sum(((v - v.mean()) ** 2).sum() for v in repeats) / dof)
    assert dof == 11 and WHITE_SANDS_NUGGET_SIGMA_LOG == pytest.approx(pooled, abs=5e-4)
    assert WHITE_SANDS_NUGGET_SIGMA_LOG**2 + WHITE_SANDS_SPATIAL_SIGMA_LOG**2 == pytest.approx(
        WHITE_SANDS_ALPHA_NCM3.sigma_log**2, rel=1e-12)


def test_white_sands_layout_does_not_depend_on_the_seed():
    a, b = make_scenario("white_sands", rng=10), make_scenario("white_sands", rng=11)
    assert np.array_equal(a.elevation_m, b.elevation_m)
    assert np.array_equal(a.crust_thickness_cm, b.crust_thickness_cm)
    assert np.array_equal(a.meta["crust_centres_xy"], b.meta["crust_centres_xy"])
    assert not np.array_equal(a.alpha_ncm3, b.alpha_ncm3)


# ---------------------------------------------------------------------------------------------
# Registry
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_every_scenario_is_deterministic_under_a_seed(name):
    a = make_scenario(name, rng=np.random.default_rng(42))
    b = make_scenario(name, rng=42)
    assert a.name == name
    for attr in ("alpha_ncm3", "crust_strength_ncm2", "crust_thickness_cm", "elevation_m"):
        x, y = getattr(a, attr), getattr(b, attr)
        assert (x is None and y is None) or np.array_equal(x, y)
    assert np.array_equal(make_scenario(name).alpha_ncm3, make_scenario(name, rng=0).alpha_ncm3)


def test_make_scenario_rejects_bad_arguments():
    with pytest.raises(ValueError, match=r"unknown scenario 'mars'.*ames_chrono"):
        make_scenario("mars")
    with pytest.raises(ValueError, match="resolution_m"):
        make_scenario("ames_lhs1", resolution_m=0.03)
    with pytest.raises(ValueError, match="resolution_m"):
        make_scenario("white_sands", resolution_m=-0.1)
    with pytest.raises(TypeError, match="rng"):
        make_scenario("white_sands", rng="seed")


# ---------------------------------------------------------------------------------------------
# Procedural fields
# ---------------------------------------------------------------------------------------------


def test_grf_has_unit_variance_and_the_rbf_correlation():
    resolution_m, length_m, lag = 0.05, 0.4, 8  # the lag is one length scale
    rng = np.random.default_rng(123)
    stats = []
    for _ in range(16):
        g = gaussian_random_field((160, 160), resolution_m, length_m, rng)
        stats.append([g.var(),
                      0.5 * ((g[:, :-lag] * g[:, lag:]).mean() + (g[:-lag] * g[lag:]).mean()),
                      (g[:, :-2 * lag] * g[:, 2 * lag:]).mean()])
    variance, at_l, at_2l = np.mean(stats, axis=0)
    # Standard errors over 16 fields (measured over 200): 0.03, 0.023, 0.021.
    assert variance == pytest.approx(1.0, abs=0.1)
    assert at_l == pytest.approx(np.exp(-0.5), abs=0.08)
    assert at_2l == pytest.approx(np.exp(-2.0), abs=0.08)


def test_grf_is_deterministic_and_validates():
    a = gaussian_random_field((30, 40), 0.1, 0.5, np.random.default_rng(1))
    b = gaussian_random_field((30, 40), 0.1, 0.5, np.random.default_rng(1))
    assert a.shape == (30, 40) and np.array_equal(a, b)
    with pytest.raises(TypeError, match="rng"):
        gaussian_random_field((30, 40), 0.1, 0.5, 1)
    with pytest.raises(ValueError, match="length_scale_m"):
        gaussian_random_field((30, 40), 0.1, 0.0, np.random.default_rng(1))


def test_gaussian_random_field_generator_has_the_set_log_normal():
    gen = GaussianRandomField(GridSpec(20.0, 20.0, 0.1), median_ncm3=2.0, sigma_log=0.5,
                              length_scale_m=0.5)
    field = gen(np.random.default_rng(0))
    log_alpha = np.log(field.alpha_ncm3)
    # 400 m² / (2π·0.25 m²) ≈ 250 correlation areas.
    assert np.exp(log_alpha.mean()) == pytest.approx(2.0, rel=0.1)
    assert log_alpha.std() == pytest.approx(0.5, rel=0.1)
    assert field.prior_mean_ncm3 == pytest.approx(2.0 * np.exp(0.125))


def test_patchwork_cells_follow_their_preparation():
    gen = CellPatchwork(GridSpec(6.0, 4.0, 0.1), cell_size_m=1.0)
    field = gen(np.random.default_rng(3))
    names = field.meta["preparation"]
    assert names.shape == (4, 6) and set(names.ravel()) <= {"tamped", "raked", "sifted"}
    by_name = {p.name: p for p in AMES_PREPARATIONS}
    means = cell_means(field, 1.0)
    for (iy, ix), mean in np.ndenumerate(means):
        prep = by_name[names[iy, ix]]
        assert prep.low_ncm3 <= mean <= prep.high_ncm3
        cell = field.alpha_ncm3[iy * 10:(iy + 1) * 10, ix * 10:(ix + 1) * 10]
        assert cell.std() / cell.mean() == pytest.approx(prep.cv, rel=1e-6)


def test_soft_pockets_and_crusts_land_where_the_metadata_says():
    base = GaussianRandomField(GridSpec(10.0, 10.0, 0.1), median_ncm3=3.0, sigma_log=0.3)
    gen = Layered(base, (SoftPockets(count=4, radius_m=(0.5, 0.8), alpha_ncm3=(0.1, 0.2)),
                         Crusts(count=3)))
    field = gen(np.random.default_rng(5))
    pockets = field.meta["soft_pocket_centres_xy"]
    assert pockets.shape == (4, 2)
    assert np.all(field.alpha_at(pockets) <= 0.2 + 1e-9)
    crusts = field.meta["crust_centres_xy"]
    strength, thickness = field.crust_at(crusts)
    assert crusts.shape == (3, 2) and np.all(strength > 0)
    assert np.all((thickness >= 0.44) & (thickness <= 1.76))
    assert field.crust_thickness_cm.max() <= 1.76


def test_patches_in_their_own_boxes_equal_the_whole_grid_formula():
    """Pockets and crusts are computed in a box of cells each (patch_window); the field equals
    the formula over the whole grid, to the bit, with patches across the field's edges."""
    from lsrc_env.terrain.procedural import crust_patches, patch_window, taper

    base = GaussianRandomField(GridSpec(12.0, 8.0, 0.1), median_ncm3=2.0, sigma_log=0.5)
    plain = base(np.random.default_rng(3))
    pockets = SoftPockets(count=40, radius_m=(0.3, 1.5), alpha_ncm3=(0.1, 0.3), edge_m=0.4)
    field = pockets.apply(plain, np.random.default_rng(4))
    rng = np.random.default_rng(4)  # the layer's draws, in its order
    xmin, xmax, ymin, ymax = plain.extent
    centres = np.column_stack([rng.uniform(xmin, xmax, 40), rng.uniform(ymin, ymax, 40)])
    radii = rng.uniform(0.3, 1.5, 40)
    alphas = np.exp(rng.uniform(*np.log((0.1, 0.3)), 40))
    x, y = np.meshgrid(plain.x_m, plain.y_m)
    log_alpha = np.log(plain.alpha_ncm3)
    for (cx, cy), r, a in zip(centres, radii, alphas):
        w = taper(np.hypot(x - cx, y - cy), r, 0.4)
        log_alpha = (1.0 - w) * log_alpha + w * np.log(a)
    np.testing.assert_array_equal(field.alpha_ncm3, np.exp(log_alpha))
    assert (np.abs(centres - [[0, 0]]).min() < 1.0) and (field.alpha_ncm3 < 0.3 + 1e-9).any()
    # Crusts: the 2-D mesh and the 1-D axes give the same patches, those of the whole grid.
    scores = np.random.default_rng(5).standard_normal(x.shape)
    thick = np.linspace(0.5, 1.5, 40)
    law = Crusts().strength_ncm2
    by_mesh = crust_patches(x, y, centres, radii, thick, law, 0.2, scores)
    by_axes = crust_patches(plain.x_m, plain.y_m, centres, radii, thick, law, 0.2, scores)
    weight, depth = np.zeros_like(x), np.zeros_like(x)
    for (cx, cy), r, d in zip(centres, radii, thick):
        w = taper(np.hypot(x - cx, y - cy), r, 0.2)
        depth, weight = np.maximum(depth, d * w), np.maximum(weight, w)
    for got in (by_mesh, by_axes):
        np.testing.assert_array_equal(got[1], depth)
        np.testing.assert_array_equal(got[0], np.where(weight > 0, law.from_scores(scores), 0))
    # The box holds every cell the disc reaches and is clipped to the grid.
    rows, cols = patch_window(plain.x_m, plain.y_m, 0.05, 7.95, 0.3)
    assert rows.stop == 80 and cols.start == 0 and 0 < cols.stop < 10 and 60 < rows.start


def test_layers_draw_from_their_own_streams():
    base = GaussianRandomField(GridSpec(5.0, 5.0, 0.1))
    plain = Layered(base, ())(np.random.default_rng(9))
    relief = Layered(base, (Elevation(std_m=0.5, length_scale_m=2.0),))(np.random.default_rng(9))
    assert np.array_equal(plain.alpha_ncm3, relief.alpha_ncm3)
    assert plain.elevation_m is None and relief.elevation_m.std() > 0.05
    again = Layered(base, (Elevation(std_m=0.5, length_scale_m=2.0),))(np.random.default_rng(9))
    assert np.array_equal(relief.elevation_m, again.elevation_m)


def test_procedural_scenario_is_a_valid_layered_field():
    field = make_scenario("procedural", rng=7)
    assert field.extent == pytest.approx((0.0, 10.0, 0.0, 10.0))
    assert field.elevation_m is not None and field.crust_strength_ncm2 is not None
    assert "GaussianRandomField" in field.meta["generator"]
    assert "SoftPockets" in field.meta["generator"]


def test_generator_repr_lists_its_parameters():
    text = repr(Layered(GaussianRandomField(length_scale_m=0.7), (SoftPockets(count=2),)))
    assert "length_scale_m=0.7" in text and "count=2" in text and "GridSpec" in text


@pytest.mark.parametrize(("make", "message"), [
    (lambda: GridSpec(10.0, 10.0, 0.3), "resolution_m"),
    (lambda: GridSpec(-1.0, 10.0, 0.1), "width_m"),
    (lambda: CellPatchwork(GridSpec(5.0, 5.0, 0.1), cell_size_m=2.0), "cell_size_m"),
    (lambda: CellPatchwork(weights=(0.5, 0.6, 0.1)), "weights"),
    (lambda: GaussianRandomField(sigma_log=-1.0), "sigma_log"),
    (lambda: SoftPockets(count=-1), "count"),
    (lambda: Crusts(radius_m=(0.8, 0.4)), "radius_m"),
    (lambda: Elevation(length_scale_m=0.0), "length_scale_m"),
])
def test_procedural_parameters_are_validated(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_layered_rejects_non_layers_and_non_generator_rngs():
    with pytest.raises(TypeError, match="layers"):
        Layered(GaussianRandomField(), (Elevation, ))
    with pytest.raises(TypeError, match="rng"):
        GaussianRandomField()(7)
