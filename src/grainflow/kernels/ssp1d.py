"""The stepper's accept/reject loop for the 1-D continuum models, compiled.

:func:`grainflow.stepping.evolve` runs its loop in Python for every model. For a 1-D continuum
model under a source that does not change in time, a Python call per step would cost several
times the step itself, so the stepper hands whole stretches of steps (up to the next saved time,
a step budget, or the static state) to the model's compiled loop (:data:`ADVANCE`), which makes
exactly the steps the Python loop would make: the same proposal
``min(cfl*stable_step, dt_max, target - t)``, the same SSP stages, the same check and halving,
the same ledger sums and static test, in the same order of floating-point operations (a test
runs both and compares the states bit for bit).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from grainflow.kernels import checks, continuum1d
from grainflow.kernels.continuum1d import BCRE, HK, MODIFIED

__all__ = [
    "ADVANCE",
    "FAILED",
    "LIMIT",
    "REACHED",
    "STATIC",
]

#: Why the loop returned.
REACHED, LIMIT, STATIC, FAILED = 0, 1, 2, 3


@njit(cache=True)
def _advance(
    model: int, u: np.ndarray, v: np.ndarray, f: np.ndarray, dx: float, alpha: float,
    coef: float, gamma: float, stages: np.ndarray, target: float, t_tol: float, cfl: float,
    dt_max: float, max_halvings: int, step_limit: int, max_bound: float, tol: float,
    still: float, enforce: int, source_zero: bool, measure: float, source_sum: float,
    work: np.ndarray, scratch: np.ndarray, info: np.ndarray, ledger: np.ndarray,
) -> int:
    """Advance ``(u, v)`` in place until ``t`` reaches ``target``, a limit, or the static state.

    Called with a constant ``model`` (the per-model entry points of :data:`ADVANCE`): numba then
    compiles the loop for that model alone, and only for the models a run uses.

    Parameters
    ----------
    model, dx, alpha, coef, gamma
        The model's code and parameters (:mod:`grainflow.kernels.continuum1d`).
    stages
        The scheme's ``(a, b)`` pairs (:data:`grainflow.stepping.SCHEMES`), shape ``(k, 2)``.
    target, t_tol
        The next saved time, and how close to it counts as there.
    cfl, dt_max, max_halvings
        Step control (``dt_max = inf`` when the user set none).
    step_limit
        Stop (``LIMIT``) once ``ledger[2]`` (the step count) reaches it.
    max_bound, tol, still, enforce
        What :func:`grainflow.kernels.checks.check_1d` is given, and the static threshold.
    source_zero, measure, source_sum
        Whether nothing pours; the cell measure and the interior sum of ``f`` (the inflow of a
        step is ``dt*measure*source_sum``).
    work, scratch
        Scratch, shapes ``(6, n+1)`` and ``(n+2,)``.
    info
        The check's output (see :mod:`grainflow.kernels.checks`).
    ledger
        In and out: ``[t, dt, steps, rejected, inflow, outflow, static_time]``.

    Returns
    -------
    int
        ``REACHED``, ``LIMIT``, ``STATIC`` (``ledger[6]`` holds the time) or ``FAILED`` (the
        check's code in ``info[6]``, the last step tried in ``ledger[1]``; ``(u, v)`` as before
        the failed step).
    """
    t = ledger[0]
    steps = int(ledger[2])
    rejected = int(ledger[3])
    # three pairs of buffers in work: the state and two stage outputs, by index
    work[0, :] = u
    work[1, :] = v
    cur = 0
    status = LIMIT
    while True:
        if t >= target - t_tol:
            status = REACHED
            break
        if steps >= step_limit:
            status = LIMIT
            break
        us, vs = work[2 * cur], work[2 * cur + 1]
        dt_stable = cfl * continuum1d.stable_step(model, us, vs, dx, alpha, coef, gamma,
                                                   scratch)
        dt_stable = min(dt_stable, dt_max)
        dt = min(dt_stable, target - t)
        if target - t - dt <= t_tol:  # no sliver before a saved time: land on it
            dt = target - t
        code = checks.OK
        outflow = 0.0
        last = cur
        for _attempt in range(max_halvings + 1):
            outflow = 0.0
            cu, cv = us, vs
            out = (cur + 1) % 3
            for k in range(stages.shape[0]):
                a, b = stages[k, 0], stages[k, 1]
                ou, ov = work[2 * out], work[2 * out + 1]
                rate = continuum1d.ssp_stage(model, a, b, dt, us, vs, cu, cv, f, dx, alpha, coef,
                                             gamma, ou, ov)
                outflow = b * (outflow + dt * rate)
                cu, cv = ou, ov
                last = out
                out = 3 - cur - out  # the other stage buffer
            code = checks.check_1d(us, vs, cu, cv, dx, alpha, max_bound, tol, enforce, info)
            if code == checks.OK:
                break
            rejected += 1
            dt *= 0.5
        if code != checks.OK:
            info[6] = code
            ledger[1] = dt * 2
            status = FAILED
            break
        if not source_zero:
            ledger[4] += dt * measure * source_sum
        ledger[5] += outflow
        full = dt >= dt_stable
        t = target if dt >= target - t else t + dt
        cur = last
        ledger[1] = dt
        steps += 1
        gone = source_zero and info[5] <= tol
        frozen = full and info[2] <= still and info[3] <= still
        if gone or frozen:
            ledger[6] = t
            status = STATIC
            break
    u[:] = work[2 * cur]
    v[:] = work[2 * cur + 1]
    ledger[0] = t
    ledger[2] = steps
    ledger[3] = rejected
    return status


def _entry(code: int) -> Any:
    """:func:`_advance` with ``model = code``, a constant of the compiled function."""

    @njit(cache=True)
    def advance(
        u: np.ndarray, v: np.ndarray, f: np.ndarray, dx: float, alpha: float, coef: float,
        gamma: float, stages: np.ndarray, target: float, t_tol: float, cfl: float,
        dt_max: float, max_halvings: int, step_limit: int, max_bound: float, tol: float,
        still: float, enforce: int, source_zero: bool, measure: float, source_sum: float,
        work: np.ndarray, scratch: np.ndarray, info: np.ndarray, ledger: np.ndarray,
    ) -> int:
        return _advance(code, u, v, f, dx, alpha, coef, gamma, stages, target, t_tol, cfl,
                        dt_max, max_halvings, step_limit, max_bound, tol, still, enforce,
                        source_zero, measure, source_sum, work, scratch, info, ledger)

    return advance


#: The compiled loop of each model code (arguments: those of :func:`_advance` after ``model``).
ADVANCE = {code: _entry(code) for code in (HK, MODIFIED, BCRE)}
