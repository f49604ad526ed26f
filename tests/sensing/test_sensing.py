"""Sensing: footstep simulator and penetration estimator against the paper and real traces."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lsrc_env.sensing import (
    CALIBRATED_PRESS_STRENGTH_CV,
    GAITS,
    SPIRIT_TOE,
    TRAVELER_PRESS,
    TRAVELER_TOE,
    ForceDepthTrace,
    Gait,
    Toe,
    TraceFormatError,
    apparent_alpha_ncm3,
    estimate_penetration,
    measure_footstep,
    measure_footsteps,
    read_traveler_trace,
    simulate_footstep,
)

# Paper (Results, Ames): Traveler truth per preparation and the scout's Crawl N' Sense readings.
AMES_TRUTH_NCM3 = {"tamped": 5.07, "raked": 1.34, "sifted": 0.51}
AMES_SCOUT_NCM3 = {"tamped": (1.80, 0.24), "raked": (1.21, 0.23), "sifted": (0.60, 0.25)}
# SPEC §8 preparation classes by cell mean [N/cm³].
AMES_CLASSES = {"tamped": (4.0, math.inf), "raked": (1.0, 4.0), "sifted": (0.0, 1.0)}
# The gaits with sensor noise only (no between-press packing factor), for the tests of the
# sensor noise itself: they hold whatever the gaits' default packing factor is.
SENSOR_ONLY = {name: dataclasses.replace(g, press_strength_cv=0.0) for name, g in GAITS.items()}


def _estimate(trace: ForceDepthTrace, toe: Toe = SPIRIT_TOE):
    return estimate_penetration(trace.depth_m, trace.force_n, toe.area_cm2)


def _readings(alpha: float, n: int, seed: int, gait: str | Gait = "crawl_n_sense",
              toe: Toe = SPIRIT_TOE, **crust: float) -> list:
    rng = np.random.default_rng(seed)
    return [_estimate(simulate_footstep(alpha, rng, gait=gait, toe=toe, **crust), toe)
            for _ in range(n)]


def _lab_fit(trace: ForceDepthTrace) -> tuple[float, float]:
    """The lab's analysis: fixed window 2.56 s < t < 9 s, line with intercept."""
    m = (trace.t_s > 2.56) & (trace.t_s < 9.0)
    z, f = trace.depth_m[m], trace.force_n[m]
    coef = np.polyfit(z, f, 1)
    res = f - np.polyval(coef, z)
    return float(coef[0]), float(1.0 - res @ res / np.sum((f - f.mean()) ** 2))


@pytest.fixture(scope="module")
def real(traveler_traces):
    """(packing, file name, trace, our estimate, lab slope, lab R²) for the six traces."""
    rows = []
    for packing, files in traveler_traces.items():
        for path in files:
            trace = read_traveler_trace(path)
            slope, r2 = _lab_fit(trace)
            rows.append((packing, path.name, trace, _estimate(trace, TRAVELER_TOE), slope, r2))
    assert {r[0] for r in rows} == {"loose", "dense"} and len(rows) == 6
    return rows


# --------------------------------------------------------------------------- real traces
def test_reader_signs_and_units(real):
    for _, name, trace, *_ in real:
        assert 6000 < trace.t_s.size < 7500, name
        assert np.all(np.diff(trace.t_s) > 0), name
        # The stroke lifts ~2.8 cm, then goes ~9-10 cm below the start (positive downward).
        assert -0.035 < trace.depth_m.min() < -0.02, name
        assert 0.085 < trace.depth_m.max() < 0.105, name
        # Force pushes the toe up while it is deep.
        deep = trace.depth_m > 0.8 * trace.depth_m.max()
        assert np.median(trace.force_n[deep]) > 2.0, name


def test_lab_analysis_replicated(real):
    """Our replication of the lab's fixed-window fit gives the README's numbers."""
    for packing, name, _, _, slope, r2 in real:
        lo, hi, r2_lo, r2_hi = (38.5, 41.5, 0.63, 0.75) if packing == "loose" else (
            139.0, 160.0, 0.84, 0.91)
        assert lo < slope < hi, name
        assert r2_lo < r2 < r2_hi, name


def test_real_traces_separate_loose_from_dense(real):
    loose = [e.alpha_ncm3 for p, _, _, e, *_ in real if p == "loose"]
    dense = [e.alpha_ncm3 for p, _, _, e, *_ in real if p == "dense"]
    assert min(dense) > 2.5 * max(loose)
    # α = k / A with Traveler's 1.266 cm² toe.
    for _, _, _, est, *_ in real:
        assert est.alpha_ncm3 == pytest.approx(est.k_n_per_m / 100.0 / 1.266)


def test_real_trace_slopes_near_the_lab(real):
    for packing in ("loose", "dense"):
        ours = [e.k_n_per_m for p, _, _, e, *_ in real if p == packing]
        lab = [s for p, *_, s, _ in real if p == packing]
        assert np.median(ours) == pytest.approx(np.median(lab), rel=0.10)
        for k, k_lab in zip(ours, lab):
            assert k == pytest.approx(k_lab, rel=0.20)


def test_real_trace_fit_quality_vs_lab_window(real):
    """Dense: at least the lab's R² on every file. Loose traces are noise-limited (±2 N on a
    5 N rise); the lab's free intercept absorbs the motor-start transient, so there we only
    ask to stay within 0.07."""
    for packing, name, _, est, _, r2_lab in real:
        if packing == "dense":
            assert est.r2 >= r2_lab, name
        else:
            assert est.r2 >= r2_lab - 0.07, name


def test_real_trace_window_is_the_loading_phase(real):
    for _, name, trace, est, *_ in real:
        z = trace.depth_m
        i_deep = int(np.argmax(z))
        retract = i_deep + int(np.argmax(z[i_deep:] < z.max() - 0.001))
        assert est.i_start < est.i_end < retract, name
        # Starts after the hold at the top of the stroke, inside the descent.
        top = z[:i_deep]
        assert est.i_start > np.flatnonzero(top == top.min())[-1], name
        assert z[est.i_start - 1] <= est.depth0_m <= z[est.i_start], name
        # Ends near the bottom: the plateau above 0.95 F_max is short.
        assert z[est.i_end] > 0.9 * z.max(), name


# --------------------------------------------------------------------------- reader errors
HEADER = ("time,toeforce_x,toeforce_y,toeforce_x_loadcell,toeforce_yloadcell,toe_position_x,"
          "toe_position_y,toe_velocity_x,toe_velocity_y,position,position1,torque,torque1,"
          "theta command,length command,state flag,current")


def _row(t: float) -> str:
    return ",".join([f"{t}", "0.1", "-2.0"] + ["0.0"] * 3 + ["-0.17"] + ["0.0"] * 10)


@pytest.mark.parametrize("bad, problem", [
    (_row(0.02).replace("-2.0", "oops"), "toeforce_y is not a number"),
    (_row(0.02) + ",1.0", "expected 17 fields, got 18"),
    (_row(0.02).replace("-0.17", "nan"), "non-finite"),
])
def test_malformed_trace_names_file_and_line(tmp_path, bad, problem):
    path = tmp_path / "trace.csv"
    lines = ["scenario,down_length_slider", "leg,4.0", HEADER, _row(0.0), _row(0.01), bad,
             _row(0.03)]
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(TraceFormatError) as err:
        read_traveler_trace(path)
    assert str(path) in str(err.value) and "line 6" in str(err.value)
    assert problem in str(err.value)
    assert err.value.line == 6


def test_trace_without_needed_column_is_rejected(tmp_path):
    path = tmp_path / "trace.csv"
    path.write_text("a\nb\n" + HEADER.replace("toe_position_y", "toe_pos_y") + "\n"
                    + _row(0.0) + "\n")
    with pytest.raises(TraceFormatError, match=r"line 3: column header lacks toe_position_y"):
        read_traveler_trace(path)


# --------------------------------------------------------------------------- estimator
def _hinge_trace(k_n_per_m: float, contact_m: float, offset_m: float, n: int) -> tuple:
    """Noise-free press: approach, f = k·(z − contact) after contact, hold, retract."""
    press = np.linspace(-0.01, 0.04, n)
    z = np.concatenate((press, np.full(20, 0.04), np.linspace(0.04, 0.035, 10)))
    f = k_n_per_m * np.clip(np.minimum(z, 0.04) - contact_m, 0.0, None)
    f[-10:] *= np.linspace(1.0, 0.0, 10)
    return z + offset_m, f


@settings(max_examples=60, deadline=None)
@given(k=st.floats(50.0, 20000.0), contact=st.floats(-0.004, 0.006),
       offset=st.floats(-0.05, 0.05), n=st.integers(60, 600))
def test_estimator_recovers_hinge_exactly(k, contact, offset, n):
    z, f = _hinge_trace(k, contact, offset, n)
    est = estimate_penetration(z, f, 2.0)
    assert est.k_n_per_m == pytest.approx(k, rel=1e-6)
    assert est.alpha_ncm3 == pytest.approx(k / 100.0 / 2.0, rel=1e-6)
    assert est.depth0_m == pytest.approx(contact + offset, abs=1e-7)
    assert est.r2 == pytest.approx(1.0, abs=1e-9)


@settings(max_examples=30, deadline=None)
@given(offset=st.floats(-0.03, 0.03), alpha=st.floats(0.1, 10.0))
def test_ground_plane_offset_does_not_change_the_estimate(offset, alpha):
    trace = simulate_footstep(alpha, None)
    a = _estimate(trace)
    b = estimate_penetration(trace.depth_m + offset, trace.force_n, SPIRIT_TOE.area_cm2)
    assert b.alpha_ncm3 == pytest.approx(a.alpha_ncm3, rel=1e-6)
    assert b.r2 == pytest.approx(a.r2, abs=1e-6)


def test_absolute_onset_threshold_of_the_firmware():
    trace = simulate_footstep(1.0, np.random.default_rng(0))
    est = estimate_penetration(trace.depth_m, trace.force_n, 8.6, onset_force_n=12.0)
    assert est.alpha_ncm3 == pytest.approx(_estimate(trace).alpha_ncm3, rel=0.05)


@pytest.mark.parametrize("depth, force, match", [
    (np.linspace(0, 0.04, 5), np.linspace(0, 10, 5), "at least 8 samples"),
    (np.linspace(0, 0.04, 50), np.linspace(0, 10, 49), "same length"),
    (np.r_[np.linspace(0, 0.04, 49), np.nan], np.linspace(0, 10, 50), "depth_m must be finite"),
    (np.linspace(0, 0.04, 50), np.r_[np.linspace(0, 10, 49), np.inf], "force_n must be finite"),
    (np.linspace(0.04, 0, 50), np.linspace(0, 10, 50), "pass depth, not height"),
    (np.r_[np.linspace(0, 0.03, 25), np.linspace(0.015, 0.04, 25)], np.linspace(0, 10, 50),
     "not monotone"),
    (np.linspace(0, 0.04, 50), -np.linspace(0, 10, 50), "never rises above zero"),
    (np.linspace(0, 0.04, 50), np.full(50, 10.0), "above the end-of-loading threshold"),
    (np.linspace(0, 0.04, 50), np.r_[np.zeros(3), np.full(47, 10.0)],
     "loading phase has only 4 samples, need >= 8"),
    (np.ones((2, 50)), np.ones((2, 50)), "depth_m must be 1-D"),
])
def test_estimator_rejects_bad_traces(depth, force, match):
    with pytest.raises(ValueError, match=match):
        estimate_penetration(depth, force, 1.266)


def test_estimator_reads_strided_arrays_as_their_copies():
    """Views with strides (a column of a table, every other sample) fit like contiguous
    copies of the same samples."""
    trace = simulate_footstep(1.34, np.random.default_rng(8), gait="trot_walk")
    table = np.stack([trace.depth_m, trace.force_n], axis=1)  # columns are strided views
    assert estimate_penetration(table[:, 0], table[:, 1], 8.6) == _estimate(trace)
    z, f = trace.depth_m[::2], trace.force_n[::2]
    assert estimate_penetration(z, f, 8.6) == estimate_penetration(z.copy(), f.copy(), 8.6)


@pytest.mark.parametrize("kwargs, exc, match", [
    (dict(toe_area_cm2=0.0), ValueError, "toe_area_cm2"),
    (dict(toe_area_cm2="8.6"), TypeError, "toe_area_cm2"),
    (dict(end_fraction=1.5), ValueError, "end_fraction"),
    (dict(onset_fraction=0.99), ValueError, "onset_fraction"),
    (dict(onset_force_n=-1.0), ValueError, "onset_force_n"),
    (dict(min_points=2), ValueError, "min_points"),
])
def test_estimator_rejects_bad_arguments(kwargs, exc, match):
    z, f = _hinge_trace(500.0, 0.0, 0.0, 100)
    args = {"toe_area_cm2": 1.266} | kwargs
    with pytest.raises(exc, match=match):
        estimate_penetration(z, f, **args)


# --------------------------------------------------------------------------- simulator
@pytest.mark.parametrize("alpha", [0.3, 1.34, 5.07])
def test_rigid_toe_recovers_alpha_within_the_noise(alpha):
    """Unbiased on a rigid toe, with the scatter white force noise gives a slope fitted
    together with its onset (a line with two parameters), σ_k = σ_F / √Σ(u − ū)²."""
    gait = GAITS["crawl_n_sense"]
    values = np.array([e.alpha_ncm3 for e in _readings(alpha, 150, seed=1, toe=TRAVELER_TOE,
                                                       gait=SENSOR_ONLY["crawl_n_sense"])])
    clean = simulate_footstep(alpha, None, toe=TRAVELER_TOE)
    fit = _estimate(clean, TRAVELER_TOE)
    u = clean.depth_m[fit.i_start : fit.i_end + 1] - fit.depth0_m
    sigma = gait.force_noise_n / math.sqrt(np.sum((u - u.mean()) ** 2)) / 100.0 / 1.266
    assert fit.alpha_ncm3 == pytest.approx(alpha, rel=1e-6)
    assert abs(values.mean() - alpha) < 3 * values.std() / math.sqrt(values.size) + 0.03 * alpha
    assert 0.5 * sigma < values.std() < 2.5 * sigma


@pytest.mark.parametrize("prep", ["tamped", "raked", "sifted"])
def test_ames_scout_bias_reproduced(prep):
    """Crawl N' Sense on the Traveler truth reads what the scout read at Ames."""
    values = [e.alpha_ncm3 for e in _readings(AMES_TRUTH_NCM3[prep], 200, seed=2)]
    mean, spread = AMES_SCOUT_NCM3[prep]
    assert abs(np.mean(values) - mean) <= spread


def test_ames_cells_read_as_the_scout_did():
    """Averaged over the Ames cells of each class (SPEC §8 table) the readings agree too."""
    from lsrc_env.scenarios.ames_lhs1 import AMES_LHS1_TABLE_NCM3

    cells = AMES_LHS1_TABLE_NCM3.ravel()
    for prep, (lo, hi) in AMES_CLASSES.items():
        truth = cells[(cells >= lo) & (cells < hi)]
        mean, spread = AMES_SCOUT_NCM3[prep]
        assert abs(apparent_alpha_ncm3(truth).mean() - mean) <= spread, prep


def test_linear_toe_spring_cannot_explain_the_ames_bias():
    """Why the toe buckles: the series spring that explains tamped reads raked too soft."""
    linear = Toe("linear", 8.6, stiffness_n_per_cm=24.0)
    tamped, raked = apparent_alpha_ncm3([AMES_TRUTH_NCM3["tamped"], AMES_TRUTH_NCM3["raked"]],
                                        toe=linear)
    assert abs(tamped - AMES_SCOUT_NCM3["tamped"][0]) <= AMES_SCOUT_NCM3["tamped"][1]
    assert raked < AMES_SCOUT_NCM3["raked"][0] - AMES_SCOUT_NCM3["raked"][1]
    # It is the series law 1/α̂ = 1/α + A/k_t.
    assert raked == pytest.approx(1.0 / (1.0 / 1.34 + 8.6 / 24.0), rel=0.02)


def test_soft_ground_is_measured_well():
    alpha = np.linspace(0.05, 0.8, 16)
    np.testing.assert_allclose(apparent_alpha_ncm3(alpha), alpha, rtol=0.03)


@pytest.mark.parametrize("gait", sorted(GAITS))
def test_apparent_strength_is_monotone_on_a_dense_grid(gait):
    alpha = np.geomspace(0.02, 200.0, 400)
    app = apparent_alpha_ncm3(alpha, gait=gait)
    assert np.all(np.diff(app) >= 0)
    assert np.all(app <= alpha * (1 + 1e-6))  # compliance only ever softens the reading


@settings(max_examples=80, deadline=None)
@given(a=st.floats(0.01, 300.0), factor=st.floats(1.0, 50.0),
       gait=st.sampled_from(sorted(GAITS)))
def test_stiffer_ground_never_reads_softer(a, factor, gait):
    low, high = apparent_alpha_ncm3(np.array([a, a * factor]), gait=gait)
    assert high >= low * (1.0 - 1e-12)  # up to floating-point round-off


def test_trace_depth_includes_the_toe_deformation():
    alpha = 5.07
    trace = simulate_footstep(alpha, None)
    depth_cm = 100.0 * trace.depth_m
    loading = (depth_cm > 0) & (np.arange(depth_cm.size) <= int(np.argmax(depth_cm)))
    soil_cm = trace.force_n[loading] / (alpha * SPIRIT_TOE.area_cm2)
    np.testing.assert_allclose(depth_cm[loading] - soil_cm,
                               SPIRIT_TOE.deformation_cm(trace.force_n[loading]), atol=2e-3)
    assert depth_cm.max() == pytest.approx(100.0 * GAITS["crawl_n_sense"].max_depth_m)
    # The toe is stiff before it buckles and soft after.
    d = SPIRIT_TOE.deformation_cm(np.array([10.0, 20.0, 40.0, 50.0]))
    assert (d[1] - d[0]) * 5 < d[3] - d[2]


def test_press_stops_at_the_force_limit():
    gait = GAITS["crawl_n_sense"]
    trace = simulate_footstep(50.0, None, toe=TRAVELER_TOE)
    assert trace.force_n.max() == pytest.approx(gait.max_force_n)
    assert trace.depth_m.max() < gait.max_depth_m


def test_trot_walk_is_faster_and_noisier():
    crawl, trot = GAITS["crawl_n_sense"], GAITS["trot_walk"]
    assert trot.speed_mps > 4 * crawl.speed_mps
    for alpha in (0.3, 1.34):
        c = _readings(alpha, 120, seed=3, gait=SENSOR_ONLY["crawl_n_sense"])
        t = _readings(alpha, 120, seed=3, gait=SENSOR_ONLY["trot_walk"])
        err_c = np.abs([e.alpha_ncm3 - apparent_alpha_ncm3(alpha) for e in c])
        err_t = np.abs([e.alpha_ncm3 - apparent_alpha_ncm3(alpha, gait="trot_walk") for e in t])
        assert np.mean(err_t) > 2 * np.mean(err_c)
        assert np.mean([e.n_points for e in t]) < 0.5 * np.mean([e.n_points for e in c])
        assert np.mean([e.r2 for e in t]) < np.mean([e.r2 for e in c])


def test_ames_zig_zag_gives_more_than_200_steps():
    # 4 lanes along the 6 m side, 1 m apart, plus 3 m of turns (SPEC §8: > 200 steps).
    assert 200 < 27.0 / GAITS["crawl_n_sense"].step_length_m < 300


@pytest.mark.parametrize("alpha", [0.1, 0.3, 1.0])
def test_breaking_crust_lowers_r2(alpha):
    crust = {"crust_strength_ncm2": 8.0, "crust_thickness_cm": 0.5}
    plain = np.mean([e.r2 for e in _readings(alpha, 40, seed=4)])
    crusted = np.mean([e.r2 for e in _readings(alpha, 40, seed=4, **crust)])
    assert crusted < plain - 0.25
    # The noise-free trace has the brittle signature: a peak, then a drop, then the soil.
    f = simulate_footstep(alpha, None, **crust).force_n
    i_peak = int(np.argmax(f[: int(np.argmax(f > 0)) + 60]))
    assert f[i_peak + 1 : i_peak + 20].min() < 0.6 * f[i_peak]


def test_unbreakable_crust_reads_like_stiff_ground():
    """A crust stronger than the press can push does not break: no drop, high R²."""
    trace = simulate_footstep(0.3, None, crust_strength_ncm2=60.0, crust_thickness_cm=0.88)
    f = trace.force_n[: int(np.argmax(trace.depth_m)) + 1]
    assert np.all(np.diff(f) >= -1e-9)
    est = _estimate(trace)
    assert est.r2 > 0.85 and est.alpha_ncm3 > 1.5


def test_layered_ground_gives_a_bilinear_response():
    area = TRAVELER_TOE.area_cm2
    trace = simulate_footstep(0.3, None, toe=TRAVELER_TOE, layer_alpha_ncm3=3.0,
                              layer_depth_cm=2.0)
    z_cm, f = 100.0 * trace.depth_m, trace.force_n
    upper = (z_cm > 0.2) & (z_cm < 1.8)
    lower = (z_cm > 2.2) & (z_cm < 3.0) & (np.arange(z_cm.size) < int(np.argmax(z_cm)))
    assert np.polyfit(z_cm[upper], f[upper], 1)[0] == pytest.approx(0.3 * area, rel=1e-3)
    assert np.polyfit(z_cm[lower], f[lower], 1)[0] == pytest.approx(3.0 * area, rel=1e-3)
    # A soft layer carrying < 10 % of the peak force looks like approach: the onset moves
    # down towards the interface and the stiff layer is what gets measured.
    weak_over_stiff = _estimate(trace, TRAVELER_TOE)
    assert 0.005 < weak_over_stiff.depth0_m < 0.02
    assert 0.3 < weak_over_stiff.alpha_ncm3 < 3.0
    # A stiff layer over soft ground bends the response the other way: R² falls.
    stiff_over_weak = _estimate(simulate_footstep(3.0, None, toe=TRAVELER_TOE,
                                                  layer_alpha_ncm3=0.3, layer_depth_cm=1.0),
                                TRAVELER_TOE)
    assert stiff_over_weak.r2 < 0.9
    assert 0.3 < stiff_over_weak.alpha_ncm3 < 3.0


def test_simulation_is_deterministic_under_a_seed():
    a = simulate_footstep(1.0, np.random.default_rng(7), gait="trot_walk")
    b = simulate_footstep(1.0, np.random.default_rng(7), gait="trot_walk")
    np.testing.assert_array_equal(a.force_n, b.force_n)
    np.testing.assert_array_equal(a.depth_m, b.depth_m)
    clean = simulate_footstep(1.0, None, gait="trot_walk")
    assert not np.array_equal(a.force_n, clean.force_n)
    assert np.all(np.diff(clean.t_s) > 0)


@pytest.mark.parametrize("gait", sorted(GAITS))
def test_noise_is_one_documented_draw_per_footstep(gait):
    """Without a packing factor (the default gaits: see the opt-in test) the noisy trace is
    the noise-free one plus 2T + 1 standard normals drawn in one call (force, depth, ground
    plane): seeds keep giving the same readings."""
    g = SENSOR_ONLY[gait]
    clean = simulate_footstep(1.34, None, gait=g)
    rng = np.random.default_rng(11)
    noisy = simulate_footstep(1.34, rng, gait=g)
    n = clean.t_s.size
    draw = np.random.default_rng(11).standard_normal(2 * n + 1)
    np.testing.assert_array_equal(noisy.force_n, clean.force_n + g.force_noise_n * draw[:n])
    np.testing.assert_array_equal(
        noisy.depth_m, clean.depth_m + g.depth_noise_m * draw[n:-1] + g.ground_plane_noise_m
        * draw[-1])
    assert rng.standard_normal() == np.random.default_rng(11).standard_normal(2 * n + 2)[-1]


def test_toe_deformation_limits_and_shapes():
    """Stiff (f/k₁) well below buckling, soft (slope 1/k₂) well above, zero at zero force;
    any input shape."""
    toe = SPIRIT_TOE
    k1, k2, fb = toe.stiffness_n_per_cm, toe.post_buckling_stiffness_n_per_cm, toe.buckling_force_n
    d = toe.deformation_cm(np.array([[0.0, 5.0], [100.0, 120.0]]))
    assert d.shape == (2, 2)
    assert d[0, 0] == 0.0
    assert d[0, 1] == pytest.approx(5.0 / k1, rel=1e-4)
    assert d[1, 0] == pytest.approx(100.0 / k2 - fb * (1.0 / k2 - 1.0 / k1), rel=1e-6)
    assert (d[1, 1] - d[1, 0]) / 20.0 == pytest.approx(1.0 / k2, rel=1e-6)
    assert toe.deformation_cm(5.0).shape == ()
    assert toe.deformation_cm(np.array([5.0]))[0] == d[0, 1]


@settings(max_examples=60, deadline=None)
@given(values=st.lists(st.integers(0, 6), min_size=1, max_size=300), data=st.data())
def test_noise_median_selection_is_the_sorted_median(values, data):
    """The fit's median (Hoare selection) is the sorted array's entry, ties included."""
    from lsrc_env.sensing._kernels import _select

    x = np.array(values, dtype=float) * 0.25
    k = data.draw(st.integers(0, x.size - 1))
    assert _select(x.copy(), k) == np.sort(x)[k]


def test_kernels_compile_on_first_use_not_at_import():
    """Importing the package and its sensing modules compiles nothing (numba compiles, or
    loads from its disk cache, on the first call)."""
    code = ("import lsrc_env, lsrc_env.env.core\n"
            "from lsrc_env.sensing import _kernels as k\n"
            "print(sum(len(f.signatures) for f in (k.press_trace, k.add_noise, k.fit_press,"
            " k.toe_deformations_cm)))\n"
            "from lsrc_env.sensing import simulate_footstep\n"
            "simulate_footstep(1.0, None)\n"
            "print(len(k.press_trace.signatures))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["0", "1"]


@pytest.mark.parametrize("kwargs, match", [
    (dict(alpha_ncm3=0.0), "alpha_ncm3"),
    (dict(alpha_ncm3=float("nan")), "alpha_ncm3"),
    (dict(gait="gallop"), "crawl_n_sense"),
    (dict(crust_strength_ncm2=5.0), "crust_thickness_cm"),
    (dict(crust_strength_ncm2=-1.0, crust_thickness_cm=1.0), "crust_strength_ncm2"),
    (dict(layer_alpha_ncm3=0.0), "layer_alpha_ncm3"),
])
def test_simulator_rejects_bad_arguments(kwargs, match):
    args = {"alpha_ncm3": 1.0, "rng": None} | kwargs
    with pytest.raises(ValueError, match=match):
        simulate_footstep(**args)


def test_toe_and_gait_validate():
    with pytest.raises(ValueError, match="area_cm2"):
        Toe("bad", area_cm2=-1.0)
    with pytest.raises(ValueError, match="post_buckling_stiffness_n_per_cm"):
        Toe("bad", 8.6, stiffness_n_per_cm=10.0, buckling_force_n=5.0,
            post_buckling_stiffness_n_per_cm=20.0)
    with pytest.raises(ValueError, match="Gait.penetration_speed_mps"):
        dataclasses.replace(GAITS["crawl_n_sense"], penetration_speed_mps=0.0)
    with pytest.raises(ValueError, match="Gait.press_strength_cv"):
        dataclasses.replace(GAITS["crawl_n_sense"], press_strength_cv=-0.1)
    assert isinstance(GAITS["crawl_n_sense"], Gait)
    assert GAITS["crawl_n_sense"].penetration_speed_mps == pytest.approx(0.08)  # paper
    assert SPIRIT_TOE.area_cm2 == pytest.approx(8.6)
    assert TRAVELER_TOE.area_cm2 == pytest.approx(math.pi * 0.635**2, rel=1e-3)
    assert TRAVELER_TOE.deformation_cm(np.array([100.0]))[0] == 0.0


# --------------------------------------------------------------------------- field coupling
@dataclasses.dataclass
class _Field:
    """Duck-typed RegolithField: soft ground with a firm strip at 1 < x < 2 and a crust
    beyond x = 2."""

    calls: list = dataclasses.field(default_factory=list)

    def alpha_at(self, xy):
        x = np.asarray(xy)[..., 0]
        self.calls.append(np.shape(xy))
        return np.where((x > 1.0) & (x < 2.0), 1.34, 0.3)

    def crust_at(self, xy):
        crusted = np.asarray(xy)[..., 0] > 2.0
        return np.where(crusted, 8.0, 0.0), np.where(crusted, 0.5, 0.0)


def test_measure_footstep_samples_the_field():
    field = _Field()
    gait = SENSOR_ONLY["crawl_n_sense"]
    soft = measure_footstep(field, np.array([0.5, 0.5]), np.random.default_rng(5), gait)
    firm = measure_footstep(field, np.array([1.5, 0.5]), np.random.default_rng(5), gait)
    crust = measure_footstep(field, np.array([2.5, 0.5]), np.random.default_rng(5), gait)
    assert field.calls == [(2,)] * 3
    assert soft.alpha_ncm3 == pytest.approx(0.3, rel=0.1)
    assert firm.alpha_ncm3 == pytest.approx(AMES_SCOUT_NCM3["raked"][0], abs=0.23)
    assert crust.r2 < soft.r2 - 0.25
    assert soft == _estimate(simulate_footstep(0.3, np.random.default_rng(5), gait))
    with pytest.raises(ValueError, match="xy"):
        measure_footstep(field, np.zeros(3), None)


# --------------------------------------------------------------------------- between-press scatter
def _cv(values) -> float:
    """Between-press coefficient of variation: sample SD (n − 1) over the mean."""
    values = np.asarray(values, dtype=float)
    return float(values.std(ddof=1) / values.mean())


def _traveler_slopes(alpha: float, n: int, seed: int, gait: Gait) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.array([_estimate(simulate_footstep(alpha, rng, gait=gait, toe=TRAVELER_TOE),
                               TRAVELER_TOE).k_n_per_m for _ in range(n)])


def _packing_fit(real, packing: str) -> tuple[float, float, float]:
    """(real CV of k̂, CV of the simulated press without the factor, the factor that closes
    the gap in quadrature) of one preparation's real presses."""
    slopes = [e.k_n_per_m for p, _, _, e, *_ in real if p == packing]
    cv_real = _cv(slopes)
    alpha = float(np.mean(slopes)) / 100.0 / TRAVELER_TOE.area_cm2
    clean = _cv(_traveler_slopes(alpha, 300, seed=21, gait=TRAVELER_PRESS))
    return cv_real, clean, math.sqrt(max(cv_real ** 2 - clean ** 2, 0.0))


def test_packing_factor_is_fitted_on_one_half_and_holds_on_the_other(real):
    """Split in halves: the calibrated factor is the loose preparation's fit (its three
    presses), not the dense one's; on the held-out dense presses the simulated between-press
    CV is the real one within a factor 1.5, without the factor several times too clean."""
    c = CALIBRATED_PRESS_STRENGTH_CV
    _, _, fit_loose = _packing_fit(real, "loose")
    cv_dense, clean_dense, fit_dense = _packing_fit(real, "dense")
    assert c == pytest.approx(fit_loose, abs=0.005)
    assert abs(c - fit_dense) > 0.1 * fit_dense
    slopes = [e.k_n_per_m for p, _, _, e, *_ in real if p == "dense"]
    alpha = float(np.mean(slopes)) / 100.0 / TRAVELER_TOE.area_cm2
    calibrated = dataclasses.replace(TRAVELER_PRESS, press_strength_cv=c)
    sim = _traveler_slopes(alpha, 300, seed=21, gait=calibrated)
    assert 1 / 1.5 < _cv(sim) / cv_dense < 1.5
    # E[m] = 1: the factor scatters the slope without biasing it.
    assert sim.mean() / 100.0 / TRAVELER_TOE.area_cm2 == pytest.approx(alpha, rel=0.03)
    assert clean_dense < cv_dense / 3


def _ames_class_readings(gait: Gait, field_seed: int) -> dict[str, np.ndarray]:
    """Crawl-lattice footsteps (0.125 m apart, 64 per cell) over every cell of each Ames
    class of one ``ames_lhs1`` field: the readings per class."""
    from lsrc_env.scenarios import make_scenario

    field = make_scenario("ames_lhs1", rng=field_seed)
    offsets = np.arange(0.0625, 1.0, 0.125)
    rng = np.random.default_rng(1000 + field_seed)
    out = {}
    for prep in AMES_SCOUT_NCM3:
        iy, ix = np.nonzero(field.meta["preparation"] == prep)
        xy = np.array([(x + ox, y + oy) for y, x in zip(iy, ix)
                       for oy in offsets for ox in offsets])
        out[prep] = np.array([e.alpha_ncm3 for e in measure_footsteps(field, xy, rng, gait)])
    return out


@pytest.mark.parametrize("field_seed", [0, 1])
def test_ames_class_spread_and_means_with_calibrated_noise(field_seed):
    """The scout (Spirit toe, Crawl N' Sense as on Ames, calibrated gait) over each class's
    cells: the spread of its readings is the paper's ± within a factor 2 and the means
    stay within the paper's ±."""
    readings = _ames_class_readings(GAITS["crawl_n_sense"], field_seed)
    for prep, (mean, spread) in AMES_SCOUT_NCM3.items():
        values = readings[prep]
        assert values.size >= 7 * 64, prep
        assert abs(values.mean() - mean) <= spread, prep
        assert spread / 2 <= values.std() <= 2 * spread, prep


def test_packing_factor_is_on_by_default_and_c0_draws_the_sensor_noise_only():
    """Every scout gait carries the calibrated press_strength_cv and draws one normal (the
    packing factor) before the sensor noise's 2T + 1; with c = 0 a footstep consumes exactly
    those 2T + 1 (the sensor noise alone)."""
    for name, gait in GAITS.items():
        assert gait.press_strength_cv == CALIBRATED_PRESS_STRENGTH_CV, name
        n = simulate_footstep(1.34, None, gait=gait).t_s.size
        rng = np.random.default_rng(4)
        simulate_footstep(1.34, rng, gait=SENSOR_ONLY[name])
        assert rng.standard_normal() == np.random.default_rng(4).standard_normal(2 * n + 2)[-1]
        rng = np.random.default_rng(4)
        simulate_footstep(1.34, rng, gait=gait)
        assert rng.standard_normal() == np.random.default_rng(4).standard_normal(2 * n + 3)[-1]


@pytest.mark.parametrize("gait", sorted(GAITS))
def test_packing_factor_is_the_documented_log_normal_on_the_soil(gait):
    """The calibrated trace is the sensor-only gait's trace on m·α, m = exp(s·ξ − s²/2) with ξ
    the first normal drawn and s² = ln(1 + c²); the crust is not scaled."""
    c = CALIBRATED_PRESS_STRENGTH_CV
    s = math.sqrt(math.log1p(c * c))
    for alpha, crust in ((0.3, {}), (1.2, {"crust_strength_ncm2": 10.0,
                                            "crust_thickness_cm": 0.88})):
        rng = np.random.default_rng(9)
        xi = rng.standard_normal()
        expected = simulate_footstep(alpha * math.exp(s * xi - 0.5 * s * s), rng,
                                     gait=SENSOR_ONLY[gait], **crust)
        got = simulate_footstep(alpha, np.random.default_rng(9), gait=GAITS[gait],
                                **crust)
        np.testing.assert_array_equal(got.force_n, expected.force_n)
        np.testing.assert_array_equal(got.depth_m, expected.depth_m)
    # Layered ground: both layers scaled by the same factor.
    rng = np.random.default_rng(9)
    m = math.exp(s * rng.standard_normal() - 0.5 * s * s)
    expected = simulate_footstep(0.3 * m, rng, gait=SENSOR_ONLY[gait], layer_alpha_ncm3=3.0 * m,
                                 layer_depth_cm=1.0)
    got = simulate_footstep(0.3, np.random.default_rng(9), gait=GAITS[gait],
                            layer_alpha_ncm3=3.0, layer_depth_cm=1.0)
    np.testing.assert_array_equal(got.force_n, expected.force_n)


def test_what_stays_monotone_with_the_packing_factor():
    """Per press, a stiffer ground can read softer once the packing varies (so the per-press
    monotonicity of the noise-free curve cannot hold with noise). What holds instead: the
    noise-free reading ignores the factor (the calibration curve is unchanged), a press with
    noise-free sensors reads the curve at m·α (monotone in α for a common draw), and the
    mean reading is ordered."""
    calibrated = GAITS["crawl_n_sense"]
    alpha = np.array([0.3, 0.45, 0.7, 1.0, 1.34, 2.0])
    np.testing.assert_array_equal(apparent_alpha_ncm3(alpha, gait=calibrated),
                                  apparent_alpha_ncm3(alpha))
    quiet = dataclasses.replace(calibrated, force_noise_n=0.0, depth_noise_m=0.0,
                                ground_plane_noise_m=0.0)
    common = [_estimate(simulate_footstep(a, np.random.default_rng(5), gait=quiet)).alpha_ncm3
              for a in alpha]
    assert np.all(np.diff(common) > 0)
    xi = np.random.default_rng(5).standard_normal()
    s = math.sqrt(math.log1p(CALIBRATED_PRESS_STRENGTH_CV ** 2))
    np.testing.assert_allclose(common, apparent_alpha_ncm3(alpha * math.exp(s * xi - s * s / 2)),
                               rtol=1e-12)
    soft = np.array([e.alpha_ncm3 for e in _readings(0.3, 200, seed=6, gait=calibrated)])
    firm = np.array([e.alpha_ncm3 for e in _readings(0.36, 200, seed=7, gait=calibrated)])
    assert np.mean(firm < soft) > 0.1  # per press, 20 % stiffer ground often reads softer
    assert firm.mean() > soft.mean()
