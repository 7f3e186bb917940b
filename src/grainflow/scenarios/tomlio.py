"""Scenario and sweep files as TOML: reading them (one-line errors naming the file) and
writing a scenario back (:func:`dump_toml`, enough for the plain values of a scenario)."""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from grainflow import readers
from grainflow.errors import ScenarioError

__all__ = ["dump_toml", "parse_toml", "read_toml"]


def read_toml(path: Path, what: str) -> tuple[str, dict[str, Any]]:
    """The text and the parsed contents of a TOML file; one-line errors name the file."""
    if not path.exists() and not path.is_symlink():
        raise ScenarioError(f"{path}: {what} file not found")
    text = readers.read_text(path, str(path), what)
    return text, parse_toml(text, str(path))


def parse_toml(text: str, where: str) -> dict[str, Any]:
    """Parsed TOML text; invalid or too deeply nested text is one line naming ``where``."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{where}: invalid TOML ({exc})") from None
    except RecursionError:
        raise ScenarioError(f"{where}: invalid TOML (arrays or tables nested too deeply to "
                            "read)") from None


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} as TOML")


def dump_toml(data: Mapping[str, Any]) -> str:
    """Write nested dictionaries of plain values as TOML (enough for scenario files)."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, Mapping)]
    for section, body in data.items():
        if isinstance(body, Mapping):
            lines.append(f"\n[{section}]")
            lines.extend(f"{k} = {_toml_value(v)}" for k, v in body.items() if v is not None)
    return "\n".join(lines).lstrip("\n") + "\n"
