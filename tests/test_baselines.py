"""Every recorded run gives its recorded arrays bit for bit (see ``tests/baselines.py``)."""

from __future__ import annotations

import numpy as np
import pytest

from baselines import CASES, DATA, EXAMPLES_1D, EXAMPLES_2D, EXAMPLES_RASTER, key, run_case


@pytest.fixture(scope="module")
def recorded() -> dict[str, np.ndarray]:
    with np.load(DATA) as archive:
        return {name: archive[name] for name in archive.files}


@pytest.mark.parametrize(("example", "overrides"), CASES, ids=[key(*c) for c in CASES])
def test_run_is_bit_for_bit_the_recorded_one(recorded, example, overrides) -> None:
    got = run_case(example, overrides)
    for name, value in got.items():
        want = recorded[f"{key(example, overrides)}/{name}"]
        assert value.shape == want.shape, name
        assert np.array_equal(value, want), f"{name} differs (max {np.abs(value - want).max()})"


def test_every_example_is_recorded() -> None:
    from grainflow.examples import list_examples

    assert set(EXAMPLES_1D) | set(EXAMPLES_2D) | set(EXAMPLES_RASTER) == set(list_examples())
    assert len({key(*c) for c in CASES}) == len(CASES)
