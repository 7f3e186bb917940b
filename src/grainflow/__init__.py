"""grainflow: simulate how granular piles form.

A standing layer ``u`` (sand at rest) grows from a rolling layer ``v`` that runs down its
slopes. grainflow implements the discrete models of Khapalov and Lapin and the continuum models
they are compared with, on scenario files, with adaptive steps and honest diagnostics.

>>> import grainflow
>>> sc = grainflow.Scenario.from_toml("pile.toml")      # doctest: +SKIP
>>> ds = grainflow.simulate(sc)                          # doctest: +SKIP

The names below are imported on first use, so that ``import grainflow`` (and the command
line's ``--help``) stays fast.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

_EXPORTS = {
    "Scenario": "grainflow.scenarios",
    "ScenarioError": "grainflow.errors",
    "SimulationError": "grainflow.errors",
    "simulate": "grainflow.run.simulation",
    "export": "grainflow.exporters",
    "MODELS": "grainflow.models",
}
__all__ = [*_EXPORTS, "__version__"]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'grainflow' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
