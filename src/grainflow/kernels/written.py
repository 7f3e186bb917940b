"""Kernels written out as Python source before numba compiles them.

Numba compiles a loop whose offsets and lengths are constants in its source several times
faster than one that reads them from arrays or gets them from small functions it inlines
(:mod:`grainflow.kernels.stencil_codegen`, :mod:`grainflow.kernels.continuum2d`). Such kernels
are written from templates as the source of a module of their own, which :func:`load` keeps in
the per-user cache folder (:func:`grainflow.kernels.cache_dir`) and imports: numba caches the
compiled kernels beside it, as for any module.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
from types import ModuleType

__all__ = ["load"]

_LOADED: dict[str, ModuleType] = {}


def load(stem: str, text: str) -> ModuleType:
    """The module of source ``text``, written once as ``written/{stem}_{digest}.py`` in the
    cache folder and imported once per process."""
    from grainflow.kernels import cache_dir

    digest = hashlib.sha1(text.encode()).hexdigest()[:12]
    name = f"grainflow_{stem}_{digest}"
    if name in _LOADED:
        return _LOADED[name]
    folder = cache_dir() / "written"
    path = folder / f"{stem}_{digest}.py"
    if not path.exists() or path.read_text() != text:
        folder.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(text)
        tmp.replace(path)  # atomic: two runs at once write the same text
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    _LOADED[name] = module
    return module
