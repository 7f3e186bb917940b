"""Compiled loops over plain arrays (numba, cached on disk): one module per model family.

Importing this package, before any kernel, sets up numba's on-disk cache of the compiled
kernels, so that they are compiled once per machine:

- the cache is a per-user folder (:func:`cache_dir`): under ``NUMBA_CACHE_DIR`` when the user
  set it, else ``GRAINFLOW_CACHE_DIR``, else ``$XDG_CACHE_HOME/grainflow`` or
  ``~/.cache/grainflow``, in a subfolder named after a digest of every kernel file: numba
  checks a cached kernel against its own file only, not against the kernels it calls in other
  files, so a new digest (any kernel changed) starts a new cache rather than trust a stale one;
- in an installed copy (under ``site-packages``) every kernel file gets a modification time
  derived from that digest: numba keys its cache on the file's time and size, and a reinstall
  writes the files anew; with the same content they keep the same time, so the cache of a
  reinstalled grainflow still holds. (A source checkout is left as it is.)
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

__all__ = ["cache_dir", "digest"]

_HERE = Path(__file__).resolve().parent
_FILES = sorted(_HERE.glob("*.py"))


def digest() -> str:
    """A digest of the content of every kernel file (12 hex digits)."""
    h = hashlib.sha1()
    for path in _FILES:
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:12]


_DIGEST = digest()


def cache_dir() -> Path:
    """The folder of the compiled kernels of this grainflow (see the module notes)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        base = Path(os.environ["NUMBA_CACHE_DIR"])
        if base.name.startswith("kernels-"):  # a child process of a run: set below
            base = base.parent
    elif os.environ.get("GRAINFLOW_CACHE_DIR"):
        base = Path(os.environ["GRAINFLOW_CACHE_DIR"])
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "grainflow"
    return base / f"kernels-{_DIGEST}"


def _point_the_cache() -> None:
    folder = str(cache_dir())
    config = sys.modules.get("numba.core.config")
    os.environ["NUMBA_CACHE_DIR"] = folder  # also for the processes this one starts
    if config is not None:  # numba was imported first: its config read the variable already
        config.CACHE_DIR = folder  # type: ignore[attr-defined]


def _stamp_the_sources() -> None:
    if not any(part in ("site-packages", "dist-packages") for part in _HERE.parts):
        return
    stamp = 1_000_000_000 + int(_DIGEST[:7], 16)  # 2001-09-09 plus up to 8.5 years
    for path in _FILES:
        try:
            if int(path.stat().st_mtime) != stamp:
                os.utime(path, (stamp, stamp))
        except OSError:  # a read-only installation is never rewritten, nor reinstalled
            return


_point_the_cache()
_stamp_the_sources()
