"""The coverage scout recipe on TorchRL over the torch engine: the GPU path of ``train.py``.

:class:`ScoutCoverageTorchRLEnv` is an ``EnvBase`` of batch size (N,) on
:class:`~lsrc_env.batched.TorchScoutCoverage` (N ScoutCoverage-v0 fields whose state, maps and
observations live on ``device``). Keys: ``"observation"`` (N, obs) float32, ``"action"``
(N, 2) in [-1, 1] (a sample beyond the box is clipped by the env, as SB3 clips), ``("next",
"reward")`` (N, 1) float32 and ``"done" | "terminated" | "truncated"`` (N, 1) bool. Finished
fields are reset by TorchRL's partial resets (``"_reset"``), each slot drawing the next
training-split seed of its stream exactly as :class:`~lsrc_env.training.batched_vec.
BatchedCoverageVecEnv` does, so both paths learn from the same fields.

:func:`train_torchrl` runs a :class:`~lsrc_env.training.config.TrainConfig` (``env.mode:
coverage``, ``algo: ppo``) with TorchRL's pieces: a ``Collector`` of ``n_envs × ppo.n_steps``
frames a batch, ``GAE``, ``ClipPPOLoss`` (the clipped surrogate, value loss 0.5 × MSE,
advantages normalised per minibatch, gradients clipped to 0.5: SB3's PPO defaults), the
``pretrain`` warm start from the same expert data as ``train.py``'s (the policy's mean fitted
to the expert's commands, its value to the returns, its log std then set), and the same
validation evaluation (``eval.csv``, ``eval_baselines.json``: deterministic policy, fixed
validation fields, on the single env). It writes ``progress.csv`` (per batch: frames,
wall time, frames/s, the finished training episodes' mean return), ``config.yaml`` (the
training config), ``backend.json``, ``final_policy.pt`` (the actor's and critic's state
dicts, the observation size and the net), ``final_policy.env.yaml`` (the env it learned in),
``checkpoints/policy_<N>_steps.pt`` (and its ``.env.yaml``) every ``checkpoint.every_steps``
and ``learning_curve.png``. The same call runs on ``device="cuda"`` unchanged.
:class:`TorchRLModel` reads ``final_policy.pt`` back for ``lsrc evaluate --policy
final_policy.pt`` (deterministic: the actor's mean).
"""

from __future__ import annotations

import csv
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from lsrc_env.batched import TorchScoutCoverage
from lsrc_env.training.seeds import SlotSeeds, Split
from lsrc_env.training.torchrl_policy import (
    POLICY_KEYS,
    GaussianActor,
    TorchRLModel,
    _mlp,
    read_policy_file,
)

__all__ = ["GaussianActor", "ScoutCoverageTorchRLEnv", "TorchRLModel", "TorchRLPPO",
           "train_torchrl"]

PROGRESS_FIELDS = ("frames", "wall_s", "frames_per_s", "episodes", "mean_train_return")

#: What a policy file must hold to be trained on (:meth:`TorchRLPPO.save` writes them).
RESUME_KEYS = (*POLICY_KEYS, "critic", "optimizer", "frames")


class ScoutCoverageTorchRLEnv(EnvBase):
    """N coverage fields on the torch engine as one TorchRL env (module docstring).

    Args:
        num_envs: N, >= 1.
        env_cfg: the env config of every field (an EnvConfig, name, path or dict).
        split, run_seed: where the episode seeds come from (slot i: stream i).
        device: where the engine and the tensors live (``"cpu"``, ``"cuda"``).
        dtype: the map side's float type (``torch.float32`` default: the GPU's; float64 is
            the numpy engine's to 1e-10).
        press: the engine's ``press`` (``"auto"``: host kernel on the CPU, tensors on a GPU).
    """

    def __init__(self, num_envs: int, env_cfg: Any = None, *, split: Split | int = Split.TRAIN,
                 run_seed: int = 0, device: Any = "cpu", dtype: Any = torch.float32,
                 press: str = "auto") -> None:
        self.engine = TorchScoutCoverage(num_envs, config=env_cfg, device=device, dtype=dtype,
                                         press=press)
        n = self.engine.num_fields
        super().__init__(device=self.engine.device, batch_size=torch.Size([n]))
        self.slot_seeds = SlotSeeds(split, run_seed, n)
        dev = self.device
        self.observation_spec = Composite(
            observation=Unbounded(shape=(n, self.engine.obs_size), dtype=torch.float32,
                                  device=dev), shape=(n,), device=dev)
        self.action_spec = Bounded(-1.0, 1.0, shape=(n, 2), dtype=torch.float32, device=dev)
        self.reward_spec = Unbounded(shape=(n, 1), dtype=torch.float32, device=dev)
        flag = Categorical(2, shape=(n, 1), dtype=torch.bool, device=dev)
        self.done_spec = Composite(done=flag.clone(), terminated=flag.clone(),
                                   truncated=flag.clone(), shape=(n,), device=dev)

    @property
    def last_seed(self) -> list[int | None]:
        """Each slot's current episode seed."""
        return self.slot_seeds.last

    def _flags(self, term: torch.Tensor, trunc: torch.Tensor) -> dict[str, torch.Tensor]:
        return {"done": (term | trunc)[:, None], "terminated": term[:, None],
                "truncated": trunc[:, None]}

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDict:
        n = self.engine.num_fields
        mask = np.ones(n, dtype=bool)
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(n).cpu().numpy().astype(bool)
        if not self.engine._reset_done.all():
            mask[:] = True  # the first reset starts every field
        slots = np.flatnonzero(mask).tolist()
        self.engine.reset_fields(np.asarray(slots), self.slot_seeds.next(slots))
        no = torch.zeros(n, dtype=torch.bool, device=self.device)
        return TensorDict({"observation": self.engine.observations.clone(),
                           **self._flags(no, no)}, batch_size=(n,), device=self.device)

    def _step(self, tensordict: TensorDictBase) -> TensorDict:
        acts = self.engine.check_actions(tensordict.get("action").clamp(-1.0, 1.0))
        obs, rewards, term, trunc, _ = self.engine.step_checked(acts)
        return TensorDict({"observation": obs.clone(),
                           "reward": rewards.to(torch.float32)[:, None],
                           **self._flags(term, trunc)},
                          batch_size=(self.engine.num_fields,), device=self.device)

    def _set_seed(self, seed: int | None) -> None:
        """Re-key every slot's stream at ``seed`` (as SB3's ``VecEnv.seed``)."""
        if seed is not None:
            for i in range(self.engine.num_fields):
                self.slot_seeds.rekey(i, seed)


def build_modules(n_obs: int, net_arch: list[int], activation: str, device: Any):
    """``(actor, critic, raw_actor)``: a ``ProbabilisticActor`` (independent normal, log prob
    returned), a ``ValueOperator`` and the :class:`GaussianActor` inside the actor."""
    from torchrl.modules import IndependentNormal, ProbabilisticActor, ValueOperator

    raw = GaussianActor(n_obs, net_arch, activation).to(device)
    actor = ProbabilisticActor(
        TensorDictModule(raw, in_keys=["observation"], out_keys=["loc", "scale"]),
        in_keys=["loc", "scale"], distribution_class=IndependentNormal,
        return_log_prob=True, spec=Bounded(-1.0, 1.0, shape=(2,), device=device))
    critic = ValueOperator(_mlp(n_obs, 1, net_arch, activation).to(device),
                           in_keys=["observation"])
    return actor, critic, raw


def _warm_start(cfg, raw: GaussianActor, critic, device, progress: bool) -> dict:
    """The ``pretrain`` section on the TorchRL modules: the expert data of ``train.py``'s
    warm start (:func:`~lsrc_env.training.imitation.coverage_expert_data`), the mean fitted
    to its commands and the value to its returns
    (:func:`~lsrc_env.training.imitation.fit_clone`), then the log std set."""
    from lsrc_env.training.imitation import coverage_expert_data, fit_clone, pretrain_report

    pre = cfg.pretrain
    t0 = time.perf_counter()
    episodes: list[dict] = []
    obs, act, ret = coverage_expert_data(cfg, progress, episodes)
    t1 = time.perf_counter()
    losses = fit_clone(raw.mean, lambda o: critic.module(o).squeeze(-1),
                       list(raw.mean.parameters()) + list(critic.parameters()),
                       torch.as_tensor(obs, device=device), torch.as_tensor(act, device=device),
                       torch.as_tensor(ret, device=device), pre.epochs, pre.learning_rate,
                       seed=cfg.seed, progress=progress)
    with torch.no_grad():
        raw.log_std.fill_(pre.log_std)
    return pretrain_report(pre.expert, obs, ret, episodes, t1 - t0, time.perf_counter() - t1,
                           losses)


class TorchRLPPO:
    """PPO on :class:`ScoutCoverageTorchRLEnv` with TorchRL's collector, GAE and clipped loss,
    configured by a :class:`~lsrc_env.training.config.TrainConfig` (its ``n_envs``,
    ``policy``, ``ppo``; ``seed`` for the init and the training fields).

    Attributes:
        env, actor, critic, raw: the env and the modules (``raw``: the :class:`GaussianActor`).
        frames: env steps collected so far.

    Raises:
        ConfigError: a config this path does not run (another mode or algorithm), naming it.
    """

    def __init__(self, cfg, device: Any = "cpu") -> None:
        from torchrl.collectors import Collector
        from torchrl.objectives import ClipPPOLoss
        from torchrl.objectives.value import GAE

        from lsrc_env.config import ConfigError
        from lsrc_env.training.config import env_config

        if cfg.env.mode != "coverage" or cfg.algo != "ppo":
            raise ConfigError(f"the torchrl backend runs env.mode: coverage with algo: ppo "
                              f"(got {cfg.env.mode}, {cfg.algo})")
        torch.manual_seed(cfg.seed)
        self.cfg = cfg
        self.env = ScoutCoverageTorchRLEnv(cfg.n_envs, env_config(cfg), run_seed=cfg.seed,
                                           device=device)
        self.device = dev = self.env.device
        self.actor, self.critic, self.raw = build_modules(
            self.env.engine.obs_size, list(cfg.policy.net_arch), cfg.policy.activation, dev)
        p = cfg.ppo
        self.frames_per_batch = cfg.n_envs * p.n_steps
        self._collector = Collector(self.env, self.actor, frames_per_batch=self.frames_per_batch,
                                    total_frames=-1, device=dev,
                                    auto_register_policy_transforms=False)
        self._batches = None
        self._gae = GAE(gamma=p.gamma, lmbda=p.gae_lambda, value_network=self.critic,
                        average_gae=False)
        self._loss = ClipPPOLoss(self.actor, self.critic, clip_epsilon=p.clip_range,
                                 entropy_coeff=p.ent_coef, critic_coeff=0.5,
                                 loss_critic_type="l2", normalize_advantage=True)
        self._opt = torch.optim.Adam(self._loss.parameters(), lr=p.learning_rate, eps=1e-5)
        self._running = torch.zeros(cfg.n_envs, device=dev)
        self.frames = 0

    def step(self) -> list[float]:
        """Collect one batch (``n_envs × ppo.n_steps`` frames) and update on it
        (``ppo.n_epochs`` passes of ``ppo.batch_size`` minibatches). Returns the returns of
        the training episodes that ended in the batch."""
        if self._batches is None:
            self._batches = iter(self._collector)
        data = next(self._batches)  # (N, T)
        rew = data["next", "reward"][..., 0]
        done = data["next", "done"][..., 0]
        finished: list[float] = []
        for t in range(rew.shape[1]):
            self._running += rew[:, t]
            if bool(done[:, t].any()):
                finished += self._running[done[:, t]].tolist()
                self._running[done[:, t]] = 0.0
        with torch.no_grad():
            self._gae(data)
        flat = data.reshape(-1)
        p, dev = self.cfg.ppo, self.device
        for _ in range(p.n_epochs):
            order = torch.randperm(flat.shape[0], device=dev)
            for k in range(0, flat.shape[0], p.batch_size):
                parts = self._loss(flat[order[k:k + p.batch_size]])
                total = parts["loss_objective"] + parts["loss_critic"] + parts.get(
                    "loss_entropy", torch.zeros((), device=dev))
                self._opt.zero_grad()
                total.backward()
                nn.utils.clip_grad_norm_(self._loss.parameters(), 0.5)
                self._opt.step()
        self._collector.update_policy_weights_()
        self.frames += self.frames_per_batch
        return finished

    def save(self, path: Path) -> None:
        """The actor's, critic's and optimizer's state dicts, the observation size, the net
        and the frames so far (what :meth:`resume` reads), written under a temporary name
        and renamed."""
        path = Path(path)
        tmp = path.with_name(f".{path.name}.tmp")
        torch.save({"actor": self.raw.state_dict(), "critic": self.critic.state_dict(),
                    "optimizer": self._opt.state_dict(),
                    "n_obs": self.env.engine.obs_size,
                    "net_arch": list(self.cfg.policy.net_arch),
                    "activation": self.cfg.policy.activation, "frames": self.frames}, tmp)
        tmp.replace(path)

    def resume(self, path: Path) -> None:
        """Continue from a policy file of :meth:`save` (a checkpoint or ``final_policy.pt``):
        its actor, critic and optimizer states and its frame count; the training fields
        after it are new ones of the train split (every slot's stream re-keyed at run seed
        ``seed + frames``, as ``train.py --resume`` re-seeds SB3's envs), and so is the
        sampling noise (``torch.manual_seed(seed + frames)``).

        Raises:
            FileNotFoundError: no such file.
            ConfigError: a file that is not such a policy file, or one of another net or
                observation size than this config's (naming the key and both values).
        """
        from lsrc_env.config import ConfigError

        try:
            state = read_policy_file(path, RESUME_KEYS, "a resumable policy file",
                                     map_location=self.device)
        except ValueError as err:
            raise ConfigError(f"--resume {err}") from None
        mine = {"n_obs": self.env.engine.obs_size, "net_arch": list(self.cfg.policy.net_arch),
                "activation": self.cfg.policy.activation}
        for key, want in mine.items():
            got = state[key] if key != "net_arch" else list(state[key])
            if got != want:
                raise ConfigError(f"--resume {path}: its {key} is {got!r}, the config's "
                                  f"{want!r} ({'policy.' + key if key != 'n_obs' else 'the env'})")
        self.raw.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self._opt.load_state_dict(state["optimizer"])
        self.frames = int(state["frames"])
        torch.manual_seed(self.cfg.seed + self.frames)
        self.env.set_seed(self.cfg.seed + self.frames)
        self._collector.update_policy_weights_()
        self._collector.reset()  # the fields of the new streams, from their start
        self._running.zero_()

    def close(self) -> None:
        self._collector.shutdown()


def train_torchrl(cfg, device: Any = "cpu", progress: bool = True,
                  resume: Path | None = None) -> Path:
    """Train ``cfg`` (coverage mode, PPO) with TorchRL on the torch engine (module docstring);
    returns the path of ``final_policy.pt``.

    ``resume``: a policy file of an earlier run (``checkpoints/policy_<N>_steps.pt`` or
    ``final_policy.pt``, :meth:`TorchRLPPO.resume`) to train on from, to
    ``cfg.total_timesteps`` frames in all: no warm start; ``progress.csv`` and ``eval.csv``
    in ``cfg.out_dir`` are continued (a validation row at the resume point first).

    Raises:
        ConfigError: a config this path does not run (another mode or algorithm), or a
            ``resume`` file it cannot continue, naming it.
        FileNotFoundError: ``resume`` does not exist.
    """
    import yaml
    from tqdm.auto import tqdm

    from lsrc_env.agents.policies import ModelPolicy
    from lsrc_env.fileio import atomic_write_text, check_outputs
    from lsrc_env.training.callbacks import ValidationLog
    from lsrc_env.training.config import env_config
    from lsrc_env.training.plots import plot_learning_curve
    from lsrc_env.training.policies import model_env_path
    from lsrc_env.training.seeds import episode_seeds
    from lsrc_env.views.gymnasium import ScoutCoverageEnv

    t0 = time.perf_counter()
    out = Path(cfg.out_dir)
    final = out / "final_policy.pt"
    if resume is not None and not Path(resume).is_file():
        raise FileNotFoundError(2, "no such checkpoint", str(resume))
    trainer = TorchRLPPO(cfg, device)  # a config it cannot run fails before any output
    if resume is not None:
        trainer.resume(Path(resume))
    check_outputs([out / "progress.csv", out / "eval.csv", final, out / "learning_curve.png",
                   out / "final_policy.env.yaml", out / "backend.json"],
                  [p for p in (resume,) if p is not None])
    out.mkdir(parents=True, exist_ok=True)
    # the training config as train.py writes it (lsrc evaluate reads it beside the model)
    atomic_write_text(out / "config.yaml", yaml.safe_dump(cfg.model_dump(), sort_keys=False))
    atomic_write_text(out / "backend.json", json.dumps(
        {"backend": "torchrl", "device": str(trainer.device)}, indent=2) + "\n")
    dev = trainer.device
    env_yaml = yaml.safe_dump(env_config(cfg).model_dump(mode="json"), sort_keys=False)
    if cfg.pretrain.expert != "none" and resume is None:
        report = _warm_start(cfg, trainer.raw, trainer.critic, dev, progress)
        atomic_write_text(out / "pretrain.json", json.dumps(report, indent=2) + "\n")
    # the validation files of train.py (its fields, its baselines), on the single env
    log = ValidationLog(ScoutCoverageEnv(config=env_config(cfg)),
                        episode_seeds(Split.VALIDATION, cfg.eval.episodes, cfg.seed),
                        out / "eval.csv", out / "eval_baselines.json")
    log.write_baselines()
    if resume is None:
        log.csv_path.unlink(missing_ok=True)  # this run's rows only (a resumed run continues)
    policy = ModelPolicy(TorchRLModel(trainer.raw))

    def save_policy(path: Path) -> None:
        # the environment the policy learned in, beside it (as train.py's NAME.env.yaml)
        atomic_write_text(model_env_path(path), env_yaml)
        trainer.save(path)

    start = trainer.frames
    batches = max(math.ceil((cfg.total_timesteps - start) / trainer.frames_per_batch), 0)
    progress_csv = out / "progress.csv"
    continued = resume is not None and progress_csv.is_file()
    with progress_csv.open("a" if continued else "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=PROGRESS_FIELDS)
        if not continued:
            w.writeheader()
        log.append(trainer.frames, time.perf_counter() - t0, policy)
        next_eval = start + cfg.eval.every_steps
        next_ckpt = start + cfg.checkpoint.every_steps
        bar = tqdm(total=batches * trainer.frames_per_batch, unit="step", desc="torchrl ppo",
                   disable=not progress)
        try:
            for b in range(batches):
                t_batch = time.perf_counter()
                finished = trainer.step()
                now = time.perf_counter()
                w.writerow({"frames": trainer.frames, "wall_s": now - t0,
                            "frames_per_s": trainer.frames_per_batch / (now - t_batch),
                            "episodes": len(finished),
                            "mean_train_return": (sum(finished) / len(finished)
                                                  if finished else float("nan"))})
                fh.flush()
                bar.update(trainer.frames_per_batch)
                if trainer.frames >= next_eval or b + 1 == batches:
                    log.append(trainer.frames, time.perf_counter() - t0, policy)
                    next_eval = trainer.frames + cfg.eval.every_steps
                if trainer.frames >= next_ckpt:  # a long run keeps its policies on the way
                    (out / "checkpoints").mkdir(exist_ok=True)
                    save_policy(out / "checkpoints" / f"policy_{trainer.frames}_steps.pt")
                    next_ckpt = trainer.frames + cfg.checkpoint.every_steps
        finally:
            bar.close()
            trainer.close()
    save_policy(final)
    plot_learning_curve(out, out / "learning_curve.png")
    print(f"torchrl ppo: {trainer.frames} steps ({cfg.n_envs} envs on {dev}, seed {cfg.seed}) "
          f"in {time.perf_counter() - t0:.0f} s -> {final}")
    return final
