"""The scenario schema: every key of every section, its type, default and meaning.

:data:`SCHEMA` is the reference of a scenario file's keys; :func:`validate` checks parsed TOML
against it and fills in the defaults. Every problem is one line naming the key.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from grainflow.errors import ScenarioError, did_you_mean
from grainflow.models import MODELS
from grainflow.playback import check_fps, check_size
from grainflow.units import LENGTH_UNITS, TIME_UNITS, canonical

__all__ = ["ARRAY_TAG", "MAX_FRAMES", "SCHEMA", "TOP_LEVEL", "Key", "suggest", "validate"]


def suggest(name: str, options: list[str]) -> str:
    """The "did you mean" hint of a scenario key, section or model name."""
    return did_you_mean(name, options, cutoff=0.5)


@dataclass(frozen=True)
class Key:
    """One key of the schema: its type, default and meaning."""

    kind: str  # see _check_value: number, positive, int, str, field, extent, counts, mask,
    # raster, times, fps, size
    default: Any
    doc: str
    required: bool = False


SCHEMA: dict[str, dict[str, Key]] = {
    "model": {
        "name": Key("str", "discrete", "model to run: " + ", ".join(MODELS)),
        "alpha": Key("number", None, "critical slope (tangent of the angle of repose), > 0; "
                     "default 1 (45 degrees)"),
        "repose_angle": Key("number", None, "angle of repose in degrees, in (0, 90), instead "
                            "of alpha (alpha = tan of it)"),
        "beta": Key("number", 1.0, "transport coefficient of the rolling layer, >= 0"),
        "gamma": Key("number", 1.0, "exchange rate between the layers, > 0"),
        "s": Key("number", 1.0, "grain speed of the BCRE model (1.1), > 0"),
        "gradient": Key("str", "norm", "2-D hk/modified exchange slope: 'norm' (|grad u| (8.6), "
                        "the largest directional derivative at kinks) or 'axis' (the steepest "
                        "axis slope, the counterpart of (8.4))"),
        "directions": Key("int", None, "2-D discrete models: directions of the stencil, 4 "
                          "(the axes, Section 8), 8 (and the diagonals) or 16 (and the knight's "
                          "moves); default 4"),
    },
    "grid": {
        "length": Key("extent", 1.0, "length of the table [0, length], or [Lx, Ly] for 2-D"),
        "n": Key("counts", 200, "number of intervals; nodes x_0 .. x_n; [nx, ny] in 2-D"),
        "from": Key("raster", None, "2-D: a raster (.tif, .tiff or .asc) whose cells are the "
                    "nodes: it gives length, n, the origin and the CRS (instead of length and "
                    "n); its nodata cells are off the table"),
        "table": Key(
            "mask", None, "2-D: where the table is (expression in x, y, or a .npy/.png/.tif/.asc "
            "mask); off it matter is lost"
        ),
        "walls": Key(
            "mask", "none", "2-D: nodes that hold matter back: \"none\", \"all\" (every node "
            "off the table), an expression in x, y, or a .npy/.png/.tif/.asc mask"
        ),
    },
    "initial": {
        "u": Key("field", "0", "initial standing layer: expression in x, or a .npy/.nc path "
                 "(or, in 2-D, a .tif/.asc raster)"),
        "v": Key("field", "0", "initial rolling layer: expression in x, or a .npy/.nc path "
                 "(or, in 2-D, a .tif/.asc raster)"),
    },
    "source": {
        "f": Key("field", "0", "source f(x, t) >= 0 added to the rolling layer"),
    },
    "run": {
        "t_end": Key("positive", None, "end time", required=True),
        "save_every": Key("positive", None, "interval between saved frames"),
        "save_at": Key("times", None, "explicit list of times to save"),
        "dt": Key("positive", None, "first (and largest) time step; the step still adapts"),
        "max_steps": Key("int", None, "cap on accepted steps"),
        "cfl": Key("positive", 0.9, "fraction of the model's stable step to use, <= 1"),
        "checkpoint_every": Key(
            "positive", 60.0, "wall-clock seconds between checkpoints (runs written to .zarr)"
        ),
        "fps": Key("fps", None, "animations: frames per second, 0.1-50 (default: from the "
                   "number of saved frames, so that the animation lasts at least 3 s)"),
        "size": Key("size", None, "animations: [width, height] in pixels, each 160-4096 "
                    "(default: 800x600 in 1-D, 1000x640 in 2-D)"),
    },
    "units": {
        "length": Key("str", None, "unit of every length (and height) of the scenario: "
                      + ", ".join(LENGTH_UNITS) + "; without [units] the run is "
                      "nondimensional"),
        "time": Key("str", None, "unit of every time of the scenario: " + ", ".join(TIME_UNITS)),
    },
}
TOP_LEVEL = {"title": "a one-line title", "description": "what the scenario shows"}
#: How a NumPy array given in Python is written in a scenario's TOML text (by its digest).
ARRAY_TAG = "<array "
#: Most saved frames of a run (from save_every or save_at).
MAX_FRAMES = 100_000


def _shown(value: Any, limit: int = 60) -> str:
    """``repr(value)``, cut to ``limit`` characters for a one-line message."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _check_value(key: Key, value: Any, where: str) -> Any:
    if key.kind in ("number", "positive", "nonneg"):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ScenarioError(f"{where} must be a number, got {_shown(value)}")
        value = float(value)
        if not math.isfinite(value):
            raise ScenarioError(f"{where} must be finite, got {value}")
        if key.kind == "positive" and value <= 0:
            raise ScenarioError(f"{where} must be > 0, got {value:g}")
        return value
    if key.kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{where} must be an integer, got {_shown(value)}")
        return value
    if key.kind == "str":
        if not isinstance(value, str):
            raise ScenarioError(f"{where} must be a string, got {_shown(value)}")
        return value
    if key.kind in ("field", "mask") and isinstance(value, np.ndarray):
        copy = np.array(value)  # the caller's array may change; the scenario's does not
        copy.flags.writeable = False
        return copy
    if isinstance(value, str) and value.startswith(ARRAY_TAG):
        raise ScenarioError(f"{where} = {_shown(value)} stands for an array given in Python, "
                            "which a scenario file cannot hold: save it (numpy.save) and give "
                            "the .npy path")
    if key.kind == "field":
        if isinstance(value, bool) or not isinstance(value, str | int | float):
            raise ScenarioError(f"{where} must be an expression string, a number or a path")
        return value
    if key.kind == "extent":
        if isinstance(value, list) and len(value) == 2:
            return [_check_value(Key("positive", None, ""), v, where) for v in value]
        if isinstance(value, list):
            raise ScenarioError(f"{where} must be a number or a list [Lx, Ly], got {_shown(value)}")
        return _check_value(Key("positive", None, ""), value, where)
    if key.kind == "counts":
        if isinstance(value, list) and len(value) == 2:
            return [_check_value(Key("int", None, ""), v, where) for v in value]
        if isinstance(value, list):
            raise ScenarioError(
                f"{where} must be an integer or a list [nx, ny], got {_shown(value)}"
            )
        return _check_value(Key("int", None, ""), value, where)
    if key.kind == "mask":
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, str | int | float):
            raise ScenarioError(f"{where} must be an expression string or a mask file path")
        return value
    if key.kind == "raster":
        if value is None:
            return None
        if not (isinstance(value, str)
                and value.strip().lower().endswith((".tif", ".tiff", ".asc"))):
            raise ScenarioError(f"{where} must be the path of a raster (.tif, .tiff or .asc), "
                                f"got {_shown(value)}")
        return value
    if key.kind == "times":
        if not isinstance(value, list) or not all(
            isinstance(t, int | float) and not isinstance(t, bool) for t in value
        ):
            raise ScenarioError(f"{where} must be a list of numbers, got {_shown(value)}")
        if len(value) > MAX_FRAMES + 1:
            raise ScenarioError(f"{where} lists {len(value)} times; at most {MAX_FRAMES + 1}")
        times = [float(t) for t in value]
        for k, t in enumerate(times):
            if not math.isfinite(t):
                raise ScenarioError(f"{where} must hold finite numbers, got {t} at position {k}")
        return times
    if key.kind in ("fps", "size"):
        try:
            return check_fps(value, where) if key.kind == "fps" else list(check_size(value, where))
        except ValueError as exc:
            raise ScenarioError(str(exc)) from None
    raise AssertionError(key.kind)


def validate(data: Mapping[str, Any], origin: str) -> dict[str, dict[str, Any]]:
    """Check a parsed scenario against :data:`SCHEMA`; return it with defaults filled in."""
    out: dict[str, dict[str, Any]] = {}
    for section, body in data.items():
        if section in TOP_LEVEL:
            if not isinstance(body, str):
                raise ScenarioError(f"{origin}: '{section}' must be a string")
            continue
        if section not in SCHEMA:
            hint = suggest(section, list(SCHEMA) + list(TOP_LEVEL))
            raise ScenarioError(f"{origin}: unknown section [{section}]{hint}")
        if not isinstance(body, Mapping):
            raise ScenarioError(f"{origin}: [{section}] must be a table of keys")
        for key in body:
            if key not in SCHEMA[section]:
                options = list(SCHEMA[section])
                hint = suggest(key, options)
                raise ScenarioError(
                    f"{origin}: unknown key '{section}.{key}'{hint} (valid: {', '.join(options)})"
                )
    grid = data.get("grid", {})
    given = [k for k in ("length", "n") if k in grid]
    if "from" in grid and given:
        raise ScenarioError(f"{origin}: [grid] from takes length and n from the raster; give "
                            f"from or {' and '.join(given)}, not both")
    for section, keys in SCHEMA.items():
        body = data.get(section, {})
        out[section] = {}
        for name, key in keys.items():
            where = f"{origin} [{section}] {name}"
            if name in body:
                out[section][name] = _check_value(key, body[name], where)
            elif key.required:
                raise ScenarioError(f"{origin}: missing required key '{section}.{name}'")
            else:
                out[section][name] = key.default
    if "from" in grid:  # the raster gives them
        out["grid"]["length"] = out["grid"]["n"] = None
    for name in TOP_LEVEL:
        if name in data:
            out.setdefault("meta", {})[name] = data[name]
    _resolve_angle(out["model"], origin)
    _resolve_units(out["units"], origin)
    return out


def _resolve_angle(model: dict[str, Any], origin: str) -> None:
    """``alpha`` from ``repose_angle`` (``alpha = tan(angle)``) or its default of 1; one line
    for both given, or an angle outside (0, 90) degrees. The angle is kept, ``alpha`` left
    ``None`` (so the scenario is written back as it was given)."""
    angle = model["repose_angle"]
    if angle is None:
        if model["alpha"] is None:
            model["alpha"] = 1.0
        return
    where = f"{origin} [model]"
    if model["alpha"] is not None:
        raise ScenarioError(f"{where}: give alpha or repose_angle, not both (alpha is the "
                            f"tangent of the angle: tan({angle:g} degrees) = "
                            f"{math.tan(math.radians(angle)):.6g})")
    if not 0.0 < angle < 90.0:
        raise ScenarioError(f"{where} repose_angle must lie in (0, 90) degrees, got {angle:g}")


def _resolve_units(units: dict[str, Any], origin: str) -> None:
    """The ``[units]`` section's names as the symbols results are written with (``"metre"``
    -> ``"m"``); one line for an unknown unit, or one of the two given without the other."""
    where = f"{origin} [units]"
    given = [k for k in ("length", "time") if units[k] is not None]
    if len(given) == 1:
        other = "time" if given[0] == "length" else "length"
        example = 'time = "s"' if other == "time" else 'length = "m"'
        raise ScenarioError(f"{where}: give both length and time (missing {other}, e.g. "
                            f"{example})")
    for key, table in (("length", LENGTH_UNITS), ("time", TIME_UNITS)):
        if units[key] is None:
            continue
        symbol = canonical(units[key], table)
        if symbol is None:
            raise ScenarioError(f"{where} {key} = {_shown(units[key])} is not a {key} unit "
                                f"grainflow knows ({', '.join(table)})")
        units[key] = symbol
