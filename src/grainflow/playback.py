"""How an animation plays: its frame rate and its size in pixels, checked once for the command
line (``--fps``, ``--size``), the scenario's ``[run]`` keys ``fps`` and ``size``, and the Python
API (:func:`grainflow.viz.animation.animate`).

An animation shows every saved frame. Unless a rate is given, it is chosen from the number of
frames so that the animation lasts at least :data:`MIN_SECONDS` (and at most
:data:`MAX_AUTO_FPS` frames a second for long runs): ``fps = min(MAX_AUTO_FPS, n / MIN_SECONDS)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

__all__ = [
    "MAX_AUTO_FPS", "MAX_FPS", "MIN_FPS", "MIN_SECONDS", "SIZE_RANGE", "Playback", "check_fps",
    "check_size", "parse_size",
]

#: The shortest animation made when no rate is given [s].
MIN_SECONDS = 3.0
#: The rate chosen for long runs [frames/s].
MAX_AUTO_FPS = 20.0
#: The rates accepted: a GIF frame lasts a whole number of hundredths of a second, and browsers
#: show frames shorter than 1/50 s for 1/10 s.
MIN_FPS, MAX_FPS = 0.1, 50.0
#: The smallest and largest side of an animation [pixels].
SIZE_RANGE = (160, 4096)


def check_fps(value: Any, where: str) -> float:
    """``value`` as a frame rate in [:data:`MIN_FPS`, :data:`MAX_FPS`]; a ``ValueError`` of one
    line starting with ``where`` otherwise."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{where} must be a number of frames per second, got {value!r}")
    rate = float(value)
    if not (math.isfinite(rate) and MIN_FPS <= rate <= MAX_FPS):
        raise ValueError(f"{where} must lie in [{MIN_FPS:g}, {MAX_FPS:g}] frames per second, "
                         f"got {rate:g}")
    return rate


def check_size(value: Any, where: str) -> tuple[int, int]:
    """``value`` (a pair of whole numbers) as ``(width, height)`` in pixels, each side within
    :data:`SIZE_RANGE`; a ``ValueError`` of one line starting with ``where`` otherwise."""
    if not isinstance(value, list | tuple) or len(value) != 2 or any(
            isinstance(v, bool) or not isinstance(v, int) for v in value):
        raise ValueError(f"{where} must be [width, height] in whole pixels, got {value!r}")
    lo, hi = SIZE_RANGE
    if not all(lo <= v <= hi for v in value):
        raise ValueError(f"{where} {value[0]}x{value[1]}: each side must lie in [{lo}, {hi}] "
                         "pixels")
    return int(value[0]), int(value[1])


def parse_size(text: str, where: str) -> tuple[int, int]:
    """``"WIDTHxHEIGHT"`` (e.g. ``"960x600"``) as a checked ``(width, height)``."""
    parts = text.lower().replace("×", "x").split("x")
    if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
        raise ValueError(f"{where} {text!r}: give WIDTHxHEIGHT in pixels, e.g. 960x600")
    return check_size([int(p) for p in parts], where)


@dataclass(frozen=True)
class Playback:
    """The rate and size of an animation; ``None``: chosen from the frames and the figure.

    Parameters
    ----------
    fps
        Frames per second, in [:data:`MIN_FPS`, :data:`MAX_FPS`]; default: from the number of
        frames (:meth:`rate`).
    size
        ``(width, height)`` in pixels, each within :data:`SIZE_RANGE`; default: the figure's.
    """

    fps: float | None = None
    size: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        if self.fps is not None:
            object.__setattr__(self, "fps", check_fps(self.fps, "fps"))
        if self.size is not None:
            object.__setattr__(self, "size", check_size(self.size, "size"))

    def rate(self, frames: int) -> float:
        """Frames per second for ``frames`` frames: the given rate, or
        ``min(MAX_AUTO_FPS, frames / MIN_SECONDS)`` (at least :data:`MIN_FPS`)."""
        if self.fps is not None:
            return self.fps
        return max(MIN_FPS, min(MAX_AUTO_FPS, frames / MIN_SECONDS))

    def frame_ms(self, frames: int) -> int:
        """How long one frame of a GIF shows [ms]: ``1000 / rate`` rounded *up* to the GIF's
        hundredths of a second, so that the default animation lasts at least
        :data:`MIN_SECONDS`."""
        return 10 * math.ceil(100.0 / self.rate(frames) - 1e-9)

    def with_defaults(self, fps: float | None, size: tuple[int, int] | None) -> Playback:
        """This playback with its unset rate and size taken from ``fps`` and ``size``."""
        return Playback(self.fps if self.fps is not None else fps,
                        self.size if self.size is not None else size)

    def with_scenario_text(self, text: str) -> Playback:
        """This playback with its unset rate and size taken from the ``[run]`` keys ``fps`` and
        ``size`` of a scenario's TOML text (a result's ``scenario`` attribute); text that is not
        TOML, or keys that are not valid, are left out."""
        import tomllib

        try:
            run = tomllib.loads(text).get("run", {})
            fps = check_fps(run["fps"], "fps") if "fps" in run else None
            size = check_size(run["size"], "size") if "size" in run else None
        except (tomllib.TOMLDecodeError, ValueError, AttributeError):
            return self
        return self.with_defaults(fps, size)
