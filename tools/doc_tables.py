"""Write the documentation's tables from the code, so that each fact has one source.

The docs hold marked regions::

    <!-- BEGIN generated: NAME -->
    ...
    <!-- END generated: NAME -->

and this script rewrites what lies between the two markers with the table ``NAME`` made
from the code: the observation and state spaces from the env's own ``ObservationLayout``
(an env built for every shipped config and layout), the reward terms from
``lsrc_env.env.reward.REWARD_TERMS``, the robots and scenarios from their registries, and
the env's arguments and termination rules from the ``scout_rover_v0`` docstring. The
files are README.md, every page under docs/ and the ``lsrc_env/scout_rover_v0.py`` module
docstring (the env's reference page).

    python tools/doc_tables.py            # rewrite the regions in place
    python tools/doc_tables.py --check    # exit 1 naming every region that is out of date

Run it as a script (``make docs`` does; ``tests/test_docs.py`` runs ``--check``): in a fresh
process the registries hold the built-in entries only, not a plugin some other code
registered.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BEGIN = re.compile(r"<!-- BEGIN generated: ([a-z_]+) -->")
END = "<!-- END generated: {} -->"
#: The layouts a table shows, as the flat keywords of ``parallel_env``.
LAYOUTS = {
    "per_role": {},
    "shared": {"obs_layout": "shared"},
    "route_aware": {"route_aware": True},
    "shared_route_aware": {"obs_layout": "shared", "route_aware": True},
    "rover_guide": {"rover_guide": True},
    "rover_approach": {"rover_guide": True, "rover_approach_m": 2.0},
}


def files() -> list[Path]:
    """Every file that may hold a generated region."""
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md")),
            ROOT / "lsrc_env" / "scout_rover_v0.py"]


# ------------------------------------------------------------------------------ the envs
_ENVS: dict[tuple[str, str], object] = {}


def env_configs() -> list[str]:
    """The shipped env configs (the ``train_*`` ones configure training, not an env)."""
    from lsrc_env.config import available_configs

    return [c for c in available_configs() if not c.startswith("train_")]


def make_env(config: str = "white_sands", layout: str = "per_role"):
    """One env per (config, layout), built once: only its spaces and layouts are read."""
    if (config, layout) not in _ENVS:
        from lsrc_env import scout_rover_v0

        _ENVS[config, layout] = scout_rover_v0.parallel_env(config, **LAYOUTS[layout])
    return _ENVS[config, layout]


def _agent(env, role: str) -> str:
    return next(a for a in env.possible_agents if a.startswith(role))


def _formula(layout, per: str) -> str:
    """``"5 + 4·k²"`` of an observation layout (scalars + k×k windows), or of the state
    (``per`` = ``"agent"``: per-agent scalars · (S+R) + map channels · G)."""
    scalars = [b for b in layout.blocks if b.shape == ()]
    grids = [b for b in layout.blocks if b.shape != ()]
    if per == "agent":
        agents = {b.name.split("/", 1)[0] for b in scalars}
        return f"{len(scalars) // len(agents)}·(S+R) + {len(grids)}·G"
    return f"{len(scalars)} + {len(grids)}·k²"


def _cell(text: str) -> str:
    """Text for a table cell: a pipe of its own (``|a|``) would end the cell."""
    return text.replace("|", "\\|")


def _shape(layout, name: str) -> tuple[int, ...]:
    return next(b.shape for b in layout.blocks if b.name == name)


def _window(layout) -> int:
    """k of an observation layout's k×k windows."""
    return _shape(layout, "map/mean")[0]


def _space(space) -> str:
    low, high = float(space.low.min()), float(space.high.max())
    return f"`Box({low:g}, {high:g}, ({', '.join(map(str, space.shape))},), {space.dtype})`"


def _names(layout) -> str:
    head = [b.name for b in layout.blocks if b.shape == ()]
    maps = [b.name for b in layout.blocks if b.shape != ()]
    return f"`{', '.join(head)}`; windows `{', '.join(maps)}`"


# ---------------------------------------------------------------------------- the tables
def table_spaces() -> str:
    """Every agent's action and observation space per layout, and the state."""
    rows = ["| space | shape (k = `observation.window_cells`; G = map cells) | blocks, in order |",
            "|---|---|---|"]
    env = make_env()
    scout = _agent(env, "scout")
    k = _window(env.observation_layout(scout))
    rows.append(f"| action, every agent | {_space(env.action_space(scout))} | normalised "
                "`(vx, vy)`; the norm clipped to 1, times the agent's top speed |")
    for label, layout, role in [
        ("scout observation", "per_role", "scout"),
        ("rover observation", "per_role", "rover"),
        ("every agent, `obs_layout=\"shared\"`", "shared", "scout"),
        ("scout, `route_aware=True`", "route_aware", "scout"),
        ("every agent, shared and route-aware", "shared_route_aware", "scout"),
        ("rover, `rover_guide=True`", "rover_guide", "rover"),
        ("rover, guided, `rover_approach_m=2`", "rover_approach", "rover"),
    ]:
        e = make_env(layout=layout)
        agent = _agent(e, role)
        lay = e.observation_layout(agent)
        rows.append(f"| {label} | `Box(-1, 1, ({_formula(lay, 'k')},), float32)`: "
                    f"{lay.size} at k = {k} | {_names(lay)} |")
    for label, layout in [("state, `env.state()`", "per_role"),
                          ("state, route-aware", "route_aware")]:
        lay = make_env(layout=layout).state_layout()
        per = [b.name.split("/", 1)[1] for b in lay.blocks if b.name.startswith(scout + "/")]
        maps = [b.name for b in lay.blocks if b.shape != ()]
        rows.append(f"| {label} | `Box(-1, 1, ({_formula(lay, 'agent')},), float32)` | per "
                    f"agent `{', '.join(per)}`; maps `{', '.join(maps)}` |")
    return "\n".join(rows)


def table_blocks() -> str:
    """Each observation block: its indices in every layout and what it holds."""
    layouts = {name: make_env(layout=name) for name in LAYOUTS}
    cols = [("scout", "per_role", "scout"), ("rover", "per_role", "rover"),
            ("shared", "shared", "scout"), ("scout, route-aware", "route_aware", "scout"),
            ("shared, route-aware", "shared_route_aware", "scout"),
            ("rover, guided", "rover_guide", "rover"),
            ("rover, guided + approach", "rover_approach", "rover")]
    lays = [layouts[lay].observation_layout(_agent(layouts[lay], role))
            for _, lay, role in cols]
    order: list[str] = []
    doc: dict[str, str] = {}
    for lay in lays:
        for b in lay.blocks:
            if b.name not in order:
                order.append(b.name)
            doc.setdefault(b.name, b.description)
    # The windows after every header entry, whatever layout first named them.
    order.sort(key=lambda n: n.startswith("map/"))
    k = _window(lays[0])
    rows = [f"Indices at k = {k} (the `white_sands` config; a window block is k·k entries, "
            "row-major `[iy, ix]`, north up):", "",
            "| block | " + " | ".join(c for c, _, _ in cols) + " | holds |",
            "|---|" + "---|" * len(cols) + "---|"]
    for name in order:
        cells = []
        for lay in lays:
            if name not in lay.names:
                cells.append("—")
                continue
            s = lay[name]
            cells.append(str(s.start) if s.stop == s.start + 1 else f"{s.start}–{s.stop - 1}")
        rows.append(f"| `{name}` | " + " | ".join(cells) + f" | {doc[name]} |")
    return "\n".join(rows)


def table_configs() -> str:
    """The shipped env configs: field, agents, window, map grid and the space sizes."""
    rows = ["| config | scenario | agents | k | map grid (ny × nx) | scout obs | rover obs "
            "| state |", "|---|---|---|---|---|---|---|---|"]
    for name in env_configs():
        env = make_env(name)
        cfg = env.core.cfg
        scout, rover = _agent(env, "scout"), _agent(env, "rover")
        shape = _shape(env.state_layout(), "map/mean")
        rovers = ", ".join(f"{r.type} {r.payload_kg:g} kg" for r in cfg.rovers)
        scouts = f"{len(cfg.scouts)} scout" + ("s" if len(cfg.scouts) > 1 else "")
        rows.append(f"| `{name}` | `{cfg.scenario.name}` | {scouts}; "
                    f"{rovers} | {cfg.observation.window_cells} | {shape[0]} × {shape[1]} | "
                    f"{env.observation_space(scout).shape[0]} | "
                    f"{env.observation_space(rover).shape[0]} | {env.state_space.shape[0]} |")
    return "\n".join(rows)


def table_rewards() -> str:
    """Every registered reward term: its role, scale key, default scale and summary."""
    from lsrc_env.env.reward import REWARD_TERMS

    rows = ["| role | term (`reward/<term>` in infos) | scale key | default scale | what it is |",
            "|---|---|---|---|---|"]
    for role, terms in REWARD_TERMS.items():
        for t in terms.values():
            rows.append(f"| {role} | `{t.name}` | `rewards.{role}.{t.key}` | "
                        f"{t.default_scale:g} | {_cell(t.summary)} |")
    return "\n".join(rows)


def table_robots() -> str:
    """The registered robots (``rovers[i].type``)."""
    from lsrc_env.robots import ROBOTS

    rows = ["| `rovers[i].type` | what it is | risk model (planners) | truth vehicle | "
            "model α* empty (N/cm³) |", "|---|---|---|---|---|"]
    for name, robot in ROBOTS.items():
        crit = robot.risk_model(0.0).critical_alpha_ncm3
        rows.append(f"| `{name}` | {_cell(robot.summary)} | `{robot.risk_model_class.__name__}` | "
                    f"`{robot.vehicle_class.__name__}` | {crit:.3f} |")
    return "\n".join(rows)


def table_scenarios() -> str:
    """The registered scenarios (``scenario.name``)."""
    from lsrc_env.scenarios import SCENARIOS

    rows = ["| `scenario.name` | what it is | size x × y (m) | default cell (m) |",
            "|---|---|---|---|"]
    for name, sc in sorted(SCENARIOS.items()):
        w, h = sc.size_m()
        rows.append(f"| `{name}` | {_cell(sc.summary)} | {w:g} × {h:g} | "
                    f"{sc.default_resolution_m:g} |")
    return "\n".join(rows)


def _docstring_section(lead: str) -> str:
    """The paragraph of the ``scout_rover_v0`` docstring that starts with ``**lead``, with
    the list that follows it: the env's reference says it once, the pages quote it."""
    from lsrc_env import scout_rover_v0

    paragraphs = scout_rover_v0.__doc__.split("\n\n")
    start = next(i for i, par in enumerate(paragraphs) if par.startswith(f"**{lead}"))
    out = [paragraphs[start]]
    for par in paragraphs[start + 1:]:
        if not par.startswith("- "):
            break
        out.append(par)
    return "\n\n".join(out)


def table_arguments() -> str:
    """The env constructors' arguments, from the ``scout_rover_v0`` docstring."""
    return _docstring_section("Arguments")


def table_termination() -> str:
    """Termination and truncation, from the ``scout_rover_v0`` docstring."""
    return _docstring_section("Termination")


TABLES: dict[str, Callable[[], str]] = {
    "spaces": table_spaces,
    "blocks": table_blocks,
    "configs": table_configs,
    "rewards": table_rewards,
    "robots": table_robots,
    "scenarios": table_scenarios,
    "arguments": table_arguments,
    "termination": table_termination,
}


# ------------------------------------------------------------------------- the rewriting
def rewrite(text: str, where: str, cache: dict[str, str]) -> str:
    """``text`` with every marked region's body replaced by its table.

    Raises:
        ValueError: an unknown table name or a region without its END marker.
    """
    out, pos = [], 0
    for m in BEGIN.finditer(text):
        if m.start() < pos:
            raise ValueError(f"{where}: region {m.group(1)!r} starts inside another")
        name = m.group(1)
        if name not in TABLES:
            raise ValueError(f"{where}: unknown generated table {name!r}; known: "
                             f"{', '.join(TABLES)}")
        end = text.find(END.format(name), m.end())
        if end < 0:
            raise ValueError(f"{where}: region {name!r} has no {END.format(name)!r}")
        if name not in cache:
            cache[name] = TABLES[name]()
        out += [text[pos:m.end()], "\n", cache[name], "\n"]
        pos = end
    out.append(text[pos:])
    return "".join(out)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--check", action="store_true",
                   help="change nothing; exit 1 if a region differs from the code")
    args = p.parse_args(argv)
    cache: dict[str, str] = {}
    stale, regions = [], 0
    for path in files():
        text = path.read_text(encoding="utf-8")
        regions += len(BEGIN.findall(text))
        new = rewrite(text, str(path.relative_to(ROOT)), cache)
        if new != text:
            stale.append(str(path.relative_to(ROOT)))
            if not args.check:
                path.write_text(new, encoding="utf-8")
    if args.check and stale:
        print("out of date with the code (run `python tools/doc_tables.py`): "
              + ", ".join(stale), file=sys.stderr)
        return 1
    verb = "would rewrite" if args.check else "rewrote"
    print(f"{regions} generated regions; {verb} {len(stale)} file(s)"
          + (f": {', '.join(stale)}" if stale else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
