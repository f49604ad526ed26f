"""``lsrc evaluate``'s test streams (``--eval-seed``), the aggregates over a method's trained
runs (IQM and stratified-bootstrap intervals, lsrc_env/stats.py) and the paired differences
against every baseline, each checked against a hand computation."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np
import pytest
from helpers import small_procedural_config
from scipy import stats as sps

import lsrc_env.cli.evaluate as cli_evaluate
from lsrc_env.cli import main
from lsrc_env.stats import iqm, stratified_bootstrap
from lsrc_env.training.evaluate import (
    FIELDS,
    SUMMARY_METRICS,
    aggregates,
    csv_text,
    format_aggregates,
    format_paired,
    summary_json,
)
from lsrc_env.training.policies import load_policy
from lsrc_env.training.seeds import Split, episode_seeds

ROOT = Path(__file__).resolve().parents[2]


# --------------------------------------------------------------------------- estimators
def test_iqm_is_the_25_percent_trimmed_mean():
    x = [10.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 100.0]  # cut 2 from each end: 3 4 5 6
    assert iqm(x) == pytest.approx(4.5) == sps.trim_mean(x, 0.25)
    rng = np.random.default_rng(3)
    for n in (1, 2, 3, 4, 5, 7, 60, 181):
        v = rng.standard_cauchy(n)
        assert iqm(v) == pytest.approx(sps.trim_mean(v, 0.25), rel=1e-12, abs=1e-12), n
    assert iqm([np.nan, 1.0, 2.0, np.nan, 3.0, 4.0]) == pytest.approx(2.5)  # NaNs skipped
    assert np.isnan(iqm([]))
    # Of 0/1 outcomes the IQM is clip(k - g, 0, m) / m (g cut each end, m kept): it
    # saturates at 1 from a 75 % success rate on.
    for k in (0, 10, 30, 45, 60, 75, 100):
        x01 = np.r_[np.ones(k), np.zeros(100 - k)]
        assert iqm(x01) == pytest.approx(np.clip(k - 25, 0, 50) / 50)


def test_bootstrap_interval_holds_the_estimate_and_narrows_with_more_fields():
    rng = np.random.default_rng(7)
    few = [rng.normal(loc, 1.0, 20) for loc in (0.0, 0.5, 1.0)]
    many = [rng.normal(loc, 1.0, 200) for loc in (0.0, 0.5, 1.0)]
    for stat in ("iqm", "mean"):
        est, lo, hi, n = stratified_bootstrap(few, stat)
        est2, lo2, hi2, n2 = stratified_bootstrap(many, stat)
        assert (n, n2) == (60, 600)
        assert lo < est < hi and lo2 < est2 < hi2
        assert (hi2 - lo2) < 0.5 * (hi - lo), stat  # about 1/sqrt(10) of the width
    pooled = np.concatenate(few)
    assert stratified_bootstrap(few, "iqm")[0] == pytest.approx(sps.trim_mean(pooled, 0.25))
    assert stratified_bootstrap(few, "mean")[0] == pytest.approx(pooled.mean())
    # The same seed gives the same interval, another seed another one.
    assert stratified_bootstrap(few, seed=1) == stratified_bootstrap(few, seed=1)
    assert stratified_bootstrap(few, seed=1) != stratified_bootstrap(few, seed=2)


def test_bootstrap_resamples_within_each_run():
    # Two runs, each constant: resampling fields within a run never changes its values, so
    # every resample has the pooled mean (a pooled bootstrap would not).
    est, lo, hi, n = stratified_bootstrap([np.zeros(30), np.ones(30)], "mean")
    assert (est, lo, hi, n) == (0.5, 0.5, 0.5, 60)
    est, lo, hi, _ = stratified_bootstrap([np.r_[np.zeros(30), np.ones(30)]], "mean")
    assert lo < 0.45 and hi > 0.55  # one stratum: the same values do spread
    assert np.isnan(stratified_bootstrap([[1.0], [0.0]])[1])  # nothing to resample
    with pytest.raises(ValueError, match="statistic must be one of"):
        stratified_bootstrap([[1.0, 2.0]], "median")


# --------------------------------------------------------------------------- aggregates
def _rows():
    """Two runs of method ``learned`` and two baselines on 5 fields at one budget (known
    outcomes; route metrics constant)."""
    outcomes = {  # policy: (rover_success, rover_stuck) per field
        "learned/a": ([1, 1, 0, 1, 0], [0, 0, 1, 0, 0]),
        "learned/b": ([1, 0, 1, 1, 1], [0, 1, 0, 0, 0]),
        "boustrophedon": ([0, 0, 0, 1, 0], [1, 1, 1, 0, 0]),
        "random": ([0, 1, 0, 0, 0], [1, 0, 1, 1, 1]),
    }
    rows = []
    for policy, (succ, stuck) in outcomes.items():
        for k, (s, st) in enumerate(zip(succ, stuck)):
            rows.append({"policy": policy, "method": policy.split("/")[0], "split": "test",
                         "episode": k, "seed": 100 + k, "budget_m": 40.0, "walked_m": 40.0,
                         "reached": True, "footsteps": 10, "rmse_ncm3": 1.0,
                         "mean_std_ncm3": 1.0, "hazard_cells": 1, "recall": 0.5,
                         "precision": 0.5, "route_hazard_cells": 1,
                         "route_detected_cells": 1, "route_hits": 1, "route_recall": 0.5,
                         "route_precision": 0.5, "route_recall_at_p": 0.5,
                         "rover_success": float(s), "rover_stuck": float(st),
                         "rover_goals": s, "rover_time_s": 10.0})
    return rows


def _by_hand(csv_rows, method, baseline, metric, budget="40.0"):
    """The per-field mean difference (method's runs − baseline on the same field) from
    evaluation.csv rows, and the pooled values of the method's runs."""
    base = {r["seed"]: float(r[metric]) for r in csv_rows
            if r["policy"] == baseline and r["budget_m"] == budget}
    mine = [r for r in csv_rows if r["method"] == method and r["budget_m"] == budget]
    diffs = [float(r[metric]) - base[r["seed"]] for r in mine]
    return float(np.mean(diffs)), [float(r[metric]) for r in mine]


def test_aggregates_match_a_hand_computation_from_the_csv():
    rows = _rows()
    csv_rows = list(csv.DictReader(io.StringIO(csv_text(rows))))
    agg = aggregates(rows, ["learned/a", "learned/b"], trained=3)
    assert (agg["runs_shown"], agg["runs_trained"]) == (2, 3)
    at = agg["by_budget"]["40"]
    expected_diffs = {("boustrophedon", "rover_success"): 0.5,  # (7 - 2) / 10
                      ("random", "rover_success"): 0.5,
                      ("boustrophedon", "rover_stuck"): -0.4,  # (2 - 6) / 10
                      ("random", "rover_stuck"): -0.6}
    for (base, metric), want in expected_diffs.items():
        diff, pooled = _by_hand(csv_rows, "learned", base, metric)
        got = at[metric][f"paired_vs_{base}"]
        assert got["diff"] == pytest.approx(diff) == pytest.approx(want)
        assert got["n"] == 10 and got["ci_low"] <= got["diff"] <= got["ci_high"]
        assert at[metric]["iqm"]["estimate"] == pytest.approx(sps.trim_mean(pooled, 0.25))
        assert at[metric]["mean"]["estimate"] == pytest.approx(np.mean(pooled))
    text = format_aggregates("learned", agg)
    assert "3 trained, 2 shown" in text and "Δmean vs random" in text
    assert "+0.500 [" in text and "-0.600 [" in text


def test_paired_against_every_baseline_in_summary_json_and_tables():
    rows = _rows()
    csv_rows = list(csv.DictReader(io.StringIO(csv_text(rows))))
    s = summary_json(rows, {"eval_seed": 4}, methods={"learned": ["learned/a", "learned/b"]})
    assert s["eval_seed"] == 4 and s["baselines"] == ["boustrophedon", "random"]
    assert s["methods"]["learned"]["runs_trained"] is None
    for policy in ("learned/a", "learned/b", "boustrophedon", "random"):
        entry = s["policies"][policy]
        assert set(SUMMARY_METRICS) <= set(entry) and "rover_stuck" in entry
        for base in ("boustrophedon", "random"):
            if base == policy:
                assert f"paired_vs_{base}" not in entry
                continue
            for key, metric in ((f"paired_vs_{base}", "rover_success"),
                                (f"paired_immobilised_vs_{base}", "rover_stuck")):
                ref = {r["seed"]: float(r[metric]) for r in csv_rows if r["policy"] == base}
                want = np.mean([float(r[metric]) - ref[r["seed"]] for r in csv_rows
                                if r["policy"] == policy])
                assert entry[key]["diff"] == pytest.approx(want) and entry[key]["n"] == 5
    # learned/a: success 3/5 against 1/5 (boustrophedon) and 1/5 (random).
    assert s["policies"]["learned/a"]["paired_vs_random"]["diff"] == pytest.approx(0.4)
    text = format_paired(rows)
    assert "paired differences against boustrophedon" in text
    assert "paired differences against random" in text
    json.dumps(s, allow_nan=False)


# --------------------------------------------------------------------------- command line
#: Stand-ins for trained models (no torch): each "model file" is a built-in scout.
STAND_INS = {"m1": "boustrophedon:2", "m2": "greedy_ig"}


def _stand_in(spec: str):
    if spec.endswith(".zip"):
        policy = load_policy(STAND_INS[Path(spec).stem])
        policy.name = Path(spec).stem
        return policy
    return load_policy(spec)


def _run(capsys, *argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_eval_seed_picks_another_stream_of_test_fields(tmp_path, capsys):
    assert episode_seeds(Split.TEST, 3, run_seed=5) == episode_seeds(Split.TEST, 3, run_seed=5)
    assert not set(episode_seeds(Split.TEST, 3, run_seed=5)) & set(
        episode_seeds(Split.TEST, 3, run_seed=0))
    cfg = small_procedural_config(tmp_path)
    seen = {}
    for k in (0, 5):
        out = tmp_path / f"ev{k}"
        code, printed, err = _run(capsys, "evaluate", "--policy", "random", "--episodes", "2",
                                  "--eval-seed", k, "--config", cfg, "--budgets", "1",
                                  "--rover-time-s", "1", "--no-progress", "--out", out)
        assert code == 0, err
        with (out / "evaluation.csv").open() as fh:
            seen[k] = [int(r["seed"]) for r in csv.DictReader(fh)]
        assert seen[k] == episode_seeds(Split.TEST, 2, run_seed=k)
        assert json.loads((out / "summary.json").read_text())["eval_seed"] == k
        assert f"2 test fields of stream {k} from {cfg}" in printed
    assert not set(seen[0]) & set(seen[5])


def test_a_method_of_several_runs_is_aggregated(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(cli_evaluate, "load_policy", _stand_in)
    out = tmp_path / "ev"
    code, printed, err = _run(capsys, "evaluate", "--policy", "learned=a/m1.zip,b/m2.zip",
                              "random", "boustrophedon", "--episodes", "2", "--eval-seed", "2",
                              "--trained", "learned=5",
                              "--config", small_procedural_config(tmp_path),
                              "--budgets", "3", "--rover-time-s", "20", "--no-progress",
                              "--out", out)
    assert code == 0, err
    with (out / "evaluation.csv").open() as fh:
        reader = csv.DictReader(fh)
        assert tuple(reader.fieldnames) == FIELDS
        csv_rows = list(reader)
    assert list(dict.fromkeys(r["policy"] for r in csv_rows)) == [  # the order given
        "learned/m1", "learned/m2", "random", "boustrophedon"]
    assert {r["policy"]: r["method"] for r in csv_rows} == {
        "random": "random", "boustrophedon": "boustrophedon", "learned/m1": "learned",
        "learned/m2": "learned"}
    s = json.loads((out / "summary.json").read_text())
    assert s["eval_seed"] == 2 and s["baselines"] == ["random", "boustrophedon"]
    assert s["methods_given"] == {"learned": ["learned/m1", "learned/m2"]}
    agg = s["methods"]["learned"]
    assert (agg["runs_shown"], agg["runs_trained"]) == (2, 5)
    for metric in ("rover_success", "rover_stuck"):
        got = agg["by_budget"]["3"][metric]
        for base in ("random", "boustrophedon"):
            diff, pooled = _by_hand(csv_rows, "learned", base, metric, budget="3.0")
            assert got[f"paired_vs_{base}"]["diff"] == pytest.approx(diff)
            assert got[f"paired_vs_{base}"]["n"] == 4
        assert got["iqm"]["estimate"] == pytest.approx(sps.trim_mean(pooled, 0.25))
        assert got["iqm"]["ci_low"] <= got["iqm"]["estimate"] <= got["iqm"]["ci_high"]
        assert s["policies"]["learned/m2"][metric]["n"] == 2
    assert "paired_immobilised_vs_random" in s["policies"]["boustrophedon"]
    assert "5 trained, 2 shown: learned/m1, learned/m2" in printed
    assert "paired differences against random" in printed
    assert "paired differences against boustrophedon" in printed
    assert "2 test fields of stream 2 from" in printed


@pytest.mark.parametrize("argv, fragment", [
    (["--policy", "random", "--eval-seed", "-1"], "--eval-seed must be >= 0"),
    (["--policy", "random", "--eval-seed", "two"], "--eval-seed must be an integer"),
    (["--policy", "learned="], "--policy NAME=A.zip,B.zip"),
    (["--policy", "learned=a.zip,b.pkl"],
     "every run must be a MODEL.zip or MODEL.pt path, got 'b.pkl'"),
    (["--policy", "learned=a.zip,,b.zip"], "got '' in"),
    (["--policy", "9x=a.zip,b.zip"], "NAME must be a letter"),
    (["--policy", "x=a.zip", "x=b.zip"], "--policy: method 'x' is given twice"),
    (["--policy", "a.zip", "x=a.zip,b.zip"], "--policy: a.zip is given alone and as a run"),
    (["--policy", "x=a.zip,b.zip", "--trained", "y=3"], "--trained y=3: 'y' is not a method"),
    (["--policy", "random", "--trained", "random=3"], "'random' is not a method"),
    (["--policy", "x=a.zip,b.zip", "--trained", "x=1"], "--trained x=1: fewer runs trained"),
    (["--policy", "x=a.zip,b.zip", "--trained", "x"], "--trained must be NAME=K"),
])
def test_bad_options_are_named(tmp_path, capsys, argv, fragment):
    code, _, err = _run(capsys, "evaluate", *argv, "--episodes", "1", "--out", tmp_path / "ev")
    assert code == 2 and fragment in err, err
    assert err.startswith("lsrc evaluate: error: ")
    assert not (tmp_path / "ev").exists()  # refused before any episode


def test_a_model_file_whose_path_holds_an_equals_sign_is_one_model(tmp_path):
    model = tmp_path / "lr=3e-4" / "m1.zip"
    model.parent.mkdir()
    model.write_bytes(b"")
    assert cli_evaluate.parse_policies([str(model), "random"]) == ([str(model), "random"], {})
    assert cli_evaluate.parse_policies(["x=a.zip,b.zip", "random"]) == (
        ["random"], {"x": ["a.zip", "b.zip"]})
