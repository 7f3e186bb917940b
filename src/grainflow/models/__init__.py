"""The models, one file each, and their registry (:data:`MODELS`, in
:mod:`grainflow.models.registry`).

- :mod:`~grainflow.models.base`: the contracts (:class:`DiscreteModel`,
  :class:`ContinuumModel`) and the shared :class:`Params`;
- :mod:`~grainflow.models.discrete`, :mod:`~grainflow.models.discrete_conservative`: the
  discrete models, with their shared step bound in :mod:`~grainflow.models.discrete_bounds`;
- :mod:`~grainflow.models.hk`, :mod:`~grainflow.models.modified`, :mod:`~grainflow.models.bcre`:
  the continuum models, on the shared body of :mod:`~grainflow.models.continuum`.

Their NumPy specifications live in :mod:`grainflow.reference`.
"""

from __future__ import annotations

from grainflow.models.base import ContinuumModel, DiscreteModel, Params
from grainflow.models.registry import MODELS

__all__ = ["MODELS", "ContinuumModel", "DiscreteModel", "Params"]
