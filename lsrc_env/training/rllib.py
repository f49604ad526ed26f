"""Multi-agent training on RLlib over the parallel environment (PPO, on one machine or a
Ray cluster).

The parallel env (:mod:`lsrc_env.scout_rover_v0`) is wrapped in RLlib's
``ParallelPettingZooEnv`` (:class:`~lsrc_env.training.rllib_env.RLlibParallelEnv`, which
also ends an episode whose last step terminates some agents and truncates the others) by an
env creator registered with ``ray.tune`` under :data:`ENV_NAME`. Policies (RLlib "modules"):

- ``policies="per_role"``: one policy for the scouts (``scout``) and one for the rovers
  (``rover``), each with its role's observation space, mapped by agent name
  (``scout_0`` -> ``scout``, ``rover_1`` -> ``rover``);
- ``policies="shared"``: one policy (``shared``) for every agent, on the shared observation
  layout (``observation.layout: shared``: one header with a role flag), so that one network
  reads every index as one feature.

:func:`train` stops when the sampled env steps reach ``total_timesteps`` (RLlib's
``num_env_steps_sampled_lifetime``; one env step moves every live agent once) and writes,
in ``out_dir``: ``settings.json``, ``progress.csv`` (one row per training iteration),
``checkpoints/step_<N>/`` every ``checkpoint_every_steps``, ``final/`` at the end (or at
the first iteration past ``time_limit_s``) and ``learning_curve.png`` (the mean return per
policy, :func:`~lsrc_env.training.plots.plot_rllib_curves`). Each
checkpoint is an RLlib algorithm checkpoint (``Algorithm.from_checkpoint`` resumes it) plus
``lsrc_policies.json`` (the policy mode), written under a temporary name beside its
destination and renamed when complete. :class:`TeamPolicy` loads a checkpoint's policies
without Ray and acts in the environment.

The env config is resolved on the driver and shipped to the env runners as data, so a
cluster's nodes need the package installed but no config file.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import shutil
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lsrc_env.config import ConfigError, read_json
from lsrc_env.fileio import atomic_write_text, default_file_mode

__all__ = ["ENV_NAME", "POLICY_MODES", "VECTORIZATIONS", "RLlibResult", "RLlibSettings",
           "TeamPolicy", "env_creator", "module_weights", "policy_for_role", "ppo_config",
           "register", "resolved_env_config", "save_checkpoint", "shared_policy", "train"]

#: The name the env creator is registered under (``ray.tune.registry.register_env``).
ENV_NAME = "lsrc_scout_rover_v0"
#: ``per_role``: a scout policy and a rover policy; ``shared``: one policy for every agent.
POLICY_MODES = ("per_role", "shared")
#: How an env runner steps its fields: RLlib's separate envs, or one batch of fields.
VECTORIZATIONS = ("sync", "batched")
#: The file a checkpoint carries beside RLlib's own, naming its policy mode.
POLICIES_FILE = "lsrc_policies.json"
_ROLES = ("scout", "rover")


def policy_for_role(agent_id: str, episode: Any = None, **kwargs: Any) -> str:
    """RLlib policy mapping of ``policies="per_role"``: ``scout_0`` -> ``"scout"``,
    ``rover_3`` -> ``"rover"``.

    Raises:
        ValueError: an agent name that is not ``scout_<i>`` or ``rover_<i>``.
    """
    role, _, index = str(agent_id).partition("_")
    if role not in _ROLES or not index.isdigit():
        raise ValueError(f"agent {agent_id!r} is neither scout_<i> nor rover_<i>")
    return role


def shared_policy(agent_id: str, episode: Any = None, **kwargs: Any) -> str:
    """RLlib policy mapping of ``policies="shared"``: every agent -> ``"shared"``."""
    return "shared"


def _check_int(name: str, value: Any, minimum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")


def _check_number(name: str, value: Any, low: float, high: float, low_open: bool) -> None:
    ok = (not isinstance(value, bool) and isinstance(value, (int, float, np.floating))
          and math.isfinite(value) and (value > low if low_open else value >= low)
          and value <= high)
    if not ok:
        bound = "(" if low_open else "["
        raise ValueError(f"{name} must be a number in {bound}{low:g}, {high:g}], got {value!r}")


@dataclass(frozen=True)
class RLlibSettings:
    """What :func:`train` runs (validated on construction: a bad value is a one-line
    ``ValueError`` naming the field).

    Attributes:
        env: keyword arguments of ``scout_rover_v0.parallel_env`` (``config``, ``overrides``,
            ``max_cycles``, ``n_scouts``, ``n_rovers``, ``rover``, ``payload_kg``, ...;
            ``render_mode`` and ``field_generator`` are not shipped to env runners).
        policies: ``"per_role"`` or ``"shared"`` (module docstring). ``shared`` sets the
            shared observation layout; asking for it with ``obs_layout="per_role"`` is an
            error.
        total_timesteps: env steps to sample before stopping (>= 1).
        num_env_runners: sampling processes (0: sample in the driver process).
        num_envs_per_env_runner: env copies each runner steps.
        vectorization: how a runner steps its fields: ``"sync"`` (RLlib's
            ``SyncVectorMultiAgentEnv`` of separate envs) or ``"batched"`` (one
            :class:`~lsrc_env.views.team_batch.ScoutRoverBatchEnv` per runner,
            :mod:`lsrc_env.training.rllib_vector`; the same episodes).
        train_batch_size: env steps per training iteration (RLlib's
            ``train_batch_size_per_learner``).
        minibatch_size: SGD minibatch size, at most ``train_batch_size``.
        num_epochs: SGD passes over each batch.
        lr: learning rate. gamma: discount. lambda_: GAE lambda. clip_param: PPO's clip.
        entropy_coeff: entropy bonus (>= 0).
        hiddens: the MLP's hidden layer sizes (actor and critic).
        activation: ``"tanh"`` or ``"relu"``.
        seed: the algorithm's seed (networks, sampling; the env runners' env seeds).
        checkpoint_every_steps: a checkpoint each time this many more env steps were
            sampled (None: only the final one).
        time_limit_s: stop after the first iteration that ends this many seconds [s] of
            wall time after the start (None: run to ``total_timesteps``); the final
            checkpoint is written either way.
        out_dir: where outputs go (on the driver's file system).
        ray_address: a running Ray cluster (``"auto"``, ``"ray://host:10001"``, ...); None
            uses ``RAY_ADDRESS`` if it is set, else starts a local instance.
        num_cpus: CPUs of a local instance (None: all); ignored with a cluster.
    """

    env: dict = field(default_factory=lambda: {"config": "white_sands"})
    policies: str = "per_role"
    total_timesteps: int = 100_000
    num_env_runners: int = 0
    num_envs_per_env_runner: int = 1
    vectorization: str = "sync"
    train_batch_size: int = 4000
    minibatch_size: int = 256
    num_epochs: int = 10
    lr: float = 3e-4
    gamma: float = 0.99
    lambda_: float = 0.95
    clip_param: float = 0.2
    entropy_coeff: float = 0.0
    hiddens: tuple[int, ...] = (128, 128)
    activation: str = "tanh"
    seed: int = 0
    checkpoint_every_steps: int | None = None
    time_limit_s: float | None = None
    out_dir: str = "out/train_rllib"
    ray_address: str | None = None
    num_cpus: int | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.env, dict):
            raise ValueError(f"env must be a dict of parallel_env keyword arguments, got "
                             f"{type(self.env).__name__}")
        for key in ("render_mode", "field_generator"):
            if self.env.get(key) is not None:
                raise ValueError(f"env[{key!r}] cannot be shipped to RLlib's env runners; "
                                 f"leave it out")
        if self.policies not in POLICY_MODES:
            raise ValueError(f"policies must be one of {list(POLICY_MODES)}, got "
                             f"{self.policies!r}")
        if self.vectorization not in VECTORIZATIONS:
            raise ValueError(f"vectorization must be one of {list(VECTORIZATIONS)}, got "
                             f"{self.vectorization!r}")
        if self.policies == "shared" and self.env.get("obs_layout") == "per_role":
            raise ValueError("policies='shared' needs the shared observation layout; drop "
                             "env['obs_layout'] or set it to 'shared'")
        for name, minimum in (("total_timesteps", 1), ("num_env_runners", 0),
                              ("num_envs_per_env_runner", 1), ("train_batch_size", 1),
                              ("minibatch_size", 1), ("num_epochs", 1), ("seed", 0)):
            _check_int(name, getattr(self, name), minimum)
        if self.minibatch_size > self.train_batch_size:
            raise ValueError(f"minibatch_size ({self.minibatch_size}) must be at most "
                             f"train_batch_size ({self.train_batch_size})")
        for name, low, high, low_open in (("lr", 0.0, 1.0, True), ("gamma", 0.0, 1.0, False),
                                          ("lambda_", 0.0, 1.0, False),
                                          ("clip_param", 0.0, 10.0, True),
                                          ("entropy_coeff", 0.0, 1.0, False)):
            _check_number(name, getattr(self, name), low, high, low_open)
        hiddens = tuple(self.hiddens) if isinstance(self.hiddens, (list, tuple)) else ()
        if not 1 <= len(hiddens) <= 6 or not all(
                isinstance(h, (int, np.integer)) and not isinstance(h, bool) and h >= 1
                for h in hiddens):
            raise ValueError(f"hiddens must be 1 to 6 layer sizes >= 1, got {self.hiddens!r}")
        object.__setattr__(self, "hiddens", tuple(int(h) for h in hiddens))
        if self.activation not in ("tanh", "relu"):
            raise ValueError(f"activation must be 'tanh' or 'relu', got {self.activation!r}")
        if self.checkpoint_every_steps is not None:
            _check_int("checkpoint_every_steps", self.checkpoint_every_steps, 1)
        if self.num_cpus is not None:
            _check_int("num_cpus", self.num_cpus, 1)
        if self.time_limit_s is not None:
            _check_number("time_limit_s", self.time_limit_s, 0.0, math.inf, True)
        if self.ray_address is not None and not (isinstance(self.ray_address, str)
                                                 and self.ray_address):
            raise ValueError(f"ray_address must be a non-empty string or None, got "
                             f"{self.ray_address!r}")


# ---------------------------------------------------------------- the environment
def resolved_env_config(settings: RLlibSettings) -> dict:
    """The env creator's ``env_config``: the settings' env resolved on the driver (config
    file or name read, flat keywords and the policies' observation layout merged, all
    validated) into plain data: ``{"config": <EnvConfig as a dict>}``.

    Raises:
        ConfigError, ValueError, TypeError, FileNotFoundError: what ``parallel_env`` raises
            for these arguments.
    """
    from lsrc_env import scout_rover_v0

    kwargs = dict(settings.env)
    if settings.policies == "shared":
        kwargs["obs_layout"] = "shared"
    env = scout_rover_v0.parallel_env(**kwargs)
    return {"config": env.core.cfg.model_dump(mode="json")}


def env_creator(env_config: dict):
    """RLlib env creator: :class:`~lsrc_env.training.rllib_env.RLlibParallelEnv` (RLlib's
    ``ParallelPettingZooEnv``) of ``scout_rover_v0.parallel_env(**env_config)``.

    ``env_config`` is what :func:`resolved_env_config` returns (RLlib passes it as an
    ``EnvContext``, a dict with the runner's index as attributes). BLAS is pinned to one
    thread in the runner's process.
    """
    from lsrc_env import limit_blas_threads, scout_rover_v0
    from lsrc_env.training.rllib_env import RLlibParallelEnv

    limit_blas_threads(1)
    return RLlibParallelEnv(scout_rover_v0.parallel_env(**dict(env_config)))


def register(name: str = ENV_NAME) -> str:
    """Register :func:`env_creator` with ``ray.tune`` under ``name``; returns ``name``."""
    from ray.tune.registry import register_env

    register_env(name, env_creator)
    return name


def ppo_config(settings: RLlibSettings, env_config: dict | None = None):
    """The multi-agent ``PPOConfig`` of ``settings`` (new API stack).

    Args:
        settings: the run's settings.
        env_config: the env creator's config (default: :func:`resolved_env_config`).

    Returns:
        A ``ray.rllib.algorithms.ppo.PPOConfig``; ``.build_algo()`` makes the algorithm.
    """
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    s = settings
    env_config = resolved_env_config(s) if env_config is None else env_config
    names = ("shared",) if s.policies == "shared" else _ROLES
    runner = {}
    if s.vectorization == "batched":
        from lsrc_env.training.rllib_vector import BatchedEnvRunner

        runner = {"env_runner_cls": BatchedEnvRunner}
    model = DefaultModelConfig(fcnet_hiddens=list(s.hiddens), fcnet_activation=s.activation,
                               head_fcnet_hiddens=[])
    return (
        PPOConfig()
        .environment(register(), env_config=env_config)
        .env_runners(num_env_runners=s.num_env_runners,
                     num_envs_per_env_runner=s.num_envs_per_env_runner, **runner)
        .training(train_batch_size_per_learner=s.train_batch_size,
                  minibatch_size=s.minibatch_size, num_epochs=s.num_epochs, lr=s.lr,
                  gamma=s.gamma, lambda_=s.lambda_, clip_param=s.clip_param,
                  entropy_coeff=s.entropy_coeff)
        .multi_agent(policies=set(names),
                     policy_mapping_fn=shared_policy if s.policies == "shared"
                     else policy_for_role)
        .rl_module(rl_module_spec=MultiRLModuleSpec(
            rl_module_specs={n: RLModuleSpec(model_config=model) for n in names}))
        .debugging(seed=s.seed)
    )


# ---------------------------------------------------------------- checkpoints
def save_checkpoint(algo, dest: str | os.PathLike, policies: str) -> Path:
    """Save ``algo`` to the folder ``dest`` atomically: into a temporary folder beside it,
    then renamed (an existing checkpoint there is replaced only once the new one is
    complete). ``lsrc_policies.json`` records the policy mode for :class:`TeamPolicy`. A
    relative ``dest`` is taken from the working folder (RLlib saves to absolute paths or
    URIs only)."""
    dest = Path(dest).absolute()
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent))
    old = None
    try:
        algo.save_to_path(str(tmp))
        (tmp / POLICIES_FILE).write_text(json.dumps({"policies": policies}) + "\n")
        mode = default_file_mode()
        os.chmod(tmp, mode | (mode & 0o444) >> 2)  # a folder's mode under the umask
        if dest.exists():
            old = dest.with_name(f".{dest.name}.{os.getpid()}.old")
            os.replace(dest, old)
        os.replace(tmp, dest)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        if old is not None and not dest.exists():
            os.replace(old, dest)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
    return dest


def module_weights(algo) -> dict[str, dict[str, np.ndarray]]:
    """``{policy: {parameter name: array}}`` of the learner's current networks (copies)."""
    return {mid: {k: np.array(v, copy=True) for k, v in state.items()}
            for mid, state in algo.learner_group.get_weights().items()}


class TeamPolicy:
    """A checkpoint's policies acting in the environment, without Ray (deterministic: the
    mean action of each agent's Gaussian, clipped to the action box).

    Args:
        modules: ``{policy: RLModule}``.
        policies: the policy mode (``"per_role"`` or ``"shared"``).
    """

    def __init__(self, modules: dict, policies: str) -> None:
        if policies not in POLICY_MODES:
            raise ValueError(f"policies must be one of {list(POLICY_MODES)}, got {policies!r}")
        self.modules = modules
        self.policies = policies
        self._mapping = shared_policy if policies == "shared" else policy_for_role

    @classmethod
    def from_checkpoint(cls, path: str | os.PathLike) -> TeamPolicy:
        """The policies of a checkpoint folder written by :func:`train`.

        Raises:
            FileNotFoundError: ``path`` has no ``lsrc_policies.json`` or no RLlib modules.
        """
        from ray.rllib.core.rl_module.multi_rl_module import MultiRLModule

        path = Path(path).absolute()  # RLlib loads from absolute paths or URIs only
        meta, modules = path / POLICIES_FILE, path / "learner_group" / "learner" / "rl_module"
        for p in (meta, modules):
            if not p.exists():
                raise FileNotFoundError(2, "not a checkpoint of lsrc_env.training.rllib "
                                           "(missing)", str(p))
        multi = MultiRLModule.from_checkpoint(str(modules))
        data = read_json(meta, "team checkpoint's policy list")
        if not isinstance(data, dict) or "policies" not in data:
            raise ConfigError(f"invalid team checkpoint's policy list {meta}: expected "
                              f'{{"policies": one of {list(POLICY_MODES)}}}')
        policies = data["policies"]
        return cls({mid: multi[mid] for mid in multi.keys()}, policies)

    def policy_of(self, agent: str) -> str:
        """The policy that acts for ``agent``."""
        return self._mapping(agent)

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """``{agent: (2,) float32 action in [-1, 1]}`` for ``{agent: observation}``."""
        import torch
        from ray.rllib.core import Columns

        actions = {}
        with torch.no_grad():
            for agent, obs in observations.items():
                module = self.modules[self.policy_of(agent)]
                out = module.forward_inference(
                    {Columns.OBS: torch.as_tensor(np.asarray(obs, np.float32))[None]})
                dist = module.get_inference_action_dist_cls().from_logits(
                    out[Columns.ACTION_DIST_INPUTS])
                a = dist.to_deterministic().sample()[0].numpy()
                actions[agent] = np.clip(a, -1.0, 1.0).astype(np.float32)
        return actions


# ---------------------------------------------------------------- training
@dataclass
class RLlibResult:
    """What :func:`train` did.

    Attributes:
        checkpoint: the final checkpoint folder. timesteps: env steps sampled.
        iterations: training iterations. wall_s: wall time [s].
        progress: one dict per iteration (the rows of ``progress.csv``).
    """

    checkpoint: Path
    timesteps: int
    iterations: int
    wall_s: float
    progress: list[dict] = field(default_factory=list)


def _progress_row(result: dict, iteration: int, t0: float, names) -> dict:
    from ray.rllib.utils.metrics import ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME

    runners = result.get(ENV_RUNNER_RESULTS, {})
    steps = result.get(NUM_ENV_STEPS_SAMPLED_LIFETIME,
                       runners.get(NUM_ENV_STEPS_SAMPLED_LIFETIME, 0))
    per_module = runners.get("module_episode_returns_mean", {}) or {}
    row = {"iteration": iteration, "timesteps": int(steps),
           "episodes": int(runners.get("num_episodes_lifetime", 0) or 0),
           "episode_return_mean": float(runners.get("episode_return_mean", math.nan)),
           "episode_len_mean": float(runners.get("episode_len_mean", math.nan)),
           "time_s": round(time.perf_counter() - t0, 3)}
    for n in names:
        row[f"return_mean/{n}"] = float(per_module.get(n, math.nan))
    return row


def _write_progress(path: Path, rows: list[dict]) -> None:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(path, buf.getvalue())


def _init_ray(settings: RLlibSettings) -> bool:
    """Connect to the cluster (``ray_address``, else ``RAY_ADDRESS``) or start a local
    instance; True if this call started or connected (and :func:`train` shuts it down)."""
    import ray

    if ray.is_initialized():
        return False
    address = settings.ray_address or os.environ.get("RAY_ADDRESS") or None
    ray.init(address=address, num_cpus=None if address else settings.num_cpus,
             include_dashboard=False, log_to_driver=False, logging_level="ERROR")
    return True


def train(settings: RLlibSettings, log: Callable[[str], None] | None = print
          ) -> RLlibResult:
    """Train ``settings``' policies with PPO until ``total_timesteps`` env steps (or the
    first iteration past ``time_limit_s``).

    Uses the Ray instance already initialised in this process if there is one (left
    running), else connects to ``ray_address`` / ``RAY_ADDRESS`` or starts a local
    instance (shut down at the end).

    Args:
        settings: what to run.
        log: called with one line per training iteration (None: silent).

    Returns:
        The :class:`RLlibResult`; outputs in ``settings.out_dir`` (module docstring).

    Raises:
        ConfigError, ValueError, FileNotFoundError: a bad env config, before Ray starts.
    """
    t0 = time.perf_counter()
    env_config = resolved_env_config(settings)  # bad input fails before Ray starts
    out = Path(settings.out_dir)
    atomic_write_text(out / "settings.json",
                      json.dumps({**asdict(settings), "resolved_env": env_config},
                                 indent=1, default=str) + "\n")
    names = ("shared",) if settings.policies == "shared" else _ROLES
    started = _init_ray(settings)
    algo = None
    try:
        algo = ppo_config(settings, env_config).build_algo()
        rows: list[dict] = []
        next_checkpoint = settings.checkpoint_every_steps
        steps = 0
        limit = math.inf if settings.time_limit_s is None else settings.time_limit_s
        while steps < settings.total_timesteps and (not rows or time.perf_counter() - t0
                                                    < limit):
            row = _progress_row(algo.train(), len(rows) + 1, t0, names)
            rows.append(row)
            steps = row["timesteps"]
            _write_progress(out / "progress.csv", rows)
            if log is not None:
                returns = " ".join(f"{n}={row[f'return_mean/{n}']:.3g}" for n in names)
                log(f"iteration {row['iteration']}: {steps} steps, {row['episodes']} "
                    f"episodes, return {row['episode_return_mean']:.3g} ({returns}), "
                    f"{row['time_s']:.0f} s")
            if next_checkpoint is not None and steps >= next_checkpoint:
                save_checkpoint(algo, out / "checkpoints" / f"step_{steps}",
                                settings.policies)
                while next_checkpoint <= steps:
                    next_checkpoint += settings.checkpoint_every_steps
        final = save_checkpoint(algo, out / "final", settings.policies)
        from lsrc_env.training.plots import plot_rllib_curves

        plot_rllib_curves([out], out / "learning_curve.png")
    finally:
        if algo is not None:
            algo.stop()
        if started:
            import ray

            ray.shutdown()
    return RLlibResult(final, steps, len(rows), time.perf_counter() - t0, rows)
