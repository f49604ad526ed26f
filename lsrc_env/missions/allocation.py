"""Teams of rovers: which rover takes which science target, and how the payload is split.

Both decisions are made on the ESTIMATED maps (the scout-built strength mean and std), never
on the true field.

- :func:`~lsrc_env.planning.targets.path_costs`,
  :func:`~lsrc_env.planning.targets.assign_targets` and
  :func:`~lsrc_env.planning.targets.split_goals` (defined in :mod:`lsrc_env.planning.targets`,
  where the env's own goal allocation finds them, and importable from here): the
  risk-weighted path cost from each start to each target and the sequential-round
  assignment of targets to rovers on it.
- :func:`allocate_payload`: a search over the splits of a total payload [kg] among the
  rovers in fixed steps within each rover's bounds; the chosen split lets the team reach
  the most targets (reachable on the estimated risk maps of the loaded rovers), then at the
  lowest total cost.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from lsrc_env.planning.base import W_RISK, PlanningMaps
from lsrc_env.planning.targets import (
    Assignment,
    _points,
    assign_targets,
    path_costs,
    split_goals,
)
from lsrc_env.risk.maps import risk_maps
from lsrc_env.robots import get_rover

__all__ = ["Assignment", "PayloadSplit", "allocate_payload", "assign_targets",
           "path_costs", "payload_splits", "split_goals"]

#: Most payload splits :func:`payload_splits` enumerates (a finer step must be asked for
#: with fewer rovers).
MAX_SPLITS = 100_000


def payload_splits(total_kg: float, step_kg: float, bounds_kg) -> list[tuple[float, ...]]:
    """Every split of ``total_kg`` among the rovers in multiples of ``step_kg`` within each
    rover's ``(min, max)`` bounds [kg], in lexicographic order.

    Raises:
        ValueError: a total or step that is not finite and positive (total may be 0), a
            total that is not a multiple of the step, bounds that are not (min <= max)
            pairs >= 0, or bounds that cannot hold the total.
    """
    if not (math.isfinite(total_kg) and total_kg >= 0):
        raise ValueError(f"total payload must be a finite number of kg >= 0, got {total_kg!r}")
    if not (math.isfinite(step_kg) and step_kg > 0):
        raise ValueError(f"payload step must be a finite number of kg > 0, got {step_kg!r}")
    n_steps = total_kg / step_kg
    if abs(n_steps - round(n_steps)) > 1e-9:
        raise ValueError(f"total payload {total_kg:g} kg is not a multiple of the step "
                         f"{step_kg:g} kg")
    n_steps = round(n_steps)
    bounds = [tuple(float(v) for v in b) for b in bounds_kg]
    if not bounds or any(len(b) != 2 or not (0 <= b[0] <= b[1]) for b in bounds):
        raise ValueError(f"payload bounds must be one (min, max) pair per rover with 0 <= min "
                         f"<= max [kg], got {bounds_kg!r}")
    lo = [math.ceil(b[0] / step_kg - 1e-9) for b in bounds]
    hi = [min(math.floor(b[1] / step_kg + 1e-9), n_steps) for b in bounds]
    if sum(lo) > n_steps or sum(hi) < n_steps:
        raise ValueError(f"payload bounds {bounds} [kg] cannot hold a total of {total_kg:g} kg "
                         f"in steps of {step_kg:g} kg")
    count = math.prod(h - lo_ + 1 for lo_, h in zip(lo, hi))
    if count > MAX_SPLITS:
        raise ValueError(f"{count} payload splits to search (at most {MAX_SPLITS}); use a "
                         "larger payload step")
    out = []
    for parts in itertools.product(*(range(a, b + 1) for a, b in zip(lo, hi))):
        if sum(parts) == n_steps:
            out.append(tuple(p * step_kg for p in parts))
    return out


@dataclass
class PayloadSplit:
    """The chosen payload split and how each candidate scored.

    Attributes:
        payload_kg: per rover [kg]; sums to the total.
        assignment: the target assignment with that split.
        candidates: ``(split, targets reachable, total cost)`` of every split searched.
    """

    payload_kg: tuple[float, ...]
    assignment: Assignment
    candidates: list[tuple[tuple[float, ...], int, float]]


def allocate_payload(mean_ncm3, std_ncm3, x_m, y_m, rover_types: list[str], starts_xy,
                     targets_xy, total_kg: float, step_kg: float, bounds_kg,
                     threshold: float = 0.5, w_risk: float = W_RISK,
                     steep: np.ndarray | None = None) -> PayloadSplit:
    """Split ``total_kg`` among the rovers so that the team reaches the most targets.

    For each split (:func:`payload_splits`), each rover's risk maps are computed from the
    estimated strength mean and std with its payload (:func:`~lsrc_env.risk.maps.risk_maps`;
    cells steeper than the rover's limit, ``steep``, are obstacles too) and the targets are
    assigned (:func:`assign_targets` on :func:`path_costs`). The split with the most
    targets assigned (each reachable by its rover on these maps, so no rover is sent where
    it would be stranded) wins; ties go to the lowest total cost, then to the first split.

    Args:
        mean_ncm3, std_ncm3: (ny, nx) estimated strength mean and std [N/cm³].
        x_m, y_m: (nx,), (ny,) cell centres [m].
        rover_types: per rover, a registered robot (:mod:`lsrc_env.robots`).
        starts_xy: (R, 2) rover positions [m]. targets_xy: (T, 2) targets [m].
        total_kg, step_kg, bounds_kg: the payload search (:func:`payload_splits`).
        threshold: P(stuck) above which a cell is an obstacle.
        w_risk: weight of P(stuck) in the path cost.
        steep: (ny, nx) bool, cells too steep for the rovers; None: none.

    Raises:
        ValueError: bounds not one pair per rover, or the bad inputs of
            :func:`payload_splits` and :func:`path_costs`.
    """
    if len(list(bounds_kg)) != len(rover_types):
        raise ValueError(f"payload bounds must be one (min, max) pair per rover: "
                         f"{len(rover_types)} rovers, {len(list(bounds_kg))} pairs")
    starts = _points(starts_xy, "starts_xy")
    if len(starts) != len(rover_types):
        raise ValueError(f"starts_xy has {len(starts)} rows for {len(rover_types)} rovers")
    mean = np.asarray(mean_ncm3, dtype=float)
    std = np.asarray(std_ncm3, dtype=float)
    steep = np.zeros(mean.shape, dtype=bool) if steep is None else np.asarray(steep, bool)
    cache: dict[tuple[str, float], PlanningMaps] = {}

    def maps_of(kind: str, payload: float) -> PlanningMaps:
        if (kind, payload) not in cache:
            r = risk_maps(mean, std, get_rover(kind, payload_kg=payload), threshold=threshold)
            cache[kind, payload] = PlanningMaps(x_m=np.asarray(x_m), y_m=np.asarray(y_m),
                                                obstacle=r.obstacle | steep,
                                                p_stuck=r.p_stuck, slip=r.slip,
                                                speed_mps=r.speed_mps)
        return cache[kind, payload]

    best: tuple | None = None
    candidates = []
    for split in payload_splits(total_kg, step_kg, bounds_kg):
        maps = [maps_of(k, p) for k, p in zip(rover_types, split)]
        a = assign_targets(lambda i, p, t, maps=maps: path_costs(maps[i], p, t, w_risk),
                           starts, targets_xy)
        candidates.append((split, a.n_assigned, a.total_cost))
        key = (-a.n_assigned, a.total_cost)
        if best is None or key < best[0]:
            best = (key, split, a)
    assert best is not None  # payload_splits returns at least one split or raises
    return PayloadSplit(best[1], best[2], candidates)
