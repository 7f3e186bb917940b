"""The compiled loop of the 1-D continuum models makes exactly the steps of the Python loop."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

from conftest import make_scenario
from grainflow import stepping
from grainflow.kernels import ssp1d
from grainflow.models import MODELS
from grainflow.scenario import Scenario
from grainflow.simulation import prepare

CONTINUUM_1D = sorted(name for name, cls in MODELS.items() if cls.kind == "continuum")


def run(scenario: Scenario, compiled: bool, **control: Any) -> tuple[Any, list[tuple]]:
    """Evolve ``scenario``; returns the final state and every emitted frame."""
    model, state, ctrl = prepare(scenario)
    ctrl = dataclasses.replace(ctrl, compiled=compiled, **control)
    frames: list[tuple] = []

    def on_frame(s: stepping.RunState) -> None:
        frames.append((s.t, s.u.copy(), s.v.copy(), s.steps, s.rejected, s.inflow, s.outflow))

    outcome = stepping.evolve(model, state, scenario.source(), scenario.grid, ctrl, on_frame)
    return (state, outcome), frames


def assert_identical(a: list[tuple], b: list[tuple]) -> None:
    assert len(a) == len(b)
    for fa, fb in zip(a, b, strict=True):
        assert fa[0] == fb[0] and fa[3:] == fb[3:]
        assert np.array_equal(fa[1], fb[1]) and np.array_equal(fa[2], fb[2])


CASES = {
    "pile": {},
    "source": {"source": {"f": "0.5*(x > 0.4)*(x < 0.6)"}},
    "cavity": {"initial": {"u": "minimum(minimum(x, 1 - x), maximum(abs(x - 0.5), 0.1))",
                           "v": "0.05*(abs(x - 0.5) < 0.2)"}},
    "user-dt": {"run": {"dt": 0.003}, "source": {"f": "0.2"}},
    "max-steps": {"run": {"max_steps": 37}, "source": {"f": "0.2"}},
    "no-transport": {"model": {"beta": 0.0, "s": 0.5}, "source": {"f": "x*(1 - x)"}},
}


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("name", CONTINUUM_1D)
def test_compiled_loop_is_bit_identical(name: str, case: str) -> None:
    case_ = dict(CASES[case])
    sc = make_scenario(model={"name": name, **case_.pop("model", {})}, **case_)
    (state_c, out_c), frames_c = run(sc, compiled=True)
    (state_p, out_p), frames_p = run(sc, compiled=False)
    assert out_c.status == out_p.status and out_c.static_time == out_p.static_time
    assert_identical(frames_c, frames_p)
    assert state_c.steps >= 5 and state_c.dt == state_p.dt  # several steps, the same last one
    if case == "max-steps":
        assert out_c.status == "max_steps" and state_c.steps == 37


@pytest.mark.parametrize("name", CONTINUUM_1D)
def test_rejected_steps_are_the_same(name: str) -> None:
    """Steps ten times the stable one fail their check and are halved, in both loops alike."""
    sc = make_scenario(model={"name": name}, source={"f": "0.3"})
    (state_c, _), frames_c = run(sc, compiled=True, cfl=10.0)
    (_, _), frames_p = run(sc, compiled=False, cfl=10.0)
    assert state_c.rejected > 0
    assert_identical(frames_c, frames_p)


def test_failed_step_reports_the_same_line_and_keeps_the_state() -> None:
    sc = make_scenario(model={"name": "hk"})
    messages, states = [], []
    for compiled in (True, False):
        model, state, ctrl = prepare(sc)
        u0 = state.u.copy()
        ctrl = dataclasses.replace(ctrl, compiled=compiled, cfl=50.0, max_halvings=1)
        with pytest.raises(stepping.StepFailure) as err:
            stepping.evolve(model, state, sc.source(), sc.grid, ctrl, lambda s: None)
        messages.append(str(err.value))
        states.append(state.u.copy())
        assert np.array_equal(state.u, u0)  # the failed step left nothing behind
    assert messages[0] == messages[1]
    assert "no valid step at t=0" in messages[0]


def test_stopping_and_continuing_gives_the_uninterrupted_run() -> None:
    sc = make_scenario(model={"name": "hk"}, source={"f": "0.2"}, run={"t_end": 2.0})
    (_, _), whole = run(sc, compiled=True)
    model, state, ctrl = prepare(sc)
    frames: list[tuple] = []
    calls = {"n": 0}

    def on_frame(s: stepping.RunState) -> None:
        frames.append((s.t, s.u.copy(), s.v.copy(), s.steps, s.rejected, s.inflow, s.outflow))

    def stop_every_third(s: stepping.RunState) -> bool:
        calls["n"] += 1
        return calls["n"] % 3 == 0

    stops = 0
    while stepping.evolve(model, state, sc.source(), sc.grid, ctrl, on_frame,
                          should_stop=stop_every_third).status == "stopped":
        stops += 1
    assert stops > 0
    assert_identical(frames, whole)


def test_long_runs_hand_back_between_bursts() -> None:
    """Progress is reported at least every BURST steps (so Ctrl-C and checkpoints get a turn)."""
    sc = make_scenario(model={"name": "hk"}, grid={"n": 400}, source={"f": "0.2"},
                       run={"t_end": 50.0, "save_every": 50.0})
    model, state, ctrl = prepare(sc)
    seen: list[int] = []
    stepping.evolve(model, state, sc.source(), sc.grid, ctrl, lambda s: None,
                    on_progress=lambda s: seen.append(s.steps))
    assert state.steps > 2 * stepping.BURST
    assert max(np.diff([0, *seen])) <= stepping.BURST


def test_time_dependent_source_takes_the_python_loop(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*args: Any) -> int:
        raise AssertionError("the compiled loop cannot follow a source that changes in time")

    monkeypatch.setattr(ssp1d, "ADVANCE", {code: refuse for code in ssp1d.ADVANCE})
    sc = make_scenario(model={"name": "hk"}, source={"f": "0.5*(t < 0.5)"})
    (state, outcome), _ = run(sc, compiled=True)
    assert outcome.status == "completed" and state.inflow == pytest.approx(0.5 * 0.5, rel=0.05)
