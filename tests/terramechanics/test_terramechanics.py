"""Tests of lsrc_env.terramechanics: the two soils and the width term, Bekker's wheel and the
Wong–Reece reference, the rotary-walking C-legs, the vehicles, payload, the paper's checks
(Chrono-twin runs, the lab prototype) and properties."""

from __future__ import annotations

import ast
import math
import pickle
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.constants import g as G_MPS2
from scipy.integrate import quad
from scipy.optimize import brentq
from scipy.special import beta

from lsrc_env.robots import make_vehicle
from lsrc_env.robots.rhex import HARDWARE as RHEX
from lsrc_env.robots.wheeled import HARDWARE as WHEELED
from lsrc_env.scenarios import make_scenario
from lsrc_env.scenarios.ames_lhs1 import AMES_LHS1_TABLE_NCM3
from lsrc_env.terramechanics import (
    MAX_SLIP,
    SOILS,
    BekkerSoil,
    bearing_limit_alpha_ncm3,
    bekker_width_m,
    c_leg_bearing_n,
    c_leg_contact_length_m,
    c_leg_sinkage_m,
    drive_straight,
    plate_modulus_npm3,
    rim_forces,
    soil_from_alpha,
    stride_fraction,
    tripod_stance,
    wheel_static_sinkage_m,
    wheel_steady_state,
)
from lsrc_env.terramechanics import _kernels as K
from lsrc_env.terramechanics.wheel import WONG_REECE_C1, WONG_REECE_C2

AMES = np.asarray(AMES_LHS1_TABLE_NCM3, dtype=float)
R_W, W_W = WHEELED.wheel_radius_m, WHEELED.wheel_width_m
PAYLOADS = [0.0, 40.0, 60.0, 100.0]
FAST = settings(max_examples=40, deadline=None)
strengths = st.floats(min_value=0.05, max_value=200.0, allow_nan=False)


def wheel_load(payload_kg: float) -> float:
    return (WHEELED.chassis_mass_kg + payload_kg) * G_MPS2 / 4.0


# ------------------------------------------------------------------ soil


def test_soil_models_values():
    bekker = soil_from_alpha(np.array([0.28, 1.0, 8.38]))
    np.testing.assert_allclose(bekker.k_phi_npm_n2, [0.28e6, 1.0e6, 8.38e6], rtol=1e-15)
    assert (bekker.k_c_npm_n1, bekker.n, bekker.cohesion_pa, bekker.friction_angle_deg,
            bekker.janosi_k_m, bekker.grid_m) == (0.0, 1.0, 1.3e3, 31.1, 1.2e-2, 0.0)
    twin = soil_from_alpha(2.0, "chrono_twin")
    assert (twin.k_phi_npm_n2, twin.k_c_npm_n1, twin.n, twin.cohesion_pa,
            twin.friction_angle_deg, twin.janosi_k_m, twin.grid_m) == (
        2.0e6, -100e3, 1.0, 1.6e3, 31.1, 1.2e-2, 0.03)
    scalar = soil_from_alpha(4.17)
    assert isinstance(scalar.k_phi_npm_n2, float) and scalar.k_phi_npm_n2 == 4.17e6
    assert set(SOILS) == {"bekker", "chrono_twin"}
    with pytest.raises(ValueError, match="unknown soil 'clay'; allowed: bekker, chrono_twin"):
        soil_from_alpha(1.0, "clay")


def test_the_two_toes_bound_the_width_term():
    # A toe of Bekker width b reads k_c/b + k_phi. The paper's Traveler (12.7 mm disc:
    # b = its radius) and Spirit (8.6 cm²) toes read the sifted and raked classes within
    # 0.13 N/cm³ of each other (l.118, l.128): |k_c| <= 0.13e6 / (1/b_T - 1/b_S).
    b_t, b_s = 0.00635, math.sqrt(8.6e-4 / math.pi)
    gap = max(abs(0.51 - 0.60), abs(1.34 - 1.21)) * 1e6
    bound = gap / (1 / b_t - 1 / b_s)
    assert 1.0e3 < bound < 1.5e3
    # The twin's k_c would make the Traveler read ~10 N/cm³ below the scout ...
    assert -SOILS["chrono_twin"].k_c_npm_n1 * (1 / b_t - 1 / b_s) / 1e6 > 9.0
    # ... while at the bound a wheel's footprint (b ~ 5-10 cm) moves by < 0.03 N/cm³.
    assert bound / 0.05 / 1e6 < 0.03


@pytest.mark.parametrize("alpha", [0.0, -1.0, np.nan, np.inf])
def test_soil_from_alpha_rejects_non_positive_strength(alpha):
    with pytest.raises(ValueError, match="alpha_ncm3"):
        soil_from_alpha(alpha)


@pytest.mark.parametrize(("field", "value"), [("k_phi_npm_n2", 0.0), ("n", -1.0),
                                               ("cohesion_pa", -1.0),
                                               ("friction_angle_deg", 90.0),
                                               ("janosi_k_m", 0.0), ("grid_m", -0.01)])
def test_bekker_soil_rejects_bad_fields(field, value):
    good = dict(k_c_npm_n1=0.0, k_phi_npm_n2=1e6, n=1.0, cohesion_pa=0.0,
                friction_angle_deg=30.0, janosi_k_m=0.01)
    with pytest.raises(ValueError, match=field):
        BekkerSoil(**{**good, field: value})


def test_bekker_width_as_scm_computes_it():
    assert bekker_width_m(0.1, 0.1) == pytest.approx(0.05)  # square: half the side
    assert bekker_width_m(0.1, 1e6) == pytest.approx(0.1, rel=1e-6)  # strip: its width
    assert bekker_width_m(0.116, 0.0) == 0.0
    assert bekker_width_m(0.005, 0.01) == 0.0  # a hull under 1 cm²: no width term
    # On the twin's 3 cm node grid: a patch spans (W - 3 cm) x (L - 3 cm) between nodes; a
    # C-leg narrower than the grid covers one row of nodes, whose hull has no area.
    assert bekker_width_m(W_W, 0.10, 0.03) == pytest.approx(
        (W_W - 0.03) * 0.07 / (W_W - 0.03 + 0.07))
    assert bekker_width_m(RHEX.leg_width_m, 0.17, 0.03) == 0.0


def test_negative_bekker_modulus_bears_nothing():
    soil = soil_from_alpha(2.0, "chrono_twin")
    b0 = -soil.k_c_npm_n1 / soil.k_phi_npm_n2  # 5 cm at 2 N/cm³
    assert b0 == pytest.approx(0.1 / 2.0)
    assert bearing_limit_alpha_ncm3(b0) == pytest.approx(2.0)
    assert bearing_limit_alpha_ncm3(b0, "bekker") == 0.0
    assert plate_modulus_npm3(soil, 0.9 * b0) == 0.0
    assert plate_modulus_npm3(soil, 0.0) == soil.k_phi_npm_n2  # SCM's 1/b = 0
    assert plate_modulus_npm3(soil, 2 * b0) == pytest.approx(soil.k_phi_npm_n2 / 2)


def test_one_soil_law_for_wheels_and_legs():
    # The wheel bears on the front half of its circle's lower segment, the pivoting C-leg on
    # both halves: the same pressure law and width handling, so a wheel and a leg of one
    # radius and width, sunk alike on the default soil, bear in the ratio 1 : 2.
    soil = soil_from_alpha(1.5)
    z = 0.03
    wheel = K.wheel_bearing(soil.k_phi_npm_n2, 0.0, 1.0, R_W, W_W, 0.0, z)
    leg = c_leg_bearing_n(soil, R_W, W_W, z)
    assert wheel == pytest.approx(0.5 * leg, rel=1e-12)
    # On the twin's soil both go through SCM's width: the leg, narrower than its 3 cm grid,
    # bears with k_phi; the wheel's footprint loses k_c/b.
    twin = soil_from_alpha(1.5, "chrono_twin")
    assert c_leg_bearing_n(twin, RHEX.leg_radius_m, RHEX.leg_width_m, z) == pytest.approx(
        c_leg_bearing_n(soil, RHEX.leg_radius_m, RHEX.leg_width_m, z), rel=1e-12)
    assert K.wheel_bearing(twin.k_phi_npm_n2, twin.k_c_npm_n1, 1.0, R_W, W_W, 0.03, z) == 0.0


# ------------------------------------------------------------------ wheel


def _reference_rim(soil, radius, width, theta1, slip):
    """Wong–Reece resultants by adaptive quadrature (the stresses written out again)."""
    b = bekker_width_m(width, radius * math.sin(theta1), soil.grid_m)
    k = plate_modulus_npm3(soil, b)
    theta_m = (WONG_REECE_C1 + WONG_REECE_C2 * slip) * theta1

    def sigma(t):
        ref = t if t >= theta_m else theta1 - t / theta_m * (theta1 - theta_m)
        return k * radius * max(math.cos(ref) - math.cos(theta1), 0.0)

    def tau(t):
        j = radius * ((theta1 - t) - (1 - slip) * (math.sin(theta1) - math.sin(t)))
        return (soil.cohesion_pa + sigma(t) * soil.tan_phi) * (1 - math.exp(-j / soil.janosi_k_m))

    def integral(f):
        return sum(quad(f, lo, hi, epsabs=1e-12, epsrel=1e-12, limit=200)[0]
                   for lo, hi in ((0.0, theta_m), (theta_m, theta1)))

    fz = radius * width * integral(lambda t: sigma(t) * math.cos(t) + tau(t) * math.sin(t))
    fx = radius * width * integral(lambda t: tau(t) * math.cos(t) - sigma(t) * math.sin(t))
    return fz, fx, radius * radius * width * integral(tau)


@pytest.mark.parametrize(("alpha", "z_over_r", "slip", "soil"), [
    (5.0, 0.05, 0.1, "bekker"), (2.6, 0.3, 0.3, "chrono_twin"), (20.0, 0.01, 0.9, "bekker"),
    (1.6, 0.9, 0.5, "chrono_twin")])
def test_wong_reece_rim_forces_match_adaptive_quadrature(alpha, z_over_r, slip, soil):
    ground = soil_from_alpha(alpha, soil)
    got = rim_forces(ground, R_W, W_W, z_over_r * R_W, slip)
    ref = _reference_rim(ground, R_W, W_W, math.acos(1 - z_over_r), slip)
    scale = max(abs(ref[0]), 1.0)
    for value, expected in zip(got, ref):
        assert value == pytest.approx(expected, abs=1e-6 * scale)


def test_wong_reece_drawbar_peaks_below_the_threshold_on_deep_sinkage():
    # Why the truth's wheel is Bekker's method: sunk to z/R = 0.5, Wong–Reece's drawbar
    # pull peaks at a moderate slip and falls beyond, so its steady slip jumps from that
    # peak to a spin-out instead of approaching 95 %.
    soil = soil_from_alpha(0.3)
    slips = np.linspace(0.0, 0.95, 20)
    pull = [rim_forces(soil, R_W, W_W, 0.5 * R_W, s).drawbar_n for s in slips]
    peak = int(np.argmax(pull))
    assert 0 < peak < len(slips) - 1 and slips[peak] < 0.5
    assert pull[-1] < pull[peak]


def _towed_sinkage(k_c, n, load):
    """Full-integral sinkage of a towed rigid rim with Bekker's fixed b = width and only
    normal stresses on the front arc (c1 = c2 = 0, no shear): Bekker's own setting."""
    soil = BekkerSoil(k_c_npm_n1=k_c, k_phi_npm_n2=3e6, n=n, cohesion_pa=0.0,
                      friction_angle_deg=0.0, janosi_k_m=0.01)
    return brentq(lambda z: rim_forces(soil, R_W, W_W, z, 0.0, c1=0.0, c2=0.0,
                                       bekker_b_m=W_W).vertical_n - load, 1e-9, R_W, xtol=1e-15)


@pytest.mark.parametrize("k_c", [0.0, 2e4, -1e5])
@pytest.mark.parametrize("z_over_d", [0.002, 0.01, 0.05])
def test_closed_form_matches_full_integral_at_small_sinkage(k_c, z_over_d):
    # n = 1: the closed form is exact for a parabolic rim; the circle is deeper than its
    # osculating parabola by ~x⁴/(8R³), so the integral bears ~z/(5D) more and sinks less
    # by that fraction: tolerance z/(4D).
    d = 2 * R_W
    k = k_c / W_W + 3e6
    load = (2.0 / 3.0) * k * W_W * math.sqrt(d) * (z_over_d * d) ** 1.5
    closed = wheel_static_sinkage_m(load, W_W, d, k_c, 3e6, 1.0)
    assert closed == pytest.approx(z_over_d * d, rel=1e-12)
    full = _towed_sinkage(k_c, 1.0, load)
    assert abs(closed / full - 1) <= 0.25 * z_over_d


@pytest.mark.parametrize("z_over_d", [0.002, 0.01, 0.05])
def test_bekker_method_bearing_is_the_closed_form_at_small_sinkage(z_over_d):
    # The truth's wheel carries its load on the front half of the circle's segment:
    # Bekker's own integral, so his closed form holds to the same z/(4D).
    d = 2 * R_W
    soil = soil_from_alpha(3.0)
    load = (2.0 / 3.0) * soil.k_phi_npm_n2 * W_W * math.sqrt(d) * (z_over_d * d) ** 1.5
    z = brentq(lambda x: K.wheel_bearing(soil.k_phi_npm_n2, 0.0, 1.0, R_W, W_W, 0.0, x)
               - load, 1e-9, R_W, xtol=1e-15)
    assert abs(z_over_d * d / z - 1) <= 0.25 * z_over_d


@pytest.mark.parametrize("n", [0.8, 1.2])
def test_closed_form_for_other_exponents_carries_bekkers_approximation(n):
    # For n != 1 Bekker replaced the exact small-sinkage coefficient B(n+1, 1/2)/2 by
    # (3 - n)/3: the integral follows the exact law to ~z/(3D), the closed form differs
    # from it by that coefficient's ratio (~3 % here).
    d, z = 2 * R_W, 0.005 * 2 * R_W
    exact_coef = beta(n + 1, 0.5) / 2
    load = exact_coef * 3e6 * W_W * math.sqrt(d) * z ** (n + 0.5)
    full = _towed_sinkage(0.0, n, load)
    assert abs(z / full - 1) <= 0.005 / 3
    closed = wheel_static_sinkage_m(load, W_W, d, 0.0, 3e6, n)
    bekker_offset = (exact_coef / ((3 - n) / 3)) ** (1 / (n + 0.5)) - 1
    assert closed / full - 1 == pytest.approx(bekker_offset, abs=0.005 / 3)
    assert abs(bekker_offset) > 0.02


def test_closed_form_without_bearing_and_bad_input():
    assert wheel_static_sinkage_m(100.0, 0.05, 0.3, -1e5, 1e6, 1.0) == math.inf
    assert wheel_static_sinkage_m(0.0, 0.05, 0.3, -1e5, 1e6, 1.0) == 0.0
    with pytest.raises(ValueError, match="load_n"):
        wheel_static_sinkage_m(-1.0, 0.1, 0.3, 0.0, 1e6, 1.0)
    with pytest.raises(ValueError, match="n must"):
        wheel_static_sinkage_m(1.0, 0.1, 0.3, 0.0, 1e6, 3.0)


def _bekker_method(soil, load, z, slip):
    """Bekker's method written out again: (bearing [N], drawbar pull [N], torque [N m]) of
    the rim at sinkage z carrying ``load`` (no belly) at ``slip``."""
    length = math.sqrt(2 * R_W * z - z * z)
    k = soil.k_phi_npm_n2
    bearing = W_W * k * quad(lambda x: z - R_W + math.sqrt(R_W * R_W - x * x), 0.0, length,
                             epsabs=1e-14)[0]
    x = slip * length / soil.janosi_k_m
    thrust = (soil.cohesion_pa * W_W * length + load * soil.tan_phi) * (
        1 - (1 - math.exp(-x)) / x if x > 0 else 0.0)
    return bearing, thrust - W_W * k * z * z / 2, R_W * thrust


@pytest.mark.parametrize(("alpha", "resistance"), [(0.5, 0.0), (3.0, 0.0), (8.0, 40.0)])
def test_steady_state_carries_the_load_and_balances_the_drawbar(alpha, resistance):
    soil = soil_from_alpha(alpha)
    load = wheel_load(60.0)
    ss = wheel_steady_state(soil, R_W, W_W, load, resistance_n=resistance)
    assert not ss.immobilised and 0.0 < ss.slip < MAX_SLIP and ss.belly_n == 0.0
    bearing, pull, torque = _bekker_method(soil, load, ss.sinkage_m, ss.slip)
    assert bearing == pytest.approx(load, rel=1e-9)
    assert pull == pytest.approx(resistance, abs=1e-6 * load)
    assert ss.drawbar_n == pytest.approx(pull, abs=1e-6 * load)
    assert ss.torque_nm == pytest.approx(torque, rel=1e-9)


def test_slip_rises_continuously_to_the_threshold():
    # On ever softer ground the balancing slip rises without a jump and the wheel is
    # immobilised where it would pass the paper's 95 %: a fine scan sees slips up to within
    # a few per cent of it, and none above.
    load = wheel_load(60.0)
    alpha = np.geomspace(0.08, 0.3, 300)[::-1]
    states = [wheel_steady_state(soil_from_alpha(a), R_W, W_W, load, belly=WHEELED.belly())
              for a in alpha]
    slips = np.array([s.slip for s in states if not s.immobilised])
    first_stuck = next(i for i, s in enumerate(states) if s.immobilised)
    assert all(s.immobilised for s in states[first_stuck:])
    assert np.all(np.diff(slips) > 0)
    assert 0.85 < slips.max() < MAX_SLIP
    assert np.max(np.diff(slips)) < 0.1


def test_belly_takes_load_only_past_its_clearance_and_drags_it():
    load = wheel_load(0.0)
    belly = WHEELED.belly()
    firm = wheel_steady_state(soil_from_alpha(1.0), R_W, W_W, load, belly=belly)
    assert firm.belly_n == 0.0 and firm.sinkage_m < belly.clearance_m
    soft = wheel_steady_state(soil_from_alpha(0.046), R_W, W_W, load, belly=belly)
    assert soft.sinkage_m > belly.clearance_m and 0.0 < soft.belly_n < load
    k_b = float(belly.modulus_npm3(soil_from_alpha(0.046)))
    assert soft.belly_n == pytest.approx(
        k_b * belly.area_m2 * (soft.sinkage_m - belly.clearance_m), rel=1e-9)
    without = wheel_steady_state(soil_from_alpha(0.046), R_W, W_W, load)
    assert soft.slip > without.slip or without.immobilised


def test_grade_raises_slip_and_the_power_limited_drive_slows_the_rim():
    soil = soil_from_alpha(8.0)
    load = wheel_load(60.0)
    flat = wheel_steady_state(soil, R_W, W_W, load)
    uphill = wheel_steady_state(soil, R_W, W_W, load, resistance_n=0.15 * load)
    assert uphill.slip > flat.slip and uphill.torque_nm > flat.torque_nm
    # At a limit below the balance torque the rim turns at limit / torque of its command.
    limit = 0.8 * uphill.torque_nm
    limited = wheel_steady_state(soil, R_W, W_W, load, resistance_n=0.15 * load,
                                 torque_limit_nm=limit)
    assert not limited.immobilised and limited.torque_nm == limit
    assert 1 - limited.slip == pytest.approx((1 - uphill.slip) * 0.8, rel=1e-9)
    stalled = wheel_steady_state(soil, R_W, W_W, load, resistance_n=0.15 * load,
                                 torque_limit_nm=0.04 * uphill.torque_nm)
    assert stalled.immobilised and stalled.reason == "torque"
    too_steep = wheel_steady_state(soil, R_W, W_W, load, resistance_n=load)
    assert too_steep.immobilised and too_steep.reason == "drawbar"


def test_wheel_without_bearing_sinks_to_its_axle():
    belly = WHEELED.belly()
    ss = wheel_steady_state(soil_from_alpha(0.01), R_W, W_W, wheel_load(60.0), belly=belly)
    assert ss.immobilised and ss.reason == "bearing" and ss.sinkage_m == R_W
    # On the twin's soil the footprint's k_c/b leaves no bearing below ~1.5 N/cm³.
    twin = wheel_steady_state(soil_from_alpha(1.2, "chrono_twin"), R_W, W_W,
                              wheel_load(0.0), belly=belly)
    assert twin.immobilised


# ------------------------------------------------------------------ legs


def test_c_leg_contact_length():
    r = RHEX.leg_radius_m
    assert c_leg_contact_length_m(r, 0.0) == 0.0
    assert c_leg_contact_length_m(r, r) == pytest.approx(2 * r)
    assert c_leg_contact_length_m(r, 3 * r) == pytest.approx(2 * r)
    assert c_leg_contact_length_m(r, 0.01) == pytest.approx(2 * math.sqrt(0.01 * (2 * r - 0.01)))


def test_c_leg_bearing_is_the_circle_segment_and_inverts_the_sinkage():
    soil = soil_from_alpha(np.array([0.3, 1.0, 5.0]))
    r, w = RHEX.leg_radius_m, RHEX.leg_width_m
    z = c_leg_sinkage_m(300.0, soil, r, w)
    assert np.all(np.diff(z) < 0)
    np.testing.assert_allclose(c_leg_bearing_n(soil, r, w, z), 300.0, rtol=1e-9)
    for depth in (0.02, r, 1.3 * r):
        # n = 1: F = k_phi W A(z), A the submerged part of the circle's lower half.
        area = 0.5 * math.pi * r * r + 2 * r * (depth - r) if depth > r else (
            r * r * math.acos(1 - depth / r) - (r - depth) * math.sqrt(2 * r * depth - depth ** 2))
        assert c_leg_bearing_n(soil_from_alpha(2.0), r, w, depth) == pytest.approx(
            2.0e6 * w * area, rel=1e-9)


def test_stride_is_the_chord_of_the_leg_circle_at_the_resting_hip_height():
    r, h = RHEX.leg_radius_m, RHEX.resting_hip_height_m
    assert h == pytest.approx(0.5 * RHEX.body_thickness_m)
    # The hip rests below the circle's centre: the full stride 2R.
    assert stride_fraction(0.0, r, h) == 1.0 and stride_fraction(r - h, r, h) == 1.0
    z = np.array([0.04, 0.07, 0.1])
    u = (h + z - r) / r
    np.testing.assert_allclose(stride_fraction(z, r, h), np.sqrt(1 - u * u), rtol=1e-12)
    # The circle's top at the resting hip height: no stride.
    assert stride_fraction(2 * r - h, r, h) == 0.0


@pytest.mark.parametrize("payload", [0.0, 40.0, 100.0])
def test_rhex_critical_strength_comes_from_the_one_geometry(payload):
    # Bearing, stride and immobilisation from the leg's circle alone: the middle leg (half
    # the weight) sinks until its circle's chord at the resting hip height leaves 5 % of the
    # stride, u = sqrt(1 - 0.05²); the strength at which its segment then bears half the
    # weight is α*, written out here without the package's kernels.
    r, w, h = RHEX.leg_radius_m, RHEX.leg_width_m, RHEX.resting_hip_height_m
    z = r * (1 + math.sqrt(1 - (1 - MAX_SLIP) ** 2)) - h
    area = 0.5 * math.pi * r * r + 2 * r * (z - r)  # z > R here
    alpha = 0.5 * (RHEX.mass_kg + payload) * G_MPS2 / (w * area) / 1e6
    assert make_vehicle("rhex", payload).critical_alpha_ncm3() == pytest.approx(alpha, rel=0.005)


def test_tripod_middle_leg_carries_half_and_strands_first():
    weight = (RHEX.mass_kg + 60.0) * G_MPS2
    kw = dict(leg_radius_m=RHEX.leg_radius_m, leg_width_m=RHEX.leg_width_m,
              hip_height_m=RHEX.resting_hip_height_m)
    firm = tripod_stance([5.0, 5.0, 5.0], weight, **kw)
    assert not firm.immobilised and firm.shear_slip == 0.0
    assert firm.sinkage_m[1] > firm.sinkage_m[0] == pytest.approx(firm.sinkage_m[2])
    assert firm.stride_fraction == pytest.approx(
        stride_fraction(firm.sinkage_m[1], RHEX.leg_radius_m, RHEX.resting_hip_height_m))
    assert firm.slip == pytest.approx(1 - firm.stride_fraction)
    # Soft ground under the middle leg only strands the stance; under an outer leg (a
    # quarter of the load) the same ground is crossed.
    assert tripod_stance([5.0, 0.8, 5.0], weight, **kw).reason == "high_centred"
    assert not tripod_stance([0.8, 5.0, 5.0], weight, **kw).immobilised
    uphill = tripod_stance([5.0, 5.0, 5.0], weight, resistance_n=0.1 * weight, **kw)
    assert 0.0 < uphill.shear_slip < 1.0 and uphill.slip > firm.slip
    assert tripod_stance([5.0, 5.0, 5.0], weight, resistance_n=weight, **kw).reason == "thrust"
    with pytest.raises(ValueError, match="alpha_ncm3"):
        tripod_stance([5.0, 5.0], weight, **kw)


def test_lab_rhex_truth_meets_the_papers_lab_numbers():
    # Validation, nothing fitted: the truth at the lab prototype's size (0.4 kg, 8 cm legs
    # 1.1 cm wide, 1 Hz) stops near the paper's α* ~ 0.05 N/cm³, walks at >= 90 % of
    # 0.16 m/s from 0.1 N/cm³, and a heavier robot needs stronger ground (0.3 -> 0.7 kg).
    lab = make_vehicle("rhex_lab", 0.0)
    assert lab.nominal_speed_mps == pytest.approx(0.16)
    assert lab.critical_alpha_ncm3() == pytest.approx(0.05, rel=0.1)
    assert lab.steady_state([0.1]).slip[0] < 0.1
    light = make_vehicle("rhex_lab", 0.0, mass_kg=0.3).critical_alpha_ncm3()
    heavy = make_vehicle("rhex_lab", 0.0, mass_kg=0.7).critical_alpha_ncm3()
    assert light < lab.critical_alpha_ncm3() < heavy


# ------------------------------------------------------------------ vehicles


def test_contact_offsets_lie_on_the_rover():
    wheeled, rhex = make_vehicle("wheeled"), make_vehicle("rhex")
    assert wheeled.contact_offsets_m.shape == (4, 2) and rhex.contact_offsets_m.shape == (6, 2)
    assert np.all(np.abs(wheeled.contact_offsets_m) <= [0.5, 0.3])
    assert np.all(np.abs(rhex.contact_offsets_m[:, 0]) <= 0.27)
    assert np.all(np.abs(rhex.contact_offsets_m[:, 1]) > 0.195)  # legs outside the body
    assert rhex.nominal_speed_mps == pytest.approx(0.35)


@pytest.mark.parametrize("soil", ["bekker", "chrono_twin"])
@pytest.mark.parametrize("alpha", [0.14, 0.3, 1.0, 2.6, 6.0, 80.0])
def test_wheeled_tables_match_the_direct_solution(alpha, soil):
    vehicle = make_vehicle("wheeled", 60.0, soil=soil)
    table = vehicle.steady_state(alpha)
    direct = wheel_steady_state(soil_from_alpha(alpha, soil), R_W, W_W, vehicle.wheel_load_n,
                                torque_limit_nm=WHEELED.torque_limit_nm,
                                belly=WHEELED.belly())
    assert table.immobilised[0] == direct.immobilised
    assert table.slip[0] == pytest.approx(direct.slip, abs=0.01)
    assert table.sinkage_m[0, 0] == pytest.approx(direct.sinkage_m, rel=0.01)
    if not direct.immobilised:
        assert table.torque_nm[0] == pytest.approx(direct.torque_nm, rel=0.01)


@pytest.mark.parametrize(("soil", "lo", "hi"), [("bekker", 0.05, 0.5),
                                                ("chrono_twin", 1.0, 3.0)])
def test_wheeled_table_critical_strength_matches_the_direct_solution(soil, lo, hi):
    # The tables' log-α step is 4.3 %: the immobilisation boundary is resolved to that.
    vehicle = make_vehicle("wheeled", 60.0, soil=soil)

    def stuck(alpha):
        return wheel_steady_state(soil_from_alpha(alpha, soil), R_W, W_W,
                                  vehicle.wheel_load_n, torque_limit_nm=WHEELED.torque_limit_nm,
                                  belly=WHEELED.belly()).immobilised

    assert stuck(lo) and not stuck(hi)
    while hi / lo > 1.002:
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if stuck(mid) else (lo, mid)
    assert vehicle.critical_alpha_ncm3() == pytest.approx(hi, rel=0.045)


@pytest.mark.parametrize("name", ["wheeled", "rhex"])
@pytest.mark.parametrize("alpha", [0.5, 1.5, 3.0, 10.0])
def test_advance_on_uniform_ground_is_the_steady_state(name, alpha):
    vehicle = make_vehicle(name, 40.0)
    ground = np.full(vehicle.n_contacts, alpha)
    ss = vehicle.steady_state(alpha)
    res = vehicle.advance(vehicle.initial_state(ground), ground, 0.2, 0.1)
    assert res.immobilised == ss.immobilised[0]
    assert res.slip == pytest.approx(ss.slip[0], abs=1e-9)
    np.testing.assert_allclose(res.sinkage_m, ss.sinkage_m[0], rtol=1e-6, atol=1e-9)
    assert res.speed_mps == pytest.approx(0.2 * (1 - ss.slip[0]))


def test_leg_sinkage_relaxes_over_one_foothold_spacing():
    vehicle = make_vehicle("rhex", 40.0)
    soft, firm = np.full(6, 1.5), np.full(6, 6.0)
    z_firm, z_soft = vehicle.initial_state(firm), vehicle.initial_state(soft)
    travel = 0.35 * 0.2
    res = vehicle.advance(z_firm, soft, 0.35, 0.2)
    expected = z_soft + (z_firm - z_soft) * math.exp(-travel / (4 * RHEX.leg_radius_m))
    np.testing.assert_allclose(res.sinkage_m, expected, rtol=1e-9)
    parked = vehicle.advance(z_firm, soft, 0.0, 10.0)
    np.testing.assert_allclose(parked.sinkage_m, z_firm, rtol=1e-12)


def test_wheel_leaving_a_rut_needs_a_few_contact_lengths():
    vehicle = make_vehicle("wheeled", 60.0)
    soft, firm = np.full(4, 0.15), np.full(4, 10.0)
    state = vehicle.initial_state(soft)
    deep_slip, firm_slip = vehicle.steady_state([0.15, 10.0]).slip
    assert deep_slip > firm_slip + 0.1
    first = vehicle.advance(state, firm, 0.5, 0.02)  # 1 cm of rolling out of the rut
    assert first.slip > 0.5 * (deep_slip + firm_slip)
    for _ in range(100):  # 1 m: several contact lengths
        state = vehicle.advance(state, firm, 0.5, 0.02).sinkage_m
    np.testing.assert_allclose(state, vehicle.initial_state(firm), rtol=1e-3)


def test_mixed_ground_slip_lies_between_the_uniform_slips():
    vehicle = make_vehicle("wheeled", 60.0)
    a, b = 0.15, 8.0
    mixed = np.array([a, a, b, b])  # front wheels on the softer ground
    res = vehicle.advance(vehicle.initial_state(mixed), mixed, 0.5, 0.1)
    slip_a, slip_b = vehicle.steady_state([a, b]).slip
    assert slip_b < res.slip < slip_a


def test_one_wheel_without_bearing_strands_the_rover():
    # Sunk to the axle with its belly share on the soil, the wheel still cannot carry its
    # quarter of 110 kg below ~0.035 N/cm³ (the tables start at 0.02).
    vehicle = make_vehicle("wheeled", 60.0)
    ground = np.array([10.0, 10.0, 10.0, 0.01])
    res = vehicle.advance(vehicle.initial_state(ground), ground, 0.5, 0.1)
    assert res.immobilised and res.reason == "bearing" and res.speed_mps == 0.0


@pytest.mark.parametrize("name", ["wheeled", "rhex"])
def test_grade_slows_and_finally_stops_the_rover(name):
    vehicle = make_vehicle(name, 40.0)
    ground = np.full(vehicle.n_contacts, 6.0)
    state = vehicle.initial_state(ground)
    slips = [vehicle.advance(state, ground, 0.2, 0.1, grade_rad=math.radians(d)).slip
             for d in (0, 5, 10)]
    assert slips[0] < slips[1] < slips[2]
    steep = vehicle.advance(state, ground, 0.2, 0.1, grade_rad=math.radians(40))
    assert steep.immobilised


@pytest.mark.parametrize(("kwargs", "match"), [
    (dict(alpha_ncm3=np.full(3, 1.0)), "alpha_ncm3"),
    (dict(alpha_ncm3=np.array([1.0, np.nan, 1.0, 1.0])), "NaN"),
    (dict(state=np.zeros(5)), "state"),
    (dict(command_speed_mps=-0.1), "command_speed_mps"),
    (dict(command_speed_mps=0.6), "command_speed_mps"),
    (dict(dt_s=-1.0), "dt_s"),
    (dict(grade_rad=2.0), "grade_rad"),
])
def test_advance_rejects_bad_input(kwargs, match):
    vehicle = make_vehicle("wheeled")
    args = dict(state=np.zeros(4), alpha_ncm3=np.full(4, 1.0), command_speed_mps=0.3,
                dt_s=0.1)
    with pytest.raises(ValueError, match=match):
        vehicle.advance(**{**args, **kwargs})


@pytest.mark.parametrize("name", ["wheeled", "rhex"])
def test_vehicles_pickle_for_worker_processes(name):
    vehicle = make_vehicle(name, 40.0, soil="chrono_twin")
    copy = pickle.loads(pickle.dumps(vehicle))
    ground = np.full(vehicle.n_contacts, 2.7)
    state = vehicle.initial_state(ground)
    a, b = copy.advance(state, ground, 0.2, 0.1), vehicle.advance(state, ground, 0.2, 0.1)
    assert (a.speed_mps, a.slip, a.reason) == (b.speed_mps, b.slip, b.reason)
    np.testing.assert_array_equal(a.sinkage_m, b.sinkage_m)
    assert repr(copy) == repr(vehicle) and copy.soil == "chrono_twin"


def test_make_vehicle_overrides_and_errors():
    wide = make_vehicle("wheeled", 60.0, wheel_width_m=0.2)
    assert wide.hardware.wheel_width_m == 0.2
    assert wide.critical_alpha_ncm3() < make_vehicle("wheeled", 60.0).critical_alpha_ncm3()
    with pytest.raises(ValueError, match="allowed: rhex_lab, rhex, wheeled"):
        make_vehicle("tank")
    with pytest.raises(ValueError, match="wheel_radius_m"):
        make_vehicle("wheeled", leg_radius_m=0.1)
    with pytest.raises(ValueError, match="payload_kg"):
        make_vehicle("rhex", -1.0)
    with pytest.raises(ValueError, match="unknown soil 'sand'"):
        make_vehicle("rhex", 0.0, soil="sand")


# ------------------------------------------------------------------ payload and the paper


@pytest.mark.parametrize("name", ["wheeled", "rhex"])
@pytest.mark.parametrize("soil", ["bekker", "chrono_twin"])
def test_critical_strength_and_ames_share_grow_with_payload(name, soil):
    payloads = [0.0, 20.0, 40.0, 60.0, 80.0, 100.0]
    vehicles = [make_vehicle(name, p, soil=soil) for p in payloads]
    critical = np.array([v.critical_alpha_ncm3() for v in vehicles])
    share = np.array([v.steady_state(AMES).immobilised.mean() for v in vehicles])
    assert np.all(np.diff(critical) > 0) and np.all(np.diff(share) >= 0)
    if soil == "bekker":
        # Every term of the default soil scales with the load: α* grows with the total mass.
        assert critical[-1] / critical[0] > 1.5
    elif name == "wheeled":
        # The twin's k_c: no wheel bearing below ~2 N/cm³ at any load; payload moves α* by
        # ~10 % only.
        assert critical[0] > 1.9 and critical[-1] / critical[0] < 1.2


def _chrono_line(x):
    # The twin's row y = 1-2 m, each cell 3 m long: the Ames row whose strength decreases
    # along x, tamped 4.93 -> raked 1.04 -> sifted 0.30, 0.28 (paper Fig. 4C-D).
    row = AMES[1]
    return row[np.clip((np.asarray(x) // 3.0).astype(int), 0, row.size - 1)]


def test_chrono_twin_rhex_with_80kg_is_stranded_in_raked_ground():
    run = drive_straight(make_vehicle("rhex", 80.0), _chrono_line, 1.0, 12.0)
    assert run.stuck_x_m is not None and 3.0 <= run.stuck_x_m < 6.0
    assert run.speed_mps[run.x_m < 2.5].min() > 0.3  # at full stride on the tamped ground


def test_chrono_twin_rhex_with_40kg_crosses_raked_and_stalls_in_sifted_ground():
    run = drive_straight(make_vehicle("rhex", 40.0), _chrono_line, 1.0, 12.0)
    assert run.stuck_x_m is not None and 6.0 - RHEX.body_length_m / 2 <= run.stuck_x_m < 9.0
    raked = (run.x_m > 3.5) & (run.x_m < 5.5)
    assert raked.any() and not run.immobilised[raked].any()
    assert run.speed_mps[raked].max() < run.speed_mps[run.x_m < 2.5].min()  # slower there


def test_white_sands_loosest_sand_strands_and_the_interdune_carries_the_wheeled_rover():
    field = make_scenario("white_sands", rng=0)
    alpha = field.alpha_ncm3.ravel()
    vehicle = make_vehicle("wheeled", 60.0)
    stuck = vehicle.steady_state(alpha).immobilised
    assert stuck[alpha < 0.9 * vehicle.critical_alpha_ncm3()].all()
    assert 0.01 < stuck.mean() < 0.5
    assert not stuck[alpha > 1.0].any()


# ------------------------------------------------------------------ properties


@FAST
@given(strengths, strengths, st.sampled_from(PAYLOADS), st.sampled_from(PAYLOADS))
def test_rhex_slip_and_sinkage_grow_as_strength_falls_and_load_rises(a1, a2, p1, p2):
    (a_lo, a_hi), (p_lo, p_hi) = sorted((a1, a2)), sorted((p1, p2))
    light, heavy = make_vehicle("rhex", p_lo), make_vehicle("rhex", p_hi)
    soft, firm = light.steady_state([a_lo]), light.steady_state([a_hi])
    assert soft.slip[0] >= firm.slip[0]
    assert np.all(soft.sinkage_m >= firm.sinkage_m)
    loaded = heavy.steady_state([a_lo])
    assert loaded.slip[0] >= soft.slip[0]
    assert np.all(loaded.sinkage_m >= soft.sinkage_m)


@FAST
@given(strengths, strengths, st.sampled_from(PAYLOADS), st.sampled_from(PAYLOADS))
def test_wheeled_slip_sinkage_torque_and_immobilisation_grow_as_strength_falls_and_load_rises(
        a1, a2, p1, p2):
    (a_lo, a_hi), (p_lo, p_hi) = sorted((a1, a2)), sorted((p1, p2))
    light, heavy = make_vehicle("wheeled", p_lo), make_vehicle("wheeled", p_hi)
    soft, firm = light.steady_state([a_lo]), light.steady_state([a_hi])
    assert soft.sinkage_m[0, 0] >= firm.sinkage_m[0, 0]
    assert soft.slip[0] >= firm.slip[0] - 1e-9
    assert soft.immobilised[0] or not firm.immobilised[0]
    if not soft.immobilised[0]:
        assert soft.torque_nm[0] >= firm.torque_nm[0] - 1e-9
    loaded = heavy.steady_state([a_lo])
    assert loaded.sinkage_m[0, 0] >= soft.sinkage_m[0, 0]
    assert loaded.immobilised[0] or not soft.immobilised[0]
    if not loaded.immobilised[0]:
        assert loaded.torque_nm[0] >= soft.torque_nm[0] - 1e-9


# ------------------------------------------------------------------ isolation


def test_truth_imports_neither_the_risk_models_nor_the_env_nor_the_planners():
    package = Path(__file__).parents[2] / "lsrc_env" / "terramechanics"
    forbidden = ("lsrc_env.risk", "lsrc_env.env", "lsrc_env.planning", "lsrc_env.terrain")
    for path in package.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            for name in names:
                assert not name.startswith(forbidden), f"{path.name} imports {name}"


@settings(max_examples=40, deadline=None)
@given(ny=st.integers(2, 9), nx=st.integers(2, 9), res=st.sampled_from([0.05, 0.1, 0.25]),
       seed=st.integers(0, 2**16))
def test_the_truths_grade_is_numpys_gradient_at_the_rovers_cell(ny, nx, res, seed):
    """The env's truth takes the surface gradient at the rover's cell only (no whole-grid
    gradient held: 244 MiB at 1 km); it is np.gradient's value there to the bit, the
    one-sided difference on the first and last cells."""
    from lsrc_env.env.truth import _central_difference

    z = np.random.default_rng(seed).normal(size=(ny, nx)).cumsum(axis=0)
    gy, gx = np.gradient(z, res)
    for iy in range(ny):
        for ix in range(nx):
            assert _central_difference(z, iy, ix, 1, nx, res) == gx[iy, ix]
            assert _central_difference(z, iy, ix, 0, ny, res) == gy[iy, ix]
