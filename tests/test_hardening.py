"""Issue 12: every bad input a named error, every output whole.

One test per failure the issue lists (and its class on the other surfaces): the library
raises a ``ValueError`` subclass (``ConfigError``, ``FileFormatError``, ``TooLargeError``,
``MissionError``) or a ``TypeError``; the command line exits 2 with one line
``lsrc <command>: error: ...`` on stderr, no traceback, and leaves no output behind.

Classes tested next to their module instead: a deepcopy of a Gymnasium view mid-episode and
``state()`` against ``state_space`` when a ``field_generator`` changes the field's size
(tests/test_env.py), duplicate YAML keys and non-UTF-8 configs in the loader
(tests/test_config.py). The property-based cases over every surface: tests/test_fuzz.py.
"""

from __future__ import annotations

import gc
import math
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
import yaml

from lsrc_env.bench import summarise
from lsrc_env.bench.report import METRIC_RANGES, format_summary, write_report
from lsrc_env.cli import main
from lsrc_env.config import ConfigError, config_from_dict, load_config, merge_overrides
from lsrc_env.errors import MEMORY_LIMIT_ENV, TooLargeError, format_extent, one_line, shown
from lsrc_env.mapping.gp import BLOCK_BYTES, IncrementalGP, block_bytes, block_size
from lsrc_env.mapping.maps import MapFileError, MapGrid, StrengthMapper, mapper_bytes
from lsrc_env.sensing.logs import LogFormatError, read_measurement_log, write_alpha_csv

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).parent / "data"
TRACE = DATA / "traveler_penetration" / "GB_V0625_1_Mon_Feb_19_19_58_21_2024.csv"


def lsrc(capsys, *argv) -> tuple[int, str, str]:
    """``lsrc argv`` in-process: (exit status, stdout, stderr)."""
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(result, command: str, *fragments: str) -> str:
    """Exit 2, exactly one stderr line ``lsrc <command>: error: ...`` holding ``fragments``."""
    code, _out, err = result
    assert code == 2, err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"lsrc {command}: error: "), err
    assert "Traceback" not in err and "np.float64" not in err
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


def listing(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}


@pytest.fixture(scope="module")
def small_map(tmp_path_factory) -> Path:
    """A strength map written by ``lsrc map`` from 30 footsteps over 4 m x 3 m."""
    d = tmp_path_factory.mktemp("hardening_map")
    rng = np.random.default_rng(3)
    xy = np.column_stack([rng.uniform(0, 4, 30), rng.uniform(0, 3, 30)])
    write_alpha_csv(d / "log.csv", xy, rng.uniform(0.5, 3.0, 30), r2=rng.uniform(0.5, 1, 30))
    assert main(["map", "--log", str(d / "log.csv"), "--resolution", "0.25",
                 "--out", str(d / "map.npz")]) == 0
    return d / "map.npz"


# ------------------------------------------------------------------ tracebacks -> one line
@pytest.mark.parametrize("damage", ["truncated", "garbage", "empty", "directory"])
@pytest.mark.parametrize("command", ["risk", "sweep", "science"])
def test_corrupt_map_files_are_one_line_errors(capsys, tmp_path, small_map, damage, command):
    bad = tmp_path / "bad.npz"
    data = small_map.read_bytes()
    if damage == "truncated":
        bad.write_bytes(data[: len(data) // 2])
    elif damage == "garbage":
        bad.write_bytes(np.random.default_rng(0).bytes(4096))
    elif damage == "empty":
        bad.write_bytes(b"")
    else:
        bad.mkdir()
    out = tmp_path / ("o.csv" if command == "sweep" else "o.npz")
    argv = {"risk": ["--rover", "wheeled"], "sweep": [], "science": []}[command]
    before = sorted(p.name for p in tmp_path.iterdir())
    assert_one_line_error(lsrc(capsys, command, "--map", bad, *argv, "--out", out), command,
                          str(bad))
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written


def test_corrupt_hypothesis_file_is_a_map_file_error(tmp_path, small_map):
    from lsrc_env.science import load_hypothesis_npz

    bad = tmp_path / "hyp.npz"
    bad.write_bytes(small_map.read_bytes()[:200])
    with pytest.raises(MapFileError, match="not a readable npz file"):
        load_hypothesis_npz(bad)


def test_trace_with_a_very_long_field_is_one_line(capsys, tmp_path):
    lines = TRACE.read_text().splitlines()
    long = tmp_path / "long.csv"
    long.write_text("\n".join(lines[:9] + ["9" * 200_000] + lines[10:60]) + "\n")
    line = assert_one_line_error(lsrc(capsys, "estimate", "--trace", long), "estimate",
                                 str(long), "line 10")
    assert len(line) < 300  # the field is not quoted whole


def test_non_utf8_trace_names_the_file(capsys, tmp_path):
    latin = tmp_path / "latin.csv"
    latin.write_bytes(b"\xff\xfe" + TRACE.read_bytes())
    assert_one_line_error(lsrc(capsys, "estimate", "--trace", latin), "estimate", str(latin),
                          "not a UTF-8 text file")


def test_extreme_map_coordinates_are_refused(capsys, tmp_path):
    log = tmp_path / "far.csv"
    write_alpha_csv(log, np.array([[-1e308, 0.0], [1e308, 1.0]]), np.array([1.0, 2.0]))
    assert_one_line_error(lsrc(capsys, "map", "--log", log, "--out", tmp_path / "m.npz"),
                          "map", "too wide for a map", "--extent")
    assert not (tmp_path / "m.npz").exists()


def test_negative_scientific_numbers_are_values_and_the_size_is_refused(capsys, tmp_path,
                                                                         small_map):
    log = small_map.parent / "log.csv"
    line = assert_one_line_error(
        lsrc(capsys, "map", "--log", log, "--extent", "-1e3", "1e3", "-1e3", "1e3",
             "--out", tmp_path / "m.npz"), "map", "GiB", "--resolution", MEMORY_LIMIT_ENV)
    assert "expected 4 arguments" not in line


def test_usage_errors_are_one_line(capsys, tmp_path, small_map):
    for argv, command, fragment in [
        (["risk", "--map", small_map, "--rover", "wheeled", "--payload-kg", "1e308",
          "--out", tmp_path / "r.npz"], "risk", "--payload-kg must be a number of kg in"),
        (["sweep", "--map", small_map, "--payload-kg", "10", "1e308", "--out",
          tmp_path / "s.csv"], "sweep", "--payload-kg"),
        (["bench", "planners", "--planners", ",", "--out", tmp_path / "b"],
         "bench planners", "expected a comma-separated list"),
        (["mission", "--seed", "-1"], "mission", "--seed must be >= 0"),
        (["evaluate", "--policy", "random", "--episodes", "1", "--rover-time-s", "inf"],
         "evaluate", "--rover-time-s must be a number of seconds"),
        (["evaluate", "--policy", "random", "--episodes", "1", "--budgets", "10", "nan"],
         "evaluate", "--budgets must be a positive finite number"),
    ]:
        assert_one_line_error(lsrc(capsys, *argv), command, fragment)
    assert not list(tmp_path.iterdir())


def test_payload_1e308_is_refused_everywhere():
    from lsrc_env.bench import RoverSpec, Scenario

    with pytest.raises(ConfigError, match=r"rovers\.0\.payload_kg: must be at most 10000 kg"):
        config_from_dict({"rovers": [{"payload_kg": 1e308}]})
    scenario = Scenario("ws", load_config("white_sands"))
    with pytest.raises(ConfigError, match="payload_kg"):
        scenario.with_rover(RoverSpec("wheeled", 1e308))


# ------------------------------------------------------------------ mission configs
MISSION_CASES = [
    ("mission:\n  planners: []\n", "(mission): planners: List should have at least 1"),
    ("mission:\n  rover_index: 3\n", "mission.rover_index 3 names no rover"),
    ("mission:\n  scout_region: [100, 110, 100, 110]\n", "must lie on the field [0, 10, 0, 15]"),
    ("limits:\n  dt_s: .inf\n", "limits.dt_s: Input should be a finite number"),
    ("limits:\n  stuck_window_s: 1e300\n", "limits.stuck_window_s"),
    ("limits:\n  dt_s: 1e-300\n", "stuck_window_s / dt_s"),
    ("limits:\n  max_cycles: 100000000000000\n", "limits.max_cycles"),
    ("science:\n  targets_xy: [[.nan, .nan]]\n", "science.targets_xy"),
    ("science:\n  targets_xy: [[1e300, 1e300]]\n", "science.targets_xy [[1e+300, 1e+300]] lie "
                                                   "outside the field [0, 10, 0, 15]"),
    ("map:\n  prior_mean: 0\n", "map.prior_mean"),
    ("map:\n  prior_mean: -1\n", "map.prior_mean"),
    ("map:\n  length_scale_m: 1e-300\n", "map.length_scale_m"),
    ("scouts:\n  - position_noise_m: 1e300\n", "scouts.0.position_noise_m"),
    ("limits:\n  dt_s: 0.5\n  dt_s: 0.25\n", "key 'dt_s' given twice (lines 2 and 3)"),
    ("limits:\n  dt_s: [\n", "not valid YAML"),
    ("limits:\n  dt_s: 0\n  max_cycles: 1.5\n", "limits.dt_s"),
]


@pytest.mark.parametrize("text, fragment", MISSION_CASES)
def test_mission_config_errors_are_one_line(capsys, tmp_path, text, fragment):
    """Each failed before its check with a traceback (IndexError, OverflowError, a planner's
    ValueError after 10 s of scouting) or was accepted silently."""
    config = tmp_path / "bad.yaml"
    config.write_text(text)
    out = tmp_path / "out"
    assert_one_line_error(lsrc(capsys, "mission", "--config", config, "--out", out,
                               "--no-figures"), "mission", fragment)
    assert not out.exists() or not any(out.iterdir())


def test_config_errors_on_one_line_keep_every_key(capsys, tmp_path):
    config = tmp_path / "two.yaml"
    config.write_text("limits:\n  dt_s: -1\nrisk:\n  threshold: 2\n")
    line = assert_one_line_error(lsrc(capsys, "mission", "--config", config), "mission",
                                 "limits.dt_s", "risk.threshold")
    assert "; " in line


def test_configured_targets_off_the_field_are_refused_at_reset():
    from lsrc_env import scout_rover_v0

    # The constructor resets once (seed 0) to size the spaces: the check fires there.
    with pytest.raises(ValueError, match=r"targets_xy \[\[50.0, 1.0\]\] lie outside the field "
                                         r"\[0, 10, 0, 15\]"):
        scout_rover_v0.parallel_env(overrides={"science": {"targets_xy": [[5.0, 5.0],
                                                                          [50.0, 1.0]]}})


def test_extents_in_messages_have_no_float_dust():
    assert format_extent((0.0, 10.000000000000002, 0.0, 15.000000000000004)) == "[0, 10, 0, 15]"
    from lsrc_env.planning import PlanningMaps, get_planner

    grid = MapGrid.from_extent(0.0, 10.0, 0.0, 15.0, 0.25)
    ones = np.ones(grid.shape)
    maps = PlanningMaps(grid.x_m, grid.y_m, p_stuck=0 * ones, speed_mps=ones,
                        obstacle=ones == 0)
    with pytest.raises(ValueError) as err:
        get_planner("naive").plan([1.0, 1.0], [[20.0, 1.0]], maps)
    assert "[0, 10, 0, 15]" in str(err.value) and "0000" not in str(err.value)


# ------------------------------------------------------------------ silent acceptance
def test_trace_whose_force_falls_gives_no_strength(capsys, tmp_path):
    """Forces that fall as the toe goes deeper (a sign error): exit 0 with a negative alpha
    before; now exit 2 and no strength printed."""
    lines = TRACE.read_text().splitlines()
    col = lines[2].split(",").index("toeforce_y")
    flipped = []
    for line in lines[3:]:
        fields = line.split(",")
        fields[col] = repr(-float(fields[col]))
        flipped.append(",".join(fields))
    neg = tmp_path / "negative.csv"
    neg.write_text("\n".join(lines[:3] + flipped) + "\n")
    code, out, err = lsrc(capsys, "estimate", "--trace", neg)
    assert_one_line_error((code, out, err), "estimate", str(neg), "no penetration found")
    assert out == ""


def test_strength_map_prior_mean_must_be_a_positive_strength():
    grid = MapGrid.from_extent(0.0, 2.0, 0.0, 2.0, 0.5)
    for bad in (0.0, -1.0, math.nan, math.inf, np.float64(-2.0)):
        with pytest.raises(ValueError, match="prior_mean must be 'running' or a finite "
                                             "strength > 0") as err:
            StrengthMapper(grid, prior_mean=bad)
        assert "np.float64" not in str(err.value)
    for bad in (1e-300, 1e300):
        with pytest.raises(ValueError, match="length_scale_m"):
            IncrementalGP(grid.xy, length_scale_m=bad)


def test_numbers_in_messages_are_numbers(tmp_path):
    from lsrc_env.robots import get_rover

    assert shown(np.float64(50.0)) == "50.0" and shown(np.arange(2.0)) == "[0.0, 1.0]"
    with pytest.raises(ValueError, match=r"got -50\.0$"):
        get_rover("wheeled", np.float64(-50.0))
    log = tmp_path / "log.csv"
    write_alpha_csv(log, np.array([[0.0, 0.0]]), np.array([1.0]))
    with pytest.raises(ValueError) as err:
        read_measurement_log(log, toe_area_cm2=np.float64(-50.0))
    assert "-50.0" in str(err.value) and "np.float64" not in str(err.value)


def test_one_line_joins_a_config_error():
    text = "invalid configuration x.yaml:\n  a.b: bad (got 1)\n  c: worse (got 2)"
    assert one_line(text) == "invalid configuration x.yaml: a.b: bad (got 1); c: worse (got 2)"


# ------------------------------------------------------------------ outputs whole
def test_map_refuses_to_overwrite_its_own_input(capsys, tmp_path, small_map):
    copy = tmp_path / "map.npz"
    copy.write_bytes(small_map.read_bytes())
    before = listing(tmp_path)
    assert_one_line_error(lsrc(capsys, "map", "--log", copy, "--out", copy), "map",
                          "is also an input")
    assert listing(tmp_path) == before


def test_bench_summary_files_land_together(tmp_path, monkeypatch):
    import lsrc_env.bench.report as report

    rows = [_row(seed=s) for s in range(3)]
    write_report(rows, tmp_path, plots=True)
    before = listing(tmp_path)

    def broken(summary, path):
        raise RuntimeError("disk full while drawing")

    monkeypatch.setattr(report, "plot_summary", broken)
    with pytest.raises(RuntimeError):
        write_report([_row(seed=s, path=9.0) for s in range(3)], tmp_path, plots=True)
    assert listing(tmp_path) == before  # the csv and md of the failed report did not land


def test_evaluate_outputs_land_together(tmp_path, monkeypatch, capsys):
    import lsrc_env.training.plots as plots

    def broken(*args, **kwargs):
        raise OSError("disk full while drawing")

    monkeypatch.setattr(plots, "plot_comparison", broken)
    cfg = tmp_path / "small.yaml"
    cfg.write_text(yaml.safe_dump(_small_procedural().model_dump(mode="json")))
    out = tmp_path / "ev"
    assert_one_line_error(lsrc(capsys, "evaluate", "--policy", "random", "--episodes", "1",
                               "--config", cfg, "--budgets", "2", "--rover-time-s", "2",
                               "--no-progress", "--out", out), "evaluate", "disk full")
    assert list(out.iterdir()) == []  # no evaluation.csv without its figure


# ------------------------------------------------------------------ wrong results
def _small_procedural():
    return merge_overrides(load_config(ROOT / "configs/procedural.yaml"),
                           {"scenario": {"procedural": {"width_m": 6.0, "height_m": 6.0}},
                            "map": {"resolution_m": 0.5}})


def test_models_with_the_same_file_name_stay_apart(tmp_path, monkeypatch, capsys):
    import lsrc_env.cli.evaluate as cli_evaluate
    from lsrc_env.agents.policies import RandomPolicy
    from lsrc_env.training.evaluate import policy_labels

    assert policy_labels(["runs/a/final_model.zip", "runs/b/final_model.zip", "random"],
                         ["final_model", "final_model", "random"]) == [
        "a/final_model", "b/final_model", "random"]
    assert policy_labels(["x/a/m.zip", "y/a/m.zip"], ["m", "m"]) == ["x/a/m", "y/a/m"]
    with pytest.raises(ValueError, match="given twice"):
        policy_labels(["a/m.zip", "a/../a/m.zip"], ["m", "m"])
    with pytest.raises(ValueError, match="given twice"):
        policy_labels(["random", "random"], ["random", "random"])

    class Named(RandomPolicy):  # a stand-in for a trained model: random commands
        def __init__(self, name):
            self.name = name

    monkeypatch.setattr(cli_evaluate, "load_policy", lambda spec: Named(Path(spec).stem))
    cfg = tmp_path / "small.yaml"
    cfg.write_text(yaml.safe_dump(_small_procedural().model_dump(mode="json")))
    out = tmp_path / "ev"
    code, printed, err = lsrc(capsys, "evaluate", "--policy", "a/final_model.zip",
                              "b/final_model.zip", "--episodes", "1", "--config", cfg,
                              "--budgets", "2", "--rover-time-s", "2", "--no-progress",
                              "--out", out)
    assert code == 0, err
    import csv

    with (out / "evaluation.csv").open() as fh:
        policies = [r["policy"] for r in csv.DictReader(fh)]
    assert policies == ["a/final_model", "b/final_model"]  # one row each, not one pooled


def test_evaluate_refuses_policies_of_one_name():
    from lsrc_env.agents.policies import RandomPolicy
    from lsrc_env.training.evaluate import evaluate

    with pytest.raises(ValueError, match="distinct names"):
        evaluate([RandomPolicy(), RandomPolicy()], _small_procedural(), [0], progress=False)


def _row(seed: int, planner: str = "p", goals: int = 2, path: float = 5.0, error: str = ""):
    base = {"scenario": "s", "rover": "r", "planner": planner, "seed": seed,
            "success": goals == 2 and not error, "outcome": "error" if error else "success",
            "goals_reached": goals, "goals_total": 2, "immobilised": False, "stalls": 0,
            "path_length_m": path, "time_s": 10.0, "time_to_goals_s": 10.0,
            "p_stuck_max": 0.9, "p_stuck_cum_s": 1.0, "slip_max": 0.5, "slip_cum_s": 1.0,
            "science_reward": 1.0, "science_available": 2.0, "planning_time_s": 0.1,
            "error": error}
    if error:
        base |= {k: math.nan for k in METRIC_RANGES} | {"goals_reached": 0}
    return base


def test_bench_intervals_stay_in_the_metric_range():
    # Two seeds, goals 1 and 2: the t interval is 1.5 ± 6.35, i.e. [-4.85, 7.85] goals.
    rows = [_row(0, goals=1) | {"p_stuck_max": 0.2, "slip_max": 0.1},
            _row(1, goals=2) | {"p_stuck_max": 1.0, "slip_max": 1.0}]
    summary = {s["metric"]: s for s in summarise(rows)}
    goals = summary["goals_reached"]
    assert goals["estimate"] == 1.5 and (goals["ci_lo"], goals["ci_hi"]) == (0.0, 2.0)
    for metric, (lo, hi) in METRIC_RANGES.items():
        s = summary[metric]
        top = {"goals_total": 2.0, "science_available": 2.0}.get(hi, hi)
        assert lo <= s["ci_lo"] <= s["estimate"] <= s["ci_hi"] <= top, metric
    table = format_summary(summarise(rows))
    assert "1.50 [0.00, 2.00]" in table and "± 6.35" not in table


def test_a_planner_that_raises_is_an_error_not_a_failure():
    rows = [_row(0), _row(1), _row(2, error="RuntimeError: no path")]
    summary = {s["metric"]: s for s in summarise(rows)}
    assert summary["errors"]["estimate"] == 1 and summary["errors"]["n"] == 3
    assert summary["success"]["estimate"] == 1.0 and summary["success"]["n"] == 2
    assert summary["goals_reached"]["estimate"] == 2.0 and summary["goals_reached"]["n"] == 2
    assert "| 3    | 1      |" in format_summary(summarise(rows))  # runs, errors


def test_rerunning_a_subset_keeps_the_summary_of_all_runs(tmp_path, capsys):
    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump(_small_procedural().model_dump(mode="json")))
    out = tmp_path / "bench"
    common = ["bench", "planners", "--config", config, "--workers", "1", "--no-plots",
              "--out", out]
    assert lsrc(capsys, *common, "--seeds", "1", "--planners", "naive,grid")[0] == 0
    code, printed, err = lsrc(capsys, *common, "--seeds", "1", "--planners", "naive")
    assert code == 0, err
    summary = (out / "summary.csv").read_text()
    assert ",grid,success," in summary  # the subset's re-run kept the other planner's rows
    assert "grid" in printed and "1 runs of earlier sweeps also summarised" in printed


# ------------------------------------------------------------------ plugins and Ray
@pytest.mark.parametrize("source, fragment", [
    ("def broken(:\n    pass\n", "line 1: SyntaxError"),
    ("import math\nraise RuntimeError('no planner today')\n",
     "line 2: RuntimeError: no planner today"),
])
def test_plugin_file_errors_are_one_line(capsys, tmp_path, source, fragment):
    plugin = tmp_path / "my_bad_planners.py"
    plugin.write_text(source)
    assert_one_line_error(lsrc(capsys, "bench", "planners", "--import", plugin, "--out",
                               tmp_path / "out"), "bench", str(plugin), fragment)
    assert "my_bad_planners" not in sys.modules
    assert not (tmp_path / "out").exists()


def test_ray_start_failure_is_a_named_error(monkeypatch):
    ray = pytest.importorskip("ray")
    from lsrc_env.bench.backends import RayStartError, run_tasks

    def refuse(*args, **kwargs):
        raise RuntimeError("Failed to start the GCS server.\nSee the logs.")

    monkeypatch.setattr(ray, "init", refuse)
    monkeypatch.setattr(ray, "is_initialized", lambda: False)
    with pytest.raises(RayStartError, match=r"could not start a local Ray instance \(RuntimeError: "
                                            r"Failed to start the GCS server. See the logs.\)"):
        list(run_tasks(abs, [1, 2], backend="ray", workers=2))
    assert issubclass(RayStartError, ValueError)


# ------------------------------------------------------------------ memory
def test_5000_footsteps_at_the_default_resolution_fit_in_memory():
    """The batch GP update of 5,000 footsteps on a 20 m x 20 m map at ``lsrc map``'s default
    0.1 m asked for 11 GiB; it goes in blocks of at most BLOCK_BYTES of working memory."""
    nx = ny = 200
    block = block_size(5000, nx * ny, ny)
    assert 1 < block < 5000
    assert block_bytes(5000 - block, block, nx * ny, ny) - 8.0 * (5000 - block) ** 2 \
        <= BLOCK_BYTES
    assert mapper_bytes(nx, ny, 5000) < 1024**3  # below 1 GiB in all


def test_block_update_stays_within_its_estimate_and_matches_one_by_one(monkeypatch):
    import lsrc_env.mapping.gp as gp

    rng = np.random.default_rng(0)
    grid = MapGrid.from_extent(0.0, 8.0, 0.0, 8.0, 0.1)
    xy, vals = rng.uniform(0, 8, (400, 2)), rng.uniform(0.5, 3.0, 400)
    monkeypatch.setattr(gp, "BLOCK_BYTES", 4 * 1024**2)  # force several blocks
    blocked = IncrementalGP(grid.xy, prior_mean=1.0)
    tracemalloc.start()
    blocked.add_batch(xy, vals)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    n_cells, ny = grid.xy.shape[0], grid.shape[0]
    assert peak <= gp.storage_bytes(512, n_cells, sum(grid.shape)) + block_bytes(
        400 - block_size(400, n_cells, ny), block_size(400, n_cells, ny), n_cells, ny)
    single = IncrementalGP(grid.xy, prior_mean=1.0)
    for p, v in zip(xy[:60], vals[:60]):
        single.add_batch(p[None], [v])
    head = IncrementalGP(grid.xy, prior_mean=1.0)
    head.add_batch(xy[:60], vals[:60])
    np.testing.assert_allclose(head.mean, single.mean, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(head.std, single.std, rtol=1e-9, atol=1e-9)


def test_requests_above_the_memory_limit_are_refused_with_size_and_knob(monkeypatch):
    monkeypatch.setenv(MEMORY_LIMIT_ENV, "0.01")  # 10 MiB
    grid = MapGrid.from_extent(0.0, 20.0, 0.0, 20.0, 0.1)
    gp = IncrementalGP(grid.xy, prior_mean=1.0)
    rng = np.random.default_rng(1)
    with pytest.raises(TooLargeError, match=r"GiB|MiB") as err:
        gp.add_batch(rng.uniform(0, 20, (5000, 2)), np.ones(5000))
    assert MEMORY_LIMIT_ENV in str(err.value) and "coarser map grid" in str(err.value)
    monkeypatch.delenv(MEMORY_LIMIT_ENV)
    for overrides, knob in [({"map": {"resolution_m": 1e-4}}, "map.resolution_m"),
                            ({"scenario": {"name": "procedural", "procedural": {
                                "width_m": 1e5, "height_m": 1e5}}},
                             "scenario.procedural.width_m")]:
        with pytest.raises(ConfigError, match="is too large: it would need") as err:
            config_from_dict(overrides)
        assert knob in str(err.value)


def test_memory_limit_variable_is_checked(monkeypatch):
    from lsrc_env.errors import memory_limit_bytes

    monkeypatch.setenv(MEMORY_LIMIT_ENV, "lots")
    with pytest.raises(ValueError, match=f"{MEMORY_LIMIT_ENV} must be a positive number"):
        memory_limit_bytes()
    monkeypatch.setenv(MEMORY_LIMIT_ENV, "2")
    assert memory_limit_bytes() == 2 * 1024**3


def test_record_from_log_has_the_map_memory_guard(capsys, tmp_path, small_map):
    assert_one_line_error(lsrc(capsys, "record", "--from-log", small_map.parent / "log.csv",
                               "--mcap", tmp_path / "x.mcap", "--resolution", "1e-5"),
                          "record", "is too large", "--resolution")
    assert not list(tmp_path.iterdir())


# ------------------------------------------------------------------ vector env
def test_vector_env_actions_must_be_real_numbers():
    from lsrc_env.views.vector import ScoutCoverageVectorEnv

    envs = ScoutCoverageVectorEnv(2, overrides={"map": {"resolution_m": 0.5}},
                                  max_episode_steps=5)
    envs.reset(seed=0)
    for bad in (np.array([["0.5", "0.5"]] * 2), np.array([[1 + 2j, 0]] * 2),
                np.array([[True, False]] * 2), [[0.1, 0.2], [0.3]]):
        with pytest.raises(TypeError, match="real numbers"):
            envs.step(bad)
    with pytest.raises(ValueError, match="seed must be None or an int >= 0"):
        envs.reset(seed=[0, -1])
    with pytest.warns(UserWarning, match="ignoring"):
        envs.reset(seed=0, options={"colour": "red"})
    envs.close()


def test_vector_env_closes_cleanly_after_a_failed_constructor(monkeypatch):
    from lsrc_env.views.vector import ScoutCoverageVectorEnv

    unraisable = []
    monkeypatch.setattr(sys, "unraisablehook", unraisable.append)
    with pytest.raises(ConfigError):
        ScoutCoverageVectorEnv(2, config={"bogus": 1})
    gc.collect()
    assert unraisable == []  # no "AttributeError: ... no attribute 'envs'" from __del__


def test_estimate_refuses_an_overflowing_strength(capsys):
    assert_one_line_error(lsrc(capsys, "estimate", "--trace", TRACE, "--toe-area-cm2",
                               "1e-320"), "estimate", "--toe-area-cm2")


def test_logs_name_their_file_and_line(tmp_path):
    log = tmp_path / "log.csv"
    log.write_text("x,y,alpha_ncm3\n0,0,1\n0,0," + "9" * 200_000 + "\n")
    with pytest.raises(LogFormatError, match=r"log.csv, line 3: not a CSV row"):
        read_measurement_log(log)


# ------------------------------------------------------------------ actions, every API
BAD_ACTIONS = [("0.5", TypeError), (["0.5", "0.1"], TypeError), ([1 + 2j, 0.0], TypeError),
               ([True, False], TypeError), ([[0.1], [0.2, 0.3]], TypeError), (None, TypeError),
               (10**400, TypeError), ([0.1, 0.2, 0.3], ValueError), ([math.inf, 0.0], ValueError),
               ([math.nan, 0.0], ValueError)]
SMALL = {"map": {"resolution_m": 0.5}}


@pytest.mark.parametrize("api", ["parallel", "aec", "scout_view", "rover_view"])
def test_bad_actions_are_refused_on_every_api(api):
    """A ragged list was numpy's ValueError naming no agent; the AEC env took a string from
    the first agent and refused it only at the last agent's turn, under that agent."""
    from lsrc_env import scout_rover_v0
    from lsrc_env.views.gymnasium import RoverNavEnv, ScoutCoverageEnv

    if api == "parallel":
        env = scout_rover_v0.parallel_env(overrides=SMALL)
        env.reset(seed=0)
        ok = {a: np.zeros(2, np.float32) for a in env.agents}
        step = lambda bad: env.step({**ok, "scout_0": bad})  # noqa: E731
    elif api == "aec":
        env = scout_rover_v0.env(overrides=SMALL)
        env.reset(seed=0)
        assert env.agent_selection == "scout_0"
        step = env.step
    else:
        env = (ScoutCoverageEnv if api == "scout_view" else RoverNavEnv)(overrides=SMALL)
        env.reset(seed=0)
        step = env.step
    for bad, kind in BAD_ACTIONS:
        with pytest.raises(kind, match=r"action for (scout|rover)_0 must") as err:
            step(bad)
        assert len(str(err.value)) < 200 and "\n" not in str(err.value)
    if api == "aec":  # nothing was buffered: the turn is still scout_0's
        assert env.agent_selection == "scout_0"


def test_aec_refuses_an_action_for_a_finished_agent():
    from lsrc_env import scout_rover_v0

    env = scout_rover_v0.env(overrides=SMALL, max_cycles=1)
    env.reset(seed=0)
    for _ in env.agents[:]:
        env.step(np.zeros(2, np.float32))
    assert env.truncations[env.agent_selection]
    with pytest.raises(ValueError, match="has finished: its action must be None"):
        env.step(np.zeros(2, np.float32))
    env.step(None)


@pytest.mark.parametrize("where", ["keyword", "yaml", "gym"])
def test_max_cycles_must_be_a_whole_number(tmp_path, where):
    from lsrc_env import scout_rover_v0
    from lsrc_env.views.gymnasium import ScoutCoverageEnv

    if where == "keyword":
        with pytest.raises(TypeError, match="max_cycles must be an int, got float 1.5"):
            scout_rover_v0.parallel_env(overrides=SMALL, max_cycles=1.5)
    elif where == "gym":
        with pytest.raises(TypeError, match="max_cycles must be an int, got float 1.5"):
            ScoutCoverageEnv(overrides=SMALL, max_episode_steps=1.5)
    else:
        cfg = tmp_path / "c.yaml"
        cfg.write_text("limits:\n  max_cycles: 1.5\n")
        with pytest.raises(ConfigError, match="limits.max_cycles"):
            load_config(cfg)


def test_unknown_reset_options_are_named_on_every_api():
    """PettingZoo's and Gymnasium's own checkers pass options, so they are warned about by
    name (not ignored in silence, not an error)."""
    from lsrc_env import scout_rover_v0
    from lsrc_env.views.gymnasium import ScoutCoverageEnv

    for env in (scout_rover_v0.parallel_env(overrides=SMALL), scout_rover_v0.env(overrides=SMALL),
                ScoutCoverageEnv(overrides=SMALL)):
        with pytest.warns(UserWarning, match=r"reset\(\) takes no options; ignoring "
                                             r"\['colour'\]"):
            env.reset(seed=0, options={"colour": "red"})


def _numeric_leaves(node, path=()):
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _numeric_leaves(v, (*path, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _numeric_leaves(v, (*path, i))
    elif isinstance(node, (int, float)) and not isinstance(node, bool):
        yield path


@pytest.mark.parametrize("name", ["white_sands", "ames_lhs1", "ames_chrono", "procedural"])
def test_every_config_number_refuses_inf_and_nan(name):
    """+-inf was accepted in any number (NaN was refused) and gave inf rewards later."""
    import copy

    base = load_config(name).model_dump(mode="python")
    paths = list(_numeric_leaves(base))
    assert len(paths) > 25
    for path in paths:
        for bad in (math.inf, -math.inf, math.nan):
            data = copy.deepcopy(base)
            node = data
            for key in path[:-1]:
                node = node[key]
            node[path[-1]] = bad
            with pytest.raises(ConfigError) as err:
                config_from_dict(data)
            dotted = ".".join(map(str, path))
            assert dotted in str(err.value) or dotted.rsplit(".", 1)[0] in str(err.value), \
                (dotted, str(err.value))


def test_non_utf8_config_names_the_file_on_one_line(capsys, tmp_path):
    latin = tmp_path / "latin.yaml"
    latin.write_bytes("limits:\n  dt_s: 0.5  # d\xe9j\xe0\n".encode("latin-1"))
    assert_one_line_error(lsrc(capsys, "mission", "--config", latin, "--out", tmp_path / "o"),
                          "mission", str(latin), "not UTF-8 text")


def test_yaml_syntax_error_is_one_line_naming_file_and_line(capsys, tmp_path):
    broken = tmp_path / "broken.yaml"
    broken.write_text("limits:\n  dt_s: 0.5\n   max_cycles: [3\n")
    line = assert_one_line_error(lsrc(capsys, "mission", "--config", broken, "--out",
                                      tmp_path / "o"), "mission", str(broken), "not valid YAML")
    assert "line 3" in line


def test_unrecognized_arguments_name_the_command(capsys):
    """argparse reported a stray argument from the top-level parser: "lsrc: error: ...",
    without the command or its --help (found by tests/test_fuzz.py)."""
    line = assert_one_line_error(lsrc(capsys, "bench", "planners", "stray", "--out", "b"),
                                 "bench planners", "unrecognized arguments: 'stray'")
    assert line.endswith("(lsrc bench planners --help)")
    assert_one_line_error(lsrc(capsys, "estimate", "--trace", TRACE, "x" * 500), "estimate",
                          "unrecognized arguments: 'xxx")
    assert len(capsys.readouterr().err) == 0


def test_an_empty_target_list_is_refused():
    """``science.targets_xy: []`` gave the rovers no goal: the first step failed with a
    KeyError in the parallel env (found by tests/test_fuzz.py)."""
    with pytest.raises(ConfigError, match=r"science\.targets_xy: List should have at least 1"):
        config_from_dict({"science": {"targets_xy": []}})
    assert config_from_dict({"science": {"targets_xy": None}}).science.targets_xy is None


@pytest.mark.parametrize("command", ["map", "risk", "sweep", "science", "mission"])
def test_a_failed_figure_leaves_every_output_as_it_was(capsys, tmp_path, small_map,
                                                       monkeypatch, command):
    """The data file and its figure land together: a figure that cannot be written (the
    last step) leaves no new data file and the previous outputs untouched."""
    import matplotlib.figure

    out = tmp_path / "out"
    argv = {"map": ["map", "--log", small_map.parent / "log.csv", "--resolution", "0.5",
                    "--out", out / "m.npz"],
            "risk": ["risk", "--map", small_map, "--rover", "wheeled", "--out", out / "r.npz"],
            "sweep": ["sweep", "--map", small_map, "--out", out / "s.csv"],
            "science": ["science", "--map", small_map, "--out", out / "c.npz"],
            "mission": ["mission", "--config", tmp_path / "tiny.yaml", "--out", out]}[command]
    out.mkdir()
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump(_small_procedural().model_dump(
        mode="json")))
    code, _, err = lsrc(capsys, *argv)
    assert code == 0, err  # a first, complete run
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert len(before) >= 2

    def full(self, *args, **kwargs):
        raise OSError("disk full while drawing")

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", full)
    # Other settings, so that an overwrite would show.
    argv += {"map": ["--prior-mean", "2.5"], "risk": ["--payload-kg", "55"],
             "sweep": ["--payload-kg", "0", "77"], "science": ["--n-targets", "1"],
             "mission": ["--seed", "3"]}[command]
    code, printed, err = lsrc(capsys, *argv)
    if command == "mission":  # its progress bars go to stderr before the error line
        err = err.splitlines()[-1]
    assert_one_line_error((code, printed, err), command, "disk full")
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before


def test_reward_weights_are_bounded():
    """Weights of 1e308 were accepted: their product overflowed to inf and the scout's
    reward was NaN from the first step."""
    for section, key in [("scout", "w_info"), ("scout", "w_route"), ("rover", "w_progress"),
                         ("rover", "w_stuck")]:
        with pytest.raises(ConfigError, match=rf"rewards\.{section}\.{key}: Input should be "
                                              r"less than or equal to 1000000"):
            config_from_dict({"rewards": {section: {key: 1e308}}})
    with pytest.raises(ConfigError, match=r"science\.w_information"):
        config_from_dict({"science": {"w_information": 1e7}})
    top = config_from_dict({"rewards": {"scout": {"w_info": 1e6, "w_route": 1e6}}})
    from lsrc_env import scout_rover_v0

    env = scout_rover_v0.parallel_env(top, overrides={"map": {"resolution_m": 0.5}})
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(5):
        rewards = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})[1]
        assert all(math.isfinite(r) for r in rewards.values()), rewards


def test_rover_nav_survey_arguments_are_checked(monkeypatch):
    """A survey region of 1e300 m or a lane spacing of 1e-9 m asked for a list of 1e300 lanes
    (MemoryError); a region off the field sent the scout off it; a string region failed in
    float()."""
    from lsrc_env.views.gymnasium import RoverNavEnv

    with pytest.raises(TooLargeError, match=r"boustrophedon of 1e\+300 lanes .* 2\.7e\+287 PiB"
                                            r".*wider lane spacing"):
        RoverNavEnv(overrides=SMALL, survey_region=[0, 1e300, 0, 1])
    with pytest.raises(TooLargeError, match="boustrophedon of 5e.08 lanes"):
        RoverNavEnv(overrides=SMALL, survey_lane_spacing_m=1e-9)
    for bad in ("abc", [0, 1, 2], [0, math.nan, 0, 1]):
        with pytest.raises(ValueError, match=r"region must be 4 finite numbers"):
            RoverNavEnv(overrides=SMALL, survey_region=bad)
    env = RoverNavEnv(overrides=SMALL, survey_region=[1, 50, 1, 5])
    with pytest.raises(ValueError, match=r"survey_region \[1, 50, 1, 5\] must lie on the field "
                                         r"\[0, 10, 0, 15\]"):
        env.reset(seed=0)
    env = RoverNavEnv(overrides=SMALL, survey_region=[1, 4, 1, 5])
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)


def test_team_and_batch_sizes_are_refused_before_they_are_built(monkeypatch):
    """``n_scouts=10**30`` built a list of 1e30 scout configs before the config's limit of 8
    was checked (MemoryError; found by tests/test_fuzz.py); ``ScoutCoverageVectorEnv(10**30)``
    built sub-envs until memory ran out."""
    from lsrc_env import scout_rover_v0
    from lsrc_env.config import MAX_TEAM, episode_bytes
    from lsrc_env.views.vector import ScoutCoverageVectorEnv

    for name in ("n_scouts", "n_rovers"):
        with pytest.raises(ValueError, match=rf"{name} must be at most {MAX_TEAM}, got 1000"):
            scout_rover_v0.parallel_env(**{name: 10**30})
    assert len(scout_rover_v0.parallel_env(n_rovers=MAX_TEAM).core.rover_names) == MAX_TEAM
    with pytest.raises(TooLargeError, match=r"1e\+30 sub-envs .* is too large.*num_envs"):
        ScoutCoverageVectorEnv(10**30)
    per_env = episode_bytes(load_config("white_sands"))
    assert 1e6 < per_env < 1e7  # a field of 100 x 150 cells and a map of 40 x 60
    # The batched engine's estimate also holds the exact maps' factors for the whole budget.
    one = ScoutCoverageVectorEnv(1)
    per_field = one.engine.estimate_bytes()
    one.close()
    assert per_field > per_env
    monkeypatch.setenv(MEMORY_LIMIT_ENV, str(3.5 * per_field / 1024**3))
    with pytest.raises(TooLargeError, match="4 sub-envs"):
        ScoutCoverageVectorEnv(4)
    ScoutCoverageVectorEnv(3).close()


def test_refitting_after_every_footstep_waits_for_two():
    """``map.fit_every: 1`` asked for a kernel fit after the first footstep and the step
    raised "fitting hyperparameters needs at least 2 measurements" (found by
    tests/test_fuzz.py)."""
    from lsrc_env import scout_rover_v0

    env = scout_rover_v0.parallel_env(overrides={"map": {"resolution_m": 0.5, "fit_every": 1},
                                                 "rovers": []})
    env.reset(seed=1)
    fits = []
    while env.core.episode.mapper.n_measurements < 3:
        env.step({"scout_0": np.array([0.6, 0.4], np.float32)})
        fits.append((env.core.episode.mapper.n_measurements,
                     env.core.episode.mapper.hyperparameter_fit is not None))
    assert fits[-1][1] and all(fitted == (n >= 2) for n, fitted in fits), fits
