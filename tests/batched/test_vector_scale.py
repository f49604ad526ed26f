"""benchmarks/vector_scale.py runs and ends with its RESULT line (a tiny run)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_vector_scale_runs_and_prints_its_result_line():
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "vector_scale.py"),
                          "--quick", "--sizes", "1", "4", "--steps", "8"],
                         capture_output=True, text=True, env=env, timeout=600, check=True)
    last = out.stdout.strip().splitlines()[-1]
    assert last.startswith("RESULT ")
    values = dict(item.split("=") for item in last.split()[1:])
    for key in ("lsrc_exact_1", "lsrc_exact_4", "single_env_steps_per_s",
                "glue_us_per_field_step", "reset_us_per_field_step", "speedup_4"):
        assert float(values[key]) >= 0, key
    assert "VMAS" in out.stdout  # run or skipped, said either way
