"""A restricted evaluator for the expressions in scenario files.

Scenario files describe initial layers, sources and table shapes as expressions such as
``"0.8*minimum(x, 1 - x)"``. They are parsed with :mod:`ast` and evaluated by walking the tree
with an explicit whitelist: numbers, the variables the caller provides (``x``, ``y``, ``t``),
the constants ``pi`` and ``e``, arithmetic, comparisons, ``and``/``or``/``not``, conditional
expressions, and the numpy-style functions listed in :data:`FUNCTIONS`. Attribute access,
subscripts, keyword arguments, lambdas, comprehensions and every other construct are rejected
before anything is evaluated, so a scenario file can never run Python code.

Each function takes exactly its own arguments (:data:`ARITY`): NumPy's ufuncs would also take an
output array as a further positional argument (``sqrt(x, x)`` writes into ``x``), so no call
passes anything else through, and the variables an expression sees are read-only views. An
expression is at most :data:`MAX_LENGTH` characters long and nested at most :data:`MAX_DEPTH`
levels deep (a sum of many terms counts one level per term), so that neither the parser nor the
evaluator can run out of stack; a result that is complex (``(-1)**0.5``) is refused.
"""

from __future__ import annotations

import ast
import functools
import math
import operator
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from grainflow.errors import ScenarioError, did_you_mean

__all__ = ["ARITY", "CONSTANTS", "FUNCTIONS", "MAX_DEPTH", "MAX_LENGTH", "evaluate", "names_in",
           "parse", "program"]


def _minimum(*args: Any) -> Any:
    """Elementwise minimum of any number of arguments."""
    return functools.reduce(lambda a, b: np.minimum(a, b), args)


def _maximum(*args: Any) -> Any:
    """Elementwise maximum of any number of arguments."""
    return functools.reduce(lambda a, b: np.maximum(a, b), args)


def _exactly(f: Callable[..., Any], count: int) -> Callable[..., Any]:
    """``f`` called with exactly ``count`` positional arguments and nothing else.

    NumPy's ufuncs also take output arrays (positionally or as ``out=``), ``where=`` and
    ``dtype=``; the wrapper passes none of them through.
    """
    if count == 1:
        def call(a: Any) -> Any:
            return f(a)
    elif count == 2:
        def call(a: Any, b: Any) -> Any:  # type: ignore[misc]
            return f(a, b)
    else:
        def call(a: Any, b: Any, c: Any) -> Any:  # type: ignore[misc]
            return f(a, b, c)
    call.__name__ = getattr(f, "__name__", "function")
    call.__doc__ = f"``{call.__name__}`` of exactly {count} argument{'s' * (count > 1)}."
    return call


#: Number of arguments of each function: ``(fewest, most)``, ``None`` for any number.
ARITY: dict[str, tuple[int, int | None]] = {
    **dict.fromkeys(("abs", "exp", "log", "sqrt", "sin", "cos", "tan", "arctan", "tanh",
                     "floor", "ceil", "sign"), (1, 1)),
    **dict.fromkeys(("arctan2", "hypot", "heaviside"), (2, 2)),
    **dict.fromkeys(("where", "clip"), (3, 3)),
    **dict.fromkeys(("minimum", "maximum", "min", "max"), (1, None)),
}

_NUMPY: dict[str, Callable[..., Any]] = {
    "abs": np.abs, "where": np.where, "clip": np.clip, "exp": np.exp, "log": np.log,
    "sqrt": np.sqrt, "sin": np.sin, "cos": np.cos, "tan": np.tan, "arctan": np.arctan,
    "arctan2": np.arctan2, "tanh": np.tanh, "hypot": np.hypot, "floor": np.floor,
    "ceil": np.ceil, "sign": np.sign, "heaviside": np.heaviside,
}

FUNCTIONS: dict[str, Callable[..., Any]] = {
    "minimum": _minimum,
    "maximum": _maximum,
    "min": _minimum,
    "max": _maximum,
    **{name: _exactly(f, ARITY[name][0]) for name, f in _NUMPY.items()},
}
CONSTANTS: dict[str, float] = {"pi": float(np.pi), "e": float(np.e)}

class _ComplexResult(ValueError):
    """A power gave a complex number."""


def _power(a: Any, b: Any) -> Any:
    out = operator.pow(a, b)
    if isinstance(out, complex) or np.iscomplexobj(out):
        raise _ComplexResult
    return out


_BINARY: dict[type, Callable[[Any, Any], Any]] = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
    ast.Pow: _power,
    ast.Mod: operator.mod,
    ast.FloorDiv: operator.floordiv,
}
_UNARY: dict[type, Callable[[Any], Any]] = {
    ast.UAdd: operator.pos,
    ast.USub: operator.neg,
    ast.Not: np.logical_not,
}
_COMPARE: dict[type, Callable[[Any, Any], Any]] = {
    ast.Lt: operator.lt,
    ast.LtE: operator.le,
    ast.Gt: operator.gt,
    ast.GtE: operator.ge,
    ast.Eq: operator.eq,
    ast.NotEq: operator.ne,
}
#: Longest expression, in characters.
MAX_LENGTH = 2000
#: Deepest nesting of an expression's syntax tree (``- - x`` is 3 levels, ``x + x + x`` 3).
MAX_DEPTH = 100


def _depth(tree: ast.AST) -> int:
    """Depth of a syntax tree, found without recursion (the tree may be deep)."""
    deepest = 0
    stack = [(tree, 1)]
    while stack:
        node, depth = stack.pop()
        deepest = max(deepest, depth)
        if depth > MAX_DEPTH:
            break
        stack.extend((child, depth + 1) for child in ast.iter_child_nodes(node)
                     if not isinstance(child, ast.expr_context | ast.operator | ast.unaryop
                                       | ast.cmpop | ast.boolop))
    return deepest


def _reject(what: str, where: str) -> ScenarioError:
    return ScenarioError(f"{where}: {what} is not allowed in an expression")


def parse(text: str, allowed: tuple[str, ...], where: str) -> ast.Expression:
    """Parse ``text`` and check every node against the whitelist.

    Parameters
    ----------
    text
        The expression.
    allowed
        Variable names the expression may use (for example ``("x", "t")``).
    where
        Location used in error messages, such as ``"pile.toml [initial] u"``.

    Raises
    ------
    ScenarioError
        On a syntax error, an unknown name or any construct outside the whitelist.
    """
    if len(text) > MAX_LENGTH:
        raise ScenarioError(
            f"{where}: expression of {len(text)} characters, longer than the limit of "
            f"{MAX_LENGTH}"
        )
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ScenarioError(f"{where}: cannot parse expression {text!r} ({exc.msg})") from None
    except (RecursionError, MemoryError):
        raise ScenarioError(
            f"{where}: expression nested too deeply to parse (the limit is {MAX_DEPTH} levels)"
        ) from None
    depth = _depth(tree)
    if depth > MAX_DEPTH:
        raise ScenarioError(
            f"{where}: expression nested more than {MAX_DEPTH} levels deep, the limit (a sum "
            "of many terms counts one level per term)"
        )
    known = set(allowed) | set(CONSTANTS)
    for node in ast.walk(tree):
        if isinstance(node, ast.Expression | ast.Load):
            continue
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, int | float):
                raise _reject(f"the constant {node.value!r}", where)
            if isinstance(node.value, float) and not math.isfinite(node.value):
                number = ast.get_source_segment(text.strip(), node)
                raise ScenarioError(f"{where}: the number {number} in {text!r} is larger than a "
                                    "float can hold")
        elif isinstance(node, ast.Name):
            if node.id not in known and node.id not in FUNCTIONS:
                extra = did_you_mean(node.id, sorted(known | set(FUNCTIONS)))
                names = ", ".join(sorted(known))
                raise ScenarioError(
                    f"{where}: unknown name {node.id!r} in {text!r} (variables: {names}){extra}"
                )
        elif isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
                name = node.func.id if isinstance(node.func, ast.Name) else ast.unparse(node.func)
                extra = did_you_mean(name, sorted(FUNCTIONS))
                raise ScenarioError(
                    f"{where}: {name!r} is not an allowed function in {text!r}{extra}"
                )
            if node.keywords:
                raise _reject("a keyword argument", where)
            fewest, most = ARITY[node.func.id]
            count = len(node.args)
            if count < fewest or (most is not None and count > most):
                wanted = (f"{fewest} or more" if most is None else
                          f"{fewest}" if fewest == most else f"{fewest} to {most}")
                raise ScenarioError(
                    f"{where}: {node.func.id}() takes {wanted} argument"
                    f"{'s' if (most or 2) > 1 else ''}, got {count} in {text!r}"
                )
        elif isinstance(node, ast.BinOp):
            if type(node.op) not in _BINARY:
                raise _reject(f"the operator {type(node.op).__name__}", where)
        elif isinstance(node, ast.UnaryOp):
            if type(node.op) not in _UNARY:
                raise _reject(f"the operator {type(node.op).__name__}", where)
        elif isinstance(node, ast.Compare):
            if any(type(op) not in _COMPARE for op in node.ops):
                raise _reject("this comparison", where)
        elif isinstance(node, ast.BoolOp | ast.IfExp):
            continue
        elif isinstance(node, ast.operator | ast.unaryop | ast.cmpop | ast.boolop):
            continue
        else:
            raise _reject(f"{type(node).__name__!r} ({ast.unparse(node)!r})", where)
    return tree


def names_in(text: str, allowed: tuple[str, ...], where: str) -> set[str]:
    """Return the variable names (not functions or constants) that ``text`` uses."""
    tree = parse(text, allowed, where)
    return {
        n.id for n in ast.walk(tree) if isinstance(n, ast.Name) and n.id in allowed
    }


def _eval(node: ast.AST, env: Mapping[str, Any]) -> Any:
    if isinstance(node, ast.Expression):
        return _eval(node.body, env)
    if isinstance(node, ast.Constant):
        return float(node.value)  # type: ignore[arg-type]  # parse() admits numbers only
    if isinstance(node, ast.Name):
        if node.id in env:
            return env[node.id]
        return CONSTANTS[node.id]
    if isinstance(node, ast.BinOp):
        return _BINARY[type(node.op)](_eval(node.left, env), _eval(node.right, env))
    if isinstance(node, ast.UnaryOp):
        return _UNARY[type(node.op)](_eval(node.operand, env))
    if isinstance(node, ast.Compare):
        left = _eval(node.left, env)
        result: Any = True
        for op, comparator in zip(node.ops, node.comparators, strict=True):
            right = _eval(comparator, env)
            result = np.logical_and(result, _COMPARE[type(op)](left, right))
            left = right
        return result
    if isinstance(node, ast.BoolOp):
        values = [_eval(v, env) for v in node.values]
        combine = np.logical_and if isinstance(node.op, ast.And) else np.logical_or
        out = values[0]
        for value in values[1:]:
            out = combine(out, value)
        return out
    if isinstance(node, ast.IfExp):
        return np.where(_eval(node.test, env), _eval(node.body, env), _eval(node.orelse, env))
    if isinstance(node, ast.Call):
        assert isinstance(node.func, ast.Name)
        return FUNCTIONS[node.func.id](*[_eval(a, env) for a in node.args])
    raise AssertionError(f"unchecked node {type(node).__name__}")  # parse() rejects these


def evaluate(
    text: str, variables: Mapping[str, Any], where: str, shape: tuple[int, ...] | None = None
) -> np.ndarray:
    """Evaluate a whitelisted expression on arrays.

    Parameters
    ----------
    text
        The expression, for example ``"0.8*minimum(x, 1 - x)"``.
    variables
        Values of the variables the expression may use (arrays broadcast together).
    where
        Location for error messages.
    shape
        If given, the result is broadcast to this shape.

    Returns
    -------
    numpy.ndarray
        Float64 values; booleans become 0.0 and 1.0.

    Raises
    ------
    ScenarioError
        If the expression is not allowed or evaluation fails (a domain error, say).
    """
    tree = parse(text, tuple(variables), where)
    env = {name: _read_only(value) for name, value in variables.items()}
    try:
        with np.errstate(all="raise", under="ignore"):  # underflow to 0 is harmless
            value = _eval(tree, env)
        if np.iscomplexobj(value):
            raise _ComplexResult
        out = np.array(value, dtype=np.float64)  # a copy: never a view of a variable
        if shape is not None:
            out = np.broadcast_to(out, shape).copy()
    except _ComplexResult:
        raise ScenarioError(
            f"{where}: evaluating {text!r} gives a complex number (a negative number to a "
            "fractional power?); only real values are allowed"
        ) from None
    except (FloatingPointError, ValueError, TypeError, ZeroDivisionError, OverflowError,
            MemoryError) as exc:
        raise ScenarioError(f"{where}: evaluating {text!r} failed ({exc})") from None
    return out


def _read_only(value: Any) -> Any:
    """A read-only view of an array (nothing an expression calls can write into it)."""
    if isinstance(value, np.ndarray):
        view = value.view()
        view.flags.writeable = False
        return view
    return value


#: Functions whose NumPy loops take a boolean argument at half precision (``exp(x > 0)`` is a
#: float16 value): an expression calling one on a comparison is not compiled.
_HALF_ON_BOOL = frozenset(("exp", "log", "sqrt", "sin", "cos", "tan", "arctan", "tanh",
                           "arctan2", "hypot", "heaviside"))


def program(text: str, space: tuple[str, ...], scalars: Mapping[str, float],
            where: str) -> tuple[np.ndarray, np.ndarray] | None:
    """The expression as a program for :func:`grainflow.kernels.program.evaluate`.

    Parameters
    ----------
    text
        A whitelisted expression (checked by :func:`parse`).
    space
        The names of the coordinates, in the order ``x``, ``y``.
    scalars
        Every other variable the expression may use, with its value, except ``t``.
    where
        Location for error messages.

    Returns
    -------
    (prog, consts) or None
        An ``(m, 2)`` int64 array of ``(op, arg)`` pairs in postfix order and the float64
        constants it pushes; ``None`` for an expression whose NumPy evaluation the program
        cannot reproduce (a transcendental function or a power of a comparison, which NumPy
        evaluates at half precision).
    """
    tree = parse(text, (*space, *scalars, "t"), where)
    out = _Program(space, scalars)
    try:
        out.emit(tree.body)
    except _Refuse:
        return None
    prog = np.array(out.code, dtype=np.int64).reshape(-1, 2)
    return prog, np.array(out.consts, dtype=np.float64)


class _Refuse(Exception):
    """An expression the program cannot reproduce bit for bit."""


def _boolean(node: ast.AST) -> bool:
    """Whether NumPy evaluates ``node`` to booleans."""
    if isinstance(node, ast.Compare | ast.BoolOp):
        return True
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.Not):
        return True
    if isinstance(node, ast.IfExp):
        return _boolean(node.body) and _boolean(node.orelse)
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
        if node.func.id in ("abs", "minimum", "maximum", "min", "max"):
            return all(_boolean(a) for a in node.args)
        if node.func.id == "where":
            return _boolean(node.args[1]) and _boolean(node.args[2])
    return False


class _Program:
    """The postfix code and constants of a checked expression tree."""

    def __init__(self, space: tuple[str, ...], scalars: Mapping[str, float]) -> None:
        from grainflow.kernels import program  # numba, imported only when a source is compiled

        self.P = program
        self.space, self.scalars = space, scalars
        self.code: list[tuple[int, int]] = []
        self.consts: list[float] = []

    def push_const(self, value: float) -> None:
        self.code.append((self.P.PUSH_C, len(self.consts)))
        self.consts.append(float(value))

    def spatial(self, node: ast.AST) -> bool:
        return any(isinstance(n, ast.Name) and n.id in self.space for n in ast.walk(node))

    def emit(self, node: ast.AST) -> None:
        P = self.P
        code = self.code
        if isinstance(node, ast.Constant):
            self.push_const(float(node.value))  # type: ignore[arg-type]  # numbers only
        elif isinstance(node, ast.Name):
            if node.id in self.space:
                code.append((P.PUSH_X if node.id == self.space[0] else P.PUSH_Y, 0))
            elif node.id == "t":
                code.append((P.PUSH_T, 0))
            else:
                self.push_const(self.scalars[node.id] if node.id in self.scalars
                                else CONSTANTS[node.id])
        elif isinstance(node, ast.BinOp):
            if isinstance(node.op, ast.Pow) and (_boolean(node.left) or _boolean(node.right)):
                raise _Refuse
            self.emit(node.left)
            self.emit(node.right)
            op = P.BINARY[type(node.op).__name__]
            if op == P.POW and not (self.spatial(node.left) and not self.spatial(node.right)):
                op = P.POW_PLAIN  # NumPy's scalar fast paths apply to an array base only
            code.append((op, 0))
        elif isinstance(node, ast.UnaryOp):
            self.emit(node.operand)
            code.append((P.UNARY[type(node.op).__name__], 0))
        elif isinstance(node, ast.Compare):
            left = node.left
            for i, (cmp, right) in enumerate(zip(node.ops, node.comparators, strict=True)):
                self.emit(left)
                self.emit(right)
                code.append((P.COMPARE[type(cmp).__name__], 0))
                if i:
                    code.append((P.AND, 0))
                left = right
        elif isinstance(node, ast.BoolOp):
            self.emit(node.values[0])
            for value in node.values[1:]:
                self.emit(value)
                code.append((P.AND if isinstance(node.op, ast.And) else P.OR, 0))
        elif isinstance(node, ast.IfExp):
            for part in (node.test, node.body, node.orelse):
                self.emit(part)
            code.append((P.WHERE, 0))
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            self.call(node, node.func.id)
        else:  # parse() admits nothing else
            raise AssertionError(f"unchecked node {type(node).__name__}")

    def call(self, node: ast.Call, name: str) -> None:
        P = self.P
        if name in _HALF_ON_BOOL and any(_boolean(a) for a in node.args):
            raise _Refuse
        op = P.CALLS[name]
        if op in (P.MINIMUM, P.MAXIMUM):  # folded pairwise, as NumPy reduces them
            self.emit(node.args[0])
            for arg in node.args[1:]:
                self.emit(arg)
                self.code.append((op, 0))
            return
        for arg in node.args:
            self.emit(arg)
        self.code.append((op, 0))
