"""Exceptions raised by grainflow."""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from typing import Any

__all__ = ["ExportError", "ScenarioError", "SimulationError", "did_you_mean", "one_line"]


class ScenarioError(ValueError):
    """A scenario (file, dictionary or initial data) is invalid.

    The message is one line that says what is wrong and where.
    """


class ExportError(ValueError):
    """A result cannot be exported as asked (a format for 2-D results on a 1-D one, a library
    the format needs that is not installed, ...). The message is one line."""


class SimulationError(RuntimeError):
    """A run could not continue (no valid step could be made, say).

    Attributes
    ----------
    partial
        The :class:`xarray.Dataset` of every frame saved before the failure, or ``None``.
    signal
        The number of the signal that interrupted the run (``SIGINT`` for Ctrl-C), or ``None``
        when the run failed on its own. The command line exits with ``128 + signal``.
    written
        The file or store that holds those frames (``NAME.partial.nc`` beside a netCDF
        result, the Zarr store itself), or ``None`` if none was written.
    """

    def __init__(self, message: str, partial: Any = None, signal: int | None = None,
                 written: Any = None) -> None:
        super().__init__(message)
        self.partial = partial
        self.signal = signal
        self.written = written


def one_line(error: BaseException | str, limit: int = 240) -> str:
    """An error of another library as one short line: whitespace runs become one space, and a
    text longer than ``limit`` characters is cut with an ellipsis."""
    text = " ".join(str(error).split()) or type(error).__name__
    return text if len(text) <= limit else text[: limit - 3].rstrip() + "..."


def did_you_mean(name: str, options: Iterable[str], cutoff: float = 0.6) -> str:
    """The hint ``"; did you mean 'x'?"`` naming the option closest to ``name``, or ``""`` when
    none is close enough (:func:`difflib.get_close_matches` with ``cutoff``)."""
    match = difflib.get_close_matches(name, list(options), n=1, cutoff=cutoff)
    return f"; did you mean {match[0]!r}?" if match else ""
