"""The former home of :func:`simulate`, kept for code written against it: a run now lives in
:mod:`grainflow.run` (:mod:`grainflow.run.simulation`)."""

from __future__ import annotations

from grainflow.run.simulation import Simulation, checkpoint_path, prepare, simulate

__all__ = ["Simulation", "checkpoint_path", "prepare", "simulate"]
