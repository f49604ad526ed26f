"""Confidence intervals shared by the planner benchmark and the scout evaluation.

- :func:`wilson_interval`: a binomial rate (success rates); stays in [0, 1] and does not
  collapse at 0/n or n/n.
- :func:`t_interval`: Student-t interval of a mean over episodes or seeds.
- :func:`iqm` and :func:`stratified_bootstrap`: the aggregate estimators of Agarwal et al.
  (2021, "Deep RL at the edge of the statistical precipice", the ``rliable`` library):
  the interquartile mean (25 % trimmed mean) of scores pooled over runs and the
  percentile interval of a stratified bootstrap, here resampling the fields within each
  run (the runs are the strata). Written here rather than taken from ``rliable``: its only
  wheel (1.0.8) pins ``arch==5.3.0``, which has no wheel for Python 3.11, and its newer
  release (1.2.0) is a source distribution only, which the wheel-only lock does not take
  (see pyproject.toml). The estimators are the ones of ``rliable.metrics.aggregate_iqm``
  (``scipy.stats.trim_mean(x, 0.25)`` of the flattened scores) and of
  ``rliable.library.get_interval_estimates`` (``StratifiedBootstrap``, percentile method).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
from scipy import stats

__all__ = ["iqm", "stratified_bootstrap", "t_interval", "wilson_interval"]


#: Bootstrap resamples of :func:`stratified_bootstrap` (``rliable`` defaults to 50,000; at
#: 10,000 the 95 % bounds move by about 0.005 between generator seeds on 3 x 60 binary
#: outcomes).
BOOTSTRAP_REPS = 10_000
#: Resampled values held at once (the resamples are drawn in chunks of this many values).
_CHUNK_VALUES = 4_000_000


def _check_confidence(confidence: float) -> float:
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    return 0.5 + 0.5 * confidence


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial rate.

    Args:
        successes: k, 0 <= k <= n.
        n: trials, >= 0.
        confidence: coverage, in (0, 1).

    Returns:
        ``(lo, hi)`` within [0, 1]; ``(nan, nan)`` for n = 0.

    Raises:
        ValueError: k or n out of range.
    """
    if not (isinstance(n, int | np.integer) and isinstance(successes, int | np.integer)
            and 0 <= successes <= n):
        raise ValueError(f"need integers 0 <= successes <= n, got successes={successes!r}, "
                         f"n={n!r}")
    z = stats.norm.ppf(_check_confidence(confidence))
    if n == 0:
        return math.nan, math.nan
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    # At 0/n and n/n the outer end is exactly 0 or 1 (rounding would put it beside p).
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return float(lo), float(hi)


def t_interval(values: Iterable[float], confidence: float = 0.95
               ) -> tuple[float, float, float, int]:
    """Student-t interval of a mean over the finite values (NaNs are skipped).

    Returns:
        ``(mean, lo, hi, n)``; mean NaN for n = 0, lo = hi = NaN for n < 2.
    """
    q = _check_confidence(confidence)
    x = np.asarray(list(values), dtype=float)
    x = x[np.isfinite(x)]
    n = int(x.size)
    if n == 0:
        return math.nan, math.nan, math.nan, 0
    mean = float(x.mean())
    if n < 2:
        return mean, math.nan, math.nan, n
    half = float(stats.t.ppf(q, n - 1) * x.std(ddof=1) / math.sqrt(n))
    return mean, mean - half, mean + half, n


def _trimmed_rows(x: np.ndarray, proportion: float = 0.25) -> np.ndarray:
    """``scipy.stats.trim_mean(x, proportion, axis=1)``: per row, the mean after cutting
    ``int(proportion * n)`` values from each end."""
    n = x.shape[1]
    cut = int(proportion * n)
    if cut:  # the middle n - 2 cut values, unordered, between the two cut points
        x = np.partition(x, (cut, n - cut - 1), axis=1)
    return x[:, cut:n - cut].mean(axis=1)


def iqm(values: Iterable[float]) -> float:
    """Interquartile mean of the finite values (NaNs are skipped): the mean of the middle
    50 % after cutting ``int(0.25 n)`` values from each end, as ``scipy.stats.trim_mean(x,
    0.25)`` and ``rliable.metrics.aggregate_iqm`` compute it. NaN for no values.

    Of 0/1 outcomes (a success rate) the IQM is ``clip(2 p - 0.5, 0, 1)`` of their mean
    ``p`` up to rounding: it is 1 from p = 0.75 on and 0 up to p = 0.25.
    """
    x = np.asarray(list(values), dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan
    return float(_trimmed_rows(x[None, :])[0])


#: Statistics :func:`stratified_bootstrap` computes, each over the pooled values of every
#: resample (rows of a (reps, n) array).
STATISTICS = {"iqm": _trimmed_rows, "mean": lambda x: x.mean(axis=1)}


def stratified_bootstrap(strata: Iterable[Iterable[float]], statistic: str = "iqm",
                         confidence: float = 0.95, reps: int = BOOTSTRAP_REPS,
                         seed: int = 0) -> tuple[float, float, float, int]:
    """A statistic of values pooled over strata, with a stratified-bootstrap interval.

    Each resample draws, within every stratum (here: the fields of one trained run), as
    many values as it holds, with replacement, and pools them; the interval is the
    percentile interval of the statistic over ``reps`` resamples (``rliable``'s
    ``StratifiedBootstrap`` with its default percentile method, strata in place of tasks).

    Args:
        strata: one sequence of values per stratum (NaNs are skipped; an empty stratum
            is left out).
        statistic: ``"iqm"`` (:func:`iqm`) or ``"mean"``.
        confidence: coverage, in (0, 1).
        reps: bootstrap resamples (>= 1).
        seed: the generator's seed: the same call gives the same interval.

    Returns:
        ``(estimate, lo, hi, n)``: the statistic of all pooled values, the interval's
        bounds and the number of values; NaNs for n = 0 (and for the bounds when every
        stratum holds one value: nothing to resample).
    """
    q = _check_confidence(confidence)
    if statistic not in STATISTICS:
        raise ValueError(f"statistic must be one of {', '.join(STATISTICS)}, got "
                         f"{statistic!r}")
    if isinstance(reps, bool) or not isinstance(reps, int | np.integer) or reps < 1:
        raise ValueError(f"reps must be an integer >= 1, got {reps!r}")
    groups = [np.asarray(list(g), dtype=float) for g in strata]
    groups = [g[np.isfinite(g)] for g in groups]
    groups = [g for g in groups if g.size]
    n = int(sum(g.size for g in groups))
    if n == 0:
        return math.nan, math.nan, math.nan, 0
    stat = STATISTICS[statistic]
    estimate = float(stat(np.concatenate(groups)[None, :])[0])
    if all(g.size == 1 for g in groups):
        return estimate, math.nan, math.nan, n
    rng = np.random.default_rng(seed)
    chunk = max(1, _CHUNK_VALUES // n)
    draws = []
    for start in range(0, reps, chunk):
        k = min(chunk, reps - start)
        pooled = np.concatenate([g[rng.integers(0, g.size, (k, g.size))] for g in groups],
                                axis=1)
        draws.append(stat(pooled))
    lo, hi = np.percentile(np.concatenate(draws), [100 * (1 - q), 100 * q])
    return estimate, float(lo), float(hi), n
