"""Shared fixtures: a seeded random generator, floating-point errors raised, small scenarios."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from grainflow.scenarios import Scenario


@pytest.fixture(autouse=True)
def _raise_on_fp_errors() -> Iterator[None]:
    old = np.seterr(all="raise")
    yield
    np.seterr(**old)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261212)


def make_scenario(**sections: dict[str, Any]) -> Scenario:
    """A small valid 1-D scenario with the given sections replaced key by key."""
    data: dict[str, dict[str, Any]] = {
        "model": {"name": "discrete", "alpha": 1.0, "beta": 1.0, "gamma": 1.0},
        "grid": {"length": 1.0, "n": 50},
        "initial": {"u": "0.8*minimum(x, 1 - x)", "v": "0.01*(x > 0.3)*(x < 0.7)"},
        "run": {"t_end": 1.0, "save_every": 0.25},
    }
    if "save_at" in sections.get("run", {}):
        del data["run"]["save_every"]
    for name, body in sections.items():
        data.setdefault(name, {}).update(body)
    return Scenario.from_dict(data)


@pytest.fixture
def small() -> Scenario:
    return make_scenario()
