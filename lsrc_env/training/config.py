"""Training configuration (``configs/train_scout.yaml``), validated like the env configs.

Every model forbids unknown keys: a misspelt key fails at load time with its dotted path
and the keys allowed there. ``smoke`` holds overrides applied by ``train.py --smoke``; they
are validated when the file is loaded, not only when used.
"""

from __future__ import annotations

import math
import os
from typing import Annotated, Any, Literal

from pydantic import Field, model_validator

from lsrc_env.config import (
    ConfigError,
    EnvConfig,
    PlannerName,
    ScoutRewardConfig,
    StrictModel,
    deep_merge,
    merge_overrides,
    read_yaml,
    resolve_config,
    validate,
)

__all__ = ["TrainConfig", "env_config", "load_train_config", "merge_train_overrides",
           "train_config_from_dict"]

PosInt = Annotated[int, Field(ge=1)]
Pos = Annotated[float, Field(gt=0.0)]
Prob = Annotated[float, Field(gt=0.0, le=1.0)]


_Strict = StrictModel


class CooperativeConfig(_Strict):
    """Scripted rovers inside the PettingZoo env (``env.mode: cooperative``).

    ``rover_agent: waiting``: the rovers wait ``rover_wait_steps`` while the scout maps, then
    plan on the live maps with ``rover_planner`` and re-plan every ``replan_every`` steps.
    ``closed_loop``: they drive from the first step as in a closed-loop mission (plans
    published to the scout's route channel, re-planned when the map along the route changes,
    holding where the estimated std exceeds ``unknown_std_fraction`` · √signal_var). The
    scout's reward is its own plus ``w_team`` times the rovers' rewards of the step.
    ``drive_after``: the episode ``lsrc evaluate`` scores: the rovers stand at their starts
    while the scout walks, planning on the live maps and publishing their plans (the route
    channel), and when the scout's episode ends (budget spent or ``max_episode_steps``) each
    drives its plan on the final map (``rover_planner``, ``rover_time_s``); the scout's last
    reward adds ``w_outcome`` × (goals reached / goals − immobilised) summed over the rovers;
    ``w_plan`` > 0 adds potential-based shaping on the standing rovers' plans scored against
    the true hazard grown by ``plan_clearance_m``
    (:func:`~lsrc_env.training.adapter.plan_potential`).
    """

    rover_planner: PlannerName = "grid"
    rover_agent: Literal["waiting", "closed_loop", "drive_after"] = "waiting"
    rover_wait_steps: Annotated[int, Field(ge=0)] = 100
    replan_every: Annotated[int, Field(ge=0)] = 40
    unknown_std_fraction: Annotated[float, Field(gt=0.0, le=1.0)] = 0.75
    w_team: Annotated[float, Field(ge=0.0)] = 0.1
    w_outcome: Annotated[float, Field(ge=0.0)] = 10.0  # drive_after only
    rover_time_s: Pos = 120.0  # drive_after only: the drive's time limit (lsrc evaluate's)
    w_plan: Annotated[float, Field(ge=0.0)] = 0.0  # drive_after only: plan shaping's weight
    # drive_after only [m]: ~the RHex's legs' reach from its centre (0.54 x 0.39 m body)
    plan_clearance_m: Annotated[float, Field(ge=0.0, le=5.0)] = 0.3


class EnvSection(_Strict):
    """Which environment the scout learns in, and its task.

    ``vectorization``, coverage mode: ``batched`` (default) steps the ``n_envs`` fields in
    one batched engine in this process (:mod:`lsrc_env.training.batched_vec`);
    ``subprocess`` runs ``n_envs`` ScoutCoverage-v0 copies in subprocesses (``DummyVecEnv``
    for one); ``copies`` runs them in this process (``DummyVecEnv``). All give the same
    episodes; an env config the engine does not step (e.g. ``observation.route_aware``,
    ``map.fit_every``) needs ``subprocess`` or ``copies``. Cooperative mode: ``batched``
    (default) steps the ``n_envs`` scout-rover fields as one
    :class:`~lsrc_env.views.team_batch.ScoutRoverBatchEnv`
    (:class:`~lsrc_env.training.adapter.ScoutRoleBatchVecEnv`), ``copies`` as ``n_envs``
    parallel envs (:class:`~lsrc_env.training.adapter.ScoutRoleVecEnv`), the same episodes
    bit for bit; ``subprocess`` is refused.
    """

    mode: Literal["coverage", "cooperative"] = "coverage"
    vectorization: Literal["batched", "subprocess", "copies"] = "batched"
    config: str = "procedural"
    overrides: dict[str, Any] = {}
    budget_m: Pos = 40.0
    max_episode_steps: PosInt = 400
    rewards: ScoutRewardConfig = ScoutRewardConfig()
    cooperative: CooperativeConfig = CooperativeConfig()


class PolicySection(_Strict):
    """The MLP of the actor and critic (one net_arch for both)."""

    net_arch: Annotated[list[PosInt], Field(min_length=1, max_length=6)] = [128, 128]
    activation: Literal["tanh", "relu"] = "tanh"


class PPOSection(_Strict):
    learning_rate: Pos = 3e-4
    n_steps: PosInt = 1024
    batch_size: PosInt = 256
    n_epochs: PosInt = 10
    gamma: Prob = 0.99
    gae_lambda: Prob = 0.95
    clip_range: Pos = 0.2
    ent_coef: Annotated[float, Field(ge=0.0)] = 0.0


class SACSection(_Strict):
    learning_rate: Pos = 3e-4
    buffer_size: PosInt = 200_000
    learning_starts: Annotated[int, Field(ge=0)] = 2_000
    batch_size: PosInt = 256
    tau: Prob = 0.005
    gamma: Prob = 0.99
    train_freq: PosInt = 1
    gradient_steps: PosInt = 1


class EvalSection(_Strict):
    """Validation during training: ``episodes`` fixed validation-split seeds."""

    every_steps: PosInt = 20_000
    episodes: PosInt = 5


class CheckpointSection(_Strict):
    every_steps: PosInt = 50_000
    save_replay_buffer: bool = True


class PretrainSection(_Strict):
    """Imitation warm start (PPO only): before PPO, ``steps`` env steps of the expert scout
    are collected on training fields and the policy's mean action is fitted to the expert's
    (and its value to the discounted returns) for ``epochs`` passes at ``learning_rate``; the
    policy's log std is then set to ``log_std``. Experts: ``route_leader`` (cooperative
    mode, in the training env) and ``boustrophedon`` (coverage mode: the 1 m zig-zag, whole
    episodes on ScoutCoverage-v0 copies of the training split). ``expert: none`` (default):
    PPO from scratch."""

    expert: Literal["none", "route_leader", "boustrophedon"] = "none"
    steps: Annotated[int, Field(ge=0, le=10_000_000)] = 10_000
    epochs: Annotated[int, Field(ge=1, le=1000)] = 20
    learning_rate: Annotated[float, Field(gt=0.0, le=1.0)] = 1e-3
    log_std: Annotated[float, Field(ge=-5.0, le=2.0)] = -1.0
    #: coverage experts: std of the Gaussian noise added to the executed command while the
    #: expert's own command is recorded (DART), so the clone learns the way back to its path
    noise: Annotated[float, Field(ge=0.0, le=2.0)] = 0.0


class TrainConfig(_Strict):
    """Everything ``train.py`` needs."""

    algo: Literal["ppo", "sac"] = "ppo"
    seed: Annotated[int, Field(ge=0)] = 0
    total_timesteps: PosInt = 500_000
    #: fields a step (the batched engine's tested range reaches 1,024; subprocess envs: 64)
    n_envs: Annotated[int, Field(ge=1, le=1024)] = 2
    env: EnvSection = EnvSection()
    policy: PolicySection = PolicySection()
    ppo: PPOSection = PPOSection()
    sac: SACSection = SACSection()
    eval: EvalSection = EvalSection()
    checkpoint: CheckpointSection = CheckpointSection()
    pretrain: PretrainSection = PretrainSection()
    out_dir: str = "out/train_scout"
    smoke: dict[str, Any] = {}

    @model_validator(mode="after")
    def _ppo_batch(self) -> TrainConfig:
        if self.algo == "ppo" and self.ppo.batch_size > self.ppo.n_steps * self.n_envs:
            raise ValueError(f"ppo.batch_size ({self.ppo.batch_size}) must be at most "
                             f"ppo.n_steps * n_envs ({self.ppo.n_steps * self.n_envs})")
        if self.env.vectorization == "subprocess" and self.n_envs > 64:
            raise ValueError(f"n_envs {self.n_envs} with env.vectorization: subprocess would "
                             f"start {self.n_envs} processes; at most 64 (batched steps "
                             f"up to 1024 fields in one process)")
        if self.env.mode == "cooperative" and self.env.vectorization == "subprocess":
            raise ValueError("env.vectorization: subprocess is for env.mode: coverage; "
                             "cooperative training steps its fields batched (default) or as "
                             "copies in this process")
        mode = {"route_leader": "cooperative", "boustrophedon": "coverage"}.get(
            self.pretrain.expert)
        if mode is not None and (self.algo != "ppo" or self.env.mode != mode):
            raise ValueError(f"pretrain.expert {self.pretrain.expert!r} needs algo: ppo and "
                             f"env.mode: {mode} (got {self.algo}, {self.env.mode})")
        return self

    def with_smoke(self) -> TrainConfig:
        """This config with the ``smoke`` overrides applied (and ``smoke`` emptied)."""
        return merge_train_overrides(self, self.smoke, keep_smoke=False)


def merge_train_overrides(cfg: TrainConfig, overrides: dict[str, Any],
                          keep_smoke: bool = True, source: str = "<smoke overrides>"
                          ) -> TrainConfig:
    """A copy of ``cfg`` with nested ``overrides`` merged in and re-validated."""
    data = deep_merge(cfg.model_dump(), overrides)
    if not keep_smoke:
        data["smoke"] = {}
    return train_config_from_dict(data, source=source)


def train_config_from_dict(data: dict[str, Any] | None, source: str = "<dict>") -> TrainConfig:
    """Validate a dict into a :class:`TrainConfig` (the ``smoke`` overrides too).

    Raises:
        ConfigError: naming every unknown key (with the allowed ones) and every bad value.
    """
    cfg = validate(TrainConfig, data, source, what="training configuration")
    if cfg.smoke:
        try:
            cfg.with_smoke()
        except ConfigError as err:
            raise ConfigError(str(err).replace("<smoke overrides>", f"{source} (smoke)")) from None
    return cfg


def load_train_config(path: str | os.PathLike) -> TrainConfig:
    """Load and validate a training YAML file (by path or a shipped config's name).

    Raises:
        FileNotFoundError: no such file. ConfigError: not UTF-8, bad YAML, a duplicate key,
            an unknown key or a bad value.
    """
    from lsrc_env.config import find_config

    path = find_config(path)
    data = read_yaml(path, what="training configuration")
    return train_config_from_dict(data, source=str(path))


def env_config(cfg: TrainConfig) -> EnvConfig:
    """The environment config the scout trains in: ``env.config`` with ``env.overrides``,
    the scout reward weights, the first scout's budget ``env.budget_m`` and
    ``limits.max_cycles = env.max_episode_steps`` (with ``rover_agent: drive_after`` plus
    the steps of the rovers' drives after the scout: ``rover_time_s`` / dt + 10 each)."""
    base = resolve_config(cfg.env.config, cfg.env.overrides or None)
    scouts = [s.model_dump() for s in base.scouts] or [{}]
    scouts[0]["budget_m"] = cfg.env.budget_m
    return merge_overrides(base, {
        "scouts": scouts,
        "rewards": {"scout": cfg.env.rewards.model_dump()},
        "limits": {"max_cycles": cfg.env.max_episode_steps + drive_after_cycles(cfg, base)},
    })


def drives_after(cfg: TrainConfig) -> bool:
    """Whether ``cfg`` trains on the episode ``lsrc evaluate`` scores (cooperative mode,
    ``rover_agent: drive_after``)."""
    return cfg.env.mode == "cooperative" and cfg.env.cooperative.rover_agent == "drive_after"


def drive_after_cycles(cfg: TrainConfig, base: EnvConfig) -> int:
    """The env steps the rovers' drives after the scout need (``rover_agent: drive_after``:
    ``ceil(rover_time_s / dt) + 10`` per rover), else 0."""
    if not drives_after(cfg):
        return 0
    return len(base.rovers) * (math.ceil(cfg.env.cooperative.rover_time_s / base.limits.dt_s)
                               + 10)
