"""Map grids, the scout's strength and fitness maps, and their npz files.

:class:`StrengthMapper` runs two :class:`~lsrc_env.mapping.gp.IncrementalGP` models on one
:class:`MapGrid`: one over the footstep estimates of α (N/cm³, the paper's regolith strength
map and its uncertainty map) and one over the R² of each footstep's linear force–depth fit (the
paper's *model fitness map*, Fig. "terrainmap" E). Both are refreshed exactly with every
measurement. With ``method="local"`` both are :class:`~lsrc_env.mapping.local.LocalGP` models
instead, each tile of the grid exact on the footsteps near it (for big fields;
``docs/local_mapper.md``).

Fitness GP defaults (values in [0, 1], dimensionless):

- prior mean 1: unexplored ground is assumed to respond like homogeneous granular media (the
  linear model fits, R² ≈ 1) until a footstep says otherwise, so only *measured* low fitness
  draws attention; the information term of the science reward covers unexplored ground.
- signal variance 0.05 (prior std 0.22): the real Traveler traces give R² ≈ 0.64–0.74 (loose)
  and 0.85–0.90 (dense), and crusts/cohesion push R² further down, so deviations of a few
  tenths from 1 are the expected range.
- noise variance 0.0025 (std 0.05): the spread of R² between repeated penetrations of the same
  prepared bed (±0.05 within each packing).
- length scale: the α length scale (0.5 m), since crusts and pockets are seen by both.
The fitness map is clipped to [0, 1].

R²-weighted measurement noise (``StrengthMapper(noise_from_r2=True)``). A footstep whose
force–depth trace a line fits poorly is a less certain reading of α, so its noise variance in
the strength GP is

    nᵢ = n · sᵢ,   sᵢ = 1 / max(R²ᵢ, floor)   (:func:`r2_noise_scale`, floor 0.1 by default),

with n the GP's ``noise_var``. Why this form: nᵢ = n + n·(1 − R²ᵢ)/R²ᵢ, the noise of a
perfect fit plus a term in (1 − R²)/R², the factor by which the fit quality enters the variance
of a least-squares slope (var k̂ = k²·(1 − R²)/(R²·(N − 2)) for N samples of one trace); at
R² = 1 it is the unweighted model, so n keeps its meaning; the floor caps the down-weighting
at 1/floor (10× the variance, √10 ≈ 3.2× the std) so a failed fit (R² ≤ floor, or a negative
R²: worse than a constant) still counts, as one tenth of a good footstep; an unknown R²
(None/NaN) gets n. Only the shape 1/R² is assumed: :meth:`StrengthMapper.fit_hyperparameters`
fits the scale n with the weights in place. The fitness GP is not weighted (its values are the
R² themselves, whose repeat spread the fitness noise already describes). Off by default: on
the real Traveler traces and the simulated Ames walk a low R² does not mark a noisier α
(``docs/physics/mapping.md``).
"""

from __future__ import annotations

import copy as _copy
import math
import os
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from lsrc_env.errors import check_memory, shown
from lsrc_env.fileio import atomic_write
from lsrc_env.geometry import UniformGrid, coordinate_axis
from lsrc_env.mapping.gp import (
    IncrementalGP,
    add_point,
    block_bytes,
    block_size,
    storage_bytes,
)
from lsrc_env.mapping.hyperparameters import (
    HyperparameterFit,
    Hyperparameters,
    fit_hyperparameters,
)
from lsrc_env.mapping.local import LocalGP, add_point_local

__all__ = [
    "MapGrid",
    "StrengthMapper",
    "MapData",
    "MapFileError",
    "load_map_npz",
    "mapper_bytes",
    "r2_noise_scale",
    "read_map_arrays",
]

FITNESS_PRIOR_MEAN = 1.0
FITNESS_SIGNAL_VAR = 0.05
FITNESS_NOISE_VAR = 0.0025
R2_NOISE_FLOOR = 0.1
"""Default floor of R² in :func:`r2_noise_scale`: at most 10× the noise variance."""

METHODS = ("exact", "local")
"""The mapping methods of :class:`StrengthMapper` (``map.method`` in a config)."""

HYPERPARAMETER_KEYS = (
    "length_scale_m", "signal_var", "noise_var", "prior_mean", "prior_mean_running",
    "noise_from_r2", "r2_noise_floor", "fitted", "fitness_length_scale_m",
    "fitness_signal_var", "fitness_noise_var", "fitness_prior_mean",
)
"""Names of :attr:`StrengthMapper.hyperparameters` (saved as ``gp_<name>`` scalars)."""


def mapper_bytes(nx: int, ny: int, n_measurements: int) -> float:
    """Peak memory of a :class:`StrengthMapper` on an nx × ny :class:`MapGrid` fed
    ``n_measurements`` footsteps in one :meth:`~StrengthMapper.add_measurements` [bytes].

    Both GPs' storage (grown from the initial 64 slots to the batch, the old buffers alive
    while copied), one block of the batch update (:func:`~lsrc_env.mapping.gp.block_bytes`)
    and the mean, std and fitness maps read from them.
    """
    g, n, width = nx * ny, int(n_measurements), nx + ny
    start = 64
    final = start if n <= start else max(2 * start, n)
    per_gp = storage_bytes(final, g, width) + (storage_bytes(start, 0, width) if n > start
                                               else 0.0)
    block = block_size(n, g, ny)
    return 2 * per_gp + block_bytes(n - block, block, g, ny) + 8.0 * 3 * g


def r2_noise_scale(r2: float | np.ndarray, floor: float = R2_NOISE_FLOOR) -> float | np.ndarray:
    """Noise-variance factor of footsteps with fit quality ``r2``: 1 / max(R², floor).

    Args:
        r2: R² of the footsteps' linear force–depth fits (a float or an array); NaN means
            unknown and gives 1.
        floor: lowest R² that counts, in (0, 1].

    Returns:
        The factor sᵢ >= 1 (a float for a float, else an array of the shape of ``r2``).

    Raises:
        ValueError: if ``floor`` is not in (0, 1].
    """
    if not 0.0 < floor <= 1.0:
        raise ValueError(f"floor must be in (0, 1], got {floor!r}")
    if isinstance(r2, np.ndarray):
        return np.where(np.isnan(r2), 1.0, 1.0 / np.maximum(r2, floor))
    return 1.0 if math.isnan(r2) else 1.0 / max(r2, floor)


class MapFileError(ValueError):
    """A map or hypothesis file is missing a key or holds a bad array; names file and key."""


#: What a broken archive raises while it is read: a zip that is not one or is cut short
#: (BadZipFile, EOFError), a corrupt compressed member (zlib.error), a bad member header
#: (ValueError), a member that is not there after all (KeyError), or the read itself.
_ARCHIVE_ERRORS = (zipfile.BadZipFile, EOFError, zlib.error, ValueError, KeyError, OSError,
                   NotImplementedError)


def _npz_members(path: str | os.PathLike) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    """``{key: (shape, dtype)}`` of an npz's arrays, read from the member headers only (no
    array data), so a file declaring a huge array is refused before it is allocated.

    Raises:
        MapFileError: not a zip archive, or a member that is not a readable ``.npy`` array.
        FileNotFoundError: no such file.
    """
    members: dict[str, tuple[tuple[int, ...], np.dtype]] = {}
    try:
        with zipfile.ZipFile(path) as archive:
            for info in archive.infolist():
                if not info.filename.endswith(".npy"):
                    continue
                key = info.filename.removesuffix(".npy")
                with archive.open(info) as fh:
                    version = np.lib.format.read_magic(fh)
                    if version == (1, 0):
                        shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
                    elif version == (2, 0):
                        shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
                    else:
                        raise ValueError(f"member {key!r}: .npy format version {version} is "
                                         "not supported (1.0 or 2.0)")
                members[key] = (tuple(int(n) for n in shape), np.dtype(dtype))
    except FileNotFoundError:
        raise
    except IsADirectoryError:
        raise MapFileError(f"{path}: a directory, not an npz file") from None
    except _ARCHIVE_ERRORS as err:
        raise MapFileError(f"{path}: not a readable npz file ({type(err).__name__}: {err})"
                           ) from None
    return members


class MapGrid(UniformGrid):
    """The grid of a map: cell centres, maps on it are arrays indexed ``[iy, ix]``.

    A :class:`~lsrc_env.geometry.UniformGrid` (axes ``x_m`` (nx,), ``y_m`` (ny,) in metres,
    uniform, increasing; ``xy``, ``shape``, ``size``, ``extent``, ``cell_index``);
    :meth:`from_extent` tiles a rectangle with cells of about a resolution.
    """

    def index_of(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Indices ``(iy, ix)`` of the cell containing each point (..., 2) [m]; outside
        points clamp (:meth:`~lsrc_env.geometry.UniformGrid.cell_index`)."""
        return self.cell_index(xy)


@dataclass(frozen=True, eq=False)
class MapData:
    """Contents of a map npz written by :meth:`StrengthMapper.save_npz`.

    Attributes:
        x_m: (nx,) and y_m: (ny,) cell centres in metres.
        mean: (ny, nx) α posterior mean, N/cm³. std: (ny, nx) latent std, N/cm³.
        fitness: (ny, nx) R² map in [0, 1], or None if no R² was measured.
        points_xy: (n, 2) measurement positions in metres; points_alpha_ncm3: (n,);
        points_r2: (n,), NaN where a measurement had no R².
        hyperparameters: the GPs' settings the maps were made with (the ``gp_*`` keys of
            :meth:`StrengthMapper.save_npz` without the prefix, as floats), or None for a
            file written without them.
        points_noise_var: (n,) noise variance of each measurement in the strength GP
            [(N/cm³)²], or None for a file written without it.
    """

    x_m: np.ndarray
    y_m: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    fitness: np.ndarray | None
    points_xy: np.ndarray
    points_alpha_ncm3: np.ndarray
    points_r2: np.ndarray
    hyperparameters: dict[str, float] | None = None
    points_noise_var: np.ndarray | None = None


def read_map_arrays(path: str | os.PathLike, map_keys: tuple[str, ...],
                    optional_map_keys: tuple[str, ...] = (),
                    extra_keys: tuple[str, ...] = (),
                    uniform_axes: bool = True,
                    optional_extra_keys: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """Read an npz holding axes ``x``, ``y`` and maps of shape ``(len(y), len(x))``.

    Args:
        path: npz file.
        map_keys: required (ny, nx) float maps (may hold NaN, never ±inf).
        optional_map_keys: (ny, nx) maps that may be absent.
        extra_keys: other required arrays, returned unchecked.
        optional_extra_keys: other arrays that may be absent, returned unchecked.
        uniform_axes: require uniformly spaced axes (map grids); otherwise only strictly
            increasing (e.g. hypotheses given at irregular transect locations).

    Returns:
        dict of float arrays by key (``x``, ``y``, the maps present, the extra keys).

    Raises:
        MapFileError: naming the file and the missing or bad key (also a file that is not a
            zip archive, is cut short or corrupt).
        TooLargeError: the arrays the file declares would not fit in the memory limit.
        FileNotFoundError: if the file does not exist.
    """
    members = _npz_members(path)
    for key in ("x", "y", *map_keys, *extra_keys):
        if key not in members:
            raise MapFileError(f"{path}: missing key {key!r} (has {sorted(members)})")
    wanted = [k for k in ("x", "y", *map_keys, *optional_map_keys, *extra_keys,
                          *optional_extra_keys) if k in members]
    for key in wanted:
        shape, dtype = members[key]
        if dtype.kind not in "biuf":  # bool, integers, floats: real numbers
            raise MapFileError(f"{path}: key {key!r} is not a numeric array (dtype {dtype})")
    # Each array as stored and as its float64 copy.
    declared = sum(float(np.prod(members[k][0], dtype=float)) * (members[k][1].itemsize + 8)
                   for k in wanted)
    check_memory(declared, f"the arrays of {path}", "is it a map? (a map that large cannot "
                 "be read: make it with a coarser grid)")
    out: dict[str, np.ndarray] = {}
    try:
        with np.load(path, allow_pickle=False) as data:
            for key in wanted:
                out[key] = np.asarray(data[key], dtype=float)
    except FileNotFoundError:
        raise
    except _ARCHIVE_ERRORS as err:
        raise MapFileError(f"{path}: not a readable npz file ({type(err).__name__}: {err})"
                           ) from None
    for key in ("x", "y"):
        try:
            out[key] = coordinate_axis(out[key], key, min_size=1, uniform=uniform_axes)
        except ValueError as err:
            raise MapFileError(f"{path}: key {key!r}: {err}") from err
    shape = (out["y"].size, out["x"].size)
    for key in (*map_keys, *optional_map_keys):
        if key not in out:
            continue
        if out[key].shape != shape:
            raise MapFileError(f"{path}: key {key!r} has shape {out[key].shape}, expected "
                               f"(len(y), len(x)) = {shape}")
        if np.any(np.isinf(out[key])):
            raise MapFileError(f"{path}: key {key!r} contains infinite values")
    return out


def load_map_npz(path: str | os.PathLike) -> MapData:
    """Read and validate a map npz written by :meth:`StrengthMapper.save_npz`.

    Raises:
        MapFileError: naming the file and the missing or bad key.
    """
    arrays = read_map_arrays(path, ("mean", "std"), ("fitness",),
                             ("points_xy", "points_alpha_ncm3", "points_r2"),
                             optional_extra_keys=(*(f"gp_{k}" for k in HYPERPARAMETER_KEYS),
                                                  "points_noise_var"))
    std = arrays["std"]
    if not np.all(np.isfinite(std)) or np.any(std < 0):
        raise MapFileError(f"{path}: key 'std' must be finite and >= 0")
    pts = arrays["points_xy"]
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise MapFileError(f"{path}: key 'points_xy' has shape {pts.shape}, expected (n, 2)")
    n = pts.shape[0]
    for key in ("points_alpha_ncm3", "points_r2", "points_noise_var"):
        if key in arrays and arrays[key].shape != (n,):
            raise MapFileError(f"{path}: key {key!r} has shape {arrays[key].shape}, "
                               f"expected ({n},) to match 'points_xy'")
    fitness = arrays.get("fitness")
    if fitness is not None and not np.all((fitness >= 0) & (fitness <= 1)):
        raise MapFileError(f"{path}: key 'fitness' must lie in [0, 1]")
    if n and np.any(np.isnan(arrays["mean"])):
        raise MapFileError(f"{path}: key 'mean' contains NaN although measurements exist")
    hyper = {key: arrays[f"gp_{key}"] for key in HYPERPARAMETER_KEYS if f"gp_{key}" in arrays}
    for key, value in hyper.items():
        if value.shape != ():
            raise MapFileError(f"{path}: key 'gp_{key}' has shape {value.shape}, expected a "
                               "scalar")
    return MapData(arrays["x"], arrays["y"], arrays["mean"], std, fitness,
                   pts, arrays["points_alpha_ncm3"], arrays["points_r2"],
                   {key: float(v) for key, v in hyper.items()} if hyper else None,
                   arrays.get("points_noise_var"))


class StrengthMapper:
    """The scout's online maps: α strength (mean, latent std) and R² model fitness.

    Args:
        grid: the map grid.
        length_scale_m, signal_var, noise_var: α GP kernel (paper: 0.5 m, 5 (N/cm³)²,
            0.2 (N/cm³)²).
        prior_mean: α prior mean in N/cm³, finite and > 0 (e.g.
            ``RegolithField.prior_mean_ncm3``), or ``"running"``; with ``"running"`` the mean
            map is NaN until the first measurement.
        fitness_length_scale_m: R² GP length scale; None uses ``length_scale_m`` (and follows
            the α length scale when :meth:`set_hyperparameters` changes it).
        fitness_signal_var, fitness_noise_var, fitness_prior_mean: R² GP (see module doc).
        capacity: initial measurement capacity of each GP (grows automatically).
        noise_from_r2: weight each footstep's noise in the α GP by its R²: noise variance
            ``noise_var · r2_noise_scale(r2, r2_noise_floor)`` (module doc). False: every
            footstep gets ``noise_var`` (the paper's model).
        r2_noise_floor: lowest R² that counts in the weighting, in (0, 1].
        method: ``"exact"`` (:class:`~lsrc_env.mapping.gp.IncrementalGP`, the default) or
            ``"local"`` (:class:`~lsrc_env.mapping.local.LocalGP`: each tile of the grid exact
            on the footsteps within a radius of it, so a footstep's cost and storage do not
            grow with the field; ``docs/local_mapper.md``). Both GPs use it.
    """

    def __init__(
        self,
        grid: MapGrid,
        length_scale_m: float = 0.5,
        signal_var: float = 5.0,
        noise_var: float = 0.2,
        prior_mean: float | Literal["running"] = "running",
        fitness_length_scale_m: float | None = None,
        fitness_signal_var: float = FITNESS_SIGNAL_VAR,
        fitness_noise_var: float = FITNESS_NOISE_VAR,
        fitness_prior_mean: float = FITNESS_PRIOR_MEAN,
        capacity: int = 64,
        noise_from_r2: bool = False,
        r2_noise_floor: float = R2_NOISE_FLOOR,
        method: Literal["exact", "local"] = "exact",
    ) -> None:
        if method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(map(repr, METHODS))}, "
                             f"got {shown(method)}")
        if not isinstance(grid, MapGrid):
            raise TypeError(f"grid must be a MapGrid, got {type(grid).__name__}")
        if not isinstance(noise_from_r2, bool):
            raise TypeError(f"noise_from_r2 must be a bool, got {type(noise_from_r2).__name__}")
        r2_noise_scale(1.0, r2_noise_floor)  # validates the floor
        if not (prior_mean == "running" or (
                isinstance(prior_mean, int | float | np.integer | np.floating)
                and not isinstance(prior_mean, bool) and math.isfinite(prior_mean)
                and prior_mean > 0)):
            # A strength: 0 or below would be mapped as a prior belief in no ground at all.
            raise ValueError(f"prior_mean must be 'running' or a finite strength > 0 N/cm³, "
                             f"got {shown(prior_mean)}")
        self.grid = grid
        self.method = method
        self.noise_from_r2 = noise_from_r2
        self.r2_noise_floor = float(r2_noise_floor)
        self._fitness_follows_alpha = fitness_length_scale_m is None
        #: The last :meth:`fit_hyperparameters` result (None: the constructor's values).
        self.hyperparameter_fit: HyperparameterFit | None = None
        self.alpha_gp = self._new_gp(length_scale_m, signal_var, noise_var, prior_mean,
                                     capacity)
        self.fitness_gp = self._new_gp(
            length_scale_m if fitness_length_scale_m is None else fitness_length_scale_m,
            fitness_signal_var, fitness_noise_var, fitness_prior_mean, capacity)
        self._r2 = np.empty(capacity)  # NaN where a measurement had no R²
        self._n = 0

    def _new_gp(self, length_scale_m: float, signal_var: float, noise_var: float,
                prior_mean: float | Literal["running"], capacity: int
                ) -> IncrementalGP | LocalGP:
        """A GP of this mapper's :attr:`method` on its grid."""
        if self.method == "local":
            return LocalGP(self.grid, length_scale_m, signal_var, noise_var, prior_mean,
                           capacity)
        return IncrementalGP(self.grid.xy, length_scale_m, signal_var, noise_var, prior_mean,
                             capacity)

    def _shares_updates(self) -> bool:
        """Whether one footstep may update both GPs at once (the same kernel length scale
        and, for local GPs, the same tiles)."""
        a, f = self.alpha_gp, self.fitness_gp
        if a.length_scale_m != f.length_scale_m:
            return False
        return self.method == "exact" or (a.radius_m == f.radius_m and a.tile_m == f.tile_m)

    def reset(self) -> None:
        """Forget all measurements (the current hyperparameters, fitted or not, stay)."""
        self.alpha_gp.reset()
        self.fitness_gp.reset()
        self._n = 0

    def copy(self) -> StrengthMapper:
        """Independent snapshot (copies both GPs)."""
        new = _copy.copy(self)
        new.alpha_gp, new.fitness_gp = self.alpha_gp.copy(), self.fitness_gp.copy()
        new._r2 = self._r2[: self._n].copy()
        return new

    def add_measurement(self, xy: np.ndarray, alpha_ncm3: float,
                        r2: float | None = None) -> None:
        """Add one footstep estimate.

        Args:
            xy: (2,) toe position in metres.
            alpha_ncm3: estimated penetration resistance per unit area, N/cm³.
            r2: R² of the footstep's linear fit; None or NaN if unknown (the convention of the
                measurement logs). Values ≤ 1 are accepted; negative R² (a fit worse than a
                constant) counts as 0 in the fitness map. With ``noise_from_r2`` it also sets
                the footstep's noise in the α GP.

        Raises:
            ValueError: on bad shapes, NaN/inf position or α, infinite r2, or r2 > 1.
        """
        pos = np.asarray(xy, dtype=float)
        if pos.shape != (2,):
            raise ValueError(f"xy must have shape (2,), got {pos.shape}")
        # Scalar checks and the GPs' single-row update: this runs once per footstep in the
        # environment, where the array validation of add_measurements would cost more than
        # the arithmetic it guards.
        fit = math.nan if r2 is None else float(np.asarray(r2, dtype=float).reshape(()))
        if math.isinf(fit):
            raise ValueError("r2 contains infinite values (use NaN or None for unknown)")
        if fit > 1.0:
            raise ValueError(f"r2 must be <= 1, got max {fit}")
        noise = (self.alpha_gp.noise_var * r2_noise_scale(fit, self.r2_noise_floor)
                 if self.noise_from_r2 else None)
        if (math.isnan(fit) or self.fitness_gp.n != self.alpha_gp.n
                or not self._shares_updates()):
            self.alpha_gp.add(pos, alpha_ncm3, noise)  # validates the position and the value
            if not math.isnan(fit):
                self.fitness_gp.add(pos, max(fit, 0.0))
        else:
            # Both maps have seen every footstep: one shared update (kernel factors, one GEMM).
            x, y = float(pos[0]), float(pos[1])
            alpha = float(np.asarray(alpha_ncm3, dtype=float).reshape(()))
            if not (math.isfinite(x) and math.isfinite(y)):
                raise ValueError("xy contains NaN or infinite positions")
            if not math.isfinite(alpha):
                raise ValueError("values contains NaN or infinite measurements")
            add = add_point_local if self.method == "local" else add_point
            add((self.alpha_gp, self.fitness_gp), x, y, (alpha, max(fit, 0.0)),
                None if noise is None else (noise, None))
        self._store_r2(np.array([fit]))

    def add_measurements(self, xy: np.ndarray, alpha_ncm3: np.ndarray,
                         r2: np.ndarray | None = None) -> None:
        """Add m footstep estimates at once (exact block update).

        Args:
            xy: (m, 2) positions in metres.
            alpha_ncm3: (m,) strengths in N/cm³.
            r2: (m,) R² values (≤ 1; negatives count as 0; NaN where unknown), or None if
                unknown for all. Only footsteps with a known R² update the fitness map; with
                ``noise_from_r2`` they also set the footsteps' noise in the α GP.
        """
        pos = np.asarray(xy, dtype=float)
        alpha = np.asarray(alpha_ncm3, dtype=float)
        if r2 is not None:
            r2 = np.asarray(r2, dtype=float)
            if r2.shape != alpha.shape:
                raise ValueError(f"r2 must have the shape of alpha_ncm3 {alpha.shape}, got "
                                 f"{r2.shape}")
            if np.any(np.isinf(r2)):
                raise ValueError("r2 contains infinite values (use NaN or None for unknown)")
            if np.any(r2 > 1.0):
                raise ValueError(f"r2 must be <= 1, got max {np.nanmax(r2)}")
        noise = (self.alpha_gp.noise_var * r2_noise_scale(r2, self.r2_noise_floor)
                 if self.noise_from_r2 and r2 is not None else None)
        self.alpha_gp.add_batch(pos, alpha, noise)  # validates shapes and values
        m = alpha.shape[0]
        if r2 is not None:
            known = ~np.isnan(r2)
            self.fitness_gp.add_batch(pos[known], np.maximum(r2[known], 0.0))
        self._store_r2(np.full(m, np.nan) if r2 is None else r2)

    def _store_r2(self, r2: np.ndarray) -> None:
        """Append the raw R² of the footsteps just added (NaN where unknown)."""
        m = r2.shape[0]
        if self._n + m > self._r2.size:
            self._r2 = np.concatenate([self._r2[: self._n],
                                       np.empty(max(self._r2.size, m))])
        self._r2[self._n: self._n + m] = r2
        self._n += m

    # ------------------------------------------------------------------ hyperparameters
    def noise_scales(self) -> np.ndarray:
        """(n,) noise-variance factor of each footstep in the α GP relative to its
        ``noise_var``: ``r2_noise_scale(r2)`` with ``noise_from_r2``, else all 1."""
        if self.noise_from_r2:
            return r2_noise_scale(self._r2[: self._n], self.r2_noise_floor)
        return np.ones(self._n)

    def set_hyperparameters(self, length_scale_m: float | None = None,
                            signal_var: float | None = None,
                            noise_var: float | None = None) -> None:
        """Rebuild the α GP with new hyperparameters (None keeps a value) from the footsteps
        so far; the maps are then exactly those of a new mapper with these values fed the same
        footsteps in one :meth:`add_measurements`.

        The R² weights are kept (noise variance ``noise_var · noise_scales()``). The fitness
        GP follows a new length scale if it was built with ``fitness_length_scale_m=None``
        (rebuilt from its own data; its other settings stay), so the two keep sharing one
        update per footstep. Cost: one block update of n footsteps, O(n³ + n²·G) per GP.

        Raises:
            ValueError: a value that is not finite and > 0 (``noise_var``: >= 0).
        """
        old = self.alpha_gp
        new = Hyperparameters(
            old.length_scale_m if length_scale_m is None else length_scale_m,
            old.signal_var if signal_var is None else signal_var,
            old.noise_var if noise_var is None else noise_var)
        capacity = max(2 * old.n, 64)  # room to keep mapping without re-allocating at once
        self.hyperparameter_fit = None  # set again by fit_hyperparameters
        self.alpha_gp = self._new_gp(*new.as_tuple(), old.prior_mean, capacity)
        self.alpha_gp.add_batch(old.positions, old.values,
                                new.noise_var * self.noise_scales() if self.noise_from_r2
                                else None)
        fit = self.fitness_gp
        if self._fitness_follows_alpha and fit.length_scale_m != new.length_scale_m:
            self.fitness_gp = self._new_gp(new.length_scale_m, fit.signal_var, fit.noise_var,
                                           fit.prior_mean, capacity)
            self.fitness_gp.add_batch(fit.positions, fit.values)

    def fit_hyperparameters(self, **kwargs) -> HyperparameterFit:
        """Fit l, C and n of the α GP to the footsteps so far by maximum marginal likelihood
        and rebuild the GP with them (:meth:`set_hyperparameters`).

        The prior mean is the GP's (explicit, or the running data mean), the R² weights are
        in the likelihood with ``noise_from_r2`` (n is then the noise of a perfect fit), and
        the current values are the first start. Keyword arguments go to
        :func:`~lsrc_env.mapping.hyperparameters.fit_hyperparameters` (bounds,
        ``n_restarts``, ``rng``, ``max_points``, ``subsample``). The result is also kept as
        :attr:`hyperparameter_fit`.

        Raises:
            ValueError: fewer than 2 footsteps, more than ``max_points`` without
                ``subsample=True``, or bad arguments.
        """
        gp = self.alpha_gp
        kwargs.setdefault("initial", Hyperparameters(gp.length_scale_m, gp.signal_var,
                                                     gp.noise_var))
        result = fit_hyperparameters(gp.positions, gp.values, prior_mean=gp.prior_mean,
                                     noise_scale=self.noise_scales(), **kwargs)
        self.set_hyperparameters(*result.fitted.as_tuple())
        self.hyperparameter_fit = result
        return result

    @property
    def hyperparameters(self) -> dict[str, float]:
        """The GPs' settings (:data:`HYPERPARAMETER_KEYS`) as floats: α kernel, prior mean in
        effect (NaN for a running prior without data) and whether it runs (1/0), R²
        weighting (1/0) and its floor, whether the α values were fitted (1/0), and the fitness
        GP's kernel and prior."""
        a, f = self.alpha_gp, self.fitness_gp
        return {"length_scale_m": a.length_scale_m, "signal_var": a.signal_var,
                "noise_var": a.noise_var, "prior_mean": a.prior_mean_value,
                "prior_mean_running": float(a.prior_mean == "running"),
                "noise_from_r2": float(self.noise_from_r2),
                "r2_noise_floor": self.r2_noise_floor,
                "fitted": float(self.hyperparameter_fit is not None),
                "fitness_length_scale_m": f.length_scale_m,
                "fitness_signal_var": f.signal_var, "fitness_noise_var": f.noise_var,
                "fitness_prior_mean": f.prior_mean_value}

    # ------------------------------------------------------------------ results
    @property
    def n_measurements(self) -> int:
        """Number of footsteps added."""
        return self._n

    @property
    def measurements(self) -> np.ndarray:
        """(n, 4) raw rows ``(x_m, y_m, alpha_ncm3, r2)``; r2 is NaN where unknown."""
        return np.column_stack([self.alpha_gp.positions, self.alpha_gp.values,
                                self._r2[: self._n]])

    def mean_map(self) -> np.ndarray:
        """(ny, nx) α posterior mean, N/cm³."""
        return self.alpha_gp.mean.reshape(self.grid.shape)

    def std_map(self) -> np.ndarray:
        """(ny, nx) α latent posterior std (noise excluded), N/cm³."""
        return self.alpha_gp.std.reshape(self.grid.shape)

    def fitness_map(self) -> np.ndarray:
        """(ny, nx) R² model-fitness map, clipped to [0, 1] (prior mean where unmeasured)."""
        fit = self.fitness_gp.mean
        return np.minimum(np.maximum(fit, 0.0, out=fit), 1.0, out=fit).reshape(self.grid.shape)

    def save_npz(self, path: str | os.PathLike) -> Path:
        """Write the maps atomically (temp file in the same directory, then rename).

        Keys: ``x`` (nx,), ``y`` (ny,) metres; ``mean``, ``std`` (ny, nx) N/cm³; ``fitness``
        (ny, nx) when any R² is known; ``points_xy`` (n, 2), ``points_alpha_ncm3`` (n,),
        ``points_r2`` (n,) with NaN where unknown, ``points_noise_var`` (n,) each footstep's
        noise variance in the α GP [(N/cm³)²]; ``gp_<name>`` scalars for every entry of
        :attr:`hyperparameters`. The file is written exactly at ``path`` (no ``.npz`` suffix
        is added).

        Returns:
            The destination path.
        """
        rows = self.measurements
        arrays = {"x": self.grid.x_m, "y": self.grid.y_m, "mean": self.mean_map(),
                  "std": self.std_map(), "points_xy": rows[:, :2],
                  "points_alpha_ncm3": rows[:, 2], "points_r2": rows[:, 3],
                  "points_noise_var": self.alpha_gp.noise_vars,
                  **{f"gp_{k}": np.array(v) for k, v in self.hyperparameters.items()}}
        if self.fitness_gp.n:
            arrays["fitness"] = self.fitness_map()
        return atomic_write(path, lambda fh: np.savez(fh, **arrays))

    def __repr__(self) -> str:
        weighting = (f", noise_from_r2=True, r2_noise_floor={self.r2_noise_floor}"
                     if self.noise_from_r2 else "")
        return (f"StrengthMapper(shape={self.grid.shape}, n={self._n}, alpha_gp={self.alpha_gp!r}, "
                f"fitness_gp={self.fitness_gp!r}{weighting})")
