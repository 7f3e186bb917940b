"""Refinement studies to the finer meshes (n up to 800): what the documentation reports."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from grainflow.cli import load_scenario
from grainflow.many.studies import convergence
from grainflow.run.simulation import simulate


def test_stationary_pile_hk_first_order_to_n_320() -> None:
    """HK's stationary pile: the rolling layer's max error decreases at order >= 0.8."""
    errors = []
    for n in (40, 80, 160, 320):
        ds = simulate(load_scenario("stationary-pile", {"model.name": "hk", "grid.n": n}))
        x, v = ds["x"].values, ds["v"].values[-1]
        exact = np.abs(x - 0.5) / (ds.attrs["beta"] * ds.attrs["alpha"])
        errors.append(float(np.abs(v - exact)[1:-1].max()))
    for coarse, fine in itertools.pairwise(errors):
        assert np.log2(coarse / fine) >= 0.8


@pytest.mark.parametrize("model", ["discrete-conservative", "hk"])
def test_example_7_2_converges_under_refinement(model: str) -> None:
    """Example 7.2: the differences of u between consecutive meshes shrink up to n = 800."""
    study = convergence(load_scenario("example-7.2"), [100, 200, 400, 800], model=model)
    sup = [row.sup_u for row in study.rows]
    assert all(fine < coarse for coarse, fine in itertools.pairwise(sup)), sup
