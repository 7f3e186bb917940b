"""What every figure shares: the Agg backend, atomic saving, the choice of frames, headings,
and the animation formats (the writers are in :mod:`grainflow.viz.animation`).

Figures are written with the non-interactive Agg backend, atomically (a half-written image or
animation is never left behind).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from grainflow.io import atomic_file

__all__ = [
    "agg", "animation_formats", "animation_suffix", "heading", "pick_frames", "save_figure",
]


def save_figure(fig: Any, path: str | Path) -> Path:
    """Save a matplotlib figure atomically and close it."""
    import matplotlib.pyplot as plt

    path = Path(path)
    try:
        with atomic_file(path, path.suffix) as tmp:
            fig.savefig(tmp, dpi=120, bbox_inches="tight")
    finally:
        plt.close(fig)
    return path


def agg() -> Any:
    """matplotlib's pyplot on the non-interactive Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def pick_frames(times: np.ndarray, count: int) -> list[int]:
    """At most ``count`` frame indices spread evenly over ``times`` (all of them if fewer)."""
    if times.size <= count:
        return list(range(times.size))
    return sorted({round(float(i)) for i in np.linspace(0, times.size - 1, count)})


def heading(ds: Any, title: str, width: int | None = 100) -> str:
    """``title: model (parameters)``, on two lines when longer than ``width`` characters
    (``None``: always one line)."""
    a = ds.attrs
    params = ", ".join(f"{k}={float(a[k]):g}" for k in ("alpha", "beta", "gamma") if k in a)
    model = f"{a.get('model', '')} ({params})" if params else str(a.get("model", ""))
    if not title:
        return model
    one_line = f"{title}: {model}"
    return one_line if width is None or len(one_line) <= width else f"{title}\n{model}"


def animation_formats() -> list[str]:
    """The animation formats this machine can write: ``"gif"`` always, ``"mp4"`` with ffmpeg."""
    import matplotlib.animation as manimation

    formats = ["gif"]
    if manimation.writers.is_available("ffmpeg"):
        formats.append("mp4")
    return formats


def animation_suffix(path: Path) -> str:
    """The suffix of an animation file this machine can write (``".gif"``, ``".mp4"``).

    Raises
    ------
    ValueError
        For another suffix, or ``.mp4`` without ffmpeg.
    """
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"{path}: animations are written as .gif or .mp4, not {suffix!r}")
    if suffix == ".mp4" and "mp4" not in animation_formats():
        raise ValueError(f"{path}: writing .mp4 needs ffmpeg, which is not installed")
    return suffix
