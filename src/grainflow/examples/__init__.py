"""Shipped example scenarios, runnable by name (``grainflow example NAME``).

Each example is a TOML scenario file in this folder; its top-level ``description`` is the line
``grainflow example --list`` prints.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from grainflow.errors import ScenarioError, did_you_mean

__all__ = ["EXAMPLES_DIR", "example_path", "list_examples"]

EXAMPLES_DIR = Path(__file__).parent


def list_examples() -> dict[str, str]:
    """Example names and their one-line descriptions, sorted by name."""
    out = {}
    for path in sorted(EXAMPLES_DIR.glob("*.toml")):
        with path.open("rb") as fh:
            out[path.stem] = str(tomllib.load(fh).get("description", "")).strip()
    return out


def example_path(name: str) -> Path:
    """Path of the example scenario ``name`` (raises :class:`ScenarioError` if unknown)."""
    path = EXAMPLES_DIR / f"{name}.toml"
    if not path.exists():
        extra = did_you_mean(name, list(list_examples()))
        raise ScenarioError(f"unknown example {name!r}{extra} (see 'grainflow example --list')")
    return path
