"""Output: frames to :class:`xarray.Dataset`, written atomically as netCDF, or streamed to Zarr.

Variables and their attributes come from the field table in :mod:`grainflow.fields`, in the
run's units (:mod:`grainflow.units`); the CF attributes, the masks of a 2-D table and the
compression are :mod:`grainflow.cf`'s.

A ``.nc`` result is written once, atomically, when the run ends (a write error of the netCDF
library, such as a full disk, is an :class:`OSError` naming the file). A ``.zarr`` result is a
directory that :class:`ZarrWriter` builds beside its place when the run starts, moves in place
with the first frame (an older store there is kept until then) and appends every saved frame to
as soon as it is made (chunked along ``time``), so ``xarray.open_zarr`` can read a run that is
still going. Every file of the store is replaced atomically and the store's consolidated
metadata is rewritten after a frame is complete, so a reader sees whole frames only; a run that
is killed keeps every frame it appended. The temporary files a killed run leaves are removed by
:func:`remove_litter`.
"""

from __future__ import annotations

import errno
import math
import os
import re
import shutil
import tempfile
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from grainflow import cf
from grainflow.errors import one_line
from grainflow.fields import FIELDS, attributes
from grainflow.units import NONDIMENSIONAL, Units

__all__ = [
    "FrameRecorder",
    "ZarrWriter",
    "atomic_file",
    "is_zarr",
    "netcdf_engine",
    "open_result",
    "partial_path",
    "remove_litter",
    "write",
]


def _umask() -> int:
    """The process's file-creation mask (read without changing it for good)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_file(path: str | Path, suffix: str = ".tmp") -> Iterator[Path]:
    """Yield a temporary path beside ``path``, moved onto ``path`` when the block succeeds.

    A reader never sees a half-written file: on any failure (or Ctrl-C) the temporary file is
    removed and ``path`` is left as it was. ``suffix`` is the temporary file's extension, for
    writers that choose the format by it (figures, animations).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes files private; results are not
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise

_SCALARS = ("mass", "max_height", "max_slope", "inflow", "outflow", "ledger_error", "steps")
#: Diagnostics of 2-D tables only, recorded when the frame diagnostics provide them.
_SCALARS_2D = ("footprint", "volume", "steepest_slope")


class FrameRecorder:
    """Collects saved frames in memory and turns them into a dataset (its variables' units
    those of ``units``)."""

    def __init__(self, grid: Any, units: Units = NONDIMENSIONAL) -> None:
        self.grid = grid
        self.units = units
        self.times: list[float] = []
        self.u: list[np.ndarray] = []
        self.v: list[np.ndarray] = []
        self.scalars: dict[str, list[float]] = {k: [] for k in _SCALARS}
        if getattr(grid, "ndim", 1) == 2:
            self.scalars.update({k: [] for k in _SCALARS_2D})

    def add(self, t: float, u: np.ndarray, v: np.ndarray, scalars: dict[str, float]) -> None:
        """Record one frame (arrays are copied)."""
        self.times.append(float(t))
        self.u.append(np.array(u, copy=True))
        self.v.append(np.array(v, copy=True))
        for k, values in self.scalars.items():
            values.append(float(scalars[k]))

    def __len__(self) -> int:
        return len(self.times)

    def _stacked(self, frames: list[np.ndarray]) -> np.ndarray:
        """The frames as one ``(time, ...)`` array, which then holds them (no second copy).

        Each frame is released once copied, so the peak is the frames plus one, not twice
        the frames; the list keeps views of the rows for later frames and calls.
        """
        out = np.empty((len(frames), *self.grid.shape))
        for j in range(len(frames)):
            out[j] = frames[j]
            frames[j] = out[j]
        return out

    def dataset(self, attrs: dict[str, Any]) -> Any:
        """The frames as a dataset with dims ``(time, *grid.dims)``, with the masks of a 2-D
        table (:func:`grainflow.cf.masks`) and the attributes of every variable
        (:func:`grainflow.fields.attributes`); ``attrs`` are its global attributes."""
        import xarray as xr

        dims = ("time", *self.grid.dims)
        u, v = self._stacked(self.u), self._stacked(self.v)
        data: dict[str, Any] = {"u": (dims, u), "v": (dims, v)}
        for k, values in self.scalars.items():
            dtype = np.int64 if k == "steps" else np.float64
            data[k] = (("time",), np.asarray(values, dtype=dtype))
        data.update(cf.masks(self.grid))
        ds = xr.Dataset(data, coords={"time": np.asarray(self.times), **self.grid.coords()})
        ndim = getattr(self.grid, "ndim", 1)
        for name in ds.variables:
            if str(name) in FIELDS:
                ds[name].attrs.update(attributes(str(name), ndim, self.units))
        georef = getattr(self.grid, "spatial_ref", lambda: None)()
        if georef is not None:  # a grid placed by a raster: its CRS and origin, as rioxarray
            ds = ds.assign_coords(spatial_ref=((), np.int64(0), georef))
            for name in ("u", "v"):
                ds[name].attrs["grid_mapping"] = "spatial_ref"
        ds.attrs.update(attrs)
        return ds


def netcdf_engine() -> str:
    """The engine xarray reads and writes netCDF with: netCDF4, else h5netcdf."""
    try:
        import netCDF4  # noqa: F401

        return "netcdf4"
    except ImportError:
        return "h5netcdf"


def is_zarr(path: str | Path) -> bool:
    """Whether ``path`` names a Zarr store (its name ends in ``.zarr``)."""
    return Path(path).suffix.lower() == ".zarr"


def _is_store(path: Path) -> bool:
    return path.is_dir() and ((path / "zarr.json").exists() or (path / ".zgroup").exists())


@contextmanager
def _quiet_zarr() -> Iterator[None]:
    """Silence zarr's notice that consolidated metadata is not yet part of the v3 spec."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Consolidated metadata", category=UserWarning)
        yield


def _time_chunk(shape: tuple[int, ...]) -> int:
    """Frames per chunk: about 256 kB of one layer, at least one frame, at most 256."""
    nodes = int(np.prod(shape))
    return max(1, min(256, (1 << 18) // (8 * nodes)))


def _exchange(a: Path, b: Path) -> bool:
    """Swap two directories in one atomic step (Linux ``renameat2(RENAME_EXCHANGE)``); ``False``
    where the system or the file system cannot."""
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    done = renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange)
    return bool(done == 0)


def _temp_name(path: Path) -> Path:
    """A free name beside ``path`` that :func:`remove_litter` knows as temporary."""
    return path.with_name(f".{path.name}.{os.urandom(6).hex()}.tmp")


def _replace_dir(tmp: Path, path: Path) -> None:
    """Move the store ``tmp`` onto ``path``, replacing an older store there.

    Where it can, the two are swapped in one atomic step, so a reader (or a run killed meanwhile)
    finds the old store or the new one at ``path``, never neither.
    """
    if path.exists():
        if not _is_store(path):
            raise FileExistsError(f"{path} exists and is not a Zarr store; not replacing it")
        if _exchange(tmp, path):
            shutil.rmtree(tmp)  # now the old store
            return
        old = _temp_name(path)
        os.replace(path, old)
        os.replace(tmp, path)
        shutil.rmtree(old)
        return
    os.replace(tmp, path)


def _new_store_dir(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp makes folders private; results are not
    return tmp


def _to_zarr_dir(ds: Any, folder: Path, chunk: int, compress: bool = True) -> None:
    encoding = cf.zarr_encoding(ds, chunk, compress)
    with _quiet_zarr():
        ds.to_zarr(folder, mode="w", encoding=encoding, consolidated=True)


def _to_zarr_atomic(ds: Any, path: Path, chunk: int, compress: bool = True) -> None:
    """Write ``ds`` as a new Zarr store at ``path`` (built beside it, then moved in place)."""
    if path.exists() and not _is_store(path):
        raise FileExistsError(f"{path} exists and is not a Zarr store; not replacing it")
    tmp = _new_store_dir(path)
    try:
        _to_zarr_dir(ds, tmp, chunk, compress)
        _replace_dir(tmp, path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


class ZarrWriter:
    """Appends saved frames to a Zarr store as they are made.

    The store holds the same variables, coordinates and attributes as the dataset of a
    :class:`FrameRecorder`; ``u``, ``v``, the per-frame diagnostics and ``time`` are chunked
    along ``time`` and grow by one frame per :meth:`add`. ``time`` is appended last and the
    consolidated metadata rewritten after it, so a reader (``xarray.open_zarr``) sees whole
    frames only. A frame costs some tens of milliseconds of file work (about 50 ms for a
    201-node layer here, most of it zarr's metadata), so save frames no more often than needed.

    A new store is built beside ``path`` (a hidden ``.NAME.zarr.*.tmp`` folder) and moved onto
    ``path`` with its first frame, so an older store there is kept until the new run has a
    frame to show (:attr:`placed` tells whether it happened).

    Parameters
    ----------
    path
        The store (a directory whose name ends in ``.zarr``).
    grid
        The mesh of the run.
    attrs
        Attributes of the run; with ``frames=None`` a new store is created with them.
    frames
        ``None`` to create a new store (replacing an older grainflow store at ``path`` with
        its first frame); an integer to continue an existing store, cut back to its first
        ``frames`` frames (the frames a checkpoint knows of).
    before_placing
        Called just before a new store replaces ``path`` (to remove what belonged to the old
        one, such as its checkpoint).
    units
        The units of the run (its variables' ``units`` attributes).
    compress
        Compress the store's arrays with zarr's default compressor (``False``: none).
    """

    def __init__(self, path: str | Path, grid: Any, attrs: dict[str, Any],
                 frames: int | None = None,
                 before_placing: Callable[[], None] | None = None,
                 units: Units = NONDIMENSIONAL, compress: bool = True) -> None:
        self.path = Path(path)
        self.grid = grid
        self._frames = 0
        self._before_placing = before_placing
        self._building: Path | None = None
        if frames is None:
            if self.path.exists() and not _is_store(self.path):
                raise FileExistsError(f"{self.path} exists and is not a Zarr store; not "
                                      "replacing it")
            self._building = _new_store_dir(self.path)
            try:
                _to_zarr_dir(FrameRecorder(grid, units).dataset(attrs), self._building,
                             _time_chunk(grid.shape), compress)
            except BaseException:
                self.discard()
                raise
        elif not _is_store(self.path):
            raise FileNotFoundError(f"{self.path}: no Zarr store to continue")
        self._open(self._building or self.path)
        self.last_time = math.nan
        if frames is not None:
            if frames > self._frames:
                raise ValueError(
                    f"{self.path}: holds {self._frames} frames, the checkpoint needs {frames}"
                )
            for arr in self._arrays.values():
                arr.resize((frames, *arr.shape[1:]))
            self._frames = frames
            if frames:
                self.last_time = float(self._arrays["time"][frames - 1])
            self._consolidate()
            self.update_attrs(attrs)

    def _open(self, where: Path) -> None:
        import zarr

        self._group = zarr.open_group(str(where), mode="r+", use_consolidated=False)
        self._scalars = tuple(FrameRecorder(self.grid).scalars)  # this grid's dimension's
        names = ("u", "v", *self._scalars, "time")
        missing = [k for k in names if k not in self._group]
        if missing:
            raise ValueError(f"{self.path}: not a grainflow result (no {', '.join(missing)})")
        self._arrays: dict[str, Any] = {k: self._group[k] for k in names}
        self._frames = int(self._arrays["time"].shape[0])

    @property
    def placed(self) -> bool:
        """Whether the store is at :attr:`path` (a new one is, once it has its first frame)."""
        return self._building is None

    @property
    def _where(self) -> Path:
        return self._building or self.path

    def discard(self) -> None:
        """Remove a new store that never got a frame (``path`` is left as it was)."""
        if self._building is not None:
            shutil.rmtree(self._building, ignore_errors=True)

    def _place(self) -> None:
        assert self._building is not None
        if self._before_placing is not None:
            self._before_placing()
        _replace_dir(self._building, self.path)
        self._building = None
        self._open(self.path)

    def __len__(self) -> int:
        return self._frames

    def add(self, t: float, u: np.ndarray, v: np.ndarray, scalars: dict[str, float]) -> None:
        """Append one frame; readers see it once it is complete."""
        arrays = self._arrays
        data: dict[str, np.ndarray] = {
            "u": np.asarray(u, dtype=np.float64)[None],
            "v": np.asarray(v, dtype=np.float64)[None],
        }
        for k in self._scalars:
            data[k] = np.asarray([scalars[k]], dtype=arrays[k].dtype)
        for k, x in data.items():
            arrays[k].append(x, axis=0)
        arrays["time"].append(np.asarray([t], dtype=np.float64), axis=0)  # last: frame complete
        self._frames += 1
        self.last_time = float(t)
        self._consolidate()
        if self._building is not None:
            self._place()

    def update_attrs(self, attrs: dict[str, Any]) -> None:
        """Replace the run's attributes (status, step counts, wall time ...).

        The group is opened through its consolidated metadata (current after every frame), so
        the attributes and the consolidated metadata are written together in one atomic
        replacement of ``zarr.json``: a reader never finds the store without them.
        """
        import zarr

        with _quiet_zarr():
            group = zarr.open_group(str(self._where), mode="r+", use_consolidated=True)
            group.attrs.update(attrs)

    def _consolidate(self) -> None:
        import zarr

        with _quiet_zarr():
            zarr.consolidate_metadata(str(self._where))


def write(ds: Any, path: str | Path, compress: bool = True) -> Path:
    """Write ``ds`` to ``path`` atomically: a reader never sees a half-written result.

    A path ending in ``.zarr`` gets a Zarr store (chunked along time, zarr's default
    compressor), any other a netCDF file (zlib level 4, the layers chunked by frame,
    :func:`grainflow.cf.netcdf_encoding`). ``compress=False`` writes them uncompressed.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if is_zarr(path):
        shape = ds["u"].shape[1:] if "u" in ds.variables else (1,)
        _to_zarr_atomic(ds, path, _time_chunk(shape), compress)
        return path
    try:
        with atomic_file(path) as tmp:
            ds.to_netcdf(tmp, engine=netcdf_engine(), encoding=cf.netcdf_encoding(ds, compress))
    except OSError as exc:
        raise OSError(exc.errno or errno.EIO, exc.strerror or one_line(exc), str(path)) from None
    except (RuntimeError, ValueError) as exc:  # the netCDF and HDF5 libraries' write errors
        raise OSError(errno.EIO, f"{one_line(exc, 120)}; is the disk full?", str(path)) from None
    return path


def partial_path(path: str | Path) -> Path:
    """Where a netCDF run that failed or was interrupted keeps its frames: ``NAME.partial.nc``
    beside ``NAME.nc`` (which only ever holds a complete run)."""
    path = Path(path)
    return path.with_name(f"{path.stem}.partial{path.suffix}")


#: Names of the temporary files grainflow and zarr make: ``.NAME.<random>.tmp`` beside an
#: output (results, checkpoints, stores being built) and ``<chunk>.<uuid>.partial`` in a store.
_TEMP_INSIDE = re.compile(r".+\.[0-9a-f]{32}\.partial")


def remove_litter(path: str | Path) -> list[Path]:
    """Remove the temporary files a killed run writing ``path`` left; return them.

    Only call it while holding the output's lock (:func:`grainflow.locks.hold`): another
    run's temporary files would look the same.
    """
    path = Path(path)
    found: list[Path] = []
    folder = path.parent
    if folder.is_dir():
        names = (path.name, partial_path(path).name)
        for entry in folder.iterdir():
            if entry.name.endswith(".tmp") and any(
                entry.name.startswith(f".{name}.") for name in names
            ):
                found.append(entry)
    if path.is_dir() and _is_store(path):
        found.extend(p for p in path.rglob("*.partial") if _TEMP_INSIDE.fullmatch(p.name))
    for entry in found:
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            entry.unlink(missing_ok=True)
    return found


def open_result(path: str | Path) -> Any:
    """Open a result written by grainflow (netCDF or Zarr), loaded into memory."""
    import xarray as xr

    path = Path(path)
    if path.is_dir():
        if not _is_store(path):
            raise ValueError(f"{path} is a folder but not a Zarr store")
        with xr.open_zarr(path) as ds:
            return ds.load()
    with xr.open_dataset(path, engine=netcdf_engine()) as ds:
        return ds.load()
