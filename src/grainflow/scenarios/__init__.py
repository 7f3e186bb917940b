"""Scenarios: the schema of a scenario file, its inputs, the paper's conditions on initial data.

- :mod:`~grainflow.scenarios.scenario`: :class:`Scenario`, its typed sections and what they
  describe (grid, parameters, saved times, initial layers, source);
- :mod:`~grainflow.scenarios.schema`: every key, its type and default; validation;
- :mod:`~grainflow.scenarios.inputs`: fields, masks and the source on the grid;
- :mod:`~grainflow.scenarios.admissible`: the conditions (4.3)-(4.4) and (8.3)-(8.4);
- :mod:`~grainflow.scenarios.tomlio`: reading and writing TOML;
- :mod:`~grainflow.scenarios.expressions`: the safe expression language of field keys.
"""

from __future__ import annotations

from grainflow.scenarios.inputs import Source
from grainflow.scenarios.scenario import RunSpec, Scenario, Sections
from grainflow.scenarios.schema import SCHEMA, Key, validate
from grainflow.scenarios.tomlio import dump_toml, parse_toml, read_toml

__all__ = [
    "SCHEMA", "Key", "RunSpec", "Scenario", "Sections", "Source", "dump_toml", "parse_toml",
    "read_toml", "validate",
]
