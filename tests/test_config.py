"""Configs: every YAML in configs/ loads and runs an episode; a bad key or value is named with
its dotted path and what is allowed."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lsrc_env import scout_rover_v0
from lsrc_env.config import (
    ConfigError,
    EnvConfig,
    config_from_dict,
    load_config,
    merge_overrides,
)
from lsrc_env.missions.config import MissionConfig, load_mission
from lsrc_env.planning.coverage import inset_region
from lsrc_env.robots import get_rover

# Environment configs; train_*.yaml are training configs (tests/test_train.py loads them).
CONFIGS = sorted(p for p in (Path(__file__).parents[1] / "configs").glob("*.yaml")
                 if not p.name.startswith("train_"))
TOP_KEYS = ("plugins", "scenario", "map", "scouts", "rovers", "risk", "science", "rewards",
            "limits", "observation", "truth", "mission")


def test_the_four_scenario_configs_exist():
    assert {p.stem for p in CONFIGS} >= {"white_sands", "ames_lhs1", "ames_chrono", "procedural"}


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_every_config_loads_and_runs_an_episode(path):
    cfg = load_config(path)
    assert isinstance(cfg, EnvConfig)
    env = scout_rover_v0.parallel_env(config=path, max_cycles=25)
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    assert env.core.episode.field.name.startswith(cfg.scenario.name.split("_")[0])
    # Every shipped scenario moves its rovers on the terramechanics truth, not on the
    # planners' own risk model.
    from lsrc_env.env.truth import TerramechanicsTruth

    assert cfg.truth.model == "terramechanics"
    assert isinstance(env.core.rover_dynamics, TerramechanicsTruth)
    steps = 0
    while env.agents:
        obs, rewards, _, _, _ = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
        steps += 1
        assert all(env.observation_space(a).contains(o) for a, o in obs.items())
        assert all(math.isfinite(r) for r in rewards.values())
    assert steps <= 25 and env.core.episode.mapper.n_measurements > 0


def test_white_sands_config_is_the_main_job():
    """Outdoors: GPS-located footsteps (0.1 m, drifting), one wheeled rover at the paper's 60 kg."""
    cfg = load_config(next(p for p in CONFIGS if p.stem == "white_sands"))
    assert [(s.gait, s.localisation, s.position_noise) for s in cfg.scouts] == \
        [("trot_walk", "gps", (0.1, 30.0))]
    assert [(r.type, r.payload_kg) for r in cfg.rovers] == [("wheeled", 60.0)]


def test_ames_lhs1_config_is_the_paper_setup():
    cfg = load_config(next(p for p in CONFIGS if p.stem == "ames_lhs1"))
    assert cfg.scenario.name == "ames_lhs1"
    assert [s.gait for s in cfg.scouts] == ["crawl_n_sense"]
    assert [(r.type, r.payload_kg) for r in cfg.rovers] == [("rhex", 40.0)]


def test_ames_chrono_config_is_the_paper_setup():
    """The 3x twin with the 80 kg RHex; the straight line to its first target crosses a cell
    (raked, 1.04 N/cm³) below that rover's critical strength, the target itself is firm."""
    cfg = load_config(next(p for p in CONFIGS if p.stem == "ames_chrono"))
    assert cfg.scenario.name == "ames_chrono"
    assert [(r.type, r.payload_kg) for r in cfg.rovers] == [("rhex", 80.0)]
    from lsrc_env.scenarios import make_scenario

    field = make_scenario("ames_chrono")
    crit = get_rover("rhex", 80.0).critical_alpha_ncm3
    start, first = np.array(cfg.rovers[0].start_xy), np.array(cfg.science.targets_xy[0])
    line = start + np.linspace(0, 1, 200)[:, None] * (first - start)
    alpha = field.alpha_at(line)
    assert alpha.min() < crit < alpha[0] and alpha[-1] > crit
    assert all(field.alpha_at(np.array(t)) > 2 * crit for t in cfg.science.targets_xy)


def test_procedural_config_is_the_paper_setup():
    cfg = load_config(next(p for p in CONFIGS if p.stem == "procedural"))
    assert cfg.scenario.name == "procedural"
    assert [s.gait for s in cfg.scouts] == ["trot_walk"]
    assert [r.type for r in cfg.rovers] == ["rhex"]
    # Its soft pockets are below the rover's critical strength, in its model and in the
    # truth: they are real hazards; the field's median is not.
    from lsrc_env.robots import make_vehicle

    payload = cfg.rovers[0].payload_kg
    for crit in (get_rover("rhex", payload).critical_alpha_ncm3,
                 make_vehicle("rhex", payload).critical_alpha_ncm3()):
        assert cfg.scenario.procedural.soft_alpha_ncm3[1] < crit
        assert cfg.scenario.procedural.median_alpha_ncm3 > 1.5 * crit


def _message(data) -> str:
    with pytest.raises(ConfigError) as info:
        config_from_dict(data)
    return str(info.value)


def test_unknown_top_level_key_names_it_and_the_allowed_keys():
    msg = _message({"scenari": {"name": "white_sands"}})
    assert "scenari: unknown key; allowed keys here: " + ", ".join(TOP_KEYS) in msg


def test_unknown_nested_key_names_its_dotted_path():
    msg = _message({"rewards": {"rover": {"w_sciense": 3.0}}})
    assert "rewards.rover.w_sciense: unknown key" in msg
    assert "w_progress, w_risk, w_science, w_stuck" in msg


def test_unknown_key_in_a_list_item_names_the_index():
    msg = _message({"rovers": [{"type": "rhex"}, {"type": "wheeled", "payload": 40}]})
    assert "rovers.1.payload: unknown key; allowed keys here: type, payload_kg, start_xy" in msg


@pytest.mark.parametrize("data, name, allowed", [
    ({"rovers": [{"type": "tank"}]}, "rovers.0.type", "registered: rhex_lab, rhex, wheeled"),
    ({"scouts": [{"gait": "gallop"}]}, "scouts.0.gait", "registered: crawl_n_sense, trot_walk"),
    ({"scenario": {"name": "mars"}}, "scenario.name", "registered: ames_lhs1, ames_chrono"),
    ({"limits": {"dt_s": -0.5}}, "limits.dt_s", "greater than 0"),
    ({"risk": {"threshold": 1.5}}, "risk.threshold", "less than 1"),
    ({"observation": {"window_cells": 10}}, "observation.window_cells", "must be odd"),
    ({"scenario": {"name": "procedural", "procedural": {"kind": "perlin"}}},
     "scenario.procedural.kind", "'grf' or 'patchwork'"),
    ({"scenario": {"name": "white_sands", "procedural": {}}}, "scenario.procedural",
     "scenario 'white_sands' has no parameters"),
    ({"scenario": {"resolutoin_m": 0.1}}, "scenario.resolutoin_m",
     "allowed keys here: name, resolution_m"),
    ({"map": {"prior_mean": "mean"}}, "map.prior_mean", "'scenario' or 'running'"),
    ({"map": {"method": "fast"}}, "map.method", "'exact' or 'local'"),
    ({"scouts": [{"start_xy": [1.0]}]}, "scouts.0.start_xy", "at least 2 items"),
    ({"scouts": [], "rovers": []}, "(top level)", "at least one scout or one rover"),
])
def test_bad_values_name_the_key_and_what_is_allowed(data, name, allowed):
    msg = _message(data)
    line = next(ln for ln in msg.splitlines() if ln.strip().startswith(name + ":"))
    assert allowed in line


def test_a_union_value_error_is_one_line_under_the_keys_own_name():
    msg = _message({"map": {"prior_mean": "mean"}})
    lines = msg.splitlines()[1:]
    assert len(lines) == 1 and lines[0].strip().startswith("map.prior_mean: ")
    assert "valid number" in lines[0]


def test_all_problems_are_reported_at_once():
    msg = _message({"map": {"resolution": 0.1}, "limits": {"dt_s": 0}, "rovers": [{"t": 1}]})
    for name in ("map.resolution", "limits.dt_s", "rovers.0.t"):
        assert f"  {name}: " in msg


@settings(max_examples=40, deadline=None)
@given(st.from_regex(r"[a-z][a-z0-9_]{0,15}", fullmatch=True).filter(
    lambda k: k not in TOP_KEYS))
def test_any_unknown_top_level_key_is_rejected_by_name(key):
    assert f"{key}: unknown key" in _message({key: 1})


def _error_text(fn, *args) -> str:
    with pytest.raises(ConfigError) as info:
        fn(*args)
    return str(info.value)


def test_yaml_errors_name_the_file(tmp_path):
    bad_key = tmp_path / "bad_key.yaml"
    bad_key.write_text("scenario:\n  name: white_sands\n  resolutoin_m: 0.1\n")
    with pytest.raises(ConfigError, match=r"bad_key.yaml:\n  scenario.resolutoin_m: unknown"):
        load_config(bad_key)
    listing = tmp_path / "list.yaml"
    listing.write_text("- scenario\n- map\n")
    with pytest.raises(ConfigError, match="list.yaml: the top level must be a mapping"):
        load_config(listing)
    broken = tmp_path / "broken.yaml"
    broken.write_text("scenario: [white_sands\n")
    with pytest.raises(ConfigError, match=r"broken.yaml, line 2, column 1: not valid YAML: "):
        load_config(broken)
    assert "\n" not in _error_text(load_config, broken)  # one line, not PyYAML's five
    twice = tmp_path / "twice.yaml"
    twice.write_text("limits:\n  dt_s: 0.5\n  dt_s: 0.25\n")
    with pytest.raises(ConfigError, match=r"twice.yaml.*key 'dt_s' given twice \(lines 2 and 3\)"):
        load_config(twice)
    # A complex key (YAML's "? " or a flow mapping as a key) was a TypeError (unhashable
    # dict) from the duplicate-key check: found by the long fuzz profile.
    for text in ("? {limits: 1}\n: 2\n", "limits:\n  ? [dt_s]\n  : 0.5\n"):
        complex_key = tmp_path / "complex.yaml"
        complex_key.write_text(text)
        with pytest.raises(ConfigError, match=r"complex.yaml.*a key must be a plain value"):
            load_config(complex_key)
    latin1 = tmp_path / "latin1.yaml"
    latin1.write_bytes("# Größe\nlimits: {dt_s: 0.5}\n".encode("latin-1"))
    with pytest.raises(ConfigError, match="latin1.yaml: not UTF-8 text"):
        load_config(latin1)
    with pytest.raises(FileNotFoundError):
        load_config(tmp_path / "missing.yaml")
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    assert load_config(empty) == EnvConfig()


def test_overrides_merge_nested_keys_and_revalidate():
    base = config_from_dict({"limits": {"dt_s": 0.25, "max_cycles": 100}})
    cfg = merge_overrides(base, {"limits": {"max_cycles": 7}, "rovers": [{"type": "rhex"}]})
    assert (cfg.limits.dt_s, cfg.limits.max_cycles) == (0.25, 7)
    assert [r.type for r in cfg.rovers] == ["rhex"]
    assert base.limits.max_cycles == 100  # configs are frozen values
    with pytest.raises(ConfigError, match="<overrides>:\n  limits.max_cycles: .*greater than"):
        merge_overrides(base, {"limits": {"max_cycles": 0}})


def test_mission_region_is_the_configured_one_or_the_inset_extent():
    assert inset_region((0.0, 4.0, 0.0, 6.0), MissionConfig().scout_region) == (
        0.25, 3.75, 0.25, 5.75)
    cfg = MissionConfig(scout_region=[1.0, 2.0, 3.0, 4.0])
    assert inset_region((0.0, 4.0, 0.0, 6.0), cfg.scout_region) == (1.0, 2.0, 3.0, 4.0)


def test_mission_settings_are_not_part_of_the_env_config():
    assert "mission" not in EnvConfig.model_fields
    # A dict, like a file, may hold the mission's section: the environment leaves it to the
    # mission runner (a typo beside it names "mission" among the allowed keys).
    assert config_from_dict({"mission": {"lane_spacing_m": 0.5}}) == config_from_dict({})
    with pytest.raises(ConfigError, match="mision: unknown key; allowed keys here: .*, mission"):
        config_from_dict({"mision": {"lane_spacing_m": 0.5}})
    # A config file's mission section belongs to the mission runner, which validates it.
    env = load_config("configs/white_sands.yaml")
    env2, mission = load_mission("configs/white_sands.yaml")
    assert env2 == env and mission.lane_spacing_m == 0.5
    with pytest.raises(ConfigError, match=r"\(mission\):\n  lane_spacing_m: .*greater than 0"):
        load_mission(None, {"lane_spacing_m": -1.0})
    with pytest.raises(ValueError, match="rover_index 3 names no rover"):
        load_mission(None, {"rover_index": 3})
    with pytest.raises(ConfigError, match="scout_region: must be .*xmin < xmax"):
        load_mission(None, {"scout_region": [4, 1, 0, 6]})


def test_allowed_names_come_from_the_registries():
    from lsrc_env.planning import available_planners, register_planner
    from lsrc_env.planning.naive import NaivePlanner

    with pytest.raises(ConfigError, match="unknown rover type 'tank'; registered: rhex_lab, rhex"):
        config_from_dict({"rovers": [{"type": "tank"}]})
    with pytest.raises(ConfigError, match="unknown gait 'gallop'"):
        config_from_dict({"scouts": [{"gait": "gallop"}]})
    with pytest.raises(ConfigError, match="unknown scenario 'mars'"):
        config_from_dict({"scenario": {"name": "mars"}})
    from lsrc_env.missions.config import mission_config_from_dict

    with pytest.raises(ConfigError, match="unknown planner 'straight_test_only'"):
        mission_config_from_dict({"planners": ["straight_test_only"]})
    # A planner registered at run time is as valid in a mission config as a built-in one.

    @register_planner("straight_test_only")
    class StraightTestOnly(NaivePlanner):
        pass

    try:
        assert MissionConfig(planners=["naive", "straight_test_only"]).planners[1] == \
            "straight_test_only"
    finally:
        from lsrc_env.planning import base

        base._REGISTRY.pop("straight_test_only", None)
    assert "straight_test_only" not in available_planners()


# ------------------------------------------------------------------ base: (config inheritance)
def test_base_merges_mappings_and_replaces_lists(tmp_path):
    f = tmp_path / "mine.yaml"
    f.write_text("base: team_procedural\nrisk:\n  threshold: 0.3\n"
                 "scouts:\n  - gait: trot_walk\n    budget_m: 50.0\n")
    cfg, base = load_config(f), load_config("team_procedural")
    assert cfg.risk.threshold == 0.3 and base.risk.threshold == 0.5
    assert cfg.risk.clearance_m == base.risk.clearance_m  # the rest of the mapping kept
    assert len(cfg.scouts) == 1 and len(base.scouts) == 2  # a list replaced whole
    assert cfg.rovers == base.rovers and cfg.map == base.map


def test_base_by_relative_path_and_chained(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "a.yaml").write_text("base: procedural\nlimits:\n  max_cycles: 77\n")
    (tmp_path / "b.yaml").write_text("base: sub/a.yaml\nlimits:\n  dt_s: 0.25\n")
    cfg = load_config(tmp_path / "b.yaml")
    assert (cfg.limits.max_cycles, cfg.limits.dt_s) == (77, 0.25)
    assert cfg.scenario == load_config("procedural").scenario


@pytest.mark.parametrize("text, words", [
    ("base: no_such_config\n", ["base", "no_such_config"]),
    ("base: 3\n", ["base", "3"]),
    ("base: loop.yaml\n", ["loop", "loop.yaml -> loop.yaml"]),
])
def test_bad_base_is_named(tmp_path, text, words):
    f = tmp_path / "loop.yaml"
    f.write_text(text)
    with pytest.raises(ConfigError) as e:
        load_config(f)
    for w in words:
        assert w in str(e.value)


def test_base_loop_through_two_files_is_named(tmp_path):
    (tmp_path / "x.yaml").write_text("base: y.yaml\n")
    (tmp_path / "y.yaml").write_text("base: x.yaml\n")
    with pytest.raises(ConfigError, match="x.yaml -> y.yaml -> x.yaml"):
        load_config(tmp_path / "x.yaml")
