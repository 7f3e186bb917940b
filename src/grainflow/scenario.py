"""Scenario files: the TOML schema, its validation, and the initial data it describes.

A scenario is a TOML file with the sections ``[model]``, ``[grid]``, ``[initial]``,
``[source]`` and ``[run]`` (see :data:`SCHEMA`, which is also the reference of every key).
Values that describe fields are expressions in ``x`` (and ``t`` for the source), evaluated by
:mod:`grainflow.expressions`, or paths to ``.npy`` / ``.nc`` files. Every problem is reported
as a :class:`~grainflow.errors.ScenarioError` with one line saying what is wrong and where.
"""

from __future__ import annotations

import copy
import difflib
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from grainflow import expressions, inputs, limits
from grainflow.errors import ScenarioError
from grainflow.grids import ACTIVE, SINK, WALL, Grid, Grid1D, Grid2D
from grainflow.models import MODELS, Params
from grainflow.models.base import TIE_RTOL
from grainflow.tableedge import edge_fractions

__all__ = ["SCHEMA", "Key", "RunSpec", "Scenario", "Source"]


@dataclass(frozen=True)
class Key:
    """One key of the schema: its type, default and meaning."""

    kind: str  # "number", "positive", "nonneg", "int", "str", "field", "times", "bool"
    default: Any
    doc: str
    required: bool = False


SCHEMA: dict[str, dict[str, Key]] = {
    "model": {
        "name": Key("str", "discrete", "model to run: " + ", ".join(MODELS)),
        "alpha": Key("number", 1.0, "critical slope (tangent of the angle of repose), > 0"),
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
        "table": Key(
            "mask", None, "2-D: where the table is (expression in x, y, or a .npy/.png mask); "
            "off it matter is lost"
        ),
        "walls": Key(
            "mask", "none", "2-D: nodes that hold matter back: \"none\", \"all\" (every node "
            "off the table), an expression in x, y, or a .npy/.png mask"
        ),
    },
    "initial": {
        "u": Key("field", "0", "initial standing layer: expression in x, or a .npy/.nc path"),
        "v": Key("field", "0", "initial rolling layer: expression in x, or a .npy/.nc path"),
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
    },
}
_TOP_LEVEL = {"title": "a one-line title", "description": "what the scenario shows"}
#: Most saved frames of a run (from save_every or save_at).
_MAX_FRAMES = 100_000


def _suggest(name: str, options: list[str]) -> str:
    match = difflib.get_close_matches(name, options, n=1, cutoff=0.5)
    return f"; did you mean {match[0]!r}?" if match else ""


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
    if key.kind == "times":
        if not isinstance(value, list) or not all(
            isinstance(t, int | float) and not isinstance(t, bool) for t in value
        ):
            raise ScenarioError(f"{where} must be a list of numbers, got {_shown(value)}")
        if len(value) > _MAX_FRAMES + 1:
            raise ScenarioError(f"{where} lists {len(value)} times; at most {_MAX_FRAMES + 1}")
        times = [float(t) for t in value]
        for k, t in enumerate(times):
            if not math.isfinite(t):
                raise ScenarioError(f"{where} must hold finite numbers, got {t} at position {k}")
        return times
    raise AssertionError(key.kind)


def validate(data: Mapping[str, Any], origin: str) -> dict[str, dict[str, Any]]:
    """Check a parsed scenario against :data:`SCHEMA`; return it with defaults filled in."""
    out: dict[str, dict[str, Any]] = {}
    for section, body in data.items():
        if section in _TOP_LEVEL:
            if not isinstance(body, str):
                raise ScenarioError(f"{origin}: '{section}' must be a string")
            continue
        if section not in SCHEMA:
            hint = _suggest(section, list(SCHEMA) + list(_TOP_LEVEL))
            raise ScenarioError(f"{origin}: unknown section [{section}]{hint}")
        if not isinstance(body, Mapping):
            raise ScenarioError(f"{origin}: [{section}] must be a table of keys")
        for key in body:
            if key not in SCHEMA[section]:
                options = list(SCHEMA[section])
                hint = _suggest(key, options)
                raise ScenarioError(
                    f"{origin}: unknown key '{section}.{key}'{hint} (valid: {', '.join(options)})"
                )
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
    for name in _TOP_LEVEL:
        if name in data:
            out.setdefault("meta", {})[name] = data[name]
    return out


@dataclass(frozen=True)
class RunSpec:
    """The ``[run]`` section, validated."""

    t_end: float
    save_times: tuple[float, ...]
    dt: float | None = None
    max_steps: int | None = None
    cfl: float = 0.9
    checkpoint_every: float = 60.0


class Source:
    """The source ``f(x, t) >= 0``, evaluated on the grid (once, unless it depends on ``t``)."""

    def __init__(self, spec: Any, grid: Grid, base_dir: Path, where: str) -> None:
        self._grid = grid
        self._where = where
        self._text: str | None = None
        self._fixed: np.ndarray | None = None
        if isinstance(spec, str) and not _looks_like_path(spec):
            depends = expressions.names_in(spec, (*grid.dims, "t", "L"), where)
            if "t" in depends:
                self._text = spec
                self.at(0.0)  # validate at t = 0
                return
            self._fixed = _evaluate(spec, grid, where, {"t": 0.0})
        else:
            self._fixed = _load_field(spec, grid, base_dir, where)
        _check_field(self._fixed, grid, where, "f")
        _check_pour(self._fixed, grid, where)
        self._fixed.flags.writeable = False

    @property
    def time_dependent(self) -> bool:
        """Whether ``f`` depends on ``t``."""
        return self._text is not None

    @property
    def is_zero(self) -> bool:
        """True for a source that is identically zero (no source)."""
        if not hasattr(self, "_zero"):
            self._zero = self._fixed is not None and not self._fixed.any()
        return self._zero

    def program(self) -> tuple[np.ndarray, ...] | None:
        """A source that depends on time as a program for the compiled loop:
        ``(prog, consts, xs, ys)`` (see :func:`grainflow.expressions.program`), or ``None``
        (a fixed source, or one the program cannot reproduce: it is evaluated with NumPy
        before every step)."""
        if self._text is None:
            return None
        two = isinstance(self._grid, Grid2D)
        compiled = expressions.program(self._text, ("x", "y") if two else ("x",),
                                       {"L": float(self._grid.length)}, self._where)
        if compiled is None:
            return None
        xs = np.ascontiguousarray(self._grid.x, dtype=float)
        ys = (np.ascontiguousarray(self._grid.y, dtype=float) if two  # type: ignore[union-attr]
              else np.zeros(1))
        return (*compiled, xs, ys)

    def at(self, t: float) -> np.ndarray:
        """The source on the grid at time ``t``."""
        if self._fixed is not None:
            return self._fixed
        assert self._text is not None
        values = _evaluate(self._text, self._grid, f"{self._where} at t={t:g}", {"t": t})
        _check_field(values, self._grid, f"{self._where} at t={t:g}", "f")
        _check_pour(values, self._grid, f"{self._where} at t={t:g}")
        return values


def _check_pour(values: np.ndarray, grid: Grid, where: str) -> None:
    """The matter a source pours per unit time must be a finite number (its sum over the
    table's nodes can overflow where every value is finite)."""
    with np.errstate(over="ignore", invalid="ignore"):
        total = float(np.sum(values)) * grid.cell_measure
    if not math.isfinite(total):
        raise ScenarioError(
            f"{where}: f pours more matter per unit time than a float can hold "
            f"(its integral over the table overflows; largest value {float(values.max()):.6g})"
        )


def _looks_like_path(spec: str) -> bool:
    return spec.strip().lower().endswith((".npy", ".nc"))


def _evaluate(text: str, grid: Grid, where: str, extra: Mapping[str, float]) -> np.ndarray:
    env: dict[str, Any] = dict(grid.mesh() if isinstance(grid, Grid2D) else grid.coords())
    env.update(extra)
    env.setdefault("L", grid.length)
    return expressions.evaluate(text, env, where, shape=grid.shape)


def _load_field(spec: Any, grid: Grid, base_dir: Path, where: str) -> np.ndarray:
    if isinstance(spec, int | float):
        return np.full(grid.shape, float(spec))
    path = Path(spec)
    if not path.is_absolute():
        path = base_dir / path
    if path.suffix.lower() == ".npy":
        return inputs.load_npy(path, where, grid.shape)
    return inputs.load_nc_field(path, where, where.rsplit(" ", 1)[-1], grid.shape)


def _check_field(values: np.ndarray, grid: Grid, where: str, name: str) -> None:
    bad = ~np.isfinite(values)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ScenarioError(f"{where}: {name} is not finite at {grid.describe_node(i)}")
    if (values < 0).any():
        i = int(np.argmin(values))
        raise ScenarioError(
            f"{where}: {name} is negative at {grid.describe_node(i)}: {values.flat[i]:.6g} (4.3)"
        )


def _check_edges(values: np.ndarray, grid: Grid, where: str, name: str) -> None:
    if isinstance(grid, Grid2D):
        _check_off_table(values, grid, where, name)
        return
    for i in (0, grid.n):
        if values[i] != 0.0:
            raise ScenarioError(
                f"{where}: {name} must be 0 at the table's edge {grid.describe_node(i)} (4.3), "
                f"got {values[i]:.6g}"
            )


def _check_off_table(values: np.ndarray, grid: Grid2D, where: str, name: str) -> None:
    """(8.3) on a 2-D table: nothing on the border, off the table, or on a wall."""
    kinds = grid.kinds
    bad = (kinds != ACTIVE) & (values != 0.0)
    if bad.any():
        k, i = (int(j) for j in np.argwhere(bad)[0])
        border = k in (0, grid.ny) or i in (0, grid.nx)
        what = (
            "on a wall" if kinds[k, i] == WALL
            else "on the table's edge" if border
            else "off the table"
        )
        raise ScenarioError(
            f"{where}: {name} must be 0 {what} (8.3), got {values[k, i]:.6g} at "
            f"{grid.describe_node((k, i))}"
        )


def _check_slopes_2d(u: np.ndarray, grid: Grid2D, alpha: float, where: str) -> None:
    """(8.4): every axis-direction slope at most alpha (the direction toward a wall is not a
    slope)."""
    walls = grid.kinds == WALL
    worst: tuple[float, int, int, str] | None = None
    for axis, name in ((1, "x"), (0, "y")):
        with np.errstate(under="ignore"):
            slopes = np.abs(np.diff(u, axis=axis)) / grid.dx
        pair_wall = walls[:, 1:] | walls[:, :-1] if axis == 1 else walls[1:, :] | walls[:-1, :]
        slopes[pair_wall] = 0.0
        kk, ii = np.unravel_index(int(np.argmax(slopes)), slopes.shape)
        if worst is None or slopes[kk, ii] > worst[0]:
            worst = (float(slopes[kk, ii]), int(kk), int(ii), name)
    assert worst is not None
    slope, k, i = worst[:3]
    if slope > alpha * (1 + TIE_RTOL):
        k2, i2 = (k, i + 1) if worst[3] == "x" else (k + 1, i)
        raise ScenarioError(
            f"{where}: u breaks the critical slope (8.4) along {worst[3]} between "
            f"{grid.describe_node((k, i))} and {grid.describe_node((k2, i2))}: slope "
            f"{slope:.6g} > alpha={alpha:g}"
        )


def _read_mask(spec: Any, grid: Grid2D, base_dir: Path, where: str) -> np.ndarray:
    """A boolean mask from an expression in x, y, a number, a .npy file or a .png image."""
    if isinstance(spec, int | float):
        return np.full(grid.shape, bool(spec))
    text = str(spec).strip()
    if not text.lower().endswith((".npy", ".png")):
        env: dict[str, Any] = dict(grid.mesh())
        env["L"] = grid.length
        return expressions.evaluate(text, env, where, shape=grid.shape) != 0.0
    path = Path(text)
    if not path.is_absolute():
        path = base_dir / path
    if path.suffix.lower() == ".npy":
        hint = "ny + 1 rows, nx + 1 columns; a .png mask is resampled"
        return inputs.load_npy(path, where, grid.shape, hint) != 0.0
    return inputs.load_png_mask(path, where, grid.shape)


def _check_slopes(u: np.ndarray, grid: Grid, alpha: float, where: str) -> None:
    if isinstance(grid, Grid2D):
        _check_slopes_2d(u, grid, alpha, where)
        return
    with np.errstate(under="ignore"):
        slopes = np.abs(np.diff(u)) / grid.dx
    i = int(np.argmax(slopes))
    if slopes[i] > alpha * (1 + TIE_RTOL):
        raise ScenarioError(
            f"{where}: u breaks the critical slope (4.4) between x={grid.x[i]:.6g} and "
            f"x={grid.x[i + 1]:.6g} (nodes {i}, {i + 1}): slope {slopes[i]:.6g} > alpha={alpha:g}"
        )


def read_toml(path: Path, what: str) -> tuple[str, dict[str, Any]]:
    """The text and the parsed contents of a TOML file; one-line errors name the file."""
    if not path.exists() and not path.is_symlink():
        raise ScenarioError(f"{path}: {what} file not found")
    text = inputs.read_text(path, str(path), what)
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


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: what to run, on which table, from which initial state.

    Build one with :meth:`from_toml`, :meth:`from_dict` or :meth:`from_text`; change keys with
    :meth:`with_overrides`. Construction validates everything that can be checked without
    running, including the initial data against (4.3)-(4.4).
    """

    data: dict[str, dict[str, Any]]
    name: str = "scenario"
    base_dir: Path = field(default_factory=Path.cwd)
    origin: str = "scenario"

    def __post_init__(self) -> None:
        model = self.data["model"]["name"]
        if model not in MODELS:
            raise ScenarioError(
                f"{self.origin}: unknown model {model!r}{_suggest(model, list(MODELS))} "
                f"(available: {', '.join(MODELS)})"
            )
        self.params  # noqa: B018 - validates
        self.grid  # noqa: B018
        self.run  # noqa: B018
        self.initial_state()
        self.source()

    # construction ------------------------------------------------------------------------
    @classmethod
    def from_dict(
        cls,
        data: Mapping[str, Any],
        *,
        name: str = "scenario",
        base_dir: str | Path | None = None,
        origin: str | None = None,
    ) -> Scenario:
        """Validate a scenario given as nested dictionaries (the parsed TOML)."""
        origin = origin or name
        return cls(
            validate(data, origin),
            name=name,
            base_dir=Path(base_dir) if base_dir else Path.cwd(),
            origin=origin,
        )

    @classmethod
    def from_text(cls, text: str, *, name: str = "scenario", base_dir: str | Path | None = None
                  ) -> Scenario:
        """Parse and validate TOML text."""
        return cls.from_dict(parse_toml(text, name), name=name, base_dir=base_dir)

    @classmethod
    def from_toml(cls, path: str | Path) -> Scenario:
        """Read and validate a scenario file."""
        path = Path(path)
        _text, data = read_toml(path, "scenario")
        return cls.from_dict(data, name=path.stem, base_dir=path.parent, origin=str(path))

    def with_overrides(self, overrides: Mapping[str, Any]) -> Scenario:
        """A new scenario with dotted keys replaced, e.g. ``{"model.beta": 2.0}``."""
        data = self.to_dict()
        # the two ways of giving the saved times replace each other
        for given, other in (("run.save_at", "save_every"), ("run.save_every", "save_at")):
            if given in overrides and f"run.{other}" not in overrides:
                data.get("run", {}).pop(other, None)
        # another model: the stencil's directions are a key of the discrete models only
        name = overrides.get("model.name")
        if (name in MODELS and MODELS[name].kind != "discrete"
                and "model.directions" not in overrides):
            data.get("model", {}).pop("directions", None)
        for dotted, value in overrides.items():
            section, _, key = dotted.partition(".")
            if not key:
                raise ScenarioError(f"override {dotted!r}: use 'section.key', e.g. 'model.beta'")
            data.setdefault(section, {})[key] = value
        return Scenario.from_dict(data, name=self.name, base_dir=self.base_dir, origin=self.origin)

    def to_dict(self) -> dict[str, Any]:
        """The scenario as plain nested dictionaries (defaults filled in, ``None`` left out)."""
        out: dict[str, Any] = {}
        for section, body in self.data.items():
            if section == "meta":
                out.update(copy.deepcopy(body))
                continue
            out[section] = {k: copy.deepcopy(v) for k, v in body.items() if v is not None}
        return out

    def to_toml(self) -> str:
        """The scenario as TOML text (round-trips through :meth:`from_text`)."""
        return dump_toml(self.to_dict())

    # derived objects ---------------------------------------------------------------------
    @property
    def model(self) -> str:
        """Name of the model to run."""
        return str(self.data["model"]["name"])

    @property
    def params(self) -> Params:
        """The model parameters."""
        m = self.data["model"]
        directions = m["directions"]
        if directions is not None and (
            MODELS[m["name"]].kind != "discrete" or not isinstance(self.data["grid"]["n"], list)
        ):
            raise ScenarioError(
                f"{self.origin} [model] directions is for the 2-D discrete models "
                f"(discrete, discrete-conservative on a 2-D table), not for {m['name']!r} on "
                f"{'a 2-D' if isinstance(self.data['grid']['n'], list) else 'a 1-D'} table"
            )
        try:
            return Params(alpha=m["alpha"], beta=m["beta"], gamma=m["gamma"], s=m["s"],
                          gradient=m["gradient"],
                          directions=4 if directions is None else directions)
        except ScenarioError as exc:
            raise ScenarioError(f"{self.origin}: {exc}") from None

    @cached_property
    def grid(self) -> Grid:
        """The mesh: a :class:`Grid1D`, or a :class:`Grid2D` when ``length`` is ``[Lx, Ly]``."""
        g = self.data["grid"]
        where = f"{self.origin} [grid]"
        two = [isinstance(g["length"], list), isinstance(g["n"], list)]
        if not any(two):
            for key, default in (("table", None), ("walls", "none")):
                if g[key] != default:
                    raise ScenarioError(
                        f"{where} {key} is for 2-D tables: give length = [Lx, Ly] and n = [nx, ny]"
                    )
            try:
                line = Grid1D(length=g["length"], n=g["n"])
            except ScenarioError as exc:
                raise ScenarioError(f"{self.origin}: {exc}") from None
            self._check_size(line.n + 1)
            return line
        if not all(two):
            raise ScenarioError(
                f"{where}: a 2-D table needs both length = [Lx, Ly] and n = [nx, ny], got "
                f"length = {g['length']!r}, n = {g['n']!r}"
            )
        lx, ly = g["length"]
        nx, ny = g["n"]
        try:
            plain = Grid2D(lx, ly, nx, ny)
        except ScenarioError as exc:
            raise ScenarioError(f"{self.origin}: {exc}") from None
        self._check_size((nx + 1) * (ny + 1))
        table = None
        if g["table"] is not None:
            table = _read_mask(g["table"], plain, self.base_dir, f"{where} table")
        walls = None
        spec = g["walls"]
        if isinstance(spec, str) and spec.strip().lower() == "all":
            walls = Grid2D(lx, ly, nx, ny, table=table).kinds == SINK
        elif not (isinstance(spec, str) and spec.strip().lower() == "none"):
            walls = _read_mask(spec, plain, self.base_dir, f"{where} walls")
        grid = Grid2D(lx, ly, nx, ny, table=table, walls=walls)
        if not grid.active.any():
            raise ScenarioError(f"{where}: no node is on the table (check table and walls)")
        spec = g["table"]
        if isinstance(spec, str) and not spec.strip().lower().endswith((".npy", ".png")):
            edges = edge_fractions(spec.strip(), grid, {"L": plain.length})
            grid = Grid2D(lx, ly, nx, ny, table=table, walls=walls, edges=edges)
        return grid

    @property
    def grid_label(self) -> str:
        """Where the grid's size is given, for messages: ``"pile.toml [grid] n = 10**8"``."""
        n = self.data["grid"]["n"]
        given = (f"[{', '.join(limits.count_text(k) for k in n)}]" if isinstance(n, list)
                 else limits.count_text(n))
        return f"{self.origin} [grid] n = {given}"

    def _check_size(self, nodes: int) -> None:
        """Refuse a grid whose run cannot fit in memory, before anything is allocated; announce
        a large one (:func:`grainflow.limits.notify`)."""
        what = self.grid_label
        limits.check_run(nodes, what)
        if nodes >= limits.LARGE_NODES:
            limits.notify(f"{what}: {nodes:.3g} nodes, {limits.size_text(8 * nodes)} per "
                          "layer; setting up the initial data takes a while")

    @property
    def run(self) -> RunSpec:
        """The ``[run]`` section with the saved times resolved."""
        r = self.data["run"]
        t_end = r["t_end"]
        where = f"{self.origin} [run]"
        if r["save_at"] is not None and r["save_every"] is not None:
            raise ScenarioError(f"{where}: give save_every or save_at, not both")
        if r["save_at"] is not None:
            times = np.asarray(r["save_at"], dtype=float)
            if times.size == 0 or (np.diff(times) <= 0).any():
                raise ScenarioError(f"{where} save_at must be a non-empty increasing list")
            if times[0] < 0 or times[-1] > t_end * (1 + 1e-12):
                raise ScenarioError(f"{where} save_at must lie in [0, t_end={t_end:g}]")
        else:
            every = r["save_every"] if r["save_every"] is not None else t_end / 10
            count = math.floor(t_end / every * (1 + 1e-12))
            if count > _MAX_FRAMES:
                raise ScenarioError(f"{where} save_every={every:g} gives {count} frames; at most "
                                    f"{_MAX_FRAMES}")
            times = every * np.arange(count + 1)
            if t_end - times[-1] > 1e-12 * t_end:
                times = np.append(times, t_end)
        if not 0 < r["cfl"] <= 1:
            raise ScenarioError(f"{where} cfl must lie in (0, 1], got {r['cfl']:g}")
        if r["max_steps"] is not None and r["max_steps"] < 1:
            raise ScenarioError(f"{where} max_steps must be >= 1, got {r['max_steps']}")
        if r["dt"] is not None and t_end + r["dt"] <= t_end:
            raise ScenarioError(f"{where} dt={r['dt']:g} is below the round-off of "
                                f"t_end={t_end:g}: steps of it could never reach the end")
        return RunSpec(
            t_end=t_end,
            save_times=tuple(float(t) for t in times),
            dt=r["dt"],
            max_steps=r["max_steps"],
            cfl=r["cfl"],
            checkpoint_every=r["checkpoint_every"],
        )

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The initial layers ``(u, v)`` on the grid, checked against (4.3)-(4.4)."""
        grid = self.grid
        layers = []
        for name in ("u", "v"):
            spec = self.data["initial"][name]
            where = f"{self.origin} [initial] {name}"
            if isinstance(spec, str) and not _looks_like_path(spec):
                values = _evaluate(spec, grid, where, {})
            else:
                values = _load_field(spec, grid, self.base_dir, where)
            _check_field(values, grid, where, name)
            _check_edges(values, grid, where, name)
            layers.append(values)
        _check_slopes(layers[0], grid, self.params.alpha, f"{self.origin} [initial] u")
        with np.errstate(over="ignore", invalid="ignore"):
            total = float(np.sum(layers[0]) + np.sum(layers[1])) * grid.cell_measure
        if not math.isfinite(total):
            raise ScenarioError(
                f"{self.origin} [initial]: u + v hold more matter than a float can hold "
                f"(their integral over the table overflows; largest v {float(layers[1].max()):.6g})"
            )
        return layers[0], layers[1]

    def source(self) -> Source:
        """The source term."""
        return Source(
            self.data["source"]["f"], self.grid, self.base_dir, f"{self.origin} [source] f"
        )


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

