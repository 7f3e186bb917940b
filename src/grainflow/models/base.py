"""The contracts every model fulfils, and the parameters they share.

A *discrete* model gives its step: ``step(u, v, f, dt, u_out, v_out, bound) -> outflow``.
A *continuum* model gives its tendency: ``tendency(u, v, f, du, dv) -> outflow rate``. Both give
``stable_step(u, v)``, the largest step for which their guarantees hold, and ``loop_family()``,
their place in the one compiled loop that calls them (:mod:`grainflow.kernels.loop`, driven by
:mod:`grainflow.run.stepping`). The continuum models share one body
(:class:`grainflow.models.continuum.ContinuumBase`); the registry is
:data:`grainflow.models.registry.MODELS`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from grainflow.errors import ScenarioError
from grainflow.kernels import gradient2d
from grainflow.kernels.constants import TIE_RTOL

__all__ = [
    "GRADIENTS",
    "GUARANTEES",
    "TIE_RTOL",
    "ContinuumModel",
    "DiscreteModel",
    "Params",
    "check_gradient",
]

#: How the 2-D exchange takes ``G`` (:mod:`grainflow.kernels.gradient2d`), by option name.
GRADIENTS = {"norm": gradient2d.NORM, "axis": gradient2d.AXIS}


#: The properties of Section 5 a model may guarantee; the stepper enforces the declared ones.
GUARANTEES = frozenset({"max_height", "slope", "nonnegative", "monotone_u"})


@dataclass(frozen=True)
class Params:
    """Physical parameters shared by all models.

    Parameters
    ----------
    alpha
        Critical slope (tangent of the angle of repose), ``> 0``.
    beta
        Transport coefficient of the rolling layer, ``>= 0``.
    gamma
        Exchange rate between the layers, ``> 0``.
    s
        Grain speed of the BCRE model (1.1), ``> 0``.
    gradient
        What the 2-D continuum models put in the exchange term ``gamma*(alpha - G)*v``
        (:mod:`grainflow.kernels.gradient2d`): ``"norm"``, ``G = |grad u|`` (8.6) where ``u``
        is smooth and the largest directional derivative ``max_s |D_s u|`` (end of Section 8)
        where it has a kink, both from one second-order reconstruction over the eight mesh
        directions; ``"axis"``, the steepest slope along the axes, ``max(|u_x|, |u_y|)``, the
        continuum counterpart of the axis bound (8.4) (it builds the four-direction diamond on a
        round table). ``"max"``, the former name of ``"axis"``, is refused with a line that
        says so.
    directions
        Directions of the 2-D discrete models' stencil: 4 (the axes, (8.1)-(8.4)), 8 (and the
        diagonals) or 16 (and the knight's moves); see :mod:`grainflow.kernels.stencil`.
    """

    alpha: float = 1.0
    beta: float = 1.0
    gamma: float = 1.0
    s: float = 1.0
    gradient: str = "norm"
    directions: int = 4

    def __post_init__(self) -> None:
        for name, lower, strict in (
            ("alpha", 0.0, True),
            ("beta", 0.0, False),
            ("gamma", 0.0, True),
            ("s", 0.0, True),
        ):
            value = getattr(self, name)
            ok = np.isfinite(value) and (value > lower if strict else value >= lower)
            if not ok:
                rel = ">" if strict else ">="
                raise ScenarioError(f"[model] {name} must be a number {rel} {lower:g}, got {value}")
        check_gradient(self.gradient)
        if isinstance(self.directions, bool) or self.directions not in (4, 8, 16):
            raise ScenarioError(
                f"[model] directions must be 4, 8 or 16, got {self.directions!r}"
            )


def check_gradient(gradient: str) -> None:
    """A one-line :class:`ScenarioError` unless ``gradient`` names a way to take ``G``."""
    if gradient == "max":
        raise ScenarioError(
            "[model] gradient = 'max' is now 'axis' (the steepest slope along the axes, the "
            "continuum counterpart of (8.4)); the maximum over all directions is part of 'norm'"
        )
    if gradient not in GRADIENTS:
        raise ScenarioError(
            f"[model] gradient must be one of {', '.join(GRADIENTS)}, got {gradient!r}"
        )


@runtime_checkable
class DiscreteModel(Protocol):
    """A model defined by its step (a system of difference equations)."""

    name: ClassVar[str]
    kind: ClassVar[str]  # "discrete"
    summary: ClassVar[str]
    guarantees: ClassVar[frozenset[str]]
    conservative: ClassVar[bool]

    def stable_step(self, u: np.ndarray, v: np.ndarray) -> float:
        """Largest step for which the declared guarantees hold."""

    def loop_family(self) -> tuple[int, tuple[Any, ...], tuple[Any, ...]]:
        """``(code, prm, ws)``: the model's family in the compiled loop and its parameters and
        workspace there (:data:`grainflow.kernels.loop.FAMILIES`)."""

    def step(
        self,
        u: np.ndarray,
        v: np.ndarray,
        f: np.ndarray,
        dt: float,
        u_out: np.ndarray,
        v_out: np.ndarray,
        bound: float = ...,
    ) -> float:
        """Advance ``(u, v)`` by ``dt`` into ``(u_out, v_out)``; return the mass that left.

        ``bound`` is the level of Property 5.1 (the initial maximum of ``u + v``, or ``inf``
        when a source pours), for models that must limit their transport to keep it.
        A negative return value means the step could not be made valid (the stepper halves it).
        """


@runtime_checkable
class ContinuumModel(Protocol):
    """A model defined by its tendency ``(u_t, v_t)`` (a semi-discretised PDE)."""

    name: ClassVar[str]
    kind: ClassVar[str]  # "continuum"
    summary: ClassVar[str]
    guarantees: ClassVar[frozenset[str]]
    conservative: ClassVar[bool]

    def stable_step(self, u: np.ndarray, v: np.ndarray) -> float:
        """Largest stable explicit step."""

    def loop_family(self) -> tuple[int, tuple[Any, ...], tuple[Any, ...]]:
        """``(code, prm, ws)`` of the model in the compiled loop (see :class:`DiscreteModel`)."""

    def tendency(
        self, u: np.ndarray, v: np.ndarray, f: np.ndarray, du: np.ndarray, dv: np.ndarray
    ) -> float:
        """Fill ``du``, ``dv`` with the time derivatives; return the outflow rate (mass/time)."""
