"""Tests of the ``lsrc`` command line: round trips on both log formats, the real Traveler
traces, risk / sweep / science on a map of the Ames testbed, and every named error (exit 2,
the message, no output files left behind)."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lsrc_env.cli import main
from lsrc_env.scenarios import make_scenario
from lsrc_env.sensing.estimator import estimate_penetration, read_traveler_trace
from lsrc_env.sensing.logs import write_alpha_csv, write_scout_log

# The paper's GP (SPEC §4): signal variance C, noise variance n, length scale l.
C, NOISE, LENGTH_M = 5.0, 0.2, 0.5
SPIRIT_AREA_CM2, TRAVELER_AREA_CM2 = 8.6, 1.266
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def run(capsys, *argv) -> tuple[int, str, str]:
    """``lsrc argv`` in-process: (exit status, stdout, stderr)."""
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def files(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir()}


def assert_failed(result, *fragments, folder: Path, before: set[str]):
    code, _out, err = result
    assert code == 2, err
    for fragment in fragments:
        assert fragment in err, err
    assert files(folder) == before, "output (or temporary) files were left behind"


# --------------------------------------------------------------------------- estimate

def test_estimate_on_the_real_traces(capsys, traveler_traces):
    alpha = {}
    for packing, paths in traveler_traces.items():
        for path in paths:
            code, out, _ = run(capsys, "estimate", "--trace", path)
            assert code == 0
            (line,) = out.splitlines()  # one JSON object
            got = json.loads(line)
            trace = read_traveler_trace(path)
            est = estimate_penetration(trace.depth_m, trace.force_n, TRAVELER_AREA_CM2)
            assert got["toe_area_cm2"] == TRAVELER_AREA_CM2  # the trace format's own toe
            assert got["k_n_per_m"] == est.k_n_per_m and got["r2"] == est.r2
            assert got["alpha_ncm3"] == pytest.approx(got["k_n_per_m"] / 100 / 1.266)
            alpha.setdefault(packing, []).append(got["alpha_ncm3"])
    assert len(alpha["loose"]) == 3 and len(alpha["dense"]) == 3
    assert max(alpha["loose"]) < min(alpha["dense"])


def test_estimate_toe_area_option(capsys, traveler_traces):
    path = traveler_traces["dense"][0]
    default = json.loads(run(capsys, "estimate", "--trace", path)[1])
    doubled = json.loads(run(capsys, "estimate", "--trace", path, "--toe-area-cm2", 2.532)[1])
    assert doubled["k_n_per_m"] == default["k_n_per_m"]
    assert doubled["alpha_ncm3"] == pytest.approx(default["alpha_ncm3"] / 2)


def test_estimate_errors(capsys, tmp_path, traveler_traces):
    lines = traveler_traces["loose"][0].read_text().splitlines()
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(lines[:9] + ["0.1,oops" + lines[9][lines[9].index(",", 2):]]
                             + lines[10:50]) + "\n")
    flat = tmp_path / "flat.csv"  # the leg never moves: no penetration to find
    n_cols = len(lines[2].split(","))
    flat.write_text("\n".join(lines[:3] + [",".join([f"{0.01 * i}"] + ["0"] * (n_cols - 1))
                                           for i in range(40)]) + "\n")
    before = files(tmp_path)
    cases = [
        (["--trace", bad], [str(bad), "line 10"]),
        (["--trace", flat], [str(flat), "no penetration found"]),
        (["--trace", tmp_path / "none.csv"], ["no such file", "none.csv"]),
        (["--trace", bad, "--toe-area-cm2", "0"], ["--toe-area-cm2 must be a positive"]),
    ]
    for argv, fragments in cases:
        assert_failed(run(capsys, "estimate", *argv), *fragments, folder=tmp_path,
                      before=before)


# --------------------------------------------------------------------------- map

# Footsteps on cell centres of a 0.25 m grid over 0 < x < 10, 0 < y < 2, 3 m apart, so
# each sees no other (correlation exp(-3²/(2·0.5²)) = 1.5e-8): the kriging posterior at a
# footstep is the single-point one in closed form.
GRID_ARGS = ["--extent", 0, 10, 0, 2, "--resolution", 0.25]
POINTS_XY = np.array([[0.625, 0.875], [3.625, 0.875], [6.625, 1.125]])
POINTS_ALPHA = np.array([0.6, 2.4, 4.2])
POINTS_R2 = np.array([0.9, 0.4, 0.75])


def _cell(data, xy):
    return int(np.argmin(np.abs(data["y"] - xy[1]))), int(np.argmin(np.abs(data["x"] - xy[0])))


@pytest.mark.parametrize("with_r2", [False, True])
def test_map_round_trip_headered_log(capsys, tmp_path, with_r2):
    log = tmp_path / "log.csv"
    write_alpha_csv(log, POINTS_XY, POINTS_ALPHA, r2=POINTS_R2 if with_r2 else None)
    code, out, _ = run(capsys, "map", "--log", log, *GRID_ARGS, "--out", tmp_path / "m.npz")
    assert code == 0 and "wrote" in out
    assert (tmp_path / "m.png").read_bytes()[:8] == PNG_MAGIC
    data = np.load(tmp_path / "m.npz")
    assert {"x", "y", "mean", "std"} <= set(data.files)
    assert ("fitness" in data.files) == with_r2
    np.testing.assert_allclose(data["x"], np.arange(0.125, 10, 0.25))
    np.testing.assert_allclose(data["y"], np.arange(0.125, 2, 0.25))
    assert data["mean"].shape == data["std"].shape == (8, 40)
    prior = POINTS_ALPHA.mean()  # default prior mean: the data's
    gain = C / (C + NOISE)
    for xy, alpha in zip(POINTS_XY, POINTS_ALPHA):
        cell = _cell(data, xy)
        assert data["mean"][cell] == pytest.approx(prior + gain * (alpha - prior), abs=1e-6)
        assert data["std"][cell] == pytest.approx(math.sqrt(C * NOISE / (C + NOISE)), abs=1e-6)
    far = _cell(data, (9.875, 1.875))
    assert data["std"][far] == pytest.approx(math.sqrt(C), abs=1e-6)
    assert data["mean"][far] == pytest.approx(prior, abs=1e-6)
    if with_r2:
        lowest = _cell(data, POINTS_XY[np.argmin(POINTS_R2)])
        assert data["fitness"][lowest] < 0.5 < data["fitness"][far] == pytest.approx(1.0)


def test_map_scout_export_matches_headered_log(capsys, tmp_path):
    k = POINTS_ALPHA * 100 * SPIRIT_AREA_CM2
    write_scout_log(tmp_path / "scout.csv", POINTS_XY, k, r2=POINTS_R2)
    write_alpha_csv(tmp_path / "alpha.csv", POINTS_XY, POINTS_ALPHA, r2=POINTS_R2)
    for name in ("scout", "alpha"):
        code, _, _ = run(capsys, "map", "--log", tmp_path / f"{name}.csv", *GRID_ARGS,
                         "--out", tmp_path / f"{name}.npz")
        assert code == 0
    scout, alpha = np.load(tmp_path / "scout.npz"), np.load(tmp_path / "alpha.npz")
    for key in ("x", "y", "mean", "std", "fitness", "points_alpha_ncm3"):
        np.testing.assert_allclose(scout[key], alpha[key], rtol=1e-12, atol=1e-12)
    # Another toe: the same slopes over half the area are twice the strength.
    run(capsys, "map", "--log", tmp_path / "scout.csv", "--toe-area-cm2", 4.3, *GRID_ARGS,
        "--out", tmp_path / "half.npz")
    np.testing.assert_allclose(np.load(tmp_path / "half.npz")["points_alpha_ncm3"],
                               2 * POINTS_ALPHA)


def test_map_default_extent_is_the_bounding_box(capsys, tmp_path):
    xy = np.array([[0.3, 1.0], [2.7, 1.6], [1.1, 2.0]])
    write_alpha_csv(tmp_path / "log.csv", xy, [1.0, 2.0, 3.0])
    assert run(capsys, "map", "--log", tmp_path / "log.csv", "--out", tmp_path / "m.npz")[0] == 0
    data = np.load(tmp_path / "m.npz")
    dx, dy = data["x"][1] - data["x"][0], data["y"][1] - data["y"][0]
    assert (data["x"][0] - dx / 2, data["x"][-1] + dx / 2) == pytest.approx((0.3, 2.7))
    assert (data["y"][0] - dy / 2, data["y"][-1] + dy / 2) == pytest.approx((1.0, 2.0))
    assert dx == pytest.approx(0.1) and dy == pytest.approx(0.1)


def test_map_of_a_transect_or_one_footstep_is_still_2d(capsys, tmp_path):
    write_alpha_csv(tmp_path / "one.csv", [[1.0, 2.0]], [3.0])
    write_alpha_csv(tmp_path / "line.csv", [[0.0, 2.0], [1.0, 2.0]], [3.0, 3.0])
    for name, shape in (("one", (3, 3)), ("line", (3, 10))):
        assert run(capsys, "map", "--log", tmp_path / f"{name}.csv",
                   "--out", tmp_path / f"{name}.npz")[0] == 0
        data = np.load(tmp_path / f"{name}.npz")
        assert data["mean"].shape == shape
        assert data["y"][1] == pytest.approx(2.0)  # the data in the middle row
    assert data["mean"][1, 0] == pytest.approx(data["mean"][1, -1])


SCOUT_ROWS = ["0.5,0.5,0,600,0,N/m,Stiffness,0", "1.5,0.5,0,900,0,N/m,Stiffness,1"]


@pytest.mark.parametrize("text,extra,fragments", [
    # malformed row (after a leading blank line: the 4th line of the file)
    ("\n" + "\n".join(SCOUT_ROWS) + "\n2.5,0.5,0,900,0,N/m\n", [],
     ["line 4", "expected 8 fields"]),
    ("\n".join(SCOUT_ROWS) + "\n2.5,0.5,0,1.2e3,0,kPa,Stiffness,2\n", [],
     ["line 3", "unknown unit 'kPa'"]),
    # missing toe area: raw slopes in a headered log without --toe-area-cm2 ...
    ("x,y,k_n_per_m\n0.5,0.5,600\n", [], ["line 1", "no toe area was given"]),
    # ... or an area that is no area
    ("\n".join(SCOUT_ROWS) + "\n", ["--toe-area-cm2", "0"], ["--toe-area-cm2 must be"]),
    ("\n".join(SCOUT_ROWS) + "\n", ["--toe-area-cm2", "-8.6"], ["--toe-area-cm2 must be"]),
    ("\n".join(SCOUT_ROWS) + "\n", ["--toe-area-cm2", "nan"], ["--toe-area-cm2 must be"]),
    # bad extent
    ("\n".join(SCOUT_ROWS) + "\n", ["--extent", "4", "0", "0", "6"],
     ["--extent needs finite XMIN < XMAX and YMIN < YMAX", "4 0 0 6"]),
    ("\n".join(SCOUT_ROWS) + "\n", ["--extent", "0", "4", "6", "6"], ["--extent needs"]),
    ("\n".join(SCOUT_ROWS) + "\n", ["--extent", "0", "inf", "0", "6"], ["--extent needs"]),
    ("\n".join(SCOUT_ROWS) + "\n", ["--extent", "0", "4", "0"], ["--extent", "expected 4"]),
    ("\n".join(SCOUT_ROWS) + "\n", ["--resolution", "0"], ["--resolution must be"]),
    ("\n".join(SCOUT_ROWS) + "\n", ["--extent", "0", "100", "0", "100", "--resolution",
                                    "0.01"], ["too large", "coarser --resolution"]),
])
def test_map_bad_input_is_exit_2_without_output(capsys, tmp_path, text, extra, fragments):
    log = tmp_path / "log.csv"
    log.write_text(text)
    before = files(tmp_path)
    result = run(capsys, "map", "--log", log, *extra, "--out", tmp_path / "MAP.npz")
    input_named = [str(log)] if any("line" in f for f in fragments) else []
    assert_failed(result, "lsrc map: error", *input_named, *fragments, folder=tmp_path,
                  before=before)


def test_map_bad_paths(capsys, tmp_path):
    write_alpha_csv(tmp_path / "log.csv", POINTS_XY, POINTS_ALPHA)
    before = files(tmp_path)
    for argv, fragment in [
        (["--log", tmp_path / "none.csv", "--out", tmp_path / "m.npz"], "no such file"),
        (["--log", tmp_path / "log.csv", "--out", tmp_path / "m.png"], "must end in .npz"),
        (["--log", tmp_path / "log.csv", "--out", tmp_path / "log.csv" / "m.npz"],
         "is a file, not a folder"),
        (["--log", tmp_path, "--out", tmp_path / "m.npz"], str(tmp_path)),
    ]:
        assert_failed(run(capsys, "map", *argv), fragment, folder=tmp_path, before=before)


def test_map_failure_after_the_npz_leaves_nothing(capsys, tmp_path, monkeypatch):
    import lsrc_env.mapping.plots as plots

    def broken_figure(path, *args, **kwargs):
        Path(path).write_bytes(b"half a png")
        raise OSError("disk full")

    write_alpha_csv(tmp_path / "log.csv", POINTS_XY, POINTS_ALPHA)
    (tmp_path / "MAP.npz").write_bytes(b"previous map")  # an earlier result stays intact
    before = files(tmp_path)
    monkeypatch.setattr(plots, "save_map_figure", broken_figure)
    result = run(capsys, "map", "--log", tmp_path / "log.csv", "--out", tmp_path / "MAP.npz")
    assert_failed(result, "disk full", folder=tmp_path, before=before)
    assert (tmp_path / "MAP.npz").read_bytes() == b"previous map"


# ------------------------------------------------------- risk, sweep, science on Ames

@pytest.fixture(scope="module")
def ames(tmp_path_factory):
    """A map of the ames_lhs1 truth from 600 footsteps on a 0.2 m lattice (0.1 m cells)."""
    folder = tmp_path_factory.mktemp("ames")
    truth = make_scenario("ames_lhs1")
    xs, ys = np.meshgrid(np.arange(0.1, 4.0, 0.2), np.arange(0.1, 6.0, 0.2))
    xy = np.column_stack([xs.ravel(), ys.ravel()])
    write_scout_log(folder / "log.csv", xy, truth.alpha_at(xy) * 100 * SPIRIT_AREA_CM2,
                    r2=np.full(len(xy), 0.9))
    assert main(["map", "--log", str(folder / "log.csv"), "--extent", "0", "4", "0", "6",
                 "--out", str(folder / "map.npz")]) == 0
    return folder, truth.meta["preparation"]


def _cell_fractions(mask: np.ndarray) -> np.ndarray:
    """(6, 4) fraction of each 1 m Ames cell covered by a (60, 40) mask at 0.1 m."""
    return mask.reshape(6, 10, 4, 10).mean(axis=(1, 3))


def _risk(capsys, folder, rover, payload, *extra, name="risk.npz"):
    code, _, err = run(capsys, "risk", "--map", folder / "map.npz", "--rover", rover,
                       "--payload-kg", payload, *extra, "--out", folder / name)
    assert code == 0, err
    return np.load(folder / name)


def test_risk_on_ames_rhex_40kg_fails_in_the_sifted_cells(capsys, ames):
    folder, prep = ames
    risk = _risk(capsys, folder, "rhex", 40)
    assert (folder / "risk.png").read_bytes()[:8] == PNG_MAGIC
    assert {"x", "y", "slip", "speed_mps", "p_stuck", "obstacle"} <= set(risk.files)
    assert "torque_nm" not in risk.files and risk["obstacle"].dtype == bool
    np.testing.assert_array_equal(risk["x"], np.load(folder / "map.npz")["x"])
    assert risk["slip"].shape == risk["obstacle"].shape == (60, 40)
    assert np.all((risk["p_stuck"] >= 0) & (risk["p_stuck"] <= 1))
    assert np.all((risk["slip"] >= 0) & (risk["slip"] <= 1))
    np.testing.assert_array_equal(risk["obstacle"], risk["p_stuck"] > 0.5)
    cells = _cell_fractions(risk["obstacle"])
    # Every soft cell is mostly an obstacle (the 40 kg RHex model's critical strength, 1.03
    # N/cm³, lies above every sifted cell),
    assert cells[prep == "sifted"].min() > 0.5 and cells[prep == "sifted"].mean() > 0.7
    assert cells[prep == "tamped"].max() < 0.1    # the firm ones are free,
    assert np.median(risk["slip"]) < 0.10         # and most of the testbed has low slip
    heavy = _cell_fractions(_risk(capsys, folder, "rhex", 80, name="heavy.npz")["obstacle"])
    # 80 kg: more of the medium ground is an obstacle (the raked cells weaker than its
    # critical strength, 1.65 N/cm³, as in the paper's Chrono run).
    assert heavy[prep == "raked"].mean() > cells[prep == "raked"].mean() + 0.1


def test_risk_wheeled_threshold_and_torque(capsys, ames):
    folder, _ = ames
    loose = _risk(capsys, folder, "wheeled", 60, "--threshold", 0.2, name="w02.npz")
    strict = _risk(capsys, folder, "wheeled", 60, "--threshold", 0.9, name="w09.npz")
    assert np.all(loose["torque_nm"] > 0) and loose["torque_nm"].shape == (60, 40)
    np.testing.assert_array_equal(loose["p_stuck"], strict["p_stuck"])
    assert np.all(strict["obstacle"] <= loose["obstacle"])  # a subset
    assert strict["obstacle"].sum() < loose["obstacle"].sum()
    # Softer ground needs more torque (paper Fig. methods F).
    mean = np.load(folder / "map.npz")["mean"]
    moving = loose["speed_mps"] > 0
    order = np.argsort(mean[moving])
    assert np.all(np.diff(loose["torque_nm"][moving][order]) <= 1e-9)


def test_risk_errors(capsys, ames, tmp_path):
    folder, _ = ames
    m = dict(np.load(folder / "map.npz"))
    np.savez(tmp_path / "nostd.npz", x=m["x"], y=m["y"], mean=m["mean"])
    nan_mean = m["mean"].copy()
    nan_mean[3, 3] = np.nan
    np.savez(tmp_path / "nan.npz", x=m["x"], y=m["y"], mean=nan_mean, std=m["std"])
    before = files(tmp_path)
    out = ["--out", tmp_path / "RISK.npz"]
    good = ["--map", folder / "map.npz"]
    for argv, fragments in [
        (["--map", tmp_path / "nostd.npz", "--rover", "rhex", *out],
         [str(tmp_path / "nostd.npz"), "missing key 'std'"]),
        (["--map", tmp_path / "nan.npz", "--rover", "rhex", *out], ["'mean' must be finite"]),
        (["--map", tmp_path / "none.npz", "--rover", "rhex", *out], ["no such file"]),
        ([*good, "--rover", "tank", *out], ["invalid choice: 'tank'"]),
        ([*good, "--rover", "rhex", "--payload-kg", "-1", *out], ["--payload-kg must be"]),
        ([*good, "--rover", "rhex", "--threshold", "1.5", *out], ["--threshold must be in"]),
        ([*good, "--rover", "rhex", "--out", tmp_path / "r.csv"], ["must end in .npz"]),
    ]:
        assert_failed(run(capsys, "risk", *argv), *fragments, folder=tmp_path, before=before)


def test_sweep_both_rovers(capsys, ames):
    folder, _ = ames
    code, out, _ = run(capsys, "sweep", "--map", folder / "map.npz", "--payload-kg",
                       60, 0, 20, 40, "--out", folder / "sweep.csv")
    assert code == 0 and "rhex" in out and "wheeled" in out
    assert (folder / "sweep.png").read_bytes()[:8] == PNG_MAGIC
    with open(folder / "sweep.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    for rover in ("rhex", "wheeled"):
        mine = [r for r in rows if r["rover"] == rover]
        assert [float(r["payload_kg"]) for r in mine] == [0, 20, 40, 60]  # sorted
        area = np.array([float(r["risk_area_fraction"]) for r in mine])
        crit = np.array([float(r["critical_alpha_ncm3"]) for r in mine])
        assert np.all(np.diff(area) >= 0) and np.all(np.diff(crit) > 0)
        m2 = np.array([float(r["risk_area_m2"]) for r in mine])
        np.testing.assert_allclose(m2, 24.0 * area)  # the 4 x 6 m testbed
    # The sweep's area is where lsrc risk says the rover cannot move (the same model).
    risk = _risk(capsys, folder, "rhex", 40, name="r40.npz")
    rhex40 = next(r for r in rows if r["rover"] == "rhex" and float(r["payload_kg"]) == 40)
    assert float(rhex40["risk_area_fraction"]) == pytest.approx(np.mean(risk["speed_mps"] == 0))
    rhex_area = [float(r["risk_area_fraction"]) for r in rows if r["rover"] == "rhex"]
    assert rhex_area[-1] > rhex_area[0]


def test_sweep_slip_threshold_counts_more_cells(capsys, ames):
    folder, _ = ames
    areas = []
    for extra in ([], ["--slip-threshold", "0.3"]):
        assert run(capsys, "sweep", "--map", folder / "map.npz", "--rover", "wheeled",
                   "--payload-kg", 60, *extra, "--out", folder / "s.csv")[0] == 0
        with open(folder / "s.csv", newline="") as fh:
            areas.append(float(next(csv.DictReader(fh))["risk_area_fraction"]))
    assert areas[1] > areas[0]


def test_sweep_errors(capsys, ames, tmp_path):
    folder, _ = ames
    before = files(tmp_path)
    base = ["--map", folder / "map.npz"]
    for argv, fragment in [
        ([*base, "--payload-kg", "-5", "--out", tmp_path / "s.csv"], "--payload-kg must be"),
        ([*base, "--slip-threshold", "1", "--out", tmp_path / "s.csv"], "--slip-threshold"),
        ([*base, "--rover", "boat", "--out", tmp_path / "s.csv"], "invalid choice"),
        ([*base, "--out", tmp_path / "s.npz"], "must end in .csv"),
    ]:
        assert_failed(run(capsys, "sweep", *argv), fragment, folder=tmp_path, before=before)


def test_science_targets_follow_a_wrong_hypothesis(capsys, ames):
    folder, _ = ames
    m = np.load(folder / "map.npz")
    # The hypothesis agrees with the map except in the cell x 2-3 m, y 3-4 m.
    wrong = np.outer((m["y"] > 3) & (m["y"] < 4), (m["x"] > 2) & (m["x"] < 3))
    np.savez(folder / "hyp.npz", x=m["x"], y=m["y"], mean=m["mean"] + 3.0 * wrong)
    code, out, _ = run(capsys, "science", "--map", folder / "map.npz", "--hypothesis",
                       folder / "hyp.npz", "--n-targets", 3, "--min-spacing-m", 1.5,
                       "--out", folder / "sci.npz")
    assert code == 0 and "discrepancy" in out
    assert (folder / "sci.png").read_bytes()[:8] == PNG_MAGIC
    sci = np.load(folder / "sci.npz")
    reward, targets = sci["reward"], sci["targets"]
    assert reward.shape == (60, 40) and np.all((reward >= 0) & (reward <= 1))
    assert targets.shape == (3, 2)
    assert 2 < targets[0, 0] < 3 and 3 < targets[0, 1] < 4
    assert reward[wrong].min() > reward[~wrong].max()
    gaps = [np.hypot(*(a - b)) for i, a in enumerate(targets) for b in targets[i + 1:]]
    assert min(gaps) >= 1.5
    np.testing.assert_allclose(sci["target_reward"],
                               [reward[_cell(sci, t)] for t in targets])


def test_science_without_hypothesis_or_fitness_is_the_information_term(capsys, tmp_path):
    write_alpha_csv(tmp_path / "log.csv", POINTS_XY, POINTS_ALPHA)
    run(capsys, "map", "--log", tmp_path / "log.csv", *GRID_ARGS, "--out", tmp_path / "m.npz")
    code, _, _ = run(capsys, "science", "--map", tmp_path / "m.npz", "--n-targets", 0,
                     "--out", tmp_path / "s.npz")
    assert code == 0
    m, sci = np.load(tmp_path / "m.npz"), np.load(tmp_path / "s.npz")
    np.testing.assert_allclose(sci["reward"], 1 - np.exp(-m["std"] ** 2))  # SPEC §6
    assert sci["targets"].shape == (0, 2)


def test_science_avoids_obstacles(capsys, ames):
    folder, _ = ames
    risk = _risk(capsys, folder, "rhex", 80, name="r80.npz")
    code, _, _ = run(capsys, "science", "--map", folder / "map.npz", "--risk",
                     folder / "r80.npz", "--n-targets", 8, "--min-spacing-m", 0.5,
                     "--out", folder / "safe.npz")
    assert code == 0
    targets = np.load(folder / "safe.npz")["targets"]
    assert len(targets) == 8
    assert not any(risk["obstacle"][_cell(risk, t)] for t in targets)


def test_science_errors(capsys, ames, tmp_path):
    folder, _ = ames
    m = np.load(folder / "map.npz")
    np.savez(tmp_path / "nomean.npz", x=m["x"], y=m["y"], std=m["std"])
    np.savez(tmp_path / "coarse_risk.npz", x=m["x"][::2], y=m["y"][::2],
             obstacle=np.zeros((30, 20), bool))
    before = files(tmp_path)
    base = ["--map", folder / "map.npz"]
    out = ["--out", tmp_path / "SCI.npz"]
    for argv, fragment in [
        ([*base, "--hypothesis", tmp_path / "nomean.npz", *out], "missing key 'mean'"),
        ([*base, "--risk", tmp_path / "coarse_risk.npz", *out], "its grid (x, y) differs"),
        ([*base, "--n-targets", "-1", *out], "--n-targets must be >= 0"),
        ([*base, "--min-spacing-m", "-1", *out], "--min-spacing-m must be"),
        (["--map", tmp_path / "nomean.npz", *out], "missing key 'mean'"),
    ]:
        assert_failed(run(capsys, "science", *argv), fragment, folder=tmp_path, before=before)


# --------------------------------------------------------------------------- the script

def test_help_and_usage_errors_return_a_status(capsys):
    assert main(["--help"]) == 0
    assert main([]) == 2
    assert main(["map"]) == 2 and "--log" in capsys.readouterr().err


def test_installed_script(tmp_path, traveler_traces):
    script = Path(sys.executable).with_name("lsrc")
    done = subprocess.run([script, "estimate", "--trace", traveler_traces["dense"][0]],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 0 and json.loads(done.stdout)["alpha_ncm3"] > 0.5
    log = tmp_path / "log.csv"
    log.write_text("\n0.5,0.5,0,600,0,N/m,Stiffness,0\n0.5,0.5,0,600,0\n")
    done = subprocess.run([script, "map", "--log", log, "--out", tmp_path / "m.npz"],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 2
    assert f"lsrc map: error: {log}, line 3: expected 8 fields" in done.stderr
    assert files(tmp_path) == {"log.csv"}


def test_version_and_a_training_config_given_to_an_env_command_are_named(capsys):
    """``lsrc --version`` answers; ``lsrc mission --config train_scout`` says that it is a
    training configuration (one line), not a dozen unknown keys."""
    from lsrc_env import __version__

    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"lsrc_env {__version__}"
    assert main(["mission", "--config", "train_scout", "--no-figures"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "this is a training configuration" in err[0]
    assert "train.py --config train_scout" in err[0] and "white_sands" in err[0]


def test_a_missing_output_folder_is_made_as_the_mission_makes_its_folder(capsys, tmp_path):
    """``lsrc map --out new/deeper/m.npz`` writes into folders it makes (the npz and its
    figure), like ``lsrc mission --out new``."""
    write_alpha_csv(tmp_path / "log.csv", POINTS_XY, POINTS_ALPHA)
    out = tmp_path / "new" / "deeper" / "m.npz"
    assert main(["map", "--log", str(tmp_path / "log.csv"), "--resolution", "0.5",
                 "--out", str(out)]) == 0
    assert out.is_file() and out.with_suffix(".png").is_file()
