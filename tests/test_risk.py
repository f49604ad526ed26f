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
    get_rover,
    payload_sweep,
    rhex,
    rhex_lab,
    rhex_performance,
    risk_maps,
    wheel_steady_state,
    wheel_steady_state_direct,
)
from lsrc_env.risk.rft import alpha_x, alpha_z, max_w_tilde, rim_angles, wheel_forces
from lsrc_env.terrain.procedural import preparation_of
from lsrc_env.terrain.scenarios import AMES_LHS1_TABLE_NCM3, make_scenario

# Cell means of the Ames LHS-1 testbed (SPEC §8); the Chrono twin's cells are exactly these.
AMES = np.asarray(AMES_LHS1_TABLE_NCM3, dtype=float)
AMES_CLASS = np.array([[preparation_of(v).name for v in row] for row in AMES])
SIFTED, RAKED, TAMPED = (AMES_CLASS == name for name in ("sifted", "raked", "tamped"))

ROVERS = ["rhex_lab", "rhex", "wheeled"]
PAYLOAD_MAX_KG = {"rhex_lab": 0.3, "rhex": 100.0, "wheeled": 60.0}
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
    """(6, 4) fraction of each 1 m cell of a true Ames field where the RHex is immobilised,
    and the fraction of the testbed with slip < 10 %."""
    perf = get_rover("rhex", payload_kg=payload_kg).performance(field.alpha_ncm3)
    px = round(field.meta["cell_size_m"] / field.resolution_m)
    stuck = (np.asarray(perf.speed_mps) == 0).reshape(6, px, 4, px).mean(axis=(1, 3))
    return stuck, float(np.mean(np.asarray(perf.slip) < 0.10))


@pytest.fixture(scope="module", params=[0, 1, 2], ids=lambda seed: f"seed{seed}")
def ames_truth(request):
    """The ames_lhs1 true field (cells textured around the table, SPEC §8)."""
    field = make_scenario("ames_lhs1", rng=request.param)
    assert (field.meta["preparation"] == AMES_CLASS).all()
    return field


def test_rhex_40kg_payload_on_ames_truth(ames_truth):
    stuck, low_slip = _stuck_per_ames_cell(ames_truth, 40.0)
    assert low_slip > 0.5                 # low slip over most of the testbed,
    assert stuck[SIFTED].min() > 0.5      # fails in every soft cell,
    assert stuck[RAKED].max() < 0.5       # crosses the medium ones,
    assert stuck[TAMPED].max() == 0.0     # and never stops on tamped ground.


def test_rhex_80kg_payload_on_ames_truth(ames_truth):
    stuck, low_slip = _stuck_per_ames_cell(ames_truth, 80.0)
    # Immobilised in medium ground: the raked cells entered from the tamped column on the
    # straight high -> medium -> low rows (y 0-2 m), and most raked cells overall ...
    assert stuck[0, 1] > 0.5 and stuck[1, 1] > 0.5
    assert np.mean(stuck[RAKED] > 0.5) > 0.5
    # ... while the tamped cells of the safe path stay passable.
    assert stuck[TAMPED].max() < 0.05
    assert low_slip < _stuck_per_ames_cell(ames_truth, 40.0)[1]


def test_rhex_high_risk_area_grows_with_payload():
    payloads, area = payload_sweep(AMES, "rhex", [40, 60, 80, 100])
    assert np.all(np.diff(area) >= 0) and area[-1] > area[0]
    assert area[0] == pytest.approx(SIFTED.mean())


def test_wheeled_60kg_payload_on_ames():
    rover = get_rover("wheeled", payload_kg=60.0)
    perf = rover.performance(AMES)
    slip, torque = np.asarray(perf.slip), np.asarray(perf.torque_nm)
    # Paper: the wheeled rover reaches 63 % slip with 60 kg payload (and still moves).
    assert slip.max() == pytest.approx(0.63, abs=0.01)
    assert np.unravel_index(slip.argmax(), AMES.shape) == np.unravel_index(AMES.argmin(),
                                                                           AMES.shape)
    assert not (np.asarray(perf.speed_mps) == 0).any()
    # Slip and torque rise as strength falls (paper Fig. methods F).
    order = np.argsort(AMES.ravel())
    assert np.all(np.diff(slip.ravel()[order]) <= 0)
    assert np.all(np.diff(torque.ravel()[order]) <= 0)


# ---------------------------------------------------------------------------- risk maps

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
    with pytest.raises(ValueError, match="rhex_lab, rhex, wheeled"):
        get_rover("tank")
    with pytest.raises(ValueError, match="wheel_radius_m"):
        get_rover("wheeled", wheel_diameter_m=0.3)
    with pytest.raises(ValueError, match="payload_kg"):
        get_rover("rhex", payload_kg=-1.0)
    big = get_rover("wheeled", 60.0, wheel_radius_m=0.25)
    assert big.slip(0.3) < get_rover("wheeled", 60.0).slip(0.3)
    assert get_rover("rhex", leg_width_m=0.04).critical_alpha_ncm3 < get_rover(
        "rhex").critical_alpha_ncm3


def test_payload_sweep_wheeled_slip_threshold():
    payloads, area = payload_sweep(AMES, "wheeled", [0, 20, 40, 60], slip_threshold=0.3)
    np.testing.assert_array_equal(payloads, [0, 20, 40, 60])
    assert np.all(np.diff(area) >= 0) and area[0] > 0 and area[-1] < SIFTED.mean() + 1e-12
    assert np.all(payload_sweep(AMES, "wheeled", [0, 60])[1] == 0)  # never sinks on Ames


def test_risk_figure_is_written_atomically(tmp_path):
    from lsrc_env.risk.plots import save_payload_sweep_figure, save_risk_figure

    x, y = np.arange(4) + 0.5, np.arange(6) + 0.5
    risk = risk_maps(AMES, 0.2 * AMES, get_rover("wheeled", 60.0))
    out = save_risk_figure(tmp_path / "risk.png", x, y, risk)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match="shape"):
        save_risk_figure(tmp_path / "bad.png", x[:3], y, risk)
    sweep = save_payload_sweep_figure(tmp_path / "sweep.png", {
        "rhex": payload_sweep(AMES, "rhex", [40, 80]),
        "wheeled": payload_sweep(AMES, "wheeled", [0, 60], slip_threshold=0.3)})
    assert sweep.stat().st_size > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["risk.png", "sweep.png"]
