"""``advance_many``: m vehicles of one kind in one compiled call, each row what ``advance``
gives to the bit (the team batch steps every field's rovers of a slot with it)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lsrc_env.robots import make_vehicle

VEHICLES = [("wheeled", 0.0, "bekker"), ("wheeled", 60.0, "bekker"),
            ("wheeled", 20.0, "chrono_twin"), ("rhex", 40.0, "bekker"),
            ("rhex", 80.0, "chrono_twin")]


def _rows(vehicle, rng, m):
    c = vehicle.n_contacts
    # Strengths from loose sand (stranding) to firm ground, sinkage carried over or fresh.
    alpha = np.exp(rng.uniform(np.log(0.01), np.log(5.0), (m, c)))
    states = np.where(rng.random((m, c)) < 0.3, 0.0, rng.uniform(0.0, 0.06, (m, c)))
    commands = rng.uniform(0.0, vehicle.nominal_speed_mps, m)
    commands[rng.random(m) < 0.1] = 0.0
    grades = rng.uniform(-0.3, 0.3, m)
    return states, alpha, commands, grades


@settings(max_examples=25, deadline=None)
@given(which=st.sampled_from(VEHICLES), seed=st.integers(0, 2**32 - 1),
       m=st.integers(1, 12), dt=st.sampled_from([0.05, 0.2, 1.0]))
def test_each_row_is_advance_to_the_bit(which, seed, m, dt):
    vehicle = make_vehicle(*which)
    states, alpha, commands, grades = _rows(vehicle, np.random.default_rng(seed), m)
    got = vehicle.advance_many(states, alpha, commands, dt, grades)
    assert len(got) == m
    for k, res in enumerate(got):
        want = vehicle.advance(states[k], alpha[k], commands[k], dt, grades[k])
        assert (res.speed_mps, res.slip, res.immobilised, res.reason) == \
            (want.speed_mps, want.slip, want.immobilised, want.reason)
        np.testing.assert_array_equal(res.sinkage_m, want.sinkage_m)
        if want.torque_nm is None:
            assert res.torque_nm is None
        else:
            np.testing.assert_array_equal(res.torque_nm, want.torque_nm)


def test_a_bad_row_raises_advances_message_and_shapes_are_named():
    vehicle = make_vehicle("wheeled", 60.0)
    states, alpha, commands, grades = _rows(vehicle, np.random.default_rng(0), 4)
    bad = alpha.copy()
    bad[2, 1] = np.nan
    with pytest.raises(ValueError, match="alpha_ncm3 contains NaN"):
        vehicle.advance_many(states, bad, commands, 0.2, grades)
    fast = commands.copy()
    fast[3] = 2 * vehicle.nominal_speed_mps
    with pytest.raises(ValueError, match=r"command_speed_mps must be in \[0, "):
        vehicle.advance_many(states, alpha, fast, 0.2, grades)
    with pytest.raises(ValueError, match=r"alpha_ncm3 must be a float64 array of shape "
                                         r"\(4, 4\), got float64 \(4, 6\)"):
        vehicle.advance_many(states, np.ones((4, 6)), commands, 0.2, grades)


def test_same_kernel_tells_vehicles_that_step_alike():
    a = make_vehicle("wheeled", 60.0)
    assert a.same_kernel(make_vehicle("wheeled", 60.0))
    assert not a.same_kernel(make_vehicle("wheeled", 20.0))
    assert not a.same_kernel(make_vehicle("wheeled", 60.0, "chrono_twin"))
    assert not a.same_kernel(make_vehicle("rhex", 60.0))
