"""SB3 callbacks of ``train.py``: a tqdm progress bar and validation on fixed seeds
(:class:`ValidationLog`: the validation files, which the TorchRL backend writes too).

SB3's own ``progress_bar=True`` needs ``rich``, which the project does not depend on; the
bar here uses tqdm (a project dependency) and starts at the resumed step count.
"""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from tqdm.auto import tqdm

from lsrc_env.agents.policies import BoustrophedonPolicy, ModelPolicy, RandomPolicy
from lsrc_env.fileio import atomic_write_text
from lsrc_env.training.envs import rollout_return

__all__ = ["SeededEval", "TqdmProgress", "ValidationLog"]

EVAL_FIELDS = ("timesteps", "wall_s", "mean_return", "std_return", "mean_walked_m")


class TqdmProgress(BaseCallback):
    """A progress bar over environment steps from the current count to ``total_timesteps``."""

    def __init__(self, total_timesteps: int, disable: bool = False) -> None:
        super().__init__()
        self.total_timesteps = int(total_timesteps)
        self.disable = disable
        self._bar = None

    def _on_training_start(self) -> None:
        self._bar = tqdm(total=self.total_timesteps, initial=self.model.num_timesteps,
                         unit="step", desc="training", disable=self.disable, smoothing=0.05)

    def _on_step(self) -> bool:
        self._bar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self) -> None:
        self._bar.close()


class ValidationLog:
    """A run's validation files: the deterministic policy on fixed validation seeds.

    Args:
        env: a ScoutCoverage-v0 env (not seed-wrapped: the seeds are passed explicitly).
        seeds: validation-split episode seeds.
        csv_path: the rows ``timesteps, wall_s, mean_return, std_return, mean_walked_m``.
        baselines_path: the boustrophedon and random scouts on the same seeds (JSON), for
            the learning-curve figure.
    """

    def __init__(self, env, seeds: list[int], csv_path: Path, baselines_path: Path) -> None:
        self.env = env
        self.seeds = list(seeds)
        self.csv_path = Path(csv_path)
        self.baselines_path = Path(baselines_path)

    def evaluate(self, policy) -> tuple[np.ndarray, np.ndarray]:
        """``(returns, walked_m)`` of ``policy`` (a ScoutPolicy) on every seed."""
        runs = np.array([rollout_return(self.env, policy, s) for s in self.seeds])
        return runs[:, 0], runs[:, 1]

    def write_baselines(self) -> None:
        """The boustrophedon and random scouts' returns on the seeds (written atomically)."""
        out = {}
        for policy in (BoustrophedonPolicy(), RandomPolicy()):
            ret, walked = self.evaluate(policy)
            out[policy.name] = {"mean_return": float(ret.mean()),
                                "std_return": float(ret.std()),
                                "mean_walked_m": float(walked.mean())}
        atomic_write_text(self.baselines_path, json.dumps(out, indent=2) + "\n")

    def append(self, timesteps: int, wall_s: float, policy) -> dict:
        """Evaluate ``policy`` and append its row (the header first into a new file)."""
        ret, walked = self.evaluate(policy)
        row = dict(zip(EVAL_FIELDS, (int(timesteps), float(wall_s), float(ret.mean()),
                                     float(ret.std()), float(walked.mean()))))
        new = not self.csv_path.exists()
        with self.csv_path.open("a", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=EVAL_FIELDS)
            if new:
                w.writeheader()
            w.writerow(row)
        return row


class SeededEval(BaseCallback):
    """Validation every ``every_steps`` (:class:`ValidationLog`).

    Runs at the start of training (also of a resumed one), every ``every_steps`` environment
    steps and at the end; appends a row to ``csv_path`` (a resumed run continues the file)
    and records ``eval/mean_return`` and ``eval/mean_walked_m`` in the SB3 logger
    (TensorBoard). The baselines are written once to ``baselines_path``.

    Args:
        env: a ScoutCoverage-v0 env (not seed-wrapped: the seeds are passed explicitly).
        seeds: validation-split episode seeds.
        every_steps: environment steps between evaluations.
        csv_path, baselines_path: output files.
    """

    def __init__(self, env, seeds: list[int], every_steps: int, csv_path: Path,
                 baselines_path: Path) -> None:
        super().__init__()
        self.log = ValidationLog(env, seeds, csv_path, baselines_path)
        self.every_steps = int(every_steps)
        self._next = 0
        self._last = _last_logged_step(self.log.csv_path)
        self._t0 = time.perf_counter()

    def _on_training_start(self) -> None:
        if not self.log.baselines_path.exists():
            self.log.write_baselines()
        self._run()

    def _run(self) -> None:
        self._next = self.num_timesteps + self.every_steps
        if self.num_timesteps == self._last:
            return  # a resumed run starts where the last row already is
        self._last = self.num_timesteps
        row = self.log.append(self.num_timesteps, time.perf_counter() - self._t0,
                              ModelPolicy(self.model))
        self.logger.record("eval/mean_return", row["mean_return"])
        self.logger.record("eval/mean_walked_m", row["mean_walked_m"])

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next:
            self._run()
        return True

    def _on_training_end(self) -> None:
        self._run()


def _last_logged_step(path: Path) -> int | None:
    """The ``timesteps`` of the last row of an eval CSV (None if there is none)."""
    if not path.exists():
        return None
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    return int(rows[-1]["timesteps"]) if rows else None
