"""The stable step of both discrete models (Remark 4.1, Properties 5.1-5.4).

``dt <= min(1/(gamma*alpha), dx/(gamma*max v), dx**2/(beta*R))`` keeps ``v* >= 0``, the slope
bound (4.4) and the upwind update a convex combination, with ``R`` the transport rate of the
state (:func:`paper_transport_rate`, :mod:`grainflow.kernels.rates`), held between one critical
higher neighbour and the worst case of Remark 4.1. Shared by
:class:`~grainflow.models.discrete.PaperDiscrete` and
:class:`~grainflow.models.discrete_conservative.ConservativeDiscrete`, neither of which
imports the other.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from grainflow.kernels import discrete1d, discrete2d, rates
from grainflow.kernels.constants import TIE_RTOL

__all__ = ["discrete_stable_step", "paper_transport_rate"]


def paper_transport_rate(
    model: Any, u: np.ndarray, v: np.ndarray, dt: float,
    scratch: tuple[np.ndarray, ...] | None = None,
) -> float:
    """The transport rate ``R`` of the paper variant's state (height units), for steps up to
    ``dt``.

    The largest ``sum r*rise`` over the higher neighbours at the nodes that carry rolling
    matter, each rise clipped at ``alpha*dx`` (``alpha*h*dx`` on a stencil;
    :mod:`grainflow.kernels.rates`), on the two estimates of the new standing layer: the
    deposit of (4.1)/(8.1) with ``dt -> 0`` (the cavity conversions only, which do not shrink
    with ``dt``) and with ``dt`` (a moving node's deposit grows linearly in it). A step of at
    most ``dt`` and at most ``dx**2/(beta*R)`` makes the transport a convex combination.
    ``scratch`` holds the two estimates, ``v*``, the per-row maxima and on a stencil of 8 or 16
    directions the splitting coefficients of both estimates and the rows' spans of rolling
    matter; without it they are allocated. ``model`` is a
    :class:`~grainflow.models.discrete.PaperDiscrete`.
    """
    grid, params = model.grid, model.params
    dx, alpha, gamma = grid.dx, params.alpha, params.gamma
    if scratch is None:
        scratch = tuple(np.zeros_like(a) for a in model._scratch)
    ua, ub, vs, rows, *marks = scratch
    eps = TIE_RTOL * alpha * dx
    st = getattr(model, "stencil", None)
    if u.ndim == 2 and st is not None and st.count > 4:
        kinds, opn, kernels = model._kinds, model.open_directions, model.kernels
        span = marks[-1]
        kernels.forget_shares(span, u.shape[1])  # no shares of this u are known
        kernels.estimates(u, v, kinds, opn, dt, dx, alpha, gamma, eps, ua, ub, vs, span)
        return float(kernels.rate_paper(ua, ub, v, kinds, opn, dx, alpha, rows, *marks))
    if u.ndim == 2:
        kinds = model._kinds
        walls = model._walls
        rates.estimates_2d(u, v, kinds, dt, dx, alpha, gamma, eps, ua, ub, walls)
        return float(rates.rate_paper_2d(ua, ub, v, kinds, dx, alpha, rows, walls))
    discrete1d.deposit(u, v, 0.0, dx, alpha, gamma, eps, ua, vs)
    discrete1d.deposit(u, v, dt, dx, alpha, gamma, eps, ub, vs)
    return float(rates.rate_paper_1d(ua, ub, v, dx, alpha))


def discrete_stable_step(
    model: Any, u: np.ndarray, v: np.ndarray, worst: float,
    scratch: tuple[np.ndarray, ...] | None = None,
) -> float:
    """Step bound shared by both discrete variants (see the module Notes).

    ``min(1/(gamma*alpha), dx/(gamma*max v), dx**2/(beta*R))``. ``R`` is the transport rate of
    the current state (:func:`paper_transport_rate`, for steps up to the other two bounds), held
    between one critical neighbour and the worst case of Remark 4.1, ``alpha*dx <= R <=
    worst*alpha*dx``: the step is never longer than one critical neighbour allows (``dt ~ dx``,
    also on a table where nothing rolls yet) and never shorter than the worst case. At
    ``worst = 1`` the two limits meet, and while nothing rolls ``R`` is the worst case: the
    state is not read. ``scratch`` is passed to :func:`paper_transport_rate`.
    """
    params, grid = model.params, model.grid
    dx, alpha, gamma, beta = grid.dx, params.alpha, params.gamma, params.beta
    # a 2-D max on the kernels' threads (NumPy's is one thread)
    vmax = float(discrete2d.field_max(v, model._rows)) if v.ndim == 2 else float(v.max())
    dt = 1.0 / (gamma * alpha)
    if vmax > 0.0:
        dt = min(dt, dx / (gamma * vmax))
    if beta <= 0.0:
        return dt
    worst_dt = dx / (worst * beta * alpha)
    if vmax <= 0.0 or worst <= 1.0:  # at worst = 1 the two limits meet
        return min(dt, worst_dt)
    rate = paper_transport_rate(model, u, v, dt, scratch)
    # between one critical neighbour and the worst case (also against round-off)
    rate = min(max(rate, alpha * dx), worst * alpha * dx)
    return min(dt, max(dx * dx / (beta * rate), worst_dt))
