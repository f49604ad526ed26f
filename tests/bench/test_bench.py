"""The planner benchmark (issue 6, part A): backends agree row for row, interrupted sweeps
resume without redoing finished runs, a planner of one's own plugs in, the CSV schema, and
the confidence intervals."""

from __future__ import annotations

import csv
import io
import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from lsrc_env.bench import (
    COLUMNS,
    KEY_COLUMNS,
    WALL_CLOCK_COLUMNS,
    Plugin,
    RoverSpec,
    Scenario,
    SweepSpec,
    run_sweep,
    summarise,
    t_interval,
    wilson_interval,
)
from lsrc_env.bench.metrics import COLUMN_NAMES, format_row, parse_row
from lsrc_env.bench.store import RunStore
from lsrc_env.bench.sweep import DEFAULT_PLANNERS
from lsrc_env.cli import main
from lsrc_env.config import load_config, merge_overrides
from lsrc_env.missions.run import run_mission
from lsrc_env.planning import Planner, register_planner

ROOT = Path(__file__).resolve().parents[2]

# The planner of the notes' example (docs/bench.md), as a user's own file.
PLUGIN_SOURCE = '''\
from dataclasses import dataclass

import numpy as np

from lsrc_env.planning import Planner, register_planner, time_parametrise


@register_planner("straight_slow")
@dataclass(frozen=True)
class StraightSlow(Planner):
    """Straight to each goal, like ``naive``, but cruising at ``speed_mps``."""

    speed_mps: float = 0.2

    def _plan(self, start_xy, goals_xy, maps):
        vertices = np.vstack([start_xy, goals_xy])
        return time_parametrise(vertices, np.zeros(len(vertices)), self.speed_mps, 1.0, 0.01,
                                goals_total=len(goals_xy))
'''


def strip_wall_clock(rows):
    return [{k: v for k, v in r.items() if k not in WALL_CLOCK_COLUMNS} for r in rows]


def same(rows_a, rows_b) -> bool:
    """Row-for-row equality without the wall-clock columns (NaN equals NaN)."""
    def canon(rows):
        return [{k: ("nan" if isinstance(v, float) and math.isnan(v) else v)
                 for k, v in r.items()} for r in strip_wall_clock(rows)]

    return canon(rows_a) == canon(rows_b)


def csv_rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        reader = csv.reader(fh)
        assert tuple(next(reader)) == COLUMN_NAMES
        return [parse_row(fields) for fields in reader]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A 6 m x 6 m procedural field on a 0.5 m map (the scout phase takes ~0.3 s), and a
    user's planner module file."""
    d = tmp_path_factory.mktemp("bench_inputs")
    cfg = merge_overrides(load_config(ROOT / "configs/procedural.yaml"),
                          {"scenario": {"procedural": {"width_m": 6.0, "height_m": 6.0}},
                           "map": {"resolution_m": 0.5}})
    config_path = d / "tiny.yaml"
    config_path.write_text(yaml.safe_dump(cfg.model_dump(mode="json")))
    plugin_path = d / "my_planners.py"
    plugin_path.write_text(PLUGIN_SOURCE)
    return {"config": cfg, "config_path": config_path, "plugin": str(plugin_path)}


@pytest.fixture(scope="module")
def spec(tiny):
    """2 rovers x 2 seeds x 4 planners (the three built-ins and the plugin): 4 cells, 16 runs."""
    return SweepSpec(scenarios=(Scenario("tiny", tiny["config"]),), seeds=(0, 1),
                     planners=(*DEFAULT_PLANNERS, "straight_slow"),
                     rovers=(RoverSpec("rhex", 40.0), RoverSpec("rhex", 20.0)),
                     plugins=(Plugin.resolve(tiny["plugin"]),))


@pytest.fixture(scope="module")
def reference(spec, tmp_path_factory):
    """The sweep run in this process, one cell after the other."""
    out = tmp_path_factory.mktemp("bench_ref")
    return run_sweep(spec, out, workers=1, progress=False)


# ------------------------------------------------------------------ backends
def test_process_pool_gives_the_rows_of_the_serial_run(spec, reference, tmp_path):
    pooled = run_sweep(spec, tmp_path, workers=2, progress=False)
    assert pooled.n_run == len(pooled.rows) == 16 and pooled.n_resumed == 0
    assert same(pooled.rows, reference.rows)
    # The file itself is sorted by key whatever order the runs finished in.
    on_disk = csv_rows(pooled.csv_path)
    assert [tuple(r[k] for k in KEY_COLUMNS) for r in on_disk] == sorted(
        tuple(r[k] for k in KEY_COLUMNS) for r in reference.rows)
    assert same(on_disk, csv_rows(reference.csv_path))


@pytest.fixture(scope="module")
def ray_instance():
    ray = pytest.importorskip("ray", reason="the ray extra is not installed "
                                            "(pip install 'lsrc_env[ray]')")
    ray.init(num_cpus=2, include_dashboard=False, logging_level="ERROR")
    yield ray
    ray.shutdown()


@pytest.mark.ray
def test_ray_gives_the_rows_of_the_local_backend(ray_instance, spec, reference, tmp_path):
    # The plugin reaches the Ray workers as source text (no shared file system needed).
    result = run_sweep(spec, tmp_path, backend="ray", progress=False)
    assert ray_instance.is_initialized()  # an instance it did not start is left running
    assert result.n_run == 16
    assert same(result.rows, reference.rows)


def test_bench_rows_are_the_mission_results(tiny, reference):
    # ``lsrc mission`` on the same config and seed drives the same rover on the same scouted
    # state: the benchmark measures what the mission reports.
    out = run_mission(tiny["config_path"], seed=1, out_dir=None, progress=False,
                      figures=False)
    rows = {r["planner"]: r for r in reference.rows
            if r["seed"] == 1 and r["rover"] == "rhex:20"}
    for res in out["results"]:
        row = rows[res.planner]
        assert (row["goals_reached"], row["goals_total"], row["immobilised"]) == (
            res.goals_reached, res.goals_total, res.stuck)
        assert (row["time_s"], row["path_length_m"], row["slip_max"]) == (
            res.time_s, res.path_length_m, res.max_slip)


# ------------------------------------------------------------------ resume
def test_interrupted_sweep_resumes_without_redoing_finished_runs(spec, reference, tmp_path,
                                                                monkeypatch):
    append = RunStore.append
    calls = []

    def append_then_interrupt(self, row):
        if len(calls) == 5:
            raise KeyboardInterrupt  # Ctrl-C after five runs were saved
        calls.append(row)
        append(self, row)

    monkeypatch.setattr(RunStore, "append", append_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, tmp_path, workers=1, progress=False)
    monkeypatch.setattr(RunStore, "append", append)
    saved = csv_rows(tmp_path / "runs.csv")
    assert len(saved) == 5
    resumed = run_sweep(spec, tmp_path, workers=1, progress=False)
    assert (resumed.n_resumed, resumed.n_run) == (5, 11)
    assert same(resumed.rows, reference.rows)
    # The saved runs were not run again: their wall-clock planning times are the first run's.
    by_key = {tuple(r[k] for k in KEY_COLUMNS): r for r in resumed.rows}
    for row in saved:
        assert by_key[tuple(row[k] for k in KEY_COLUMNS)]["planning_time_s"] == \
            row["planning_time_s"]
    again = run_sweep(spec, tmp_path, workers=1, progress=False)
    assert again.n_run == 0 and again.rows == resumed.rows


def test_torn_last_line_is_dropped_and_that_run_redone(spec, reference, tmp_path):
    text = reference.csv_path.read_text()
    lines = text.splitlines(keepends=True)
    torn = "".join(lines[:-1]) + lines[-1][: len(lines[-1]) // 2]  # killed mid-write
    (tmp_path / "runs.csv").write_text(torn)
    result = run_sweep(spec, tmp_path, workers=1, progress=False)
    assert result.dropped_torn_line
    assert (result.n_resumed, result.n_run) == (15, 1)
    assert same(result.rows, reference.rows)
    assert (tmp_path / "runs.csv").read_text().endswith("\n")
    assert same(csv_rows(tmp_path / "runs.csv"), csv_rows(reference.csv_path))


def test_killed_sweep_leaves_only_whole_lines_and_resumes(tiny, spec, reference, tmp_path):
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "lsrc_env.cli", "bench", "planners", "--config",
           str(tiny["config_path"]), "--seeds", "2", "--rovers", "rhex:40,rhex:20",
           "--planners", "naive,potential_field,grid,straight_slow", "--import",
           tiny["plugin"], "--workers", "1", "--no-plots", "--out", str(out)]
    env = os.environ | {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    csv_path = out / "runs.csv"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        if csv_path.exists() and csv_path.read_text().count("\n") >= 2:  # header + a run
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL  # killed mid-sweep, not finished
    text = csv_path.read_text()
    assert text.endswith("\n")  # every saved run is a whole line
    n_saved = len(csv_rows(csv_path))
    assert 1 <= n_saved < 16
    assert main([*cmd[3:]]) == 0
    assert same(csv_rows(csv_path), csv_rows(reference.csv_path))


def test_changed_config_is_not_resumed_into_the_same_folder(spec, reference, tmp_path):
    (tmp_path / "runs.csv").write_text(reference.csv_path.read_text())
    scenario = spec.scenarios[0]
    changed = Scenario("tiny", merge_overrides(scenario.config, {"limits": {"dt_s": 0.25}}))
    other = SweepSpec(scenarios=(changed,), seeds=spec.seeds, planners=spec.planners,
                      rovers=spec.rovers, plugins=spec.plugins)
    with pytest.raises(ValueError, match="under another config"):
        run_sweep(other, tmp_path, workers=1, progress=False)


def test_one_sweep_per_folder_at_a_time(tmp_path):
    with RunStore(tmp_path / "runs.csv"):
        with pytest.raises(ValueError, match="another sweep"):
            RunStore(tmp_path / "runs.csv")


def test_scenarios_are_config_files_or_field_swaps(tiny):
    path = str(tiny["config_path"])
    # Config files alone never read the base config (here: a file that does not exist).
    only_files = SweepSpec.from_args("no/such/base.yaml", scenarios=[path], seeds=2)
    assert [s.label for s in only_files.scenarios] == ["tiny"]
    assert only_files.scenarios[0].config == tiny["config"] and only_files.seeds == (0, 1)
    # A scenario name swaps the field of the base and keeps its agents and limits.
    swapped = SweepSpec.from_args(path, scenarios=["white_sands"], seeds=1).scenarios[0]
    assert swapped.label == "white_sands" and swapped.config.scenario.name == "white_sands"
    assert swapped.config.scouts == tiny["config"].scouts
    assert swapped.config.limits == tiny["config"].limits
    # Without --rovers each scenario's mission rover, labelled TYPE:PAYLOAD_KG.
    assert [c.rover for c in only_files.cells()] == ["rhex:20", "rhex:20"]
    with pytest.raises(ValueError, match="scenarios must be distinct"):
        SweepSpec.from_args(path, scenarios=[path, path])


# ------------------------------------------------------------------ a planner of one's own
def test_custom_planner_plugs_in_from_the_command_line(tiny, tmp_path, capsys):
    argv = ["bench", "planners", "--config", str(tiny["config_path"]), "--seeds", "2",
            "--rovers", "rhex:40", "--planners", "naive,straight_slow", "--import",
            tiny["plugin"], "--workers", "2", "--out", str(tmp_path)]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "| tiny     | rhex:40 | straight_slow |" in printed
    rows = csv_rows(tmp_path / "runs.csv")
    assert {r["planner"] for r in rows} == {"naive", "straight_slow"}
    assert not any(r["error"] for r in rows)
    for seed in (0, 1):
        naive, slow = (next(r for r in rows if r["seed"] == seed and r["planner"] == p)
                       for p in ("naive", "straight_slow"))
        # The same straight line at 0.2 m/s against the RHex's 0.35 m/s: the same outcome
        # and length, more time. Where it is immobilised, the slower rover is declared stuck
        # a little earlier on the way into the soft ground (less than 5 cm in 10 s is a
        # smaller slip at a smaller command), never later.
        assert (slow["goals_reached"], slow["immobilised"]) == (naive["goals_reached"],
                                                                naive["immobilised"])
        if naive["immobilised"]:
            assert naive["path_length_m"] - 0.5 < slow["path_length_m"] <= (
                naive["path_length_m"] + 1e-9)
        else:
            assert slow["path_length_m"] == pytest.approx(naive["path_length_m"], rel=0.05)
        if naive["success"]:
            assert slow["time_to_goals_s"] > 1.2 * naive["time_to_goals_s"]
    for name in ("summary.csv", "summary.md"):
        assert "straight_slow" in (tmp_path / name).read_text()
    assert (tmp_path / "summary.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("extra, message", [
    (["--planners", "naive,nonesuch"], "unknown planners ['nonesuch']"),
    (["--import", "no_such_planner_module_xyz"], "cannot import planner module"),
    (["--rovers", "tank:10"], "rover type must be one of"),
    (["--rovers", "rhex:heavy"], "payload after ':' must be a number"),
    (["--scenarios", "mars"], "must be a config file (.yaml), a shipped config"),
    (["--ray-address", "auto"], "--ray-address needs --backend ray"),
])
def test_bad_arguments_exit_2_naming_the_problem(tiny, tmp_path, capsys, extra, message):
    argv = ["bench", "planners", "--config", str(tiny["config_path"]), "--out",
            str(tmp_path / "out"), *extra]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("lsrc bench: error:") and message in err
    assert not (tmp_path / "out").exists()


@register_planner("test_bench_raises")
@dataclass(frozen=True)
class _Raises(Planner):
    def _plan(self, start_xy, goals_xy, maps):
        raise RuntimeError("no path\ntoday")


def test_a_failing_planner_is_a_row_not_a_crash(tiny, tmp_path):
    spec = SweepSpec(scenarios=(Scenario("tiny", tiny["config"]),), seeds=(1,),
                     planners=("test_bench_raises", "naive"))
    result = run_sweep(spec, tmp_path, workers=1, progress=False)
    bad, naive = result.rows
    assert (bad["outcome"], bad["success"], bad["error"]) == (
        "error", False, "RuntimeError: no path today")  # one CSV line
    assert math.isnan(bad["path_length_m"]) and bad["goals_total"] == naive["goals_total"] > 0
    assert naive["error"] == "" and result.n_errors == 1
    # An error is no outcome on the ground: counted in "errors", left out of the rates.
    summary = {s["metric"]: s for s in summarise(result.rows)
               if s["planner"] == "test_bench_raises"}
    assert summary["errors"]["estimate"] == 1 and summary["errors"]["n"] == 1
    assert summary["success"]["n"] == 0 and math.isnan(summary["success"]["estimate"])


# ------------------------------------------------------------------ schema and metrics
def test_runs_csv_schema_and_metric_invariants(spec, reference):
    rows = csv_rows(reference.csv_path)
    keys = [tuple(r[k] for k in KEY_COLUMNS) for r in rows]
    assert sorted(keys) == sorted((s, rv, p, seed) for s in ("tiny",)
                                  for rv in ("rhex:40", "rhex:20")
                                  for p in spec.planners for seed in (0, 1))
    dt = spec.scenarios[0].config.limits.dt_s
    for r in rows:
        assert r["error"] == ""
        assert r["success"] == (r["goals_reached"] == r["goals_total"] > 0
                                and not r["immobilised"])
        assert r["outcome"] in ("success", "immobilised", "plan_ended", "time_limit")
        assert (r["outcome"] == "success") == r["success"]
        assert (r["outcome"] == "immobilised") == r["immobilised"]
        assert math.isnan(r["time_to_goals_s"]) != r["success"]
        assert 0.0 <= r["p_stuck_max"] <= 1.0 and 0.0 <= r["slip_max"] <= 1.0
        # Integrals over the run's steps are bounded by the maxima times the duration.
        assert r["p_stuck_cum_s"] <= r["p_stuck_max"] * r["time_s"] + 1e-9
        assert r["slip_cum_s"] <= r["time_s"] + 1e-9
        assert r["time_s"] / dt == pytest.approx(round(r["time_s"] / dt))
        assert r["science_reward"] <= r["science_available"] + 1e-12
        if r["success"]:
            assert r["science_reward"] == pytest.approx(r["science_available"])
        assert r["mean_speed_mps"] * r["time_s"] == pytest.approx(r["path_length_m"],
                                                                  abs=1e-6)
    # The scout phase is shared by the planners of a cell: same map, same targets.
    for seed in (0, 1):
        for rover in ("rhex:40", "rhex:20"):
            cell = [r for r in rows if (r["seed"], r["rover"]) == (seed, rover)]
            for col in ("footsteps", "goals_total", "science_available", "config_sha"):
                assert len({r[col] for r in cell}) == 1, col
    # The two rovers see different risk, so the benchmark separates them.
    assert {r["config_sha"] for r in rows if r["rover"] == "rhex:40"} != \
        {r["config_sha"] for r in rows if r["rover"] == "rhex:20"}


def test_columns_are_documented_with_kinds():
    assert COLUMN_NAMES[:4] == ("scenario", "rover", "planner", "seed")
    assert KEY_COLUMNS == COLUMN_NAMES[:4]
    assert len(set(COLUMN_NAMES)) == len(COLUMNS)
    assert {c.kind for c in COLUMNS} <= {"str", "int", "bool", "float"}
    assert all(c.doc for c in COLUMNS)


_text = st.text(alphabet=st.characters(blacklist_characters="\r\n",
                                       blacklist_categories=("Cs",)), max_size=20)


@settings(max_examples=60, deadline=None)
@given(st.fixed_dictionaries({c.name: {
    "str": _text, "int": st.integers(-10**9, 10**9), "bool": st.booleans(),
    "float": st.floats(allow_infinity=False)}[c.kind] for c in COLUMNS}))
def test_row_round_trips_exactly_through_one_csv_line(row):
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(format_row(row))
    line = buf.getvalue()
    assert line.count("\n") == 1 and line.endswith("\n")  # one line, whatever the text
    back = parse_row(next(csv.reader(io.StringIO(line))))
    assert same([back], [row])


# ------------------------------------------------------------------ confidence intervals
def test_wilson_interval_known_values():
    # Wilson (1927) 95 % intervals: 8/10 -> (0.490, 0.943); 0/10 and 10/10 have the
    # closed-form outer ends z^2 / (n + z^2) = 0.2775.
    np.testing.assert_allclose(wilson_interval(8, 10), (0.4902, 0.9433), atol=5e-5)
    np.testing.assert_allclose(wilson_interval(0, 10), (0.0, 0.2775), atol=5e-5)
    np.testing.assert_allclose(wilson_interval(10, 10), (0.7225, 1.0), atol=5e-5)
    np.testing.assert_allclose(wilson_interval(50, 100), (0.4038, 0.5962), atol=5e-5)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))
    with pytest.raises(ValueError, match="successes <= n"):
        wilson_interval(3, 2)
    with pytest.raises(ValueError, match="confidence"):
        wilson_interval(1, 2, confidence=1.0)


@given(st.integers(1, 500).flatmap(lambda n: st.tuples(st.integers(0, n), st.just(n))))
def test_wilson_interval_holds_the_rate_and_mirrors(kn):
    k, n = kn
    lo, hi = wilson_interval(k, n)
    assert 0.0 <= lo <= k / n <= hi <= 1.0
    lo_m, hi_m = wilson_interval(n - k, n)
    assert (lo, hi) == pytest.approx((1 - hi_m, 1 - lo_m), abs=1e-12)


def test_t_interval_known_values():
    # 1..5: mean 3, s = 1.5811, t(0.975, 4) = 2.7764 -> 3 ± 1.9632.
    mean, lo, hi, n = t_interval([1, 2, 3, 4, 5])
    assert (mean, n) == (3.0, 5)
    np.testing.assert_allclose((lo, hi), (1.0368, 4.9632), atol=5e-5)
    mean, lo, hi, n = t_interval([2.0, math.nan, 4.0])  # NaN: undefined, skipped
    assert (mean, n) == (3.0, 2)
    np.testing.assert_allclose((lo, hi), (3 - 12.7062, 3 + 12.7062), atol=5e-4)
    mean, lo, hi, n = t_interval([7.0])
    assert mean == 7.0 and n == 1 and math.isnan(lo) and math.isnan(hi)


def test_summary_of_known_rows():
    base = {"scenario": "s", "rover": "r", "planner": "p", "immobilised": False,
            "outcome": "success", "stalls": 0,
            "goals_reached": 1, "time_s": 1.0, "p_stuck_max": 0.0, "p_stuck_cum_s": 0.0,
            "slip_max": 0.0, "slip_cum_s": 0.0, "science_reward": 0.0,
            "planning_time_s": 0.0}
    rows = [base | {"seed": i, "success": i < 8, "path_length_m": float(i + 1),
                    "time_to_goals_s": 10.0 if i < 8 else math.nan,
                    "stalls": int(i == 9)} for i in range(10)]
    summary = {s["metric"]: s for s in summarise(rows)}
    assert summary["success"]["estimate"] == 0.8
    np.testing.assert_allclose((summary["success"]["ci_lo"], summary["success"]["ci_hi"]),
                               (0.4902, 0.9433), atol=5e-5)
    assert summary["stalled"]["estimate"] == 0.1 and summary["immobilised"]["estimate"] == 0
    assert summary["path_length_m"]["estimate"] == 5.5 and summary["path_length_m"]["n"] == 10
    # Time to the goals only over the 8 successful runs (all 10 s: a zero-width interval).
    assert summary["time_to_goals_s"]["n"] == 8
    assert summary["time_to_goals_s"]["ci_lo"] == summary["time_to_goals_s"]["ci_hi"] == 10.0
