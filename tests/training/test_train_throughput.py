"""benchmarks/train_throughput.py runs and ends with its RESULT line (a tiny run)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def test_train_throughput_runs_and_prints_its_result_line():
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "train_throughput.py"),
                          "--quick", "--n-steps", "16"],
                         capture_output=True, text=True, env=env, timeout=600, check=True)
    last = out.stdout.strip().splitlines()[-1]
    assert last.startswith("RESULT ")
    values = dict(item.split("=") for item in last.split()[1:])
    assert sorted(values) == ["batched_2", "ratio_2", "subprocess_2"]
    assert all(float(v) > 0 for v in values.values())
    assert "2 subprocess" in out.stdout and "2 batched" in out.stdout  # the table's rows


def test_scale_throughput_runs_and_prints_its_result_line():
    """benchmarks/scale_throughput.py: both paths of the scale recipe timed, a ratio of the
    same run."""
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "scale_throughput.py"),
                          "--quick"],
                         capture_output=True, text=True, env=env, timeout=600, check=True)
    last = out.stdout.strip().splitlines()[-1]
    assert last.startswith("RESULT ")
    values = dict(item.split("=") for item in last.split()[1:])
    assert sorted(values) == ["device", "ratio_8", "sb3_8", "torchrl_8"]
    assert values["device"] == "cpu"
    rates = [float(values[k]) for k in ("sb3_8", "torchrl_8")]
    assert all(r > 0 for r in rates)
    assert float(values["ratio_8"]) == pytest.approx(rates[1] / rates[0], rel=1e-2)


def test_scale_throughput_times_rllib_beside_them_when_asked():
    """--rllib adds RLlib's PPO on env copies, its rate and its ratio to SB3's in the same run."""
    pytest.importorskip("ray.rllib")
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "scale_throughput.py"),
                          "--quick", "--rllib"],
                         capture_output=True, text=True, env=env, timeout=600, check=True)
    values = dict(item.split("=") for item in out.stdout.strip().splitlines()[-1].split()[1:])
    assert {"rllib_8", "rllib_ratio_8"} <= set(values)
    assert float(values["rllib_ratio_8"]) == pytest.approx(
        float(values["rllib_8"]) / float(values["sb3_8"]), rel=1e-2)
