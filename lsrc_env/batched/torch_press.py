"""Many footsteps' press and fit as torch tensor operations (any device).

:func:`press_and_fit` is :func:`lsrc_env.sensing.batched.press_and_fit` for F footsteps at
once on tensors: the nugget and packing factors, the simulated press
(:func:`~lsrc_env.sensing._kernels.press_trace`), its sensor noise
(:func:`~lsrc_env.sensing._kernels.add_noise`, normals from
:mod:`lsrc_env.batched.torch_random`) and the penetration fit
(:func:`~lsrc_env.sensing._kernels.fit_press`), each compiled loop of the numba kernels
written as masked operations on (F, T) tensors padded to the longest trace the gait can
record (T from the gait alone, so no shape depends on the data):

- the force law on the 257-point penetration grid, the crust's snap (a running maximum of
  the kinematic depth, kept points compacted by a stable sort), the force limit's stop
  (the first grid point over it), the time grid and ``np.interp`` (``searchsorted``);
- the fit's running means (one cumulative sum of the edge-padded signal per footstep),
  the phases (first maximum, last sample under a level, first over it), the median of
  the sample-to-sample force steps (a sort), the hinge onset over every partition at once
  (reverse cumulative sums, the first minimum of the cost) and the weighted least squares.

Sums run in the kernels' order where the order is sequential (``torch.cumsum``); ``exp``,
``log1p``, ``log`` and ``cos``/``sin`` are torch's (within a few units in the last place of
the C library's), so the traces equal the numba kernel's to round-off and α̂ too (≤ 1e-12
relative, tested on random grounds with and without crust, nugget and packing factor).
R² as well except at the hinge's ties: where the best onset sits on a sample (partitions j
and j + 1 give the same model, equal costs but for round-off), the kernel's first minimum
of the cost depends on the last bit of the noise, and R² then counts that zero-leverage
sample or not (the same α̂; R² differs by ~1e-3; 5 of 2,000 random footsteps, 2026-12-24).
On the CPU it is slower than the numba kernel (≈170 against ≈25 µs per footstep, one
thread, 2,000 footsteps in one call): it is the GPU path.

A footstep the kernel refuses (a bad ground, a trace that cannot be fitted) is flagged on
the device; the caller then measures the step's footsteps with the numba kernel on the
host, which raises its error (:meth:`PressAndFit.__call__`).
"""

from __future__ import annotations

import math

import numpy as np

from lsrc_env.batched.torch_math import sqrt_rn
from lsrc_env.batched.torch_random import normal_pair
from lsrc_env.random import STREAM_NUGGET, STREAM_PACKING, STREAM_TRACE
from lsrc_env.sensing import _kernels as K
from lsrc_env.sensing.estimator import _END_FRACTION, _MIN_POINTS, _ONSET_FRACTION

__all__ = ["PressAndFit"]


class PressAndFit:
    """The press and fit of one gait and toe (``parameters``:
    :func:`~lsrc_env.sensing.batched.press_parameters`) on ``device``.

    Attributes:
        trace_len: T, the longest trace the gait records (samples).
    """

    def __init__(self, parameters: np.ndarray, floor_ncm3: float, device) -> None:
        import torch

        self.torch = torch
        self.device = device
        p = [float(v) for v in parameters]
        self.p = p
        self.floor = float(floor_ncm3)
        (self.area, self.k1, self.fb, self.k2, self.s, max_depth_m, self.max_force,
         speed, rate, approach_m, hold_s, self.log_sigma, self.force_noise,
         self.depth_noise, self.plane_noise) = p
        self.extra_s, self.offset = K._buckling_terms(self.k1, self.fb, self.k2, self.s)
        self.max_depth_cm = 100.0 * max_depth_m
        self.step_cm = 100.0 * speed / rate
        self.n_approach = math.ceil(100.0 * approach_m / self.step_cm)
        self.n_hold = round(hold_s * rate)
        self.n_retract = math.ceil(K.RETRACT_CM / self.step_cm)
        n_press_max = math.ceil(self.max_depth_cm / self.step_cm)
        self.trace_len = (self.n_approach + n_press_max + 1 + self.n_hold + self.n_retract)
        self.diameter = 2.0 * math.sqrt(self.area / math.pi)
        self.width_max = min(max(self.trace_len // 100, 3), K._MAX_SMOOTH) | 1
        self.grid = torch.arange(K.N_GRID, device=device)
        self.cols = torch.arange(self.trace_len, device=device)

    # ------------------------------------------------------------------ helpers
    def _softplus(self, x):
        torch = self.torch
        neg = torch.log1p(torch.exp(x))
        pos = x + torch.log1p(torch.exp(-x))
        out = torch.where(x < 0.0, neg, pos)
        return torch.where(x == 0.0, K._LOGE2, out)

    def _deformation(self, f):
        delta = f / self.k1
        if math.isfinite(self.fb):
            delta = delta + self.extra_s * (self._softplus((f - self.fb) / self.s)
                                            - self.offset)
        return delta

    @staticmethod
    def _take(x, i):
        """``x[f, i[f]]`` for (F, L) ``x`` and (F,) or (F, m) indices."""
        if i.dim() == 1:
            return x.gather(1, i[:, None])[:, 0]
        return x.gather(1, i)

    # ------------------------------------------------------------------ the press
    def _trace(self, a, sigma_c, h_c):
        """(depth_m, force_n) (F, T) noise-free traces and their lengths n (F,)."""
        torch = self.torch
        soil_max = torch.minimum(torch.full_like(a, self.max_depth_cm),
                                 1.001 * self.max_force / (a * self.area))
        spacing = soil_max / (K.N_GRID - 1)
        soil = self.grid[None, :].to(a.dtype) * spacing[:, None]
        soil[:, -1] = soil_max
        crusted = sigma_c > 0
        peak = torch.where(crusted, sigma_c * math.pi / 4.0 * K.CRUST_REFERENCE_DIAMETER_CM
                           * self.diameter, 0.0)[:, None]
        h = h_c[:, None]
        force = a[:, None] * self.area * soil
        safe_h = torch.where(h > 0, h, 1.0)
        elastic = force + peak * soil / safe_h
        drop = force + peak * torch.clamp(1.0 - (soil - h) / (K.CRUST_DROP_FRACTION * safe_h),
                                          min=0.0)
        force = torch.where(crusted[:, None], torch.where(soil <= h, elastic, drop), force)
        kin = soil + self._deformation(force)
        # The leg only moves down: keep point i if it goes deeper than every earlier one.
        reached = torch.cummax(kin, dim=1).values
        keep = torch.ones_like(kin, dtype=torch.bool)
        keep[:, 1:] = kin[:, 1:] > reached[:, :-1]
        keep |= ~crusted[:, None]
        n_kept = keep.sum(dim=1)
        order = torch.sort((~keep).to(torch.int8), dim=1, stable=True).indices
        force = force.gather(1, order)
        kin = kin.gather(1, order)
        col = self.grid[None, :]
        inside = col < n_kept[:, None]
        kin_sorted = torch.where(inside, kin, math.inf)
        # The force limit: the first kept point at or over it (index >= 1).
        hit = (force >= self.max_force) & inside & (col >= 1)
        first = torch.argmax(hit.to(torch.int8), dim=1).clamp(min=1)
        f1, f0 = self._take(force, first), self._take(force, first - 1)
        z1, z0 = self._take(kin, first), self._take(kin, first - 1)
        t = (self.max_force - f0) / (f1 - f0)
        stop_hit = torch.minimum(torch.full_like(a, self.max_depth_cm), z0 + t * (z1 - z0))
        stop = torch.where(hit.any(dim=1), stop_hit, self.max_depth_cm)
        step = self.step_cm
        n_press = torch.ceil(stop / step).long()
        n_p = self.n_approach + n_press + 1
        n = n_p + self.n_hold + self.n_retract
        i = self.cols[None, :]
        depth_cm = torch.minimum((i - self.n_approach).to(a.dtype) * step, stop[:, None])
        j = (torch.searchsorted(kin_sorted, depth_cm, right=True) - 1).clamp(min=0)
        j1 = (j + 1).clamp(max=K.N_GRID - 1)
        kj, kj1 = kin.gather(1, j), kin.gather(1, j1)
        fj, fj1 = force.gather(1, j), force.gather(1, j1)
        slope = (fj1 - fj) / (kj1 - kj)
        interp = torch.where(kj == depth_cm, fj, slope * (depth_cm - kj) + fj)
        last = self._take(force, n_kept - 1)[:, None]
        f_press = torch.where(depth_cm < kin[:, :1], 0.0,
                              torch.where(depth_cm >= self._take(kin, n_kept - 1)[:, None],
                                          last, interp))
        d_press = depth_cm / 100.0
        f_end = self._take(f_press, n_p - 1)
        unload = K.UNLOAD_STIFFNESS_RATIO * a * self.area
        rebound = torch.clamp(self._deformation(f_end) + f_end / unload, min=1e-9)
        in_hold = (i >= n_p[:, None]) & (i < (n_p + self.n_hold)[:, None])
        k_ret = (i - (n_p + self.n_hold)[:, None] + 1).to(a.dtype)
        retract_cm = stop[:, None] - step * k_ret
        d_ret = retract_cm / 100.0
        f_ret = torch.clamp(1.0 - (stop[:, None] - retract_cm) / rebound[:, None],
                            min=0.0) * f_end[:, None]
        press = i < n_p[:, None]
        depth = torch.where(press, d_press, torch.where(in_hold, (stop / 100.0)[:, None], d_ret))
        force_n = torch.where(press, f_press, torch.where(in_hold, f_end[:, None], f_ret))
        valid = i < n[:, None]
        depth = torch.where(valid, depth, 0.0)
        force_n = torch.where(valid, force_n, 0.0)
        return depth, force_n, n

    # ------------------------------------------------------------------ the fit
    def _running_mean(self, x, n, width):
        """Centred running mean over ``width`` samples of each row's first n (edge values
        repeated), as ``_kernels._running_mean``."""
        torch = self.torch
        half = width // 2
        length = self.trace_len + 2 * (self.width_max // 2)
        i = torch.arange(length, device=self.device)[None, :]
        src = torch.minimum(torch.clamp(i - half[:, None], min=0), (n - 1)[:, None])
        c = torch.cumsum(x.gather(1, src), dim=1)
        wf = width.to(x.dtype)[:, None]
        col = self.cols[None, :]
        hi = (width[:, None] - 1 + col).clamp(max=length - 1)
        lo = (col - 1).clamp(min=0).expand(x.shape[0], -1)
        out = (c.gather(1, hi) - c.gather(1, lo)) / wf
        first = c.gather(1, (width - 1)[:, None]) / wf
        return torch.where(col == 0, first, out)

    def _fit(self, z, f, n):
        """``(status, k [N/m], r2)`` (F,) of the traces (``fit_press``)."""
        torch = self.torch
        dtype = z.dtype
        col = self.cols[None, :]
        valid = col < n[:, None]
        width = torch.clamp(n // 100, min=3).clamp(max=K._MAX_SMOOTH) | 1
        zs = self._running_mean(z, n, width)
        fs = self._running_mean(f, n, width)
        i_top = torch.argmax(torch.where(valid, zs, -math.inf), dim=1)
        upto = col <= i_top[:, None]
        lowest = torch.where(upto, zs, math.inf).min(dim=1).values
        z_top = self._take(zs, i_top)
        rise = z_top - lowest
        status = torch.where(rise > 0, K.FIT_OK, K.FIT_NO_RISE)
        level0 = lowest + K._START_TOLERANCE * rise
        below = (zs <= level0[:, None]) & upto
        i_a = torch.where(below, col, -1).max(dim=1).values.clamp(min=0)
        span = upto & (col >= i_a[:, None])
        top = torch.cummax(torch.where(span, zs, -math.inf), dim=1).values
        retreat = torch.where(span, top - zs, 0.0).max(dim=1).values.clamp(min=0.0)
        f_max = torch.where(span, fs, -math.inf).max(dim=1).values
        ok = status == K.FIT_OK
        status = torch.where(ok & (retreat > K.MAX_RETREAT_FRACTION * rise), K.FIT_RETREAT,
                             status)
        ok = status == K.FIT_OK
        status = torch.where(ok & ~(f_max > 0), K.FIT_NO_FORCE, status)
        n_load = i_top - i_a + 1
        level = _END_FRACTION * f_max
        # Local index e (sample i_a + e) over the loading phase.
        e = col
        fs_local = fs.gather(1, (i_a[:, None] + e).clamp(max=self.trace_len - 1))
        in_load = e < n_load[:, None]
        under = in_load & (fs_local < level[:, None])
        i_end = torch.where(under, e, -1).max(dim=1).values
        ok = status == K.FIT_OK
        status = torch.where(ok & (i_end < 0), K.FIT_ABOVE_END, status)
        ie = i_end.clamp(min=0)
        fe = self._take(fs_local, ie)
        fe1 = self._take(fs_local, (ie + 1).clamp(max=self.trace_len - 1))
        has_next = (ie + 1 < n_load) & (fe1 > fe)
        frac = torch.where(has_next, (level - fe) / torch.where(has_next, fe1 - fe, 1.0), 0.0)
        stop = torch.where(frac > 0, ie + 2, ie + 1)
        w = torch.where(e <= ie[:, None], 1.0, torch.where(e < stop[:, None],
                                                            frac[:, None], 0.0)).to(dtype)
        f_on = _ONSET_FRACTION * f_max
        steps = torch.where(col[:, 1:] < n[:, None], (f[:, 1:] - f[:, :-1]).abs(), math.inf)
        ordered = torch.sort(steps, dim=1).values
        median = self._take(ordered, (n - 1) // 2)
        noise_n = K._MAD_TO_SIGMA * median / sqrt_rn(2.0 * width.to(dtype))
        f_on = torch.minimum(torch.maximum(f_on, K._ONSET_SIGMAS * noise_n), 0.5 * f_max)
        over = in_load & (fs_local >= f_on[:, None])
        i_det = torch.where(over, e, self.trace_len).min(dim=1).values
        i_det = torch.where(i_det >= n_load, 0, i_det)
        last_onset = torch.minimum(i_det, ie + 1 - _MIN_POINTS)
        ok = status == K.FIT_OK
        status = torch.where(ok & (last_onset < 0), K.FIT_TOO_SHORT, status)
        # The hinge onset over the partitions 0 … last of the local window [0, stop).
        idx = (i_a[:, None] + e).clamp(max=self.trace_len - 1)
        zl, fl = z.gather(1, idx), f.gather(1, idx)
        inwin = e < stop[:, None]
        z_ref = zl[:, :1]
        zi = torch.where(inwin, zl - z_ref, 0.0)
        fw = torch.where(inwin, fl, 0.0)
        ww = torch.where(inwin, w, 0.0)
        wz = ww * zi
        wf = ww * fw

        def rev(x):
            return torch.flip(torch.cumsum(torch.flip(x, (1,)), dim=1), (1,))
        s_w, s_z, s_zz = rev(ww), rev(wz), rev(wz * zi)
        s_f, s_fz, s_ff = rev(wf), rev(wf * zi), rev(wf * fw)
        slope = (s_w * s_fz - s_z * s_f) / (s_w * s_zz - s_z * s_z)
        crossing = (s_z * slope - s_f) / (s_w * slope)
        hi = zl - z_ref
        lo = torch.cat([hi[:, :1], hi[:, :-1]], dim=1)
        z0 = torch.where(torch.isfinite(crossing) & (slope > 0), crossing, hi)
        z0 = torch.minimum(torch.maximum(z0, lo), hi)
        num = s_fz - z0 * s_f
        den = s_zz - 2.0 * z0 * s_z + z0 * z0 * s_w
        gain = torch.where(den > 0, num * num / den, 0.0)
        sq = ww * fw * fw
        before = torch.cat(  # exclusive prefix sums, in order
[torch.zeros_like(sq[:, :1]), torch.cumsum(sq, dim=1)[:, :-1]], dim=1)
        cost = before + s_ff - gain
        allowed = e <= last_onset[:, None]
        cost = torch.where(allowed & (cost < math.inf), cost, math.inf)
        j = torch.argmin(cost, dim=1)
        found = self._take(cost, j) < math.inf
        j = torch.where(found, j, 0)
        z0_best = torch.where(found, self._take(z0, j), 0.0) + z_ref[:, 0]
        # Least squares through the onset over j … stop.
        fitwin = inwin & (e >= j[:, None])
        u = torch.where(fitwin, zl - z0_best[:, None], 0.0)
        wl = torch.where(fitwin, w, 0.0)
        wu = wl * u
        f_fit = torch.where(fitwin, fl, 0.0)

        def total(x):
            return torch.cumsum(x, dim=1)[:, -1]
        s_w, s_uu = total(wl), total(wu * u)
        s_uf, s_f = total(wu * f_fit), total(wl * f_fit)
        ok = status == K.FIT_OK
        status = torch.where(ok & ~(s_uu > 0), K.FIT_FLAT, status)
        k = s_uf / s_uu
        mean = s_f / s_w
        dev = torch.where(fitwin, f_fit - mean[:, None], 0.0)
        res = torch.where(fitwin, f_fit - k[:, None] * u, 0.0)
        ss_tot, ss_res = total(wl * dev * dev), total(wl * res * res)
        r2 = torch.where(ss_tot > 0, 1.0 - ss_res / ss_tot, 0.0)
        return status, k, r2

    # ------------------------------------------------------------------ the call
    def __call__(self, alpha, crust_strength, crust_thickness, k0, k1, index, lane,
                 nugget_sigma):
        """``(alpha_hat (F,), r2 (F,), ok)`` float64 tensors of F footsteps (the arguments
        of :func:`lsrc_env.sensing.batched.press_and_fit`, as tensors; keys int64 holding
        32 bits); ``ok`` a 0-d bool tensor: every footstep measured (else the caller
        measures them on the host, which raises the kernel's error)."""
        torch = self.torch
        a = alpha
        zn, _ = normal_pair(k0, k1, index, STREAM_NUGGET, lane)
        a = torch.where(nugget_sigma > 0,
                        a * torch.exp(nugget_sigma * zn - 0.5 * nugget_sigma * nugget_sigma), a)
        sc, hc = crust_strength, crust_thickness
        good = (torch.isfinite(a) & (a > 0) & torch.isfinite(sc) & (sc >= 0)
                & torch.isfinite(hc) & (hc >= 0) & ~((sc > 0) & (hc == 0)))
        a = torch.where(good, a, 1.0)
        sc = torch.where(good, sc, 0.0)
        hc = torch.where(good, hc, 0.0)
        if self.log_sigma > 0:
            xi, _ = normal_pair(k0, k1, index, STREAM_PACKING, lane)
            ls = self.log_sigma
            a = a * torch.exp(ls * xi - 0.5 * ls * ls)
        depth, force, n = self._trace(a, sc, hc)
        pairs = torch.arange(self.trace_len + 1, device=self.device)[None, :]
        z0, z1 = normal_pair(k0[:, None], k1[:, None], index[:, None], STREAM_TRACE,
                             lane[:, None], pairs)
        noise = torch.stack([z0, z1], dim=-1).reshape(a.shape[0], -1)  # normal j at [j]
        col = self.cols[None, :]
        plane = self.plane_noise * self._take(noise, 2 * n)
        force = force + noise[:, :self.trace_len] * self.force_noise
        depth_noise = noise.gather(1, (n[:, None] + col).clamp(max=noise.shape[1] - 1))
        depth = (depth + depth_noise * self.depth_noise) + plane[:, None]
        valid = col < n[:, None]
        depth = torch.where(valid, depth, 0.0)
        force = torch.where(valid, force, 0.0)
        status, k, r2 = self._fit(depth, force, n)
        reading = k / 100.0 / self.area
        ok = good & (status == K.FIT_OK)
        alpha_hat = torch.where(ok, torch.clamp(reading, min=self.floor), math.nan)
        return alpha_hat, torch.where(ok, r2, math.nan), ok.all()
