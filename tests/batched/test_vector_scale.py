"""benchmarks/vector_scale.py: its floor replays the map update's own GEMMs, and a tiny run
ends with its RESULT line (floor below the map update, local column, VMAS run or skipped)."""

from __future__ import annotations

import importlib.util
import math
import os
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "benchmarks" / "vector_scale.py"
ENV = {**os.environ, "OMP_NUM_THREADS": "1"}


def _script():
    sys.path.insert(0, str(SCRIPT.parent))  # its _harness
    try:
        spec = importlib.util.spec_from_file_location("vector_scale", SCRIPT)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(SCRIPT.parent))
    return module


def test_the_floor_replays_the_products_the_update_runs(monkeypatch):
    vs = _script()
    from lsrc_env.batched.maps import BatchedMaps
    from lsrc_env.mapping.maps import MapGrid

    grid = MapGrid.from_extent(0.0, 10.0, 0.0, 15.0, 0.25)
    maps = BatchedMaps(8, grid, capacity=40)
    for i in range(8):
        maps.reset(i, "running")
    spent = [0.0, 0.0, 0.0]
    recorder = vs.UpdateRecorder(maps.gp, spent, 2)
    seen: Counter = Counter()
    matmul = np.matmul

    def spy(a, b, *args, **kwargs):  # the GEMMs BatchedGP runs: (c, S·ny, w) @ (c, w, nx)
        if a.ndim == 3 and a.shape[1] == 2 * grid.shape[0]:
            in_place = np.shares_memory(b, maps.gp._engine.ex)  # the fields' own Ex tables
            seen[a.shape[2], a.shape[0], in_place] += 1
        return matmul(a, b, *args, **kwargs)

    monkeypatch.setattr(np, "matmul", spy)
    rng = np.random.default_rng(0)
    for step in range(20):  # uneven batches: fields 0-7, then every other, some twice
        field = np.arange(8) if step % 3 else np.array([1, 1, 3, 5, 5, 7])
        maps.update(field, rng.uniform(0, 10, (field.size, 2)), rng.uniform(1, 3, field.size),
                    rng.uniform(0.5, 1.0, field.size))
    monkeypatch.setattr(np, "matmul", matmul)
    products = recorder.products()
    assert products == seen and sum(products.values()) > 20
    assert {w for w, _, _ in products} >= {16, 32}  # counts crossed a bucket
    assert spent[2] > 0.0
    assert vs.time_products(products, maps.gp) > 0.0


def test_vector_scale_runs_and_prints_its_result_line():
    out = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--sizes", "1", "4",
                          "--steps", "8"],
                         capture_output=True, text=True, env=ENV, timeout=600, check=True)
    last = out.stdout.strip().splitlines()[-1]
    assert last.startswith("RESULT ")
    values = {k: float(v) for k, v in (item.split("=") for item in last.split()[1:])}
    for key in ("lsrc_exact_4", "floor_exact_4", "floor_ratio_4", "glue_us_per_field_step",
                "lsrc_local_4", "single_env_steps_per_s", "map_us_per_field_step",
                "reset_us_per_field_step", "lsrc_exact_1", "lsrc_local_1", "speedup_1",
                "speedup_4"):
        assert values[key] >= 0, key
    # The floor: positive, below the map update of the same footsteps.
    assert 0 < values["floor_exact_4"] < values["map_us_per_field_step"]
    assert values["floor_ratio_4"] > 1
    assert values["lsrc_local_4"] > 0 and "local path: " in out.stdout
    for n in (1, 4):  # VMAS run, or skipped and said
        if math.isnan(values[f"vmas_{n}"]):
            assert "VMAS: not importable" in out.stdout
        else:
            assert values[f"vmas_{n}"] > 0


def test_the_torch_backend_is_the_vector_env_on_the_torch_engine():
    pytest.importorskip("torch")
    vs = _script()
    numpy_env = vs.make_vector(3, vs.KWARGS, "numpy", "cpu")
    torch_env = vs.make_vector(3, vs.KWARGS, "torch", "cpu")
    assert type(torch_env.engine).__name__ == "TorchScoutCoverage"
    a, _ = numpy_env.reset(seed=4)
    b, _ = torch_env.reset(seed=4)
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(90):  # past the ~60-step episodes: next-step autoresets on both
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-10)
        acts = rng.uniform(-1, 1, (3, 2))
        a, ra, ta, ua, _ = numpy_env.step(acts)
        b, rb, tb, ub, _ = torch_env.step(acts)
        assert isinstance(b, np.ndarray) and isinstance(rb, np.ndarray)
        np.testing.assert_allclose(rb, ra, rtol=0, atol=1e-10)
        assert (tb == ta).all() and (ub == ua).all()
        ended += int((ta | ua).sum())
    assert ended >= 3
