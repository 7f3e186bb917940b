"""Output: frames to :class:`xarray.Dataset`, written atomically as netCDF, or streamed to Zarr.

Variables and their attributes come from the field table in :mod:`grainflow.fields`.

A ``.nc`` result is written once, atomically, when the run ends. A ``.zarr`` result is a
directory that :class:`ZarrWriter` creates when the run starts and appends every saved frame to
as soon as it is made (chunked along ``time``), so ``xarray.open_zarr`` can read a run that is
still going. Every file of the store is replaced atomically and the store's consolidated
metadata is rewritten after a frame is complete, so a reader sees whole frames only; a run that
is killed keeps every frame it appended.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from grainflow.fields import FIELDS

__all__ = ["FrameRecorder", "ZarrWriter", "atomic_file", "is_zarr", "open_result", "write"]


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
_SCALARS_2D = ("footprint", "volume")


class FrameRecorder:
    """Collects saved frames in memory and turns them into a dataset."""

    def __init__(self, grid: Any) -> None:
        self.grid = grid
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
        """The frames as a dataset with dims ``(time, *grid.dims)``."""
        import xarray as xr

        dims = ("time", *self.grid.dims)
        u, v = self._stacked(self.u), self._stacked(self.v)
        data: dict[str, Any] = {"u": (dims, u), "v": (dims, v)}
        for k, values in self.scalars.items():
            dtype = np.int64 if k == "steps" else np.float64
            data[k] = (("time",), np.asarray(values, dtype=dtype))
        ds = xr.Dataset(data, coords={"time": np.asarray(self.times), **self.grid.coords()})
        for name in ds.variables:
            meta = FIELDS.get(str(name))
            if meta is not None:
                ds[name].attrs.update(units=meta.units, long_name=meta.long_name)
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


def _replace_dir(tmp: Path, path: Path) -> None:
    if path.exists():
        if not _is_store(path):
            raise FileExistsError(f"{path} exists and is not a Zarr store; not replacing it")
        shutil.rmtree(path)
    os.replace(tmp, path)


def _to_zarr_atomic(ds: Any, path: Path, chunk: int) -> None:
    """Write ``ds`` as a new Zarr store at ``path`` (built beside it, then moved in place)."""
    if path.exists() and not _is_store(path):
        raise FileExistsError(f"{path} exists and is not a Zarr store; not replacing it")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp makes folders private; results are not
    encoding = {
        str(name): {"chunks": (chunk, *ds[name].shape[1:])}
        for name in ds.variables
        if ds[name].dims[:1] == ("time",)
    }
    try:
        with _quiet_zarr():
            ds.to_zarr(tmp, mode="w", encoding=encoding, consolidated=True)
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

    Parameters
    ----------
    path
        The store (a directory whose name ends in ``.zarr``).
    grid
        The mesh of the run.
    attrs
        Attributes of the run; with ``frames=None`` a new store is created with them.
    frames
        ``None`` to create a new store (replacing an older grainflow store at ``path``); an
        integer to continue an existing store, cut back to its first ``frames`` frames (the
        frames a checkpoint knows of).
    """

    def __init__(self, path: str | Path, grid: Any, attrs: dict[str, Any],
                 frames: int | None = None) -> None:
        import zarr

        self.path = Path(path)
        self.grid = grid
        if frames is None:
            _to_zarr_atomic(FrameRecorder(grid).dataset(attrs), self.path, _time_chunk(grid.shape))
        elif not _is_store(self.path):
            raise FileNotFoundError(f"{self.path}: no Zarr store to continue")
        self._group = zarr.open_group(str(self.path), mode="r+", use_consolidated=False)
        self._scalars = tuple(FrameRecorder(grid).scalars)  # those of this grid's dimension
        names = ("u", "v", *self._scalars, "time")
        missing = [k for k in names if k not in self._group]
        if missing:
            raise ValueError(f"{self.path}: not a grainflow result (no {', '.join(missing)})")
        self._arrays: dict[str, Any] = {k: self._group[k] for k in names}
        self._frames = int(self._arrays["time"].shape[0])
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

    def update_attrs(self, attrs: dict[str, Any]) -> None:
        """Replace the run's attributes (status, step counts, wall time ...).

        The group is opened through its consolidated metadata (current after every frame), so
        the attributes and the consolidated metadata are written together in one atomic
        replacement of ``zarr.json``: a reader never finds the store without them.
        """
        import zarr

        with _quiet_zarr():
            group = zarr.open_group(str(self.path), mode="r+", use_consolidated=True)
            group.attrs.update(attrs)

    def _consolidate(self) -> None:
        import zarr

        with _quiet_zarr():
            zarr.consolidate_metadata(str(self.path))


def write(ds: Any, path: str | Path) -> Path:
    """Write ``ds`` to ``path`` atomically: a reader never sees a half-written result.

    A path ending in ``.zarr`` gets a Zarr store (chunked along time), any other a netCDF file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if is_zarr(path):
        _to_zarr_atomic(ds, path, _time_chunk(ds["u"].shape[1:]))
        return path
    with atomic_file(path) as tmp:
        ds.to_netcdf(tmp, engine=netcdf_engine())
    return path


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
