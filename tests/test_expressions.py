"""The restricted expression evaluator: what it computes and what it refuses."""

from __future__ import annotations

import numpy as np
import pytest

from grainflow.errors import ScenarioError
from grainflow.scenarios.expressions import evaluate

X = np.linspace(0.0, 1.0, 11)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("0.8*minimum(x, 1 - x)", 0.8 * np.minimum(X, 1 - X)),
        ("0.01*(x > 0.3)*(x < 0.7)", 0.01 * ((X > 0.3) & (X < 0.7))),
        ("where(x < 0.5, x, 0)", np.where(X < 0.5, X, 0.0)),
        ("sqrt(abs(x - 0.5)) + exp(-x**2) + pi", np.sqrt(np.abs(X - 0.5)) + np.exp(-X**2) + np.pi),
        ("1 if 0 else 2", np.full_like(X, 2.0)),
        ("minimum(0.3, x, 1 - x)", np.minimum(np.minimum(0.3, X), 1 - X)),
        ("max(x, 0.2, 0.5 - x)", np.maximum(np.maximum(X, 0.2), 0.5 - X)),
        ("0.2 < x <= 0.6", ((X > 0.2) & (X <= 0.6)).astype(float)),
        ("(x < 0.2) or not (x < 0.9)", ((X < 0.2) | (X >= 0.9)).astype(float)),
    ],
)
def test_allowed_expressions_match_numpy(text: str, expected: np.ndarray) -> None:
    np.testing.assert_allclose(evaluate(text, {"x": X}, "test", shape=X.shape), expected)


@pytest.mark.parametrize(
    ("text", "offender"),
    [
        ("__import__('os').system('true')", "__import__"),
        ("open('/etc/passwd')", "open"),
        ("x.__class__", "Attribute"),
        ("(lambda: 1)()", "lambda"),
        ("[i for i in x]", "ListComp"),
        ("x[0]", "Subscript"),
        ("exec('1')", "exec"),
        ("np.sin(x)", "np.sin"),
        ("minimum(x, y=1)", "keyword"),
        ("'text'", "constant"),
        ("y + 1", "'y'"),
        ("sinn(x)", "sinn"),
    ],
)
def test_everything_else_is_rejected_by_name(text: str, offender: str) -> None:
    with pytest.raises(ScenarioError) as info:
        evaluate(text, {"x": X}, "pile.toml [initial] u")
    message = str(info.value)
    assert offender.lower() in message.lower()
    assert message.startswith("pile.toml [initial] u")
    assert "\n" not in message


def test_unknown_name_suggests_the_nearest() -> None:
    with pytest.raises(ScenarioError, match="did you mean 'minimum'"):
        evaluate("minimun(x, 1)", {"x": X}, "here")


def test_domain_errors_are_scenario_errors() -> None:
    with pytest.raises(ScenarioError, match="failed"):
        evaluate("log(x - 2)", {"x": X}, "here")


def test_syntax_errors_are_scenario_errors() -> None:
    with pytest.raises(ScenarioError, match="cannot parse"):
        evaluate("0.8*(x", {"x": X}, "here")


@pytest.mark.parametrize(
    "text",
    ["sqrt(x, x)", "abs(x + 1, x)", "exp(x, x)", "minimum(x, x)*0 + sqrt(x, out=x)",
     "sqrt(x, where=x > 0)", "sqrt(x, dtype=1)", "hypot(x, x, x)", "where(x > 0.5, x)",
     "clip(x, 0, 1, x)", "sign()", "heaviside(x)"],
)
def test_functions_take_exactly_their_own_arguments(text: str) -> None:
    grid_x = np.linspace(0.0, 1.0, 11)
    before = grid_x.copy()
    with pytest.raises(ScenarioError) as info:
        evaluate(text, {"x": grid_x}, "pile.toml [initial] u", shape=grid_x.shape)
    assert "argument" in str(info.value) and "\n" not in str(info.value)
    assert np.array_equal(grid_x, before)  # the grid's coordinates are untouched


def test_expressions_see_read_only_variables_and_return_a_copy() -> None:
    grid_x = np.linspace(0.0, 1.0, 11)
    out = evaluate("minimum(x)", {"x": grid_x}, "here")
    out[:] = -1.0  # the result is the caller's own array
    assert grid_x[1] == 0.1
    assert np.shares_memory(out, grid_x) is False


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("- " * 999 + "x", "nested more than 100 levels deep"),
        ("+".join(["x"] * 998), "nested more than 100 levels deep"),
        ("(" * 250 + "x" + ")" * 250, "cannot parse"),
        ("x + " * 600 + "x", "longer than the limit of 2000"),
        ("0*(-1)**0.5 + x", "complex number"),
        ("(x - 2)**0.5", "failed"),
        ("1e999*x", "larger than a float can hold"),
        ("9**9**9", "failed"),
    ],
)
def test_limits_and_non_real_results_are_one_line(text: str, message: str) -> None:
    with pytest.raises(ScenarioError) as info:
        evaluate(text, {"x": X}, "pile.toml [initial] u", shape=X.shape)
    assert message in str(info.value) and "\n" not in str(info.value)


def test_a_sum_of_ninety_terms_is_allowed() -> None:
    np.testing.assert_allclose(evaluate("+".join(["x"] * 90), {"x": X}, "here"), 90 * X)
