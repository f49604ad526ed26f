"""The README's Python examples run as written, from a folder outside the checkout (they are
the first code a user copies, and a pip-installed user has no ``configs/`` folder beside
them: configs are named, not paths)."""

import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), re.S)


def run_block(source: str, name: str, cwd: Path, monkeypatch) -> dict:
    """Run one example in a fresh namespace with ``cwd`` as the working directory; the
    planner registry is restored afterwards (an example may register a name)."""
    from lsrc_env.planning import base
    from lsrc_env.registry import Registry

    assert not cwd.resolve().is_relative_to(ROOT), "the examples must run outside the checkout"
    monkeypatch.chdir(cwd)
    # Start from the built-in planners only (another test in this process may have
    # registered a plugin of the same name), and keep the example's out of the registry.
    builtin = Registry("planner")
    builtin.update({k: v for k, v in base._REGISTRY.items()
                    if v.__module__.startswith("lsrc_env.")})
    monkeypatch.setattr(base, "_REGISTRY", builtin)
    namespace: dict = {"__name__": "__main__"}
    exec(compile(source, name, "exec"), namespace)
    return namespace


def test_readme_has_a_quick_start():
    assert BLOCKS and "parallel_env(" in BLOCKS[0]


def test_readme_examples_name_configs_not_paths():
    for block in BLOCKS:
        assert not re.search(r"configs/\w+\.yaml", block), block


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_readme_example_runs(index, monkeypatch, tmp_path):
    namespace = run_block(BLOCKS[index], f"README.md example {index}", tmp_path, monkeypatch)
    frame = namespace.get("frame")
    if frame is not None:  # the quick start renders one frame
        assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
