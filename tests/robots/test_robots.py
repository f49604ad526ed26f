"""Robots: one record each, its hardware facts once, its two physics built from them."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from lsrc_env.errors import MAX_PAYLOAD_KG, check_payload_kg
from lsrc_env.robots import ROBOTS, Robot, get_robot, get_rover, make_vehicle, register_robot

#: Facts a robot's risk model and truth vehicle share, by their field names in each.
SHARED = ("mass_kg", "chassis_mass_kg", "leg_radius_m", "leg_width_m", "wheel_radius_m",
          "wheel_width_m", "gait_frequency_hz", "nominal_speed_mps", "torque_limit_nm")


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_both_physics_share_the_robots_facts_and_build_for_every_payload(name):
    robot = get_robot(name)
    model, truth = dataclasses.asdict(robot.risk_params), dataclasses.asdict(robot.hardware)
    shared = [k for k in SHARED if k in model and k in truth]
    assert len(shared) >= 3, (name, shared)
    for key in shared:
        assert model[key] == truth[key], (name, key)
    crit_model, crit_truth = [], []
    for payload in (0.0, 20.0, 60.0, 100.0):
        rover, vehicle = robot.risk_model(payload), robot.truth_vehicle(payload)
        assert rover.payload_kg == vehicle.payload_kg == payload
        assert rover.nominal_speed_mps == pytest.approx(vehicle.nominal_speed_mps, rel=0.2)
        crit_model.append(rover.critical_alpha_ncm3)
        crit_truth.append(vehicle.critical_alpha_ncm3())
    # Heavier is never easier, in either physics.
    assert np.all(np.diff(crit_model) >= 0) and np.all(np.diff(crit_truth) >= 0), name


def test_the_registry_names_what_it_holds_and_refuses_a_second_robot_of_a_name():
    with pytest.raises(ValueError, match="unknown robot 'tank'; allowed: " + ", ".join(ROBOTS)):
        get_robot("tank")
    wheeled = get_robot("wheeled")
    assert register_robot(wheeled) is wheeled  # the same robot again: a no-op
    other = dataclasses.replace(wheeled, summary="another wheeled rover")
    with pytest.raises(ValueError, match="a robot named 'wheeled' is already registered"):
        register_robot(other)
    with pytest.raises(TypeError, match="register_robot takes a Robot"):
        register_robot("wheeled")
    assert isinstance(wheeled, Robot)


def test_overrides_are_checked_against_each_physics_fields():
    wide = get_rover("wheeled", 60.0, wheel_width_m=0.2)
    assert wide.params.wheel_width_m == 0.2
    assert wide.critical_alpha_ncm3 < get_rover("wheeled", 60.0).critical_alpha_ncm3
    with pytest.raises(ValueError, match=r"unknown parameter\(s\) \['leg_radius_m'\] for rover "
                                         r"'wheeled'; allowed: chassis_mass_kg"):
        get_rover("wheeled", leg_radius_m=0.1)
    with pytest.raises(ValueError, match=r"unknown hardware field\(s\) \['wheel_radius_m'\]"):
        make_vehicle("rhex", wheel_radius_m=0.1)


@pytest.mark.parametrize("bad", [-1.0, math.nan, math.inf, True, "20", MAX_PAYLOAD_KG + 1])
def test_one_payload_check_serves_the_robot_and_both_physics(bad):
    with pytest.raises(ValueError, match="payload_kg must be") as err:
        check_payload_kg(bad)
    for build in (lambda: get_rover("rhex", bad), lambda: make_vehicle("rhex", bad),
                  lambda: get_robot("rhex").risk_model_class(get_robot("rhex").risk_params,
                                                             bad)):
        with pytest.raises(ValueError) as again:
            build()
        assert str(again.value) == str(err.value)
    assert check_payload_kg(np.float64(20.0)) == 20.0
