"""The former home of :class:`Scenario`, kept for code written against it: everything a
scenario is now lives in :mod:`grainflow.scenarios`."""

from __future__ import annotations

from grainflow.scenarios import SCHEMA, Key, RunSpec, Scenario, Source, dump_toml, read_toml

__all__ = ["SCHEMA", "Key", "RunSpec", "Scenario", "Source", "dump_toml", "read_toml"]
