"""Shared test fixtures: paths to the real robot data (copies of ../shared/data)."""

from pathlib import Path

import pytest

from lsrc_env import limit_blas_threads

# Many small linear-algebra calls: threaded BLAS only adds synchronisation on 2 cores.
limit_blas_threads(1)

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="session")
def data_dir() -> Path:
    return DATA


@pytest.fixture(scope="session")
def traveler_traces() -> dict[str, list[Path]]:
    """The real Traveler penetrometer traces, split by packing as the lab labels them."""
    files = sorted((DATA / "traveler_penetration").glob("*.csv"))
    return {
        "loose": [f for f in files if f.name.startswith("GB_V0565")],
        "dense": [f for f in files if f.name.startswith("GB_V0625")],
    }


@pytest.fixture(scope="module")
def ray_local():
    """A local one-CPU Ray instance for a module's RLlib tests (skipped without Ray), shut
    down after the module unless one was running already."""
    ray = pytest.importorskip("ray")
    pytest.importorskip("ray.rllib")
    started = not ray.is_initialized()
    if started:
        ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False,
                 logging_level="ERROR")
    yield ray
    if started:
        ray.shutdown()
