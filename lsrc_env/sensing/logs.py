"""Measurement logs: the real scout export and a simple headered CSV.

Two formats are read. The first non-blank line decides: if none of its fields is a number it
is the header of format (b), otherwise the file is a scout export (a).

(a) **Scout export** (what the Spirit scout publishes, one record per footstep), headerless CSV::

        x [m], y [m], z [m] (toe height), value, uncertainty, unit, source_name, unix_time [s]

    ``unit`` is ``N/m`` when ``value`` is the raw force-depth slope k of one toe (source_name
    ``Stiffness``); it is converted to penetration resistance per unit area with the toe's
    contact area, α [N/cm³] = k [N/m] / 100 / A [cm²]. The export is Spirit's, so the default
    area is Spirit's rubber toe (8.6 cm²). ``N/cm^3`` (or ``N/cm3``, ``N/cm³``) rows already
    hold α. A row with unit ``1`` (source_name ``R2``) carries the coefficient of
    determination R² of the footstep with the same x, y and unix_time; this is how
    :func:`write_scout_log` keeps the model-fitness information in the scout format. A log
    may start with a blank line; ``unix_time`` may be ``nan`` (unknown).

(b) **Headered CSV** with columns ``x,y,alpha_ncm3`` and optionally ``r2`` (empty or ``nan``:
    not measured). A ``k_n_per_m`` column instead of ``alpha_ncm3`` holds raw slopes; it names
    no robot, so it needs an explicit toe area.

Every problem raises :class:`LogFormatError` naming the file, the 1-based line and what is
wrong; a log too large to read within the memory limit is refused before it is parsed
(:data:`READ_BYTES_PER_FILE_BYTE`). Writers are atomic: the file appears complete or not at
all.
"""

from __future__ import annotations

import csv
import io
import itertools
import math
import os
from collections import defaultdict, deque
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lsrc_env.errors import FileFormatError, check_memory, clip_text
from lsrc_env.fileio import atomic_write_text
from lsrc_env.sensing.estimator import alpha_from_slope
from lsrc_env.sensing.footstep import SPIRIT_TOE

__all__ = [
    "SCOUT_FIELDS",
    "SPIRIT_TOE_AREA_CM2",
    "LogFormatError",
    "MeasurementLog",
    "read_measurement_log",
    "write_alpha_csv",
    "write_scout_log",
]

SPIRIT_TOE_AREA_CM2 = SPIRIT_TOE.area_cm2
"""Contact area of Spirit's rubber toe (cm²); reproduces the paper's 0.6-1.8 N/cm³ averages."""

SCOUT_FIELDS = ("x", "y", "z", "value", "uncertainty", "unit", "source_name", "unix_time")
HEADERED_COLUMNS = ("x", "y", "alpha_ncm3", "k_n_per_m", "r2")
_ALPHA_UNITS = {"n/cm^3", "n/cm3", "n/cm³"}
_SLOPE_UNITS = {"n/m"}
_R2_UNITS = {"1"}
_UNITS_ALLOWED = "'N/m' (raw slope), 'N/cm^3' (strength), '1' (R²)"

#: Memory the reader holds per byte of log [bytes]: the shortest row (``0,0,1``, 6 bytes)
#: keeps four floats in lists (~130 bytes) until the arrays are built.
READ_BYTES_PER_FILE_BYTE = 24


class LogFormatError(FileFormatError):
    """A measurement log that cannot be read; the message names file, line and problem."""


@dataclass(frozen=True, eq=False)
class MeasurementLog:
    """Strength measurements of one log, in the public units.

    Attributes:
        xy_m: (n, 2) footstep positions, metres, world frame.
        alpha_ncm3: (n,) penetration resistance per unit area, N/cm³ (> 0).
        r2: (n,) coefficient of determination of each footstep's linear fit; NaN where unknown.
        z_m: (n,) toe height, metres (NaN where unknown).
        unix_time_s: (n,) time stamps, seconds (NaN where unknown).
        kind: ``"scout"`` (headerless export) or ``"headered"``.
        toe_area_cm2: the area that converted raw slopes, cm²; None if the log held none.
    """

    xy_m: np.ndarray
    alpha_ncm3: np.ndarray
    r2: np.ndarray
    z_m: np.ndarray
    unix_time_s: np.ndarray
    kind: str
    toe_area_cm2: float | None

    def __len__(self) -> int:
        return len(self.alpha_ncm3)

    @property
    def has_r2(self) -> bool:
        """True when at least one footstep carries an R² value."""
        return bool(np.isfinite(self.r2).any())

    def bounding_box(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) of the footstep positions, metres."""
        (xmin, ymin), (xmax, ymax) = self.xy_m.min(axis=0), self.xy_m.max(axis=0)
        return float(xmin), float(xmax), float(ymin), float(ymax)


def _check_toe_area(toe_area_cm2: float | None) -> None:
    if toe_area_cm2 is None:
        return
    if isinstance(toe_area_cm2, bool) or not isinstance(toe_area_cm2, (int, float, np.number)):
        raise TypeError(f"toe_area_cm2 must be a number of cm² or None, got "
                        f"{type(toe_area_cm2).__name__}")
    if not (math.isfinite(toe_area_cm2) and toe_area_cm2 > 0):
        raise ValueError(f"toe_area_cm2 must be a positive finite number of cm², got "
                         f"{float(toe_area_cm2)!r}")  # 50.0, not np.float64(50.0)


def _number(path, line: int, name: str, text: str, allow_nan: bool = False) -> float:
    """One numeric field: finite, or NaN where ``allow_nan`` (never ±inf)."""
    try:
        value = float(text)
    except ValueError:
        raise LogFormatError(path, line, f"field '{name}' is not a number: "
                                         f"{clip_text(text)}") from None
    if math.isinf(value) or (math.isnan(value) and not allow_nan):
        raise LogFormatError(path, line, f"field '{name}' is not finite: {clip_text(text)}")
    return value


def _r2_value(path, line: int, name: str, text: str) -> float:
    # R² can be negative for a fit through the origin, never above 1.
    value = _number(path, line, name, text, allow_nan=True)
    if value > 1.0:
        raise LogFormatError(path, line, f"R² value {value} is above 1")
    return value


def _strength(path, line: int, value: float, what: str) -> float:
    if value <= 0:
        raise LogFormatError(path, line, f"{what} must be positive, got {value}")
    return value


def _rows(path: Path) -> Iterator[tuple[int, list[str]]]:
    """``(line, fields)`` of every non-blank CSV row, ``line`` 1-based (where the row ends),
    read as they come (the whole file is never held as text or rows)."""
    reader = None
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            reader = csv.reader(fh)
            for fields in reader:
                stripped = [f.strip() for f in fields]
                if any(stripped):
                    yield reader.line_num, stripped
    except UnicodeDecodeError as err:
        raise LogFormatError(path, None, f"not a UTF-8 text file ({err.reason} at byte "
                                         f"{err.start})") from None
    except csv.Error as err:  # e.g. a field longer than csv's limit: not a log
        # line_num counts the lines read, the failing one included
        raise LogFormatError(path, reader.line_num if reader else None,
                             f"not a CSV row ({err})") from None


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def read_measurement_log(path: str | os.PathLike,
                         toe_area_cm2: float | None = None) -> MeasurementLog:
    """Read a scout export or a headered ``x,y,alpha_ncm3[,r2]`` CSV (see the module doc).

    Args:
        path: the log file.
        toe_area_cm2: contact area that converts raw slopes (N/m) to α (N/cm³), cm². None:
            the scout export's slopes use Spirit's toe (:data:`SPIRIT_TOE_AREA_CM2`, the
            robot that writes the format); a headered ``k_n_per_m`` column is then an error
            (missing toe area).

    Returns:
        The strength measurements in file order (R² rows of a scout export are attached to
        the strength record of the same footstep).

    Raises:
        LogFormatError: malformed row, unknown unit, missing toe area, unmatched R² record,
            bad header, empty log.
        FileNotFoundError: the file does not exist.
        ValueError, TypeError: ``toe_area_cm2`` is not a positive finite number.
    """
    _check_toe_area(toe_area_cm2)
    path = Path(path)
    if path.is_dir():
        raise LogFormatError(path, None, "a directory, not a log file")
    check_memory(path.stat().st_size * READ_BYTES_PER_FILE_BYTE,
                 f"reading the log {path} ({path.stat().st_size} bytes)",
                 "split it into smaller logs")
    rows = _rows(path)
    first = next(rows, None)
    if first is None:
        raise LogFormatError(path, None, "the log is empty (no measurement rows)")
    if any(_is_number(f) for f in first[1]):
        area = SPIRIT_TOE_AREA_CM2 if toe_area_cm2 is None else float(toe_area_cm2)
        return _read_scout(path, itertools.chain([first], rows), area)
    return _read_headered(path, first, rows, toe_area_cm2)


def _read_scout(path: Path, rows, toe_area_cm2: float) -> MeasurementLog:
    strength: list[tuple[float, float, float, float, float]] = []  # x, y, z, alpha, t
    r2_records: list[tuple[int, tuple, float]] = []  # line, footstep key, r2
    converted = False
    for line, fields in rows:
        if len(fields) != len(SCOUT_FIELDS):
            raise LogFormatError(path, line, f"expected {len(SCOUT_FIELDS)} fields "
                                             f"({','.join(SCOUT_FIELDS)}), got {len(fields)}")
        x, y, z = (_number(path, line, n, t) for n, t in zip(SCOUT_FIELDS[:3], fields[:3]))
        uncertainty = _number(path, line, "uncertainty", fields[4], allow_nan=True)
        if uncertainty < 0:
            raise LogFormatError(path, line, f"uncertainty must be >= 0, got {uncertainty}")
        unit, source = fields[5], fields[6]
        t = _number(path, line, "unix_time", fields[7], allow_nan=True)
        u = unit.lower().replace(" ", "")
        if u in _R2_UNITS:
            if source.lower() == "stiffness":
                raise LogFormatError(path, line, f"a Stiffness record needs unit 'N/m' or "
                                                 f"'N/cm^3', got {clip_text(unit)}")
            key = (x, y, None if math.isnan(t) else t)
            r2_records.append((line, key, _r2_value(path, line, "value", fields[3])))
            continue
        if source.lower() in ("r2", "fitness"):
            raise LogFormatError(path, line, f"an {clip_text(source)} record needs unit '1', "
                                             f"got {clip_text(unit)}")
        value = _number(path, line, "value", fields[3])
        if u in _SLOPE_UNITS:
            alpha = alpha_from_slope(_strength(path, line, value, "the slope (value, N/m)"),
                                     toe_area_cm2)
            converted = True
        elif u in _ALPHA_UNITS:
            alpha = _strength(path, line, value, "the strength (value, N/cm^3)")
        else:
            raise LogFormatError(path, line, f"unknown unit {clip_text(unit)}; allowed: "
                                             f"{_UNITS_ALLOWED}")
        strength.append((x, y, z, alpha, t))
    if not strength:
        raise LogFormatError(path, None, "the log has no strength rows (unit N/m or N/cm^3)")
    arr = np.asarray(strength, dtype=float)
    # An R² record belongs to the strength record of the same footstep: same x, y and time
    # (written from the same numbers, so compared exactly). Repeated footsteps at one spot
    # pair up in file order.
    waiting: dict[tuple, deque[int]] = defaultdict(deque)
    for i, (x, y, _z, _a, t) in enumerate(strength):
        waiting[(x, y, None if math.isnan(t) else t)].append(i)
    r2 = np.full(len(arr), np.nan)
    for line, key, value in r2_records:
        if not waiting[key]:
            raise LogFormatError(path, line, "R² record matches no remaining strength record "
                                             f"with the same x, y and unix_time {key}")
        r2[waiting[key].popleft()] = value
    return MeasurementLog(xy_m=arr[:, :2].copy(), alpha_ncm3=arr[:, 3].copy(), r2=r2,
                          z_m=arr[:, 2].copy(), unix_time_s=arr[:, 4].copy(), kind="scout",
                          toe_area_cm2=toe_area_cm2 if converted else None)


def _read_headered(path: Path, head, body, toe_area_cm2: float | None) -> MeasurementLog:
    head_line, header = head
    names = [h.lower() for h in header]
    expected = "expected x,y,alpha_ncm3[,r2] (or a headerless scout export)"
    unknown = [h for h in names if h not in HEADERED_COLUMNS]
    repeated = sorted({h for h in names if names.count(h) > 1})
    if unknown or repeated:
        problem = (f"unknown column(s) {unknown}" if unknown
                   else f"repeated column(s) {repeated}")
        raise LogFormatError(path, head_line, f"header has {problem}; {expected}")
    values = [c for c in ("alpha_ncm3", "k_n_per_m") if c in names]
    missing = [c for c in ("x", "y") if c not in names] + ([] if values else ["alpha_ncm3"])
    if missing:
        raise LogFormatError(path, head_line, f"header lacks column(s) {missing}; {expected}")
    if len(values) > 1:
        raise LogFormatError(path, head_line, "header has both alpha_ncm3 and k_n_per_m; "
                                              "give one strength column")
    value_col = values[0]
    is_slope = value_col == "k_n_per_m"
    if is_slope and toe_area_cm2 is None:
        raise LogFormatError(path, head_line, "column k_n_per_m holds raw slopes in N/m but no "
                                              "toe area was given (toe_area_cm2, or "
                                              "--toe-area-cm2 on the command line)")
    col = {name: names.index(name) for name in names}
    xs, ys, alphas, r2s = [], [], [], []
    for line, fields in body:
        if len(fields) != len(names):
            raise LogFormatError(path, line, f"expected {len(names)} fields "
                                             f"({','.join(names)}), got {len(fields)}")
        xs.append(_number(path, line, "x", fields[col["x"]]))
        ys.append(_number(path, line, "y", fields[col["y"]]))
        v = _strength(path, line, _number(path, line, value_col, fields[col[value_col]]),
                      value_col)
        alphas.append(alpha_from_slope(v, toe_area_cm2) if is_slope else v)
        text = fields[col["r2"]] if "r2" in col else ""
        r2s.append(_r2_value(path, line, "r2", text) if text else math.nan)
    if not xs:
        raise LogFormatError(path, None, "the log has a header but no measurement rows")
    n = len(xs)
    return MeasurementLog(xy_m=np.column_stack([xs, ys]).astype(float),
                          alpha_ncm3=np.asarray(alphas, dtype=float),
                          r2=np.asarray(r2s, dtype=float), z_m=np.full(n, np.nan),
                          unix_time_s=np.full(n, np.nan), kind="headered",
                          toe_area_cm2=float(toe_area_cm2) if is_slope else None)


def _column(values, n: int, name: str) -> np.ndarray:
    """``values`` as a float (n,) array: one value per footstep."""
    arr = np.asarray(values, dtype=float)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},) (one value per footstep), got "
                         f"{arr.shape}")
    return arr


def _positions(xy_m) -> np.ndarray:
    xy = np.asarray(xy_m, dtype=float)
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise ValueError(f"xy_m must have shape (n, 2), got {xy.shape}")
    if not np.all(np.isfinite(xy)):
        raise ValueError("xy_m contains NaN or infinite positions")
    return xy


def _check_written(name: str, values: np.ndarray, positive: bool = False,
                   r2: bool = False) -> None:
    """What the writers write must read back: finite, positive strengths, R² <= 1 or NaN."""
    if r2:
        if np.any(np.isinf(values)) or np.any(values > 1):
            raise ValueError(f"{name} must be <= 1 (NaN where unknown)")
    elif not np.all(np.isfinite(values)) or (positive and np.any(values <= 0)):
        raise ValueError(f"{name} must be finite{' and > 0' if positive else ''}")


def _text(value: float) -> str:
    """Shortest text that reads back to the same float (``repr`` of a Python float)."""
    return repr(float(value))


def write_scout_log(
    path: str | os.PathLike,
    xy_m: np.ndarray,
    k_n_per_m: np.ndarray,
    r2: np.ndarray | None = None,
    z_m: np.ndarray | None = None,
    unix_time_s: np.ndarray | None = None,
    uncertainty_n_per_m: np.ndarray | None = None,
) -> Path:
    """Write footsteps in the scout export format (atomic; reads back exactly).

    Each footstep becomes one ``Stiffness`` record with the raw slope in N/m, followed (when
    its R² is known) by one ``R2`` record of unit ``1`` with the same position and time.

    Args:
        path: output file (missing parent folders are created).
        xy_m: (n, 2) footstep positions, metres.
        k_n_per_m: (n,) raw force-depth slopes, N/m (> 0).
        r2: (n,) fit R² per footstep (<= 1, NaN where unknown), optional.
        z_m: (n,) toe heights, metres (default 0).
        unix_time_s: (n,) time stamps, seconds (default 0, 1, 2, ...; NaN allowed).
        uncertainty_n_per_m: (n,) slope uncertainty, N/m (default 0).

    Returns:
        The written path.

    Raises:
        ValueError: wrong shapes, non-finite positions or slopes, non-positive slopes,
            R² above 1, negative uncertainty.
    """
    xy = _positions(xy_m)
    n = len(xy)
    k = _column(k_n_per_m, n, "k_n_per_m")
    z = np.zeros(n) if z_m is None else _column(z_m, n, "z_m")
    t = np.arange(n, dtype=float) if unix_time_s is None else _column(unix_time_s, n,
                                                                       "unix_time_s")
    unc = (np.zeros(n) if uncertainty_n_per_m is None
           else _column(uncertainty_n_per_m, n, "uncertainty_n_per_m"))
    fit = np.full(n, np.nan) if r2 is None else _column(r2, n, "r2")
    _check_written("k_n_per_m", k, positive=True)
    _check_written("z_m", z)
    _check_written("r2", fit, r2=True)
    if np.any(np.isinf(t)):
        raise ValueError("unix_time_s must be finite (NaN where unknown)")
    if not np.all(np.isfinite(unc)) or np.any(unc < 0):
        raise ValueError("uncertainty_n_per_m must be finite and >= 0")
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    for (x, y), zi, ki, ui, ti, ri in zip(xy, z, k, unc, t, fit):
        pos = [_text(x), _text(y), _text(zi)]
        w.writerow([*pos, _text(ki), _text(ui), "N/m", "Stiffness", _text(ti)])
        if np.isfinite(ri):
            w.writerow([*pos, _text(ri), "0.0", "1", "R2", _text(ti)])
    return atomic_write_text(path, buf.getvalue())


def write_alpha_csv(path: str | os.PathLike, xy_m: np.ndarray, alpha_ncm3: np.ndarray,
                    r2: Iterable | None = None) -> Path:
    """Write the headered ``x,y,alpha_ncm3[,r2]`` format (atomic; reads back exactly).

    Args:
        path: output file (missing parent folders are created).
        xy_m: (n, 2) positions, metres.
        alpha_ncm3: (n,) strengths, N/cm³ (> 0).
        r2: (n,) R² (<= 1; NaN is written as an empty field), or None for no ``r2`` column.

    Returns:
        The written path.

    Raises:
        ValueError: wrong shapes, non-finite or non-positive strengths, R² above 1.
    """
    xy = _positions(xy_m)
    a = _column(alpha_ncm3, len(xy), "alpha_ncm3")
    _check_written("alpha_ncm3", a, positive=True)
    fit = None if r2 is None else _column(list(r2), len(xy), "r2")
    if fit is not None:
        _check_written("r2", fit, r2=True)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["x", "y", "alpha_ncm3"] + ([] if fit is None else ["r2"]))
    for i, ((x, y), v) in enumerate(zip(xy, a)):
        extra = [] if fit is None else ["" if np.isnan(fit[i]) else _text(fit[i])]
        w.writerow([_text(x), _text(y), _text(v), *extra])
    return atomic_write_text(path, buf.getvalue())
