"""Measurement logs: the real scout export and a simple headered CSV.

Two formats are read (the format is detected from the first non-blank line):

(a) **Scout export** (what the Spirit scout publishes, one record per footstep), headerless CSV::

        x [m], y [m], z [m] (toe height), value, uncertainty, unit, source_name, unix_time [s]

    ``unit`` is ``N/m`` when ``value`` is the raw force-depth slope k of one toe (source_name
    ``Stiffness``); it is converted to penetration resistance per unit area with the toe's
    contact area, α [N/cm³] = k [N/m] / 100 / A [cm²] (Spirit's rubber toe: A ≈ 8.6 cm²).
    ``N/cm^3`` (or ``N/cm3``) rows already hold α. A row with unit ``1`` (source_name ``R2``)
    carries the coefficient of determination R² of the footstep at the same position; this is
    how :func:`write_scout_log` keeps the model-fitness information in the scout format.
    A log may start with a blank line.

(b) **Headered CSV** with columns ``x,y,alpha_ncm3`` (or ``x,y,k_n_per_m``, converted with the
    toe area) and optionally ``r2``.

Every problem raises :class:`LogFormatError` naming the file, the line and what is wrong.
Writers are atomic: the file appears complete or not at all.
"""

from __future__ import annotations

import csv
import io
import math
import os
import tempfile
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

SPIRIT_TOE_AREA_CM2 = 8.6
"""Contact area of Spirit's rubber toe (cm²); reproduces the paper's 0.6-1.8 N/cm³ averages."""

SCOUT_FIELDS = ("x", "y", "z", "value", "uncertainty", "unit", "source_name", "unix_time")
_ALPHA_UNITS = {"n/cm^3", "n/cm3", "n/cm³"}
_SLOPE_UNITS = {"n/m"}
_R2_UNITS = {"1", "r2", ""}


class LogFormatError(ValueError):
    """A measurement log that cannot be read; the message names file, line and problem."""

    def __init__(self, path: str | os.PathLike, line: int | None, problem: str):
        where = f"{path}" if line is None else f"{path}, line {line}"
        super().__init__(f"{where}: {problem}")
        self.path = str(path)
        self.line = line
        self.problem = problem


@dataclass(frozen=True)
class MeasurementLog:
    """Strength measurements of one log, in the public units.

    Attributes:
        xy_m: (n, 2) footstep positions, metres, world frame.
        alpha_ncm3: (n,) penetration resistance per unit area, N/cm³.
        r2: (n,) coefficient of determination of each footstep's linear fit; NaN where unknown.
        z_m: (n,) toe height, metres (NaN where unknown).
        unix_time_s: (n,) time stamps, seconds (NaN where unknown).
    """

    xy_m: np.ndarray
    alpha_ncm3: np.ndarray
    r2: np.ndarray
    z_m: np.ndarray
    unix_time_s: np.ndarray

    def __len__(self) -> int:
        return len(self.alpha_ncm3)

    @property
    def has_r2(self) -> bool:
        """True when at least one footstep carries an R² value."""
        return bool(np.isfinite(self.r2).any())

    def bounding_box(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) of the footstep positions, metres."""
        return (
            float(self.xy_m[:, 0].min()),
            float(self.xy_m[:, 0].max()),
            float(self.xy_m[:, 1].min()),
            float(self.xy_m[:, 1].max()),
        )


def _check_toe_area(toe_area_cm2: float | None) -> None:
    if toe_area_cm2 is not None and not (math.isfinite(toe_area_cm2) and toe_area_cm2 > 0):
        raise ValueError(f"toe_area_cm2 must be a positive number of cm², got {toe_area_cm2!r}")


def _float(path, lineno: int, name: str, text: str, finite: bool = True) -> float:
    try:
        value = float(text)
    except ValueError:
        raise LogFormatError(path, lineno, f"field '{name}' is not a number: {text!r}") from None
    if finite and not math.isfinite(value):
        raise LogFormatError(path, lineno, f"field '{name}' is not finite: {text!r}")
    return value


def _slope_to_alpha(path, lineno: int, k_n_per_m: float, toe_area_cm2: float | None) -> float:
    if toe_area_cm2 is None:
        raise LogFormatError(
            path,
            lineno,
            "value is a raw slope in N/m but no toe area was given; pass toe_area_cm2 "
            f"(--toe-area-cm2), e.g. {SPIRIT_TOE_AREA_CM2} for Spirit's rubber toe",
        )
    return k_n_per_m / 100.0 / toe_area_cm2


def read_measurement_log(
    path: str | os.PathLike, toe_area_cm2: float | None = SPIRIT_TOE_AREA_CM2
) -> MeasurementLog:
    """Read a scout export or a headered ``x,y,alpha_ncm3[,r2]`` CSV.

    Args:
        path: the log file.
        toe_area_cm2: contact area used to convert raw slopes (N/m) to α (N/cm³). ``None`` makes
            any raw-slope row an error.

    Returns:
        The strength measurements (R² rows of a scout export are matched to the strength record
        of the same footstep).

    Raises:
        LogFormatError: malformed row, unknown unit, missing toe area, empty log.
        FileNotFoundError: the file does not exist.
    """
    _check_toe_area(toe_area_cm2)
    path = Path(path)
    with open(path, newline="", encoding="utf-8") as f:
        text = f.read()
    lines = text.splitlines()
    first = next((i for i, line in enumerate(lines) if line.strip()), None)
    if first is None:
        raise LogFormatError(path, None, "the log is empty (no measurement rows)")
    head = next(csv.reader([lines[first]]))
    try:
        float(head[0])
        is_scout = True
    except (ValueError, IndexError):
        is_scout = False
    if is_scout:
        return _read_scout(path, lines, first, toe_area_cm2)
    return _read_headered(path, lines, first, toe_area_cm2)


def _read_scout(path, lines, first, toe_area_cm2) -> MeasurementLog:
    rows: list[tuple[float, float, float, float, float]] = []  # x, y, z, alpha, t
    r2_rows: list[tuple[float, float, float, float]] = []  # x, y, t, r2
    for lineno0, fields in enumerate(csv.reader(lines[first:]), start=first + 1):
        if not fields or all(not f.strip() for f in fields):
            continue
        if len(fields) != len(SCOUT_FIELDS):
            raise LogFormatError(
                path,
                lineno0,
                f"expected {len(SCOUT_FIELDS)} fields ({','.join(SCOUT_FIELDS)}), "
                f"got {len(fields)}",
            )
        x, y, z, value = (
            _float(path, lineno0, n, t) for n, t in zip(SCOUT_FIELDS[:4], fields[:4])
        )
        unit = fields[5].strip()
        source = fields[6].strip().lower()
        t = _float(path, lineno0, "unix_time", fields[7], finite=False)
        u = unit.lower().replace(" ", "")
        if source in ("r2", "fitness") or (u in _R2_UNITS and source not in ("stiffness",)):
            if u not in _R2_UNITS:
                raise LogFormatError(path, lineno0, f"R² row with unit {unit!r}; expected '1'")
            # R² can be negative for a fit through the origin, never above 1.
            if value > 1.0 + 1e-9:
                raise LogFormatError(path, lineno0, f"R² value {value} is above 1")
            r2_rows.append((x, y, t, value))
            continue
        if u in _SLOPE_UNITS:
            alpha = _slope_to_alpha(path, lineno0, value, toe_area_cm2)
        elif u in _ALPHA_UNITS:
            alpha = value
        else:
            raise LogFormatError(
                path,
                lineno0,
                f"unknown unit {unit!r}; allowed: 'N/m' (raw slope), 'N/cm^3', '1' (R²)",
            )
        if alpha <= 0:
            raise LogFormatError(path, lineno0, f"strength must be positive, got {value} {unit}")
        rows.append((x, y, z, alpha, t))
    if not rows:
        raise LogFormatError(path, None, "the log has no strength rows (unit N/m or N/cm^3)")
    arr = np.asarray(rows, dtype=float)
    r2 = np.full(len(arr), np.nan)
    if r2_rows:
        # An R² record belongs to the strength record at the same footstep (position and time).
        keys = {(round(x, 6), round(y, 6)): i for i, (x, y, *_rest) in enumerate(rows)}
        for x, y, _t, v in r2_rows:
            i = keys.get((round(x, 6), round(y, 6)))
            if i is not None:
                r2[i] = v
    return MeasurementLog(
        xy_m=arr[:, :2].copy(), alpha_ncm3=arr[:, 3].copy(), r2=r2, z_m=arr[:, 2].copy(),
        unix_time_s=arr[:, 4].copy(),
    )


def _read_headered(path, lines, first, toe_area_cm2) -> MeasurementLog:
    reader = csv.reader(lines[first:])
    header = [h.strip().lower() for h in next(reader)]
    missing = [c for c in ("x", "y") if c not in header]
    if "alpha_ncm3" in header:
        value_col, is_slope = "alpha_ncm3", False
    elif "k_n_per_m" in header:
        value_col, is_slope = "k_n_per_m", True
    else:
        missing.append("alpha_ncm3")
    if missing:
        raise LogFormatError(
            path,
            first + 1,
            f"header lacks column(s) {missing}; expected x,y,alpha_ncm3[,r2] "
            "or a headerless scout export",
        )
    idx = {name: header.index(name) for name in header}
    has_r2 = "r2" in idx
    xs, ys, alphas, r2s = [], [], [], []
    for lineno0, fields in enumerate(reader, start=first + 2):
        if not fields or all(not f.strip() for f in fields):
            continue
        if len(fields) != len(header):
            raise LogFormatError(
                path,
                lineno0,
                f"expected {len(header)} fields ({','.join(header)}), got {len(fields)}",
            )
        x = _float(path, lineno0, "x", fields[idx["x"]])
        y = _float(path, lineno0, "y", fields[idx["y"]])
        v = _float(path, lineno0, value_col, fields[idx[value_col]])
        alpha = _slope_to_alpha(path, lineno0, v, toe_area_cm2) if is_slope else v
        if alpha <= 0:
            raise LogFormatError(path, lineno0, f"{value_col} must be positive, got {v}")
        r2 = np.nan
        if has_r2 and fields[idx["r2"]].strip():
            r2 = _float(path, lineno0, "r2", fields[idx["r2"]])
            if r2 > 1.0 + 1e-9:
                raise LogFormatError(path, lineno0, f"r2 value {r2} is above 1")
        xs.append(x)
        ys.append(y)
        alphas.append(alpha)
        r2s.append(r2)
    if not xs:
        raise LogFormatError(path, None, "the log has a header but no measurement rows")
    n = len(xs)
    return MeasurementLog(
        xy_m=np.column_stack([xs, ys]).astype(float),
        alpha_ncm3=np.asarray(alphas, dtype=float),
        r2=np.asarray(r2s, dtype=float),
        z_m=np.full(n, np.nan),
        unix_time_s=np.full(n, np.nan),
    )


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically (temporary file in the same folder, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_scout_log(
    path: str | os.PathLike,
    xy_m: np.ndarray,
    k_n_per_m: np.ndarray,
    r2: np.ndarray | None = None,
    z_m: np.ndarray | None = None,
    unix_time_s: np.ndarray | None = None,
    uncertainty_n_per_m: np.ndarray | None = None,
) -> None:
    """Write footsteps in the scout export format (atomic).

    Each footstep becomes one ``Stiffness`` record with the raw slope in N/m, followed (when
    ``r2`` is given) by one ``R2`` record of unit ``1`` at the same position and time.

    Args:
        path: output file.
        xy_m: (n, 2) footstep positions, metres.
        k_n_per_m: (n,) raw force-depth slopes, N/m.
        r2: (n,) fit R² per footstep, optional.
        z_m: (n,) toe heights, metres (default 0).
        unix_time_s: (n,) time stamps, seconds (default 0, 1, 2, ...).
        uncertainty_n_per_m: (n,) slope uncertainty, N/m (default 0).
    """
    xy_m = np.asarray(xy_m, dtype=float).reshape(-1, 2)
    n = len(xy_m)
    k = np.asarray(k_n_per_m, dtype=float).reshape(n)
    z = np.zeros(n) if z_m is None else np.asarray(z_m, dtype=float).reshape(n)
    t = np.arange(n, dtype=float) if unix_time_s is None else np.asarray(unix_time_s).reshape(n)
    u = np.zeros(n) if uncertainty_n_per_m is None else np.asarray(uncertainty_n_per_m).reshape(n)
    r = None if r2 is None else np.asarray(r2, dtype=float).reshape(n)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    for i in range(n):
        x, y = xy_m[i]
        w.writerow([repr(x), repr(y), repr(z[i]), repr(k[i]), repr(u[i]), "N/m", "Stiffness",
                    repr(t[i])])
        if r is not None and np.isfinite(r[i]):
            w.writerow([repr(x), repr(y), repr(z[i]), repr(r[i]), "0.0", "1", "R2", repr(t[i])])
    atomic_write_text(path, buf.getvalue())


def write_alpha_csv(
    path: str | os.PathLike, xy_m: np.ndarray, alpha_ncm3: np.ndarray, r2: Iterable | None = None
) -> None:
    """Write the headered ``x,y,alpha_ncm3[,r2]`` format (atomic)."""
    xy_m = np.asarray(xy_m, dtype=float).reshape(-1, 2)
    a = np.asarray(alpha_ncm3, dtype=float).reshape(len(xy_m))
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    if r2 is None:
        w.writerow(["x", "y", "alpha_ncm3"])
        for (x, y), v in zip(xy_m, a):
            w.writerow([repr(x), repr(y), repr(v)])
    else:
        r = np.asarray(list(r2), dtype=float).reshape(len(xy_m))
        w.writerow(["x", "y", "alpha_ncm3", "r2"])
        for (x, y), v, q in zip(xy_m, a, r):
            w.writerow([repr(x), repr(y), repr(v), "" if not np.isfinite(q) else repr(q)])
    atomic_write_text(path, buf.getvalue())
