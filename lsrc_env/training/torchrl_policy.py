"""The policy file of ``train.py --backend torchrl`` (``final_policy.pt``): the actor's net
(:class:`GaussianActor`) and :class:`TorchRLModel`, which reads the file back with the SB3
``predict`` interface for :class:`~lsrc_env.agents.policies.ModelPolicy` and ``lsrc
evaluate``. Only torch: no TorchRL and no training code is imported."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch import nn

__all__ = ["GaussianActor", "TorchRLModel", "read_policy_file"]

#: What every policy file of the TorchRL backend holds (:func:`read_policy_file`).
POLICY_KEYS = ("actor", "n_obs", "net_arch", "activation")


def read_policy_file(path: str | Path, keys: tuple[str, ...] = POLICY_KEYS,
                     what: str = "a policy file", map_location="cpu") -> dict:
    """The dict of a policy file of ``train.py --backend torchrl``, loaded with
    ``weights_only=True`` onto ``map_location``, checked to hold ``keys``.

    Raises:
        FileNotFoundError: no such file. ValueError: not a torch file, or one without
            ``keys`` (``"{path}: not {what} of train.py --backend torchrl (missing ...)"``).
    """
    import pickle

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(2, "no such model file", str(path))
    try:
        saved = torch.load(path, map_location=map_location, weights_only=True)
    except (RuntimeError, pickle.UnpicklingError, EOFError, ValueError) as err:
        raise ValueError(f"{path}: not a torch file ({type(err).__name__}: "
                         f"{str(err)[:200]})") from None
    missing = [k for k in keys if not isinstance(saved, dict) or k not in saved]
    if missing:
        raise ValueError(f"{path}: not {what} of train.py --backend torchrl "
                         f"(missing {', '.join(missing)})")
    return saved


class GaussianActor(nn.Module):
    """The policy net: an MLP from the observation to the action mean, and a
    state-independent log std (SB3's ``MlpPolicy`` layout). ``forward`` gives ``(loc,
    scale)``."""

    def __init__(self, n_obs: int, net_arch: list[int], activation: str = "tanh",
                 log_std: float = 0.0) -> None:
        super().__init__()
        self.mean = _mlp(n_obs, 2, net_arch, activation)
        self.log_std = nn.Parameter(torch.full((2,), float(log_std)))

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        loc = self.mean(obs)
        return loc, self.log_std.exp().expand_as(loc)


def _mlp(n_in: int, n_out: int, net_arch: list[int], activation: str) -> nn.Sequential:
    act = {"tanh": nn.Tanh, "relu": nn.ReLU}[activation]
    layers: list[nn.Module] = []
    for width in net_arch:
        layers += [nn.Linear(n_in, width), act()]
        n_in = width
    layers.append(nn.Linear(n_in, n_out))
    return nn.Sequential(*layers)


class TorchRLModel:
    """A :class:`GaussianActor` (a policy file of the TorchRL backend, ``final_policy.pt``,
    or the actor being trained) with the SB3 ``predict`` interface, so
    :class:`~lsrc_env.agents.policies.ModelPolicy` and ``lsrc evaluate`` act with it: the
    deterministic action is the actor's mean, clipped to [-1, 1]."""

    def __init__(self, actor: GaussianActor) -> None:
        self.actor = actor

    @classmethod
    def load(cls, path: str | Path) -> TorchRLModel:
        """Read ``path`` on the CPU.

        Raises:
            FileNotFoundError: no such file. ValueError: not a policy file of the TorchRL
                backend (naming the file and what is missing).
        """
        path = Path(path)
        saved = read_policy_file(path)
        actor = GaussianActor(int(saved["n_obs"]), list(saved["net_arch"]),
                              str(saved["activation"]))
        try:
            actor.load_state_dict(saved["actor"])
        except RuntimeError as err:
            raise ValueError(f"{path}: the actor's weights do not fit its net "
                             f"({str(err)[:200]})") from None
        return cls(actor.eval())

    @property
    def observation_space(self):
        """The Box of observations the actor reads (SB3's attribute, which ``lsrc
        evaluate`` checks against the env's)."""
        from gymnasium import spaces

        return spaces.Box(-np.inf, np.inf, (self.actor.mean[0].in_features,), np.float32)

    def predict(self, obs, deterministic: bool = True):
        """``(action, None)`` for one observation (n_obs,) or a batch (B, n_obs); the mean
        (``deterministic``) or a sample of the Gaussian, clipped to [-1, 1]."""
        device = self.actor.log_std.device  # a training actor may be on a GPU
        o = torch.as_tensor(np.asarray(obs, dtype=np.float32), device=device)
        with torch.no_grad():
            loc, scale = self.actor(o)
            a = loc if deterministic else torch.normal(loc, scale)
        return np.clip(a.cpu().numpy(), -1.0, 1.0), None
