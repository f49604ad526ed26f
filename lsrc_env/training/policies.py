"""Scout policies behind one interface, for training baselines and ``lsrc evaluate``.

A :class:`ScoutPolicy` is reset at the start of every episode with what the team knows
before scouting (the env config, the scout's estimated maps, the episode seed) and then maps
``(obs, maps)`` to a normalised velocity command, like the baselines in ``agents/``. No
policy is ever handed the true field.
"""

from __future__ import annotations

from pathlib import Path

from lsrc_env.agents.policies import (
    BoustrophedonPolicy,
    GreedyIGPolicy,
    ModelPolicy,
    RandomPolicy,
    RouteLeaderPolicy,
    ScoutPolicy,
)
from lsrc_env.config import EnvConfig

__all__ = ["load_model", "load_policy", "model_env_config", "model_env_path",
           "model_rover_planner", "model_rover_plans", "model_train_path"]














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


#: Trained-model files: ``train.py``'s SB3 models and the TorchRL backend's policies.
MODEL_SUFFIXES = (".zip", ".pt")


def is_model_path(spec: str) -> bool:
    """Whether a policy spec names a model file (``MODEL.zip`` or ``MODEL.pt``)."""
    return spec.endswith(MODEL_SUFFIXES) and spec not in MODEL_SUFFIXES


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
    return "live" if coop and coop.rover_agent in ("closed_loop", "drive_after") else "line"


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
    (:func:`model_train_path`): ``"live"`` for cooperative training with a rover planning on
    the live maps (``rover_agent: closed_loop`` or ``drive_after``), ``"line"`` otherwise (the
    start→goals line of waiting rovers and of coverage training), None without a config.

    Raises:
        ConfigError: the training config exists but is not valid.
    """
    return _plans_of(_cooperative_training(model_path))


def load_policy(spec: str) -> ScoutPolicy:
    """``"boustrophedon"`` (the config's lanes), ``"boustrophedon:SPACING_M"``,
    ``"random"``, ``"greedy_ig"`` or the path of a trained ``MODEL.zip`` (SB3, ``train.py``) or
    ``MODEL.pt`` (``train.py --backend torchrl``).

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
    if is_model_path(spec):
        coop = _cooperative_training(spec)  # the training config, read once
        if spec.endswith(".pt"):
            from lsrc_env.training.torchrl_policy import TorchRLModel

            model = TorchRLModel.load(spec)
        else:
            model = load_model(spec)
        return ModelPolicy(model, name=Path(spec).stem,
                           env_config=model_env_config(spec),
                           rover_planner=_planner_of(coop), rover_plans=_plans_of(coop))
    raise ValueError(f"policy must be 'boustrophedon', 'boustrophedon:SPACING_M', 'random', "
                     f"'greedy_ig', 'route_leader' or a MODEL.zip / MODEL.pt path, got "
                     f"{spec!r}")
