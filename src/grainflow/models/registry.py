"""The model registry: every model grainflow can run, by the name a scenario uses.

The registry is an explicit dictionary; adding a model means adding one file and one line here.
"""

from __future__ import annotations

from typing import Any

from grainflow.models.bcre import BCRE
from grainflow.models.discrete import PaperDiscrete
from grainflow.models.discrete_conservative import ConservativeDiscrete
from grainflow.models.hk import HadelerKuttler
from grainflow.models.modified import ModifiedModel

__all__ = ["MODELS"]

MODELS: dict[str, Any] = {
    PaperDiscrete.name: PaperDiscrete,
    ConservativeDiscrete.name: ConservativeDiscrete,
    BCRE.name: BCRE,
    HadelerKuttler.name: HadelerKuttler,
    ModifiedModel.name: ModifiedModel,
}
