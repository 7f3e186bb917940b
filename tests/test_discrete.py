"""The 1-D discrete models: kernels against the NumPy specification, Section 5, the ledger."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import admissible_pile, make_scenario, random_state
from grainflow import simulate
from grainflow.diagnostics import property_report
from grainflow.errors import SimulationError
from grainflow.grids import Grid1D
from grainflow.models import discrete, discrete_conservative
from grainflow.models.base import Params
from grainflow.reference import discrete as ref_discrete
from grainflow.reference import discrete_conservative as ref_conservative

VARIANTS = [
    (discrete.PaperDiscrete, ref_discrete.reference_step),
    (discrete_conservative.ConservativeDiscrete, ref_conservative.reference_step),
]


@pytest.mark.parametrize(("cls", "reference"), VARIANTS)
@pytest.mark.parametrize("ties", [False, True])
def test_compiled_step_matches_numpy_reference(rng, cls, reference, ties) -> None:
    grid = Grid1D(1.0, 60)
    for beta in (0.0, 0.5, 1.0, 4.0):
        params = Params(alpha=1.0, beta=beta, gamma=1.3)
        model = cls(params, grid)
        for _ in range(25):
            u, v = random_state(rng, grid.n, ties=ties)
            f = rng.uniform(0, 0.5, grid.n + 1) * (rng.uniform(size=grid.n + 1) < 0.3)
            dt = 0.9 * model.stable_step(u, v)
            u_out, v_out = np.empty_like(u), np.empty_like(v)
            u0, v0 = u.copy(), v.copy()
            out = model.step(u, v, f, dt, u_out, v_out)
            u_ref, v_ref, out_ref = reference(u, v, f, dt, grid.dx, params)
            np.testing.assert_allclose(u_out, u_ref, rtol=1e-13, atol=1e-16)
            np.testing.assert_allclose(v_out, v_ref, rtol=1e-12, atol=1e-16)
            assert out == pytest.approx(out_ref, rel=1e-12, abs=1e-18)
            np.testing.assert_array_equal(u, u0)  # inputs untouched
            np.testing.assert_array_equal(v, v0)


def test_limiter_matches_reference_and_keeps_the_bound(rng) -> None:
    grid = Grid1D(1.0, 60)
    params = Params(alpha=1.0, beta=4.0, gamma=0.5)
    model = discrete_conservative.ConservativeDiscrete(params, grid)
    active = 0
    for _ in range(80):
        u, v = random_state(rng, grid.n)
        bound = float((u + v).max())
        f = np.zeros_like(u)
        dt = model.stable_step(u, v)
        u_out, v_out = np.empty_like(u), np.empty_like(v)
        out = model.step(u, v, f, dt, u_out, v_out, bound)
        u_ref, v_ref, out_ref = ref_conservative.reference_step(u, v, f, dt, grid.dx,
                                                                     params, bound)
        free = np.empty_like(v)
        model.step(u, v, f, dt, np.empty_like(u), free)
        active += int((u_out + free).max() > bound * (1 + 1e-12))
        assert out >= 0.0
        np.testing.assert_allclose(u_out, u_ref, rtol=1e-13, atol=1e-16)
        np.testing.assert_allclose(v_out, v_ref, rtol=1e-12, atol=1e-16)
        assert out == pytest.approx(out_ref, rel=1e-12, abs=1e-18)
        assert (u_out + v_out).max() <= bound * (1 + 1e-13)
        assert grid.integrate(u_out + v_out) + out == pytest.approx(grid.integrate(u + v),
                                                                    rel=1e-14)
    assert active > 8  # the limiter really was exercised


def test_conservative_step_balances_to_round_off(rng) -> None:
    grid = Grid1D(1.0, 80)
    model = discrete_conservative.ConservativeDiscrete(Params(beta=2.0), grid)
    for _ in range(50):
        u, v = random_state(rng, grid.n)
        f = rng.uniform(0, 1, grid.n + 1)
        dt = model.stable_step(u, v)
        u_out, v_out = np.empty_like(u), np.empty_like(v)
        out = model.step(u, v, f, dt, u_out, v_out)
        before = grid.integrate(u + v) + dt * grid.dx * f[1:-1].sum()
        assert grid.integrate(u_out + v_out) + out == pytest.approx(before, rel=1e-14, abs=1e-16)


piles = st.lists(st.floats(0.0, 0.5, allow_subnormal=False), min_size=21, max_size=41)
layers = st.lists(st.floats(0.0, 0.08, allow_subnormal=False), min_size=41, max_size=41)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(heights=piles, rolling=layers, beta=st.sampled_from([0.25, 1.0, 4.0]),
       model=st.sampled_from(["discrete", "discrete-conservative"]))
def test_section_5_properties_at_every_saved_time(tmp_path_factory, heights, rolling, beta, model
                                                  ) -> None:
    n = len(heights) - 1
    dx = 1.0 / n
    u = admissible_pile(np.asarray(heights), 1.0, dx)
    v = np.asarray(rolling[: n + 1])
    v[0] = v[-1] = 0.0
    sc = make_scenario(
        model={"name": model, "beta": beta}, grid={"n": n},
        initial={"u": "0", "v": "0"}, run={"t_end": 0.5, "save_every": 0.05},
    )
    sc = _with_arrays(sc, u, v, tmp_path_factory.mktemp("state"))
    ds = simulate(sc)
    report = property_report(ds, tol=1e-9)
    assert report == {"5.1": True, "5.2": True, "5.3": True, "5.4": True}
    assert np.isfinite(ds["u"].values).all() and np.isfinite(ds["v"].values).all()
    if model == "discrete-conservative":
        scale = float(ds["mass"].values[0]) + 1e-12
        assert np.abs(ds["ledger_error"].values).max() <= 1e-12 * scale


def _with_arrays(sc, u, v, folder):
    from grainflow.scenarios import Scenario

    np.save(folder / "u.npy", u)
    np.save(folder / "v.npy", v)
    data = sc.to_dict()
    data["initial"] = {"u": "u.npy", "v": "v.npy"}
    return Scenario.from_dict(data, base_dir=folder)


@pytest.mark.parametrize("thickness", [0.01, 0.05])
@pytest.mark.parametrize("model", ["discrete", "discrete-conservative"])
def test_thick_rolling_layer_in_a_cavity_keeps_the_slope_bound(model, thickness) -> None:
    # the case where converting the whole rolling layer at once breaks (4.4)
    sc = make_scenario(
        model={"name": model}, grid={"n": 200},
        initial={"u": "minimum(minimum(x, 1 - x), 0.1 + abs(x - 0.5))",
                 "v": f"{thickness}*(abs(x - 0.5) < 0.15)"},
        run={"t_end": 1.0, "save_every": 0.1},
    )
    ds = simulate(sc)
    assert ds["max_slope"].values.max() <= 1.0 + 1e-9
    assert property_report(ds) == {"5.1": True, "5.2": True, "5.3": True, "5.4": True}


@pytest.mark.parametrize("model", ["discrete", "discrete-conservative"])
def test_cavity_filling_reaches_the_static_state(model) -> None:
    sc = make_scenario(
        model={"name": model}, grid={"n": 100},
        initial={"u": "minimum(0.3, minimum(minimum(x, 1 - x), 0.05 + abs(x - 0.5)))",
                 "v": "0.02*(abs(x - 0.5) < 0.2)"},
        run={"t_end": 50.0, "save_every": 10.0},
    )
    ds = simulate(sc)
    assert ds.attrs["static"] == 1
    assert ds.attrs["static_time"] < 50.0
    assert ds.attrs["steps"] < 5000  # stopped at the static state instead of stepping on
    assert ds["v"].values[-1].max() <= 1e-9
    # the bottom of the cavity rose: matter stopped there
    u0, u1 = ds["u"].values[0], ds["u"].values[-1]
    assert u1[50] > u0[50] + 0.01


def test_conservative_ledger_with_source_and_outflow() -> None:
    sc = make_scenario(
        model={"name": "discrete-conservative"}, grid={"n": 100},
        initial={"u": "0", "v": "0"}, source={"f": "2.0*(abs(x - 0.5) < 0.05)"},
        run={"t_end": 2.0, "save_every": 0.25},
    )
    ds = simulate(sc)
    inflow, outflow = ds["inflow"].values, ds["outflow"].values
    assert inflow[-1] == pytest.approx(2.0 * 2.0 * 0.1, rel=0.05)
    assert outflow[-1] > 0  # the pile reached the edges and sheds matter
    np.testing.assert_allclose(ds["mass"].values, ds["mass"].values[0] + inflow - outflow,
                               atol=1e-13)
    assert ds["max_slope"].values.max() <= 1.0 + 1e-9


def test_paper_variant_reports_its_mass_defect() -> None:
    sc = make_scenario(model={"name": "discrete", "beta": 4.0}, run={"t_end": 1.0})
    ds = simulate(sc)
    # the advective form does not conserve mass; the ledger says by how much
    assert abs(ds["ledger_error"].values[-1]) > 1e-6
    assert ds.attrs["conservative"] == 0


def test_a_failing_run_keeps_its_frames(monkeypatch) -> None:
    from grainflow.kernels import checks, loop
    from grainflow.run import stepping

    sc = make_scenario(model={"name": "discrete-conservative"},
                       run={"t_end": 1.0, "save_every": 0.1})
    monkeypatch.setattr(stepping, "BURST", 8)
    code = discrete_conservative.ConservativeDiscrete(sc.params, sc.grid).loop_family()[0]
    real = loop.ADVANCE[code]
    calls = {"n": 0}

    def broken(u, v, u_new, v_new, f, ws, prm, ctl, info, ledger, src):  # type: ignore[no-untyped-def]
        calls["n"] += 1
        if calls["n"] <= 5:
            return real(u, v, u_new, v_new, f, ws, prm, ctl, info, ledger, src)
        info[0], info[1], info[6] = 5, np.nan, checks.NONFINITE  # as the check reports it
        ledger[1] = 1e-3
        return loop.FAILED

    monkeypatch.setitem(loop.ADVANCE, code, broken)
    with pytest.raises(SimulationError, match=r"NaN or infinite at x=0\.1 ") as info:
        simulate(sc)
    partial = info.value.partial
    assert partial is not None and partial.sizes["time"] >= 2
    assert partial.attrs["status"].startswith("failed")
    assert np.isfinite(partial["v"].values).all()


def test_user_dt_caps_the_step_and_max_steps_stops() -> None:
    sc = make_scenario(run={"t_end": 1.0, "save_every": 0.5, "dt": 1e-3, "max_steps": 20})
    ds = simulate(sc)
    assert ds.attrs["steps"] == 20
    assert ds.attrs["status"] == "max_steps"
    assert ds["time"].values[-1] == pytest.approx(0.02)


def literal_step(u: np.ndarray, v: np.ndarray, dt: float, dx: float, p: Params
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(4.1)-(4.2) transcribed line by line from the paper, at one fixed step, no source.

    The case lines, their order of precedence, the time levels (the slopes of ``u`` at ``t_j``
    in (4.1), of the new ``u`` at ``t_{j+1}`` in (4.2), the differences of ``v*`` at ``t_j``)
    and the splitting coefficients are the paper's; each line's arithmetic is grouped as the
    compiled kernel groups it (``gamma*dt*(alpha - |u_x|)*v``; the two ``1/dx`` of ``u_x`` and
    ``v*_x`` gathered into ``dt*beta/dx**2``) so that the two can be compared bit for bit.
    Where two lines of (4.2) overlap, a node with no higher side and a lower one is the peak of
    Fig. 7(c), and a node level with both neighbours keeps ``v*`` (docs/models.md).
    """
    n = u.size - 1
    a, g, b = p.alpha, p.gamma, p.beta
    u1 = u.copy()
    for i in range(1, n):
        ux_p = (u[i + 1] - u[i]) / dx
        ux_m = (u[i - 1] - u[i]) / (-dx)
        if ux_p >= 0 and ux_m > 0:  # line 1: only the left side falls
            u1[i] = u[i] + g * dt * (a - abs(ux_m)) * v[i]
        elif ux_m <= 0 and ux_p < 0:  # line 2: only the right side falls
            u1[i] = u[i] + g * dt * (a - abs(ux_p)) * v[i]
        elif ux_p >= 0 and ux_m <= 0:  # lines 3-5: flat or a cavity, full conversion
            u1[i] = u[i] + v[i]
        else:  # line 6, Fig. 7(c): a peak, shared by the splitting coefficients
            r_m = 1.0 if abs(ux_m) > abs(ux_p) else 0.0 if abs(ux_m) < abs(ux_p) else 0.5
            u1[i] = u[i] + g * dt * (r_m * (a - abs(ux_m)) + (1 - r_m) * (a - abs(ux_p))) * v[i]
    vs = np.zeros_like(v)
    vs[1:-1] = v[1:-1] - (u1[1:-1] - u[1:-1])  # v*_i = v_i - (u_i^{j+1} - u_i^j)
    # change 3 of docs/models.md: a full conversion leaves no -ulp(u) of v* by round-off
    vs = np.maximum(vs, 0.0)

    def r_toward(j: int, left: bool) -> float:  # r_{j,j+1,-} (left) or r_{j,j+1,+} of node j
        if j <= 0 or j >= n:
            return 0.0
        s_m, s_p = (u1[j] - u1[j - 1]) / dx, (u1[j] - u1[j + 1]) / dx  # drops to each side
        mine, other = (s_m, s_p) if left else (s_p, s_m)
        if mine <= 0:
            return 0.0
        return 1.0 if other <= 0 or mine > other else 0.0 if mine < other else 0.5

    v1 = np.zeros_like(v)
    c = dt * b / (dx * dx)
    for i in range(1, n):
        ux_p = (u1[i + 1] - u1[i]) / dx
        ux_m = (u1[i - 1] - u1[i]) / (-dx)
        right = r_toward(i + 1, True) * (u1[i + 1] - u1[i]) * (vs[i + 1] - vs[i])
        left = r_toward(i - 1, False) * (u1[i - 1] - u1[i]) * (vs[i - 1] - vs[i])
        if ux_p > 0 and ux_m < 0:  # Fig. 7(b), Fig. 8: both sides higher
            v1[i] = vs[i] + c * (left + right)
        elif ux_p <= 0 and ux_m >= 0 and (ux_p < 0 or ux_m > 0):  # Fig. 7(c): all leaves,
            v1[i] = 0.0  # F = -v*/(dt*beta): v = v* + dt*beta*F = 0
        elif ux_p >= 0 and ux_m >= 0:  # Fig. 7(a): the right side higher (or all level)
            v1[i] = vs[i] + c * right
        else:  # its mirror: the left side higher
            v1[i] = vs[i] + c * left
    return u1, v1


@pytest.mark.parametrize("beta", [0.5, 1.0, 4.0])
def test_paper_variant_is_the_literal_paper_equations_bit_for_bit(rng, beta) -> None:
    grid = Grid1D(1.0, 60)
    params = Params(alpha=1.0, beta=beta, gamma=1.3)
    model = discrete.PaperDiscrete(params, grid)
    zero = np.zeros(grid.shape)
    for _ in range(30):
        u, v = random_state(rng, grid.n)
        v *= 0.05  # thin: the full conversion of (4.1) keeps (4.4), grainflow's cap is idle
        dt = 0.5 * model.stable_step(u, v)  # a fixed step for both
        u_out, v_out = np.empty_like(u), np.empty_like(v)
        model.step(u, v, zero, dt, u_out, v_out)
        u_lit, v_lit = literal_step(u, v, dt, grid.dx, params)
        np.testing.assert_array_equal(u_out, u_lit)
        np.testing.assert_array_equal(v_out, v_lit)
    # where the rolling layer in a cavity is thicker than alpha*dx, the literal conversion
    # breaks (4.4); grainflow's cap (change 1 of docs/models.md) differs there and only there
    u = np.minimum(np.minimum(grid.x, 1 - grid.x), 0.1 + np.abs(grid.x - 0.5))
    v = 0.05 * (np.abs(grid.x - 0.5) < 0.15)
    v[0] = v[-1] = 0.0
    dt = 0.5 * model.stable_step(u, v)
    u_out, v_out = np.empty_like(u), np.empty_like(v)
    model.step(u, v, zero, dt, u_out, v_out)
    u_lit, _ = literal_step(u, v, dt, grid.dx, params)
    differ = np.flatnonzero(u_out != u_lit)
    assert differ.tolist() == [30]  # the bottom of the cavity, x = 0.5
    assert np.abs(np.diff(u_lit)).max() / grid.dx > 2 * params.alpha
    assert np.abs(np.diff(u_out)).max() / grid.dx <= params.alpha * (1 + 1e-9)


def test_the_intermediate_rolling_layer_is_never_negative(rng) -> None:
    """A node that converts its whole rolling layer leaves no -ulp(u) of it by round-off
    (a negative v* next to an edge made a negative outflow, and the run stopped)."""
    from grainflow.kernels import discrete1d

    n = 400
    dx, alpha, gamma, dt = 1.0 / n, 1.0, 1.0, 1e-4
    for _ in range(20):
        u = np.repeat(rng.random(n // 4 + 1), 4)[: n + 1] * rng.random()  # flats: full conversion
        u[0] = u[-1] = 0.0
        v = rng.random(n + 1) * 10.0 ** rng.uniform(-14, -6)
        v[0] = v[-1] = 0.0
        u_new, vs = np.empty_like(u), np.empty_like(u)
        discrete1d.deposit(u, v, dt, dx, alpha, gamma, 1e-9 * alpha * dx, u_new, vs)
        assert vs.min() >= 0.0


def test_conveyor_with_a_fast_rolling_layer_runs_through() -> None:
    """The paper's variant on ``conveyor`` with beta = 4 at n = 400: once stopped at t = 2.555
    (a round-off negative v* beside the edge read as a failed step)."""
    from grainflow.examples import example_path
    from grainflow.scenarios import Scenario

    sc = Scenario.from_toml(example_path("conveyor")).with_overrides(
        {"model.name": "discrete", "model.beta": 4.0, "grid.n": 400, "run.t_end": 2.75})
    ds = simulate(sc)
    assert float(ds["time"][-1]) == 2.75
    assert float(ds["v"].min()) >= 0.0
