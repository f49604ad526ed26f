"""The main job: the paper's White Sands field result, end to end (SPEC §7, §8)."""

import json

import numpy as np
import pytest

from lsrc_env.missions.run import run_mission
from lsrc_env.missions.scout_first import order_nearest_first
from lsrc_env.sensing.footstep import SPIRIT_TOE
from lsrc_env.sensing.logs import read_measurement_log

CONFIG = "configs/white_sands.yaml"


@pytest.fixture(scope="module", params=[0, 1])
def mission(request, tmp_path_factory):
    out_dir = tmp_path_factory.mktemp(f"mission{request.param}")
    out = run_mission(CONFIG, seed=request.param, out_dir=out_dir, progress=False)
    return out, out_dir


def test_safe_rover_reaches_all_goals_and_the_naive_one_stalls_in_the_loose_sand(mission):
    out, _ = mission
    by = {r.planner: r for r in out["results"]}
    naive, safe = by["naive"], by["potential_field"]
    # Paper: "for the safe path the rover was able to successfully navigate the terrain".
    assert safe.goals_reached == safe.goals_total == 2 and not safe.stuck
    # Paper: the naive rover reached the first goal and stalled before the second. On this
    # truth the 60 kg wheeled rover (alpha* 0.12 N/cm^3) meets the loose tongue between the
    # targets (0.05-0.3 N/cm^3 on its line) and its slip reaches 95 %.
    assert naive.goals_total == 2 and naive.goals_reached == 1 and naive.stuck
    assert naive.max_slip >= 0.95 > safe.max_slip
    # The detour is longer than the line the naive rover had in front of it.
    assert safe.path_length_m > naive.path_length_m


def test_targets_are_the_crust_patches_the_scout_flagged(mission):
    out, _ = mission
    crusts = out["env"].core.episode.field.meta["crust_centres_xy"]
    targets = out["targets_xy"]
    # A science target lies on the eastern crust patch (radius 0.7 m): low model fitness found
    # by the scout's R², chosen on the maps only. The western patch borders ground the
    # wheeled rover's model reads as soft, so the 1 m clearance the target rule keeps from
    # obstacles puts that target off the patch, on the low-fitness ground nearest to it.
    assert np.min(np.hypot(*(targets - crusts[1]).T)) < 1.0
    assert np.min(np.hypot(*(targets - crusts[0]).T)) < 2.5


def test_results_json_and_measurement_log(mission):
    out, out_dir = mission
    record = json.loads((out_dir / "results.json").read_text())
    # Enough to rerun it: the seed, the resolved configs, the targets.
    assert record["seed"] == out["seed"] and record["rover"] == "rover_0"
    np.testing.assert_allclose(record["targets_xy"], out["targets_xy"])
    from lsrc_env.config import config_from_dict
    from lsrc_env.missions.config import mission_config_from_dict

    assert config_from_dict(record["config"]) == out["env"].core.cfg
    assert mission_config_from_dict(record["mission"]) == out["mission"]
    rows = record["runs"]
    keys = {"planner", "rover", "goals_reached", "goals_total", "stuck", "time_s",
            "path_length_m", "max_slip"}
    assert [r["planner"] for r in rows] == ["naive", "potential_field"]
    assert all(keys <= set(r) for r in rows)
    for name in ("maps.png", "risk.png", "paths.png", "speed.png"):
        assert (out_dir / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # The log is in the scout export format and reads back to the scout's own measurements.
    log = read_measurement_log(out_dir / "measurements.csv", toe_area_cm2=SPIRIT_TOE.area_cm2)
    m = out["env"].core.episode.mapper.measurements
    assert len(log) == len(m) > 500
    np.testing.assert_allclose(log.alpha_ncm3, m[:, 2], rtol=1e-12)
    np.testing.assert_allclose(log.r2, m[:, 3], rtol=1e-12)


def test_mission_is_deterministic_under_its_seed(mission):
    out, _ = mission
    again = run_mission(CONFIG, seed=out["seed"], out_dir=None, progress=False)
    # Everything but the wall-clock planning time repeats exactly.
    def strip(results):
        return [r.__dict__ | {"planning_time_s": 0.0} for r in results]

    assert strip(again["results"]) == strip(out["results"])
    np.testing.assert_array_equal(again["env"].core.episode.mapper.mean_map(),
                                  out["env"].core.episode.mapper.mean_map())


def test_order_nearest_first():
    targets = np.array([[5.0, 0.0], [1.0, 0.0], [3.0, 0.0]])
    np.testing.assert_array_equal(order_nearest_first(np.zeros(2), targets),
                                  [[1.0, 0.0], [3.0, 0.0], [5.0, 0.0]])


def test_snapshots_show_the_map_growing_and_its_std_shrinking(mission, tmp_path):
    # Paper Fig. 3: the map, its uncertainty and the fitness over the scout's walk.
    from lsrc_env.missions.plots import SNAPSHOT_FRACTIONS, map_snapshots
    from lsrc_env.missions.run import write_outputs

    out, _ = mission
    mapper = out["env"].core.episode.mapper
    n = mapper.n_measurements
    snaps = map_snapshots(mapper)
    assert mapper.n_measurements == n  # the scout's own mapper is not touched
    assert [s.fraction for s in snaps] == list(SNAPSHOT_FRACTIONS)
    assert [s.n_footsteps for s in snaps] == [int(np.ceil(f * n)) for f in SNAPSHOT_FRACTIONS]
    # Each snapshot maps the footsteps walked so far, in walking order.
    for s in snaps:
        np.testing.assert_array_equal(s.points_xy, mapper.measurements[: s.n_footsteps, :2])
    # The last one is the scout's final map.
    np.testing.assert_allclose(snaps[-1].mean_ncm3, mapper.mean_map(), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(snaps[-1].std_ncm3, mapper.std_map(), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(snaps[-1].fitness, mapper.fitness_map(), atol=1e-9)
    # More footsteps never add uncertainty anywhere, and the map's mean std falls sharply:
    # at 25 % three quarters of the field are unwalked.
    for early, late in zip(snaps, snaps[1:]):
        assert np.all(late.std_ncm3 <= early.std_ncm3 + 1e-9)
        assert late.std_ncm3.mean() < 0.9 * early.std_ncm3.mean()
    assert snaps[-1].std_ncm3.mean() < 0.5 * snaps[0].std_ncm3.mean()
    # The figure is written with the mission's outputs.
    write_outputs(out, tmp_path, figures=False, snapshots=True)
    assert (tmp_path / "snapshots.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not (tmp_path / "maps.png").exists()


@pytest.mark.parametrize("fractions, match", [
    ((), "at least one"), ((0.5, 0.25), "increasing"), ((0.0, 1.0), r"\(0, 1\]"),
    ((0.5, 1.5), r"\(0, 1\]")])
def test_snapshot_fractions_are_checked(fractions, match):
    from lsrc_env.mapping.maps import MapGrid, StrengthMapper
    from lsrc_env.missions.plots import map_snapshots

    mapper = StrengthMapper(MapGrid.from_extent(0, 2, 0, 2, 0.5))
    mapper.add_measurement(np.array([1.0, 1.0]), 2.0, 0.9)
    with pytest.raises(ValueError, match=match):
        map_snapshots(mapper, fractions)


def test_snapshots_need_footsteps():
    from lsrc_env.mapping.maps import MapGrid, StrengthMapper
    from lsrc_env.missions.plots import map_snapshots

    with pytest.raises(ValueError, match="no footsteps"):
        map_snapshots(StrengthMapper(MapGrid.from_extent(0, 2, 0, 2, 0.5)))


def test_cli_snapshots_flag_writes_the_figure_with_the_other_outputs(tmp_path, capsys):
    from lsrc_env.cli import main as lsrc

    out = tmp_path / "m"
    assert lsrc(["mission", "--config", "white_sands", "--out", str(out), "--no-figures",
                 "--snapshots"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["measurements.csv", "results.json",
                                                     "snapshots.png"]
    assert "snapshots.png" in capsys.readouterr().out
