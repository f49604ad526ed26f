"""Tests of lsrc_env.risk: the paper's numbers (SPEC §5, §8), physics checks, properties."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad
from scipy.optimize import brentq

from lsrc_env.risk import (
    RHexParams,
    critical_alpha_ncm3,
    payload_sweep,
    rhex_performance,
    risk_maps,
    wheel_steady_state,
    wheel_steady_state_direct,
)
from lsrc_env.risk.rft import (
    alpha_x,
    alpha_z,
    max_w_tilde,
    rim_angles,
    w_tilde_at_torque_ratio,
    wheel_forces,
)
from lsrc_env.robots import get_robot, get_rover, make_vehicle
from lsrc_env.robots.rhex import HARDWARE as RHEX
from lsrc_env.robots.rhex import RISK_PARAMS as rhex
from lsrc_env.robots.rhex_lab import RISK_PARAMS as rhex_lab
from lsrc_env.robots.wheeled import HARDWARE as WHEELED
from lsrc_env.robots.wheeled import RISK_PARAMS as wheeled
from lsrc_env.scenarios import make_scenario
from lsrc_env.scenarios.ames_lhs1 import AMES_LHS1_TABLE_NCM3
from lsrc_env.sensing import apparent_alpha_ncm3
from lsrc_env.terrain.procedural import preparation_of

# Cell means of the Ames LHS-1 testbed (SPEC §8); the Chrono twin's cells are exactly these.
AMES = np.asarray(AMES_LHS1_TABLE_NCM3, dtype=float)
AMES_CLASS = np.array([[preparation_of(v).name for v in row] for row in AMES])
SIFTED, RAKED, TAMPED = (AMES_CLASS == name for name in ("sifted", "raked", "tamped"))

ROVERS = ["rhex_lab", "rhex", "wheeled"]
# Up to 120 kg the wheeled rover crosses into the regime where its motors, not the sinkage,
# set α* (from ~98 kg).
PAYLOAD_MAX_KG = {"rhex_lab": 0.3, "rhex": 100.0, "wheeled": 120.0}


def read(alpha_ncm3):
    """The crawling scout's noise-free reading of true strengths [N/cm³]: what the risk
    models are handed (the map)."""
    return apparent_alpha_ncm3(alpha_ncm3, gait="crawl_n_sense")

FAST = settings(max_examples=60, deadline=None)

# Finite strengths from very soft to very hard ground [N/cm³].
alphas = st.floats(min_value=1e-3, max_value=50.0, allow_nan=False)


# --------------------------------------------------------------------------- RFT stresses

def test_generic_vertical_plate_stress_is_one():
    assert alpha_z(0.0, np.pi / 2) == pytest.approx(1.0, abs=1e-12)
    assert alpha_x(0.0, np.pi / 2) == pytest.approx(0.0, abs=1e-12)


@given(st.floats(-np.pi, np.pi), st.floats(-np.pi, np.pi))
def test_rft_mirror_symmetries(beta, gamma):
    assert alpha_z(beta, gamma) == pytest.approx(alpha_z(-beta, np.pi - gamma), abs=1e-12)
    assert alpha_x(beta, gamma) == pytest.approx(-alpha_x(-beta, np.pi - gamma), abs=1e-12)


def test_generic_stresses_are_dissipative_in_the_chosen_convention():
    # Intruder moving along (cos γ, -sin γ) with stress (-α_x, α_z): the power must be < 0
    # over the whole fitted domain; the opposite sign of α_x would generate energy.
    b, g = np.meshgrid(np.linspace(-np.pi / 2, np.pi / 2, 181),
                       np.linspace(-np.pi / 2, np.pi / 2, 181))
    power = -alpha_x(b, g) * np.cos(g) - alpha_z(b, g) * np.sin(g)
    assert power.max() < 0
    assert (alpha_x(b, g) * np.cos(g) - alpha_z(b, g) * np.sin(g)).max() > 0.1


def test_wheel_rim_stresses_never_do_positive_work():
    theta, s = np.meshgrid(np.linspace(0, np.pi / 2, 91), np.linspace(0, 1, 101))
    beta, gamma = rim_angles(theta, s)
    power = (-alpha_x(beta, gamma) * (1 - s - np.cos(theta))
             + alpha_z(beta, gamma) * -np.sin(theta))
    assert power.max() <= 1e-12


def test_other_angle_readings_push_a_rolling_wheel_forward():
    # At zero slip the soil must resist rolling (F_x < 0). The paper's angles taken
    # literally (β = -θ, γ = atan2(-sin θ, 1 - s - cos θ), F_x = ∫α_x), and β = -θ with
    # Li's γ (F_x = -∫α_x), both drive the wheel forward for every sinkage instead.
    theta0 = np.linspace(0.05, np.pi / 2, 30)

    def fx(t0, stress):
        return quad(lambda t: stress(t) * (np.cos(t) - np.cos(t0)), 0, t0)[0]

    literal = [fx(t0, lambda t: alpha_x(-t, np.arctan2(-np.sin(t), 1 - np.cos(t))))
               for t0 in theta0]
    flipped_beta = [fx(t0, lambda t: -alpha_x(-t, np.arctan2(np.sin(t), 1 - np.cos(t))))
                    for t0 in theta0]
    assert np.min(literal) > 0 and np.min(flipped_beta) > 0
    assert np.all(wheel_forces(theta0, 0.0).fx < 0)  # ours: rolling resistance


def _integrand_forces(t0, s):
    """Rim integrals by adaptive quadrature, built from the public stress functions."""
    def parts(t):
        beta, gamma = rim_angles(t, s)
        d = np.cos(t) - np.cos(t0)
        sz, sx = alpha_z(beta, gamma) * d, -alpha_x(beta, gamma) * d
        return sz, sx, sx * np.cos(t) + sz * np.sin(t)
    return [quad(lambda t, k=k: parts(t)[k], 0, t0, epsabs=1e-13, epsrel=1e-12,
                 limit=200)[0] for k in range(3)]


@pytest.mark.parametrize("theta0,slip", [(0.05, 0.01), (0.4, 0.06), (0.9, 0.35),
                                         (1.3, 0.6), (np.pi / 2, 0.72), (1.0, 1.0)])
def test_rim_quadrature_matches_adaptive_integration(theta0, slip):
    f = wheel_forces(theta0, slip)
    ref = _integrand_forces(theta0, slip)
    scale = abs(ref[0])
    np.testing.assert_allclose([f.fz, f.fx, f.torque], ref, rtol=0, atol=1e-6 * scale)


@settings(max_examples=40, deadline=None)
@given(st.floats(0.02, np.pi / 2), st.floats(0.0, 1.0))
def test_torque_equals_power_balance(theta0, slip):
    # Motor power τω = F_x v - ∫ f·v_element dA: checks the torque's lever arms and signs.
    theta = np.linspace(0, theta0, 4001)
    beta, gamma = rim_angles(theta, slip)
    d = np.cos(theta) - np.cos(theta0)
    ux, uz = 1 - slip - np.cos(theta), -np.sin(theta)
    work = np.trapezoid((-alpha_x(beta, gamma) * ux + alpha_z(beta, gamma) * uz) * d, theta)
    f = wheel_forces(theta0, slip)
    assert f.torque == pytest.approx(f.fx * (1 - slip) - work, abs=1e-5 * abs(f.fz) + 1e-12)


def test_public_sinkage_cross_check():
    # qishuny/3D-RFT-wheel: R = 0.13 m, width 1.23 R, ζ = 3.05 N/cm³, 80 N, slip 0
    # -> sinkage ≈ 0.615 cm (SPEC §5.2).
    r_m, width_m, zeta_n_m3 = 0.13, 1.23 * 0.13, 3.05e6
    w_tilde = 80.0 / (zeta_n_m3 * r_m**2 * width_m)
    theta0 = brentq(lambda t: float(wheel_forces(t, 0.0).fz) - w_tilde, 1e-6, np.pi / 2)
    sinkage_cm = 100 * r_m * (1 - np.cos(theta0))
    assert sinkage_cm == pytest.approx(0.615, rel=0.02)


# --------------------------------------------------------------------- wheel steady state

def test_steady_state_is_a_force_balance():
    for w in (0.005, 0.05, 0.2, 0.4):
        s = wheel_steady_state_direct(w)
        f = wheel_forces(s.theta0_rad, s.slip)
        assert f.fz == pytest.approx(w, rel=1e-9)
        assert abs(f.fx) < 1e-9 * w
        assert s.torque_over_mgr == pytest.approx(f.torque / w, rel=1e-9)
        assert s.sinkage_over_r == pytest.approx(1 - np.cos(s.theta0_rad))


@settings(max_examples=25, deadline=None)
@given(st.floats(-5.0, 0.0))
def test_table_agrees_with_direct_solves(log_fraction):
    w = max_w_tilde() * 10.0**log_fraction
    a, d = wheel_steady_state(w), wheel_steady_state_direct(w)
    assert not a.stuck and not d.stuck
    assert a.slip == pytest.approx(d.slip, rel=1e-3, abs=1e-6)
    assert a.torque_over_mgr == pytest.approx(d.torque_over_mgr, rel=1e-3, abs=1e-6)
    assert a.theta0_rad == pytest.approx(d.theta0_rad, rel=1e-3, abs=1e-6)


def test_steady_state_is_monotone_in_weight():
    w = np.linspace(0, max_w_tilde(), 2001)
    s = wheel_steady_state(w)
    for values in (s.slip, s.theta0_rad, s.torque_over_mgr):
        assert np.all(np.diff(values) > 0)
    assert s.slip[0] == 0 and s.theta0_rad[-1] == pytest.approx(np.pi / 2)


def test_immobilised_above_the_no_solution_weight():
    w_max = max_w_tilde()
    # No self-propelled state supports more than W̃_max: along the F_x = 0 curve the
    # support grows with θ0 up to the axle (θ0 = π/2).
    theta0 = np.linspace(0.1, np.pi / 2, 12)
    support = [float(wheel_forces(t, brentq(lambda s, t=t: float(wheel_forces(t, s).fx),
                                             0, 1)).fz) for t in theta0]
    assert np.all(np.diff(support) > 0) and support[-1] == pytest.approx(w_max, rel=1e-9)
    for solve in (wheel_steady_state, wheel_steady_state_direct):
        states = solve(np.array([0.999 * w_max, 1.001 * w_max, np.inf]))
        assert list(states.stuck) == [False, True, True]
        assert states.slip[0] < 0.75 and list(states.slip[1:]) == [1.0, 1.0]
        assert states.sinkage_over_r[1] == pytest.approx(1.0)


def test_bad_weight_is_rejected():
    with pytest.raises(ValueError, match="w_tilde"):
        wheel_steady_state([0.1, -0.1])
    with pytest.raises(ValueError, match="w_tilde"):
        wheel_steady_state(np.nan)


# ---------------------------------------------------------------------------- RHex model

def test_lab_prototype_full_speed_is_the_papers():
    assert rhex_lab.max_speed_mps == pytest.approx(0.16, abs=1e-12)  # 2Rω/π, R=4 cm, 1 Hz


def test_lab_prototype_speed_on_compact_sand():
    # Paper: ≈ 0.16 m/s for α > 0.1 N/cm³ (the fluidised bed reached up to 0.204).
    speed = get_rover("rhex_lab").speed_mps(np.linspace(0.1, 0.204, 30))
    assert np.all(speed > 0.97 * 0.16) and np.all(speed <= 0.16 + 1e-12)


def test_lab_prototype_critical_strength():
    # Paper: no forward progress near α* = 0.05 N/cm³; the loosest bed (0.039) is impassable.
    alpha0 = critical_alpha_ncm3(rhex_lab, max_slip=np.inf)
    assert alpha0 == pytest.approx(0.05, rel=0.05)
    lab = get_rover("rhex_lab")
    assert lab.speed_mps(0.039) == 0.0 and lab.speed_mps(0.05) == 0.0
    assert rhex_performance(0.98 * alpha0, rhex_lab).speed_mps == 0.0
    assert rhex_performance(1.02 * alpha0, rhex_lab).speed_mps > 0.0
    # Sharp degradation between α* and 2α*.
    assert lab.speed_mps(0.06) < 0.8 * 0.16


def test_lab_critical_strength_rises_with_mass():
    masses = [0.3, 0.4, 0.5, 0.6, 0.7]
    crit = [critical_alpha_ncm3(dataclasses.replace(rhex_lab, mass_kg=m), max_slip=np.inf)
            for m in masses]
    assert np.all(np.diff(crit) > 0)
    heavy = get_rover("rhex_lab", payload_kg=0.3)  # 0.7 kg
    light = get_rover("rhex_lab", mass_kg=0.3)
    assert heavy.speed_mps(0.06) == 0.0 < light.speed_mps(0.06)


def test_stiff_ground_gives_a_full_stride():
    perf = rhex_performance(np.array([5.0, 50.0, 500.0]), rhex)
    assert np.all(perf.slip == 0.0) and np.all(perf.speed_mps == rhex.max_speed_mps)


@FAST
@given(st.floats(0.05, 0.2), st.floats(0.02, 0.1), st.floats(0.0, 1.9),
       st.floats(0.02, 1.0), st.floats(0.5, 3.0), st.integers(1, 4), st.floats(0.0, 1.0),
       st.floats(0.1, 3.0))
def test_critical_alpha_is_where_slip_crosses_the_threshold(
        radius, width_over_r, h_over_r, dt, freq, n, payload, max_slip):
    params = RHexParams(mass_kg=2.0, leg_radius_m=radius, leg_width_m=width_over_r * radius,
                        gait_frequency_hz=freq, n_stance_legs=n, hip_height_m=h_over_r * radius,
                        response_time_s=dt)
    crit = critical_alpha_ncm3(params, payload, max_slip=max_slip)
    if not np.isfinite(crit):
        assert rhex_performance(1e6, params, payload).slip > max_slip
        return
    s_soft, s_hard = rhex_performance(np.array([crit * 0.999, crit * 1.001]), params,
                                      payload).slip
    assert s_soft > max_slip > s_hard


def test_rhex_params_validation():
    with pytest.raises(ValueError, match="hip_height_m"):
        dataclasses.replace(rhex, hip_height_m=2 * rhex.leg_radius_m)
    with pytest.raises(ValueError, match="leg_width_m"):
        dataclasses.replace(rhex, leg_width_m=0.0)
    with pytest.raises(ValueError, match="n_stance_legs"):
        dataclasses.replace(rhex, n_stance_legs=0)
    with pytest.raises(ValueError, match="alpha_ncm3"):
        rhex_performance([1.0, np.nan], rhex)


# --------------------------------------------------------- properties of both rover types

@FAST
@given(st.sampled_from(ROVERS), alphas, alphas, st.floats(0.0, 1.0))
def test_slip_falls_as_strength_rises(name, a1, a2, payload_fraction):
    rover = get_rover(name, payload_fraction * PAYLOAD_MAX_KG[name])
    lo, hi = sorted((a1, a2))
    assert rover.slip(lo) >= rover.slip(hi)
    assert rover.speed_mps(lo) <= rover.speed_mps(hi)
    if name == "wheeled":
        assert rover.torque_nm(lo) >= rover.torque_nm(hi)


@FAST
@given(st.sampled_from(ROVERS), alphas, st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_slip_rises_with_payload(name, alpha, f1, f2):
    light, heavy = (get_rover(name, f * PAYLOAD_MAX_KG[name]) for f in sorted((f1, f2)))
    assert light.slip(alpha) <= heavy.slip(alpha)
    assert light.critical_alpha_ncm3 <= heavy.critical_alpha_ncm3


@FAST
@given(st.sampled_from(ROVERS), st.floats(0.0, 1.0),
       st.lists(alphas, min_size=1, max_size=20))
def test_stuck_exactly_below_critical_strength(name, payload_fraction, values):
    rover = get_rover(name, payload_fraction * PAYLOAD_MAX_KG[name])
    alpha = np.array(values)
    perf = rover.performance(alpha)
    stuck = np.asarray(perf.speed_mps) == 0
    np.testing.assert_array_equal(stuck, alpha < rover.critical_alpha_ncm3)
    np.testing.assert_array_equal(np.asarray(perf.slip)[stuck], 1.0)
    assert np.all((np.asarray(perf.slip) >= 0) & (np.asarray(perf.slip) <= 1))
    assert isinstance(rover.slip(float(alpha[0])), float)


# --------------------------------------------------- SPEC §5.1 on the Ames LHS-1 testbed

def _stuck_per_ames_cell(field, payload_kg):
    """(6, 4) fraction of each 1 m cell of a true Ames field where the RHex model, handed
    the scout's reading of it, is immobilised, and the fraction of the testbed with slip
    < 10 %."""
    perf = get_rover("rhex", payload_kg=payload_kg).performance(read(field.alpha_ncm3))
    px = round(field.meta["cell_size_m"] / field.resolution_m)
    stuck = (np.asarray(perf.speed_mps) == 0).reshape(6, px, 4, px).mean(axis=(1, 3))
    return stuck, float(np.mean(np.asarray(perf.slip) < 0.10))


@pytest.fixture(scope="module", params=[0, 1, 2], ids=lambda seed: f"seed{seed}")
def ames_truth(request):
    """The ames_lhs1 true field (cells textured around the table, SPEC §8)."""
    field = make_scenario("ames_lhs1", rng=request.param)
    assert (field.meta["preparation"] == AMES_CLASS).all()
    return field


def test_rhex_model_on_the_scouted_ames_testbed(ames_truth):
    # The model's constants are the lab prototype's, nothing fitted to the testbed. At 40 kg
    # it fails in every soft cell and walks the tamped ones; at 80 kg it is stranded on more
    # of the raked ground than at 40 kg, and slips more.
    stuck40, slip40 = _stuck_per_ames_cell(ames_truth, 40.0)
    stuck80, slip80 = _stuck_per_ames_cell(ames_truth, 80.0)
    assert stuck40[SIFTED].min() > 0.5
    assert stuck40[TAMPED].max() < 0.05
    assert stuck80[RAKED].mean() > stuck40[RAKED].mean() + 0.1
    assert np.all(stuck80 >= stuck40) and slip80 < slip40


def _first_stuck_cell(rover_name, payload_kg, row):
    """Index of the first cell of a row of Ames cells where the rover is immobilised."""
    stuck = np.asarray(get_rover(rover_name, payload_kg).speed_mps(read(row))) == 0
    return int(np.argmax(stuck)) if stuck.any() else None


def test_rhex_model_along_the_chrono_row():
    # Paper Fig. 4C-D, a straight path of decreasing strength (row y 1-2 m: tamped 4.93 ->
    # raked 1.04 -> sifted 0.30 -> 0.28): the 80 kg model is stranded at the raked cell;
    # the 40 kg model's α* (1.03) lies just above that cell's reading (1.00), so it is
    # stranded there too: the paper's 40 kg crossing is the truth's, not this model's.
    row = AMES[1]
    assert [preparation_of(v).name for v in row[:3]] == ["tamped", "raked", "sifted"]
    assert _first_stuck_cell("rhex", 80.0, row) == 1
    assert _first_stuck_cell("rhex", 20.0, row) == 2
    assert read(row[1]) < get_rover("rhex", 40.0).critical_alpha_ncm3 < 1.05 * read(row[1])


def test_rhex_high_risk_area_grows_with_payload():
    payloads, area = payload_sweep(AMES, get_robot("rhex").risk_model, [0, 40, 60, 80, 100])
    assert np.all(np.diff(area) > 0)
    assert area[1] == pytest.approx(SIFTED.mean() + 1 / 24)  # 40 kg: the sifted cells and 1.03


def test_risk_models_use_no_constant_fitted_to_the_truth():
    # The wheeled model's ζ is the scout's α (the generic flat-plate stress is 1 per unit ζ);
    # the full-scale RHex model carries the lab prototype's h/R and Δt.
    assert wheeled.zeta_per_alpha == 1.0
    assert rhex.response_time_s == rhex_lab.response_time_s
    assert rhex.hip_height_m / rhex.leg_radius_m == pytest.approx(
        rhex_lab.hip_height_m / rhex_lab.leg_radius_m, rel=1e-12)
    assert rhex.leg_width_m / rhex.leg_radius_m == pytest.approx(
        rhex_lab.leg_width_m / rhex_lab.leg_radius_m, rel=1e-12)


def test_wheeled_60kg_payload_on_ames():
    rover = get_rover("wheeled", payload_kg=60.0)
    perf = rover.performance(AMES)
    slip, torque = np.asarray(perf.slip), np.asarray(perf.torque_nm)
    # α* = 0.205 N/cm³ lies below the softest cell (0.28): mobile everywhere, with RFT's
    # large slip, rising (with the torque) as strength falls (paper Fig. methods F).
    assert rover.critical_alpha_ncm3 < AMES.min()
    assert np.all(np.asarray(perf.speed_mps) > 0)
    assert slip.max() > 0.5 and np.all(slip < 0.722)
    order = np.argsort(AMES.ravel())
    assert np.all(np.diff(slip.ravel()[order]) <= 0)
    assert np.all(np.diff(torque.ravel()[order]) <= 0)


# --------------------------------------------------- the motor torque limit (wheeled)

def test_torque_above_the_motor_limit_is_immobilisation():
    # With 100 kg payload the RFT wheel still has a steady state a little above its bearing
    # limit (W̃ < W̃_max), but that state needs more than the 30 N m motors give.
    rover = get_rover("wheeled", 100.0)
    k = rover.params.w_tilde_times_alpha_ncm3(100.0)
    alpha = 1.02 * k / max_w_tilde()
    assert not wheel_steady_state(k / alpha).stuck
    assert rover.torque_nm(alpha) > rover.params.torque_limit_nm
    assert rover.critical_alpha_ncm3 > alpha and rover.params.torque_limited(100.0)
    assert rover.slip(alpha) == 1.0 and rover.speed_mps(alpha) == 0.0
    maps = risk_maps(np.array([alpha, 2 * alpha]), np.zeros(2), rover)
    assert list(maps.p_stuck) == [1.0, 0.0] and list(maps.obstacle) == [True, False]
    # A stronger motor frees it; its α* is then the bearing limit again.
    strong = get_rover("wheeled", 100.0, torque_limit_nm=40.0)
    assert strong.critical_alpha_ncm3 == pytest.approx(k / max_w_tilde(), rel=1e-12)
    assert 0 < strong.slip(alpha) < 1 and strong.speed_mps(alpha) > 0
    assert risk_maps(np.array([alpha]), np.zeros(1), strong).p_stuck[0] == 0.0
    # 60 kg: the sinkage, not the motors, strands the rover.
    assert not wheeled.torque_limited(60.0)


@FAST
@given(st.floats(5.0, 40.0), st.floats(0.0, 120.0))
def test_torque_limit_is_the_boundary_of_immobilisation(limit_nm, payload):
    rover = get_rover("wheeled", payload, torque_limit_nm=limit_nm)
    crit = rover.critical_alpha_ncm3
    above, below = crit * (1 + 1e-9), crit * (1 - 1e-9)
    assert rover.speed_mps(above) > 0 and rover.speed_mps(below) == 0
    assert rover.torque_nm(above) <= limit_nm * (1 + 1e-6)
    k = rover.params.w_tilde_times_alpha_ncm3(payload)
    if rover.params.torque_limited(payload):
        assert rover.torque_nm(crit) == pytest.approx(limit_nm, rel=1e-6)
        assert k / crit < max_w_tilde()
    else:
        assert k / crit == pytest.approx(max_w_tilde(), rel=1e-12)
    # Lowering the limit can only strand the rover on more ground.
    assert get_rover("wheeled", payload, torque_limit_nm=0.5 * limit_nm).critical_alpha_ncm3 \
        >= crit


def test_torque_ratio_inverse():
    for w in (1e-4, 0.01, 0.2, 0.4):
        ratio = wheel_steady_state(w).torque_over_mgr
        assert w_tilde_at_torque_ratio(ratio) == pytest.approx(w, rel=1e-9)
    assert w_tilde_at_torque_ratio(0.6) == np.inf
    with pytest.raises(ValueError, match="torque_over_mgr"):
        w_tilde_at_torque_ratio(-0.1)


# ------------------------------------------------------ the risk models against the truth

def test_presets_carry_the_truths_hardware():
    # The numbers are duplicated (risk may not import terramechanics): they must agree.
    assert (wheeled.chassis_mass_kg, wheeled.wheel_radius_m, wheeled.wheel_width_m,
            wheeled.nominal_speed_mps, wheeled.torque_limit_nm) == (
        WHEELED.chassis_mass_kg, WHEELED.wheel_radius_m, WHEELED.wheel_width_m,
        WHEELED.nominal_speed_mps, WHEELED.torque_limit_nm)
    assert wheeled.n_wheels == make_vehicle("wheeled").n_contacts
    assert (rhex.mass_kg, rhex.leg_radius_m, rhex.leg_width_m, rhex.gait_frequency_hz) == (
        RHEX.mass_kg, RHEX.leg_radius_m, RHEX.leg_width_m, RHEX.gait_frequency_hz)
    assert rhex.max_speed_mps == pytest.approx(RHEX.nominal_speed_mps, rel=1e-12)


@pytest.mark.parametrize("name", ["wheeled", "rhex"])
def test_model_and_truth_strand_heavier_rovers_on_stronger_ground(name):
    # Shared physics, not a fit: both α* grow with the total mass (the model's in proportion
    # to it) and lie within a factor 2.5 of each other at every payload.
    payloads = [0.0, 40.0, 100.0]
    model = np.array([get_rover(name, p).critical_alpha_ncm3 for p in payloads])
    truth = np.array([make_vehicle(name, p).critical_alpha_ncm3() for p in payloads])
    assert np.all(np.diff(model) > 0) and np.all(np.diff(truth) > 0)
    assert np.all(model / truth < 2.5) and np.all(truth / model < 2.5)


def test_risk_models_are_not_the_truth():
    # Different physics: the same ground gives clearly different slip and speed. Slip here
    # is 1 - v / v_nominal for both (the RHex model's own slip is (v_max - v) / v).
    alpha = np.array([0.5, 3.0, 20.0])
    model, truth = get_rover("wheeled", 60.0), make_vehicle("wheeled", 60.0).steady_state(alpha)
    assert np.max(np.abs(np.asarray(model.slip(alpha)) - truth.slip)) > 0.1
    assert np.max(np.abs(np.asarray(model.torque_nm(alpha)) - truth.torque_nm)) > 1.0
    # RHex: the same kinematics (rotary walking), different bearing, loads and hip height:
    # stranded by the model between the two α* (1.05 truth, 1.34 model at 60 kg).
    alpha = np.array([1.2, 2.5, 5.0])
    model, truth = get_rover("rhex", 60.0), make_vehicle("rhex", 60.0).steady_state(alpha)
    model_slip = 1 - np.asarray(model.speed_mps(alpha)) / model.nominal_speed_mps
    assert np.max(np.abs(model_slip - truth.slip)) > 0.1


# ---------------------------------------------------------------------------- risk maps

@FAST
@given(st.sampled_from(ROVERS), st.floats(0.0, 1.0), st.floats(0.0, 1.0),
       st.floats(0.2, 2.0), st.floats(0.05, 1.0))
def test_p_stuck_rises_as_strength_falls_and_payload_rises(name, f1, f2, rel_mean, rel_std):
    light, heavy = (get_rover(name, f * PAYLOAD_MAX_KG[name]) for f in sorted((f1, f2)))
    crit = light.critical_alpha_ncm3
    mean = crit * rel_mean * np.array([1.5, 1.0, 0.5])
    std = np.full(3, crit * rel_std)
    p_light = risk_maps(mean, std, light).p_stuck
    assert np.all(np.diff(p_light) >= 0)
    assert np.all(risk_maps(mean, std, heavy).p_stuck >= p_light)


@FAST
@given(st.sampled_from(ROVERS), st.floats(0.001, 0.3))
def test_p_stuck_rises_with_std_near_critical_strength(name, margin):
    rover = get_rover(name)
    crit = rover.critical_alpha_ncm3
    std = crit * np.array([0.0, 0.05, 0.1, 0.2, 0.4, 0.8])
    mean = np.full_like(std, crit * (1 + margin))
    p = risk_maps(mean, std, rover).p_stuck
    assert p[0] == 0.0 and np.all(np.diff(p) > 0) and p[-1] < 0.5


def test_risk_maps_contents():
    mean = np.array([[0.05, 0.5], [2.0, 8.0]])
    std = np.array([[0.0, 0.2], [0.5, 0.0]])
    wheeled_maps = risk_maps(mean, std, get_rover("wheeled", 60.0), threshold=0.3)
    assert wheeled_maps.torque_nm is not None and wheeled_maps.torque_nm.shape == mean.shape
    np.testing.assert_array_equal(wheeled_maps.obstacle, wheeled_maps.p_stuck > 0.3)
    assert wheeled_maps.obstacle[0, 0] and not wheeled_maps.obstacle[1, 1]
    rhex_maps = risk_maps(mean, std, get_rover("rhex", 40.0))
    assert rhex_maps.torque_nm is None
    assert np.all((rhex_maps.p_stuck >= 0) & (rhex_maps.p_stuck <= 1))
    # With std = 0 the obstacle map is exactly the immobilisation at the mean.
    for maps in (wheeled_maps, rhex_maps):
        sure = std == 0
        np.testing.assert_array_equal(maps.obstacle[sure], maps.speed_mps[sure] == 0)


def test_risk_maps_rejects_bad_input():
    rover = get_rover("rhex")
    with pytest.raises(ValueError, match="same shape"):
        risk_maps(np.ones((2, 2)), np.ones((2, 3)), rover)
    with pytest.raises(ValueError, match="std_ncm3"):
        risk_maps(np.ones(3), np.array([0.1, -0.1, 0.1]), rover)
    with pytest.raises(ValueError, match="threshold"):
        risk_maps(np.ones(3), np.ones(3), rover, threshold=1.5)
    with pytest.raises(ValueError, match="alpha_ncm3"):
        risk_maps(np.array([1.0, np.nan]), np.ones(2), get_rover("wheeled"))


def test_get_rover_names_and_overrides():
    with pytest.raises(ValueError, match="unknown robot 'tank'; allowed: ") as err:
        get_rover("tank")
    assert set(str(err.value).split("allowed: ")[1].split(", ")) == {"rhex", "rhex_lab",
                                                                     "wheeled"}
    with pytest.raises(ValueError, match="wheel_radius_m"):
        get_rover("wheeled", wheel_diameter_m=0.3)
    with pytest.raises(ValueError, match="payload_kg"):
        get_rover("rhex", payload_kg=-1.0)
    big = get_rover("wheeled", 60.0, wheel_radius_m=0.25)
    assert big.slip(4.0) < get_rover("wheeled", 60.0).slip(4.0)
    with pytest.raises(ValueError, match="torque_limit_nm"):
        get_rover("wheeled", torque_limit_nm=0.0)
    assert get_rover("rhex", leg_width_m=0.04).critical_alpha_ncm3 < get_rover(
        "rhex").critical_alpha_ncm3


def test_payload_sweep_wheeled_slip_threshold():
    payloads, stuck = payload_sweep(AMES, get_robot("wheeled").risk_model, [0, 60, 100, 120])
    np.testing.assert_array_equal(payloads, [0, 60, 100, 120])
    # Stranded only once α* passes the softest cells (0.28, 0.30 N/cm³): from 100 kg.
    assert list(stuck[:2]) == [0.0, 0.0] and 0 < stuck[2] < stuck[3] <= SIFTED.mean()
    _, area = payload_sweep(AMES, get_robot("wheeled").risk_model, [0, 60, 100, 120],
                            slip_threshold=0.5)
    assert np.all(area >= stuck) and area[1] > stuck[1]  # slipping cells count too


def test_risk_figure_is_written_atomically(tmp_path):
    from lsrc_env.risk.plots import save_payload_sweep_figure, save_risk_figure

    x, y = np.arange(4) + 0.5, np.arange(6) + 0.5
    risk = risk_maps(AMES, 0.2 * AMES, get_rover("wheeled", 60.0))
    out = save_risk_figure(tmp_path / "risk.png", x, y, risk)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match="shape"):
        save_risk_figure(tmp_path / "bad.png", x[:3], y, risk)
    sweep = save_payload_sweep_figure(tmp_path / "sweep.png", {
        "rhex": payload_sweep(AMES, get_robot("rhex").risk_model, [40, 80]),
        "wheeled": payload_sweep(AMES, get_robot("wheeled").risk_model, [0, 60],
                                 slip_threshold=0.3)})
    assert sweep.stat().st_size > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["risk.png", "sweep.png"]
