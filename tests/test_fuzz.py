"""Property-based fuzzing of every input surface, with ``hypothesis``.

Surfaces: configs (dict mutations of the shipped configs, then an episode), actions (the
parallel and AEC envs, both Gymnasium views, the vector env), reset arguments, file readers
(traces, measurement logs, maps, hypotheses, plugin planners: corrupt bytes and corrupt
arrays), the command line (argv mutations of every command, run in-process through
``lsrc_env.cli.main`` in a temporary working folder), output destinations (existing files,
directories, read-only files, pipes, symlinks, a rename failing at any point: through
``lsrc_env.fileio.staged_outputs`` and the commands), configs nested around the depth limit
and far beyond, maps and logs at coordinates near ±1.8e308 m, a Ray backend that does not
start, and the env's lifecycle (a ``RuleBasedStateMachine``: reset, step, render, deepcopy,
pickle and close in any order).

Each case ends in one of two ways:

- success: every output finite and inside its declared space (observations in their Box,
  rewards and infos finite, files complete and readable, no NaN/inf in an npz, no inf in a
  CSV);
- the documented refusal: a ``ValueError`` (``ConfigError``, ``FileFormatError``,
  ``TooLargeError``, ``MapFileError``, ``MissionError``) or a ``TypeError`` from the library
  (an ``OutputError`` for a destination), its message naming the problem (not a raw
  numpy/Python message such as "could not broadcast"; the quoted error of a user's plugin
  after its file and line is the user's own, :func:`own_words`); exit status 2 with one line
  ``lsrc <command>: error: ...`` from the command line; and then no new or changed file, and
  never a staged ``.name.*.tmp`` or ``.bak`` one, left behind.

Memory is capped: ``LSRC_MEMORY_LIMIT_GIB`` is 0.25 for the module (so the guard refuses what
would be large) and the address space of the process (``RLIMIT_AS``) is limited to what it
uses now plus 3 GiB, so an allocation the guard missed fails the case (an "out of memory"
message is a failure too: the guard must refuse first).

Profiles (``HYPOTHESIS_PROFILE``): ``short`` (default, ``make test``; derandomised, 60 cases
per test scaled per surface, the file in under a minute on one core) and ``long``
(``make fuzz``: random seeds, 2,000 cases per test scaled the same way). Every failure a run
finds is kept as an ``@example`` of its test (``Replay`` stands for ``st.data()``).
"""

from __future__ import annotations

import collections
import contextlib
import copy
import csv
import errno
import io
import json
import math
import os
import re
import resource
import warnings
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from lsrc_env.cli.sweep import SWEEP_COLUMNS
from lsrc_env.config import ConfigError, config_from_dict, load_config, merge_overrides
from lsrc_env.errors import MEMORY_LIMIT_ENV

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).parent / "data"
TRACE = DATA / "traveler_penetration" / "GB_V0625_1_Mon_Feb_19_19_58_21_2024.csv"

# ------------------------------------------------------------------ profiles
_COMMON = dict(deadline=None, database=None, print_blob=True,
               suppress_health_check=list(HealthCheck))
settings.register_profile("short", max_examples=60, derandomize=True, **_COMMON)
settings.register_profile("long", max_examples=2000, derandomize=False, **_COMMON)
PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "short")
if PROFILE not in ("short", "long"):
    raise ValueError(f"HYPOTHESIS_PROFILE must be 'short' or 'long', got {PROFILE!r}")
_BASE = settings.get_profile(PROFILE)


def fuzz(scale: float = 1.0):
    """The profile's settings with ``scale`` x its number of cases (expensive surfaces
    take fewer)."""
    return settings(_BASE, max_examples=max(3, round(_BASE.max_examples * scale)))


#: Outcomes per surface ("config: refused", "cli map: 0", ...), printed at the end of the
#: module when LSRC_FUZZ_STATS is set (``make fuzz`` sets it).
OUTCOMES: collections.Counter = collections.Counter()
#: The command line's errors by their first words (what the mutations ran into).
CLI_ERRORS: collections.Counter = collections.Counter()
#: Steps inside a case (env steps of the lifecycle programs): not cases themselves.
STEPS: collections.Counter = collections.Counter()


@pytest.fixture(scope="module", autouse=True)
def outcome_report(request):
    yield
    reporter = request.config.pluginmanager.get_plugin("terminalreporter")
    capture = request.config.pluginmanager.get_plugin("capturemanager")
    if os.environ.get("LSRC_FUZZ_STATS") and reporter is not None and capture is not None:
        with capture.global_and_fixture_disabled():
            reporter.write_line(f"\nfuzz outcomes ({PROFILE} profile):")
            for key, n in sorted(OUTCOMES.items()):
                reporter.write_line(f"  {key}: {n}")
            reporter.write_line(f"  total: {sum(OUTCOMES.values())}")
            for key, n in sorted(STEPS.items()):
                reporter.write_line(f"  ({key}: {n})")
            reporter.write_line("most frequent command-line errors:")
            for key, n in CLI_ERRORS.most_common(25):
                reporter.write_line(f"  {n:5d}  {key}")


# ------------------------------------------------------------------ memory cap
@pytest.fixture(scope="module", autouse=True)
def memory_capped():
    """The memory guard at 0.25 GiB and the address space at its present size + 3 GiB."""
    old_env = os.environ.get(MEMORY_LIMIT_ENV)
    os.environ[MEMORY_LIMIT_ENV] = "0.25"
    old_as = resource.getrlimit(resource.RLIMIT_AS)
    with open("/proc/self/status") as fh:
        vm = next(int(line.split()[1]) * 1024 for line in fh if line.startswith("VmSize:"))
    cap = vm + 3 * 1024**3
    if old_as[1] != resource.RLIM_INFINITY:
        cap = min(cap, old_as[1])
    resource.setrlimit(resource.RLIMIT_AS, (cap, old_as[1]))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, old_as)
        if old_env is None:
            os.environ.pop(MEMORY_LIMIT_ENV, None)
        else:
            os.environ[MEMORY_LIMIT_ENV] = old_env


# ------------------------------------------------------------------ shared checks
#: Raw messages of numpy and Python: an internal error passed through as if it were a check.
#: (Checked on :func:`own_words`: the quoted error of a user's plugin code is not ours.)
RAW_MESSAGES = re.compile(
    r"inhomogeneous shape|setting an array element|could not broadcast|operands could not|"
    r"unsupported operand|object of type '|'NoneType' object|not subscriptable|is not iterable|"
    r"could not convert|invalid literal for|positional argument|unhashable type|"
    r"cannot reshape|math domain error|must not contain infs|zero-size array|"
    r"truth value of an array|index \d+ is out of bounds|list index out of range|"
    r"out of memory|Traceback|np\.float64|array\(\[")

#: Where a message quotes the error of a user's own code (a plugin), after its file and line:
#: ``.../plugin.py, line 9: SyntaxError: positional argument follows keyword argument``
#: names the file, the line and the problem, which is a clear message, whatever its words.
QUOTED_CODE_ERROR = re.compile(r"\.py, line \d+: [A-Za-z_][\w.]*: .*$", re.DOTALL)


def own_words(msg: str) -> str:
    """``msg`` without a quoted error of the user's code (:data:`QUOTED_CODE_ERROR`): what
    the library itself says, which :data:`RAW_MESSAGES` checks."""
    return QUOTED_CODE_ERROR.sub("", msg)


def raw_message(msg: str) -> re.Match | None:
    """The raw numpy/Python words in the library's own part of ``msg``, if any."""
    return RAW_MESSAGES.search(own_words(msg))


DOCUMENTED = (ValueError, TypeError)


def test_the_oracle_reads_the_library_s_own_words():
    """A located SyntaxError of a plugin is a clear message whatever its words; a raw
    Python/numpy message in the library's own part stays refused."""
    located = ("cannot load planner module /tmp/x/plugin.py: /tmp/x/plugin.py, line 9: "
               "SyntaxError: positional argument follows keyword argument")
    assert raw_message(located) is None
    assert raw_message("plugin.py, line 2: TypeError: f() takes 1 positional argument") is None
    assert raw_message("f() takes 1 positional argument but 2 were given")
    assert raw_message("operands could not be broadcast together; see plugin.py")
    assert raw_message("value np.float64(1.0) for x.py, line 3")  # before the quote: ours


class Replay:
    """Stands for ``st.data()`` in an ``@example``: its draws return ``values`` in order, so
    a failure found with ``st.data()`` is kept as an explicit example and re-run for good."""

    def __init__(self, *values) -> None:
        self._values = list(values)

    def draw(self, strategy, label=None):
        return self._values.pop(0)

    def __repr__(self) -> str:
        return f"Replay({', '.join(map(repr, self._values))})"


def check_refusal(err: BaseException, *fragments: str) -> None:
    """A documented refusal: its type, a message that names the problem (and ``fragments``)."""
    assert isinstance(err, DOCUMENTED), f"{type(err).__name__}: {err}"
    assert not isinstance(err, (MemoryError, OverflowError, FloatingPointError,
                                ZeroDivisionError, IndexError, KeyError)), repr(err)
    msg = str(err)
    assert msg.strip(), f"{type(err).__name__} without a message"
    assert not raw_message(msg), f"{type(err).__name__}: {msg}"
    for fragment in fragments:
        assert fragment in msg, (fragment, msg)


def check_box(space, value, what: str) -> None:
    value = np.asarray(value)
    assert value.dtype == space.dtype, (what, value.dtype)
    assert value.shape == space.shape, (what, value.shape)
    assert np.isfinite(value).all(), what
    assert space.contains(value), (what, float(value.min()), float(value.max()))


def check_finite_info(info: dict, what: str) -> None:
    for key, v in info.items():
        if isinstance(v, (bool, np.bool_, str)) or v is None:
            continue
        if isinstance(v, dict):
            check_finite_info(v, what)
        elif isinstance(v, (int, float, np.number)):
            # NaN stands for "not defined yet" (a rover's slip before it has moved).
            assert not math.isinf(float(v)), (what, key, v)


def staged_files(folder: Path) -> list[Path]:
    """Temporary files of :func:`lsrc_env.fileio.staged_outputs` left in ``folder``."""
    return [p for p in folder.rglob(".*") if ".tmp" in p.name]


def files_in(folder: Path) -> set[Path]:
    return {p for p in folder.rglob("*") if p.is_file()}


# ------------------------------------------------------------------ configs
SHIPPED = ("white_sands", "ames_lhs1", "ames_chrono", "procedural")
_SHIPPED_DICTS: dict[str, dict] = {}


def shipped(name: str) -> dict:
    if name not in _SHIPPED_DICTS:
        _SHIPPED_DICTS[name] = load_config(name).model_dump(mode="python")
    return copy.deepcopy(_SHIPPED_DICTS[name])


def nodes(tree, path=()):
    """Every (path, value) of a nested dict/list, containers included."""
    yield path, tree
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield from nodes(v, (*path, k))
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            yield from nodes(v, (*path, i))


ODD_VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**20), 10**20),
    st.sampled_from([0, -1, 1, 2, 1e-300, 1e300, -1e300, 1e-9, 1e9, 1e15, 0.5, "", "abc",
                     "1.5", None, True, False, [], {}, [1.0], [1.0, 2.0], [[1.0, 2.0]],
                     [[1e300, 1e300]], [[math.nan, 0.0]], "white_sands", "procedural",
                     "rhex", "wheeled", "running", "scenario", "shared", "per_role",
                     "risk_model", "terramechanics"]),
    st.text(max_size=4),
)
SCALES = st.sampled_from([0.0, -1.0, 1e-300, 1e-6, 0.1, 0.5, 2.0, 10.0, 1e3, 1e6, 1e12, 1e300])


@st.composite
def mutated_config(draw) -> dict:
    name = draw(st.sampled_from(SHIPPED))
    data = shipped(name)
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p, _v in nodes(data) if p]
        path = draw(st.sampled_from(paths))
        parent = data
        for key in path[:-1]:
            parent = parent[key]
        old = parent[path[-1]]
        op = draw(st.sampled_from(["replace", "scale", "scale", "delete", "unknown"]))
        if op == "scale" and isinstance(old, (int, float)) and not isinstance(old, bool):
            new = old * draw(SCALES)
            parent[path[-1]] = int(new) if isinstance(old, int) and math.isfinite(new) else new
        elif op == "delete" and isinstance(parent, dict):
            del parent[path[-1]]
        elif op == "unknown" and isinstance(parent, dict):
            parent[draw(st.sampled_from(["colour", "dt", "Resolution_m", "x"]))] = 1
        else:  # a copy: sampled lists are shared objects (one put inside itself recurses)
            parent[path[-1]] = copy.deepcopy(draw(ODD_VALUES))
    return data


def run_episode(cfg, steps: int = 3) -> str:
    """Build the parallel env on ``cfg``, reset and step it with sampled actions, checking
    every observation, reward, info and the state against their spaces."""
    from lsrc_env import scout_rover_v0

    try:
        env = scout_rover_v0.parallel_env(cfg)
    except DOCUMENTED as err:  # refused at the first reset (targets off the field, ...)
        check_refusal(err)
        return "refused at reset"
    obs, infos = env.reset(seed=1)
    for a, o in obs.items():
        check_box(env.observation_space(a), o, a)
    check_box(env.state_space, env.state(), "state")
    rng = np.random.default_rng(0)
    for _ in range(steps):
        if not env.agents:
            break
        acts = {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents}
        obs, rewards, terms, truncs, infos = env.step(acts)
        for a in obs:
            check_box(env.observation_space(a), obs[a], a)
            assert math.isfinite(rewards[a]), (a, rewards[a])
            check_finite_info(infos[a], a)
        check_box(env.state_space, env.state(), "state")
    return "episode ran"


@fuzz(1.0)
@given(mutated_config())
def test_fuzz_config_mutations(data):
    """A mutated shipped config is refused by name (ConfigError, or a ValueError at the
    first reset), or an episode on it stays finite and inside its spaces."""
    try:
        cfg = config_from_dict(data, source="<fuzz>")
    except ConfigError as err:
        check_refusal(err, "<fuzz>")
        OUTCOMES["config: refused"] += 1
        return
    OUTCOMES["config: accepted, " + run_episode(cfg)] += 1


@fuzz(0.5)
@given(st.sampled_from(SHIPPED), st.data())
def test_fuzz_config_yaml_text(name, data):
    """The YAML text of a shipped config with a line dropped, duplicated or garbled: a
    ConfigError naming the file, or a valid config."""
    text = yaml.safe_dump(shipped(name), sort_keys=False)
    lines = text.splitlines()
    i = data.draw(st.integers(0, len(lines) - 1))
    op = data.draw(st.sampled_from(["drop", "duplicate", "garble", "indent", "tab"]))
    if op == "drop":
        del lines[i]
    elif op == "duplicate":
        lines.insert(i, lines[i])
    elif op == "garble":
        lines[i] = data.draw(st.text(max_size=20).filter(lambda s: "\n" not in s and
                                                                "\r" not in s))
    elif op == "indent":
        lines[i] = "   " + lines[i]
    else:
        lines[i] = "\t" + lines[i]
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "fuzzed.yaml"
        path.write_text("\n".join(lines) + "\n", encoding="utf-8")
        try:
            load_config(path)
            OUTCOMES["yaml: accepted"] += 1
        except ConfigError as err:
            check_refusal(err, str(path))
            OUTCOMES["yaml: refused"] += 1


# ------------------------------------------------------------------ actions
SMALL = {"map": {"resolution_m": 0.5}, "limits": {"max_cycles": 30}}
_ENVS: dict[str, object] = {}


def env_of(api: str):
    """One env per API for the module (reset when its episode ends)."""
    if api not in _ENVS:
        from lsrc_env import scout_rover_v0
        from lsrc_env.views.gymnasium import RoverNavEnv, ScoutCoverageEnv
        from lsrc_env.views.vector import ScoutCoverageVectorEnv

        make = {"parallel": lambda: scout_rover_v0.parallel_env(overrides=SMALL),
                "aec": lambda: scout_rover_v0.env(overrides=SMALL),
                "scout_view": lambda: ScoutCoverageEnv(overrides=SMALL),
                "rover_view": lambda: RoverNavEnv(overrides=SMALL),
                "vector": lambda: ScoutCoverageVectorEnv(2, overrides=SMALL)}[api]
        env = make()
        env.reset(seed=0)
        _ENVS[api] = env
    return _ENVS[api]


SCALARS = st.one_of(st.floats(), st.integers(-(10**30), 10**30), st.booleans(),
                    st.complex_numbers(), st.text(max_size=3), st.none())
ARRAYS = hnp.arrays(
    dtype=st.sampled_from([np.float32, np.float64, np.int64, np.uint8, np.bool_,
                           np.complex128, np.dtype("<U3"), np.float16]),
    shape=hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=3))
VALID = hnp.arrays(np.float32, (2,), elements=st.floats(-1, 1, width=32))
ACTION = st.one_of(VALID, VALID, VALID, ARRAYS, SCALARS,
                   st.lists(SCALARS, max_size=4), st.lists(st.lists(SCALARS, max_size=3),
                                                           max_size=3),
                   hnp.arrays(np.float64, (2,), elements=st.floats(allow_nan=True,
                                                                   allow_infinity=True)))


def _cycle(env, api: str) -> int:
    if api == "vector":  # the batched engine's state, or the per-env fallback's first env
        if hasattr(env, "engine"):
            return int(env.engine.state.cycle[0])
        return env.envs[0].core.episode.cycle
    if api == "aec":  # OrderEnforcingWrapper(_CheckedAEC(parallel env))
        return env.env.env.core.episode.cycle
    return env.core.episode.cycle


@fuzz(1.0)
@given(st.sampled_from(["parallel", "aec", "scout_view", "rover_view", "vector"]),
       st.lists(ACTION, min_size=1, max_size=5))
def test_fuzz_actions(api, actions):
    """Any action: the step runs with finite outputs inside the spaces, or it is refused
    (TypeError/ValueError naming the action) and the episode has not moved."""
    env = env_of(api)
    for action in actions:
        # A finished episode starts again first (its cycle is then 0).
        if api in ("parallel", "aec") and not env.agents:
            env.reset(seed=_cycle(env, api))
        elif api in ("scout_view", "rover_view") and not env.core.alive(env.agent):
            env.reset(seed=_cycle(env, api))
        before = _cycle(env, api)
        try:
            if api == "parallel":
                acts = {a: action if a == env.agents[0] else np.zeros(2, np.float32)
                        for a in env.agents}
                obs, rewards, terms, truncs, infos = env.step(acts)
                for a in obs:
                    check_box(env.observation_space(a), obs[a], a)
                    assert math.isfinite(rewards[a])
                    check_finite_info(infos[a], a)
            elif api == "aec":
                agent = env.agent_selection
                if env.terminations[agent] or env.truncations[agent]:
                    env.step(None)
                    continue
                env.step(action)
                for a in env.agents:
                    check_box(env.observation_space(a), env.observe(a), a)
                    assert math.isfinite(env.rewards[a])
            elif api == "vector":
                if np.asarray(action, dtype=object).shape == (2,):
                    action = [action, action]  # one row per field
                obs, rewards, terms, truncs, infos = env.step(action)
                check_box(env.observation_space, obs, "vector obs")
                assert np.isfinite(rewards).all()
            else:
                obs, reward, term, trunc, info = env.step(action)
                check_box(env.observation_space, obs, api)
                assert math.isfinite(reward)
                check_finite_info(info, api)
            OUTCOMES[f"action {api}: stepped"] += 1
        except DOCUMENTED as err:
            check_refusal(err, "action")
            assert _cycle(env, api) == before, "a refused action moved the episode"
            OUTCOMES[f"action {api}: refused"] += 1


SEEDS = st.one_of(st.none(), st.integers(-(2**70), 2**70), st.floats(), st.text(max_size=3),
                  st.booleans(), st.lists(st.integers(-3, 3), max_size=3))
OPTIONS = st.one_of(st.none(), st.dictionaries(st.text(max_size=5), st.integers(), max_size=2))


@fuzz(0.5)
@given(st.sampled_from(["parallel", "aec", "scout_view", "vector"]), SEEDS, OPTIONS)
def test_fuzz_reset_arguments(api, seed, options):
    """A seed is None or an int >= 0 (else a TypeError naming it); options are named in a
    warning, never silently ignored."""
    env = env_of(api)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            out = env.reset(seed=seed, options=options)
        except DOCUMENTED as err:
            check_refusal(err, "seed")
            OUTCOMES["reset: refused"] += 1
            return
    OUTCOMES["reset: accepted"] += 1
    if api == "aec":
        for a in env.agents:
            check_box(env.observation_space(a), env.observe(a), a)
    elif api == "parallel":
        for a, o in out[0].items():
            check_box(env.observation_space(a), o, a)
    else:
        check_box(env.observation_space, out[0], api)
    if options and not (api == "vector" and set(options) <= {"reset_mask"}):
        assert any("ignoring" in str(w.message) for w in caught), options


KEYWORD_VALUES = st.one_of(st.none(), st.integers(-3, 12), st.floats(), st.booleans(),
                           st.sampled_from(["rhex", "wheeled", "tank", "", "shared",
                                            "per_role", [0, 1e300, 0, 1], [1, 4, 1, 5],
                                            [0, 1, 2], "abc", 1e-9, 1e9, 10**30]))
KEYWORDS = {
    "parallel": ["max_cycles", "n_scouts", "n_rovers", "rover", "payload_kg", "width_m",
                 "height_m", "obs_layout"],
    "rover_view": ["max_episode_steps", "rover", "payload_kg", "width_m", "height_m",
                   "survey_lane_spacing_m", "survey_region"],
    "vector": ["num_envs", "max_episode_steps", "autoreset_mode"],
}


@fuzz(0.3)
@given(st.sampled_from(sorted(KEYWORDS)), st.sampled_from(["procedural", "white_sands"]),
       st.data())
def test_fuzz_constructor_keywords(api, config, data):
    """The envs' flat keywords: a working env whose first observation is in its space, or a
    documented refusal naming the keyword's setting."""
    from lsrc_env import scout_rover_v0
    from lsrc_env.views.gymnasium import RoverNavEnv
    from lsrc_env.views.vector import ScoutCoverageVectorEnv

    names = data.draw(st.lists(st.sampled_from(KEYWORDS[api]), min_size=1, max_size=3,
                               unique=True))
    kwargs = {name: copy.deepcopy(data.draw(KEYWORD_VALUES)) for name in names}
    if api == "vector":
        kwargs.setdefault("num_envs", 2)
    small = {"map": {"resolution_m": 0.5}}
    make = {"parallel": scout_rover_v0.parallel_env, "rover_view": RoverNavEnv,
            "vector": ScoutCoverageVectorEnv}[api]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            env = (make(config=config, overrides=small, **kwargs) if api == "vector"
                   else make(config, overrides=small, **kwargs))
            out = env.reset(seed=0)
    except DOCUMENTED as err:
        check_refusal(err)
        OUTCOMES[f"keywords {api}: refused"] += 1
        return
    if api == "parallel":
        for a, o in out[0].items():
            check_box(env.observation_space(a), o, a)
    else:
        check_box(env.observation_space, out[0], api)
    OUTCOMES[f"keywords {api}: built"] += 1


# ------------------------------------------------------------------ file readers
@pytest.fixture(scope="module")
def good_files(tmp_path_factory) -> dict[str, bytes]:
    """The bytes of one valid file of each kind the readers take."""
    from lsrc_env.cli import main
    from lsrc_env.sensing.logs import write_alpha_csv

    d = tmp_path_factory.mktemp("fuzz_good")
    rng = np.random.default_rng(3)
    xy = np.column_stack([rng.uniform(0, 4, 30), rng.uniform(0, 3, 30)])
    write_alpha_csv(d / "log.csv", xy, rng.uniform(0.5, 3.0, 30), r2=rng.uniform(0.5, 1, 30))
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        assert main(["map", "--log", str(d / "log.csv"), "--resolution", "0.5",
                     "--out", str(d / "map.npz")]) == 0
    np.savez(d / "hyp.npz", x=np.linspace(0, 4, 5), y=np.linspace(0, 3, 4),
             mean=rng.uniform(0.5, 3, (4, 5)), std=rng.uniform(0, 1, (4, 5)))
    files = {"trace.csv": TRACE.read_bytes(), "log.csv": (d / "log.csv").read_bytes(),
             "map.npz": (d / "map.npz").read_bytes(), "hyp.npz": (d / "hyp.npz").read_bytes(),
             "plugin.py": PLUGIN_SOURCE.encode()}
    return files


PLUGIN_SOURCE = '''\
from dataclasses import dataclass

import numpy as np

from lsrc_env.planning import Planner, register_planner, time_parametrise


@register_planner("fuzz_straight")
@dataclass(frozen=True)
class FuzzStraight(Planner):
    speed_mps: float = 0.2

    def _plan(self, start_xy, goals_xy, maps):
        vertices = np.vstack([start_xy, goals_xy])
        return time_parametrise(vertices, np.zeros(len(vertices)), self.speed_mps, 1.0, 0.01,
                                goals_total=len(goals_xy))
'''


@st.composite
def corrupt_bytes(draw, good: bytes) -> bytes:
    op = draw(st.sampled_from(["truncate", "flip", "insert", "delete", "random", "lines",
                               "empty"]))
    b = bytearray(good)
    if op == "truncate":
        return bytes(b[: draw(st.integers(0, max(0, len(b) - 1)))])
    if op == "flip":
        for _ in range(draw(st.integers(1, 8))):
            i = draw(st.integers(0, len(b) - 1))
            b[i] = draw(st.integers(0, 255))
        return bytes(b)
    if op == "insert":
        i = draw(st.integers(0, len(b)))
        return bytes(b[:i]) + draw(st.binary(min_size=1, max_size=64)) + bytes(b[i:])
    if op == "delete":
        i = draw(st.integers(0, len(b) - 1))
        return bytes(b[:i] + b[i + draw(st.integers(1, 200)):])
    if op == "random":
        return draw(st.binary(max_size=512))
    if op == "lines":  # a text file with one line replaced by odd text
        lines = bytes(b).split(b"\n")
        i = draw(st.integers(0, len(lines) - 1))
        lines[i] = draw(st.sampled_from([b"", b",,,", b"nan,nan,nan", b"inf,-inf,1",
                                         b"1e308,1e308,1e308", b"-1,-1,-1", b"x,y,alpha_ncm3",
                                         b"0,0", b"a,b,c,d,e", "\u00e9\u00e8".encode("latin-1"),
                                         b"9" * 5000, b"\x00\x00"]))
        return b"\n".join(lines)
    return b""


@st.composite
def corrupt_npz(draw, good: bytes) -> bytes:
    """A well-formed npz whose arrays are damaged (values, shapes, dtypes, keys)."""
    with np.load(io.BytesIO(good)) as data:
        arrays = {k: data[k] for k in data.files}
    key = draw(st.sampled_from(sorted(arrays)))
    op = draw(st.sampled_from(["nan", "inf", "negative", "reshape", "dtype", "drop", "empty",
                               "scale", "reverse"]))
    a = arrays[key].astype(float) if arrays[key].dtype.kind in "biuf" else arrays[key]
    if op == "nan" and a.size:
        a = a.copy()
        a.flat[draw(st.integers(0, a.size - 1))] = np.nan
    elif op == "inf" and a.size:
        a = a.copy()
        a.flat[draw(st.integers(0, a.size - 1))] = draw(st.sampled_from([np.inf, -np.inf]))
    elif op == "negative":
        a = -a
    elif op == "reshape":
        a = a.reshape(-1)[: max(0, a.size - draw(st.integers(0, 3)))]
    elif op == "dtype":
        a = a.astype(draw(st.sampled_from(["<U4", np.complex128, np.int8, np.bool_])))
    elif op == "drop":
        del arrays[key]
        a = None
    elif op == "empty":
        a = np.zeros((0,) * max(1, a.ndim))
    elif op == "scale":
        a = a * draw(st.sampled_from([0.0, 1e-300, 1e300, 1e30]))
    elif a.ndim:
        a = a[::-1]
    if a is not None:
        arrays[key] = a
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _read(kind: str, path: Path):
    """Read ``path`` with the library's reader of ``kind``; check what it returns."""
    if kind == "trace.csv":
        from lsrc_env.sensing.estimator import read_traveler_trace

        trace = read_traveler_trace(path)
        for name in ("t_s", "depth_m", "force_n"):
            assert np.isfinite(getattr(trace, name)).all(), name
    elif kind == "log.csv":
        from lsrc_env.sensing.logs import read_measurement_log

        log = read_measurement_log(path)
        assert np.isfinite(log.xy_m).all() and np.isfinite(log.alpha_ncm3).all()
        assert (log.alpha_ncm3 > 0).all()
        r2 = log.r2[np.isfinite(log.r2)]
        assert (r2 <= 1).all(), r2  # NaN where unknown
    elif kind == "map.npz":
        from lsrc_env.cli._args import read_strength_map
        from lsrc_env.mapping.maps import load_map_npz

        read_strength_map(path)
        load_map_npz(path)
    elif kind == "hyp.npz":
        from lsrc_env.science import load_hypothesis_npz

        h = load_hypothesis_npz(path)
        assert np.isfinite(h.mean).all()
    else:
        import sys

        from lsrc_env.bench.sweep import Plugin

        plugin = Plugin.resolve(str(path))
        from lsrc_env.planning import available_planners, base

        known = set(available_planners())
        try:
            plugin.load()
        finally:  # the next case imports its own file afresh
            sys.modules.pop(plugin.name, None)
            for name in set(available_planners()) - known:
                base._REGISTRY.pop(name)


#: A plugin whose syntax error reads like a raw Python message (found by the long profile,
#: 2025: RAW_MESSAGES refused "positional argument" in the located SyntaxError).
PLUGIN_SYNTAX_ERROR = PLUGIN_SOURCE.replace("frozen=True)", "frozen=Tr,1)").encode()


@fuzz(1.0)
@given(st.sampled_from(["trace.csv", "log.csv", "map.npz", "hyp.npz", "plugin.py"]),
       st.data())
@example(kind="plugin.py", data=Replay(PLUGIN_SYNTAX_ERROR))
def test_fuzz_file_readers(good_files, tmp_path_factory, kind, data):
    """A corrupt file is read (finite values) or refused by a ValueError naming the file."""
    good = good_files[kind]
    if kind.endswith(".npz") and data.draw(st.booleans()):
        blob = data.draw(corrupt_npz(good))
    else:
        blob = data.draw(corrupt_bytes(good))
    folder = tmp_path_factory.mktemp("fuzz_read")
    path = folder / kind
    path.write_bytes(blob)
    try:
        _read(kind, path)
        OUTCOMES[f"file {kind}: read"] += 1
    except DOCUMENTED as err:
        check_refusal(err, str(path) if kind != "plugin.py" else path.name)
        OUTCOMES[f"file {kind}: refused"] += 1


# ------------------------------------------------------------------ command line
@pytest.fixture(scope="module")
def cli_inputs(good_files, tmp_path_factory) -> Path:
    """A folder of inputs for the commands: good and corrupt files, a tiny config."""
    d = tmp_path_factory.mktemp("fuzz_cli_inputs")
    for name, blob in good_files.items():
        (d / name).write_bytes(blob)
    (d / "bad.npz").write_bytes(good_files["map.npz"][:300])
    (d / "bad.csv").write_bytes(b"x,y,alpha_ncm3\n0,0,\xff\n")
    (d / "bad.yaml").write_text("limits:\n  dt_s: [\n")
    tiny = merge_overrides(load_config(ROOT / "configs/procedural.yaml"),
                           {"scenario": {"procedural": {"width_m": 6.0, "height_m": 6.0}},
                            "map": {"resolution_m": 0.5}})
    (d / "tiny.yaml").write_text(yaml.safe_dump(tiny.model_dump(mode="json")))
    return d


def base_argvs(i: Path) -> dict[str, list[str]]:
    """One working argv per command, on small inputs (outputs relative to the cwd)."""
    return {
        "estimate": ["estimate", "--trace", f"{i}/trace.csv"],
        "map": ["map", "--log", f"{i}/log.csv", "--resolution", "0.5", "--out", "m.npz"],
        "risk": ["risk", "--map", f"{i}/map.npz", "--rover", "wheeled", "--payload-kg", "10",
                 "--out", "r.npz"],
        "sweep": ["sweep", "--map", f"{i}/map.npz", "--rover", "rhex", "--payload-kg", "0",
                  "20", "--out", "s.csv"],
        "science": ["science", "--map", f"{i}/map.npz", "--hypothesis", f"{i}/hyp.npz",
                    "--n-targets", "2", "--out", "sc.npz"],
        "mission": ["mission", "--config", f"{i}/tiny.yaml", "--seed", "1", "--out", "mi",
                    "--no-figures"],
        "evaluate": ["evaluate", "--policy", "random", "--episodes", "1", "--config",
                     f"{i}/tiny.yaml", "--budgets", "2", "--rover-time-s", "2",
                     "--no-progress", "--out", "ev"],
        "bench": ["bench", "planners", "--config", f"{i}/tiny.yaml", "--seeds", "1",
                  "--planners", "naive", "--workers", "1", "--no-plots", "--out", "b"],
        "record": ["record", "--from-log", f"{i}/log.csv", "--mcap", "x.mcap",
                   "--resolution", "0.5"],
    }


def token_pool(i: Path) -> list[str]:
    return ["-1", "0", "1", "2", "0.5", "-1e3", "1e3", "1e308", "-1e308", "1e-320", "nan",
            "inf", "-inf", "", " ", "abc", "1,2", ",", "naive,grid", "wheeled", "rhex",
            "--out", "--map", "--help-me", "-x", "m.npz", "r.npz", "out.png", "s.csv",
            f"{i}/bad.npz", f"{i}/bad.csv", f"{i}/bad.yaml", f"{i}/log.csv", f"{i}/map.npz",
            f"{i}/hyp.npz", f"{i}/trace.csv", f"{i}/plugin.py", f"{i}/missing.npz", str(i),
            "white_sands", "\u00e9", "9" * 400, "--snapshots", "--noise-from-r2",
            "--fit-hyperparameters", "--no-plots", "--no-progress", "--help"]


#: Values the mutation must not give an option of a slow command: they are valid and only
#: make the run long (many episodes, seeds or steps), which is not what is fuzzed here.
SLOW_VALUES = {"1e3", "1e308", "9" * 400}
SLOW_COMMANDS = {"mission", "evaluate", "bench", "record"}


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


INPUT_NAMES = ("bad.csv", "bad.npz", "bad.yaml", "hyp.npz", "log.csv", "map.npz", "plugin.py",
               "tiny.yaml", "trace.csv", "missing.npz")
#: Options whose value a command reads (never writes).
INPUT_OPTIONS = {"--trace", "--log", "--map", "--hypothesis", "--risk", "--config",
                 "--from-log", "--import"}


def value_like(old: str, i: Path):
    """A value of the kind of ``old``: a number for a number (mostly valid, small enough
    that no run gets long), an input file for a path, a name for a name."""
    if _is_number(old):
        return st.one_of(st.sampled_from(["0", "-1", "nan", "inf", "1e-9", "-1e3", "1e-320"]),
                         st.floats(0.01, 50.0).map(lambda v: f"{v:.3g}"),
                         st.integers(0, 4).map(str))
    if "/" in old:  # a fixed list: the folder may hold a case's outputs for a moment
        return st.sampled_from([f"{i}/{name}" for name in INPUT_NAMES])
    return st.sampled_from(["naive", "grid", "potential_field", "naive,grid", "wheeled", "rhex",
                            "rhex_lab", "random", "boustrophedon", "m.npz", "o.csv", "out",
                            "white_sands", "x.mcap", "v.gif"])


@st.composite
def mutated_argv(draw, i: Path) -> list[str]:
    command = draw(st.sampled_from(sorted(base_argvs(i))))
    argv = list(base_argvs(i)[command])
    pool = [t for t in token_pool(i) if command not in SLOW_COMMANDS or t not in SLOW_VALUES]
    first = 2 if command == "bench" else 1  # keep the command itself
    # No mutation at all is a case too (the command must then succeed with whole outputs).
    for _ in range(draw(st.integers(0, 3))):
        op = draw(st.sampled_from(["value", "value", "value", "value", "replace", "drop",
                                   "insert", "duplicate"]))
        values = [k for k in range(first, len(argv)) if not argv[k].startswith("--")]
        if op == "value":
            if values:
                k = draw(st.sampled_from(values))
                argv[k] = draw(value_like(argv[k], i))
            continue
        j = draw(st.integers(first, max(first, len(argv) - 1)))
        if op == "replace" and j < len(argv):
            argv[j] = draw(st.sampled_from(pool))
        elif op == "drop" and j < len(argv):
            del argv[j]
        elif op == "insert":
            argv.insert(j, draw(st.sampled_from(pool)))
        elif j < len(argv):
            argv.insert(j, argv[j])
    return argv


def check_outputs(folder: Path) -> None:
    """Every file a successful command wrote is whole: npz readable with finite floats,
    CSV parseable, JSON valid, PNG with its end marker."""
    for p in files_in(folder):
        if p.suffix == ".npz":
            with np.load(p, allow_pickle=False) as data:
                for k in data.files:
                    a = data[k]
                    if a.dtype.kind in "fc":
                        assert np.isfinite(a).all() or k in ("fitness", "points_r2"), (p, k)
        elif p.suffix == ".csv":
            with p.open(newline="") as fh:
                rows = list(csv.reader(fh))
            assert rows and len({len(r) for r in rows}) == 1, p
            numbers = [float(f) for r in rows[1:] for f in r if _is_number(f)]
            assert not any(math.isinf(v) for v in numbers), p  # an inf is never a result
            if tuple(rows[0]) == SWEEP_COLUMNS:  # every sweep value is defined
                assert all(math.isfinite(v) for v in numbers), p
        elif p.suffix == ".json":
            json.loads(p.read_text())
        elif p.suffix == ".png":
            assert p.read_bytes().endswith(b"IEND\xaeB`\x82"), p
        elif p.suffix == ".md":
            assert p.read_text().strip(), p


@fuzz(1.0)
@given(st.data())
def test_fuzz_command_line(cli_inputs, tmp_path_factory, monkeypatch, data):
    """``lsrc`` on a mutated argv: exit 0 with whole outputs, or exit 2 with one line
    ``lsrc <command>: error: ...`` and no new file; never a traceback or a staged file."""
    from lsrc_env.cli import main

    argv = data.draw(mutated_argv(cli_inputs))
    cwd = tmp_path_factory.mktemp("fuzz_cwd")
    monkeypatch.chdir(cwd)
    inputs_before = {p: p.read_bytes() for p in files_in(cli_inputs)}
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as done:  # must not happen: main returns its status
            pytest.fail(f"SystemExit({done.code}) escaped main for {argv}")
    stderr = err.getvalue()
    assert code in (0, 2), (argv, code, stderr)
    OUTCOMES[f"cli {argv[0] if argv else '-'}: exit {code}"] += 1
    assert not staged_files(cwd) and not staged_files(cli_inputs), argv
    inputs_after = {p: p.read_bytes() for p in files_in(cli_inputs)}
    # An output may be named into the inputs folder (--out .../hyp.npz): allowed, but never
    # over a file the command reads, and put back for the next case.
    read = {Path(b) for a, b in zip(argv, argv[1:]) if a in INPUT_OPTIONS}
    for p in read:
        assert inputs_after.get(p) == inputs_before.get(p), (argv, p)
    for p in set(inputs_after) - set(inputs_before):
        p.unlink()
    for p, blob in inputs_before.items():
        if inputs_after.get(p) != blob:
            p.write_bytes(blob)
    if code == 2:
        lines = [line for line in stderr.splitlines() if line.strip()]
        # tqdm progress lines on stderr end in \r; the error is the last line.
        assert lines and re.match(r"^lsrc( [a-z-]+)*: error: ", lines[-1]), (argv, stderr)
        assert len([line for line in lines if ": error: " in line]) == 1, (argv, stderr)
        assert not raw_message(lines[-1]), (argv, lines[-1])
        what = lines[-1].split(": error: ", 1)[1]
        CLI_ERRORS[re.sub(r"/\S+/", ".../", what)[:70]] += 1
        left = {p for p in files_in(cwd) if p.name != "runs.csv"}
        left |= set(inputs_after) - set(inputs_before)
        assert not left, (argv, sorted(map(str, left)))
    else:
        check_outputs(cwd)


# ------------------------------------------------------------------ output destinations
#: What a destination can be before it is written. ``symlink``: a link to an existing file
#: elsewhere (replaced through the link, which stays); ``dangling``: a link to a missing file
#: in an existing folder (created through it); ``directory``, ``read_only`` (no write bit:
#: read-only for root too) and ``pipe`` cannot be replaced: the command must refuse them.
DEST_STATES = ("absent", "absent", "file", "file", "symlink", "dangling", "directory",
               "read_only", "pipe")
BAD_STATES = {"directory", "read_only", "pipe"}
_REAL_REPLACE = os.replace


def make_destination(path: Path, state: str, elsewhere: Path) -> None:
    """Put ``path`` into ``state`` (:data:`DEST_STATES`; links point into ``elsewhere``)."""
    if state == "file":
        path.write_bytes(b"old " + path.name.encode())
    elif state == "directory":
        path.mkdir()
        (path / "inside").write_text("kept")
    elif state == "read_only":
        path.write_bytes(b"read-only")
        path.chmod(0o444)
    elif state == "symlink":
        target = elsewhere / f"target_{path.name}"
        target.write_bytes(b"old target")
        path.symlink_to(target)
    elif state == "dangling":
        path.symlink_to(elsewhere / f"missing_{path.name}")
    elif state == "pipe":
        os.mkfifo(path)


def tree(*folders: Path) -> dict:
    """Everything under ``folders``: file bytes and modes, folders, links, pipes."""
    out = {}
    for folder in folders:
        for p in sorted(folder.rglob("*")):
            st_ = os.lstat(p)
            if p.is_symlink():
                out[p] = ("link", os.readlink(p))
            elif p.is_dir():
                out[p] = "dir"
            elif p.is_fifo():
                out[p] = "fifo"
            else:
                out[p] = (p.read_bytes(), st_.st_mode & 0o777)
    return out


class RenameFault:
    """``os.replace`` failing (EIO) at its ``k``-th call; None: never. ``fired`` says if it
    did: a failure of any rename (also one inside a writer) must change no destination."""

    def __init__(self, k: int | None) -> None:
        self.k, self.calls, self.fired = k, 0, False

    def __call__(self, src, dst):
        self.calls += 1
        if self.calls == self.k:
            self.fired = True
            # As os.replace raises it: both paths in the error.
            raise OSError(errno.EIO, "Input/output error (injected)", os.fspath(src), None,
                          os.fspath(dst))
        return _REAL_REPLACE(src, dst)


def leftovers(*folders: Path) -> list[Path]:
    """Temporary or backup files of :mod:`lsrc_env.fileio` left in ``folders``."""
    return [p for f in folders for p in f.rglob(".*") if ".tmp" in p.name or
            p.name.endswith(".bak")]


@fuzz(2.5)  # cheap (file operations only): many cases
@given(n=st.integers(1, 4), states=st.lists(st.sampled_from(DEST_STATES + ("in_a_file",)),
                                             min_size=4, max_size=4),
       fault=st.one_of(st.none(), st.integers(1, 6)),
       block=st.sampled_from([None, None, "raise", "temp_oserror", "becomes_directory"]))
def test_fuzz_staged_outputs(tmp_path_factory, n, states, fault, block):
    """Several destinations in any state, a rename failing at any point, a block failing:
    all renamed (through links) or every destination as it was, no temp or backup file
    left, and an error naming a destination as given (never a temporary file)."""
    from lsrc_env.fileio import OutputError, staged_outputs

    folder, elsewhere = tmp_path_factory.mktemp("dests"), tmp_path_factory.mktemp("else")
    (folder / "a_file").write_text("a file, not a folder")
    dests = []
    for i, state in enumerate(states[:n]):
        if state == "in_a_file":
            dests.append(folder / "a_file" / f"out{i}.csv")
        else:
            dests.append(folder / f"out{i}.csv")
            make_destination(dests[-1], state, elsewhere)
    if block == "becomes_directory" and not any(s == "absent" for s in states[:n]):
        block = None
    before = tree(folder, elsewhere)
    bad = any(s in BAD_STATES or s == "in_a_file" for s in states[:n])
    replace = RenameFault(fault)
    expected_after = dict(before)
    try:
        with mock.patch.object(os, "replace", replace), staged_outputs(*dests) as tmps:
            for tmp, dest in zip(tmps, dests):
                tmp.write_bytes(b"new " + dest.name.encode())
            if block == "raise":
                raise ValueError("the work failed")
            if block == "temp_oserror":
                raise OSError(errno.ENOSPC, "No space left on device", str(tmps[-1]))
            if block == "becomes_directory":
                late = dests[states[:n].index("absent")]
                late.mkdir()
                expected_after[late] = "dir"
        outcome = "written"
    except OutputError as err:
        msg = str(err)
        assert ".tmp" not in msg and ".bak" not in msg, msg
        assert any(msg.startswith(f"cannot write {d}: ") for d in dests), msg
        outcome = "refused"
    except ValueError as err:
        assert block == "raise", err
        outcome = "refused"
    OUTCOMES[f"staged outputs: {outcome}"] += 1
    assert not leftovers(folder, elsewhere)
    if outcome == "refused":
        assert bad or replace.fired or block is not None, (states[:n], fault, block)
        assert tree(folder, elsewhere) == expected_after
        return
    assert not bad and not replace.fired and block is None, (states[:n], fault, block)
    for dest, state in zip(dests, states):
        assert dest.read_bytes() == b"new " + dest.name.encode()  # through a link too
        assert dest.is_symlink() == (state in ("symlink", "dangling"))


@pytest.fixture(scope="module")
def mission_result(cli_inputs):
    """A tiny scout-first mission (no outputs written), for write_outputs."""
    from lsrc_env.missions.run import run_mission

    with contextlib.redirect_stderr(io.StringIO()):
        return run_mission(str(cli_inputs / "tiny.yaml"), seed=1, out_dir=None,
                           progress=False)


OUTPUT_COMMANDS = ("map", "risk", "sweep", "science", "record", "mission")


@fuzz(0.4)
@given(command=st.sampled_from(OUTPUT_COMMANDS),
       states=st.lists(st.sampled_from(DEST_STATES), min_size=2, max_size=2),
       fault=st.one_of(st.none(), st.none(), st.integers(1, 5)))
# Found by the fuzz (2026-12-24): a failed write in the mission's work folder named the
# folder (.mission.*/results.json); a fault in that work hid the bad destination after it.
@example(command="mission", states=["absent", "absent"], fault=3)
@example(command="mission", states=["absent", "directory"], fault=1)
def test_fuzz_output_destinations(cli_inputs, mission_result, tmp_path_factory, command,
                                  states, fault):
    """A command's destinations in any state (a directory, read-only, a pipe, links) and a
    rename failing at any point: exit 0 with whole files (links kept), or exit 2 with one
    line naming the destination as given, and then nothing new or changed anywhere."""
    from lsrc_env.cli import main
    from lsrc_env.missions.run import write_outputs

    folder, elsewhere = tmp_path_factory.mktemp("cmd_dests"), tmp_path_factory.mktemp("else")
    i = cli_inputs
    if command == "mission":
        dests = [folder / "results.json", folder / "measurements.csv"]
    elif command == "record":
        dests = [folder / "x.mcap"]
    else:
        suffix = ".csv" if command == "sweep" else ".npz"
        dests = [folder / f"o{suffix}", folder / "o.png"]
    for dest, state in zip(dests, states):
        make_destination(dest, state, elsewhere)
    argv = {"map": ["map", "--log", f"{i}/log.csv", "--resolution", "0.5"],
            "risk": ["risk", "--map", f"{i}/map.npz", "--rover", "wheeled"],
            "sweep": ["sweep", "--map", f"{i}/map.npz", "--rover", "rhex", "--payload-kg",
                      "0", "20"],
            "science": ["science", "--map", f"{i}/map.npz", "--n-targets", "2"],
            "record": ["record", "--from-log", f"{i}/log.csv", "--resolution", "0.5",
                       "--mcap"]}.get(command, []) + [str(dests[0])]
    if command != "record" and command != "mission":
        argv.insert(-1, "--out")
    before = tree(folder, elsewhere)
    bad = [d for d, s in zip(dests, states) if s in BAD_STATES]
    replace = RenameFault(fault)
    out, err = io.StringIO(), io.StringIO()
    with mock.patch.object(os, "replace", replace), contextlib.redirect_stdout(out), \
            contextlib.redirect_stderr(err):
        if command == "mission":  # the library: write_outputs raises
            try:
                write_outputs(mission_result, folder, figures=False)
                code = 0
            except OSError as e:
                code = 2
                err.write(f"lsrc mission: error: {e}\n")
        else:
            code = main(argv)
    OUTCOMES[f"destinations {command}: exit {code}"] += 1
    stderr = err.getvalue()
    assert not leftovers(folder, elsewhere), (argv, stderr)
    if code == 2:
        lines = [line for line in stderr.splitlines() if line.strip()]
        assert len(lines) == 1 and ": error: cannot write " in lines[0], (argv, stderr)
        assert ".tmp" not in lines[0] and ".bak" not in lines[0], lines[0]
        assert bad or replace.fired, (command, states, fault, stderr)
        if bad:
            assert any(f"cannot write {d}: " in lines[0] for d in bad), (bad, lines[0])
        assert tree(folder, elsewhere) == before
        return
    assert code == 0 and not bad and not replace.fired, (command, states, fault, stderr)
    check_outputs(folder)
    for dest, state in zip(dests, states):
        assert dest.is_symlink() == (state in ("symlink", "dangling")), (dest, state)
        assert dest.is_file() and not dest.read_bytes().startswith(b"old "), dest


# ------------------------------------------------------------------ nesting depth
def nested_text(depth: int, style: str, leaf: str = "1", siblings: int = 0,
                comment: bool = False) -> str:
    """A document of nesting ``depth`` (the top collection counts 1) in ``style``: ``flow``
    lists, ``block`` mappings, ``mixed`` flow mappings of lists, ``dashes`` (block lists),
    ``alias`` (a deep node reused under more levels) or ``json``; the deepest collection
    holds ``leaf`` and ``siblings`` more scalars; ``comment``: a YAML comment full of
    brackets first (brackets in comments and strings do not nest)."""
    inner = depth - 1
    more = "".join(f", {k}" for k in range(siblings)) if inner else ""  # in a collection
    head = "# [[[ {{{ a comment, not nesting\n" if comment and style != "json" else ""
    if style == "flow":
        return head + "limits: " + "[" * inner + leaf + more + "]" * inner + "\n"
    if style == "block":
        pad = "  " * (depth - 1)
        return head + "".join(f"{'  ' * k}k{k}:\n" for k in range(depth - 1)) + \
            f"{pad}k: {leaf}\n" + "".join(f"{pad}s{k}: {k}\n" for k in range(siblings))
    if style == "mixed":
        core = f"[{leaf}{more}]" if inner % 2 else leaf + more
        return head + "limits: " + "{a: [" * (inner // 2) + core + "]}" * (inner // 2) + "\n"
    if style == "dashes":
        pad = "  " * inner
        return head + "limits:\n" + "".join(f"{'  ' * k}-\n" for k in range(1, inner)) + \
            f"{pad}- {leaf}\n" + "".join(f"{pad}- {k}\n" for k in range(siblings))
    if style == "alias":
        first = inner // 2
        second = inner - first
        return (head + f"a: &x {'[' * first}{leaf}{more if first else ''}{']' * first}\n"
                f"b: {'[' * second}*x{more if second else ''}{']' * second}\n")
    return "[" * depth + leaf + "".join(f", {k}" for k in range(siblings)) + "]" * depth


#: Leaves valid in YAML and JSON: numbers near the limit, strings full of brackets.
LEAVES = st.sampled_from(["1", "-1.5e308", '"s"', "null", "true", '"[[[{{"', '"]]]}}"',
                          '"\\"[["'])


@fuzz(1.5)  # cheap: many cases
@given(depth=st.one_of(st.integers(1, 8), st.integers(45, 56), st.sampled_from(
           [100, 999, 1000, 1001, 3000, 20_000])),
       style=st.sampled_from(["flow", "block", "mixed", "dashes", "alias", "json"]),
       via=st.sampled_from(["file", "text"]), leaf=LEAVES, siblings=st.integers(0, 3),
       comment=st.booleans())
def test_fuzz_nesting_depth(tmp_path_factory, depth, style, via, leaf, siblings, comment):
    """Configs (YAML and JSON) at depths around the limit and far beyond: within it, read
    (or refused for what the keys say); beyond it, a ConfigError naming MAX_CONFIG_DEPTH and
    the file, never a RecursionError."""
    from lsrc_env.config import MAX_CONFIG_BYTES, MAX_CONFIG_DEPTH, parse_yaml, read_json

    if style in ("block", "dashes"):  # ~depth² bytes of indentation: 1000 stays < 1 MiB
        depth = min(max(depth, 2), 1000)
    text = nested_text(depth, style, leaf, siblings, comment)
    assert len(text) <= MAX_CONFIG_BYTES
    path = tmp_path_factory.mktemp("deep") / ("d.json" if style == "json" else "d.yaml")
    path.write_text(text)
    source = str(path) if via == "file" or style == "json" else "<text>"
    try:
        if style == "json":
            read_json(path, "file")
        elif via == "file":
            load_config(path)
        else:
            parse_yaml(text, source)
        refused = None
    except ConfigError as err:
        check_refusal(err, source)
        refused = str(err)
    too_deep = refused is not None and "MAX_CONFIG_DEPTH" in refused
    OUTCOMES[f"nesting: {'too deep' if too_deep else 'read'}"] += 1
    assert too_deep == (depth > MAX_CONFIG_DEPTH), (style, depth, refused)


# ------------------------------------------------------------------ coordinates near the limit
EXTREME = st.sampled_from([0.0, 1.0, -1.0, 1e15, -1e15, 1e100, 1e200, 1e300, -1e300, 1e307,
                           8e307, 1e308, 1.7e308, -1.7e308, 1.79e308, -1.79e308,
                           np.finfo(float).max, -np.finfo(float).max, 5e-324])
CELL_STEPS = st.sampled_from([1e-300, 1e-9, 0.5, 1.0, 1e6, 1e100, 1e200, 1e300, 1e307, 1e308,
                         1.7e308])


@fuzz(0.5)
@given(command=st.sampled_from(["sweep", "risk", "science", "map"]),
       x0=EXTREME, y0=EXTREME, dx=CELL_STEPS, dy=CELL_STEPS, nx=st.integers(1, 4),
       ny=st.integers(1, 4), strength=st.sampled_from([0.1, 1.0, 3.0, 1e300]))
# Found by the fuzz (2026-12-24): the case wrote numpy reprs into its own log.
@example(command="map", x0=0.0, y0=0.0, dx=1e-300, dy=1e-300, nx=1, ny=1, strength=0.1)
def test_fuzz_extreme_coordinates(cli_inputs, tmp_path_factory, command, x0, y0, dx, dy, nx,
                                  ny, strength):
    """Maps (and measurement logs) at coordinates near ±1.8e308 m, with cells up to 1e308 m:
    exit 0 with finite outputs (no inf area, length or count), or exit 2 with one line and
    no file written."""
    from lsrc_env.cli import main

    folder = tmp_path_factory.mktemp("far")
    with np.errstate(over="ignore", invalid="ignore"):
        x = x0 + dx * np.arange(nx)
        y = y0 + dy * np.arange(ny)
    if command == "map":
        pts = np.array([[x[0], y[0]], [x[-1], y[-1]], [x[0], y[-1]]])
        with open(folder / "far.csv", "w") as fh:
            fh.write("x,y,alpha_ncm3\n" + "".join(f"{float(a)!r},{float(b)!r},{strength!r}\n"
                                                   for a, b in pts))
        argv = ["map", "--log", str(folder / "far.csv"), "--resolution", repr(dx),
                "--out", str(folder / "o.npz")]
        if nx > 2:  # an extent near the limit too
            argv[-2:-2] = ["--extent", *(repr(float(v)) for v in (x[0], x[-1], y[0], y[-1]))]
    else:
        np.savez(folder / "far.npz", x=x, y=y, mean=np.full((ny, nx), strength),
                 std=np.full((ny, nx), 0.1))
        out = folder / ("o.csv" if command == "sweep" else "o.npz")
        argv = [command, "--map", str(folder / "far.npz"), "--out", str(out)]
        if command == "risk":
            argv += ["--rover", "rhex"]
    inputs = tree(folder)
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err), \
            warnings.catch_warnings():
        warnings.simplefilter("ignore")  # numpy's overflow warnings are not the outcome
        code = main(argv)
    OUTCOMES[f"far coordinates {command}: exit {code}"] += 1
    assert code in (0, 2), (argv, err.getvalue())
    assert not leftovers(folder)
    if code == 2:
        lines = [line for line in err.getvalue().splitlines() if line.strip()]
        assert len(lines) == 1 and f"lsrc {command}: error: " in lines[0], err.getvalue()
        assert not raw_message(lines[0]), lines[0]
        assert tree(folder) == inputs
        return
    check_outputs(folder)


# ------------------------------------------------------------------ a backend that fails
RAY_ERRORS = st.sampled_from([TimeoutError, ConnectionError, RuntimeError, ValueError, OSError,
                              PermissionError, KeyError, AssertionError])


@fuzz(0.5)
@given(error=RAY_ERRORS, message=st.one_of(st.text(max_size=40), st.sampled_from([
           "Timed out after 60 s waiting for the GCS\nsee /tmp/ray/session_latest/logs",
           "x" * 5000, "", "\n\n", "could not broadcast"])),
       address=st.one_of(st.none(), st.sampled_from(["auto", "ray://10.0.0.1:10001", ""])),
       workers=st.one_of(st.none(), st.integers(1, 3)))
def test_fuzz_backend_start(cli_inputs, tmp_path_factory, error, message, address, workers):
    """Ray failing to start or join in any way: exit 2, one line naming the backend and
    what to try, no progress bar, nothing in --out."""
    ray = pytest.importorskip("ray")
    from lsrc_env.cli import main

    def fail(*args, **kwargs):
        raise error(message)

    out = tmp_path_factory.mktemp("ray") / "b"
    argv = ["bench", "planners", "--config", f"{cli_inputs}/tiny.yaml", "--seeds", "1",
            "--planners", "naive", "--backend", "ray", "--out", str(out)]
    if workers is not None:
        argv += ["--workers", str(workers)]
    if address is not None:
        argv += ["--ray-address", address]
    err = io.StringIO()
    with mock.patch.object(ray, "init", fail), \
            mock.patch.object(ray, "is_initialized", lambda: False), \
            contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        code = main(argv)
    OUTCOMES["backend start failure: refused"] += 1
    lines = err.getvalue().splitlines()
    assert code == 2 and len(lines) == 1, err.getvalue()
    assert lines[0].startswith("lsrc bench: error: backend ray: could not "), lines[0]
    assert "--backend local" in lines[0] and error.__name__ in lines[0], lines[0]
    assert not out.exists()


# ------------------------------------------------------------------ the env's lifecycle
from hypothesis.stateful import (  # noqa: E402 (the lifecycle machine's own imports)
    RuleBasedStateMachine,
    initialize,
    invariant,
    precondition,
    rule,
)

LIFECYCLE = {"scenario": {"name": "procedural",
                          "procedural": {"width_m": 6.0, "height_m": 6.0}},
             "map": {"resolution_m": 0.5}, "limits": {"max_cycles": 12}}
_LIFECYCLE_ENV: dict = {}


def lifecycle_env():
    """A fresh env for a lifecycle: a deepcopy of one built once (construction is slow)."""
    from lsrc_env import scout_rover_v0

    if "env" not in _LIFECYCLE_ENV:
        _LIFECYCLE_ENV["env"] = scout_rover_v0.parallel_env(
            "procedural", overrides=LIFECYCLE, render_mode="rgb_array")
    return copy.deepcopy(_LIFECYCLE_ENV["env"])


def same_state(a, b) -> bool:
    """Two envs at the same point of the same episode: agents, cycle, state vector and
    every observation equal."""
    if a.agents != b.agents or a.core.episode.cycle != b.core.episode.cycle:
        return False
    if not np.array_equal(a.state(), b.state()):
        return False
    return all(np.array_equal(a.core.observe(x), b.core.observe(x)) for x in a.agents)


class EnvLifecycle(RuleBasedStateMachine):
    """The parallel env under reset, step (valid and invalid actions), render, deepcopy,
    pickle and close in any order. Invariants: observations and state in their spaces; a
    refused action changes nothing; a deepcopy steps exactly as the original under the same
    actions; a pickled env (rebuilt from its arguments) replays the episode since the last
    seeded reset identically; close() ends only the window: the env keeps working."""

    @initialize(seed=st.one_of(st.none(), st.integers(0, 2**31)),
                reset=st.sampled_from([True, True, True, False]))
    def build(self, seed, reset):
        self.env = lifecycle_env()
        self.copy = None  # a deepcopy stepped alongside
        self.seed = None  # the last reset's seed (None: not replayable)
        self.actions: list[dict] = []  # since that reset
        OUTCOMES["lifecycle: programs"] += 1
        if reset:  # mostly: a program of an unreset env only meets step_when_done
            self.reset(seed)

    @rule(seed=st.one_of(st.none(), st.integers(0, 2**31)))
    def reset(self, seed):
        obs, _infos = self.env.reset(seed=seed)
        for a, o in obs.items():
            check_box(self.env.observation_space(a), o, a)
        self.seed, self.actions, self.copy = seed, [], None

    @precondition(lambda self: bool(self.env.agents))
    @rule(n=st.integers(1, 4), data=st.data())
    def step(self, n, data):
        for _ in range(n):  # several per rule: episodes get somewhere in a short program
            if not self.env.agents:
                break
            acts = {a: data.draw(VALID, label=a) for a in self.env.agents}
            obs, rewards, terms, truncs, infos = self.env.step(acts)
            for a in obs:
                check_box(self.env.observation_space(a), obs[a], a)
                assert math.isfinite(rewards[a]), (a, rewards[a])
                check_finite_info(infos[a], a)
            self.actions.append(acts)
            if self.copy is not None:
                self.copy.step(copy.deepcopy(acts))
                assert same_state(self.env, self.copy), "the deepcopy stepped differently"
            STEPS["lifecycle: env steps"] += 1

    @precondition(lambda self: bool(self.env.agents))
    @rule(action=st.one_of(ARRAYS, SCALARS).filter(
        lambda a: np.asarray(a, dtype=object).shape != (2,)))
    def invalid_step(self, action):
        before = (self.env.core.episode.cycle, self.env.state().copy())
        acts = {a: action for a in self.env.agents}
        with pytest.raises(DOCUMENTED) as err:
            self.env.step(acts)
        check_refusal(err.value, "action")
        assert self.env.core.episode.cycle == before[0]
        assert np.array_equal(self.env.state(), before[1]), "a refused action moved the env"

    @precondition(lambda self: not self.env.agents)
    @rule()
    def step_when_done(self):
        with pytest.raises(RuntimeError, match="call reset"):
            self.env.step({})

    @rule()
    def render(self):
        frame = self.env.render()
        assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3

    @rule()
    def deepcopy(self):
        self.copy = copy.deepcopy(self.env)
        assert same_state(self.env, self.copy)

    @rule()
    def pickle_round_trip(self):
        import pickle

        clone = pickle.loads(pickle.dumps(self.env))
        assert clone.agents == [] and clone.possible_agents == self.env.possible_agents
        if self.seed is None:  # only a seeded episode replays
            return
        clone.reset(seed=self.seed)
        for acts in self.actions:
            clone.step(copy.deepcopy(acts))
        assert same_state(self.env, clone), "the pickled env replayed differently"

    @rule()
    def close(self):
        before = (list(self.env.agents), self.env.core.episode.cycle, self.env.state().copy())
        self.env.close()
        assert (self.env.agents, self.env.core.episode.cycle) == tuple(before[:2])
        assert np.array_equal(self.env.state(), before[2]), "close() changed the episode"

    @invariant()
    def state_in_its_space(self):
        if hasattr(self, "env"):
            check_box(self.env.state_space, self.env.state(), "state")

    def teardown(self):
        if hasattr(self, "env"):
            self.env.close()


EnvLifecycle.TestCase.settings = settings(fuzz(0.25), stateful_step_count=20)
test_fuzz_env_lifecycle = EnvLifecycle.TestCase
