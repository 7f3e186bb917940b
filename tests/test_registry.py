"""Every registered model fulfils the shared contract (models/base.py)."""

from __future__ import annotations

import numpy as np
import pytest

from grainflow.grids import Grid1D
from grainflow.kernels import continuum1d
from grainflow.models import MODELS
from grainflow.models.base import GUARANTEES, ContinuumModel, DiscreteModel, Params
from test_discrete import random_state


@pytest.mark.parametrize("name", sorted(MODELS))
def test_model_contract(name: str, rng: np.random.Generator) -> None:
    cls = MODELS[name]
    assert cls.name == name
    assert cls.kind in ("discrete", "continuum")
    assert isinstance(cls.summary, str) and cls.summary
    assert set(cls.guarantees) <= GUARANTEES
    assert isinstance(cls.conservative, bool)
    grid = Grid1D(1.0, 40)
    model = cls(Params(alpha=1.0, beta=1.0, gamma=1.0), grid)
    protocol = DiscreteModel if cls.kind == "discrete" else ContinuumModel
    assert isinstance(model, protocol)
    u, v = random_state(rng, grid.n)
    f = np.zeros_like(u)
    u0, v0 = u.copy(), v.copy()
    dt = model.stable_step(u, v)
    assert np.isfinite(dt) and dt > 0
    if cls.kind == "discrete":
        u_out, v_out = np.empty_like(u), np.empty_like(v)
        out = model.step(u, v, f, 0.5 * dt, u_out, v_out)
        assert np.isfinite(u_out).all() and np.isfinite(v_out).all()
        assert u_out[0] == u_out[-1] == v_out[0] == v_out[-1] == 0.0
    else:
        du, dv = np.empty_like(u), np.empty_like(v)
        out = model.tendency(u, v, f, du, dv)
        assert np.isfinite(du).all() and np.isfinite(dv).all()
        if model.kernel_1d is not None:  # the compiled loop's kernels are the model's own
            code, coef = model.kernel_1d
            p = model.params
            du2, dv2 = np.empty_like(u), np.empty_like(v)
            assert continuum1d.TENDENCY[code](u, v, f, grid.dx, p.alpha, coef, p.gamma, du2,
                                              dv2) == out
            np.testing.assert_array_equal(du2, du)
            np.testing.assert_array_equal(dv2, dv)
            scratch = np.empty(u.size + 1)
            assert continuum1d.stable_step(code, u, v, grid.dx, p.alpha, coef, p.gamma,
                                           scratch) == dt
    assert np.isfinite(out) and out >= 0.0
    np.testing.assert_array_equal(u, u0)
    np.testing.assert_array_equal(v, v0)


@pytest.mark.parametrize("name", sorted(MODELS))
def test_every_model_documents_its_equations(name: str) -> None:
    import importlib

    module = importlib.import_module(MODELS[name].__module__)
    assert module.__doc__ and "Notes" in module.__doc__
    assert "(" in module.__doc__  # names the paper's equation numbers
