"""The former home of the stepping loop, kept for code written against it: it now lives in
:mod:`grainflow.run.stepping` (the SSP schemes in :data:`grainflow.models.continuum.SCHEMES`)."""

from __future__ import annotations

from grainflow.models.continuum import SCHEMES
from grainflow.run.stepping import (
    BURST,
    Control,
    Outcome,
    RunState,
    StepCheck,
    StepFailure,
    Stepper,
    evolve,
    step_check,
)

__all__ = [
    "BURST", "SCHEMES", "Control", "Outcome", "RunState", "StepCheck", "StepFailure", "Stepper",
    "evolve", "step_check",
]
