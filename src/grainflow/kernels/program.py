"""A source that depends on time, evaluated in the compiled loop: a program of a few
instructions, interpreted row by row.

A scenario's whitelisted expression for ``f(x, y, t)`` is translated once (by
:func:`grainflow.scenarios.expressions.program`) into a postfix program: an ``(m, 2)`` array of
``(op, arg)`` pairs and an array of constants. :func:`evaluate` runs it over every row of the
table into ``f``, on a stack of row buffers, with no Python and no allocation per step. Only
the operations of the whitelist exist here: a program can read the coordinates, ``t`` and its
constants, and write only ``f``.

Every operation is NumPy's on float64 values (booleans as 0.0 and 1.0), so the result equals
the NumPy evaluation of the same expression, bit for bit for arithmetic, comparisons and the
powers NumPy computes exactly (``**2``, ``**0.5``, ``**-1``), and to round-off of the math
library for the transcendental functions. An operation that gives a value NumPy would flag
(a division by zero, an overflow, a domain error: anything not finite), or a final value
that is negative, makes :func:`evaluate` return ``False``; the caller then evaluates the
expression with NumPy, which reports the error in its own words.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

__all__ = ["ARITY", "BINARY", "CALLS", "COMPARE", "OPS", "evaluate", "stack_depth", "workspace"]

# the instructions: pushes, then operations on the top of the stack
PUSH_X, PUSH_Y, PUSH_T, PUSH_C = 1, 2, 3, 4
ADD, SUB, MUL, DIV, POW, MOD, FLOORDIV, POW_PLAIN = 10, 11, 12, 13, 14, 15, 16, 17
NEG, POS, NOT = 20, 21, 22
LT, LE, GT, GE, EQ, NE = 30, 31, 32, 33, 34, 35
AND, OR = 40, 41
ABS, EXP, LOG, SQRT, SIN, COS, TAN, ARCTAN, TANH, FLOOR, CEIL, SIGN = range(50, 62)
ARCTAN2, HYPOT, HEAVISIDE, MINIMUM, MAXIMUM = range(62, 67)
WHERE, CLIP = 70, 71

#: The operation of each Python operator, comparison and function name.
BINARY = {"Add": ADD, "Sub": SUB, "Mult": MUL, "Div": DIV, "Pow": POW, "Mod": MOD,
          "FloorDiv": FLOORDIV}
UNARY = {"USub": NEG, "UAdd": POS, "Not": NOT}
COMPARE = {"Lt": LT, "LtE": LE, "Gt": GT, "GtE": GE, "Eq": EQ, "NotEq": NE}
CALLS = {"abs": ABS, "exp": EXP, "log": LOG, "sqrt": SQRT, "sin": SIN, "cos": COS, "tan": TAN,
         "arctan": ARCTAN, "tanh": TANH, "floor": FLOOR, "ceil": CEIL, "sign": SIGN,
         "arctan2": ARCTAN2, "hypot": HYPOT, "heaviside": HEAVISIDE, "minimum": MINIMUM,
         "maximum": MAXIMUM, "min": MINIMUM, "max": MAXIMUM, "where": WHERE, "clip": CLIP}
#: Values each operation takes from the stack (it leaves one).
ARITY = {**dict.fromkeys((NEG, POS, NOT, *range(50, 62)), 1),
         **dict.fromkeys((*BINARY.values(), POW_PLAIN, *COMPARE.values(), AND, OR,
                          *range(62, 67)), 2),
         WHERE: 3, CLIP: 3}
OPS = frozenset((PUSH_X, PUSH_Y, PUSH_T, PUSH_C, *ARITY))


def stack_depth(prog: np.ndarray) -> int:
    """The most values a program holds on its stack at once."""
    depth = top = 0
    for op, _ in prog:
        top += 1 - ARITY.get(int(op), 0)
        depth = max(depth, top)
    return depth


@njit(cache=True)
def _power(a: float, b: float) -> float:
    # NumPy's fast paths for an array to a scalar power, then C's pow
    if b == 2.0:
        return a * a
    if b == 0.5:
        return math.sqrt(a) if a >= 0.0 else math.nan
    if b == 1.0:
        return a
    if b == -1.0:
        return 1.0 / a if a != 0.0 else math.inf
    if b == 0.0:
        return 1.0
    if a < 0.0 and b != np.floor(b):
        return math.nan
    if a == 0.0 and b < 0.0:
        return math.inf
    return a ** b


@njit(cache=True)
def _mod(a: float, b: float) -> float:
    # Python's and NumPy's remainder: the sign of the divisor
    if b == 0.0:
        return math.nan
    m = np.fmod(a, b)
    if m != 0.0:
        if (b < 0.0) != (m < 0.0):
            m += b
    else:
        m = math.copysign(0.0, b)
    return m


@njit(cache=True)
def _floordiv(a: float, b: float) -> float:
    # CPython's float floor division (NumPy's npy_floor_divide follows it)
    if b == 0.0:
        return math.nan if a == 0.0 else math.copysign(math.inf, a) * math.copysign(1.0, b)
    m = np.fmod(a, b)
    div = (a - m) / b
    if m != 0.0 and ((b < 0.0) != (m < 0.0)):
        div -= 1.0
    if div != 0.0:
        floordiv = np.floor(div)
        if div - floordiv > 0.5:
            floordiv += 1.0
    else:
        floordiv = math.copysign(0.0, a / b)
    return floordiv


@njit(cache=True)
def _unary(op: int, a: float) -> float:
    if op == NEG:
        return -a
    if op == POS:
        return a
    if op == NOT:
        return 1.0 if a == 0.0 else 0.0
    if op == ABS:
        return abs(a)
    if op == EXP:
        return math.exp(a)
    if op == LOG:
        if a == 0.0:
            return -math.inf
        return math.log(a) if a > 0.0 else math.nan
    if op == SQRT:
        return math.sqrt(a) if a >= 0.0 else math.nan
    if op == SIN:
        return math.sin(a)
    if op == COS:
        return math.cos(a)
    if op == TAN:
        return math.tan(a)
    if op == ARCTAN:
        return math.atan(a)
    if op == TANH:
        return math.tanh(a)
    if op == FLOOR:
        return np.floor(a)
    if op == CEIL:
        return np.ceil(a)
    # SIGN
    return 1.0 if a > 0.0 else (-1.0 if a < 0.0 else a)


@njit(cache=True)
def _binary(op: int, a: float, b: float) -> float:
    if op == ADD:
        return a + b
    if op == SUB:
        return a - b
    if op == MUL:
        return a * b
    if op == DIV:
        if b == 0.0:
            return math.nan if a == 0.0 else math.copysign(math.inf, a) * math.copysign(1.0, b)
        return a / b
    if op == POW:
        return _power(a, b)
    if op == POW_PLAIN:  # C's pow, as NumPy and Python compute every other power
        if (a < 0.0 and b != np.floor(b)) or (a == 0.0 and b < 0.0):
            return math.nan
        return a ** b
    if op == MOD:
        return _mod(a, b)
    if op == FLOORDIV:
        return _floordiv(a, b)
    if op == LT:
        return 1.0 if a < b else 0.0
    if op == LE:
        return 1.0 if a <= b else 0.0
    if op == GT:
        return 1.0 if a > b else 0.0
    if op == GE:
        return 1.0 if a >= b else 0.0
    if op == EQ:
        return 1.0 if a == b else 0.0
    if op == NE:
        return 1.0 if a != b else 0.0
    if op == AND:
        return 1.0 if (a != 0.0 and b != 0.0) else 0.0
    if op == OR:
        return 1.0 if (a != 0.0 or b != 0.0) else 0.0
    if op == ARCTAN2:
        return math.atan2(a, b)
    if op == HYPOT:
        return math.hypot(a, b)
    if op == HEAVISIDE:
        return 0.0 if a < 0.0 else (b if a == 0.0 else 1.0)
    if op == MINIMUM:
        return a if a <= b else b
    # MAXIMUM
    return a if a >= b else b


@njit(cache=True)
def _fill(row: np.ndarray, value: float, nx: int) -> None:
    for i in range(nx):
        row[i] = value


@njit(cache=True)
def _row(prog: np.ndarray, consts: np.ndarray, xs: np.ndarray, y: float, t: float,
         out: np.ndarray, stack: np.ndarray) -> bool:
    """One row of the table: ``out[i] = f(xs[i], y, t)``; ``False`` if a value is flagged.

    A value that is the same along the row (made of ``y``, ``t`` and constants) stays one
    number on the stack (``stack[depth]`` flags it, ``stack[depth + 1]`` holds it) until it
    meets a row: the same operations, on fewer values.
    """
    nx = xs.shape[0]
    depth = stack.shape[0] - 2
    flag, scal = stack[depth], stack[depth + 1]
    sp = 0
    for pc in range(prog.shape[0]):
        op = prog[pc, 0]
        if op == PUSH_X:
            s = stack[sp]
            for i in range(nx):
                s[i] = xs[i]
            flag[sp] = 0.0
            sp += 1
            continue
        if op == PUSH_Y or op == PUSH_T or op == PUSH_C:
            scal[sp] = y if op == PUSH_Y else (t if op == PUSH_T else consts[prog[pc, 1]])
            flag[sp] = 1.0
            sp += 1
            continue
        if op == WHERE or op == CLIP:
            ka, kb, kc = sp - 3, sp - 2, sp - 1
            if flag[ka] != 0.0 and flag[kb] != 0.0 and flag[kc] != 0.0:
                a0, b0, c0 = scal[ka], scal[kb], scal[kc]
                if op == WHERE:
                    r = b0 if a0 != 0.0 else c0
                else:
                    lo = a0 if a0 >= b0 else b0
                    r = lo if lo <= c0 else c0
                scal[ka] = r
                ok = math.isfinite(r)
            else:
                for q in (ka, kb, kc):
                    if flag[q] != 0.0:
                        _fill(stack[q], scal[q], nx)
                a, b, c3 = stack[ka], stack[kb], stack[kc]
                ok = True
                if op == WHERE:
                    for i in range(nx):
                        a[i] = b[i] if a[i] != 0.0 else c3[i]
                        ok = ok and math.isfinite(a[i])
                else:  # NumPy's clip: minimum(maximum(a, lo), hi)
                    for i in range(nx):
                        lo = a[i] if a[i] >= b[i] else b[i]
                        a[i] = lo if lo <= c3[i] else c3[i]
                        ok = ok and math.isfinite(a[i])
                flag[ka] = 0.0
            sp -= 2
        elif (op >= 50 and op < 62) or op == NEG or op == POS or op == NOT:
            ka = sp - 1
            if flag[ka] != 0.0:
                scal[ka] = _unary(op, scal[ka])
                ok = math.isfinite(scal[ka])
            else:
                a = stack[ka]
                ok = True
                for i in range(nx):
                    a[i] = _unary(op, a[i])
                    ok = ok and math.isfinite(a[i])
        else:
            ka, kb = sp - 2, sp - 1
            ua, ub = flag[ka] != 0.0, flag[kb] != 0.0
            a, b = stack[ka], stack[kb]
            ok = True
            if ua and ub:
                scal[ka] = _binary(op, scal[ka], scal[kb])
                ok = math.isfinite(scal[ka])
            elif ua:
                sa = scal[ka]
                for i in range(nx):
                    a[i] = _binary(op, sa, b[i])
                    ok = ok and math.isfinite(a[i])
            elif ub:
                sb = scal[kb]
                for i in range(nx):
                    a[i] = _binary(op, a[i], sb)
                    ok = ok and math.isfinite(a[i])
            else:
                for i in range(nx):
                    a[i] = _binary(op, a[i], b[i])
                    ok = ok and math.isfinite(a[i])
            flag[ka] = 1.0 if (ua and ub) else 0.0
            sp -= 1
        if not ok:
            return False
    if flag[0] != 0.0:
        _fill(out, scal[0], nx)
        return scal[0] >= 0.0
    top = stack[0]
    fine = True
    for i in range(nx):
        out[i] = top[i]
        if top[i] < 0.0:
            fine = False
    return fine


def workspace(prog: np.ndarray, nx: int, bands: int = 1) -> np.ndarray:
    """The ``stack`` of :func:`evaluate` for ``prog`` on rows of ``nx`` nodes."""
    depth = max(1, stack_depth(prog))
    return np.zeros((bands, depth + 2, max(nx, depth)))


@njit(cache=True, parallel=True)
def evaluate(prog: np.ndarray, consts: np.ndarray, xs: np.ndarray, ys: np.ndarray, t: float,
             out: np.ndarray, stack: np.ndarray) -> bool:
    """Run ``prog`` on every node: ``out[k, i] = f(xs[i], ys[k], t)``.

    ``stack`` is ``(bands, depth + 2, width)`` (:func:`workspace`), one stack of rows per band
    of rows (the bands run in parallel, one band runs serially; the result does not depend on
    their number). Returns
    ``False`` if any value is not finite, at any stage, or the result is negative somewhere.

    Notes
    -----
    The source ``f >= 0`` of (4.3)/(8.3), from the scenario's ``[source] f``.
    """
    ny = out.shape[0]
    bands = stack.shape[0]
    if bands == 1:  # a small table: no parallel region to start
        return _rows(prog, consts, xs, ys, t, out, stack[0], 0, ny)
    bad = 0
    for b in prange(bands):
        if not _rows(prog, consts, xs, ys, t, out, stack[b], ny * b // bands,
                     ny * (b + 1) // bands):
            bad += 1
    return bad == 0


@njit(cache=True)
def _rows(prog: np.ndarray, consts: np.ndarray, xs: np.ndarray, ys: np.ndarray, t: float,
          out: np.ndarray, stack: np.ndarray, k0: int, k1: int) -> bool:
    fine = True
    for k in range(k0, k1):
        if not _row(prog, consts, xs, ys[k], t, out[k], stack):
            fine = False
    return fine
