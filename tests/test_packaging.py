"""The project works from a wheel, outside the checkout: configs are package data, found by
name; every command's defaults resolve from any folder."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
SHIPPED = {"white_sands", "ames_lhs1", "ames_chrono", "procedural", "train_scout", "team"}


@pytest.fixture(scope="module")
def wheel_dir(tmp_path_factory) -> Path:
    """The project's wheel, built from this checkout and unpacked (what pip installs)."""
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps",
                    "--no-build-isolation", "-w", str(out), str(ROOT)], check=True,
                   capture_output=True)
    wheel = next(out.glob("lsrc_env-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    assert {f"lsrc_env/configs/{n}.yaml" for n in SHIPPED} <= set(names)
    assert not any(n.startswith(("tests/", "benchmarks/")) for n in names)
    target = out / "site"
    zipfile.ZipFile(wheel).extractall(target)
    return target


def _run(code: list[str], cwd: Path, site: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(site), "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, *code], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=600)


def test_configs_are_found_by_name_from_the_installed_package(wheel_dir, tmp_path):
    out = _run(["-c", "import lsrc_env.config as c; print(c.__file__); "
                      "print(c.find_config('white_sands')); print(c.available_configs()); "
                      "print(c.resolve_config(None) == c.load_config('white_sands'))"],
               tmp_path, wheel_dir)
    assert out.returncode == 0, out.stderr
    module, path, names, same = out.stdout.splitlines()
    assert module.startswith(str(wheel_dir))  # the wheel's code, not the checkout's
    assert Path(path) == wheel_dir / "lsrc_env" / "configs" / "white_sands.yaml"
    assert SHIPPED <= set(eval(names)) and same == "True"


def test_every_command_parses_its_defaults_from_another_folder(wheel_dir, tmp_path):
    for command in ("mission", "bench planners", "evaluate", "map", "risk", "sweep",
                    "science", "estimate"):
        out = _run(["-m", "lsrc_env.cli", *command.split(), "--help"], tmp_path, wheel_dir)
        assert out.returncode == 0, (command, out.stderr)
        assert "``" not in out.stdout  # no reST markup in the help
    out = _run(["-m", "lsrc_env.cli", "mission", "--config", "nonesuch", "--out", "o"],
               tmp_path, wheel_dir)
    assert out.returncode == 2 and "shipped: ames_chrono, ames_lhs1" in out.stderr
    assert not (tmp_path / "o").exists()
