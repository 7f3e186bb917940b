"""The compiled accept/reject loop (``grainflow.kernels.loop``)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

from conftest import make_scenario
from grainflow.kernels import loop
from grainflow.run import stepping
from grainflow.run.simulation import prepare
from grainflow.scenarios import Scenario


def test_the_loops_sum_is_numpys_bit_for_bit(rng) -> None:
    """The inflow of a source that changes in time is summed as NumPy sums the grid."""
    for n in [*range(0, 300), 1000, 1025, 4097, 100_001]:
        a = rng.standard_normal(n + 2) * 10.0 ** rng.uniform(-5, 5, n + 2)
        assert loop.pairwise_sum(a, 1, n + 1) == a[1:-1].sum(), n


def test_every_family_declares_its_parameters_and_workspace() -> None:
    assert set(loop.ADVANCE) == set(loop.FAMILIES)
    for what, prm, ws in loop.FAMILIES.values():
        assert what and prm[:2] == ("dx", "alpha") and ws


def _run(scenario: Scenario, **control: Any) -> tuple[Any, list[tuple]]:
    """Evolve ``scenario``; returns the final state and outcome, and every emitted frame."""
    model, state, ctrl = prepare(scenario)
    ctrl = dataclasses.replace(ctrl, **control)
    frames: list[tuple] = []

    def on_frame(s: stepping.RunState) -> None:
        frames.append((s.t, s.u.copy(), s.v.copy(), s.steps, s.rejected, s.inflow, s.outflow))

    outcome = stepping.evolve(model, state, scenario.source(), scenario.grid, ctrl, on_frame)
    return (state, outcome), frames


def _assert_identical(a: list[tuple], b: list[tuple]) -> None:
    assert len(a) == len(b)
    for fa, fb in zip(a, b, strict=True):
        assert fa[0] == fb[0] and fa[3:] == fb[3:]
        assert np.array_equal(fa[1], fb[1]) and np.array_equal(fa[2], fb[2])


@pytest.mark.parametrize("name", ["hk", "discrete-conservative"])
def test_a_failed_step_reports_one_line_and_keeps_the_state(name: str) -> None:
    sc = make_scenario(model={"name": name})
    model, state, ctrl = prepare(sc)
    u0 = state.u.copy()
    ctrl = dataclasses.replace(ctrl, cfl=50.0, max_halvings=1)
    with pytest.raises(stepping.StepFailure, match="no valid step at t=0: ") as err:
        stepping.evolve(model, state, sc.source(), sc.grid, ctrl, lambda s: None)
    assert "\n" not in str(err.value) and "even with dt=" in str(err.value)
    assert np.array_equal(state.u, u0)  # the failed step left nothing behind


def test_stopping_and_continuing_gives_the_uninterrupted_run() -> None:
    sc = make_scenario(model={"name": "hk"}, source={"f": "0.2"}, run={"t_end": 2.0})
    (_, _), whole = _run(sc)
    model, state, ctrl = prepare(sc)
    ctrl = dataclasses.replace(ctrl, burst=7)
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
    _assert_identical(frames, whole)


def test_long_runs_hand_back_between_stretches() -> None:
    """Progress is reported at least every BURST steps (so Ctrl-C and checkpoints get a turn)."""
    sc = make_scenario(model={"name": "hk"}, grid={"n": 400}, source={"f": "0.2"},
                       run={"t_end": 50.0, "save_every": 50.0})
    model, state, ctrl = prepare(sc)
    seen: list[int] = []
    stepping.evolve(model, state, sc.source(), sc.grid, ctrl, lambda s: None,
                    on_progress=lambda s: seen.append(s.steps))
    assert state.steps > 2 * stepping.BURST
    assert max(np.diff([0, *seen])) <= stepping.BURST


@pytest.mark.parametrize("name", ["hk", "discrete", "discrete-conservative"])
def test_a_source_that_changes_in_time_is_followed_step_by_step(name: str) -> None:
    sc = make_scenario(model={"name": name}, source={"f": "0.5*(t < 0.5)"})
    (state, outcome), _ = _run(sc)
    # f is taken at the start of each step and a step lands on the frame at t = 0.5, so the
    # inflow is f times the interior's measure (49 nodes of 0.02) times 0.5, to round-off
    assert outcome.status == "completed"
    assert state.inflow == pytest.approx(0.5 * 0.98 * 0.5, rel=1e-12)
