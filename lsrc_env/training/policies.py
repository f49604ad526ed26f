"""Scout policies behind one interface, for training baselines and ``lsrc evaluate``.

A :class:`ScoutPolicy` is reset at the start of every episode with what the team knows
before scouting (the env config, the scout's estimated maps, the episode seed) and then maps
``(obs, maps)`` to a normalised velocity command, like the baselines in ``agents/``. No
policy is ever handed the true field.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Protocol

import numpy as np

from lsrc_env.baselines.base import extent_of
from lsrc_env.baselines.boustrophedon import BoustrophedonScout
from lsrc_env.baselines.greedy_ig import GreedyIGScout
from lsrc_env.baselines.random_agent import RandomAgent
from lsrc_env.baselines.route_leader import RouteLeaderScout
from lsrc_env.config import EnvConfig
from lsrc_env.planning.coverage import DEFAULT_LANE_SPACING_M, inset_region
from lsrc_env.sensing.footstep import GAITS

__all__ = ["BoustrophedonPolicy", "GreedyIGPolicy", "ModelPolicy", "RandomPolicy",
           "RouteLeaderPolicy",
           "ScoutPolicy", "load_model", "load_policy", "model_env_config", "model_env_path",
           "model_rover_planner", "model_rover_plans", "model_train_path"]


class ScoutPolicy(Protocol):
    """A scout controller: ``reset`` once per episode, then ``act`` every step."""

    name: str

    def reset(self, env_cfg: EnvConfig, maps, seed: int) -> None: ...

    def act(self, obs: np.ndarray, maps) -> np.ndarray: ...


class BoustrophedonPolicy:
    """The paper's zig-zag over the field inset by 0.25 m.

    Args:
        lane_spacing_m: lane spacing (m); None: 1 m lanes, the paper's walk. A wider spacing
            spreads a short budget over the field.
    """

    def __init__(self, lane_spacing_m: float | None = None) -> None:
        if lane_spacing_m is not None and not lane_spacing_m > 0:
            raise ValueError(f"lane_spacing_m must be > 0, got {lane_spacing_m}")
        self.lane_spacing_m = lane_spacing_m
        self.name = ("boustrophedon" if lane_spacing_m is None
                     else f"boustrophedon_{lane_spacing_m:g}m")

    def reset(self, env_cfg: EnvConfig, maps, seed: int) -> None:
        step_m = GAITS[env_cfg.scouts[0].gait].speed_mps * env_cfg.limits.dt_s
        spacing = self.lane_spacing_m or DEFAULT_LANE_SPACING_M
        self._agent = BoustrophedonScout(inset_region(extent_of(maps)), spacing,
                                         max_step_m=step_m)

    def act(self, obs: np.ndarray, maps) -> np.ndarray:
        return self._agent.act(obs, maps)


class RandomPolicy:
    """Uniform random commands, seeded by the episode seed."""

    name = "random"

    def reset(self, env_cfg: EnvConfig, maps, seed: int) -> None:
        self._agent = RandomAgent(seed)

    def act(self, obs: np.ndarray, maps) -> np.ndarray:
        return self._agent.act(obs, maps)


class GreedyIGPolicy:
    """The greedy information-gain scout along the rovers' routes
    (:class:`~lsrc_env.baselines.greedy_ig.GreedyIGScout`) with the config's map
    hyperparameters and route weight.

    The routes (the rovers' starts and goals of the episode: the mission's task, not the
    ground) are handed over by :meth:`set_routes` before :meth:`reset`; without them the
    scout reduces plain variance.
    """

    name = "greedy_ig"

    def __init__(self) -> None:
        self.routes_xy: list[np.ndarray] = []

    def set_routes(self, routes_xy) -> None:
        self.routes_xy = [np.array(r, dtype=float) for r in routes_xy]

    def reset(self, env_cfg: EnvConfig, maps, seed: int) -> None:
        step_m = GAITS[env_cfg.scouts[0].gait].speed_mps * env_cfg.limits.dt_s
        m = env_cfg.map
        self._agent = GreedyIGScout(self.routes_xy, m.length_scale_m, m.noise_var,
                                    w_route=env_cfg.rewards.scout.w_route, max_step_m=step_m)

    def act(self, obs: np.ndarray, maps) -> np.ndarray:
        return self._agent.act(obs, maps)


class RouteLeaderPolicy:
    """The route-leading scout (:class:`~lsrc_env.baselines.route_leader.RouteLeaderScout`):
    to the rover, then along the nearest unmapped stretch of its route. Needs the
    route-aware observation (``observation.route_aware: true``)."""

    name = "route_leader"

    def __init__(self) -> None:
        self._layouts: dict = {}

    def reset(self, env_cfg: EnvConfig, maps, seed: int) -> None:
        key = env_cfg.observation.model_dump_json()
        if key not in self._layouts:
            from lsrc_env.scout_rover_v0 import ScoutRoverParallelEnv

            env = ScoutRoverParallelEnv(config=env_cfg)
            env.reset(seed=0)
            self._layouts[key] = env.observation_layout(env.core.scout_names[0])
        x0, x1, y0, y1 = extent_of(maps)
        self._agent = RouteLeaderScout(self._layouts[key], math.hypot(x1 - x0, y1 - y0))

    def act(self, obs: np.ndarray, maps) -> np.ndarray:
        return self._agent.act(obs, maps)


class ModelPolicy:
    """A trained stable-baselines3 model acting deterministically on the observation.

    Args:
        model: a loaded SB3 model (``predict(obs, deterministic=True)``).
        name: label in tables and plots.
        env_config: the environment the model was trained in (its observation settings
            above all), if known (:func:`model_env_config`); ``lsrc evaluate`` runs on it
            unless told otherwise.
        rover_planner: the planner of the rovers it was trained with (cooperative training,
            :func:`model_rover_planner`); ``lsrc evaluate``'s default planner for it.
        rover_plans: what its route channel showed in training (:func:`model_rover_plans`):
            ``"live"`` (a closed-loop rover's plans), ``"line"``, or None if not known;
            ``lsrc evaluate``'s default ``--rover-plans`` for it.
    """

    def __init__(self, model, name: str = "learned", env_config: EnvConfig | None = None,
                 rover_planner: str | None = None, rover_plans: str | None = None) -> None:
        self.model = model
        self.name = name
        self.env_config = env_config
        self.rover_planner = rover_planner
        self.rover_plans = rover_plans

    def reset(self, env_cfg: EnvConfig, maps, seed: int) -> None:
        return None

    def act(self, obs: np.ndarray, maps) -> np.ndarray:
        action, _ = self.model.predict(obs, deterministic=True)
        return np.asarray(action, dtype=float)


def load_model(path: str | Path):
    """Load a PPO or SAC model saved by ``train.py`` (the algorithm is read from the file).

    Raises:
        FileNotFoundError: no such file. ValueError: the file holds another algorithm.
    """
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.save_util import load_from_zip_file
    from stable_baselines3.sac.policies import SACPolicy

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(2, "no such model file", str(path))
    data, _, _ = load_from_zip_file(path, device="cpu", load_data=True)
    policy_class = (data or {}).get("policy_class")
    if not isinstance(policy_class, type):
        raise ValueError(f"{path} is not a stable-baselines3 model file (no policy class)")
    cls = SAC if issubclass(policy_class, SACPolicy) else PPO
    return cls.load(path, device="cpu")


#: The file beside ``MODEL.zip`` holding the environment it was trained in.
ENV_SUFFIX = ".env.yaml"


def model_env_path(model_path: str | Path) -> Path:
    """``models/NAME.zip`` -> ``models/NAME.env.yaml``."""
    p = Path(model_path)
    return p.with_name(p.stem + ENV_SUFFIX)


def model_env_config(model_path: str | Path) -> EnvConfig | None:
    """The environment a model was trained in: ``NAME.env.yaml`` beside ``NAME.zip``
    (written by ``train.py`` next to ``final_model.zip``), else None.

    Raises:
        ConfigError: the file exists but is not a valid env config.
    """
    from lsrc_env.config import resolve_config

    path = model_env_path(model_path)
    return resolve_config(str(path), None) if path.is_file() else None


def model_train_path(model_path: str | Path) -> Path | None:
    """The training config of a model: ``NAME.train.yaml`` beside ``NAME.zip`` (the shipped
    models' layout), else ``config.yaml`` in its folder (``train.py``'s output layout), else
    None."""
    p = Path(model_path)
    for cand in (p.with_name(p.stem + ".train.yaml"), p.with_name("config.yaml")):
        if cand.is_file():
            return cand
    return None


def _cooperative_training(model_path: str | Path):
    """The cooperative env section of a model's training config (:func:`model_train_path`):
    its ``env.cooperative`` for cooperative training, False for coverage training, None
    without a config.

    Raises:
        ConfigError: the training config exists but is not valid.
    """
    from lsrc_env.training.config import load_train_config

    path = model_train_path(model_path)
    if path is None:
        return None
    cfg = load_train_config(path)
    return cfg.env.cooperative if cfg.env.mode == "cooperative" else False


def _planner_of(coop) -> str | None:
    return coop.rover_planner if coop else None


def _plans_of(coop) -> str | None:
    if coop is None:
        return None
    return "live" if coop and coop.rover_agent == "closed_loop" else "line"


def model_rover_planner(model_path: str | Path) -> str | None:
    """The planner of the scripted rovers a model was trained with (cooperative training),
    from its training config (:func:`model_train_path`); None for coverage training or
    without a config.

    Raises:
        ConfigError: the training config exists but is not valid.
    """
    return _planner_of(_cooperative_training(model_path))


def model_rover_plans(model_path: str | Path) -> str | None:
    """What a model's route channel showed in training, from its training config
    (:func:`model_train_path`): ``"live"`` for cooperative training with the closed-loop
    rover (``rover_agent: closed_loop``: the rover's live plans), ``"line"`` otherwise (the
    start→goals line of waiting rovers and of coverage training), None without a config.

    Raises:
        ConfigError: the training config exists but is not valid.
    """
    return _plans_of(_cooperative_training(model_path))


def load_policy(spec: str) -> ScoutPolicy:
    """``"boustrophedon"`` (the config's lanes), ``"boustrophedon:SPACING_M"``,
    ``"random"``, ``"greedy_ig"`` or the path of a trained ``MODEL.zip``.

    Raises:
        ValueError: anything else (names what is allowed).
    """
    if spec == "boustrophedon":
        return BoustrophedonPolicy()
    if spec.startswith("boustrophedon:"):
        try:
            spacing = float(spec.split(":", 1)[1])
        except ValueError:
            raise ValueError(f"boustrophedon:SPACING_M needs a number of metres, got "
                             f"{spec!r}") from None
        return BoustrophedonPolicy(spacing)
    if spec == "random":
        return RandomPolicy()
    if spec == "greedy_ig":
        return GreedyIGPolicy()
    if spec == "route_leader":
        return RouteLeaderPolicy()
    if spec.endswith(".zip"):
        coop = _cooperative_training(spec)  # the training config, read once
        return ModelPolicy(load_model(spec), name=Path(spec).stem,
                           env_config=model_env_config(spec),
                           rover_planner=_planner_of(coop), rover_plans=_plans_of(coop))
    raise ValueError(f"policy must be 'boustrophedon', 'boustrophedon:SPACING_M', 'random', "
                     f"'greedy_ig', 'route_leader' or a MODEL.zip path, got {spec!r}")
