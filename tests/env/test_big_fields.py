"""The big-field configs (``procedural_100m``, ``procedural_1km``, docs/big_fields.md): the env
resets and steps on them with the boustrophedon scout, its local map agrees with an exact GP on
the same footsteps near the scout, the incremental layer refresh equals a full one, and the
memory estimate fits the guard (and names its cause when it does not)."""

from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np
import pytest

from lsrc_env import scout_rover_v0
from lsrc_env.agents.boustrophedon import BoustrophedonScout
from lsrc_env.config import (
    ConfigError,
    episode_bytes,
    episode_parts,
    load_config,
    local_tile_bytes,
    resolve_config,
)
from lsrc_env.errors import memory_limit_bytes
from lsrc_env.mapping.local import LocalGP
from lsrc_env.mapping.maps import MapGrid, StrengthMapper
from lsrc_env.scenarios.base import FIELD_CELL_BYTES

BOUND_NCM3 = 1e-3  # the local mapper's stated bound (docs/local_mapper.md)
STD_ROUNDOFF = 1e-9


def _walk(config: str, steps: int, region_m: tuple[float, float] = (30.0, 6.0)):
    """The config's env after ``steps`` steps of a boustrophedon over a region of
    ``region_m`` (along x, across y) from the scout's start, rovers waiting; every
    observation checked against its space on the way, and after every step that mapped a
    footstep the variance the belief kept for the scout reward equal to the variance before
    the step, and the scout's info reward that of the whole-grid formula."""
    env = scout_rover_v0.parallel_env(config)
    obs, _ = env.reset(seed=1)
    core = env.core
    x0, y0 = core.scout_state("scout_0").pos_m
    xmin, xmax, ymin, ymax = core.extent
    region = (max(x0, xmin + 0.5), min(x0 + region_m[0], xmax - 0.5),
              max(y0, ymin + 0.5), min(y0 + region_m[1], ymax - 0.5))
    step_m = core.gaits[0].speed_mps * core.cfg.limits.dt_s
    scout = BoustrophedonScout(region, lane_spacing_m=1.0, along="x", max_step_m=step_m)
    # The scout reads only the field's extent from the maps (env.estimated_maps would copy
    # the whole grid every step).
    axes = SimpleNamespace(x_m=core.episode.grid.x_m, y_m=core.episode.grid.y_m)
    info_scale = {t.name: scale for t, scale in core.reward.terms["scout"]}["info"]
    checked = 0
    for _ in range(steps):
        acts = {a: np.zeros(2, np.float32) for a in env.agents}
        acts["scout_0"] = scout.act(obs["scout_0"], axes).astype(np.float32)
        before, n = core.belief.var.copy(), core.episode.mapper.n_measurements
        obs, rewards, terms, truncs, infos = env.step(acts)
        if core.episode.mapper.n_measurements > n:
            np.testing.assert_array_equal(core.belief.var_before, before)
            assert core.belief.var_changed is not None
            # The info reward, summed over the changed box, is the whole-grid formula's.
            st = core.episode
            w = st.route_weight
            gain = float(w @ before) - float(w @ core.belief.var)
            assert gain > 0
            assert infos["scout_0"]["reward/info"] == pytest.approx(
                info_scale * 100.0 * gain / st.route_norm, rel=1e-6, abs=1e-12)
            checked += 1
        for agent, o in obs.items():
            assert env.observation_space(agent).contains(o), agent
            assert np.isfinite(o).all()
        assert all(np.isfinite(r) for r in rewards.values())
        assert not any(terms.values()) and not any(truncs.values())
    return env, checked


@pytest.fixture(scope="module", params=["procedural_100m", "procedural_1km"])
def walked(request):
    t0 = time.perf_counter()
    env, checked = _walk(request.param, 300)
    return request.param, env, checked, time.perf_counter() - t0


def test_the_big_configs_are_procedural_fields_mapped_locally():
    for name, side, res, cells in (("procedural_100m", 100.0, 0.25, 160_000),
                                   ("procedural_1km", 1000.0, 1.0, 1_000_000)):
        cfg = load_config(name)
        assert cfg.scenario.name == "procedural" and cfg.map.method == "local"
        pc = cfg.scenario.procedural
        assert (pc.width_m, pc.height_m) == (side, side)
        assert cfg.map.resolution_m == res and cfg.map.length_scale_m == pc.length_scale_m
        assert (side / res) ** 2 == cells
        # The soft pockets are hazards for the configured rover (as in procedural.yaml).
        assert pc.soft_pockets > 50 and pc.soft_alpha_ncm3[1] < 0.71


def test_the_env_steps_on_the_big_fields_with_the_boustrophedon_scout(walked):
    name, env, _, _ = walked
    core = env.core
    mapper = core.episode.mapper
    assert isinstance(mapper.alpha_gp, LocalGP) and core.belief.incremental
    # 300 steps at 0.2 m: ~60 m walked along 30 m lanes, a footstep every 0.25 m.
    assert 200 < mapper.n_measurements < 300
    assert mapper.alpha_gp.tile_count >= 3  # the walk spans more than one tile
    assert np.isfinite(core.state()).all()
    # Its cost is benchmarks/field_scale.py's to measure (no timed assertion here: a shared
    # machine's load would decide it).


def test_the_local_map_near_the_scout_agrees_with_an_exact_gp(walked):
    """An exact GP on the same footsteps (all of them), evaluated on a 40 m square of map
    cells around the scout: the env's local map there within 1e-3 N/cm³, its std never
    below the exact one."""
    _, env, _, _ = walked
    core = env.core
    grid, mapper = core.episode.grid, core.episode.mapper
    x, y = core.scout_state("scout_0").pos_m
    cols = np.flatnonzero(np.abs(grid.x_m - x) <= 20.0)
    rows = np.flatnonzero(np.abs(grid.y_m - y) <= 20.0)
    window = MapGrid(grid.x_m[cols], grid.y_m[rows])
    cfg = core.cfg.map
    exact = StrengthMapper(window, length_scale_m=cfg.length_scale_m, signal_var=cfg.signal_var,
                           noise_var=cfg.noise_var, prior_mean=mapper.alpha_gp.prior_mean,
                           noise_from_r2=cfg.noise_from_r2)
    m = mapper.measurements
    exact.add_measurements(m[:, :2], m[:, 2], m[:, 3])
    cells = np.ix_(rows, cols)
    local_mean = core.belief.mean_ncm3[cells]
    diff = np.abs(local_mean - exact.mean_map())
    assert diff.max() <= BOUND_NCM3, diff.max()
    assert (core.belief.std_ncm3[cells] - exact.std_map()).min() >= -STD_ROUNDOFF
    # Not vacuous: the footsteps moved the map there well away from the prior.
    assert np.abs(local_mean - mapper.alpha_gp.prior_mean_value).max() > 0.1


def test_the_incremental_refresh_equals_a_full_one(walked):
    _, env, checked, _ = walked
    belief = env.core.belief
    assert checked == env.core.episode.mapper.n_measurements  # one footstep per mapping step
    belief.sync()  # the cells of no tile get the running prior when read (below: per window)
    layers = [a.copy() for a in (belief.padded, belief.padded_mean, belief.padded_std,
                                 belief.var)]
    positive = belief._std_positive
    belief.incremental = False
    try:
        belief.refresh()
    finally:
        belief.incremental = True
    for kept, full in zip(layers, (belief.padded, belief.padded_mean, belief.padded_std,
                                   belief.var)):
        np.testing.assert_array_equal(kept, full)
    assert positive == belief._std_positive


def test_the_memory_estimate_of_the_1km_config_is_below_the_guard():
    cfg = load_config("procedural_1km")
    parts = episode_parts(cfg)
    assert parts["tiles"] == local_tile_bytes(cfg) > 1e8  # the scouts' footsteps count
    assert episode_bytes(cfg) == sum(parts.values()) < memory_limit_bytes()
    # The exact method adds no tile estimate: the shipped exact configs' estimates are the
    # field and the map grid as before.
    ws = load_config("white_sands")
    assert local_tile_bytes(ws) == 0.0
    assert episode_bytes(ws) == 100 * 150 * FIELD_CELL_BYTES + 40 * 60 * 512


def test_the_guard_names_the_tiles_when_the_budget_is_too_large():
    with pytest.raises(ConfigError) as err:
        resolve_config("procedural_1km", {"scouts": [{"budget_m": 5000.0}]})
    text = str(err.value)
    assert "map.method local" in text and "local map's tiles for 20,000 footsteps" in text
    assert "is too large" in text and "scouts[].budget_m" in text
    # A map grid too fine is refused by the map's own check, naming its key.
    with pytest.raises(ConfigError, match=r"map: the map grid of 4e\+03 x 4e\+03 cells .*"
                                          r"use a larger map.resolution_m"):
        resolve_config("procedural_1km", {"map": {"resolution_m": 0.25}})


def test_two_scouts_far_apart_refresh_only_their_own_tiles():
    env = scout_rover_v0.parallel_env("procedural_100m", overrides={
        "rovers": [], "scouts": [{"start_xy": [20.0, 20.0]}, {"start_xy": [80.0, 80.0]}]})
    env.reset(seed=0)
    core = env.core
    cells = []
    for _ in range(30):
        env.step({"scout_0": np.array([1.0, 0.0], np.float32),
                  "scout_1": np.array([-1.0, 0.0], np.float32)})
        boxes = core.belief.var_changed
        if boxes:
            cells.append(sum((b[1] - b[0]) * (b[3] - b[2]) for b in boxes))
    assert core.episode.mapper.n_measurements > 30 and cells
    # Their tiles: up to 4 each of 56 x 56 cells (64 x 64 the last of a row), not the
    # 60 m x 60 m box spanning both.
    assert max(cells) <= 8 * 64 * 64 < (60 / 0.25) ** 2
    belief = core.belief
    belief.sync()
    kept = belief.padded.copy()
    belief.incremental = False
    belief.refresh()
    np.testing.assert_array_equal(kept, belief.padded)


def test_what_agents_read_is_a_full_refresh_while_the_prior_moves():
    # The running prior moves with every footstep; the cells of no tile are written when a
    # window or a whole map is read. Every observation, risk window and estimated map equals
    # that of the same episode refreshed in full on every step, to the bit.
    # scout_1 stands far from every footstep: its window lies outside every tile.
    overrides = {"scouts": [{"start_xy": [20.0, 20.0]}, {"start_xy": [80.0, 80.0]}]}
    lazy, full = (scout_rover_v0.parallel_env("procedural_100m", overrides=overrides)
                  for _ in range(2))
    assert lazy.core.cfg.map.prior_mean == "running"
    for env in (lazy, full):
        env.reset(seed=3)
    full.core.belief.incremental = False
    assert lazy.core.belief.incremental
    rng = np.random.default_rng(0)
    deferred = 0
    for k in range(40):
        acts = {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in lazy.agents}
        acts["scout_0"] = np.array([1.0, 0.1 * np.sin(k)], np.float32)
        acts["scout_1"] = np.zeros(2, np.float32)
        got, want = lazy.step(acts), full.step(acts)
        deferred += lazy.core.belief._lazy_prior is not None
        for a in got[0]:
            np.testing.assert_array_equal(got[0][a], want[0][a], err_msg=f"step {k} {a}")
            # The info reward sums the variance change over the changed boxes, not the
            # whole grid: equal to round-off (its own test above).
            assert got[1][a] == pytest.approx(want[1][a], rel=1e-9, abs=1e-12)
        if k % 10 == 9:
            for a in lazy.agents:
                m, w = lazy.estimated_maps(a), full.estimated_maps(a)
                np.testing.assert_array_equal(m.mean_ncm3, w.mean_ncm3)
                if m.p_stuck is not None:
                    np.testing.assert_array_equal(m.p_stuck, w.p_stuck)
            np.testing.assert_array_equal(lazy.state(), full.state())
    assert deferred > 20  # the prior moved and its write was deferred
