"""Imitation warm start for cooperative scout training (``pretrain`` of the training config).

:func:`collect_expert` runs an expert scout (the route leader) as the learner of a
:class:`~lsrc_env.training.adapter.ScoutRoleVecEnv` and records its observations, actions
and the discounted returns of the learner's (team) reward; :func:`pretrain_policy` fits a
PPO policy's mean action to the expert's by least squares and its value to the returns, then
sets the action log std. PPO then trains on from there in the same closed loop, so the
learned scout starts where the expert is and is kept only if the team reward agrees.
"""

from __future__ import annotations

import math

import numpy as np
from tqdm.auto import tqdm

__all__ = ["collect_expert", "make_expert", "pretrain_policy"]


def make_expert(name: str, env):
    """The expert scout ``name`` for the learner of a reset ``env`` (a scout_rover_v0)."""
    if name != "route_leader":
        raise ValueError(f"unknown expert {name!r}; experts: route_leader")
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


def pretrain_policy(model, obs: np.ndarray, actions: np.ndarray, returns: np.ndarray,
                    epochs: int, learning_rate: float, log_std: float, batch_size: int = 256,
                    seed: int = 0, progress: bool = True) -> dict:
    """Fit ``model.policy`` (an SB3 ActorCriticPolicy with a Gaussian action head): mean
    action to ``actions`` and value to ``returns`` (mean squared errors, Adam), then set its
    log std to ``log_std``. Returns the last epoch's losses ``{"action_mse", "value_mse"}``.
    """
    import torch

    policy = model.policy
    dev = policy.device
    o = torch.as_tensor(obs, device=dev)
    a = torch.as_tensor(actions, device=dev)
    g = torch.as_tensor(returns, device=dev)
    params = [p for name, p in policy.named_parameters() if name != "log_std"]
    opt = torch.optim.Adam(params, lr=learning_rate)
    rng = np.random.default_rng(seed)
    losses = {}
    policy.set_training_mode(True)
    for _ in tqdm(range(epochs), desc="imitation", unit="epoch", disable=not progress):
        order = rng.permutation(len(o))
        sa = sv = 0.0
        for k in range(0, len(o), batch_size):
            idx = torch.as_tensor(order[k:k + batch_size], device=dev)
            features = policy.extract_features(o[idx])
            latent_pi, latent_vf = policy.mlp_extractor(features)
            mean = policy.action_net(latent_pi)
            value = policy.value_net(latent_vf).squeeze(-1)
            la = ((mean - a[idx]) ** 2).mean()
            lv = ((value - g[idx]) ** 2).mean()
            opt.zero_grad()
            (la + 0.5 * lv).backward()
            opt.step()
            sa += la.item() * len(idx)
            sv += lv.item() * len(idx)
        losses = {"action_mse": sa / len(o), "value_mse": sv / len(o)}
    policy.set_training_mode(False)
    with torch.no_grad():
        policy.log_std.fill_(log_std)
    return losses
