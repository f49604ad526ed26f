"""The state of N ScoutCoverage fields as arrays with a leading field axis.

:class:`FieldState` is everything of the N episodes that changes as they are stepped, one
array per quantity (Jumanji's typed state, VMAS's batch axis), so that a step is a few array
calls over all fields and a backend on another array library holds the same fields. The true
fields sit beside it in a :class:`~lsrc_env.env.ground.GroundStack` and the kriging maps in a
map backend (:mod:`lsrc_env.batched.maps`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

__all__ = ["FieldState"]


@dataclass(eq=False)
class FieldState:
    """N fields' episodes (shapes with N = fields, G = map cells, P = the padded map's
    ``(ny + k − 1, nx + k − 1)`` for k × k windows).

    Attributes:
        pos_m: (N, 2) scout position [m]. vel_mps: (N, 2) its velocity over the last step.
        walked_m: (N,) odometer [m]. budget_m: (N,) walking budget [m].
        to_next_m: (N,) distance to the next footstep [m]. footsteps: (N,) int64 footsteps.
        done: (N,) bool, the budget is spent (terminated).
        cycle: (N,) int64 steps taken. t_s: (N,) simulated time [s].
        key0, key1: (N,) uint64 the Philox key words of each episode's footstep noise.
        error_m: (N, 2) the scout's last localisation error [m]; error_walked_m: (N,) the
            odometer there [m].
        nugget: (N,) σ of the field's log-normal nugget (0: none).
        command: (N, 2) the last command, in the unit disc. off_field: (N,) bool, it pointed
            out of the field.
        terms: (T, N) the last step's scaled reward terms (the config's order).
        route_weight: (N, G) each map cell's weight in the info reward; route_norm: (N,) the
            signal variance times their sum (the reward's 100 %).
        weighted_var: (N,) Σ route_weight · max(var, 0) of the current maps.
        layers: (N, 4, *P) float32 observation layers (mean, std, fitness, P(stuck)), padded
            by half a window (border: prior, 1, 1, 1). The numpy engine keeps only their
            border (channel 0 the prior's value) and channel 3: it computes the windows a
            step reads from the maps' weights (``BatchedScoutCoverage.field_maps`` computes
            a whole field's); the torch engine keeps them whole.
        mean_p: (N, *P) float64 mean [N/cm³] (border −inf); std_p: (N, *P) latent std
            (border 1): the torch engine's P(stuck) windows read these (the numpy engine
            leaves them at their reset values).
        var: (N, G) max(var, 0) of the strength GP (the info reward's sum).
        std_positive: (N,) bool, every std of the field's map is > 0.
        border_prior: (N,) the prior channel 0's border holds (NaN: to be filled).
    """

    pos_m: np.ndarray
    vel_mps: np.ndarray
    walked_m: np.ndarray
    budget_m: np.ndarray
    to_next_m: np.ndarray
    footsteps: np.ndarray
    done: np.ndarray
    cycle: np.ndarray
    t_s: np.ndarray
    key0: np.ndarray
    key1: np.ndarray
    error_m: np.ndarray
    error_walked_m: np.ndarray
    nugget: np.ndarray
    command: np.ndarray
    off_field: np.ndarray
    terms: np.ndarray
    route_weight: np.ndarray
    route_norm: np.ndarray
    weighted_var: np.ndarray
    layers: np.ndarray
    mean_p: np.ndarray
    std_p: np.ndarray
    var: np.ndarray
    std_positive: np.ndarray
    border_prior: np.ndarray

    @classmethod
    def allocate(cls, num_fields: int, grid_shape: tuple[int, int], window: int,
                 n_terms: int) -> FieldState:
        """Zeroed arrays for ``num_fields`` fields on a map of ``grid_shape`` (ny, nx)."""
        n, (ny, nx) = int(num_fields), grid_shape
        g, p = ny * nx, (ny + window - 1, nx + window - 1)
        f = np.zeros
        return cls(
            pos_m=f((n, 2)), vel_mps=f((n, 2)), walked_m=f(n), budget_m=np.ones(n),
            to_next_m=f(n), footsteps=f(n, np.int64), done=f(n, bool), cycle=f(n, np.int64),
            t_s=f(n), key0=f(n, np.uint64), key1=f(n, np.uint64), error_m=f((n, 2)),
            error_walked_m=f(n), nugget=f(n), command=f((n, 2)), off_field=f(n, bool),
            terms=f((n_terms, n)), route_weight=np.ones((n, g)), route_norm=np.ones(n),
            weighted_var=f(n), layers=np.ones((n, 4, *p), dtype=np.float32),
            mean_p=np.full((n, *p), -np.inf), std_p=np.ones((n, *p)), var=f((n, g)),
            std_positive=f(n, bool), border_prior=np.full(n, np.nan))

    @staticmethod
    def estimate_bytes(num_fields: int, grid_shape: tuple[int, int], window: int,
                       n_terms: int) -> float:
        """Bytes :meth:`allocate` allocates [bytes] (from the shapes, nothing allocated)."""
        ny, nx = grid_shape
        g, p = ny * nx, (ny + window - 1) * (nx + window - 1)
        # float64 and int64 scalars per field, then the per-field vectors and maps.
        per_field = 8.0 * (2 + 2 + 1 + 1 + 1 + 1 + 1 + 1 + 2 + 2 + 1 + 1 + 2 + n_terms + 1 + 1
                           + 1) + 3.0
        per_field += 8.0 * 2 * g + 4.0 * 4 * p + 8.0 * 2 * p
        return float(num_fields) * per_field

    def nbytes(self) -> int:
        """Bytes held by the arrays."""
        return int(sum(getattr(self, f.name).nbytes for f in dataclasses.fields(self)))
