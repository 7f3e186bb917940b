"""A source that depends on time, evaluated in the compiled loop: the program equals NumPy's
evaluation, a run with it equals a run that evaluates the source in Python before every step,
and an error the program flags is reported as NumPy reports it."""

from __future__ import annotations

import ast

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import make_scenario
from grainflow import simulate
from grainflow.errors import ScenarioError, SimulationError
from grainflow.kernels import program as P
from grainflow.scenarios import Scenario, expressions
from grainflow.scenarios.inputs import Source

X1 = np.linspace(0.0, 1.0, 101)
Y1 = np.linspace(0.0, 0.5, 9)
X, Y = np.meshgrid(X1, Y1)

#: Expressions that use arithmetic, comparisons, logic and the functions NumPy computes exactly.
EXACT = [
    "0.06*(abs(sqrt((x - 0.5)**2 + (y - 0.5)**2) - 0.125) < 0.02)*(t < 1)",
    "(x % 0.3) + (x // 0.25) + floor(3*x) + ceil(2*y) + sign(x - 0.5) + 1",
    "x if x > t else y",
    "not (x > 0.5) or (0.2 < x <= 0.7) and t > 0.3",
    "clip(x - t, 0, 0.3) + minimum(x, y, 0.4) + max(x, 0.1) + (x + 0.1)**-1.0",
    "maximum(0, 1 - ((x - 0.5)**2 + (y - 0.3)**2)/0.01)*(1 + t)**2 + heaviside(x - 0.5, 0.5)",
]
#: And some that call the math library (equal to round-off).
LIBM = [
    "2.0*(abs(x - 0.5) < 0.02)*(1 + sin(3*t))",
    "log(1 + x) + tanh(x - t) + cos(x)**2 + tan(0.1*x) + arctan(y) + exp(-t)",
    "t**0.5*x**0.5 + x**1.5 + (x + 1)**(y + 1) + hypot(x, y)*arctan2(y, x + 1)",
]


def run_program(text: str, t: float) -> tuple[bool, np.ndarray]:
    compiled = expressions.program(text, ("x", "y"), {"L": 1.0}, "f")
    assert compiled is not None
    prog, consts = compiled
    out = np.zeros(X.shape)
    stack = P.workspace(prog, X1.size, 3)
    return P.evaluate(prog, consts, X1, Y1, t, out, stack), out


def numpy_value(text: str, t: float) -> np.ndarray:
    return expressions.evaluate(text, {"x": X, "y": Y, "t": t, "L": 1.0}, "f", shape=X.shape)


@pytest.mark.parametrize("text", EXACT)
@pytest.mark.parametrize("t", [0.0, 0.37, 1.5])
def test_program_equals_numpy_bit_for_bit(text: str, t: float) -> None:
    fine, got = run_program(text, t)
    assert fine
    np.testing.assert_array_equal(got, numpy_value(text, t))


@pytest.mark.parametrize("text", LIBM)
@pytest.mark.parametrize("t", [0.0, 0.37, 1.5])
def test_program_equals_numpy_to_round_off(text: str, t: float) -> None:
    fine, got = run_program(text, t)
    assert fine
    want = numpy_value(text, t)
    np.testing.assert_allclose(got, want, rtol=4 * np.finfo(float).eps, atol=0.0)


@pytest.mark.parametrize("text, t", [("1/(x - t)", 0.5), ("sqrt(t - 1 + x)", 0.0),
                                     ("log(x + t)", 0.0), ("x - t", 0.5), ("10**(400*t)", 1.0)])
def test_program_flags_what_numpy_refuses(text: str, t: float) -> None:
    fine, _ = run_program(text, t)
    assert not fine


@pytest.mark.parametrize("text", ["exp(x > 0.5)", "sqrt(t < 1)", "(x > 0.5)**0.5"])
def test_half_precision_numpy_cases_are_not_compiled(text: str) -> None:
    assert expressions.program(text, ("x",), {}, "f") is None


_atoms = st.sampled_from(["x", "y", "t", "0.5", "2", "pi"])


@st.composite
def _expressions(draw: st.DrawFn, depth: int = 3) -> str:
    if depth == 0 or draw(st.booleans()):
        return draw(_atoms)
    kind = draw(st.sampled_from(["bin", "cmp", "call1", "call2", "if"]))
    a, b = draw(_expressions(depth - 1)), draw(_expressions(depth - 1))
    if kind == "bin":
        return f"({a} {draw(st.sampled_from(['+', '-', '*']))} {b})"
    if kind == "cmp":
        return f"({a} {draw(st.sampled_from(['<', '<=', '>', '>=', '==', '!=']))} {b})"
    if kind == "call1":
        return f"{draw(st.sampled_from(['abs', 'floor', 'ceil', 'sign']))}({a})"
    if kind == "call2":
        return f"{draw(st.sampled_from(['minimum', 'maximum']))}({a}, {b})"
    return f"({a} if {b} else {a} * 2)"


@settings(max_examples=60, deadline=None)
@given(_expressions(), st.floats(0.0, 2.0))
def test_random_expressions_equal_numpy_and_use_only_whitelisted_ops(text: str, t: float) -> None:
    try:
        want = numpy_value(text, t)
    except ScenarioError:  # NumPy refuses some (a boolean negated, say): nothing to compare
        return
    compiled = expressions.program(text, ("x", "y"), {"L": 1.0}, "f")
    assert compiled is not None
    prog, consts = compiled
    assert set(prog[:, 0].tolist()) <= P.OPS
    pushes = prog[prog[:, 0] == P.PUSH_C, 1]
    assert pushes.size == 0 or (pushes.min() >= 0 and pushes.max() < consts.size)
    out = np.zeros(X.shape)
    fine = P.evaluate(prog, consts, X1, Y1, t, out, P.workspace(prog, X1.size, 2))
    if fine:
        np.testing.assert_array_equal(out, want)
    else:  # flagged: a negative value somewhere
        assert (want < 0).any()


def test_the_program_reads_only_coordinates_time_and_constants() -> None:
    compiled = expressions.program("x*y + t + L + pi", ("x", "y"), {"L": 2.0}, "f")
    assert compiled is not None
    prog, consts = compiled
    names = {P.PUSH_X, P.PUSH_Y, P.PUSH_T, P.PUSH_C}
    assert {int(op) for op in prog[:, 0]} <= names | {P.MUL, P.ADD}
    assert sorted(consts.tolist()) == sorted([2.0, float(np.pi)])
    # nothing outside the whitelist gets as far as the translation
    for text in ("__import__('os')", "x.real", "(lambda: 1)()", "sqrt(x, x)"):
        with pytest.raises(ScenarioError):
            expressions.program(text, ("x",), {}, "f")
    assert isinstance(ast.parse("x"), ast.Module)


def _python_source(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(Source, "program", lambda self: None)


@pytest.mark.parametrize("model", ["discrete", "discrete-conservative", "hk"])
def test_a_run_with_a_compiled_source_equals_one_evaluated_in_python(
        model: str, monkeypatch: pytest.MonkeyPatch) -> None:
    sc = make_scenario(model={"name": model}, grid={"n": 60},
                       source={"f": "2.0*(abs(x - 0.5) < 0.05)*(t < 0.4)*(1 + (x - 0.5)**2)"},
                       run={"t_end": 0.6, "save_every": 0.2})
    fast = simulate(sc)
    _python_source(monkeypatch)
    slow = simulate(sc)
    for name in ("u", "v", "mass"):
        np.testing.assert_array_equal(fast[name].values, slow[name].values)
    assert fast.attrs["steps"] == slow.attrs["steps"]


def test_a_2d_run_with_a_compiled_source_equals_one_evaluated_in_python(
        monkeypatch: pytest.MonkeyPatch) -> None:
    sc = Scenario.from_dict({
        "model": {"name": "discrete", "alpha": 1.0, "beta": 1.0, "gamma": 1.0},
        "grid": {"length": [1.0, 1.0], "n": [24, 24]},
        "initial": {"u": "0", "v": "0"},
        "source": {"f": "0.5*(abs(sqrt((x - 0.5)**2 + (y - 0.5)**2) - 0.2) < 0.06)*(t < 0.3)"},
        "run": {"t_end": 0.5, "save_every": 0.25},
    })
    fast = simulate(sc)
    _python_source(monkeypatch)
    slow = simulate(sc)
    np.testing.assert_array_equal(fast["u"].values, slow["u"].values)
    np.testing.assert_array_equal(fast["v"].values, slow["v"].values)


def test_a_source_that_fails_later_is_reported_as_numpy_reports_it(
        monkeypatch: pytest.MonkeyPatch) -> None:
    sc = make_scenario(source={"f": "sqrt(0.3 - t)*(x > 0.4)*(x < 0.6)"},
                       run={"t_end": 1.0, "save_every": 0.25})
    with pytest.raises(SimulationError) as compiled:
        simulate(sc)
    _python_source(monkeypatch)
    with pytest.raises(SimulationError) as python:
        simulate(sc)
    assert "invalid value" in str(compiled.value) and "at t=0.3" in str(compiled.value)
    assert str(compiled.value) == str(python.value)


def test_a_run_whose_loop_is_loaded_from_the_cache_starts_the_threads_it_calls() -> None:
    """A second run of a 1-D scenario with a compiled source, in a new process: its loop comes
    from the cache and calls the program's parallel kernel, whose threads numba does not start
    when it loads such a loop (numba issue 8578). Without starting them the process crashed."""
    import subprocess
    import sys

    code = (
        "from grainflow import simulate\n"
        "from grainflow.scenarios import Scenario\n"
        "sc = Scenario.from_dict({'model': {'name': 'hk'}, 'grid': {'length': 1.0, 'n': 64},\n"
        "    'initial': {'u': '0.8*minimum(x, 1 - x)', 'v': '0.01*(abs(x - 0.5) < 0.2)'},\n"
        "    'source': {'f': '0.5*(1 + sin(t))'}, 'run': {'t_end': 0.05, 'max_steps': 5}})\n"
        "print(int(simulate(sc).attrs['steps']))\n"
    )
    for attempt in ("compiles or loads", "loads"):
        done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                              timeout=600)
        assert done.returncode == 0, (attempt, done.returncode, done.stderr[-2000:])
        assert done.stdout.split()[-1] == "5"
