"""The batched ScoutCoverage engine on torch tensors: N fields stepped on any torch device.

:class:`TorchScoutCoverage` is :class:`~lsrc_env.batched.engine.BatchedScoutCoverage` (the
same construction, resets, step interface, observation layout, rewards, ends, infos and
errors) with the state of the N fields in torch tensors with a leading field axis on
``device`` (:class:`TorchFieldState`) and the step path as tensor operations on it, VMAS
style: the observations, rewards, terminations, truncations and infos come back as tensors
on the device. ``TorchScoutCoverage(N, device="cuda")`` steps the fields on a GPU.

One :meth:`~TorchScoutCoverage.step`, the stages of the numpy engine (its module
docstring), each as whole-batch tensor operations (no Python loop over fields; the loops
are over the k ≤ ``speed·dt / step length + 2`` footstep slots a field can fill in a step):

1. the actions (N, 2), a tensor or a numpy array, checked (the numpy engine's errors and
   messages) and clipped to the unit disc;
2. the walk (``move``/``walk`` of :mod:`lsrc_env.env._scout_kernels` as masked tensor
   updates, slot by slot): an (N, k) grid of footstep slots, a mask of the filled ones;
3. the TRUE ground under the F footsteps: the bilinear read of
   :class:`~lsrc_env.env.ground.GroundStack` on a device copy of the stacked fields;
4. the F presses and fits, by ``press``: ``"host"`` (the default on the CPU) through the
   numba kernel :func:`~lsrc_env.sensing.batched.press_and_fit` (the (F, 3) ground goes to
   the host, the (F,) α̂ and R² come back), or ``"device"`` (the default elsewhere) as
   tensor code, :class:`~lsrc_env.batched.torch_press.PressAndFit` (α̂ equal to round-off;
   R² too except at the fit's hinge ties, ≈0.25 % of footsteps, where it counts one
   zero-leverage sample or not: see that module; R² reaches the fitness map, and the
   strength map only with ``map.noise_from_r2``); a footstep the device path flags (a bad
   ground, an unfittable trace) is measured again on the host, which raises the kernel's
   error;
5. the footstep localisation (the Ornstein–Uhlenbeck error of ``localise``), its normals from
   :mod:`lsrc_env.batched.torch_random` (Philox on the device);
6. the map update: a :class:`~lsrc_env.mapping.batched.BatchedGP` with the torch backend
   (:class:`TorchMaps`, the layout of :class:`~lsrc_env.mapping.batched_maps.BatchedMaps`);
7. the layers of the changed fields (``refresh_layers``, ``log10``, ``write_log_channel``
   as elementwise tensor operations) and the route-weighted variance;
8. the reward terms; 9. the observation windows (one gather of the padded layers) and the
   worst virtual rover's P(stuck) (``torch.special.ndtr``); 10. the ends.

Transfers to the host on the step path (each a synchronisation on a GPU): one bool (any
stepped field already finished: the error), one (N,) bool when actions come as a tensor
(all finite: the error), the (N, k) bool mask of the footstep slots filled this step (F,
which fields map, and BatchedGP's per-field counts, which it keeps on the host), then with
``press="host"`` the (F, 3) ground of the host press and fit, with ``press="device"`` one
bool (every footstep measured), and BatchedGP's own checks of its update (finite inputs, a
non-singular update). The footstep indices and the episodes' keys the host press needs
are kept on the host as well (mirrors, no transfer).

Resets (:meth:`~TorchScoutCoverage.reset_fields`) run per field on the host: the numpy
engine's own ``_reset_field`` draws each field from the scenario generator into a host
:class:`~lsrc_env.batched.state.FieldState` (:attr:`state`, the staging rows), whose rows
of the reset fields are then copied to the device; the layers and observations of the
reset fields are computed on the device.

Precision. ``dtype=torch.float64`` (the default): every quantity as the numpy engine,
equal to it to round-off (≤ 1e-10 over whole episodes, tested; torch's ``exp``, ``log``,
``sqrt`` and ``sum`` round in the last bit differently from numpy's and BLAS's, and
BatchedGP's torch backend is not the numpy backend's arithmetic, so float32 observations
can differ by one float32 unit in the last place where a value sits on a rounding
boundary). ``dtype=torch.float32``: the map side is float32 — BatchedGP's factors, ζ,
kernel tables, weights and latent variance, the float64-in-numpy mean and std maps behind
the windows (``mean_p``, ``std_p``) and the variance ``var`` and the refresh arithmetic on
them; the observation layers are float32 in both. Everything else stays float64: the
walk (positions, velocity, odometer, distance to the next footstep, so footstep timing
cannot flip), the ground read, the press and fit, the localisation and its normals, the
data sums of the running prior, the route-weighted variance (a float64 sum of the float32
variance) and the rewards.

Not supported: what the numpy engine does not support (its ``unsupported``), and its
``maps="loop"`` backend. Measured speed: ``docs/batched.md`` (on the CPU torch's per-call
overhead makes it slower than the numpy engine at every N measured).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from lsrc_env.batched.engine import BatchedScoutCoverage, check_field_actions
from lsrc_env.batched.state import FieldState
from lsrc_env.batched.torch_math import hypot
from lsrc_env.batched.torch_press import PressAndFit
from lsrc_env.batched.torch_random import normal_pair
from lsrc_env.env._layers import LOG_ALPHA_RANGE
from lsrc_env.env._scout_kernels import BUDGET_TOLERANCE_M, EDGE_M
from lsrc_env.env.dynamics import MIN_READING_NCM3
from lsrc_env.mapping.batched import BatchedGP, batched_gp_bytes
from lsrc_env.mapping.maps import (
    FITNESS_NOISE_VAR,
    FITNESS_PRIOR_MEAN,
    FITNESS_SIGNAL_VAR,
    R2_NOISE_FLOOR,
    MapGrid,
)
from lsrc_env.random import STREAM_LOCALISATION
from lsrc_env.sensing.batched import press_and_fit

try:
    import torch
except ImportError:  # torch is in the rl extra; the constructor says so
    torch = None

__all__ = ["TorchFieldState", "TorchMaps", "TorchScoutCoverage", "import_torch"]

#: FieldState arrays of the map side: float32 tensors in ``dtype=torch.float32``.
MAP_SIDE = ("mean_p", "std_p", "var")


def import_torch():
    """The torch module, or an ImportError naming the extra that installs it."""
    if torch is None:
        raise ImportError("TorchScoutCoverage needs PyTorch, which is not installed: "
                          "pip install lsrc_env[rl]")
    return torch


def check_device(device: Any):
    """``device`` as a usable ``torch.device`` (ValueError naming it otherwise)."""
    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError, ValueError):
        raise ValueError(f"device must be a torch device such as 'cpu', 'cuda' or "
                         f"'cuda:1', got {device!r}") from None
    try:
        torch.empty(1, device=dev)
    except (RuntimeError, AssertionError) as err:
        raise ValueError(f"device {device!r} cannot be used here ({err})") from None
    return dev


def check_dtype(dtype: Any):
    """``dtype`` as torch.float64 or torch.float32 (None: float64; the names accepted)."""
    if dtype is None or dtype in (torch.float64, "float64"):
        return torch.float64
    if dtype in (torch.float32, "float32"):
        return torch.float32
    raise ValueError(f"dtype must be torch.float64 or torch.float32, got {dtype!r}")


class TorchFieldState:
    """N fields' episodes as tensors on one device: the arrays of
    :class:`~lsrc_env.batched.state.FieldState` (the same names, shapes and units; uint64
    keys as int64 holding 32 bits; :data:`MAP_SIDE` in the engine's ``dtype``).

    Args:
        host: the staging FieldState (shapes and initial values).
        device: the torch device. dtype: the map side's float dtype.
    """

    def __init__(self, host: FieldState, device, dtype) -> None:
        self.names = list(vars(host))
        for name in self.names:
            arr = getattr(host, name)
            if arr.dtype == np.uint64:
                arr = arr.astype(np.int64)
            t = torch.as_tensor(arr, device=device)
            if name in MAP_SIDE:
                t = t.to(dtype)
            setattr(self, name, t.clone())

    def copy_rows(self, host: FieldState, fields: np.ndarray, idx) -> None:
        """Rows ``fields`` (host indices; ``idx`` the same on the device) from ``host``."""
        for name in self.names:
            t = getattr(self, name)
            arr = getattr(host, name)
            if name == "terms":
                t[:, idx] = torch.as_tensor(arr[:, fields], device=t.device, dtype=t.dtype)
            else:
                rows = arr[fields]
                if rows.dtype == np.uint64:
                    rows = rows.astype(np.int64)
                t[idx] = torch.as_tensor(rows, device=t.device).to(t.dtype)

    def nbytes(self) -> int:
        """Bytes the tensors hold."""
        return int(sum(getattr(self, n).element_size() * getattr(self, n).numel()
                       for n in self.names))


class TorchMaps:
    """N fields' strength and fitness maps in one torch :class:`BatchedGP` on ``device``:
    :class:`~lsrc_env.mapping.batched_maps.BatchedMaps`'s layout (strength rows ``[w_y,
    w_1]`` whatever the prior, each field its own prior; fitness one row) and its update.

    Attributes (tensors on the device): ``w`` (N, 3, G) and ``latent`` (N, 2, G) the GP's
    weights and latent variance (``dtype``); ``prior_alpha`` (N,) float64 the strength prior
    in effect (NaN: running without data); ``prior_fitness`` (N,).
    """

    def __init__(self, num_fields: int, grid: MapGrid, map_config, capacity: int, device,
                 dtype) -> None:
        m = map_config
        self.grid = grid
        self.noise_var = float(m.noise_var)
        self.noise_from_r2 = bool(m.noise_from_r2)
        self.capacity = max(int(capacity), 1)
        self.num_fields = n = int(num_fields)
        self.device = device
        self.gp = BatchedGP(grid.x_m, grid.y_m, n, length_scale_m=m.length_scale_m,
                            signal_var=(m.signal_var, FITNESS_SIGNAL_VAR),
                            noise_var=(m.noise_var, FITNESS_NOISE_VAR),
                            prior_mean=("running", FITNESS_PRIOR_MEAN),
                            capacity=self.capacity, backend="torch", device=device,
                            dtype=str(dtype).replace("torch.", ""), share_factor=False)
        self.prior_alpha = torch.full((n,), math.nan, dtype=torch.float64, device=device)
        self.prior_fitness = torch.full((n,), float(FITNESS_PRIOR_MEAN), dtype=torch.float64,
                                        device=device)
        self._fixed = torch.full((n,), math.nan, dtype=torch.float64, device=device)

    @staticmethod
    def estimate_bytes(num_fields: int, grid: MapGrid, capacity: int, dtype) -> float:
        """Bytes :class:`TorchMaps` holds for N fields [bytes] (BatchedGP's torch state with
        three weight rows, the priors, one step's inputs of 2 footsteps per field)."""
        ny, nx = grid.shape
        gp = batched_gp_bytes(num_fields, max(int(capacity), 1), nx, ny, 2,
                              str(dtype).replace("torch.", ""), running_maps=1,
                              backend="torch")
        return gp + float(num_fields) * (3 * 8.0 + 2 * (2 + 2 + 2) * 8.0 + 2.0)

    @property
    def w(self):
        return self.gp._engine.w

    @property
    def latent(self):
        return self.gp._engine.latent

    def reset(self, i: int, prior_mean: float | str) -> None:
        """Field ``i``'s maps empty, its strength prior ``prior_mean`` (or ``"running"``)."""
        mask = np.zeros(self.num_fields, dtype=bool)
        mask[i] = True
        self.gp.reset(mask)
        value = math.nan if prior_mean == "running" else float(prior_mean)
        self._fixed[i] = value
        self.prior_alpha[i] = value

    def update(self, mask: np.ndarray, xy, alpha_ncm3, r2) -> np.ndarray:
        """Add the footsteps of the (N, k) host ``mask`` (a field's in its first slots),
        believed ``xy`` (N, k, 2) [m], α̂ (N, k) [N/cm³], R² (N, k) (tensors on the device;
        unmasked slots ignored); returns the fields that changed (host, ascending)."""
        steps = mask.sum(axis=1)
        k = int(steps.max())
        mask = mask[:, :k]
        on = torch.as_tensor(mask, device=self.device)
        xy = torch.where(on[..., None], xy[:, :k], 0.0)
        alpha, r2 = alpha_ncm3[:, :k], r2[:, :k]
        values = torch.stack([alpha, r2.clamp(min=0.0)], dim=-1)
        noise = None
        if self.noise_from_r2:
            scale = torch.where(torch.isnan(r2), 1.0, 1.0 / r2.clamp(min=R2_NOISE_FLOOR))
            noise = torch.stack([self.noise_var * scale,
                                 torch.full_like(scale, FITNESS_NOISE_VAR)], dim=-1)
        self.gp.add_many(mask, xy, values, noise)
        changed = np.flatnonzero(steps)
        ch = torch.as_tensor(changed, device=self.device)
        counts = torch.as_tensor(self.gp._n[changed], device=self.device).to(torch.float64)
        data_mean = self.gp._engine.sum[ch, 0] / counts
        fixed = self._fixed[ch]
        self.prior_alpha[ch] = torch.where(torch.isnan(fixed), data_mean, fixed)
        return changed

    def nbytes(self) -> int:
        return int(self.gp.nbytes + 3 * 8 * self.num_fields)


class TorchScoutCoverage(BatchedScoutCoverage):
    """N ScoutCoverage-v0 episodes as torch tensors on ``device`` (module docstring).

    Args:
        num_fields: N, >= 1.
        config, overrides, max_episode_steps, field_generator, route_aware: as
            :class:`~lsrc_env.batched.engine.BatchedScoutCoverage`.
        device: a torch device or its name (``"cpu"``, ``"cuda"``, ``"cuda:1"``).
        dtype: ``torch.float64`` (default) or ``torch.float32`` (the map side; module
            docstring).
        noun: how errors name a field.
        press: where the presses and fits run: ``"host"`` (the numba kernel; the numpy
            engine's readings to the bit), ``"device"`` (tensor code on ``device``; module
            docstring) or ``"auto"`` (host on the CPU, device otherwise).

    Attributes:
        tstate: the :class:`TorchFieldState` on the device (the fields' state).
        state: the host staging :class:`~lsrc_env.batched.state.FieldState` of resets
            (only the rows of a field's last reset are meaningful).
        observations: (N, obs) float32 tensor on the device (overwritten by every step and
            reset; clone to keep).
        maps: the :class:`TorchMaps`.

    Raises:
        ImportError: torch is not installed (``pip install lsrc_env[rl]``).
        ValueError: an unknown or unusable ``device``, a ``dtype`` other than float64 or
            float32, an unknown ``press``, and the numpy engine's errors.
    """

    def __init__(self, num_fields: int, config: Any = None, overrides: dict | None = None,
                 max_episode_steps: int | None = None, field_generator: Any = None,
                 route_aware: bool | None = None, device: Any = "cpu",
                 dtype: Any = torch.float64 if torch is not None else None,
                 noun: str = "field", *, press: str = "auto") -> None:
        import_torch()
        self.device = check_device(device)
        self.dtype = check_dtype(dtype)
        if press not in ("auto", "host", "device"):
            raise ValueError(f"press must be 'auto', 'host' or 'device', got {press!r}")
        self.press = ("host" if self.device.type == "cpu" else "device") if press == "auto" \
            else press
        super().__init__(num_fields, config, overrides, max_episode_steps, field_generator,
                         route_aware, maps="batched", noun=noun)
        n, dev = self.num_fields, self.device
        self.tstate = TorchFieldState(self.state, dev, self.dtype)
        self.observations = torch.zeros((n, self.obs_size), dtype=torch.float32, device=dev)
        self._tcells = None  # the stacked true fields, (N·ny·nx, 3), after the first reset
        self._total_t = torch.zeros(n, dtype=torch.float64, device=dev)
        self._all_t = torch.arange(n, device=dev)
        self._slots = torch.arange(self._steps_cap, device=dev)
        self._ar_k = torch.arange(self.window, device=dev)
        channels = 3 if self.critical_alpha.size else 4
        self._channels = torch.arange(channels, device=dev)
        self._crit_t = torch.as_tensor(self.critical_alpha, dtype=torch.float64, device=dev)
        self._footsteps_host = np.zeros(n, dtype=np.int64)  # mirror for the host press
        self._device_press = (PressAndFit(self._press, MIN_READING_NCM3, dev)
                              if self.press == "device" else None)
        self._maps_shape = None

    # ------------------------------------------------------------------ set-up
    def _make_maps(self, kind, n, grid, map_config, capacity):
        return TorchMaps(n, grid, map_config, capacity, self.device, self.dtype)

    def estimate_parts(self) -> dict[str, float]:
        """Memory by part [bytes]: the numpy engine's parts (``state``, ``ground``,
        ``buffers``: the host staging arrays) with ``maps`` the torch BatchedGP
        (:meth:`TorchMaps.estimate_bytes`), plus ``device``: the state, ground stack and
        observations on the device."""
        parts = super().estimate_parts()
        n = self.num_fields
        parts["maps"] = TorchMaps.estimate_bytes(n, self.grid, self.capacity, self.dtype)
        ny, nx = self._field_shape
        per_step = int(self.gait.speed_mps * self.cfg.limits.dt_s / self.gait.step_length_m) + 2
        parts["device"] = (parts["state"] + 24.0 * n * ny * nx + 4.0 * n * self.obs_size
                           + 8.0 * n * per_step * 8)
        return parts

    def nbytes(self) -> int:
        """Bytes the engine holds now: host staging state and ground stack, the device
        state, ground stack and observations, the maps."""
        cells = self.ground._cells
        tcells = self._tcells
        return int(self.state.nbytes() + (0 if cells is None else cells.nbytes)
                   + self.tstate.nbytes() + self.maps.nbytes()
                   + (0 if tcells is None else tcells.element_size() * tcells.numel())
                   + self.observations.element_size() * self.observations.numel())

    # ------------------------------------------------------------------ reset
    def reset_mask(self, options: dict | None) -> np.ndarray:
        """The fields a reset's ``options`` select (all without a ``reset_mask``; the mask
        a bool numpy array or tensor of shape (N,))."""
        mask = (options or {}).get("reset_mask") if isinstance(options, dict) else None
        if isinstance(mask, torch.Tensor) and mask.dtype == torch.bool:
            options = {**options, "reset_mask": mask.detach().cpu().numpy()}
        return super().reset_mask(options)

    def reset_fields(self, fields, seeds: list | None = None) -> None:
        """Start new episodes in ``fields`` (indices: an array, list or tensor): drawn per
        field on the host (the numpy engine's ``_reset_field``), copied to the device,
        their layers and observations computed there."""
        if isinstance(fields, torch.Tensor):
            fields = fields.detach().cpu().numpy()
        fields = np.asarray(fields, dtype=np.int64)
        for i in fields.tolist():
            self._reset_field(i, None if seeds is None else seeds[i])
        if not fields.size:
            return
        idx = torch.as_tensor(fields, device=self.device)
        self.tstate.copy_rows(self.state, fields, idx)
        cells = self.ground._cells
        g = self._field_shape[0] * self._field_shape[1]
        if self._tcells is None:
            self._tcells = torch.zeros(cells.shape, dtype=torch.float64, device=self.device)
        host = cells.reshape(self.num_fields, g, 3)[fields]
        self._tcells.view(self.num_fields, g, 3)[idx] = torch.as_tensor(host,
                                                                        device=self.device)
        self._footsteps_host[fields] = 0
        self._total_t[idx] = 0.0
        self._t_refresh(fields)
        self._t_observe(idx)

    # ------------------------------------------------------------------ step
    def check_actions(self, actions: Any):
        """``actions`` as a float64 (N, 2) tensor on the device: a numpy array or list
        (:func:`~lsrc_env.batched.engine.check_field_actions`) or a tensor (the same checks
        and messages, on the device)."""
        n = self.num_fields
        if not isinstance(actions, torch.Tensor):
            acts = check_field_actions(actions, n, self.noun)
            return torch.as_tensor(acts, dtype=torch.float64, device=self.device)
        what = f"a numeric ({n}, 2) array of real numbers (normalised vx, vy per field)"
        if actions.dtype == torch.bool or actions.is_complex():
            raise TypeError(f"actions must be {what}, got Tensor of dtype {actions.dtype}")
        acts = actions.detach().to(device=self.device, dtype=torch.float64)
        if tuple(acts.shape) != (n, 2):
            raise ValueError(f"actions must have shape ({n}, 2) (normalised vx, vy per "
                             f"field), got shape {tuple(acts.shape)}")
        finite = torch.isfinite(acts).all(dim=1)
        if not bool(finite.all()):
            bad = torch.nonzero(~finite).flatten()
            raise ValueError(f"actions must be finite; {self.noun}(s) {bad.tolist()} got "
                             f"{acts[bad].tolist()}")
        return acts.contiguous()

    def step_checked(self, acts, mask=None):
        """:meth:`step` of actions :meth:`check_actions` has returned (a float64 (N, 2)
        tensor; a checked numpy array is moved to the device).

        Returns:
            ``(observations (N, obs) float32, rewards (N,) float64, terminated (N,) bool,
            truncated (N,) bool, infos)``, tensors on the device (module docstring).
        """
        ts, dev = self.tstate, self.device
        if not isinstance(acts, torch.Tensor):
            acts = torch.as_tensor(acts, dtype=torch.float64, device=dev)
        if mask is None:
            fields, idx, active = self._all, self._all_t, None
        else:
            if isinstance(mask, torch.Tensor):
                mask = mask.detach().cpu().numpy()
            fields = np.flatnonzero(mask)
            idx = torch.as_tensor(fields, device=dev)
            active = torch.zeros(self.num_fields, dtype=torch.bool, device=dev)
            active[idx] = True
        if not self._reset_done[fields].all():
            bad = fields[~self._reset_done[fields]]
            raise RuntimeError(f"step() called before reset() of {self.noun}(s) "
                               f"{bad.tolist()}")
        ended = self.finished()[idx]
        if bool(ended.any()):
            bad = fields[ended.cpu().numpy()]
            raise RuntimeError(f"step() called on finished episodes of {self.noun}(s) "
                               f"{bad.tolist()}; reset them first")
        fx, fy, fw, valid, index = self._walk(acts, active)
        dt = self.cfg.limits.dt_s
        ts.t_s[idx] += dt
        ts.cycle[idx] += 1
        before = ts.weighted_var.clone()
        valid_host = valid.cpu().numpy()
        changed = np.empty(0, dtype=np.int64)
        if valid_host.any():
            changed = self._t_measure_and_map(valid_host, fx, fy, fw, valid, index)
        self._t_rewards(active, changed, before)
        self._t_observe(idx)
        done, over = ts.done, ts.cycle >= self.max_episode_steps
        if active is None:
            rewards = self._total_t.clone()
            terminated = done.clone()
            truncated = ~done & over
        else:
            rewards = torch.where(active, self._total_t, 0.0)
            terminated = done & active
            truncated = active & ~done & over
        return self.observations, rewards, terminated, truncated, self.infos()

    def _walk(self, acts, active):
        """Stages 1–2: the commands in the unit disc and the walk of every stepping field
        (``move`` and ``walk`` of :mod:`lsrc_env.env._scout_kernels`, the same floats);
        returns the (N, k) footstep slots: x, y [m], odometer [m], filled (bool), index."""
        ts, gait = self.tstate, self.gait
        dt, speed, step = self.cfg.limits.dt_s, gait.speed_mps, gait.step_length_m
        xmin, xmax, ymin, ymax = self._extent
        x = acts[:, 0].clamp(-1.0, 1.0)
        y = acts[:, 1].clamp(-1.0, 1.0)
        norm = hypot(x, y)
        big = norm > 1.0
        ax, ay = torch.where(big, x / norm, x), torch.where(big, y / norm, y)
        command = torch.stack([ax, ay], dim=1)
        px, py = ts.pos_m[:, 0].clone(), ts.pos_m[:, 1].clone()
        tx = px + ax * speed * dt
        ty = py + ay * speed * dt
        qx = tx.clamp(xmin + EDGE_M, xmax - EDGE_M)
        qy = ty.clamp(ymin + EDGE_M, ymax - EDGE_M)
        off = (qx != tx) | (qy != ty)
        sx, sy = qx - px, qy - py
        length = hypot(sx, sy)
        walked, budget, to_next = ts.walked_m, ts.budget_m, ts.to_next_m
        dist = torch.minimum(length, budget - walked)
        moving = dist > 0
        if active is not None:
            moving &= active
        ux, uy = sx / length, sy / length
        along = torch.zeros_like(dist)
        left = to_next.clone()
        k = self._steps_cap
        fx, fy, fw = (torch.empty((self.num_fields, k), dtype=torch.float64,
                                  device=self.device) for _ in range(3))
        valid = torch.empty((self.num_fields, k), dtype=torch.bool, device=self.device)
        for j in range(k):
            cond = moving & (left <= dist - along)
            along = torch.where(cond, along + left, along)
            fx[:, j] = px + ux * along
            fy[:, j] = py + uy * along
            fw[:, j] = walked + along
            valid[:, j] = cond
            left = torch.where(cond, step, left)
        new_left = torch.where(moving, left - (dist - along), to_next)
        new_walked = torch.where(moving, walked + dist, walked)
        nx_ = torch.where(moving, px + ux * dist, px)
        ny_ = torch.where(moving, py + uy * dist, py)
        spent = moving & (new_walked >= budget - BUDGET_TOLERANCE_M)
        index = ts.footsteps[:, None] + self._slots[None, :]
        pos = torch.stack([nx_, ny_], dim=1)
        vel = torch.stack([(nx_ - px) / dt, (ny_ - py) / dt], dim=1)
        if active is None:
            ts.command.copy_(command)
            ts.vel_mps.copy_(vel)
            ts.off_field.copy_(off)
        else:
            ts.command.copy_(torch.where(active[:, None], command, ts.command))
            ts.vel_mps.copy_(torch.where(active[:, None], vel, ts.vel_mps))
            ts.off_field.copy_(torch.where(active, off, ts.off_field))
        ts.pos_m.copy_(pos)  # unchanged where not moving
        ts.walked_m.copy_(new_walked)
        ts.to_next_m.copy_(new_left)
        ts.done |= spent
        ts.footsteps += valid.sum(dim=1)
        return fx, fy, fw, valid, index

    def _read_ground(self, x, y, slot):
        """Stage 3: (F, 3) bilinear reads of the stacked true fields at ``(x, y)`` (F,) [m]
        on the fields ``slot`` (F,) (:class:`~lsrc_env.env.ground.GroundStack`'s floats)."""
        x0, y0, step, nx, ny = self.ground._axes
        fx = ((x - x0) / step).clamp(0.0, float(nx - 1))
        fy = ((y - y0) / step).clamp(0.0, float(ny - 1))
        ix = fx.long().clamp(max=nx - 2)
        iy = fy.long().clamp(max=ny - 2)
        tx = (fx - ix)[:, None]
        ty = (fy - iy)[:, None]
        row = (slot * ny + iy) * nx + ix
        c = self._tcells
        bottom = c[row] * (1.0 - tx) + c[row + 1] * tx
        top = c[row + nx] * (1.0 - tx) + c[row + nx + 1] * tx
        return bottom * (1.0 - ty) + top * ty

    def _t_measure_and_map(self, valid_host, fx, fy, fw, valid, index) -> np.ndarray:
        """Stages 3–7 for the step's footsteps (``valid_host`` (N, k) host mask); returns
        the changed fields (host)."""
        n, k, dev = self.num_fields, self._steps_cap, self.device
        flat = np.flatnonzero(valid_host.ravel())
        field, col = flat // k, flat % k
        at = torch.as_tensor(flat, device=dev)
        slot = at // k
        ground = self._read_ground(fx.reshape(-1)[at], fy.reshape(-1)[at], slot)
        steps = valid_host.sum(axis=1)
        index_host = self._footsteps_host[field] + col
        self._footsteps_host += steps
        measured = None
        if self._device_press is not None:
            ts = self.tstate
            alpha, r2, ok = self._device_press(
                ground[:, 0], ground[:, 1], ground[:, 2], ts.key0[slot], ts.key1[slot],
                index.reshape(-1)[at], torch.zeros_like(at), ts.nugget[slot])
            if bool(ok):
                measured = alpha, r2
        if measured is None:  # the host kernel (or its error for a footstep refused)
            g = ground.cpu().numpy()
            hs = self.state  # keys and nuggets: set at reset, constant over the episode
            measured = tuple(torch.as_tensor(v, device=dev) for v in press_and_fit(
                np.ascontiguousarray(g[:, 0]), np.ascontiguousarray(g[:, 1]),
                np.ascontiguousarray(g[:, 2]), hs.key0[field], hs.key1[field], index_host,
                np.zeros(flat.size, dtype=np.int64), hs.nugget[field], self._press,
                MIN_READING_NCM3))
        believed = self._localise(fx, fy, fw, valid, index, int(steps.max()))
        a = torch.zeros(n * k, dtype=torch.float64, device=dev)
        q = torch.zeros(n * k, dtype=torch.float64, device=dev)
        a[at], q[at] = measured
        changed = self.maps.update(valid_host, believed, a.view(n, k), q.view(n, k))
        self._t_refresh(changed)
        return changed

    def _localise(self, fx, fy, fw, valid, index, used: int):
        """Stage 5: (N, k, 2) believed positions of the footstep slots (``localise`` of
        :mod:`lsrc_env.env._scout_kernels`, slot by slot over the first ``used``); the
        fields' errors updated."""
        ts = self.tstate
        believed = torch.stack([fx, fy], dim=-1)
        sigma, tau, speed = float(self._sigma[0]), float(self._tau[0]), float(self._speed[0])
        if sigma == 0.0:
            return believed
        err0, err1 = ts.error_m[:, 0].clone(), ts.error_m[:, 1].clone()
        ew = ts.error_walked_m.clone()
        lane = torch.zeros_like(ts.footsteps)
        for j in range(used):
            v = valid[:, j]
            dt = (fw[:, j] - ew) / speed
            rho = torch.exp(-dt / tau) if tau > 0 else torch.zeros_like(dt)
            c = sigma * torch.sqrt(1.0 - rho * rho)
            z0, z1 = normal_pair(ts.key0, ts.key1, index[:, j], STREAM_LOCALISATION, lane)
            e0 = err0 * rho + c * z0
            e1 = err1 * rho + c * z1
            err0, err1 = torch.where(v, e0, err0), torch.where(v, e1, err1)
            ew = torch.where(v, fw[:, j], ew)
            believed[:, j, 0] = fx[:, j] + e0
            believed[:, j, 1] = fy[:, j] + e1
        ts.error_m.copy_(torch.stack([err0, err1], dim=1))
        ts.error_walked_m.copy_(ew)
        return believed

    def _t_refresh(self, fields: np.ndarray) -> None:
        """Stage 7: the layers of ``fields`` (host indices) from their maps
        (``refresh_layers``, ``fill_border``, ``write_log_channel``, elementwise)."""
        if not fields.size:
            return
        ts, maps, pad = self.tstate, self.maps, self.window // 2
        idx = torch.as_tensor(fields, device=self.device)
        lo, hi = LOG_ALPHA_RANGE
        scale = 2.0 / (hi - lo)
        a_lo, a_hi = 10.0**lo, 10.0**hi
        ny, nx = self.grid.shape
        c, dt = fields.size, self.dtype
        inner = (slice(pad, pad + ny), slice(pad, pad + nx))
        prior_in_effect = maps.prior_alpha[idx]
        prior = torch.where(torch.isfinite(prior_in_effect), prior_in_effect, 1.0)
        moved = prior != ts.border_prior[idx]
        log_prior = torch.log10(prior.clamp(a_lo, a_hi))
        border = (((log_prior - lo) * scale) - 1.0).to(torch.float32)
        ch0 = torch.where(moved[:, None, None], border[:, None, None], ts.layers[idx, 0])
        ts.border_prior[idx] = prior
        w = maps.w[idx]  # (c, 3, G): strength [w_y, w_1], fitness
        var = maps.latent[idx, 0]
        m = prior_in_effect.to(dt)[:, None]
        mean = torch.where(torch.isnan(m), 1.0, (m + w[:, 0]) - m * w[:, 1])
        v = torch.where(var > 0.0, var, 0.0)
        std = torch.sqrt(v)
        t = torch.where(mean > a_lo, mean, a_lo)
        clamped = torch.where(t < a_hi, t, a_hi)
        s = std * (1.0 / math.sqrt(self.cfg.map.signal_var))
        std_layer = torch.where(s < 1.0, s, 1.0).to(torch.float32)
        f = maps.prior_fitness[idx].to(dt)[:, None] + w[:, 2]
        f = torch.where(f > 0.0, f, 0.0)
        fit_layer = torch.where(f < 1.0, f, 1.0).to(torch.float32)
        log_mean = torch.log10(clamped)
        ch0[:, inner[0], inner[1]] = (((log_mean - lo) * scale) - 1.0).to(
            torch.float32).view(c, ny, nx)
        ts.layers[idx, 0] = ch0
        ts.layers[idx, 1, inner[0], inner[1]] = std_layer.view(c, ny, nx)
        ts.layers[idx, 2, inner[0], inner[1]] = fit_layer.view(c, ny, nx)
        ts.mean_p[idx, inner[0], inner[1]] = mean.view(c, ny, nx).to(ts.mean_p.dtype)
        ts.std_p[idx, inner[0], inner[1]] = std.view(c, ny, nx).to(ts.std_p.dtype)
        ts.var[idx] = v.to(ts.var.dtype)
        ts.std_positive[idx] = (v > 0.0).all(dim=1)
        ts.weighted_var[idx] = (ts.route_weight[idx] * v.to(torch.float64)).sum(dim=1)

    def _t_rewards(self, active, changed: np.ndarray, before) -> None:
        """Stage 8: the scaled terms of the stepped fields into ``tstate.terms`` and their
        totals (the config's term order)."""
        ts = self.tstate
        c = ts.command
        values = {"effort": -(c[:, 0] * c[:, 0] + c[:, 1] * c[:, 1]),
                  "out_of_bounds": -ts.off_field.to(torch.float64)}
        info = torch.zeros(self.num_fields, dtype=torch.float64, device=self.device)
        if changed.size:
            ch = torch.as_tensor(changed, device=self.device)
            gain = before[ch] - ts.weighted_var[ch]
            info[ch] = 100.0 * gain / ts.route_norm[ch]
        values["info"] = info
        total = None
        for t, name in enumerate(self.term_names):
            part = self._scales[name] * values[name]
            ts.terms[t] = part if active is None else torch.where(active, part, ts.terms[t])
            total = part if total is None else total + part
        self._total_t = total if active is None else torch.where(active, total,
                                                                   self._total_t)

    def _t_observe(self, idx) -> None:
        """Stage 9: the observations of the fields ``idx`` (a device index tensor) into their
        rows of :attr:`observations` (the numpy engine's windows and P(stuck), as tensors)."""
        if not idx.numel():
            return
        ts, k, g = self.tstate, self.window, self.grid
        (x0, y0), (dx, dy) = (float(g.x_m[0]), float(g.y_m[0])), g.spacing_m
        ny, nx = g.shape
        cx, sx, cy, sy = (float(v) for v in self._norm[:4])
        speed = self.gait.speed_mps
        p, vel = ts.pos_m[idx], ts.vel_mps[idx]
        px, py = p[:, 0], p[:, 1]
        head = torch.stack([(px - cx) / sx, (py - cy) / sy, vel[:, 0] / speed,
                            vel[:, 1] / speed, 1.0 - ts.walked_m[idx] / ts.budget_m[idx]],
                           dim=1).clamp(-1.0, 1.0).to(torch.float32)
        c = head.shape[0]
        if self._shared:
            one = torch.ones((c, 1), dtype=torch.float32, device=self.device)
            head = torch.cat([one, torch.zeros_like(one), head,
                              torch.zeros((c, 3), dtype=torch.float32, device=self.device)],
                             dim=1)
        ix = torch.round((px - x0) / dx).clamp(0, nx - 1).long()
        iy = torch.round((py - y0) / dy).clamp(0, ny - 1).long()
        rows = iy[:, None] + self._ar_k[None, :]  # (c, k)
        cols = ix[:, None] + self._ar_k[None, :]
        windows = ts.layers[idx[:, None, None, None], self._channels[None, :, None, None],
                            rows[:, None, :, None], cols[:, None, None, :]]
        parts = [head, windows.reshape(c, -1)]
        if self._crit_t.numel():
            at = (idx[:, None, None], rows[:, :, None], cols[:, None, :])
            mean_w, std_w = ts.mean_p[at], ts.std_p[at]
            crit = self._crit_t[:, None, None, None]
            p_stuck = torch.special.ndtr((crit - mean_w) / std_w)
            p_stuck = torch.where(std_w == 0, (mean_w < crit).to(p_stuck.dtype), p_stuck)
            parts.append(p_stuck.amax(dim=0).reshape(c, k * k).to(torch.float32))
        self.observations[idx] = torch.cat(parts, dim=1)

    # ------------------------------------------------------------------ results
    def finished(self):
        """(N,) bool tensor: the fields whose episode has ended (terminated or truncated)."""
        ts = self.tstate
        return ts.done | (ts.cycle >= self.max_episode_steps)

    def infos(self) -> dict:
        """Every field's info as (N,) tensors on the device (the numpy engine's keys)."""
        ts = self.tstate
        out = {"walked_m": ts.walked_m.clone(), "footsteps": ts.footsteps.clone(),
               "budget_left_m": ts.budget_m - ts.walked_m}
        for t, name in enumerate(self.term_names):
            out[f"reward/{name}"] = ts.terms[t].clone()
        return out

    def __repr__(self) -> str:
        return (f"TorchScoutCoverage(num_fields={self.num_fields}, "
                f"generator={self.generator!r}, device={self.device}, "
                f"dtype={self.dtype}, grid={self.grid.shape[1]}x{self.grid.shape[0]})")
