"""Imitation warm start for scout training (``pretrain`` of the training config).

:func:`collect_coverage_expert` runs the boustrophedon walk (the coverage scout's teacher) on
ScoutCoverage-v0 episodes of the training split. :func:`collect_expert` runs an expert scout
(the route leader) as the learner of a :class:`~lsrc_env.training.adapter.ScoutRoleVecEnv`
and records its observations, actions and the discounted returns of the learner's (team)
reward; :func:`pretrain_policy` fits a PPO policy's mean action to the expert's by least
squares and its value to the returns, then sets the action log std. PPO then trains on from
there in the same loop, so the learned scout starts where the expert is and is kept only if
the reward agrees.
"""

from __future__ import annotations

import math

import numpy as np
from tqdm.auto import tqdm

__all__ = ["collect_coverage_expert", "collect_expert", "coverage_expert_data", "fit_clone",
           "make_expert", "pretrain_policy", "pretrain_report"]

#: The experts of each training mode (``pretrain.expert``).
COVERAGE_EXPERTS = ("boustrophedon",)
COOPERATIVE_EXPERTS = ("route_leader",)


def make_expert(name: str, env):
    """The expert scout ``name`` for the learner of a reset ``env`` (a scout_rover_v0)."""
    if name not in COOPERATIVE_EXPERTS:
        raise ValueError(f"unknown expert {name!r}; experts: {', '.join(COOPERATIVE_EXPERTS)}")
    from lsrc_env.agents.route_leader import RouteLeaderScout

    core = env.core
    xmin, xmax, ymin, ymax = core.episode.field.extent
    return RouteLeaderScout(env.observation_layout(core.scout_names[0]),
                            math.hypot(xmax - xmin, ymax - ymin))


def collect_expert(venv, expert: str, n_steps: int, gamma: float, progress: bool = True,
                   episodes: list | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Run ``expert`` as the learner of every copy of ``venv`` for about ``n_steps`` env
    steps in all. ``episodes``, if given, gets a dict per finished episode: its undiscounted
    ``return`` and, from the last step's info, ``rover_success``/``rover_stuck`` where the
    env reports them (``rover_agent: drive_after``): the expert's own results, the line the
    learning curves start from.

    Returns:
        ``(obs (N, n_obs) float32, actions (N, 2) float32, returns (N,) float32)``: the
        discounted return (``gamma``) of the learner's reward from each step to the end of
        its episode (an episode cut off by the end of collection is summed to its cut).
    """
    n = venv.num_envs
    obs = venv.reset()
    experts = [make_expert(expert, venv.envs[i]) for i in range(n)]
    rows = max(1, int(math.ceil(n_steps / n)))
    O = np.empty((rows, n, obs.shape[1]), dtype=np.float32)
    A = np.empty((rows, n, 2), dtype=np.float32)
    R = np.empty((rows, n), dtype=np.float64)
    D = np.empty((rows, n), dtype=bool)
    running = np.zeros(n)
    for t in tqdm(range(rows), desc=f"expert ({expert})", unit="step", disable=not progress):
        act = np.stack([experts[i].act(obs[i]) for i in range(n)]).astype(np.float32)
        O[t], A[t] = obs, act
        obs, rew, done, infos = venv.step(act)
        R[t], D[t] = rew, done
        running += rew
        for i in np.flatnonzero(done):
            experts[i] = make_expert(expert, venv.envs[i])  # the copy was reset
            if episodes is not None:
                episodes.append({"return": float(running[i]), **{
                    k: float(infos[i][k]) for k in ("rover_success", "rover_stuck")
                    if k in infos[i]}})
            running[i] = 0.0
    G = np.zeros((rows, n))
    acc = np.zeros(n)
    for t in range(rows - 1, -1, -1):
        acc = R[t] + gamma * acc * ~D[t]
        G[t] = acc
    return O.reshape(-1, O.shape[2]), A.reshape(-1, 2), G.reshape(-1).astype(np.float32)


def _discounted(rewards: np.ndarray, gamma: float) -> np.ndarray:
    out = np.empty(len(rewards))
    acc = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        acc = rewards[t] + gamma * acc
        out[t] = acc
    return out


def collect_coverage_expert(envs: list, expert: str, n_steps: int, gamma: float,
                            progress: bool = True, episodes: list | None = None,
                            noise: float = 0.0, seed: int = 0
                            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Run ``expert`` (``"boustrophedon"``: the 1 m zig-zag over the field inset by 0.25 m,
    :class:`~lsrc_env.agents.policies.BoustrophedonPolicy`) for whole episodes of the
    ScoutCoverage-v0 ``envs`` (each a :class:`~lsrc_env.training.seeds.SplitSeeds`, its
    episodes the next of its stream), one env after another, until at least ``n_steps``
    steps are recorded. The expert reads what the scout reads: its observation and its
    estimated maps (for the field's extent). ``episodes``, if given, gets
    ``{"return": ...}`` (undiscounted) per episode: the learning curve's start line.

    ``noise`` > 0 (DART, Laskey et al. 2017): the env is stepped with the expert's command
    plus N(0, noise²) per component (clipped to [-1, 1]), while the recorded label stays the
    expert's own command, so the data holds the expert's corrections from off its path; a
    clone fitted to the expert's own path alone drifts between its lanes. ``seed`` seeds the
    noise. The returns are then those of the noisy walk.

    Returns:
        ``(obs (N, n_obs) float32, actions (N, 2) float32, returns (N,) float32)``, whole
        episodes only, so every return is the discounted sum to the episode's end.

    Raises:
        ValueError: an unknown ``expert``, or no envs.
    """
    if expert not in COVERAGE_EXPERTS:
        raise ValueError(f"unknown coverage expert {expert!r}; experts: "
                         f"{', '.join(COVERAGE_EXPERTS)}")
    if not envs:
        raise ValueError("collect_coverage_expert needs at least one env")
    from lsrc_env.agents.policies import BoustrophedonPolicy

    if not noise >= 0.0:
        raise ValueError(f"noise must be >= 0, got {noise}")
    policy = BoustrophedonPolicy()
    rng = np.random.default_rng(seed)
    O: list[np.ndarray] = []
    A: list[np.ndarray] = []
    G: list[np.ndarray] = []
    done_steps, k = 0, 0
    with tqdm(total=n_steps, desc=f"expert ({expert})", unit="step",
              disable=not progress) as bar:
        while done_steps < n_steps:
            env = envs[k % len(envs)]
            k += 1
            core = env.unwrapped.core
            obs, _ = env.reset()
            scout = core.scout_names[0]
            policy.reset(core.episode_context(scout, env.last_seed))
            o, a, r = [], [], []
            done = False
            while not done:
                act = np.asarray(policy.act(obs, core.estimated_maps(scout)), dtype=np.float32)
                o.append(np.asarray(obs, dtype=np.float32))
                a.append(act)
                if noise > 0.0:
                    act = np.clip(act + rng.normal(0.0, noise, 2), -1.0, 1.0).astype(np.float32)
                obs, reward, term, trunc, _ = env.step(act)
                r.append(float(reward))
                done = term or trunc
            O.append(np.stack(o))
            A.append(np.stack(a))
            G.append(_discounted(np.asarray(r), gamma))
            if episodes is not None:
                episodes.append({"return": float(sum(r))})
            done_steps += len(r)
            bar.update(len(r))
    return (np.concatenate(O), np.concatenate(A),
            np.concatenate(G).astype(np.float32))


def coverage_expert_data(cfg, progress: bool = True, episodes: list | None = None
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ``pretrain`` expert data of a coverage-mode training config ``cfg``: whole
    episodes of :func:`collect_coverage_expert` on ScoutCoverage-v0 copies of the training
    split, the streams of the first (at most 8) slots of the training venv (the engine's
    fields carry no per-field estimated-map objects for the expert to read), with the
    config's noise, the run seed seeding it. Both backends of ``train.py`` warm-start from it.
    """
    from lsrc_env.training.config import env_config
    from lsrc_env.training.envs import make_coverage_env
    from lsrc_env.training.seeds import Split

    pre = cfg.pretrain
    ecfg = env_config(cfg)
    copies = [make_coverage_env(ecfg, Split.TRAIN, cfg.seed, i)
              for i in range(min(cfg.n_envs, 8))]
    try:
        return collect_coverage_expert(copies, pre.expert, pre.steps, cfg.ppo.gamma,
                                       progress=progress, episodes=episodes,
                                       noise=pre.noise, seed=cfg.seed)
    finally:
        for env in copies:
            env.close()


def fit_clone(mean_fn, value_fn, params, obs, actions, returns, epochs: int,
              learning_rate: float, batch_size: int = 256, seed: int = 0,
              progress: bool = True) -> dict:
    """Fit a policy's mean action to ``actions`` and its value to ``returns``: Adam on
    ``params``, the loss MSE(mean) + 0.5 MSE(value), minibatches of ``batch_size`` in a
    random order per epoch (numpy's generator seeded by ``seed``).

    Args:
        mean_fn, value_fn: observations (B, n_obs) tensor -> (B, 2) mean / (B,) value.
        params: the parameters to fit (not the log std).
        obs, actions, returns: tensors on the policy's device, (N, n_obs), (N, 2), (N,).

    Returns:
        The last epoch's ``{"action_mse", "value_mse"}``.
    """
    import torch

    opt = torch.optim.Adam(params, lr=learning_rate)
    rng = np.random.default_rng(seed)
    n = len(obs)
    losses: dict = {}
    for _ in tqdm(range(epochs), desc="imitation", unit="epoch", disable=not progress):
        order = rng.permutation(n)
        sa = sv = 0.0
        for k in range(0, n, batch_size):
            idx = torch.as_tensor(order[k:k + batch_size], device=obs.device)
            la = ((mean_fn(obs[idx]) - actions[idx]) ** 2).mean()
            lv = ((value_fn(obs[idx]) - returns[idx]) ** 2).mean()
            opt.zero_grad()
            (la + 0.5 * lv).backward()
            opt.step()
            sa += la.item() * len(idx)
            sv += lv.item() * len(idx)
        losses = {"action_mse": sa / n, "value_mse": sv / n}
    return losses


def pretrain_report(expert: str, obs: np.ndarray, returns: np.ndarray, episodes: list[dict],
                    collect_s: float, fit_s: float, losses: dict) -> dict:
    """What ``pretrain.json`` holds: the expert, its data (steps, the mean discounted return
    of its steps), the times, the fit's last losses, and the expert's own finished episodes
    (training fields: the learning curves' start line), their mean return and, where the
    env reports them, rover success and immobilisation."""
    report = {"expert": expert, "steps": int(len(obs)), "collect_s": collect_s,
              "fit_s": fit_s, **losses,
              "mean_return_of_expert_steps": float(returns.mean()),
              "expert_episodes": len(episodes)}
    for key in ("return", "rover_success", "rover_stuck"):
        values = [e[key] for e in episodes if key in e]
        if values:
            report[f"expert_mean_{key}"] = sum(values) / len(values)
    return report


def pretrain_policy(model, obs: np.ndarray, actions: np.ndarray, returns: np.ndarray,
                    epochs: int, learning_rate: float, log_std: float, batch_size: int = 256,
                    seed: int = 0, progress: bool = True) -> dict:
    """Fit ``model.policy`` (an SB3 ActorCriticPolicy with a Gaussian action head): mean
    action to ``actions`` and value to ``returns`` (:func:`fit_clone`), then set its log std
    to ``log_std``. Returns the last epoch's losses ``{"action_mse", "value_mse"}``.
    """
    import torch

    policy = model.policy
    dev = policy.device

    def mean_fn(o):
        latent_pi, _ = policy.mlp_extractor(policy.extract_features(o))
        return policy.action_net(latent_pi)

    def value_fn(o):
        _, latent_vf = policy.mlp_extractor(policy.extract_features(o))
        return policy.value_net(latent_vf).squeeze(-1)

    params = [p for name, p in policy.named_parameters() if name != "log_std"]
    policy.set_training_mode(True)
    losses = fit_clone(mean_fn, value_fn, params, torch.as_tensor(obs, device=dev),
                       torch.as_tensor(actions, device=dev),
                       torch.as_tensor(returns, device=dev), epochs, learning_rate,
                       batch_size, seed, progress)
    policy.set_training_mode(False)
    with torch.no_grad():
        policy.log_std.fill_(log_std)
    return losses
