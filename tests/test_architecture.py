"""The package's dependencies run one way, in pipeline order, without cycles.

terrain → sensing → mapping → risk | terramechanics → science → planning → env and its
views → agents → missions (and record) → training and bench → cli. Every import of a
``lsrc_env`` module by another (at module level or inside a function) is read from the
source; an import against that order, an import cycle between
modules, an import of the top-level ``agents`` package from the library, or an import between
the truth physics (``terramechanics``) and the planners' risk models (``risk``) fails.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
PKG = ROOT / "lsrc_env"

# Layer of each top-level part of the package (lower layers never import higher ones).
LAYERS = {
    "lsrc_env": 0, "errors": 0, "geometry": 0, "fileio": 0, "stats": 0,
    "terrain": 1,
    "sensing": 2,
    "mapping": 3,
    "risk": 4, "terramechanics": 4,
    "science": 5,
    "planning": 6, "robots": 6, "scenarios": 6, "schema": 0, "plugins": 0, "registry": 0,
    "config": 7, "env": 7, "views": 7, "scout_rover_v0": 7,
    "agents": 8,
    "missions": 9, "record": 9, "warmup": 9,
    "training": 10, "bench": 10,
    "cli": 11,
}
# Parts of one layer that must not import each other.
APART = [("risk", "terramechanics")]


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in PKG.rglob("*.py")}


def _imports(path: Path, modules: dict[str, Path]) -> set[str]:
    """The ``lsrc_env`` modules (and ``agents``) a file imports, anywhere in it."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[:len(anchor) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            for a in node.names:
                sub = f"{base}.{a.name}"
                out.add(sub if sub in modules else base)
    return {m for m in out if m.split(".")[0] in ("lsrc_env", "agents")}


def _part(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "lsrc_env"


def back_edges(graph: dict[str, set[str]]) -> list[str]:
    """Every import against the layer order, of ``agents``, or between apart parts."""
    bad = []
    for mod, deps in graph.items():
        for dep in deps:
            if dep.split(".")[0] == "agents":
                bad.append(f"{mod} imports the top-level agents package ({dep})")
                continue
            a, b = _part(mod), _part(dep)
            if b != "lsrc_env" and LAYERS[b] > LAYERS[a]:
                bad.append(f"{mod} (layer {LAYERS[a]}) imports {dep} (layer {LAYERS[b]})")
            if (a, b) in APART or (b, a) in APART:
                bad.append(f"{mod} imports {dep}: {a} and {b} must stay independent")
    return bad


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Import cycles between modules. A package's ``__init__`` importing its own submodules
    is its job; an edge from a module to one of its parent packages is not followed (the
    ``__init__`` files only re-export)."""
    def edges(m: str) -> set[str]:
        return {d for d in graph.get(m, ()) if d in graph and d != m
                and not m.startswith(d + ".")}

    state: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for d in sorted(edges(m)):
            if state.get(d) == 1:
                found.append(stack[stack.index(d):] + [d])
            elif d not in state:
                visit(d)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)
    return found


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    modules = _modules()
    return {m: _imports(p, modules) for m, p in modules.items()}


def test_every_part_of_the_package_has_a_layer():
    parts = {_part(m) for m in _modules()}
    assert parts <= set(LAYERS), f"parts without a layer: {sorted(parts - set(LAYERS))}"


def test_the_graph_holds_the_imports_inside_functions_too(graph):
    # config checks names against the registries with imports inside its validators.
    assert "lsrc_env.planning" in graph["lsrc_env.config"]
    assert "lsrc_env.env.core" in graph["lsrc_env.views.pettingzoo"]


def test_no_import_runs_against_the_pipeline(graph):
    bad = back_edges(graph)
    assert not bad, "\n".join(bad)


def test_there_is_no_import_cycle(graph):
    found = cycles(graph)
    assert not found, "import cycles:\n" + "\n".join(" -> ".join(c) for c in found)


def test_the_checks_find_a_back_edge_a_cycle_and_an_agents_import():
    fake = {"lsrc_env.terrain.fields": {"lsrc_env.env.core"},
            "lsrc_env.env.core": {"lsrc_env.env.observer"},
            "lsrc_env.env.observer": {"lsrc_env.env.core"},
            "lsrc_env.risk.maps": {"lsrc_env.terramechanics.wheel"},
            "lsrc_env.missions.run": {"agents.boustrophedon"}}
    bad = back_edges(fake)
    assert any("terrain.fields (layer 1) imports lsrc_env.env.core" in b for b in bad)
    assert any("must stay independent" in b for b in bad)
    assert any("top-level agents package" in b for b in bad)
    assert cycles(fake) == [["lsrc_env.env.core", "lsrc_env.env.observer", "lsrc_env.env.core"]]
