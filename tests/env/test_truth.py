"""The terramechanics truth inside the environment (lsrc_env.env.truth): the paper's Chrono
twin runs (Fig. 4C-E) as the env plays them, and the truth is not the planners' model on
heterogeneous ground."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from lsrc_env import scout_rover_v0
from lsrc_env.missions.scout_first import rover_run, scouted_episode
from lsrc_env.robots import get_rover, make_vehicle
from lsrc_env.sensing import apparent_alpha_ncm3
from lsrc_env.terrain.procedural import preparation_of

EAST = np.array([1.0, 0.0], dtype=np.float32)


def drive_east(config: str, rover_type: str, payload_kg: float, start_xy, end_x_m: float,
               truth: str = "terramechanics"):
    """One rover at full command east from ``start_xy`` to ``end_x_m`` (no scout walking),
    until it is immobilised or there; the env and the rover's log table."""
    overrides = {"scouts": [], "truth": {"model": truth},
                 "rovers": [{"type": rover_type, "payload_kg": payload_kg,
                             "start_xy": list(start_xy)}],
                 "science": {"targets_xy": [[end_x_m, start_xy[1]]]}}
    env = scout_rover_v0.parallel_env(config=config, overrides=overrides)
    env.reset(seed=0)
    while "rover_0" in env.agents:
        env.step({"rover_0": EAST})
    return env, env.rover_log("rover_0").table()


# ------------------------------------------------------------------ Chrono twin (Fig. 4C-E)
# The twin's row y = 3-6 m is Ames row y = 1-2 m, each cell 3 m long: tamped 4.93 (x 0-3 m)
# -> raked 1.04 (x 3-6 m) -> sifted 0.30, 0.28.
CHRONO_ROW_Y_M = 4.5


def test_chrono_twin_rhex_80kg_straight_is_immobilised_in_the_raked_cell():
    env, log = drive_east("ames_chrono", "rhex", 80.0, (1.0, CHRONO_ROW_Y_M), 11.5)
    rover = env.core.rover_state("rover_0")
    assert rover.stuck
    assert 3.0 <= log["x_m"][-1] < 6.0
    assert preparation_of(float(env.core.episode.field.alpha_at(rover.pos_m))).name == "raked"
    assert log["speed_mps"][log["x_m"] < 2.5][1:].min() > 0.25  # fast on the tamped cell


def test_chrono_twin_rhex_40kg_straight_crosses_raked_and_is_immobilised_in_sifted():
    env, log = drive_east("ames_chrono", "rhex", 40.0, (1.0, CHRONO_ROW_Y_M), 11.5)
    rover = env.core.rover_state("rover_0")
    half_body_m = 0.5 * make_vehicle("rhex", 40.0).hardware.body_length_m
    assert rover.stuck
    # Stranded once its front legs are on the sifted cell, not before.
    assert 6.0 - half_body_m <= log["x_m"][-1] < 9.0
    raked = (log["x_m"] > 3.5) & (log["x_m"] < 5.5)
    assert raked.sum() >= 5 and log["speed_mps"][raked].min() > 0.1


@pytest.fixture(scope="module")
def chrono_planned(request):
    """Fig. 4E: the scouted twin (seed ``request.param``), then the potential-field, the grid
    and the naive plan of the RHex with 80 kg from the same state: {planner: (result, agent,
    env, rover agent name)}."""
    snapshot, rover, targets, left_s = scouted_episode("ames_chrono", request.param,
                                                       progress=False)
    out = {}
    for planner in ("potential_field", "grid", "naive"):
        env = copy.deepcopy(snapshot)
        res, agent = rover_run(env, rover, planner, targets, left_s, progress=False)
        out[planner] = (res, agent, env, rover)
    return out


def _check_chrono_planned(runs) -> None:
    naive, _, naive_env, rover = runs["naive"]
    # The straight line to the first goal crosses the raked cell: stranded there.
    assert naive.stuck and naive.goals_reached == 0
    stop = naive_env.core.rover_state(rover).pos_m
    assert preparation_of(float(naive_env.core.episode.field.alpha_at(stop))).name == "raked"
    for planner in ("potential_field", "grid"):
        safe, agent, _, _ = runs[planner]
        assert not safe.stuck and safe.max_slip < 0.5
        # Every goal, unless the potential field itself stalled (its documented local
        # minima: the tamped cells read close to this model's α*, so its obstacles crowd).
        assert safe.goals_reached == safe.goals_total or (
            planner == "potential_field" and safe.plan_stalled and agent.plans[-1].stalled)


@pytest.mark.parametrize("chrono_planned", [0], indirect=True)
def test_chrono_twin_rhex_80kg_on_a_risk_aware_plan_reaches_its_goals(chrono_planned):
    _check_chrono_planned(chrono_planned)
    safe = chrono_planned["grid"][0]
    assert safe.goals_reached == safe.goals_total == 2


@pytest.mark.slow
@pytest.mark.parametrize("chrono_planned", [1, 2, 3], indirect=True)
def test_chrono_twin_planned_runs_on_more_seeds(chrono_planned):
    _check_chrono_planned(chrono_planned)


# ------------------------------------------------------------------ the truth is not the model
# Ames LHS-1 (textured 1 m cells). Wheeled, 60 kg, along the row y = 1-2 m (tamped 4.93,
# raked 1.04, sifted 0.30, 0.28): the truth carries it at slip 0.1-0.3 where RFT predicts
# 0.4-0.7. RHex, 80 kg, along y = 2-3 m (tamped 4.46, 5.75, raked 1.41): the truth crosses the
# raked cell slowly (α* 1.30), the model, on the true strength or its reading, strands it.
@pytest.mark.parametrize(("rover_type", "payload_kg", "row_y_m"), [("wheeled", 60.0, 1.5),
                                                                   ("rhex", 80.0, 2.5)])
def test_realised_motion_is_not_the_risk_models_on_heterogeneous_ground(rover_type,
                                                                        payload_kg, row_y_m):
    model = get_rover(rover_type, payload_kg)
    speeds = {}
    for truth in ("risk_model", "terramechanics"):
        env, log = drive_east("ames_lhs1", rover_type, payload_kg, (0.6, row_y_m), 3.6, truth)
        before = np.column_stack([log["x_m"][:-1], log["y_m"][:-1]])
        alpha = env.core.episode.field.alpha_at(before)
        realised = log["speed_mps"][1:] / model.nominal_speed_mps
        # The model at the true strength under the centre (what truth.model: risk_model
        # plays) and at the scout's noise-free reading of it (what a perfect scout maps).
        at_true = np.asarray(model.speed_mps(alpha)) / model.nominal_speed_mps
        at_read = np.asarray(model.speed_mps(apparent_alpha_ncm3(
            alpha, gait="crawl_n_sense"))) / model.nominal_speed_mps
        speeds[truth] = (realised, at_true, at_read, env)
    realised, at_true, _, _ = speeds["risk_model"]
    np.testing.assert_allclose(realised, at_true, atol=1e-12)  # the model's own world
    realised, at_true, at_read, env = speeds["terramechanics"]
    assert realised.size >= 10
    for predicted in (at_true, at_read):
        # Not one rounding off: a tenth of the nominal speed on average, a fifth at worst.
        assert np.abs(realised - predicted).max() > 0.2
        assert np.abs(realised - predicted).mean() > 0.1
    rover = env.core.rover_state("rover_0")
    assert not rover.stuck and rover.pos_m[0] > 3.0  # the truth carries it through
    if rover_type == "rhex":
        assert (at_read == 0).any() and (at_true == 0).any()
