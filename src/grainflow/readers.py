"""File inputs, checked before they are read: scenario and sweep files, arrays, masks.

Every file grainflow reads on a user's behalf goes through here. It must be a regular file
(a FIFO, a device or a folder would hang a reader or fill the memory), of the type its name
says (the first bytes are checked), and of a size known to fit before anything is read:

* a TOML file (scenario, sweep) is at most :data:`MAX_TOML_BYTES`;
* a ``.npy`` array's header is read first: its dtype must hold real numbers (booleans,
  integers or floats: not strings, records, objects or complex values), its shape must be the
  grid's and the file must hold exactly the bytes the header declares;
* a ``.png`` mask's header is read first: at most :data:`MAX_MASK_PIXELS` pixels, whose
  decoding must fit in the memory this process may use (:mod:`grainflow.limits`);
* a ``.nc`` field's variable must hold real numbers and, at its last time, the grid's shape,
  which is checked before its values are read.

Every problem is one line (a :class:`~grainflow.errors.ScenarioError`) naming the file.
"""

from __future__ import annotations

import os
import stat
import struct
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import numpy as np

from grainflow.errors import ScenarioError, one_line
from grainflow.limits import available, size_text

__all__ = [
    "MAX_MASK_PIXELS",
    "MAX_TOML_BYTES",
    "check_regular",
    "check_result",
    "load_nc_field",
    "load_npy",
    "load_png_mask",
    "open_regular",
    "read_text",
]

#: Largest scenario or sweep file.
MAX_TOML_BYTES = 1 << 20
#: Most pixels of a ``.png`` mask (8192 x 8192); masks are resampled to the grid anyway.
MAX_MASK_PIXELS = 1 << 26
#: Bytes per pixel while a ``.png`` mask is decoded (four float32 channels, two float64 copies).
_PNG_BYTES_PER_PIXEL = 32

_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def _kind(mode: int) -> str:
    for test, name in _KINDS:
        if test(mode):
            return name
    return "not a regular file"


def _check_stat(st: os.stat_result, path: Path, where: str, max_bytes: int | None,
                what: str) -> int:
    # "pile.toml: a FIFO ..." for the file itself, "pile.toml [initial] u: 'u.npy' is ..."
    subject = f"{where}:" if where == str(path) else f"{where}: {str(path)!r} is"
    if not stat.S_ISREG(st.st_mode):
        raise ScenarioError(f"{subject} {_kind(st.st_mode)}, not a regular file")
    if max_bytes is not None and st.st_size > max_bytes:
        raise ScenarioError(
            f"{subject} {size_text(st.st_size)}, more than the {size_text(max_bytes)} {what} "
            "may be"
        )
    return int(st.st_size)


def check_regular(path: Path, where: str, max_bytes: int | None = None,
                  what: str = "this file") -> int:
    """The size of ``path``, which must be an existing regular file of at most ``max_bytes``.

    For files a library opens by name; :func:`open_regular` also closes the gap between the
    check and the opening.
    """
    try:
        st = path.stat()  # a symbolic link to a regular file is a regular file
    except FileNotFoundError:
        raise ScenarioError(f"{where}: file {str(path)!r} not found") from None
    except OSError as exc:
        raise ScenarioError(f"{where}: cannot read {str(path)!r} ({exc.strerror})") from None
    return _check_stat(st, path, where, max_bytes, what)


@contextmanager
def open_regular(path: Path, where: str, max_bytes: int | None = None,
                 what: str = "this file") -> Iterator[tuple[IO[bytes], int]]:
    """Open a regular file for reading without blocking on a FIFO; yield it and its size."""
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise ScenarioError(f"{where}: file {str(path)!r} not found") from None
    except OSError as exc:
        raise ScenarioError(f"{where}: cannot read {str(path)!r} ({exc.strerror})") from None
    try:
        size = _check_stat(os.fstat(fd), path, where, max_bytes, what)
    except BaseException:
        os.close(fd)
        raise
    with os.fdopen(fd, "rb") as fh:
        yield fh, size


def read_text(path: Path, where: str, what: str) -> str:
    """The text of a small UTF-8 file (a scenario or sweep file)."""
    with open_regular(path, where, MAX_TOML_BYTES, f"a {what} file") as (fh, _size):
        try:
            data = fh.read()
        except OSError as exc:
            raise ScenarioError(f"{where}: cannot read {what} file ({exc.strerror})") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{where}: cannot read {what} file (not UTF-8 text: {exc.reason} "
                            f"at byte {exc.start})") from None


def _dtype_problem(dtype: np.dtype[Any]) -> str | None:
    """Why an array of ``dtype`` is not a field of real numbers, or ``None`` if it is one."""
    if dtype.fields is not None or dtype.subdtype is not None:
        return f"records (the structured dtype {dtype})"
    if dtype.kind in "biuf":
        return None
    names = {"c": "complex numbers", "U": "strings", "S": "byte strings", "O": "Python objects",
             "M": "dates", "m": "time spans", "V": "raw bytes"}
    return f"{names.get(dtype.kind, 'values that are not numbers')} (dtype {dtype})"


def _shape_text(shape: tuple[int, ...]) -> str:
    return str(tuple(int(k) for k in shape))


def check_array(values: np.ndarray, where: str, shape: tuple[int, ...],
                hint: str = "n + 1 nodes") -> np.ndarray:
    """A NumPy array given in place of a file (:func:`load_npy`'s checks: real numbers of the
    grid's ``shape``; and finite), as a float64 copy."""
    values = np.asarray(values)
    problem = _dtype_problem(values.dtype)
    if problem is not None:
        raise ScenarioError(f"{where}: the array holds {problem}; give real numbers")
    if values.shape != tuple(shape):
        raise ScenarioError(f"{where}: the array has shape {_shape_text(values.shape)}, the "
                            f"grid needs {_shape_text(shape)} ({hint})")
    out = np.array(values, dtype=np.float64)
    bad = ~np.isfinite(out)
    if bad.any():
        index = tuple(int(k) for k in np.argwhere(bad)[0])
        raise ScenarioError(f"{where}: the array is not finite at index {index} "
                            f"(value {out[index]})")
    return out


def load_npy(path: Path, where: str, shape: tuple[int, ...],
             hint: str = "n + 1 nodes") -> np.ndarray:
    """A ``.npy`` array of the grid's ``shape``, as float64; the header is checked first.

    ``hint`` follows the grid's shape in the message about a wrong shape.
    """
    from numpy.lib import format as npformat

    with open_regular(path, where) as (fh, size):
        try:
            version = npformat.read_magic(fh)
            if version == (1, 0):
                declared, fortran, dtype = npformat.read_array_header_1_0(fh)
            elif version in ((2, 0), (3, 0)):
                declared, fortran, dtype = npformat.read_array_header_2_0(fh)
            else:
                raise ValueError(f"format version {version} is not one NumPy writes")
        except (ValueError, OSError, EOFError, SyntaxError, TypeError, struct.error) as exc:
            what = "an empty file" if size == 0 else one_line(exc, 120)
            raise ScenarioError(f"{where}: {str(path)!r} is not a .npy array ({what})") from None
        problem = _dtype_problem(dtype)
        if problem is not None:
            raise ScenarioError(f"{where}: {str(path)!r} holds {problem}; give real numbers")
        count = int(np.prod(declared, dtype=object))
        if tuple(declared) != tuple(shape):
            raise ScenarioError(
                f"{where}: {str(path)!r} holds {count} values of shape {_shape_text(declared)}, "
                f"the grid needs {_shape_text(shape)} ({hint})"
            )
        offset = fh.tell()
        nbytes = count * dtype.itemsize
        if size - offset != nbytes:
            what = "is truncated" if size - offset < nbytes else "is longer than its header says"
            raise ScenarioError(
                f"{where}: {str(path)!r} {what}: its header declares {count} values of "
                f"{dtype} ({nbytes} bytes), the file holds {size - offset} bytes after it"
            )
        try:
            data = fh.read(nbytes)
        except OSError as exc:
            raise ScenarioError(f"{where}: cannot read {str(path)!r} ({exc.strerror})") from None
    if len(data) != nbytes:
        raise ScenarioError(f"{where}: {str(path)!r} changed while it was read")
    values = np.frombuffer(data, dtype=dtype)
    values = values.reshape(declared, order="F" if fortran else "C")
    return np.array(values, dtype=np.float64)


_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_CHANNELS = {0: 1, 2: 3, 3: 4, 4: 2, 6: 4}


def load_png_mask(path: Path, where: str, shape: tuple[int, ...]) -> np.ndarray:
    """A ``.png`` image resampled to the grid's ``shape``: true where it is light.

    The gray level is the mean of the red, green and blue channels (the value of a gray
    image); a pixel of level ``>= 0.5`` is on the mask. The image's top row is the largest
    ``y``. The header's size is checked before the image is decoded.
    """
    limit = 256 << 20
    with open_regular(path, where, limit, "a .png mask") as (fh, _size):
        head = fh.read(33)
    if len(head) < 33 or head[:8] != _PNG_SIGNATURE or head[12:16] != b"IHDR":
        raise ScenarioError(f"{where}: {str(path)!r} is not a PNG image")
    width, height, _depth, color = struct.unpack(">IIBB", head[16:26])
    if width == 0 or height == 0 or color not in _PNG_CHANNELS:
        raise ScenarioError(f"{where}: {str(path)!r} is not a valid PNG image (its header "
                            f"declares {width} x {height} pixels of color type {color})")
    pixels = width * height
    if pixels > MAX_MASK_PIXELS:
        raise ScenarioError(
            f"{where}: {str(path)!r} is a {width} x {height} image ({pixels} pixels); a mask "
            f"may have at most {MAX_MASK_PIXELS} (it is resampled to the grid's "
            f"{shape[1]} x {shape[0]} nodes)"
        )
    memory = available()
    need = pixels * _PNG_BYTES_PER_PIXEL
    if need > memory.free:
        raise ScenarioError(f"{where}: decoding the {width} x {height} image {str(path)!r} "
                            f"needs {size_text(need)}; {memory.text}")
    try:
        import matplotlib.image as mpimg

        image = np.asarray(mpimg.imread(path), dtype=np.float64)
    except Exception as exc:  # Pillow's and zlib's errors have no common base
        raise ScenarioError(f"{where}: cannot read {str(path)!r} as a PNG image "
                            f"({one_line(exc, 120)})") from None
    gray = image[..., :3].mean(axis=-1) if image.ndim == 3 else image
    gray = gray[::-1]  # the image's top row is the largest y
    rows = np.rint(np.linspace(0, gray.shape[0] - 1, shape[0])).astype(int)
    cols = np.rint(np.linspace(0, gray.shape[1] - 1, shape[1])).astype(int)
    return np.asarray(gray[np.ix_(rows, cols)] >= 0.5)


_NC_SIGNATURES = (b"CDF\x01", b"CDF\x02", b"CDF\x05", b"\x89HDF\r\n\x1a\n")


def load_nc_field(path: Path, where: str, name: str, shape: tuple[int, ...]) -> np.ndarray:
    """The variable ``name`` of a netCDF file (its last time if it has one), as float64."""
    with open_regular(path, where) as (fh, _size):
        head = fh.read(8)
    if not head.startswith(_NC_SIGNATURES):
        what = "an empty file" if not head else f"it starts with {head[:8]!r}"
        raise ScenarioError(f"{where}: {str(path)!r} is not a netCDF file ({what})")
    import xarray as xr

    from grainflow.io import netcdf_engine

    try:
        ds = xr.open_dataset(path, engine=netcdf_engine(), cache=False)
    except Exception as exc:  # the netCDF and HDF5 libraries raise many kinds
        raise ScenarioError(f"{where}: cannot read {str(path)!r} as netCDF "
                            f"({one_line(exc, 120)})") from None
    with ds:
        if name not in ds:
            raise ScenarioError(f"{where}: {str(path)!r} has no variable {name!r}")
        da = ds[name]
        problem = _dtype_problem(da.dtype)
        if problem is not None:
            raise ScenarioError(
                f"{where}: variable {name!r} of {str(path)!r} holds {problem}; give real numbers"
            )
        if "time" in da.dims:
            da = da.isel(time=-1)
        if tuple(da.shape) != tuple(shape):
            raise ScenarioError(
                f"{where}: {str(path)!r} holds {da.size} values of shape "
                f"{_shape_text(da.shape)}, the grid needs {_shape_text(shape)} (n + 1 nodes)"
            )
        try:
            values = np.array(da.values, dtype=np.float64)
        except Exception as exc:
            raise ScenarioError(f"{where}: cannot read variable {name!r} of {str(path)!r} "
                                f"({one_line(exc, 120)})") from None
    return values


def check_result(path: Path) -> None:
    """A result to read (``grainflow plot``): a Zarr store, or a regular netCDF file that fits
    in the memory this process may use (it is read whole)."""
    where = str(path)
    if path.is_dir():
        if not ((path / "zarr.json").exists() or (path / ".zgroup").exists()):
            raise ScenarioError(f"{where}: a folder that is not a Zarr store")
        return
    memory = available()
    with open_regular(path, where) as (fh, size):
        head = fh.read(8)
    if not head.startswith(_NC_SIGNATURES):
        what = "an empty file" if not head else f"it starts with {head[:8]!r}"
        raise ScenarioError(f"{where}: not a netCDF file ({what})")
    if 2 * size > memory.free:
        raise ScenarioError(f"{where}: reading its {size_text(size)} needs about "
                            f"{size_text(2 * size)}; {memory.text}")
