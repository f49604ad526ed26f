"""The last hostile inputs: all-or-nothing outputs, nesting and size limits, overflow to inf,
a backend that does not start.

- Outputs (:mod:`lsrc_env.fileio`): every destination is checked before the work and before
  the first rename; the renames are one transaction (a failed one rolls the others back);
  errors name the destination given, never a temporary file.
- Configs and JSON files: a size limit checked before reading, a nesting-depth and a value
  limit checked before composing (:data:`lsrc_env.config.MAX_CONFIG_BYTES`, ``_DEPTH``,
  ``_NODES``); measurement logs name an over-long field.
- Areas, lengths, cell counts and figures from user coordinates near the float limit: named
  errors, never inf in a file.
- ``lsrc bench --backend ray`` whose Ray does not start: one line naming the backend and what
  to try, nothing in ``--out``.

The property-based versions of these classes: tests/test_fuzz.py.
"""

from __future__ import annotations

import errno
import importlib.util
import json
import os
import stat
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import small_procedural_config

from lsrc_env import fileio
from lsrc_env.cli import main
from lsrc_env.config import (
    MAX_CONFIG_BYTES,
    MAX_CONFIG_DEPTH,
    MAX_CONFIG_NODES,
    ConfigError,
    load_config,
    parse_yaml,
    read_json,
)
from lsrc_env.fileio import OutputError, atomic_write_text, check_outputs, staged_outputs
from lsrc_env.sensing.logs import LogFormatError, read_measurement_log, write_alpha_csv

ROOT = Path(__file__).resolve().parents[1]


def lsrc(capsys, *argv) -> tuple[int, str, str]:
    """``lsrc argv`` in-process: (exit status, stdout, stderr)."""
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def one_error_line(result, command: str, *fragments: str) -> str:
    """Exit 2 and exactly one stderr line ``lsrc <command>: error: ...`` with ``fragments``,
    naming no temporary file."""
    code, _out, err = result
    assert code == 2, err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"lsrc {command}: error: "), err
    assert ".tmp" not in lines[0] and "Traceback" not in err, lines[0]
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])
    return lines[0]


def snapshot(folder: Path) -> dict[str, object]:
    """Every entry under ``folder``: file bytes, ``"dir"`` or a symlink's target."""
    out: dict[str, object] = {}
    for p in sorted(folder.rglob("*")):
        key = str(p.relative_to(folder))
        if p.is_symlink():
            out[key] = ("link", os.readlink(p))
        elif p.is_dir():
            out[key] = "dir"
        else:
            out[key] = p.read_bytes()
    return out


@pytest.fixture(scope="module")
def small_map(tmp_path_factory) -> Path:
    """A strength map written by ``lsrc map`` from 30 footsteps over 4 m x 3 m."""
    d = tmp_path_factory.mktemp("outputs_map")
    rng = np.random.default_rng(3)
    xy = np.column_stack([rng.uniform(0, 4, 30), rng.uniform(0, 3, 30)])
    write_alpha_csv(d / "log.csv", xy, rng.uniform(0.5, 3.0, 30), r2=rng.uniform(0.5, 1, 30))
    assert main(["map", "--log", str(d / "log.csv"), "--resolution", "0.5",
                 "--out", str(d / "map.npz")]) == 0
    return d / "map.npz"


def _argv(command: str, small_map: Path, out: Path) -> list:
    """A working argv of ``command`` writing ``out`` (and the .png beside it)."""
    return {"map": ["map", "--log", small_map.parent / "log.csv", "--resolution", "0.5",
                    "--out", out],
            "risk": ["risk", "--map", small_map, "--rover", "wheeled", "--out", out],
            "sweep": ["sweep", "--map", small_map, "--payload-kg", "0", "50", "--out", out],
            "science": ["science", "--map", small_map, "--n-targets", "2", "--out", out]
            }[command]


# ------------------------------------------------------------------ all-or-nothing outputs
@pytest.mark.parametrize("existing", [False, True], ids=["new", "existing"])
@pytest.mark.parametrize("command, suffix", [("map", ".npz"), ("risk", ".npz"),
                                             ("sweep", ".csv"), ("science", ".npz")])
def test_a_png_that_is_a_directory_leaves_the_data_file_as_it_was(capsys, tmp_path, small_map,
                                                                 command, suffix, existing):
    """The 5 cases of the hostile campaign: X.png an existing directory left a new X.npz
    behind, or replaced an existing one, because the renames ran one by one."""
    out = tmp_path / f"x{suffix}"
    if existing:
        out.write_bytes(b"the previous result")
    (tmp_path / "x.png").mkdir()
    (tmp_path / "x.png" / "inside").write_text("kept")
    before = snapshot(tmp_path)
    one_error_line(lsrc(capsys, *_argv(command, small_map, out)), command,
                   f"cannot write {tmp_path / 'x.png'}", "directory")
    assert snapshot(tmp_path) == before


def test_record_onto_a_directory_names_the_destination_not_the_temp_file(capsys, tmp_path,
                                                                         small_map):
    (tmp_path / "v.mp4").mkdir()
    (tmp_path / "x.mcap").mkdir()
    before = snapshot(tmp_path)
    one_error_line(lsrc(capsys, "record", "--steps", "2", "--out", tmp_path / "v.mp4"),
                   "record", f"cannot write {tmp_path / 'v.mp4'}: it is a directory")
    one_error_line(lsrc(capsys, "record", "--from-log", small_map.parent / "log.csv",
                        "--mcap", tmp_path / "x.mcap"), "record",
                   f"cannot write {tmp_path / 'x.mcap'}: it is a directory")
    assert snapshot(tmp_path) == before


def test_a_read_only_destination_is_refused_also_for_root(capsys, tmp_path, small_map):
    """A file without write bits is read-only for everybody: refused even where os.access
    says yes (root), and left as it was."""
    out = tmp_path / "r.npz"
    out.write_bytes(b"keep me")
    out.chmod(0o444)
    before = snapshot(tmp_path)
    one_error_line(lsrc(capsys, *_argv("risk", small_map, out)), "risk",
                   f"cannot write {out}: the file is read-only")
    assert snapshot(tmp_path) == before


def test_destinations_that_are_not_files_are_refused_before_any_work(tmp_path):
    (tmp_path / "a_file").write_text("x")
    os.mkfifo(tmp_path / "pipe.csv")
    cases = {tmp_path / "a_file" / "x.npz": "a_file is a file, not a folder",
             tmp_path / "a_file" / "deeper" / "x.npz": "a_file is a file, not a folder",
             tmp_path / "pipe.csv": "not a regular file",
             Path("/dev/null"): "not a regular file"}
    for dest, fragment in cases.items():
        with pytest.raises(OutputError, match=fragment) as err:
            check_outputs([tmp_path / "fine.csv", dest])
        assert err.value.destination == str(dest)
        assert str(err.value).startswith(f"cannot write {dest}: ")
    # A folder still to be made is fine when the nearest existing one is writable.
    check_outputs([tmp_path / "new" / "sub" / "x.npz"])
    assert not (tmp_path / "new").exists() and not list(tmp_path.glob(".*"))


def test_an_unwritable_folder_is_refused(tmp_path):
    folder = tmp_path / "locked"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        if os.access(folder, os.W_OK):
            pytest.skip("permissions are not enforced for this user (root)")
        with pytest.raises(OutputError, match="is not writable"):
            check_outputs([folder / "x.csv"])
    finally:
        folder.chmod(0o755)


@pytest.mark.parametrize("failing", [1, 2, 3])
def test_a_failed_rename_rolls_the_earlier_ones_back(tmp_path, monkeypatch, failing):
    """The k-th rename fails (a file system error, a destination gone bad meanwhile): the
    renamed ones get their old content back, a new one is removed, no temp or backup
    file stays, and the error names the destination whose rename failed."""
    dests = [tmp_path / "a.npz", tmp_path / "b.png", tmp_path / "c.json"]
    dests[0].write_bytes(b"old a")
    dests[2].write_bytes(b"old c")  # b.png is new
    before = snapshot(tmp_path)
    real = os.replace
    calls = []

    def replace(src, dst):
        calls.append(dst)
        if len(calls) == failing:
            raise OSError(errno.EIO, "Input/output error", os.fspath(src), None,
                          os.fspath(dst))
        return real(src, dst)

    with pytest.raises(OutputError) as err:
        with staged_outputs(*dests) as tmps:
            for tmp, dest in zip(tmps, dests):
                tmp.write_bytes(b"new " + dest.name.encode())
            monkeypatch.setattr(fileio.os, "replace", replace)
    monkeypatch.undo()
    msg = str(err.value)
    assert msg.startswith(f"cannot write {dests[failing - 1]}: Input/output error"), msg
    assert "no output was changed" in msg
    assert snapshot(tmp_path) == before
    # The same transaction without the failure puts all three in place.
    with staged_outputs(*dests) as tmps:
        for tmp, dest in zip(tmps, dests):
            tmp.write_bytes(b"new " + dest.name.encode())
    assert {p.name: p.read_bytes() for p in dests} == {
        "a.npz": b"new a.npz", "b.png": b"new b.png", "c.json": b"new c.json"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.npz", "b.png", "c.json"]


def test_a_rollback_that_fails_says_where_the_old_content_is(tmp_path, monkeypatch):
    dests = [tmp_path / "a.csv", tmp_path / "b.csv"]
    for d in dests:
        d.write_text(f"old {d.name}")
    real = os.replace
    calls = []

    def replace(src, dst):
        calls.append(dst)
        if len(calls) >= 2:  # the second rename and the rollback of the first
            raise OSError(errno.EIO, "Input/output error", os.fspath(src), None,
                          os.fspath(dst))
        return real(src, dst)

    with pytest.raises(OutputError) as err:
        with staged_outputs(*dests) as tmps:
            for tmp in tmps:
                tmp.write_text("new")
            monkeypatch.setattr(fileio.os, "replace", replace)
    monkeypatch.undo()
    msg = str(err.value)
    assert f"cannot write {dests[1]}" in msg and "could not undo" in msg
    kept = Path(msg.split("its old content is in ")[1].rstrip(")"))
    assert kept.read_text() == "old a.csv"  # nothing lost: the old file is named
    assert dests[1].read_text() == "old b.csv"


def test_a_destination_that_becomes_a_directory_during_the_work_changes_nothing(tmp_path):
    dests = [tmp_path / "m.npz", tmp_path / "m.png"]
    dests[0].write_bytes(b"old")
    before = snapshot(tmp_path)
    with pytest.raises(OutputError, match=f"cannot write {dests[1]}: it is a directory"):
        with staged_outputs(*dests) as tmps:
            for tmp in tmps:
                tmp.write_bytes(b"new")
            dests[1].mkdir()  # another process, while the command worked
    before["m.png"] = "dir"
    assert snapshot(tmp_path) == before


def test_an_error_on_a_temp_file_names_its_destination(tmp_path):
    dest = tmp_path / "s.csv"
    with pytest.raises(OutputError) as err:
        with staged_outputs(dest, tmp_path / "s.png") as (tmp, _):
            raise OSError(errno.ENOSPC, "No space left on device", str(tmp))
    assert str(err.value) == f"cannot write {dest}: No space left on device"
    assert not list(tmp_path.iterdir())


def test_a_symlink_destination_on_another_file_system_keeps_the_link(tmp_path):
    """The temp file sits beside the link's target, so the rename stays on the target's
    file system (no EXDEV) and the link is kept."""
    other = Path("/dev/shm")
    if not other.is_dir() or os.stat(other).st_dev == os.stat(tmp_path).st_dev:
        pytest.skip("no second file system at /dev/shm")
    target = other / f"lsrc_outputs_test_{os.getpid()}.csv"
    target.write_text("old")
    try:
        link = tmp_path / "s.csv"
        link.symlink_to(target)
        with staged_outputs(link, tmp_path / "s.png") as (csv_tmp, png_tmp):
            assert csv_tmp.parent == other
            csv_tmp.write_text("new")
            png_tmp.write_bytes(b"png")
        assert link.is_symlink() and os.readlink(link) == str(target)
        assert target.read_text() == "new" and (tmp_path / "s.png").read_bytes() == b"png"
        assert not [p for p in other.glob(f".{target.name}.*")]
    finally:
        target.unlink(missing_ok=True)


def test_atomic_write_refuses_a_directory_by_its_name(tmp_path):
    (tmp_path / "out.json").mkdir()
    with pytest.raises(OutputError, match=f"cannot write {tmp_path / 'out.json'}: it is a "):
        atomic_write_text(tmp_path / "out.json", "{}")


@pytest.mark.parametrize("command", ["mission", "bench", "evaluate"])
def test_folder_commands_check_every_output_before_they_run(capsys, tmp_path, monkeypatch,
                                                            command):
    """A figure name taken by a directory is refused before the runs (which take minutes):
    the run functions are never called, nothing is written."""
    cfg = small_procedural_config(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    blocked = {"mission": "maps.png", "bench": "summary.png", "evaluate": "comparison.png"}
    (out / blocked[command]).mkdir()
    before = snapshot(tmp_path)

    def never(*args, **kwargs):
        raise AssertionError("the run started before the outputs were checked")

    import lsrc_env.bench.sweep
    import lsrc_env.cli.evaluate
    import lsrc_env.missions.run

    monkeypatch.setattr(lsrc_env.missions.run, "_single_mission", never)
    monkeypatch.setattr(lsrc_env.bench.sweep, "start_backend", never)
    monkeypatch.setattr(lsrc_env.cli.evaluate, "evaluate", never)
    argv = {"mission": ["mission", "--config", cfg, "--out", out],
            "bench": ["bench", "planners", "--config", cfg, "--seeds", "1", "--planners",
                      "naive", "--out", out],
            "evaluate": ["evaluate", "--policy", "random", "--episodes", "1", "--config", cfg,
                         "--no-progress", "--out", out]}[command]
    one_error_line(lsrc(capsys, *argv), command,
                   f"cannot write {out / blocked[command]}: it is a directory")
    assert snapshot(tmp_path) == before


def test_mission_outputs_name_every_file_a_mission_writes(tmp_path):
    from lsrc_env.missions.run import mission_outputs, run_mission

    cfg = small_procedural_config(tmp_path)
    run_mission(str(cfg), seed=1, out_dir=tmp_path / "m", progress=False, snapshots=True)
    written = sorted(p.name for p in (tmp_path / "m").iterdir())
    assert written == sorted(p.name for p in mission_outputs(tmp_path / "m", True, True))


def test_train_checks_its_outputs_before_training(tmp_path):
    spec = importlib.util.spec_from_file_location("train_script", ROOT / "train.py")
    train = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(train)
    from lsrc_env.training.config import load_train_config

    cfg = load_train_config(ROOT / "configs/train_scout.yaml").with_smoke()
    cfg = cfg.model_copy(update={"out_dir": str(tmp_path / "run")})
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "final_model.env.yaml").mkdir()
    with pytest.raises(OutputError, match="final_model.env.yaml: it is a directory"):
        train.train(cfg, progress=False)
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == ["final_model.env.yaml"]
    assert [p.name for p in train.model_outputs(Path("m.zip"), True)] == [
        "m.zip", "m.env.yaml", "m_replay_buffer.pkl"]


# ------------------------------------------------------------------ nesting and size
def _nested(depth: int, style: str) -> str:
    """A config whose ``limits`` value nests ``depth`` levels in all (the top mapping is the
    first)."""
    inner = depth - 1
    if style == "flow":
        return "limits: " + "[" * inner + "1" + "]" * inner + "\n"
    if style == "block":  # mappings one per line
        lines = ["limits:"] + [f"{'  ' * (i + 1)}k{i}:" for i in range(inner - 1)]
        return "\n".join(lines) + f"\n{'  ' * inner}k: 1\n"
    return "limits: " + "{a: [" * (inner // 2) + ("[1]" if inner % 2 else "1") \
        + "]}" * (inner // 2) + "\n"


@pytest.mark.parametrize("style", ["flow", "block", "mixed"])
def test_nesting_at_the_limit_is_read_and_beyond_it_is_refused(tmp_path, style):
    path = tmp_path / "deep.yaml"
    path.write_text(_nested(MAX_CONFIG_DEPTH, style))
    with pytest.raises(ConfigError) as err:  # read: the keys are wrong, not the depth
        load_config(path)
    assert "MAX_CONFIG_DEPTH" not in str(err.value) and "limits" in str(err.value)
    path.write_text(_nested(MAX_CONFIG_DEPTH + 1, style))
    with pytest.raises(ConfigError, match=f"nested more than {MAX_CONFIG_DEPTH} levels deep"):
        load_config(path)


def test_a_config_nested_3000_levels_deep_is_a_config_error(capsys, tmp_path):
    """Was a RecursionError traceback from the YAML reader (load_config and lsrc mission)."""
    for style in ("flow", "mixed"):
        path = tmp_path / f"deep_{style}.yaml"
        path.write_text(_nested(3000, style))
        t0 = time.perf_counter()
        with pytest.raises(ConfigError, match="MAX_CONFIG_DEPTH") as err:
            load_config(path)
        assert str(path) in str(err.value) and time.perf_counter() - t0 < 5
        one_error_line(lsrc(capsys, "mission", "--config", path, "--out", tmp_path / "m"),
                       "mission", str(path), f"nested more than {MAX_CONFIG_DEPTH} levels")
    unclosed = tmp_path / "unclosed.yaml"
    unclosed.write_text("limits: " + "[" * 3000 + "\n")
    with pytest.raises(ConfigError, match="MAX_CONFIG_DEPTH"):
        load_config(unclosed)
    assert not (tmp_path / "m").exists()


def test_aliases_count_with_what_they_stand_for():
    """Ten lines of aliases of aliases stand for 10^10 values (and an alias can nest a deep
    node deeper): both refused before anything is built."""
    laughs = ["a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"] + [
        f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]" for i in range(1, 10)]
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match=f"more than {MAX_CONFIG_NODES} values"):
        parse_yaml("\n".join(laughs), "<laughs>")
    assert time.perf_counter() - t0 < 1
    half = MAX_CONFIG_DEPTH // 2
    deep = "[" * half + "1" + "]" * half
    assert parse_yaml(f"a: &a {deep}\n", "<alias>") is not None
    with pytest.raises(ConfigError, match="MAX_CONFIG_DEPTH"):
        parse_yaml(f"a: &a {deep}\nb: {'[' * half}*a{']' * half}\n", "<alias>")


def test_a_config_above_the_size_limit_is_refused_before_it_is_read(tmp_path, monkeypatch):
    big = tmp_path / "big.yaml"
    with open(big, "wb") as fh:  # sparse: 4 GiB on no disk, and slow if it were read
        fh.truncate(4 * 1024**3)
    monkeypatch.setattr(Path, "read_text", lambda *a, **k: pytest.fail("read the file"))
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match=f"above the limit of {MAX_CONFIG_BYTES} bytes"):
        load_config(big)
    assert time.perf_counter() - t0 < 1
    with pytest.raises(ConfigError, match="MAX_CONFIG_BYTES"):
        parse_yaml("a: " + "1" * MAX_CONFIG_BYTES, "--set a")


def test_json_files_have_the_same_limits(tmp_path):
    path = tmp_path / "p.json"
    path.write_text(json.dumps({"policies": "shared", "note": "[" * 500}))
    assert read_json(path, "policy list")["policies"] == "shared"  # brackets in a string
    path.write_text("[" * 3000 + "]" * 3000)
    with pytest.raises(ConfigError, match=f"{path}: nested more than {MAX_CONFIG_DEPTH}"):
        read_json(path, "policy list")
    path.write_text('{"a": [1, 2,]}')
    with pytest.raises(ConfigError, match=r"p.json, line 1, column 13: not valid JSON"):
        read_json(path, "policy list")


def test_train_set_values_go_through_the_yaml_limits():
    spec = importlib.util.spec_from_file_location("train_script", ROOT / "train.py")
    train = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(train)
    assert train._deep_set({}, "ppo.n_steps=[1, 2]") == {"ppo": {"n_steps": [1, 2]}}
    with pytest.raises(ConfigError, match=r"--set 'a=\[\[\[.*MAX_CONFIG_DEPTH"):
        train._deep_set({}, "a=" + "[" * 3000)


def test_measurement_log_fields_and_lines_beyond_the_csv_limit_are_named(tmp_path):
    log = tmp_path / "log.csv"
    log.write_text("x,y,alpha_ncm3\n0,0,1\n1,1," + "9" * 200_000 + "\n")
    with pytest.raises(LogFormatError, match=rf"{log}, line 3: not a CSV row \(field larger"):
        read_measurement_log(log)
    log.write_text("x,y,alpha_ncm3\n0,0,1\n" + ",".join(["1"] * 100_000) + "\n")
    with pytest.raises(LogFormatError, match=rf"{log}, line 3: "):
        read_measurement_log(log)


def test_a_runs_csv_that_is_not_ours_is_a_named_error(tmp_path):
    from lsrc_env.bench.store import RunStore

    for blob, fragment in ((b"\xff\xfe" * 10 + b"\n", "not UTF-8"),
                           (None, "line 2: not a CSV row")):
        path = tmp_path / "runs.csv"
        if blob is None:
            from lsrc_env.bench.store import _HEADER
            blob = (_HEADER + '"' + "x" * 200_000 + '"\n').encode()
        path.write_bytes(blob)
        with pytest.raises(ValueError, match=fragment):
            RunStore(path)


# ------------------------------------------------------------------ overflow to inf
def _map_file(path: Path, x, y, strength: float = 1.0) -> Path:
    """A strength map npz on the axes ``x``, ``y`` [m] of one ``strength`` [N/cm³]."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    np.savez(path, x=x, y=y, mean=np.full((y.size, x.size), strength),
             std=np.full((y.size, x.size), 0.1))
    return path


def test_sweep_refuses_an_area_beyond_the_largest_float(capsys, tmp_path):
    """The hostile campaign's case: finite coordinates near the float maximum made
    ``risk_area_m2 = inf`` in the CSV."""
    # Soft ground (0.05 N/cm³): every cell an obstacle, so the obstacle area is inf too.
    huge = _map_file(tmp_path / "huge.npz", [0, 1e200, 2e200], [0, 1e200], strength=0.05)
    one_error_line(lsrc(capsys, "sweep", "--map", huge, "--out", tmp_path / "s.csv"),
                   "sweep", str(huge), "beyond the largest float")
    one_error_line(lsrc(capsys, "risk", "--map", huge, "--rover", "rhex", "--out",
                        tmp_path / "r.npz"), "risk", "beyond the largest float")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["huge.npz"]


@pytest.mark.parametrize("command", ["sweep", "risk", "science"])
def test_axes_whose_cells_reach_beyond_the_largest_float_are_refused(capsys, tmp_path,
                                                                     command):
    far = _map_file(tmp_path / "far.npz", [-1.7e308, 0.0, 1.7e308], [0, 1])
    out = tmp_path / ("o.csv" if command == "sweep" else "o.npz")
    argv = [command, "--map", far, "--out", out] + (
        ["--rover", "rhex"] if command == "risk" else [])
    one_error_line(lsrc(capsys, *argv), command, f"{far}: key 'x'",
                   "beyond the largest float")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["far.npz"]


@pytest.mark.parametrize("command", ["risk", "science"])
def test_figures_of_coordinates_matplotlib_cannot_draw_are_refused(capsys, tmp_path,
                                                                   command):
    """Finite cells near 1.7e308 m, or a map 1e20 times longer than wide: matplotlib fails
    with "arange: cannot compute length" or a singular matrix; a named error instead, and
    no data file without its figure."""
    for name, x, y in (("edge", [1.7e308, 1.75e308], [0, 1]), ("flat", [0, 1], [0, 1e20])):
        m = _map_file(tmp_path / f"{name}.npz", x, y)
        argv = [command, "--map", m, "--out", tmp_path / "o.npz"] + (
            ["--rover", "rhex"] if command == "risk" else [])
        one_error_line(lsrc(capsys, *argv), command, "cannot draw the", "figure needs")
    assert not (tmp_path / "o.npz").exists() and not (tmp_path / "o.png").exists()


def test_grid_extents_and_cell_counts_beyond_a_float_are_named():
    from lsrc_env.errors import TooLargeError
    from lsrc_env.geometry import UniformGrid, coordinate_axis

    with pytest.raises(ValueError, match="a width and height a float can hold"):
        UniformGrid.from_extent(-1.7e308, 1.7e308, 0, 1, 1.0)
    with pytest.raises(TooLargeError, match="a grid of inf x"):
        UniformGrid.from_extent(0, 1e308, 0, 1, 1e-10)
    with pytest.raises(ValueError, match="x spans .* beyond the largest float"):
        coordinate_axis([1.7e308, 1.79e308], "x")
    assert coordinate_axis([1e307, 2e307], "x")[1] == 2e307  # far, but its cells fit


# ------------------------------------------------------------------ a backend that fails
@pytest.mark.parametrize("address", [None, "ray://10.0.0.1:10001"])
def test_ray_that_does_not_start_is_one_line_and_nothing_in_out(capsys, tmp_path,
                                                                 monkeypatch, address):
    """Was: a progress-bar line, then the error, and runs.csv left in --out."""
    ray = pytest.importorskip("ray")

    def timed_out(*args, **kwargs):
        raise TimeoutError("Timed out after 60 seconds waiting for the local head node.\n"
                           "See /tmp/ray/session_latest/logs.")

    monkeypatch.setattr(ray, "init", timed_out)
    monkeypatch.setattr(ray, "is_initialized", lambda: False)
    out = tmp_path / "out"
    argv = ["bench", "planners", "--config", small_procedural_config(tmp_path), "--seeds", "1",
            "--planners", "naive", "--backend", "ray", "--out", out]
    if address:
        argv += ["--ray-address", address]
    line = one_error_line(lsrc(capsys, *argv), "bench", "backend ray: could not ",
                          "TimeoutError: Timed out after 60 seconds", "--backend local")
    assert ("join the Ray cluster at 'ray://10.0.0.1:10001'" in line if address
            else "start a local Ray instance" in line and "ray start --head" in line)
    assert not out.exists()


def test_start_backend_stops_only_what_it_started(monkeypatch):
    ray = pytest.importorskip("ray")
    from lsrc_env.bench.backends import start_backend

    calls = []
    monkeypatch.setattr(ray, "is_initialized", lambda: False)
    monkeypatch.setattr(ray, "init", lambda **kw: calls.append(("init", kw["num_cpus"])))
    monkeypatch.setattr(ray, "shutdown", lambda: calls.append("shutdown"))
    with start_backend("ray", workers=2) as backend:
        assert backend.name == "ray" and calls == [("init", 2)]
    assert calls == [("init", 2), "shutdown"]
    calls.clear()
    monkeypatch.setattr(ray, "is_initialized", lambda: True)  # someone else's Ray
    with start_backend("ray", workers=2):
        pass
    assert calls == []
    with start_backend("local", workers=1) as backend:
        assert sorted(backend.map(abs, [-2, 1])) == [1, 2]


def test_output_modes_are_those_of_open(tmp_path):
    dest = tmp_path / "m.npz"
    with staged_outputs(dest, tmp_path / "m.png") as tmps:
        for tmp in tmps:
            tmp.write_bytes(b"x")
    assert stat.S_IMODE(dest.stat().st_mode) == fileio.default_file_mode()
