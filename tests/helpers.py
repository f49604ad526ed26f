"""Helpers shared by the tests of several packages (the tests folder is on sys.path)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lsrc_env.config import config_from_dict
from lsrc_env.planning.base import PlanningMaps
from lsrc_env.terrain.fields import RegolithField

#: The checkout, and the copies of the real robot data the tests read.
ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"


@dataclass(frozen=True)
class UniformField:
    """A flat field of one true strength (a picklable field generator; ignores the rng)."""

    alpha_ncm3: float
    width_m: float = 20.0
    height_m: float = 10.0
    resolution_m: float = 0.1

    def __call__(self, rng: np.random.Generator) -> RegolithField:
        x = np.arange(self.resolution_m / 2, self.width_m, self.resolution_m)
        y = np.arange(self.resolution_m / 2, self.height_m, self.resolution_m)
        return RegolithField("uniform", x, y, np.full((y.size, x.size), self.alpha_ncm3))


# The procedural task of training, on a 6 m field so an episode takes a second.
CFG = config_from_dict({
    "scenario": {"name": "procedural", "resolution_m": 0.1,
                 "procedural": {"width_m": 6.0, "height_m": 6.0, "soft_pockets": 3,
                                "soft_radius_m": [0.6, 1.0]}},
    "map": {"prior_mean": "running"},
    "scouts": [{"gait": "trot_walk"}],
    "rovers": [{"type": "wheeled", "payload_kg": 60.0}],
    "science": {"n_targets": 1},
})


def record_episode(env, seed: int = 3, steps: int = 60) -> dict[str, np.ndarray]:
    """Every agent's observations (T_a + 1, n_a) and rewards (T_a,), and the final state,
    of ``steps`` steps of seeded uniform random actions."""
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=seed)
    observations = {a: [o] for a, o in obs.items()}
    rewards: dict[str, list[float]] = {a: [] for a in obs}
    for _ in range(steps):
        if not env.agents:
            break
        obs, rew, *_ = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
        for a in obs:
            observations[a].append(obs[a])
            rewards[a].append(rew[a])
    return {**{f"obs/{a}": np.array(v) for a, v in observations.items()},
            **{f"reward/{a}": np.array(v) for a, v in rewards.items()},
            "state": env.state()}


def drives_only_onto_known_ground(xy: np.ndarray, decisions: list, agent, label) -> tuple:
    """Check a closed-loop rover's steps: every step it drove from ``xy[k]`` to ``xy[k + 1]``
    ends on ground known (std at most its threshold) on the maps of decision ``k``
    (``(x_m, y_m, std, cmd)``), and a zero command did not move it. Returns ``(moved, held)``:
    the steps driven, and the zero commands logged as holds."""
    thr = agent.std_threshold_ncm3
    moved = held = 0
    for k, (x_m, y_m, std, cmd) in enumerate(decisions):
        grid = PlanningMaps(x_m=x_m, y_m=y_m, obstacle=np.zeros(std.shape, bool))
        step = math.dist(xy[k], xy[k + 1])
        if np.hypot(*cmd) == 0:
            assert step == 0.0, (label, k)
            held += agent.log[k].held
            continue
        moved += 1
        assert grid.sample(std, xy[k + 1]) <= thr, (label, k)
        assert agent.log[k].std_ahead_ncm3 <= thr, (label, k)
    return moved, held


def small_procedural_config(tmp_path: Path, name: str = "small.yaml") -> Path:
    """A 6 m x 6 m procedural config on a 0.5 m map grid, written to ``tmp_path / name``
    (quick missions, benchmarks and evaluations on the command line)."""
    import yaml

    from lsrc_env.config import load_config, merge_overrides

    cfg = merge_overrides(load_config(ROOT / "configs/procedural.yaml"),
                          {"scenario": {"procedural": {"width_m": 6.0, "height_m": 6.0}},
                           "map": {"resolution_m": 0.5}})
    path = tmp_path / name
    path.write_text(yaml.safe_dump(cfg.model_dump(mode="json")))
    return path


def assert_rover_entries_only_added(plain, other, added: slice, steps: int, seed: int,
                                    check_added=None) -> None:
    """Step two cores of one config but for an observation option, reset on ``seed``, with
    the same random actions for ``steps`` steps: every rover observation of ``other`` is
    ``plain``'s with the entries ``added`` inserted (the rest equal to the bit), every scout
    observation equal. ``check_added(entries)`` checks the added entries of each rover."""
    rng = np.random.default_rng(seed)
    for core in (plain, other):
        core.reset(seed=seed + 7)
    for _ in range(steps):
        acts = {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in plain.agent_names
                if plain.alive(a)}
        for a in acts:
            p, q = plain.observe(a), other.observe(a)
            assert q.shape == (other.obs_size(a),)
            if a.startswith("rover"):
                assert np.array_equal(np.delete(q, added), p)
                if check_added is not None:
                    check_added(q[added])
            else:
                assert np.array_equal(q, p)
        plain.step(acts)
        other.step(acts)
