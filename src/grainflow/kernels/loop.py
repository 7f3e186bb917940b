"""The stepper's accept/reject loop, compiled: one loop for every model.

:func:`grainflow.run.stepping.evolve` hands whole stretches of steps — up to the next saved time, a
step budget, or the static state — to :data:`ADVANCE`, the loop compiled for the model's family
(its ``code``): numba compiles the loop once per family, with the branches of the other families
pruned, so a run compiles only the kernels of its own model. Python runs only between the
stretches, where frames are emitted, progress is reported and checkpoints are taken.

One step of the loop (Remark 4.1 and Section 5):

1. the proposal ``dt = min(cfl * stable_step, dt_max, target - t)``, or ``target - t`` when the
   rest would be a sliver below ``t_tol``;
2. the model's step into the second pair of buffers, then the check of Properties 5.1-5.4
   (:mod:`grainflow.kernels.checks`); a failed step is halved and retried, at most
   ``max_halvings`` times (the code and the last step tried are then reported);
3. the ledger: ``inflow += dt * measure * sum f``, ``outflow += out``; both must stay finite;
4. ``t`` advances (landing on ``target`` exactly); a step that does not change ``t`` stops the
   run (``STALLED``);
5. the static test: the rolling layer gone with no source, or a full step that changes neither
   layer by more than ``still``.

Arguments, all plain: the state ``u, v`` and the buffers ``u_new, v_new`` (the loop swaps them;
``ledger[7]`` says whether the state ends in the buffers), the source ``f``, the family's
workspace ``ws`` (a tuple of arrays) and parameters ``prm`` (a tuple of numbers, see
:data:`FAMILIES`), the control ``ctl``, ``info`` (the check's output) and ``ledger``:
``[t, dt, steps, rejected, inflow, outflow, static_time, swapped]``. A source that depends on
time comes as ``src = (prog, consts, xs, ys, stack)``, a program of
:mod:`grainflow.kernels.program` evaluated into ``f`` at the start of every step (an empty
program: ``f`` is given; :func:`no_program`), by the loops of :data:`ADVANCE_SOURCE`; a value
it flags stops the loop (``SOURCE``) before the step, for the caller to evaluate the source its
own way.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from grainflow.kernels import (
    checks,
    continuum1d,
    continuum2d,
    discrete1d,
    discrete2d,
    program,
    rates,
    stencil_codegen,
)
from grainflow.kernels.constants import TIE_RTOL

__all__ = ["ADVANCE", "ADVANCE_SOURCE", "FAILED", "FAMILIES", "LIMIT", "LIMITER_FAILED",
           "NONFINITE", "REACHED", "SOURCE", "STALLED", "STATIC", "control", "no_program"]

#: Why the loop returned.
REACHED, LIMIT, STATIC, FAILED, STALLED, NONFINITE, SOURCE = 0, 1, 2, 3, 4, 5, 6

#: The check code of a conservative step whose limiter did not settle.
LIMITER_FAILED = 99

# the families of models the loop knows, by code
PAPER_1D, CONSERVATIVE_1D, PAPER_2D = 1, 2, 3
PAPER_8, PAPER_16, CONSERVATIVE_4, CONSERVATIVE_8, CONSERVATIVE_16 = 4, 5, 6, 7, 8
HK_1D, MODIFIED_1D, BCRE_1D, HK_2D, MODIFIED_2D = 9, 10, 11, 12, 13

#: ``code: (what, prm, ws)`` of every family: its parameters and workspace, in order.
FAMILIES: dict[int, tuple[str, tuple[str, ...], tuple[str, ...]]] = {
    PAPER_1D: ("discrete, 1-D", ("dx", "alpha", "beta", "gamma", "worst"), ("vs", "ua", "ub")),
    CONSERVATIVE_1D: ("discrete-conservative, 1-D", ("dx", "alpha", "beta", "gamma"),
                      ("vs", "q_left", "q_right")),
    PAPER_2D: ("discrete, 2-D, 4 directions",
               ("dx", "alpha", "beta", "gamma", "worst", "walls"),
               ("kinds", "vs", "ua", "ub", "rows", "mask", "span")),
    **{code: (f"discrete, 2-D, {d} directions", ("dx", "alpha", "beta", "gamma", "worst"),
              ("kinds", "opn", "vs", "ua", "ub", "rows", "mask_a", "share_a", "mask_b",
               "share_b", "span"))
       for code, d in ((PAPER_8, 8), (PAPER_16, 16))},
    **{code: (f"discrete-conservative, 2-D, {d} directions", ("dx", "alpha", "beta", "gamma"),
              ("kinds", "opn", "vs", "edges", "rows"))
       for code, d in ((CONSERVATIVE_4, 4), (CONSERVATIVE_8, 8), (CONSERVATIVE_16, 16))},
    **{code: (f"{name}, 1-D", ("dx", "alpha", "coef", "gamma"),
              ("u_mid", "v_mid", "scratch", "stages"))
       for code, name in ((HK_1D, "hk"), (MODIFIED_1D, "modified"), (BCRE_1D, "bcre"))},
    **{code: (f"{name}, 2-D", ("dx", "alpha", "beta", "gamma", "gradient"),
              ("kinds", "edges", "reach", "rows", "u_mid", "v_mid", "stages"))
       for code, name in ((HK_2D, "hk"), (MODIFIED_2D, "modified"))},
}

# the stencil kernels, written out when this module is imported (compiled when first called)
S4, S8, S16 = (stencil_codegen.load(d) for d in (4, 8, 16))


def control(target: float, t_tol: float, cfl: float, dt_max: float, max_halvings: int,
            step_limit: int, max_bound: float, tol: float, still: float, enforce: int,
            bound: float, source_zero: bool, timed: bool, measure: float,
            source_sum: float) -> tuple[Any, ...]:
    """The control tuple of :data:`ADVANCE` (``dt_max = inf`` when the user set none)."""
    return (float(target), float(t_tol), float(cfl), float(dt_max), int(max_halvings),
            int(step_limit), float(max_bound), float(tol), float(still), int(enforce),
            float(bound), bool(source_zero), bool(timed), float(measure), float(source_sum))


@njit(cache=True, inline="always")
def _discrete_bound(vmax: float, dx: float, alpha: float, beta: float, gamma: float,
                    worst: float) -> tuple[float, float, bool]:
    """``(dt, worst_dt, final)``: the first two terms of the discrete step bound, the worst case
    of Remark 4.1, and whether the bound is final without the state's transport rate
    (:func:`grainflow.models.discrete.discrete_stable_step`)."""
    dt = 1.0 / (gamma * alpha)
    if vmax > 0.0:
        dt = min(dt, dx / (gamma * vmax))
    if beta <= 0.0:
        return dt, dt, True
    worst_dt = dx / (worst * beta * alpha)
    if vmax <= 0.0 or worst <= 1.0:
        return min(dt, worst_dt), worst_dt, True
    return dt, worst_dt, False


@njit(cache=True, inline="always")
def _with_rate(dt: float, worst_dt: float, rate: float, dx: float, alpha: float, beta: float,
               worst: float) -> float:
    """The step bound with the state's transport ``rate``, held between its two limits."""
    rate = min(max(rate, alpha * dx), worst * alpha * dx)
    return min(dt, max(dx * dx / (beta * rate), worst_dt))


@njit(cache=True, inline="always")
def _line(code: int) -> int:
    """The model code of :mod:`grainflow.kernels.continuum1d` of a 1-D continuum family."""
    if code == HK_1D:
        return continuum1d.HK
    if code == MODIFIED_1D:
        return continuum1d.MODIFIED
    return continuum1d.BCRE


@njit(cache=True, inline="always")
def _line_step(model: int, u: np.ndarray, v: np.ndarray, f: np.ndarray, dt: float,
               u_new: np.ndarray, v_new: np.ndarray, ws: Any, prm: Any) -> float:
    """One step of a 1-D continuum model: the stages of its SSP scheme, each from the last
    one's output, the last into ``(u_new, v_new)``; returns the outflow of the step."""
    dx, alpha, coef, gamma = prm[0], prm[1], prm[2], prm[3]
    u_mid, v_mid, _scratch, scheme = ws
    count = scheme.shape[0]
    outflow = 0.0
    cu, cv = u, v
    for k in range(count):
        a, b = scheme[k, 0], scheme[k, 1]
        last = (count - 1 - k) % 2 == 0  # the outputs alternate, the last into u_new
        ou = u_new if last else u_mid
        ov = v_new if last else v_mid
        rate = continuum1d.fused_stage(model, a, b, dt, u, v, cu, cv, f, dx, alpha, coef, gamma,
                                     ou, ov)
        outflow = b * (outflow + dt * rate)
        cu, cv = ou, ov
    return outflow


@njit(cache=True, inline="always")
def _plane_stage(k: int, ws: Any, u_new: np.ndarray, v_new: np.ndarray
                 ) -> tuple[float, float, np.ndarray, np.ndarray]:
    """``(a, b, u_out, v_out)`` of stage ``k`` of a 2-D continuum model's SSP scheme: its
    coefficients and where it writes (the outputs alternate, the last into ``u_new``)."""
    u_mid, v_mid, scheme = ws[4], ws[5], ws[6]
    last = (scheme.shape[0] - 1 - k) % 2 == 0
    return scheme[k, 0], scheme[k, 1], (u_new if last else u_mid), (v_new if last else v_mid)


def _entry(code: int, with_program: int = 0) -> Any:
    """:data:`ADVANCE` of one family (``code`` a constant of the compiled loop); with
    ``with_program``, the loop that evaluates a compiled source (:data:`ADVANCE_SOURCE`)."""

    @njit(cache=True)
    def advance(u: np.ndarray, v: np.ndarray, u_new: np.ndarray, v_new: np.ndarray,
                f: np.ndarray, ws: Any, prm: Any, ctl: Any, info: np.ndarray,
                ledger: np.ndarray, src: Any) -> int:
        (target, t_tol, cfl, dt_max, max_halvings, step_limit, max_bound, tol, still, enforce,
         bound, source_zero, timed, measure, source_sum) = ctl
        t = ledger[0]
        steps = int(ledger[2])
        rejected = int(ledger[3])
        inflow = ledger[4]
        outflow = ledger[5]
        swapped = ledger[7] != 0.0
        dx, alpha = prm[0], prm[1]
        vmax = -1.0  # max v of the state, once known: from the check of the step that made it
        if code == PAPER_8:  # no shares of this u are known yet
            S8.forget_shares(ws[10], u.shape[1])
        elif code == PAPER_16:
            S16.forget_shares(ws[10], u.shape[1])
        known = False  # whether the step rate's estimates left the steepest drops in vs
        status = LIMIT
        while True:
            if t >= target - t_tol:
                status = REACHED
                break
            if steps >= step_limit:
                status = LIMIT
                break
            if with_program == 1:  # the source at the start of the step
                if (code == PAPER_1D or code == CONSERVATIVE_1D or code == HK_1D
                        or code == MODIFIED_1D or code == BCRE_1D):
                    fine = program.evaluate(src[0], src[1], src[2], src[3], t,
                                            f.reshape((1, f.shape[0])), src[4])
                else:
                    fine = program.evaluate(src[0], src[1], src[2], src[3], t, f, src[4])
                if not fine:
                    status = SOURCE
                    break
            # 1. the proposal: the model's stable step; max v from the last check
            if vmax < 0.0:
                if code == HK_1D or code == MODIFIED_1D or code == BCRE_1D:
                    vmax = continuum1d._nonnegative_max(v, ws[2][u.shape[0]:])
                elif code == PAPER_1D or code == CONSERVATIVE_1D:
                    vmax = v.max()
                elif code == HK_2D or code == MODIFIED_2D:
                    vmax = discrete2d.field_max(v, ws[3])
                elif code == PAPER_2D:
                    vmax = discrete2d.field_max(v, ws[4])
                else:
                    vmax = discrete2d.field_max(v, ws[5] if code == PAPER_8 or code == PAPER_16
                                                else ws[4])
            if code == HK_1D or code == MODIFIED_1D or code == BCRE_1D:
                rate = continuum1d.drain_rate(_line(code), u, dx, alpha, prm[2], prm[3], ws[2])
                dt = continuum1d.step_bound(rate, vmax, dx, prm[3])
            elif code == HK_2D or code == MODIFIED_2D:
                rate = continuum2d.transport_rate(u, ws[0], ws[1], ws[2], dx, alpha, prm[3],
                                                  prm[2], code == HK_2D)
                dt = continuum1d.step_bound(rate, vmax, dx, prm[3])
            else:
                if code == CONSERVATIVE_1D or code == CONSERVATIVE_4 or code == CONSERVATIVE_8 \
                        or code == CONSERVATIVE_16:
                    worst = 1.0
                else:
                    worst = prm[4]
                dt, worst_dt, final = _discrete_bound(vmax, dx, alpha, prm[2], prm[3], worst)
                known = not final and (code == PAPER_8 or code == PAPER_16)
                if not final:
                    eps = TIE_RTOL * alpha * dx
                    if code == PAPER_1D:
                        vs, ua, ub = ws
                        discrete1d.deposit(u, v, 0.0, dx, alpha, prm[3], eps, ua, vs)
                        discrete1d.deposit(u, v, dt, dx, alpha, prm[3], eps, ub, vs)
                        rate = rates.rate_paper_1d(ua, ub, v, dx, alpha)
                    elif code == PAPER_2D:
                        kinds, vs, ua, ub, rows, _mask, _span = ws
                        walls = prm[5] != 0.0
                        rates.estimates_2d(u, v, kinds, dt, dx, alpha, prm[3], eps, ua, ub,
                                           walls)
                        rate = rates.rate_paper_2d(ua, ub, v, kinds, dx, alpha, rows, walls)
                    elif code == PAPER_8:
                        kinds, opn, vs, ua, ub, rows, ma, sa, mb, sb, span = ws
                        S8.estimates(u, v, kinds, opn, dt, dx, alpha, prm[3], eps, ua, ub, vs,
                                     span)
                        rate = S8.rate_paper(ua, ub, v, kinds, opn, dx, alpha, rows, ma, sa, mb,
                                              sb, span)
                    elif code == PAPER_16:
                        kinds, opn, vs, ua, ub, rows, ma, sa, mb, sb, span = ws
                        S16.estimates(u, v, kinds, opn, dt, dx, alpha, prm[3], eps, ua, ub,
                                      vs, span)
                        rate = S16.rate_paper(ua, ub, v, kinds, opn, dx, alpha, rows, ma, sa, mb,
                                              sb, span)
                    else:
                        rate = 0.0
                    dt = _with_rate(dt, worst_dt, rate, dx, alpha, prm[2], worst)
            dt_stable = cfl * dt
            dt_stable = min(dt_stable, dt_max)
            dt = min(dt_stable, target - t)
            if target - t - dt <= t_tol:  # no sliver before a saved time: land on it
                dt = target - t
            # 2. the step and its check, halved until valid
            code_check = checks.OK
            out = 0.0
            beta, gamma = prm[2], prm[3]
            for _attempt in range(max_halvings + 1):
                if code == HK_1D or code == MODIFIED_1D or code == BCRE_1D:
                    out = _line_step(_line(code), u, v, f, dt, u_new, v_new, ws, prm)
                elif code == HK_2D or code == MODIFIED_2D:
                    # the stages of its SSP scheme, each one pass from the last one's output;
                    # a model's stage only (each compiles for long)
                    out = 0.0
                    cu, cv = u, v
                    for stage in range(ws[6].shape[0]):
                        a, b, ou, ov = _plane_stage(stage, ws, u_new, v_new)
                        if code == HK_2D:
                            rate = continuum2d.HK_STAGE(
                                a, b, dt, u, v, cu, cv, f, ws[0], ws[1], ws[2], prm[0], prm[1],
                                prm[2], prm[3], prm[4], ou, ov, ws[3],
                                continuum2d.unfolded(False))
                        else:
                            rate = continuum2d.MODIFIED_STAGE(
                                a, b, dt, u, v, cu, cv, f, ws[0], ws[1], ws[2], prm[0], prm[1],
                                prm[2], prm[3], prm[4], ou, ov, ws[3],
                                continuum2d.unfolded(False))
                        out = b * (out + dt * rate)
                        cu, cv = ou, ov
                elif code == PAPER_1D:
                    out = discrete1d.step_paper(u, v, f, dt, dx, alpha, beta, gamma, u_new,
                                                v_new, ws[0])
                elif code == CONSERVATIVE_1D:
                    out = discrete1d.step_conservative(u, v, f, dt, dx, alpha, beta, gamma,
                                                       bound, u_new, v_new, ws[0], ws[1], ws[2])
                elif code == PAPER_2D:  # its check is made in the same pass
                    out = discrete2d.step_paper_checked(u, v, f, ws[0], dt, dx, alpha, beta,
                                                        gamma, u_new, v_new, ws[1], ws[4],
                                                        ws[5], ws[6], prm[5] != 0.0,
                                                        max_bound, tol, enforce, info)
                elif code == PAPER_8:
                    out = S8.step_paper(u, v, f, ws[0], ws[1], dt, dx, alpha, beta, gamma,
                                        u_new, v_new, ws[2], ws[5], ws[6], ws[7], ws[10],
                                        known)
                elif code == PAPER_16:
                    out = S16.step_paper(u, v, f, ws[0], ws[1], dt, dx, alpha, beta, gamma,
                                         u_new, v_new, ws[2], ws[5], ws[6], ws[7], ws[10],
                                         known)
                elif code == CONSERVATIVE_4:
                    out = S4.step_conservative(u, v, f, ws[0], ws[1], dt, dx, alpha, beta,
                                               gamma, bound, u_new, v_new, ws[2], ws[3], ws[4])
                elif code == CONSERVATIVE_8:
                    out = S8.step_conservative(u, v, f, ws[0], ws[1], dt, dx, alpha, beta,
                                               gamma, bound, u_new, v_new, ws[2], ws[3], ws[4])
                else:
                    out = S16.step_conservative(u, v, f, ws[0], ws[1], dt, dx, alpha, beta,
                                                gamma, bound, u_new, v_new, ws[2], ws[3], ws[4])
                if out < 0.0:
                    code_check = LIMITER_FAILED
                elif (code == PAPER_1D or code == CONSERVATIVE_1D or code == HK_1D
                      or code == MODIFIED_1D or code == BCRE_1D):
                    code_check = checks.check_1d(u, v, u_new, v_new, dx, alpha, max_bound, tol,
                                                 enforce, info)
                elif code == PAPER_2D:
                    code_check = int(info[6])
                elif code == CONSERVATIVE_4 or code == HK_2D or code == MODIFIED_2D:
                    code_check = checks.check_2d_kernel(u, v, u_new, v_new, dx, alpha,
                                                        max_bound, tol, enforce, info, ws[0])
                elif code == PAPER_8 or code == CONSERVATIVE_8:
                    code_check = S8.check_stencil(u, v, u_new, v_new, dx, alpha, max_bound, tol,
                                                  enforce, info, ws[0], ws[1])
                else:
                    code_check = S16.check_stencil(u, v, u_new, v_new, dx, alpha, max_bound,
                                                   tol, enforce, info, ws[0], ws[1])
                if code_check == checks.OK:
                    break
                rejected += 1
                dt *= 0.5
                known = False  # the step's deposit wrote over the steepest drops in vs
            if code_check != checks.OK:
                info[6] = code_check
                ledger[1] = dt * 2
                status = FAILED
                break
            # 3. the ledger
            new_inflow = inflow
            if not source_zero:
                total = source_sum
                if timed:  # what the source pours on the table, summed as the grid sums it
                    if (code == PAPER_1D or code == CONSERVATIVE_1D or code == HK_1D
                            or code == MODIFIED_1D or code == BCRE_1D):
                        total = pairwise_sum(f, 1, f.shape[0] - 1)
                    else:
                        total = discrete2d.table_sum(f, ws[0])
                new_inflow = inflow + dt * measure * total
            if not (math.isfinite(new_inflow) and math.isfinite(outflow + out)):
                info[6] = 0.0 if not math.isfinite(new_inflow) else 1.0
                info[7] = new_inflow if not math.isfinite(new_inflow) else outflow + out
                ledger[1] = dt
                status = NONFINITE
                break
            # 4. time
            t_new = target if dt >= target - t else t + dt
            if t_new <= t:
                ledger[1] = dt
                status = STALLED
                break
            inflow = new_inflow
            outflow += out
            full = dt >= dt_stable
            t = t_new
            u, u_new = u_new, u
            v, v_new = v_new, v
            swapped = not swapped
            ledger[1] = dt
            steps += 1
            vmax = info[5]
            # 5. the static state
            gone = source_zero and info[5] <= tol
            frozen = full and info[2] <= still and info[3] <= still
            if gone or frozen:
                ledger[6] = t
                status = STATIC
                break
        ledger[0] = t
        ledger[2] = steps
        ledger[3] = rejected
        ledger[4] = inflow
        ledger[5] = outflow
        ledger[7] = 1.0 if swapped else 0.0
        return status

    return advance


def no_program() -> tuple[np.ndarray, ...]:
    """The ``src`` of a run whose ``f`` is given: an empty program."""
    return (np.zeros((0, 2), np.int64), np.zeros(0), np.zeros(1), np.zeros(1),
            np.zeros((1, 3, 1)))


@njit(cache=True, inline="always")
def _block_sum(a: np.ndarray, start: int, stop: int) -> float:
    """NumPy's sum of at most 128 numbers: eight running sums, then the rest in order."""
    n = stop - start
    if n < 8:
        s = 0.0
        for i in range(start, stop):
            s += a[i]
        return s
    r0, r1, r2, r3 = a[start], a[start + 1], a[start + 2], a[start + 3]
    r4, r5, r6, r7 = a[start + 4], a[start + 5], a[start + 6], a[start + 7]
    i = start + 8
    end = start + n - n % 8
    while i < end:
        r0 += a[i]
        r1 += a[i + 1]
        r2 += a[i + 2]
        r3 += a[i + 3]
        r4 += a[i + 4]
        r5 += a[i + 5]
        r6 += a[i + 6]
        r7 += a[i + 7]
        i += 8
    s = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < stop:
        s += a[i]
        i += 1
    return s


@njit(cache=True)
def pairwise_sum(a: np.ndarray, start: int, stop: int) -> float:
    """``a[start:stop].sum()`` as NumPy adds it (its pairwise summation), bit for bit.

    NumPy sums a block of at most 128 numbers with :func:`_block_sum` and splits a longer one
    at half its length (rounded down to a multiple of 8), adding the sums of the two halves;
    this walks that tree without recursion (a pending-halves stack of depth < 64).
    """
    lo = np.empty(64, np.int64)
    hi = np.empty(64, np.int64)
    acc = np.empty(64)  # the sum of the left half, once done, while its right half is pending
    done = np.zeros(64, np.bool_)
    depth = 0
    first, last = start, stop
    while True:
        while last - first > 128:  # descend into the left half, keep the right one
            half = (last - first) // 2
            half -= half % 8
            lo[depth] = first + half
            hi[depth] = last
            done[depth] = False
            depth += 1
            last = first + half
        s = _block_sum(a, first, last)
        # climb: a finished left half waits for its right one; a finished right half is added
        while depth > 0 and done[depth - 1]:
            depth -= 1
            s = acc[depth] + s
        if depth == 0:
            return s
        acc[depth - 1] = s
        done[depth - 1] = True
        first, last = lo[depth - 1], hi[depth - 1]


#: The compiled loop of each family.
ADVANCE = {code: _entry(code) for code in FAMILIES}
#: The same loops, evaluating a compiled source before every step (``src`` a program): kept
#: apart so that a run without one never compiles the program's interpreter.
ADVANCE_SOURCE = {code: _entry(code, 1) for code in FAMILIES}
