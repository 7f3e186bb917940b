"""A scenario: what to run, on which table, from which initial state.

A scenario is a TOML file with the sections ``[model]``, ``[grid]``, ``[initial]``,
``[source]``, ``[run]`` and, optionally, ``[units]`` (see
:data:`~grainflow.scenarios.schema.SCHEMA`, which is also the reference of every key).
Values that describe fields are expressions in ``x`` (and ``t`` for the source),
evaluated by :mod:`grainflow.scenarios.expressions`, or paths to ``.npy`` / ``.nc`` files
(:mod:`grainflow.scenarios.inputs`). Every problem is reported as a
:class:`~grainflow.errors.ScenarioError` with one line saying what is wrong and where.

A :class:`Scenario` holds its validated keys twice: as plain dictionaries (:attr:`data`, what
:meth:`to_dict` and :meth:`to_toml` write back) and as typed, frozen sections
(:attr:`sections`). Its grid, initial layers and source are computed once, when the scenario
is validated, and kept. From Python, :meth:`Scenario.from_dict` also takes NumPy arrays for
the initial layers, the source, the table and the walls (checked as the values of a file
are); :meth:`Scenario.to_toml` records such an array by its shape, type and digest.
"""

from __future__ import annotations

import copy
import hashlib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from grainflow import limits
from grainflow.errors import ScenarioError
from grainflow.grids import SINK, Grid, Grid1D, Grid2D
from grainflow.models import MODELS, Params
from grainflow.scenarios.admissible import (
    check_edges,
    check_nonnegative,
    check_slopes,
    check_total,
)
from grainflow.scenarios.inputs import (
    Rasters,
    Source,
    evaluate_field,
    load_field,
    looks_like_path,
    read_mask,
)
from grainflow.scenarios.schema import ARRAY_TAG, MAX_FRAMES, suggest, validate
from grainflow.scenarios.tableedge import edge_fractions
from grainflow.scenarios.tomlio import dump_toml, parse_toml, read_toml
from grainflow.units import Units

__all__ = [
    "GridSection", "InitialSection", "Meta", "ModelSection", "RunSection", "RunSpec", "Scenario",
    "Sections", "SourceSection", "UnitsSection", "parse_overrides",
]


def _frozen(value: Any) -> Any:
    """A list of a validated section (a 2-D extent, saved times) as a tuple."""
    return tuple(value) if isinstance(value, list) else value


@dataclass(frozen=True)
class ModelSection:
    """``[model]``: which model, with which parameters."""

    name: str
    alpha: float | None
    repose_angle: float | None
    beta: float
    gamma: float
    s: float
    gradient: str
    directions: int | None


@dataclass(frozen=True)
class GridSection:
    """``[grid]``: the table's extent and mesh; ``length`` and ``n`` are pairs in 2-D."""

    length: float | tuple[float, float]
    n: int | tuple[int, int]
    from_: str | None  # the key ``from``: a raster giving length, n, origin and CRS
    table: Any
    walls: Any

    @property
    def two_d(self) -> tuple[bool, bool]:
        """Whether ``length`` and ``n`` are given as 2-D pairs (a raster's grid is 2-D)."""
        if self.from_ is not None:
            return True, True
        return isinstance(self.length, tuple), isinstance(self.n, tuple)


@dataclass(frozen=True)
class InitialSection:
    """``[initial]``: the standing and rolling layers at ``t = 0`` (expressions or paths)."""

    u: Any
    v: Any


@dataclass(frozen=True)
class SourceSection:
    """``[source]``: the source ``f(x, t)`` (an expression or a path)."""

    f: Any


@dataclass(frozen=True)
class RunSection:
    """``[run]``: the end time, the saved times and the step control, as given."""

    t_end: float
    save_every: float | None
    save_at: tuple[float, ...] | None
    dt: float | None
    max_steps: int | None
    cfl: float
    checkpoint_every: float
    fps: float | None = None
    size: tuple[int, int] | None = None


@dataclass(frozen=True)
class UnitsSection:
    """``[units]``: the length and time units (symbols), or ``None`` for a nondimensional run."""

    length: str | None
    time: str | None


@dataclass(frozen=True)
class Meta:
    """The scenario's ``title`` and ``description`` (top-level keys)."""

    title: str | None = None
    description: str | None = None


@dataclass(frozen=True)
class Sections:
    """The validated sections of a scenario, typed."""

    model: ModelSection
    grid: GridSection
    initial: InitialSection
    source: SourceSection
    run: RunSection
    units: UnitsSection
    meta: Meta

    @classmethod
    def from_data(cls, data: Mapping[str, Mapping[str, Any]]) -> Sections:
        """The typed sections of dictionaries checked by :func:`validate`."""
        kinds = {f.name: f.type for f in fields(cls)}
        typed = {
            "model": ModelSection, "grid": GridSection, "initial": InitialSection,
            "source": SourceSection, "run": RunSection, "units": UnitsSection,
        }
        assert set(typed) | {"meta"} == set(kinds)
        built: dict[str, Any] = {
            name: section(**{("from_" if k == "from" else k): _frozen(v)
                             for k, v in data[name].items()})
            for name, section in typed.items()
        }
        built["meta"] = Meta(**data.get("meta", {}))
        return cls(**built)


@dataclass(frozen=True)
class RunSpec:
    """The ``[run]`` section, validated."""

    t_end: float
    save_times: tuple[float, ...]
    dt: float | None = None
    max_steps: int | None = None
    cfl: float = 0.9
    checkpoint_every: float = 60.0
    #: animations: frames per second and ``(width, height)`` in pixels (``None``: the default)
    fps: float | None = None
    size: tuple[int, int] | None = None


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
        model = self.sections.model.name
        if model not in MODELS:
            raise ScenarioError(
                f"{self.origin}: unknown model {model!r}{suggest(model, list(MODELS))} "
                f"(available: {', '.join(MODELS)})"
            )
        self.params  # noqa: B018 - validates
        self.grid  # noqa: B018
        self.run  # noqa: B018
        self._initial  # noqa: B018
        self._source  # noqa: B018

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
        # the two ways of giving the saved times, and the slope, replace each other
        for given, other in (("run.save_at", "run.save_every"), ("run.save_every", "run.save_at"),
                             ("model.alpha", "model.repose_angle"),
                             ("model.repose_angle", "model.alpha")):
            if given in overrides and other not in overrides:
                section, _, key = other.partition(".")
                data.get(section, {}).pop(key, None)
        # a raster's grid and a grid of length and n replace each other
        if "grid.from" in overrides:
            for key in ("length", "n"):
                if f"grid.{key}" not in overrides:
                    data.get("grid", {}).pop(key, None)
        elif "grid.length" in overrides or "grid.n" in overrides:
            data.get("grid", {}).pop("from", None)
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
            kept = {k: copy.deepcopy(v) for k, v in body.items() if v is not None}
            if kept or section != "units":  # no [units]: a nondimensional run
                out[section] = kept
        return out

    def to_toml(self) -> str:
        """The scenario as TOML text (round-trips through :meth:`from_text`, but for an array
        given in Python, written as ``"<array 21x21 float64 sha256:...>"``)."""
        data = self.to_dict()
        for body in data.values():
            if isinstance(body, dict):
                for key, value in body.items():
                    if isinstance(value, np.ndarray):
                        body[key] = _array_text(value)
        return dump_toml(data)

    # derived objects ---------------------------------------------------------------------
    @cached_property
    def sections(self) -> Sections:
        """The validated sections, typed and frozen."""
        return Sections.from_data(self.data)

    @property
    def title(self) -> str:
        """The scenario's title, or its name when it has none."""
        title = self.sections.meta.title
        return self.name if title is None else str(title)

    @property
    def model(self) -> str:
        """Name of the model to run."""
        return self.sections.model.name

    @property
    def units(self) -> Units:
        """The units of the run (``[units]``; nondimensional without it)."""
        u = self.sections.units
        return Units(u.length, u.time)

    @property
    def repose_angle(self) -> float:
        """The angle of repose in degrees, ``atan(alpha)`` (or ``[model] repose_angle``)."""
        m = self.sections.model
        if m.repose_angle is not None:
            return m.repose_angle
        return math.degrees(math.atan(self.params.alpha))

    @property
    def params(self) -> Params:
        """The model parameters."""
        m = self.sections.model
        two_d = self.sections.grid.two_d[1]
        directions = m.directions
        if directions is not None and (MODELS[m.name].kind != "discrete" or not two_d):
            raise ScenarioError(
                f"{self.origin} [model] directions is for the 2-D discrete models "
                f"(discrete, discrete-conservative on a 2-D table), not for {m.name!r} on "
                f"{'a 2-D' if two_d else 'a 1-D'} table"
            )
        alpha = m.alpha if m.repose_angle is None else math.tan(math.radians(m.repose_angle))
        assert alpha is not None  # the schema gives it its default
        try:
            return Params(alpha=alpha, beta=m.beta, gamma=m.gamma, s=m.s,
                          gradient=m.gradient,
                          directions=4 if directions is None else directions)
        except ScenarioError as exc:
            raise ScenarioError(f"{self.origin}: {exc}") from None

    @cached_property
    def grid(self) -> Grid:
        """The mesh: a :class:`Grid1D`, or a :class:`Grid2D` when ``length`` is ``[Lx, Ly]``."""
        g = self.sections.grid
        where = f"{self.origin} [grid]"
        two = g.two_d
        if not any(two):
            for key, default in (("table", None), ("walls", "none")):
                if getattr(g, key) != default:
                    raise ScenarioError(
                        f"{where} {key} is for 2-D tables: give length = [Lx, Ly] and n = [nx, ny]"
                    )
            try:
                line = Grid1D(length=g.length, n=g.n)  # type: ignore[arg-type]
            except ScenarioError as exc:
                raise ScenarioError(f"{self.origin}: {exc}") from None
            self._check_size(line.n + 1)
            return line
        if not all(two):
            raise ScenarioError(
                f"{where}: a 2-D table needs both length = [Lx, Ly] and n = [nx, ny], got "
                f"length = {_listed(g.length)}, n = {_listed(g.n)}"
            )
        plain = self._plain_grid()
        lx, ly, nx, ny = plain.lx, plain.ly, plain.nx, plain.ny
        self._check_size((nx + 1) * (ny + 1))
        rasters = self._rasters
        table = None
        if g.table is not None:
            table = read_mask(g.table, plain, self.base_dir, f"{where} table", rasters)
        walls = None
        spec = g.walls
        if isinstance(spec, str) and spec.strip().lower() == "all":
            walls = Grid2D(lx, ly, nx, ny, table=table, origin=plain.origin,
                           crs=plain.crs).kinds == SINK
        elif not (isinstance(spec, str) and spec.strip().lower() == "none"):
            walls = read_mask(spec, plain, self.base_dir, f"{where} walls", rasters)
        off = rasters.off_table(self._raster_keys(), plain)
        if off is not None:  # a raster's nodata cells are off the table
            table = ~off if table is None else table & ~off
        grid = Grid2D(lx, ly, nx, ny, table=table, walls=walls, origin=plain.origin,
                      crs=plain.crs)
        if not grid.active.any():
            raise ScenarioError(f"{where}: no node is on the table (check table and walls)")
        spec = g.table
        if (isinstance(spec, str) and not spec.strip().lower().endswith((".npy", ".png"))
                and not looks_like_path(spec)):
            edges = edge_fractions(spec.strip(), grid, {"L": plain.length})
            grid = Grid2D(lx, ly, nx, ny, table=table, walls=walls, edges=edges,
                          origin=plain.origin, crs=plain.crs)
        return grid

    def _plain_grid(self) -> Grid2D:
        """The 2-D grid of ``length`` and ``n``, or of the raster ``from`` names, without masks."""
        g = self.sections.grid
        where = f"{self.origin} [grid]"
        if g.from_ is None:
            lx, ly = g.length  # type: ignore[misc]
            nx, ny = g.n  # type: ignore[misc]
            try:
                return Grid2D(lx, ly, nx, ny)
            except ScenarioError as exc:
                raise ScenarioError(f"{self.origin}: {exc}") from None
        raster = self._rasters.get(g.from_, f"{where} from")
        rows, cols = raster.shape
        if raster.cell is None:
            raise ScenarioError(f"{where} from: {str(self._rasters.path(g.from_))!r} is a TIFF "
                                "without georeferencing (no cell size); give a GeoTIFF, or "
                                "length and n")
        if cols < 3 or rows < 3:
            raise ScenarioError(f"{where} from: {str(self._rasters.path(g.from_))!r} is a "
                                f"raster of {raster.describe()}; a grid needs at least 3 x 3")
        nx, ny = cols - 1, rows - 1
        return Grid2D(nx * raster.cell, ny * raster.cell, nx, ny, origin=raster.origin,
                      crs=raster.crs)

    @cached_property
    def _rasters(self) -> Rasters:
        """The rasters the scenario names, each read once."""
        return Rasters(self.base_dir)

    def _raster_keys(self) -> dict[str, Any]:
        """Every key that may name a raster, by where it is (for messages)."""
        s = self.sections
        return {
            f"{self.origin} [grid] from": s.grid.from_,
            f"{self.origin} [grid] table": s.grid.table,
            f"{self.origin} [grid] walls": s.grid.walls,
            f"{self.origin} [initial] u": s.initial.u,
            f"{self.origin} [initial] v": s.initial.v,
            f"{self.origin} [source] f": s.source.f,
        }

    @property
    def grid_label(self) -> str:
        """Where the grid's size is given, for messages: ``"pile.toml [grid] n = 10**8"``."""
        n = self.sections.grid.n
        if n is None:  # a raster's grid
            return f"{self.origin} [grid] from = {self.sections.grid.from_!r}"
        given = (f"[{', '.join(limits.count_text(k) for k in n)}]" if isinstance(n, tuple)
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
        r = self.sections.run
        t_end = r.t_end
        where = f"{self.origin} [run]"
        if r.save_at is not None and r.save_every is not None:
            raise ScenarioError(f"{where}: give save_every or save_at, not both")
        if r.save_at is not None:
            times = np.asarray(r.save_at, dtype=float)
            if times.size == 0 or (np.diff(times) <= 0).any():
                raise ScenarioError(f"{where} save_at must be a non-empty increasing list")
            if times[0] < 0 or times[-1] > t_end * (1 + 1e-12):
                raise ScenarioError(f"{where} save_at must lie in [0, t_end={t_end:g}]")
        else:
            every = r.save_every if r.save_every is not None else t_end / 10
            count = math.floor(t_end / every * (1 + 1e-12))
            if count > MAX_FRAMES:
                raise ScenarioError(f"{where} save_every={every:g} gives {count} frames; at most "
                                    f"{MAX_FRAMES}")
            times = every * np.arange(count + 1)
            if t_end - times[-1] > 1e-12 * t_end:
                times = np.append(times, t_end)
        if not 0 < r.cfl <= 1:
            raise ScenarioError(f"{where} cfl must lie in (0, 1], got {r.cfl:g}")
        if r.max_steps is not None and r.max_steps < 1:
            raise ScenarioError(f"{where} max_steps must be >= 1, got {r.max_steps}")
        if r.dt is not None and t_end + r.dt <= t_end:
            raise ScenarioError(f"{where} dt={r.dt:g} is below the round-off of "
                                f"t_end={t_end:g}: steps of it could never reach the end")
        return RunSpec(
            t_end=t_end,
            save_times=tuple(float(t) for t in times),
            dt=r.dt,
            max_steps=r.max_steps,
            cfl=r.cfl,
            checkpoint_every=r.checkpoint_every,
            fps=r.fps,
            size=r.size,
        )

    @cached_property
    def _initial(self) -> tuple[np.ndarray, np.ndarray]:
        """The initial layers, computed and checked once (read-only)."""
        grid = self.grid
        layers = []
        for name in ("u", "v"):
            spec = getattr(self.sections.initial, name)
            where = f"{self.origin} [initial] {name}"
            if isinstance(spec, str) and not looks_like_path(spec):
                values = evaluate_field(spec, grid, where, {})
            else:
                values = load_field(spec, grid, self.base_dir, where, self._rasters)
            check_nonnegative(values, grid, where, name)
            check_edges(values, grid, where, name)
            layers.append(values)
        check_slopes(layers[0], grid, self.params.alpha, f"{self.origin} [initial] u")
        check_total(layers[0], layers[1], grid, f"{self.origin} [initial]")
        for layer in layers:
            layer.flags.writeable = False
        return layers[0], layers[1]

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The initial layers ``(u, v)`` on the grid, checked against (4.3)-(4.4) and (8.3)-(8.4)
        (fresh copies: the run advances them in place)."""
        u, v = self._initial
        return u.copy(), v.copy()

    @cached_property
    def _source(self) -> Source:
        return Source(self.sections.source.f, self.grid, self.base_dir,
                      f"{self.origin} [source] f", self._rasters)

    def source(self) -> Source:
        """The source term (built once)."""
        return self._source


def parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    """Overrides given as ``section.key=value`` (the command line's ``--set``), the value read
    as TOML (or kept as text); a file named in a value is taken from the current folder.

    Raises
    ------
    ScenarioError
        For an item that is not ``section.key=value``.
    """
    import tomllib

    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or "." not in key:
            raise ScenarioError(f"--set {item!r}: use section.key=value, e.g. --set model.beta=2")
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except (tomllib.TOMLDecodeError, RecursionError):
            value = text
        if isinstance(value, str) and value.lower().endswith((".npy", ".nc", ".png", ".tif",
                                                              ".tiff", ".asc")):
            value = str(Path(value).expanduser().absolute())  # a file named here: from here
        out[key.strip()] = value
    return out


def _array_text(values: np.ndarray) -> str:
    """How :meth:`Scenario.to_toml` records an array: its shape, type and SHA-256 digest."""
    digest = hashlib.sha256(np.ascontiguousarray(values).tobytes()).hexdigest()[:32]
    shape = "x".join(str(k) for k in values.shape)
    return f"{ARRAY_TAG}{shape} {values.dtype} sha256:{digest}>"


def _listed(value: Any) -> str:
    """A section's value as the scenario gave it (a pair as a list)."""
    return repr(list(value) if isinstance(value, tuple) else value)
