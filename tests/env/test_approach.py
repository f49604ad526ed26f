"""Approach entries in the rovers' observations (``observation.rover_approach_m``)."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import assert_rover_entries_only_added

from lsrc_env.config import ConfigError, resolve_config
from lsrc_env.env.core import ScoutRoverCore
from lsrc_env.env.guides import GUIDE_HEAD
from lsrc_env.env.observer import APPROACH_HEAD, GUIDE_UNIT_HEAD, Observer

LIMITS = {"limits": {"max_cycles": 400}}


def _core(layout: str = "per_role", guide: bool = False, approach: float | None = 2.0):
    obs = {"layout": layout, "rover_guide": guide, "rover_approach_m": approach}
    return ScoutRoverCore("team_procedural", {"observation": obs, **LIMITS})


def _entries(core, agent, names):
    lay = core.observation_layout(agent)
    o = core.observe(agent)
    return np.array([o[lay[n]][0] for n in names])


def test_near_entries_are_a_unit_vector_far_off_and_in_proportion_near():
    core = _core()
    core.reset(seed=5)
    r = core.rover_state("rover_0")
    goal = r.goals_xy[r.goal_idx].copy()
    for offset_m, norm in ((6.0, 1.0), (3.0, 1.0), (1.5, 0.75), (0.6, 0.3)):
        r.pos_m = goal - np.array([offset_m * 0.6, offset_m * 0.8])
        near = _entries(core, "rover_0", APPROACH_HEAD)
        assert np.linalg.norm(near) == pytest.approx(norm, abs=1e-6)
        assert near == pytest.approx(np.array([0.6, 0.8]) * norm, abs=1e-6)  # toward goal
        # The diagonal-normalised goal entries say the same thing, 14 times smaller.
        goal_d = _entries(core, "rover_0", ("goal_dx", "goal_dy"))
        assert np.linalg.norm(goal_d) < 0.5 * max(norm, 0.1)


def test_guide_unit_entries_point_at_the_guide_point():
    core = _core(guide=True)
    core.reset(seed=2)
    lay = core.observation_layout("rover_0")
    assert lay.names[7:14] == [*GUIDE_HEAD, *APPROACH_HEAD, *GUIDE_UNIT_HEAD]
    o = core.observe("rover_0")
    # One guide read a step: the unit entries come from the same offset as guide_dx/dy.
    g = np.array([o[lay["guide_dx"]][0], o[lay["guide_dy"]][0]])
    u = np.array([o[lay["guide_ux"]][0], o[lay["guide_uy"]][0]])
    diag = np.hypot(*np.ptp(np.array(core.extent).reshape(2, 2), axis=1))
    ahead = max(np.linalg.norm(g) * diag, core.observer.guides.lookahead_m)
    assert u == pytest.approx(g * diag / ahead, abs=1e-5)
    assert 0.5 < np.linalg.norm(u) <= 1.0 + 1e-6


def test_the_option_only_adds_its_entries():
    plain, approach = _core(approach=None), _core()
    assert approach.obs_size("rover_0") == plain.obs_size("rover_0") + 2
    assert approach.obs_size("scout_0") == plain.obs_size("scout_0")
    assert_rover_entries_only_added(
        plain, approach, np.s_[7:9], steps=30, seed=8,
        check_added=lambda near: np.linalg.norm(near) <= 1 + 1e-6)


def test_a_done_rover_reads_zeros():
    core = _core(guide=True)
    core.reset(seed=1)
    core.rover_state("rover_1").goal_idx = len(core.rover_state("rover_1").goals_xy)
    assert np.all(_entries(core, "rover_1", APPROACH_HEAD) == 0)


def test_shared_layout_gives_scouts_zeros():
    core = _core(layout="shared", guide=True)
    core.reset(seed=0)
    lay = core.observation_layout("scout_0")
    assert lay.names[13:17] == [*APPROACH_HEAD, *GUIDE_UNIT_HEAD]
    assert np.all(_entries(core, "scout_0", APPROACH_HEAD + GUIDE_UNIT_HEAD) == 0)
    assert np.linalg.norm(_entries(core, "rover_0", APPROACH_HEAD)) > 0
    assert core.obs_size("scout_0") == core.obs_size("rover_0")


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), "far", 1e3])
def test_bad_approach_distances_are_named(bad):
    with pytest.raises(ConfigError, match="rover_approach_m"):
        resolve_config("team_procedural", {"observation": {"rover_approach_m": bad}})
    if isinstance(bad, float) and not bad > 0:
        with pytest.raises(ValueError, match="rover_approach_m"):
            Observer(11, [1.0], [1.0], [0], rover_approach_m=bad)


def test_batched_engine_names_the_shared_approach():
    from lsrc_env.batched.engine import BatchedScoutCoverage

    shared = resolve_config("procedural", {"observation": {"rover_approach_m": 2.0,
                                                           "layout": "shared"}})
    assert "rover_approach_m" in BatchedScoutCoverage.unsupported(shared)
    per_role = resolve_config("procedural", {"observation": {"rover_approach_m": 2.0}})
    assert BatchedScoutCoverage.unsupported(per_role) is None


def test_team_approach_is_team_guided_with_the_approach_entries():
    # The config extends its base (base:) by a few keys: it is the base with those keys.
    approach = resolve_config("team_approach", None).model_dump()
    base = resolve_config("team_guided", {"observation": {"rover_approach_m": 2.0}})
    assert approach == base.model_dump()


def test_team_patient_is_team_approach_with_a_costlier_immobilisation():
    patient = resolve_config("team_patient", None)
    base = resolve_config("team_approach", {"rewards": {"rover": {"w_stuck": 30.0}}})
    assert patient.model_dump() == base.model_dump()
    assert resolve_config("team_approach", None).rewards.rover.w_stuck == 10.0
