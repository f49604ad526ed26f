"""Penetration resistance α̂_z and model fitness R² from one force–depth trace.

The granular model of SPEC §3 is linear through the contact point, f̂(z) = A·α_z·z, with z
the depth below the point where the toe first touches the ground. One trace (approach,
contact, press, hold, retract) is reduced to one estimate:

1. **Loading phase**: from the start of the last descent (the last minimum of depth before
   the deepest point) to the deepest point.
2. **End of loading**: the last sample below ``end_fraction``·F_max (the scout firmware's
   0.95·F_max), so the plateau of a force-limited press and the hold are left out. The crossing
   is interpolated and the boundary sample weighted by its fraction inside the window; this
   keeps the estimate a continuous function of the trace, so a stiffer ground cannot read
   softer because a sample moved across the threshold.
3. **Contact onset**: the change point z₀ of the hinge model f = 0 before contact,
   f = k·(z − z₀) after it, by least squares over the loading phase, with z₀ continuous and
   no deeper than the first crossing of the onset threshold (contact must come before the
   force reaches it). The threshold is min(``onset_force_n``, 0.5·F_max) when an absolute
   value is given (the scout firmware uses 12 N), otherwise ``onset_fraction``·F_max, which
   scales to a bench penetrometer whose forces are only a few newtons; it is raised to three
   times the (smoothed) white-noise level so that noise in the approach cannot trigger it.
4. **Fit**: least squares through the origin on (z − z₀, f) over onset…end,
   R² = 1 − SS_res/SS_tot (SS_tot about the window mean), α [N/cm³] = k [N/m] / 100 / A [cm²].

:func:`read_traveler_trace` reads the raw traces of the lab's Traveler leg penetrometer.
"""

from __future__ import annotations

import csv
import math
import numbers
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lsrc_env.errors import FileFormatError, check_memory, clip_text
from lsrc_env.sensing import _kernels

_MIN_POINTS = 8
_ONSET_FRACTION = 0.1  # default relative onset threshold (of F_max)
_END_FRACTION = 0.95  # default end of loading (of F_max): the scout firmware's


class TraceFormatError(FileFormatError):
    """A trace file that cannot be read; the message names file, line and problem."""



def alpha_from_slope(k_n_per_m, toe_area_cm2):
    """Strength α [N/cm³] from a force–depth slope k [N/m] and a toe area A [cm²]:
    α = k / 100 / A (1 N/m = 0.01 N/cm). Scalars or arrays."""
    return k_n_per_m / 100.0 / toe_area_cm2


def slope_from_alpha(alpha_ncm3, toe_area_cm2):
    """The force–depth slope k [N/m] of strength α [N/cm³] under a toe of area A [cm²]
    (the inverse of :func:`alpha_from_slope`)."""
    return alpha_ncm3 * 100.0 * toe_area_cm2

@dataclass(frozen=True)
class ForceDepthTrace:
    """One footstep as the sensors report it.

    Attributes:
        t_s: (T,) sample times [s].
        depth_m: (T,) toe depth below the estimated ground plane [m], positive downward; for a
            compliant toe it includes the toe's own deformation.
        force_n: (T,) normal ground reaction force [N], positive pushing the toe up.
    """

    t_s: np.ndarray
    depth_m: np.ndarray
    force_n: np.ndarray

    def __post_init__(self) -> None:
        for name in ("t_s", "depth_m", "force_n"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.ndim != 1:
                raise ValueError(f"{name} must be 1-D, got shape {arr.shape}")
            object.__setattr__(self, name, arr)
        if not self.t_s.shape == self.depth_m.shape == self.force_n.shape:
            raise ValueError(
                "t_s, depth_m and force_n must have the same length, got "
                f"{self.t_s.size}, {self.depth_m.size}, {self.force_n.size}"
            )


@dataclass(frozen=True)
class PenetrationEstimate:
    """Result of one footstep's linear fit.

    Attributes:
        k_n_per_m: raw force–depth slope of the toe [N/m].
        alpha_ncm3: penetration resistance per unit area α̂_z [N/cm³].
        r2: coefficient of determination of the fit through the origin (can be negative).
        i_start: index of the contact onset in the input arrays.
        i_end: index of the last fully weighted sample of the fit window (inclusive).
        n_points: number of samples in ``i_start..i_end``.
        depth0_m: depth at the contact onset in the input's frame [m]; the fit uses depth
            measured from here.
    """

    k_n_per_m: float
    alpha_ncm3: float
    r2: float
    i_start: int
    i_end: int
    n_points: int
    depth0_m: float


def _real(value: object, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    return float(value)


def _signal(values: object, name: str) -> np.ndarray:
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as err:
        raise TypeError(f"{name} must be a 1-D array of numbers") from err
    if arr.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        i = int(np.argmin(np.isfinite(arr)))
        raise ValueError(f"{name} must be finite; found {arr[i]} at index {i}")
    return np.ascontiguousarray(arr)  # one array layout for the compiled fit


def estimate_penetration(
    depth_m: np.ndarray,
    force_n: np.ndarray,
    toe_area_cm2: float,
    *,
    onset_force_n: float | None = None,
    onset_fraction: float = _ONSET_FRACTION,
    end_fraction: float = _END_FRACTION,
    min_points: int = _MIN_POINTS,
) -> PenetrationEstimate:
    """Fit f = A·α·(z − z₀) to the loading phase of one press (see the module docstring).

    Args:
        depth_m: (T,) toe depth [m], positive downward, in any fixed frame (the onset is found
            here, so a ground-plane offset does not matter). Must increase during loading.
        force_n: (T,) normal force [N], zero (up to noise) before contact.
        toe_area_cm2: projected contact area A of the toe [cm²], > 0.
        onset_force_n: absolute onset threshold [N] (the scout firmware: 12 N); the threshold
            is then min(onset_force_n, 0.5·F_max). None: ``onset_fraction``·F_max.
        onset_fraction: relative onset threshold, 0 < onset_fraction < end_fraction.
        end_fraction: the window ends at the last sample below end_fraction·F_max, in (0, 1].
        min_points: smallest number of samples the fit may use, ≥ 3.

    Returns:
        The estimate; indices refer to the input arrays.

    Raises:
        ValueError: arrays of different length, too short, non-finite, depth that does not
            increase (or retreats) during loading, no positive force, a force that falls as
            the toe goes deeper (a slope k <= 0: no resistance to read), bad thresholds.
        TypeError: non-numeric arguments.
    """
    area = _real(toe_area_cm2, "toe_area_cm2")
    if not (math.isfinite(area) and area > 0):
        raise ValueError(f"toe_area_cm2 must be finite and > 0, got {area}")
    if isinstance(min_points, bool) or not isinstance(min_points, numbers.Integral):
        raise TypeError(f"min_points must be an int, got {type(min_points).__name__}")
    if min_points < 3:
        raise ValueError(f"min_points must be >= 3, got {min_points}")
    end_fraction = _real(end_fraction, "end_fraction")
    if not 0 < end_fraction <= 1:
        raise ValueError(f"end_fraction must be in (0, 1], got {end_fraction}")
    onset_fraction = _real(onset_fraction, "onset_fraction")
    if not 0 < onset_fraction < end_fraction:
        raise ValueError(
            f"onset_fraction must be in (0, end_fraction={end_fraction}), got {onset_fraction}"
        )
    if onset_force_n is not None:
        onset_force_n = _real(onset_force_n, "onset_force_n")
        if not onset_force_n > 0:
            raise ValueError(f"onset_force_n must be > 0 or None, got {onset_force_n}")
    z = _signal(depth_m, "depth_m")
    f = _signal(force_n, "force_n")
    if z.size != f.size:
        raise ValueError(f"depth_m and force_n must have the same length, got {z.size}, {f.size}")
    if z.size < min_points:
        raise ValueError(f"a trace needs at least {min_points} samples, got {z.size}")
    est = _fit_press(z, f, area, onset_force_n, onset_fraction, end_fraction, int(min_points))
    if not est.k_n_per_m > 0:
        # Soil pushes the toe up harder the deeper it goes; a falling force is a sign error
        # (force pulling down) or no contact, and a negative strength would be mapped.
        raise ValueError(f"the force falls as the toe goes deeper (slope "
                         f"{est.k_n_per_m:.4g} N/m over the loading phase): no penetration "
                         "resistance to read; force_n must be positive pushing the toe up")
    return est


def _fit_press(z: np.ndarray, f: np.ndarray, area: float, onset_force_n: float | None = None,
               onset_fraction: float = _ONSET_FRACTION, end_fraction: float = _END_FRACTION,
               min_points: int = _MIN_POINTS) -> PenetrationEstimate:
    """:func:`estimate_penetration` on validated arguments: finite contiguous float64 (T,)
    arrays of equal length ≥ ``min_points`` and checked thresholds (the footstep simulator
    calls this directly). The fit is the compiled
    :func:`~lsrc_env.sensing._kernels.fit_press`; raises the same ValueErrors about the
    trace's shape of loading."""
    status, k, r2, i_start, i_end, z0, extra1, extra2 = _kernels.fit_press(
        z, f, 0.0 if onset_force_n is None else onset_force_n, onset_fraction, end_fraction,
        min_points)
    if status != _kernels.FIT_OK:
        raise ValueError(_fit_error(status, extra1, extra2, min_points))
    return PenetrationEstimate(
        k_n_per_m=k,
        alpha_ncm3=alpha_from_slope(k, area),
        r2=r2,
        i_start=i_start,
        i_end=i_end,
        n_points=i_end - i_start + 1,
        depth0_m=z0,
    )


def _fit_error(status: int, extra1: float, extra2: float, min_points: int) -> str:
    """The message of a failed :func:`~lsrc_env.sensing._kernels.fit_press` status."""
    if status == _kernels.FIT_NO_RISE:
        return ("depth_m never increases before its deepest point; depth must be positive "
                "downward (pass depth, not height)")
    if status == _kernels.FIT_RETREAT:
        return (f"depth_m is not monotone during loading: it retreats by {extra1:.4g} m within "
                f"a {extra2:.4g} m press (allowed: {_kernels.MAX_RETREAT_FRACTION:.0%})")
    if status == _kernels.FIT_NO_FORCE:
        return "force_n never rises above zero during loading"
    if status == _kernels.FIT_ABOVE_END:
        return "force_n is above the end-of-loading threshold from the first sample"
    if status == _kernels.FIT_TOO_SHORT:
        return f"the loading phase has only {int(extra1)} samples, need >= {min_points}"
    return "depth_m does not change within the fit window"


_TRAVELER_COLUMNS = ("time", "toeforce_y", "toe_position_y")
#: Memory the trace reader holds per byte of trace [bytes]: a sample row has at least
#: 2 bytes per column (17 columns) and keeps three floats in a tuple (~130 bytes).
_READ_BYTES_PER_FILE_BYTE = 8


def read_traveler_trace(path: str | os.PathLike) -> ForceDepthTrace:
    """Read a raw Traveler leg-penetrometer trace (``tests/data/traveler_penetration``).

    Format: line 1 the names of the experiment settings, line 2 their values, line 3 the column
    header (``time, toeforce_x, toeforce_y, ..., toe_position_y, ...``), then one sample per
    line; units s, N, m, ``toe_position_y`` negative downward. As in the lab's analysis,
    depth z = −(toe_y − toe_y[0]) (positive downward, zero at the starting height, which is
    the ground surface within a few mm) and force F = toeforce_y − toeforce_y[0] (the leg's
    vertical force estimate, zeroed at rest, positive pushing the toe up).

    Args:
        path: the CSV file.

    Returns:
        The trace in SI units.

    Raises:
        TraceFormatError: not UTF-8 text, missing header lines or columns, a row with the
            wrong number of fields or a field too long for a CSV, a non-numeric or non-finite
            value, or fewer than two samples; the message names the file and the 1-based
            line.
        TooLargeError: a file too large to read within the memory limit.
        FileNotFoundError: no such file.
    """
    path = Path(path)
    if path.is_dir():
        raise TraceFormatError(path, None, "a directory, not a trace file")
    size = path.stat().st_size
    check_memory(size * _READ_BYTES_PER_FILE_BYTE, f"reading the trace {path} ({size} bytes)",
                 "is it one press of a Traveler leg?")
    try:
        return _read_traveler_rows(path)
    except UnicodeDecodeError as err:
        raise TraceFormatError(path, None, f"not a UTF-8 text file ({err.reason} at byte "
                                           f"{err.start})") from None


def _read_traveler_rows(path: Path) -> ForceDepthTrace:
    """:func:`read_traveler_trace` on an existing file (decoding errors raise)."""
    with path.open(newline="", encoding="utf-8") as fh:
        rows = _CheckedRows(path, csv.reader(fh))
        for line in (1, 2):
            if next(rows, None) is None:
                raise TraceFormatError(path, line, "missing the settings lines before the header")
        header = next(rows, None)
        if header is None:
            raise TraceFormatError(path, 3, "missing the column header")
        names = [h.strip() for h in header]
        missing = [c for c in _TRAVELER_COLUMNS if c not in names]
        if missing:
            raise TraceFormatError(path, 3, f"column header lacks {', '.join(missing)}")
        cols = [names.index(c) for c in _TRAVELER_COLUMNS]
        values: list[tuple[float, ...]] = []
        for line, row in enumerate(rows, start=4):
            if not row or all(not cell.strip() for cell in row):
                continue
            if len(row) != len(names):
                raise TraceFormatError(
                    path, line, f"expected {len(names)} fields, got {len(row)}"
                )
            try:
                sample = tuple(float(row[c]) for c in cols)
            except ValueError:
                bad = next(c for c in cols if not _is_float(row[c]))
                raise TraceFormatError(
                    path, line, f"{names[bad]} is not a number: {clip_text(row[bad])}"
                ) from None
            if not all(math.isfinite(v) for v in sample):
                raise TraceFormatError(path, line, f"non-finite value in {sample}")
            values.append(sample)
    if len(values) < 2:
        raise TraceFormatError(path, None, f"needs at least 2 samples, got {len(values)}")
    t, fy, y = np.array(values).T
    return ForceDepthTrace(t_s=t, depth_m=-(y - y[0]), force_n=fy - fy[0])


class _CheckedRows:
    """A csv reader whose errors (a field longer than csv's limit, a NUL byte) raise
    :class:`TraceFormatError` naming the file and the line."""

    def __init__(self, path: Path, reader) -> None:
        self._path, self._reader = path, reader

    def __iter__(self):
        return self

    def __next__(self) -> list[str]:
        try:
            return next(self._reader)
        except csv.Error as err:
            # line_num counts the lines read, the failing one included
            raise TraceFormatError(self._path, self._reader.line_num,
                                   f"not a CSV row ({err})") from None


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
