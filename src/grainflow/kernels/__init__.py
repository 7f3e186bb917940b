"""Compiled loops over plain arrays (numba, cached on disk): one module per model family.

Importing this package, before any kernel, does two things for numba's on-disk cache of the
compiled kernels, so that they are compiled once per machine:

- it points the cache at a per-user folder (:func:`cache_dir`): ``NUMBA_CACHE_DIR`` when the
  user set it, else ``GRAINFLOW_CACHE_DIR/numba``, else ``$XDG_CACHE_HOME/grainflow/numba`` or
  ``~/.cache/grainflow/numba``, created on first use;
- in an installed copy (under ``site-packages``), it gives every kernel file a modification
  time derived from its content. numba keys its cache on the file's time and size, and a
  reinstall writes the files anew; with the same content they keep the same time, so the cache
  of a reinstalled grainflow still holds. (A source checkout is left as it is.)
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

__all__ = ["cache_dir"]

_HERE = Path(__file__).resolve().parent


def cache_dir() -> Path:
    """The folder of numba's compiled kernels (see the module notes)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"])
    if os.environ.get("GRAINFLOW_CACHE_DIR"):
        return Path(os.environ["GRAINFLOW_CACHE_DIR"]) / "numba"
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "grainflow" / "numba"


def _point_the_cache() -> None:
    folder = str(cache_dir())
    os.environ.setdefault("NUMBA_CACHE_DIR", folder)
    config = sys.modules.get("numba.core.config")
    if config is not None:  # numba was imported first: its config read the variable already
        config.CACHE_DIR = folder  # type: ignore[attr-defined]


def _stamp_the_sources() -> None:
    if not any(part in ("site-packages", "dist-packages") for part in _HERE.parts):
        return
    for path in _HERE.glob("*.py"):
        try:
            digest = hashlib.sha1(path.read_bytes()).hexdigest()
            stamp = 1_000_000_000 + int(digest[:7], 16)  # 2001-09-09 plus up to 8.5 years
            if int(path.stat().st_mtime) != stamp:
                os.utime(path, (stamp, stamp))
        except OSError:  # a read-only installation is never rewritten, nor reinstalled
            return


_point_the_cache()
_stamp_the_sources()
