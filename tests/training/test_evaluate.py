"""Evaluation: seed splits (held-out fields), scoring, determinism, the truth only for scoring."""

import csv
import math
import re

import numpy as np
import pytest
from helpers import CFG
from hypothesis import given, settings
from hypothesis import strategies as st

from lsrc_env.agents.policies import BoustrophedonPolicy, RandomPolicy
from lsrc_env.cli import main as lsrc
from lsrc_env.config import config_from_dict
from lsrc_env.env.core import EstimatedMaps
from lsrc_env.scout_rover_v0 import ScoutRoverParallelEnv
from lsrc_env.terrain.fields import RegolithField
from lsrc_env.training.config import env_config, load_train_config
from lsrc_env.training.envs import make_coverage_env
from lsrc_env.training.evaluate import (
    FIELDS,
    EvalSettings,
    evaluate,
    evaluate_episode,
    format_paired,
    interval,
    pooled,
    recall_at_precision,
)
from lsrc_env.training.policies import load_policy
from lsrc_env.training.seeds import (
    Split,
    core_seed,
    episode_seed,
    episode_seeds,
    split_of,
)
from lsrc_env.views.gymnasium import ScoutCoverageEnv

FAST = EvalSettings(budgets_m=(4.0, 8.0), rover_time_s=30.0)


# --------------------------------------------------------------------------- seeds
@settings(max_examples=200, deadline=None)
@given(split=st.sampled_from(list(Split)), run=st.integers(0, 2**32), stream=st.integers(0, 64),
       episode=st.integers(0, 10**6))
def test_every_seed_carries_its_split(split, run, stream, episode):
    seed = episode_seed(split, run, stream, episode)
    assert 0 <= seed < 2**63
    assert split_of(seed) == split


def test_train_validation_and_test_seeds_are_disjoint():
    train = {episode_seed(Split.TRAIN, r, s, e) for r in range(3) for s in range(4)
             for e in range(500)}
    val = set(episode_seeds(Split.VALIDATION, 2000))
    test = set(episode_seeds(Split.TEST, 2000))
    assert len(train) == 6000 and len(val) == len(test) == 2000  # no repeats either
    assert not (train & val) and not (train & test) and not (val & test)
    # ...and the fields behind them differ too: the core seeds are disjoint as well.
    assert not ({core_seed(s) for s in list(train)[:500]} & {core_seed(s) for s in test})


def test_training_envs_only_ever_see_training_seeds():
    env = make_coverage_env(CFG, Split.TRAIN, run_seed=0, stream=1)
    test = set(episode_seeds(Split.TEST, 100))
    seen = []
    for explicit in (None, None, 7, None, 2**40):  # SB3 passes explicit seeds after seed()
        env.reset(seed=explicit)
        seen.append(env.last_seed)
    assert len(set(seen)) == len(seen)
    assert all(split_of(s) == Split.TRAIN and s not in test for s in seen)
    assert seen[2] == episode_seed(Split.TRAIN, 7, 1, 0)  # an explicit seed re-keys the stream


def test_the_train_vec_env_draws_training_seeds():
    from lsrc_env.training.envs import make_train_vec_env

    cfg = load_train_config("configs/train_scout.yaml").with_smoke()
    from lsrc_env.training.config import train_config_from_dict

    venv = make_train_vec_env(train_config_from_dict({**cfg.model_dump(), "n_envs": 1}))
    venv.seed(3)
    venv.reset()
    assert [split_of(s) for s in venv.get_attr("last_seed")] == [Split.TRAIN]
    venv.close()


def test_core_seed_puts_a_pettingzoo_episode_on_the_coverage_env_field():
    seed = episode_seeds(Split.TEST, 1)[0]
    view = ScoutCoverageEnv(config=CFG)
    view.reset(seed=seed)
    par = ScoutRoverParallelEnv(config=CFG)
    par.reset(seed=core_seed(seed))
    v, p = view.core.episode, par.core.episode
    np.testing.assert_array_equal(v.field.alpha_ncm3, p.field.alpha_ncm3)
    np.testing.assert_array_equal(view.core.episode.routes_xy[0], par.core.episode.routes_xy[0])
    np.testing.assert_array_equal(v.scouts[0].pos_m, p.scouts[0].pos_m)


def test_split_of_rejects_bad_seeds():
    for bad in (-1, 2**63, 1.5, True):
        with pytest.raises(ValueError, match="seed"):
            split_of(bad)
    with pytest.raises(ValueError, match="split tag 3"):
        split_of(3 << 61)
    with pytest.raises(ValueError, match="episode"):
        episode_seed(Split.TEST, 0, 0, -1)


# --------------------------------------------------------------------------- metrics
@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.sampled_from([0.0, 0.2, 0.4, 0.6, 0.8, 1.0]), st.booleans()),
                min_size=1, max_size=40),
       st.sampled_from([0.5, 0.75, 0.9, 1.0]))
def test_recall_at_precision_matches_brute_force(pairs, p_min):
    scores = np.array([p for p, _ in pairs])
    truth = np.array([t for _, t in pairs])
    got = recall_at_precision(scores, truth, p_min)
    if not truth.any():
        assert math.isnan(got)
        return
    best = 0.0
    for t in np.unique(scores):
        det = scores >= t
        if (det & truth).sum() / det.sum() >= p_min:
            best = max(best, (det & truth).sum() / truth.sum())
    assert got == pytest.approx(best)


def test_intervals_wilson_for_success_t_for_the_rest():
    mean, lo, hi, n = interval([1.0] * 10, "rover_success")
    assert (mean, n) == (1.0, 10)
    assert lo == pytest.approx(0.7225, abs=1e-4) and hi == pytest.approx(1.0)  # Wilson, 10/10
    mean, lo, hi, n = interval([1.0, 2.0, 3.0, np.nan], "rmse_ncm3")
    assert (mean, n) == (2.0, 3)
    assert hi - mean == pytest.approx(4.303 / math.sqrt(3), abs=1e-3)  # t(0.975, 2) = 4.303
    _, lo, hi, n = interval([0.0, 1.0], "route_recall")
    assert (lo, hi, n) == (0.0, 1.0, 2)  # a ratio's t interval is clipped to [0, 1]
    assert math.isnan(interval([], "rmse_ncm3")[0])


def test_a_perfect_detector_scores_one():
    truth = np.random.default_rng(0).random(100) < 0.2
    assert recall_at_precision(truth.astype(float), truth, 1.0) == 1.0


@pytest.fixture(scope="module")
def boustrophedon_rows():
    seeds = episode_seeds(Split.TEST, 2)
    return seeds, evaluate([BoustrophedonPolicy()], CFG, seeds, FAST, progress=False)


def test_boustrophedon_evaluation_repeats_exactly(boustrophedon_rows):
    seeds, rows = boustrophedon_rows
    again = evaluate([BoustrophedonPolicy()], CFG, seeds, FAST, progress=False)
    assert len(rows) == len(again) == 4
    for a, b in zip(rows, again):
        assert a.keys() == b.keys() == set(FIELDS)
        for k in FIELDS:
            assert a[k] == b[k] or (isinstance(a[k], float) and math.isnan(a[k])
                                    and math.isnan(b[k])), k


def test_scores_are_consistent(boustrophedon_rows):
    _, rows = boustrophedon_rows
    for early, late in zip(rows[0::2], rows[1::2]):
        assert early["seed"] == late["seed"]
        assert (early["budget_m"], late["budget_m"]) == (4.0, 8.0)
        assert early["walked_m"] == pytest.approx(4.0, abs=0.21) and late["reached"]
        assert late["footsteps"] > early["footsteps"]
        # More footsteps never leave the map more uncertain.
        assert late["mean_std_ncm3"] < early["mean_std_ncm3"] <= math.sqrt(5.0)
        for r in (early, late):
            assert r["route_hazard_cells"] <= r["hazard_cells"]
            for k in ("recall", "precision", "route_recall", "route_precision",
                      "route_recall_at_p"):
                assert math.isnan(r[k]) or 0.0 <= r[k] <= 1.0
            assert r["rover_success"] == float(r["rover_goals"] == 1 and not r["rover_stuck"])
            assert r["route_hits"] <= min(r["route_hazard_cells"], r["route_detected_cells"])
            if r["route_hazard_cells"]:
                assert r["route_recall"] == r["route_hits"] / r["route_hazard_cells"]
    recall, precision = pooled(rows)
    hazards = sum(r["route_hazard_cells"] for r in rows)
    assert math.isnan(recall) if hazards == 0 else 0.0 <= recall <= 1.0


def test_paired_difference_of_a_policy_with_itself_is_zero(boustrophedon_rows):
    _, rows = boustrophedon_rows
    twin = [{**r, "policy": "twin"} for r in rows]
    text = format_paired(rows + twin)
    assert "twin" in text and "+0.000 [+0.00, +0.00] (2)" in text
    assert set(re.findall(r"[+-]\d\.\d+", text)) <= {"+0.000", "+0.00", "-0.00"}
    assert format_paired(twin) == ""  # no baseline evaluated


class Pocket:
    """A firm 6 m field with one soft disc (0.05 N/cm³, r = 1.2 m) on the scout's first lane."""

    def __call__(self, rng):
        x = np.arange(0.05, 6.0, 0.1)
        xx, yy = np.meshgrid(x, x)
        alpha = np.where(np.hypot(xx - 0.5, yy - 3.0) < 1.2, 0.05, 3.0)
        return RegolithField("pocket", x, x, alpha, prior_mean_ncm3=1.5)


def test_walking_through_a_hazard_finds_it(monkeypatch):
    """On a known field the scout's first lane crosses a pocket the rover must not enter:
    recall is 0 before the scout reaches it and high after, with precision near 1."""
    import lsrc_env.training.evaluate as ev

    monkeypatch.setattr(ev, "ScoutRoverParallelEnv",
                        lambda config: ScoutRoverParallelEnv(config=config,
                                                             field_generator=Pocket()))
    # An RHex: the pocket (0.05 N/cm³) strands it, the firm ground (3 N/cm³) does not, and
    # the scout's reading of 3 N/cm³ (~1.5) stays far above its model's α* (0.73 at 20 kg).
    cfg = config_from_dict({**CFG.model_dump(), "map": {"prior_mean": 1.5},
                            "rovers": [{"type": "rhex", "payload_kg": 20.0}]})
    rows = evaluate_episode(cfg, BoustrophedonPolicy(), episode_seeds(Split.TEST, 1)[0],
                            EvalSettings(budgets_m=(1.0, 6.0), rover_time_s=5.0))
    before, after = rows
    assert before["hazard_cells"] > 50
    assert before["recall"] == 0.0
    assert after["recall"] > 0.3 and after["precision"] > 0.9


def test_policies_are_never_handed_the_truth():
    seen = []

    class Recording(RandomPolicy):
        def reset(self, context):
            seen.append((context.config, context.maps, context.seed))
            super().reset(context)

        def act(self, obs, maps):
            seen.append((obs, maps))
            return super().act(obs, maps)

    evaluate_episode(CFG, Recording(), episode_seeds(Split.TEST, 1)[0],
                     EvalSettings(budgets_m=(1.0,), rover_time_s=2.0))
    assert len(seen) > 5
    for args in seen:
        for a in args:
            assert not isinstance(a, RegolithField)
            assert isinstance(a, (np.ndarray, EstimatedMaps, int, type(CFG)))


def test_wider_lanes_spread_the_same_distance_over_more_of_the_field():
    seed = episode_seeds(Split.TEST, 1)[0]
    s = EvalSettings(budgets_m=(16.0,), rover_time_s=2.0)
    traces = []
    evaluate_episode(CFG, load_policy("boustrophedon"), seed, s, traces=traces)
    evaluate_episode(CFG, load_policy("boustrophedon:2.5"), seed, s, traces=traces)
    narrow, wide = (np.ptp(t.trail_xy[:, 0]) for t in traces)
    # 5.5 m lanes: 16 m reach the third lane of both; 1 m asks for 7 lanes (0.92 m apart),
    # 2.5 m for 4 lanes (1.83 m apart).
    assert narrow == pytest.approx(2 * 5.5 / 6, abs=0.01)
    assert wide == pytest.approx(2 * 5.5 / 3, abs=0.01)


def test_random_policy_is_seeded_by_the_episode():
    seed = episode_seeds(Split.TEST, 1)[0]
    s = EvalSettings(budgets_m=(2.0,), rover_time_s=2.0)
    a = evaluate_episode(CFG, RandomPolicy(), seed, s)
    b = evaluate_episode(CFG, RandomPolicy(), seed, s)
    assert a == b


def test_settings_and_policy_errors():
    with pytest.raises(ValueError, match="budgets_m"):
        EvalSettings(budgets_m=(10.0, 5.0))
    with pytest.raises(ValueError, match="min_precision"):
        EvalSettings(min_precision=0.0)
    with pytest.raises(ValueError, match="policy must be 'boustrophedon', 'boustrophedon:"):
        load_policy("lawnmower")
    with pytest.raises(ValueError, match="needs a number of metres"):
        load_policy("boustrophedon:wide")
    with pytest.raises(ValueError, match="lane_spacing_m must be > 0"):
        load_policy("boustrophedon:0")
    assert load_policy("boustrophedon:2.5").name == "boustrophedon_2.5m"
    with pytest.raises(FileNotFoundError):
        load_policy("missing.zip")


# --------------------------------------------------------------------------- command line
def test_lsrc_evaluate_writes_csv_figure_and_table(tmp_path, capsys):
    cfg = tmp_path / "env.yaml"
    import yaml

    cfg.write_text(yaml.safe_dump(CFG.model_dump()))
    out = tmp_path / "ev"
    assert lsrc(["evaluate", "--policy", "boustrophedon", "random", "--episodes", "1",
                 "--config", str(cfg), "--budgets", "2", "--rover-time-s", "5", "--out",
                 str(out), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "boustrophedon" in printed and "random" in printed and "±" not in printed.split(
        "\n")[0]
    with (out / "evaluation.csv").open() as fh:
        reader = csv.DictReader(fh)
        assert tuple(reader.fieldnames) == FIELDS
        rows = list(reader)
    assert [r["policy"] for r in rows] == ["boustrophedon", "random"]
    assert {r["split"] for r in rows} == {"test"}
    assert (out / "comparison.png").stat().st_size > 10_000
    assert not list(out.glob(".*tmp*"))


def test_lsrc_evaluate_errors_exit_2(tmp_path, capsys):
    assert lsrc(["evaluate", "--policy", "lawnmower", "--episodes", "1", "--out",
                 str(tmp_path)]) == 2
    assert "policy must be" in capsys.readouterr().err
    assert lsrc(["evaluate", "--policy", "random", "--episodes", "0", "--out",
                 str(tmp_path)]) == 2
    assert "--episodes must be >= 1" in capsys.readouterr().err
    assert not (tmp_path / "evaluation.csv").exists()


def test_evaluation_uses_the_training_env_by_default():
    """The default evaluation config is the training task's scenario (procedural), and the
    training budget is the largest default budget."""
    train_env = env_config(load_train_config("configs/train_scout.yaml"))
    assert train_env.scenario.name == "procedural"
    assert EvalSettings().budgets_m[-1] == train_env.scouts[0].budget_m
