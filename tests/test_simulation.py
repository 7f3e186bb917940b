"""The Simulation object: the caller owns the loop, observers see every frame and stretch."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import make_scenario
from grainflow.run.observers import FrameOutput, Observer
from grainflow.run.simulation import Simulation, simulate
from grainflow.run.stepping import RunState


class _Log(Observer):
    def __init__(self) -> None:
        self.frames: list[tuple[float, np.ndarray]] = []
        self.stretches = 0

    def frame(self, sim: Simulation, state: RunState) -> None:
        self.frames.append((state.t, state.u.copy()))

    def progress(self, sim: Simulation, state: RunState) -> None:
        self.stretches += 1


@pytest.mark.parametrize("model", ["discrete", "discrete-conservative", "hk"])
def test_owning_the_loop_gives_the_frames_of_simulate(model: str) -> None:
    sc = make_scenario(model={"name": model}, source={"f": "0.5*(abs(x - 0.5) < 0.1)"})
    ds = simulate(sc)
    log = _Log()
    sim = Simulation(sc, observers=[log])
    while sim.proceed:
        sim.step()
    assert sim.outcome is not None and sim.outcome.status == "completed"
    assert [t for t, _ in log.frames] == list(ds["time"].values)
    for (_, u), want in zip(log.frames, ds["u"].values, strict=True):
        assert np.array_equal(u, want)
    assert log.stretches >= 1 and sim.state.steps == int(ds.attrs["steps"])


def test_run_until_stops_there_and_continues_to_the_same_end() -> None:
    sc = make_scenario(source={"f": "0.5*(abs(x - 0.5) < 0.1)"})
    whole = Simulation(sc)
    whole.run()
    parts = Simulation(sc)
    assert parts.run(until=0.3) is None
    assert parts.proceed and parts.state.t == pytest.approx(0.3)
    parts.run()
    assert parts.outcome is not None and parts.outcome.status == "completed"
    assert parts.state.t == whole.state.t


def test_a_stop_request_ends_the_run_at_a_clean_point() -> None:
    class StopAfterTwo(Observer):
        def __init__(self) -> None:
            self.asked = 0

        def should_stop(self, sim: Simulation, state: RunState) -> bool:
            self.asked += 1
            return self.asked > 2

    sc = make_scenario()
    from grainflow.io import FrameRecorder

    output = FrameOutput(sc.grid, FrameRecorder(sc.grid))
    sim = Simulation(sc, observers=[output, StopAfterTwo()])
    outcome = sim.run()
    assert outcome is not None and outcome.status == "stopped" and not sim.proceed
    assert len(output.sink) >= 1 and output.last_time <= sim.state.t
