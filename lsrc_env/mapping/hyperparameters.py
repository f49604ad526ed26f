"""GP hyperparameters by maximum marginal likelihood, and a cross-validated check of them.

The paper fixes l = 0.5 m, C = 5, n = 0.2 (SPEC §4), "set based on the environmental priors or
optimized to minimize error". This module does the second for the kernel of
:class:`~lsrc_env.mapping.gp.IncrementalGP`, on any set of positions and values.

Model. Values yᵢ at positions xᵢ, a prior mean m that is either explicit or ``"running"`` (the
mean of the values, as :class:`~lsrc_env.mapping.gp.IncrementalGP` uses it: plugged in, not
integrated out), and

    y − m ~ N(0, K),   K = C·exp(−‖xᵢ − xⱼ‖² / (2 l²)) + diag(n·sᵢ),

with fixed per-measurement noise scales sᵢ >= 0 (all 1: one noise variance for every
measurement; :class:`~lsrc_env.mapping.maps.StrengthMapper` with ``noise_from_r2`` uses
sᵢ = 1 / max(R²ᵢ, floor)), so the fitted n is the noise variance of a measurement with scale 1.
The diagonal is floored as in the GP (:data:`~lsrc_env.mapping.gp.MIN_DIAG_FRACTION`).

Method. The log marginal likelihood log p(y | θ) = −½ rᵀK⁻¹r − ½ log|K| − (N/2) log 2π
(r = y − m) is maximised over θ = (log l, log C, log n) inside box bounds with L-BFGS-B
(``scipy.optimize.minimize``) and the analytic gradient ∂/∂θⱼ = ½ tr((ααᵀ − K⁻¹) ∂K/∂θⱼ),
α = K⁻¹r; one start from the initial values and ``n_restarts`` more from log-uniform draws
inside the bounds, the best optimum wins. scikit-learn's ``GaussianProcessRegressor`` runs the
same optimiser over the same log-parameters, but its noise is either a ``WhiteKernel`` (one
variance for every point) or a fixed ``alpha`` added to the diagonal: the R²-weighted model
n·sᵢ with n fitted is not expressible as its kernel. The tests check this likelihood, and its
optimum in the homoscedastic case, against scikit-learn's.

Cost. One evaluation factors K (N³/3 flops) and forms K⁻¹ for the gradient (N³); a start
takes some tens of evaluations (``docs/physics/mapping.md`` has measured times).
:func:`fit_hyperparameters` refuses more than ``max_points`` (default :data:`MAX_FIT_POINTS`)
measurements unless ``subsample=True``, which fits a random subset and says so in the result.

Check. :func:`cross_validate_hyperparameters` splits the data into k folds (at random, or by
groups such as transect locations), predicts each held-out fold from the others with the fixed
hyperparameters and with hyperparameters fitted on the training folds only, and reports per
fold the RMSE and the mean log loss −log N(yᵢ; μᵢ, σᵢ² + n·sᵢ) (the predictive density of a
held-out *measurement*, so its own noise is included).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.linalg import cho_solve
from scipy.linalg.lapack import dpotrf, dpotri
from scipy.optimize import minimize
from scipy.spatial.distance import pdist, squareform

from lsrc_env.mapping.gp import MIN_DIAG_FRACTION, IncrementalGP

__all__ = [
    "LENGTH_SCALE_BOUNDS_M",
    "MAX_FIT_POINTS",
    "NOISE_VAR_BOUNDS",
    "PAPER_HYPERPARAMETERS",
    "SIGNAL_VAR_BOUNDS",
    "CrossValidation",
    "HyperparameterFit",
    "Hyperparameters",
    "cross_validate_hyperparameters",
    "fit_hyperparameters",
    "log_marginal_likelihood",
]

MAX_FIT_POINTS = 1000
"""Most measurements :func:`fit_hyperparameters` takes without ``subsample=True``: one
likelihood evaluation at N = 1000 costs ~0.2-0.4 s on one core and a start ~20 evaluations,
so the default 4 starts take ~25 s (``docs/physics/mapping.md``); the cost grows as N³."""

LENGTH_SCALE_BOUNDS_M = (0.05, 20.0)
"""Default bounds of l [m]: from about one map cell (nothing shorter shows on a 0.05-0.1 m
map) to beyond the largest scenario (15 m), where the field is one constant."""

SIGNAL_VAR_BOUNDS = (1e-3, 1e3)
"""Default bounds of C [value units², (N/cm³)² for α]: α spans ~0.1-10 N/cm³."""

NOISE_VAR_BOUNDS = (1e-4, 1e2)
"""Default bounds of n [value units²]: noise std 0.01-10 N/cm³ for α."""

N_RESTARTS = 3
_LOG_2PI = math.log(2.0 * math.pi)


@dataclass(frozen=True)
class Hyperparameters:
    """The kernel C·RBF(l) + White(n) (SPEC §4).

    Attributes:
        length_scale_m: RBF length scale l [m], > 0.
        signal_var: C, prior variance of the field [value units²], > 0.
        noise_var: n, noise variance of a measurement (of noise scale 1) [value units²], >= 0.
    """

    length_scale_m: float
    signal_var: float
    noise_var: float

    def __post_init__(self) -> None:
        for name in ("length_scale_m", "signal_var", "noise_var"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer,
                                                                 np.floating)):
                raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
            allowed = ">= 0" if name == "noise_var" else "> 0"
            if not math.isfinite(value) or value < 0 or (value == 0 and name != "noise_var"):
                raise ValueError(f"{name} must be finite and {allowed}, got {value}")
            object.__setattr__(self, name, float(value))

    def as_tuple(self) -> tuple[float, float, float]:
        """``(length_scale_m, signal_var, noise_var)``."""
        return (self.length_scale_m, self.signal_var, self.noise_var)


PAPER_HYPERPARAMETERS = Hyperparameters(0.5, 5.0, 0.2)
"""The paper's Table "GPR hyperparameters": l = 0.5 m, C = 5, n = 0.2."""


@dataclass(frozen=True)
class HyperparameterFit:
    """Result of :func:`fit_hyperparameters`.

    Attributes:
        fitted: the maximum-likelihood hyperparameters.
        initial: the start values (the first start).
        log_marginal_likelihood: at ``fitted``, on the measurements used [nats].
        initial_log_marginal_likelihood: at ``initial``, on the same measurements [nats].
        n_points: measurements given; n_used: measurements in the likelihood (< n_points only
            with ``subsample=True``).
        prior_mean_value: the prior mean subtracted (the explicit one, or the data mean).
        at_bounds: names of the fitted values that ended on a bound (the optimum may lie
            outside; widen the bound or read the value as "at least"/"at most").
        n_starts: optimiser starts; evaluations: likelihood evaluations over all starts.
        converged: whether the best start's L-BFGS-B run reported convergence.
    """

    fitted: Hyperparameters
    initial: Hyperparameters
    log_marginal_likelihood: float
    initial_log_marginal_likelihood: float
    n_points: int
    n_used: int
    prior_mean_value: float
    at_bounds: tuple[str, ...]
    n_starts: int
    evaluations: int
    converged: bool

    @property
    def subsampled(self) -> bool:
        """Whether the fit used a random subset of the measurements."""
        return self.n_used < self.n_points

    def summary(self) -> str:
        """One line: the fitted values, the likelihood gain, subsampling and bounds."""
        f = self.fitted
        text = (f"l = {f.length_scale_m:.4g} m, C = {f.signal_var:.4g}, n = {f.noise_var:.4g}; "
                f"log marginal likelihood {self.log_marginal_likelihood:.2f} "
                f"(initial values: {self.initial_log_marginal_likelihood:.2f}) on "
                f"{self.n_used} measurements, {self.n_starts} starts")
        if self.subsampled:
            text += f" (a random subset of the {self.n_points})"
        if self.at_bounds:
            text += f"; at a bound: {', '.join(self.at_bounds)}"
        if not self.converged:
            text += "; the optimiser did not report convergence"
        return text


def _prepare(xy: np.ndarray, values: np.ndarray, noise_scale: np.ndarray | None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    pos = np.asarray(xy, dtype=float)
    if pos.ndim != 2 or pos.shape[1] != 2:
        raise ValueError(f"xy must have shape (N, 2) holding (x, y) in metres, got {pos.shape}")
    vals = np.asarray(values, dtype=float)
    if vals.shape != (pos.shape[0],):
        raise ValueError(f"values must have shape ({pos.shape[0]},) to match xy, got "
                         f"{vals.shape}")
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(vals))):
        raise ValueError("xy and values must be finite")
    if noise_scale is None:
        scale = np.ones(vals.shape)
    else:
        scale = np.asarray(noise_scale, dtype=float)
        if scale.shape != vals.shape:
            raise ValueError(f"noise_scale must have shape {vals.shape} to match values, got "
                             f"{scale.shape}")
        if not np.all(np.isfinite(scale) & (scale >= 0)):
            raise ValueError("noise_scale must be finite and >= 0")
    return pos, vals, scale


def _prior_value(prior_mean: float | Literal["running"], values: np.ndarray) -> float:
    if isinstance(prior_mean, str):
        if prior_mean != "running":
            raise ValueError(f"prior_mean must be a float or 'running', got {prior_mean!r}")
        return float(values.mean())
    if isinstance(prior_mean, bool) or not math.isfinite(prior_mean):
        raise ValueError(f"prior_mean must be a finite float or 'running', got {prior_mean!r}")
    return float(prior_mean)


def _neg_lml(theta: np.ndarray, sq_dist: np.ndarray, resid: np.ndarray, scale: np.ndarray
             ) -> tuple[float, np.ndarray]:
    """−log p(r | θ) and its gradient in θ = (log l, log C, log n)."""
    length, signal, noise = np.exp(theta)
    unit = np.exp(sq_dist * (-0.5 / length**2))  # RBF correlation
    k = signal * unit
    floor = MIN_DIAG_FRACTION * signal
    noise_i = noise * scale
    floored = noise_i < floor
    diag = np.where(floored, floor, noise_i)
    cov = k.copy()
    cov[np.diag_indices_from(cov)] += diag
    chol, info = dpotrf(cov, lower=1, overwrite_a=1)
    if info != 0:
        # Not positive definite at these values: reject the point (L-BFGS-B backtracks).
        return math.inf, np.zeros(3)
    alpha = cho_solve((chol, True), resid, check_finite=False)
    n = resid.size
    lml = -0.5 * float(resid @ alpha) - float(np.log(np.diag(chol)).sum()) - 0.5 * n * _LOG_2PI
    # W = ααᵀ − K⁻¹; ∂ log p / ∂θⱼ = ½ Σ W ⊙ ∂K/∂θⱼ. K⁻¹ from the factor (LAPACK potri,
    # a third of the flops of solving against I), which fills its lower triangle only.
    inv, info = dpotri(chol, lower=1, overwrite_c=1)
    if info != 0:
        return math.inf, np.zeros(3)
    inv = np.tril(inv)
    inv += np.tril(inv, -1).T
    w = np.outer(alpha, alpha)
    w -= inv
    wk = w * k
    w_diag = np.diag(w)
    grad = np.array([
        0.5 * float(np.vdot(wk, sq_dist)) / length**2,
        0.5 * (float(wk.sum()) + float(w_diag[floored] @ diag[floored])),
        0.5 * float(w_diag[~floored] @ noise_i[~floored]),
    ])
    return -lml, -grad


def log_marginal_likelihood(
    xy: np.ndarray,
    values: np.ndarray,
    hyperparameters: Hyperparameters,
    prior_mean: float | Literal["running"] = "running",
    noise_scale: np.ndarray | None = None,
) -> float:
    """log p(values | hyperparameters) of the GP model in the module docstring [nats].

    Args:
        xy: (N, 2) positions [m].
        values: (N,) measured values.
        hyperparameters: l, C, n.
        prior_mean: a float, or ``"running"`` (the mean of ``values``).
        noise_scale: (N,) per-measurement noise scales sᵢ (noise variance n·sᵢ); None: all 1.

    Returns:
        The log marginal likelihood; −inf if K is numerically not positive definite.
    """
    pos, vals, scale = _prepare(xy, values, noise_scale)
    resid = vals - _prior_value(prior_mean, vals)
    theta = np.log(np.maximum(hyperparameters.as_tuple(), np.finfo(float).tiny))
    return -_neg_lml(theta, squareform(pdist(pos, "sqeuclidean")), resid, scale)[0]


def _log_bounds(name: str, bounds: tuple[float, float]) -> tuple[float, float]:
    lo, hi = (float(b) for b in bounds)
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
        raise ValueError(f"{name} must be (lo, hi) with 0 < lo <= hi, finite, got {bounds!r}")
    return math.log(lo), math.log(hi)


def fit_hyperparameters(
    xy: np.ndarray,
    values: np.ndarray,
    *,
    prior_mean: float | Literal["running"] = "running",
    noise_scale: np.ndarray | None = None,
    initial: Hyperparameters = PAPER_HYPERPARAMETERS,
    length_scale_bounds_m: tuple[float, float] = LENGTH_SCALE_BOUNDS_M,
    signal_var_bounds: tuple[float, float] = SIGNAL_VAR_BOUNDS,
    noise_var_bounds: tuple[float, float] = NOISE_VAR_BOUNDS,
    n_restarts: int = N_RESTARTS,
    rng: np.random.Generator | int | None = None,
    max_points: int = MAX_FIT_POINTS,
    subsample: bool = False,
) -> HyperparameterFit:
    """Maximum-marginal-likelihood l, C and n for measurements ``values`` at ``xy``.

    Args:
        xy: (N, 2) positions [m]; N >= 2.
        values: (N,) measured values (e.g. α in N/cm³).
        prior_mean: a float, or ``"running"`` (the mean of the values used).
        noise_scale: (N,) per-measurement noise scales sᵢ (noise variance n·sᵢ, n fitted);
            None: all 1.
        initial: start values of the first start (clipped into the bounds).
        length_scale_bounds_m, signal_var_bounds, noise_var_bounds: ``(lo, hi)`` of l [m], C
            and n [value units²]; lo == hi fixes that value.
        n_restarts: further starts from log-uniform draws inside the bounds (>= 0).
        rng: generator (or int seed) of the restarts and of the subset; None: seed 0, so a
            fit is reproducible.
        max_points: most measurements fitted (the cost grows as N³).
        subsample: above ``max_points``, fit a random subset of ``max_points`` measurements
            instead of raising.

    Returns:
        The :class:`HyperparameterFit`.

    Raises:
        ValueError: on bad shapes or values, bounds that are not 0 < lo <= hi, fewer than 2
            measurements, or more than ``max_points`` without ``subsample``.
    """
    pos, vals, scale = _prepare(xy, values, noise_scale)
    if isinstance(n_restarts, bool) or not isinstance(n_restarts, (int, np.integer)) or (
            n_restarts < 0):
        raise ValueError(f"n_restarts must be an int >= 0, got {n_restarts!r}")
    if isinstance(max_points, bool) or not isinstance(max_points, (int, np.integer)) or (
            max_points < 2):
        raise ValueError(f"max_points must be an int >= 2, got {max_points!r}")
    if not isinstance(initial, Hyperparameters):
        raise TypeError(f"initial must be Hyperparameters, got {type(initial).__name__}")
    bounds = [_log_bounds("length_scale_bounds_m", length_scale_bounds_m),
              _log_bounds("signal_var_bounds", signal_var_bounds),
              _log_bounds("noise_var_bounds", noise_var_bounds)]
    n_points = vals.size
    if n_points < 2:
        raise ValueError(f"fitting hyperparameters needs at least 2 measurements, got "
                         f"{n_points}")
    gen = np.random.default_rng(0 if rng is None else rng)
    if n_points > max_points:
        if not subsample:
            raise ValueError(f"{n_points} measurements exceed max_points={max_points}: one "
                             f"likelihood evaluation costs O(N³); pass subsample=True to fit "
                             f"a random subset of {max_points}, or raise max_points")
        keep = np.sort(gen.choice(n_points, max_points, replace=False))
        pos, vals, scale = pos[keep], vals[keep], scale[keep]
    prior = _prior_value(prior_mean, vals)
    resid = vals - prior
    sq_dist = squareform(pdist(pos, "sqeuclidean"))
    lo, hi = np.array(bounds).T
    start = np.clip(np.log(np.maximum(initial.as_tuple(), np.finfo(float).tiny)), lo, hi)
    starts = [start] + [gen.uniform(lo, hi) for _ in range(int(n_restarts))]
    best = None
    evaluations = 0
    for theta0 in starts:
        res = minimize(_neg_lml, theta0, args=(sq_dist, resid, scale), jac=True,
                       method="L-BFGS-B", bounds=bounds)
        evaluations += int(res.nfev)
        if np.isfinite(res.fun) and (best is None or res.fun < best.fun):
            best = res
    if best is None:
        raise ValueError("the likelihood is not finite at any start (K not positive "
                         "definite); raise noise_var_bounds")
    theta = np.clip(best.x, lo, hi)
    names = ("length_scale_m", "signal_var", "noise_var")
    # A parameter pinned by lo == hi is not "at a bound" in the sense of a truncated optimum.
    at_bounds = tuple(name for name, t, a, b in zip(names, theta, lo, hi)
                      if a < b and (abs(t - a) < 1e-6 or abs(t - b) < 1e-6))
    initial_lml = -_neg_lml(start, sq_dist, resid, scale)[0]
    return HyperparameterFit(
        fitted=Hyperparameters(*np.exp(theta).tolist()),
        initial=Hyperparameters(*np.exp(start).tolist()),
        log_marginal_likelihood=-float(best.fun),
        initial_log_marginal_likelihood=float(initial_lml),
        n_points=n_points, n_used=vals.size, prior_mean_value=prior, at_bounds=at_bounds,
        n_starts=len(starts), evaluations=evaluations, converged=bool(best.success))


@dataclass(frozen=True)
class CrossValidation:
    """Held-out scores of fixed and fitted hyperparameters, one entry per fold.

    Attributes:
        rmse_fixed, rmse_fitted: (k,) RMSE of the held-out values [value units].
        log_loss_fixed, log_loss_fitted: (k,) mean log loss −log N(y; μ, σ² + n·s) of the
            held-out values [nats per measurement]; lower is better.
        fits: the k fits on the training folds.
        fixed: the fixed hyperparameters.
    """

    rmse_fixed: np.ndarray
    rmse_fitted: np.ndarray
    log_loss_fixed: np.ndarray
    log_loss_fitted: np.ndarray
    fits: tuple[HyperparameterFit, ...]
    fixed: Hyperparameters


def _fold_labels(n: int, n_folds: int, groups: np.ndarray | None,
                 gen: np.random.Generator) -> np.ndarray:
    """(n,) fold index of each measurement: a shuffled split of the points or of the groups."""
    if groups is None:
        labels = np.empty(n, dtype=int)
        labels[gen.permutation(n)] = np.arange(n) % n_folds
        return labels
    keys, inverse = np.unique(np.asarray(groups), return_inverse=True)
    if keys.size < n_folds:
        raise ValueError(f"groups has {keys.size} distinct values, fewer than n_folds="
                         f"{n_folds}")
    group_fold = np.empty(keys.size, dtype=int)
    group_fold[gen.permutation(keys.size)] = np.arange(keys.size) % n_folds
    return group_fold[inverse.ravel()]


def _held_out(train: tuple[np.ndarray, np.ndarray, np.ndarray],
              test: tuple[np.ndarray, np.ndarray, np.ndarray], hp: Hyperparameters,
              prior_mean: float | Literal["running"]) -> tuple[float, float]:
    """RMSE and mean log loss of the test values predicted from the training values."""
    gp = IncrementalGP(test[0], *hp.as_tuple(), prior_mean=prior_mean,
                       capacity=max(1, train[1].size))
    gp.add_batch(train[0], train[1], noise_var=hp.noise_var * train[2])
    err = test[1] - gp.mean
    pred_var = np.maximum(gp.var + hp.noise_var * test[2], MIN_DIAG_FRACTION * hp.signal_var)
    log_loss = 0.5 * (_LOG_2PI + np.log(pred_var) + err**2 / pred_var)
    return float(np.sqrt(np.mean(err**2))), float(log_loss.mean())


def cross_validate_hyperparameters(
    xy: np.ndarray,
    values: np.ndarray,
    *,
    fixed: Hyperparameters = PAPER_HYPERPARAMETERS,
    n_folds: int = 5,
    groups: np.ndarray | None = None,
    prior_mean: float | Literal["running"] = "running",
    noise_scale: np.ndarray | None = None,
    rng: np.random.Generator | int | None = None,
    **fit_kwargs,
) -> CrossValidation:
    """k-fold held-out RMSE and log loss of ``fixed`` and of fitted hyperparameters.

    In each fold the fitted model is fitted on the training folds only (``fit_kwargs`` go to
    :func:`fit_hyperparameters`, started from ``fixed`` unless ``initial`` is given), and both
    models predict the held-out values from the training values (the running prior mean is
    the training mean).

    Args:
        xy: (N, 2) positions [m]. values: (N,) values.
        fixed: the hyperparameters to compare against (default: the paper's).
        n_folds: k >= 2.
        groups: (N,) labels; whole groups are held out together (e.g. all repeats at one
            location, so the test is interpolation to unmeasured places). None: points.
        prior_mean: a float or ``"running"``.
        noise_scale: (N,) per-measurement noise scales; None: all 1.
        rng: generator or seed of the folds and the fits' restarts; None: seed 0.

    Returns:
        The :class:`CrossValidation`.

    Raises:
        ValueError: on bad shapes, ``n_folds`` < 2 or more folds than points or groups.
    """
    pos, vals, scale = _prepare(xy, values, noise_scale)
    if isinstance(n_folds, bool) or not isinstance(n_folds, (int, np.integer)) or not (
            2 <= n_folds <= vals.size):
        raise ValueError(f"n_folds must be an int in [2, {vals.size}], got {n_folds!r}")
    if groups is not None and np.shape(groups) != vals.shape:
        raise ValueError(f"groups must have shape {vals.shape}, got {np.shape(groups)}")
    _prior_value(prior_mean, vals)  # validates it
    gen = np.random.default_rng(0 if rng is None else rng)
    labels = _fold_labels(vals.size, int(n_folds), groups, gen)
    fit_kwargs.setdefault("initial", fixed)
    scores: dict[str, list[float]] = {"rf": [], "rt": [], "lf": [], "lt": []}
    fits = []
    for k in range(int(n_folds)):
        tr, te = labels != k, labels == k
        train, test = (pos[tr], vals[tr], scale[tr]), (pos[te], vals[te], scale[te])
        fit = fit_hyperparameters(*train[:2], prior_mean=prior_mean, noise_scale=train[2],
                                  rng=gen, **fit_kwargs)
        fits.append(fit)
        for tag, hp in (("f", fixed), ("t", fit.fitted)):
            rmse, loss = _held_out(train, test, hp, prior_mean)
            scores["r" + tag].append(rmse)
            scores["l" + tag].append(loss)
    return CrossValidation(np.array(scores["rf"]), np.array(scores["rt"]),
                           np.array(scores["lf"]), np.array(scores["lt"]), tuple(fits), fixed)
