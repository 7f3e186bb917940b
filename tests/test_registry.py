"""Every registered model fulfils the shared contract (models/base.py)."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import random_state
from grainflow.errors import ScenarioError
from grainflow.grids import Grid1D
from grainflow.kernels import loop, stages
from grainflow.models import MODELS
from grainflow.models.base import GUARANTEES, ContinuumModel, DiscreteModel, Params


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
    assert np.isfinite(out) and out >= 0.0
    np.testing.assert_array_equal(u, u0)
    np.testing.assert_array_equal(v, v0)


def _python_step(model, u, v, f, dt):  # type: ignore[no-untyped-def]
    """One step made from the model's own methods: its step, or the stages of its scheme."""
    from grainflow.models.continuum import SCHEMES

    u_new, v_new = np.empty_like(u), np.empty_like(v)
    if model.kind == "discrete":
        return u_new, v_new, model.step(u, v, f, dt, u_new, v_new)
    du, dv = np.empty_like(u), np.empty_like(v)
    out, cu, cv = 0.0, u, v
    for a, b in SCHEMES[model.scheme]:
        rate = model.tendency(cu, cv, f, du, dv)
        stages.ssp_stage(a, b, dt, u.reshape(-1), v.reshape(-1), cu.reshape(-1), cv.reshape(-1),
                         du.reshape(-1), dv.reshape(-1), u_new.reshape(-1), v_new.reshape(-1))
        out, cu, cv = b * (out + dt * rate), u_new, v_new
    return u_new, v_new, out


@pytest.mark.parametrize("two_d", [False, True])
@pytest.mark.parametrize("name", sorted(MODELS))
def test_the_compiled_loop_makes_the_models_own_step(name: str, two_d: bool,
                                                     rng: np.random.Generator) -> None:
    """One step of the compiled loop is, bit for bit, the step the model's methods make."""
    from grainflow.grids import Grid2D

    cls = MODELS[name]
    grid = Grid2D(1.0, 1.0, 12, 12) if two_d else Grid1D(1.0, 40)
    try:
        model = cls(Params(alpha=1.0, beta=1.3, gamma=0.9), grid)
    except ScenarioError:  # a 1-D model on a 2-D table
        pytest.skip(f"{name} runs on 1-D tables only")
    if two_d:
        x = np.linspace(0, 1, 13)
        u = 0.3 * np.minimum.outer(np.minimum(x, 1 - x), np.minimum(x, 1 - x))
        u = np.where(grid.active, u, 0.0)
        v = np.where(grid.active, rng.uniform(0, 0.02, grid.shape), 0.0)
    else:
        u, v = random_state(rng, grid.n)
    f = np.where(rng.uniform(size=u.shape) < 0.3, 0.5, 0.0) * (u > -1)
    f.flat[0] = f.flat[-1] = 0.0
    f = np.where(grid.active, f, 0.0) if two_d else f
    code, prm, ws = model.loop_family()
    assert code in loop.FAMILIES
    what, prm_names, ws_names = loop.FAMILIES[code]
    assert len(prm) == len(prm_names) and len(ws) == len(ws_names)
    dt = 0.9 * model.stable_step(u, v)
    want_u, want_v, want_out = _python_step(model, u, v, f, dt)
    ctl = loop.control(1e9, 0.0, 0.9, np.inf, 0, 1, float((u + v).max()), 1e-12, 0.0, 0,
                       np.inf, False, False, grid.cell_measure, 0.0)
    ledger = np.array([0.0, np.nan, 0.0, 0.0, 0.0, 0.0, np.nan, 0.0])
    u1, v1, un, vn = u.copy(), v.copy(), np.empty_like(u), np.empty_like(v)
    status = loop.ADVANCE[code](u1, v1, un, vn, f, ws, prm, ctl, np.zeros(8), ledger,
                                loop.no_program())
    assert status == loop.LIMIT and ledger[2] == 1 and ledger[1] == dt, what
    got_u, got_v = (un, vn) if ledger[7] else (u1, v1)
    assert np.array_equal(got_u, want_u) and np.array_equal(got_v, want_v), what
    assert ledger[5] == want_out


@pytest.mark.parametrize("name", sorted(MODELS))
def test_every_model_documents_its_equations(name: str) -> None:
    import importlib

    module = importlib.import_module(MODELS[name].__module__)
    assert module.__doc__ and "Notes" in module.__doc__
    assert "(" in module.__doc__  # names the paper's equation numbers


def test_every_scheme_is_a_convex_combination_of_euler_steps() -> None:
    """Each stage of an SSP scheme in Shu-Osher form is ``a*y0 + b*(Euler step)`` with
    ``a, b >= 0`` and ``a + b = 1``: what keeps every property one Euler step keeps."""
    from grainflow.models.continuum import SCHEMES

    for name, scheme in SCHEMES.items():
        assert scheme[0] == (0.0, 1.0), name
        for a, b in scheme:
            assert a >= 0.0 and b > 0.0 and a + b == 1.0, (name, a, b)
    used = {cls.scheme for cls in MODELS.values() if cls.kind == "continuum"}
    assert used <= set(SCHEMES)
