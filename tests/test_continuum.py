"""The continuum models: BCRE (1.1)-(1.2), Hadeler-Kuttler (1.3)-(1.4), modified (2.4)-(2.5).

Compiled tendencies against their NumPy references, the semi-discrete mass ledger, the step
bounds, the initial rate (2.3), the geysers of Examples 2.1-2.2, the corner of Section 3 and
the stationary pile under a constant source.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import make_scenario
from grainflow.cli import load_scenario
from grainflow.grids import Grid1D
from grainflow.models import MODELS, Params
from grainflow.reference.continuum import (
    reference_bcre_tendency,
    reference_hk_tendency,
    reference_modified_tendency,
)
from grainflow.run.simulation import simulate

REFERENCES = {
    "bcre": reference_bcre_tendency,
    "hk": reference_hk_tendency,
    "modified": reference_modified_tendency,
}
CONTINUUM = tuple(REFERENCES)


def random_state(rng: np.random.Generator, n: int, alpha: float, flat_share: float = 0.2
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A random admissible state: u >= 0 with |slope| <= alpha, u = v = 0 at the edges."""
    dx = 1.0 / n
    steps = rng.uniform(-alpha, alpha, n) * dx
    steps[rng.random(n) < flat_share] = 0.0
    steps[rng.random(n) < flat_share] = alpha * dx  # exactly critical slopes
    w = np.concatenate([[0.0], np.cumsum(steps)])
    x = np.linspace(0.0, 1.0, n + 1)
    # min and max of alpha-Lipschitz functions are alpha-Lipschitz: |slope| <= alpha holds
    u = np.maximum(np.minimum(w, alpha * np.minimum(x, 1 - x)), 0.0)
    u[0] = u[-1] = 0.0
    v = rng.uniform(0.0, 0.05, n + 1) * (rng.random(n + 1) < 0.8)
    v[0] = v[-1] = 0.0
    f = rng.uniform(0.0, 1.0, n + 1) * (rng.random(n + 1) < 0.3)
    return u, v, f


def tendency(model: Any, u: np.ndarray, v: np.ndarray, f: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, float]:
    du, dv = np.zeros_like(u), np.zeros_like(v)
    rate = model.tendency(u, v, f, du, dv)
    return du, dv, rate


@pytest.mark.parametrize("name", CONTINUUM)
def test_registered_as_continuum(name: str) -> None:
    cls = MODELS[name]
    assert cls.kind == "continuum"
    assert cls.scheme == "ssprk2"
    assert "max_height" not in cls.guarantees or name == "modified"


@pytest.mark.parametrize("name", CONTINUUM)
def test_kernel_matches_numpy_reference(name: str, rng: np.random.Generator) -> None:
    p = Params(alpha=0.9, beta=1.7, gamma=1.3, s=0.8)
    for n in (7, 40):
        grid = Grid1D(1.0, n)
        model = MODELS[name](p, grid)
        for _ in range(20):
            u, v, f = random_state(rng, n, p.alpha)
            du, dv, rate = tendency(model, u, v, f)
            rdu, rdv, rrate = REFERENCES[name](u, v, f, grid.dx, p)
            np.testing.assert_allclose(du, rdu, rtol=1e-13, atol=1e-13)
            np.testing.assert_allclose(dv, rdv, rtol=1e-13, atol=1e-11)
            assert rate == pytest.approx(rrate, rel=1e-13, abs=1e-14)
            assert rate >= 0.0
            assert du[0] == du[-1] == dv[0] == dv[-1] == 0.0


@pytest.mark.parametrize("name", ["hk", "bcre"])
def test_flux_form_ledger_is_exact(name: str, rng: np.random.Generator) -> None:
    """d(mass)/dt = poured - outflow rate, to round-off, for every state (flux form)."""
    p = Params(alpha=1.0, beta=2.0, gamma=0.7, s=1.5)
    grid = Grid1D(2.0, 60)
    model = MODELS[name](p, grid)
    for _ in range(30):
        u, v, f = random_state(rng, grid.n, p.alpha)
        du, dv, rate = tendency(model, u, v, f)
        dmass = grid.integrate(du + dv)
        assert dmass == pytest.approx(grid.dx * grid.interior_sum(f) - rate, abs=1e-12)


def test_modified_mass_defect_is_the_dropped_term(rng: np.random.Generator) -> None:
    """The modified model's mass change minus that of HK is -beta*v*u_xx summed over the nodes
    a higher neighbour feeds (2.4); at a peak the two models agree (what rolls there leaves)."""
    p = Params(alpha=1.0, beta=1.3, gamma=1.0)
    grid = Grid1D(1.0, 50)
    hk, mod = MODELS["hk"](p, grid), MODELS["modified"](p, grid)
    u = 0.3 * np.sin(np.pi * grid.x) ** 2  # smooth, slopes below alpha, a peak at x = 1/2
    v = 0.02 * np.sin(np.pi * grid.x)
    f = np.zeros_like(u)
    _du_h, dv_h, r_h = tendency(hk, u, v, f)
    _du_m, dv_m, r_m = tendency(mod, u, v, f)
    uxx = np.zeros_like(u)
    uxx[1:-1] = (u[2:] - 2 * u[1:-1] + u[:-2]) / grid.dx**2
    fed = np.zeros(u.shape, dtype=bool)
    fed[1:-1] = (u[:-2] > u[1:-1]) | (u[2:] > u[1:-1])
    assert not fed[25] and fed[1:-1].sum() == grid.n - 2  # the peak is the one node not fed
    defect = grid.integrate(dv_m) + r_m - (grid.integrate(dv_h) + r_h)
    exact = -p.beta * grid.integrate(np.where(fed, v * uxx, 0.0))
    assert defect == pytest.approx(exact, rel=1e-10)
    # and the term at the peak is what the modified model no longer drops there
    assert dv_m[25] == pytest.approx(dv_h[25], rel=1e-12)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), name=st.sampled_from(CONTINUUM),
       beta=st.one_of(st.just(0.0), st.floats(1e-3, 3.0)), gamma=st.floats(0.1, 3.0),
       cfl=st.floats(0.1, 1.0))
def test_euler_step_within_stable_step_keeps_guarantees(
    seed: int, name: str, beta: float, gamma: float, cfl: float
) -> None:
    """One forward Euler step of length cfl*stable_step keeps every declared guarantee."""
    rng = np.random.default_rng(seed)
    p = Params(alpha=1.0, beta=beta, gamma=gamma, s=1.0)
    grid = Grid1D(1.0, 30)
    model = MODELS[name](p, grid)
    u, v, _ = random_state(rng, grid.n, p.alpha)
    f = np.zeros_like(u)
    dt = cfl * model.stable_step(u, v)
    du, dv, _ = tendency(model, u, v, f)
    un, vn = u + dt * du, v + dt * dv
    tol = 1e-12
    g = model.guarantees
    if "nonnegative" in g:
        assert vn.min() >= -tol and un.min() >= -tol
    if "monotone_u" in g:
        assert (un >= u - tol).all()
    if "slope" in g:
        assert np.abs(np.diff(un)).max() <= p.alpha * grid.dx * (1 + 1e-9) + tol
    if "max_height" in g:
        assert (un + vn).max() <= (u + v).max() + tol


def test_exchange_is_not_clipped_above_critical_slope() -> None:
    """Where |u_x| > alpha the exchange turns negative (erosion); it is not hidden."""
    p = Params(alpha=0.5)
    grid = Grid1D(1.0, 10)
    u = np.minimum(grid.x, 1 - grid.x)  # slope 1 > alpha
    v = np.full_like(u, 0.1)
    v[0] = v[-1] = 0.0
    du, _, _ = tendency(MODELS["hk"](p, grid), u, v, np.zeros_like(u))
    assert (du[1:-1] < 0).all()


# --- (2.3): the initial rate at the maximum point ------------------------------------------


def test_initial_rate_at_maximum_point_converges() -> None:
    """HK: (u+v)_t = -beta*u_x^2 + beta*v*u_xx at the maximum x0 of u+v (2.3).

    Smooth data with x0 = 1/4 a node of every mesh, u_x(x0) != 0 and u_xx(x0) > 0. The first-
    order upwind flux makes the error O(dx): it must stay below 2*dx*(|exact| + 1) and halve
    (ratio >= 1.6) at each refinement.
    """
    beta, x0, top = 1.5, 0.25, 0.3
    p = Params(alpha=1.0, beta=beta, gamma=1.0)

    def u_of(x: np.ndarray) -> np.ndarray:
        return x**2 * (1 - x)  # |u_x| <= 1, u_xx = 2 - 6x > 0 left of 1/3

    def v_of(x: np.ndarray) -> np.ndarray:
        # u + v = top - 3*(x - x0)^2 where v > 0: x0 is the maximum point of u + v
        return np.maximum(top - 3.0 * (x - x0) ** 2 - u_of(x), 0.0)

    ux, uxx = 2 * x0 - 3 * x0**2, 2 - 6 * x0
    v0 = top - x0**2 * (1 - x0)
    exact = -beta * ux**2 + beta * v0 * uxx
    assert exact > 0  # this data has a geyser: the curvature term wins
    errors = []
    for n in (64, 128, 256, 512):
        grid = Grid1D(1.0, n)
        u, v = u_of(grid.x), v_of(grid.x)
        u[0] = u[-1] = v[0] = v[-1] = 0.0
        assert np.abs(np.diff(u)).max() / grid.dx <= p.alpha
        i = round(x0 * n)
        assert np.argmax(u + v) == i
        du, dv, _ = tendency(MODELS["hk"](p, grid), u, v, np.zeros_like(u))
        err = abs(du[i] + dv[i] - exact)
        assert err <= 2 * grid.dx * (abs(exact) + 1)
        errors.append(err)
    ratios = [e0 / e1 for e0, e1 in itertools.pairwise(errors)]
    assert min(ratios) >= 1.6, (errors, ratios)


def test_initial_rate_is_zero_for_modified_at_a_flat_maximum() -> None:
    """The modified model has no beta*v*u_xx: at the cavity's maximum (2.3)* vanishes."""
    sc = load_scenario("geyser-cavity", {"grid.n": 80})
    u, v = sc.initial_state()
    i = 40
    for name, sign in (("hk", 1.0), ("modified", 0.0)):
        du, dv, _ = tendency(MODELS[name](sc.params, sc.grid), u, v, np.zeros_like(u))
        rate = du[i] + dv[i]
        expected = sc.params.beta * v[i] * 3.2  # (2.3)*, u_xx = 3.2 in the example
        if sign:
            assert rate == pytest.approx(expected, rel=0.02)
        else:
            assert rate <= 1e-12


# --- geysers (Examples 2.1, 2.2) ------------------------------------------------------------


@pytest.mark.parametrize("example", ["geyser-cavity", "geyser-ledge"])
def test_geysers(example: str) -> None:
    """HK lifts max(u+v) above its initial value; the modified and discrete models do not."""
    results = {}
    for m in ("hk", "modified", "discrete", "discrete-conservative"):
        sc = load_scenario(example, {"model.name": m, "grid.n": 80, "run.t_end": 0.4,
                                     "run.save_every": 0.05})
        results[m] = simulate(sc)
    h0 = float(results["hk"]["max_height"].values[0])
    for m, ds in results.items():
        overshoot = float(ds["max_height"].values.max()) - h0
        if m == "hk":
            assert overshoot > 0.1 * h0, overshoot  # a geyser of more than 10 % of the height
        else:
            assert overshoot <= 1e-12, (m, overshoot)


def test_hk_geyser_ledger_at_round_off() -> None:
    ds = simulate(load_scenario("geyser-ledge", {"grid.n": 60, "run.t_end": 0.5}))
    assert float(ds["outflow"].values[-1]) > 0  # matter left the table over the right edge
    assert np.abs(ds["ledger_error"].values).max() <= 1e-13
    assert ds.attrs["conservative"] == 1


# --- corner (Section 3, Figs. 5-6) ----------------------------------------------------------


def _corner_growth(model: str, n: int) -> tuple[float, float, float]:
    ds = simulate(load_scenario("corner", {"model.name": model, "grid.n": n}))
    x, u = ds["x"].values, ds["u"].values
    du = u[-1] - u[0]
    left = float(du[x < 0.4 - 1e-9].sum() / n)
    right_mask = (x > 0.4 + 1e-9) & (x < 0.55)
    right = float(du[right_mask].sum() / n)
    grown = right_mask & (du > 1e-3)
    extent = float(x[grown].max() - 0.4) if grown.any() else 0.0
    return left, right, extent


def test_corner_discrete_grows_both_sides() -> None:
    """Fig. 6: the paper's model grows u left of the corner and on the critical side."""
    for n in (50, 100):
        left, right, extent = _corner_growth("discrete", n)
        assert left > 5e-4 and right > 2e-4
        assert extent >= 0.04  # several cells at n = 100, not one: a real growth, not a kink


def test_corner_hk_critical_slope_has_zero_rate() -> None:
    """(3.1): wherever the slope is critical, HK's u_t is zero, however thick v is there."""
    sc = load_scenario("corner", {"grid.n": 100})
    u, _ = sc.initial_state()
    x = sc.grid.x
    v = np.where((x > 0.39) & (x < 0.7), 0.05, 0.0)
    du, _, _ = tendency(MODELS["hk"](sc.params, sc.grid), u, v, np.zeros_like(u))
    critical = (x > 0.4 + 1e-9) & (x < 0.7 - 1e-9)
    assert np.abs(du[critical]).max() <= 1e-15
    corner = round(0.4 * sc.grid.n)
    assert du[corner] > 0  # only the corner node itself grows at first


def test_corner_hk_grows_critical_side_behind_moving_corner() -> None:
    """What a converging HK solver really does at the corner (see docs/continuum.md).

    The corner node grows, which lowers the slope of its critical neighbour, which then grows:
    the corner moves up the critical slope (the viscosity solution of (1.4) moves a kink
    between the slopes 0 and alpha at the speed gamma*v). The growth on the critical side is
    therefore the same on two meshes (a property of HK, not a numerical artefact), unlike the
    statement (3.1) read for classical solutions.
    """
    coarse = _corner_growth("hk", 50)
    fine = _corner_growth("hk", 100)
    for left, right, extent in (coarse, fine):
        assert left > 1e-3 and right > 1e-3 and extent > 0.05
    assert fine[1] == pytest.approx(coarse[1], rel=0.3)
    assert fine[2] == pytest.approx(coarse[2], abs=0.03)


# --- stationary pile under a constant source --------------------------------------------------


def _pile_errors(model: str, n: int) -> tuple[float, float, float]:
    sc = load_scenario("stationary-pile", {"model.name": model, "grid.n": n})
    ds = simulate(sc)
    x = ds["x"].values
    u, v = ds["u"].values[-1], ds["v"].values[-1]
    p = sc.params
    u_exact = p.alpha * np.minimum(x, 1 - x)
    v_exact = 1.0 * np.abs(x - 0.5) / (p.beta * p.alpha)
    eu_l1 = float(np.abs(u - u_exact).mean())
    eu_max = float(np.abs(u - u_exact).max())
    ev_max = float(np.abs(v - v_exact)[1:-1].max())  # the edge nodes hold v = 0 by convention
    return eu_l1, eu_max, ev_max


def test_stationary_pile_hk_converges() -> None:
    """HK approaches u = alpha*min(x, L-x), beta*alpha*v = f*|x - L/2| at first order.

    Observed (t = 8, n = 20, 40, 80): v max error order ~0.95, u mean error order ~1.4, u max
    error (on the ridge) order ~0.5. Asserted: each error decreases, v with order >= 0.8.
    """
    errs = [_pile_errors("hk", n) for n in (20, 40, 80)]
    for (a0, b0, c0), (a1, b1, c1) in itertools.pairwise(errs):
        assert a1 < a0 and b1 < b0 and c1 < c0
        assert np.log2(c0 / c1) >= 0.8
        assert np.log2(a0 / a1) >= 1.0
    assert errs[-1][2] <= 0.01 and errs[-1][1] <= 0.002


def test_stationary_pile_conservative_discrete_builds_the_pile() -> None:
    """The mass-conserving discrete model reaches the same pile and rolling layer."""
    errs = [_pile_errors("discrete-conservative", n) for n in (20, 40, 80)]
    for (_, b0, c0), (_, _, c1) in itertools.pairwise(errs):
        assert b0 <= 1e-3  # u within 1e-3 of alpha*min(x, L-x) everywhere
        assert c1 < c0 and np.log2(c0 / c1) >= 0.8


def test_stationary_pile_hk_ledger_and_outflow() -> None:
    ds = simulate(load_scenario("stationary-pile", {"grid.n": 40}))
    assert np.abs(ds["ledger_error"].values).max() <= 1e-12
    # late in the run what is poured leaves: inflow and outflow rates agree within 2 %
    t, inflow, outflow = (ds[k].values for k in ("time", "inflow", "outflow"))
    rate_in = (inflow[-1] - inflow[-3]) / (t[-1] - t[-3])
    rate_out = (outflow[-1] - outflow[-3]) / (t[-1] - t[-3])
    assert rate_out == pytest.approx(rate_in, rel=0.02)


def _modified_pile(n: int, t_end: float, overrides: dict[str, Any] | None = None) -> Any:
    sc = load_scenario("stationary-pile", {"model.name": "modified", "grid.n": n,
                                           "run.t_end": t_end, "run.save_every": t_end / 6,
                                           **(overrides or {})})
    return sc, simulate(sc)


def test_stationary_pile_modified_converges_at_first_order() -> None:
    """(2.4)-(2.5) under f = 1 on [0, 1]: u -> alpha*min(x, L-x), v -> f*|x - L/2|/(alpha*beta).

    The characteristics of (2.4) start at the ridge; the ridge node is a peak and drains down
    both sides, so it holds f*dx/(2*alpha*beta) (with n odd the two top nodes hold f*dx/(alpha*
    beta)) and each node downhill adds f*dx/(alpha*beta): the whole layer stands that much above
    v*. Measured at t = 24: max|v - v*| = 0.0250, 0.0125, 0.00625 (n = 20, 40, 80), order 1.00;
    it grew like f*t while the ridge node read v_t = f.
    """
    errors = []
    for n in (20, 40, 80, 21):
        sc, ds = _modified_pile(n, 24.0)
        x, p = ds["x"].values, sc.params
        u, v = ds["u"].values[-1], ds["v"].values[-1]
        v_exact = 1.0 * np.abs(x - 0.5) / (p.alpha * p.beta)
        assert np.abs(u - p.alpha * np.minimum(x, 1 - x)).max() < 1e-5
        ev = float(np.abs(v - v_exact)[1:-1].max())
        assert ev <= (0.51 if n % 2 == 0 else 1.01) * sc.grid.dx / (p.alpha * p.beta), (n, ev)
        errors.append(ev)
    for coarse, fine in itertools.pairwise(errors[:3]):
        assert 0.9 <= np.log2(coarse / fine) <= 1.1


def test_stationary_pile_modified_ledger_closes() -> None:
    """f = 0.5, beta = 2 (the case where v reached 19.5 by t = 40 and the outflow 150 times the
    inflow): v ends below its stationary maximum f*L/(2*alpha*beta) = 0.125, what is poured
    leaves (the outflow rate matches the inflow rate), and the ledger error stops changing.

    The ledger error does not vanish: the advective form made matter while the pile grew
    (the dropped term -beta*v*u_xx at the foot of the slopes); once the pile stands it is flat.
    """
    _, ds = _modified_pile(40, 40.0, {"source.f": "0.5", "model.beta": 2.0})
    assert float(ds["v"].values[-1].max()) <= 0.125
    assert float(ds["v"].values.max()) < 0.13  # measured 0.1269, while the pile grew
    inflow, outflow, ledger = (ds[k].values for k in ("inflow", "outflow", "ledger_error"))
    # per saved interval: outflow over inflow -> 1 (measured 1.69, 1.022, 1.0070, 1.0028,
    # 1.0011, 1.0005), and the ledger error's change over the inflow -> 0
    ratio = np.diff(outflow) / np.diff(inflow)
    growth = np.diff(ledger) / np.diff(inflow)
    assert (np.diff(np.abs(ratio - 1)) < 0).all() and abs(ratio[-1] - 1) < 1e-3
    assert (np.diff(np.abs(growth)) < 0).all() and abs(growth[-1]) < 1e-3
    assert outflow[-1] < 1.2 * inflow[-1]  # measured 1.12


def test_modified_plateau_from_rest() -> None:
    """From an empty table under f = 1 the middle of the table rises as a plateau: on it
    v = f/(gamma*alpha)*(1 - exp(-gamma*alpha*t)) and u = f*t - v; u = min(that, alpha*min(x,
    L - x)). Nothing feeds or drains the plateau, so the peak rule at its edges leaves it as it
    was. Measured at t = 0.5 (n = 50, 100, 200): plateau v within 2.8e-3, 4.5e-4, 6.9e-5,
    max|u - u*| 0.0148, 0.0105, 0.0080 (at the plateau's moving edge).
    """
    ev, eu = [], []
    for n in (50, 100, 200):
        sc, ds = _modified_pile(n, 0.5, {"run.save_every": 0.25})
        x, p = ds["x"].values, sc.params
        t = float(ds["time"].values[-1])
        vp = 1.0 / (p.gamma * p.alpha) * (1 - np.exp(-p.gamma * p.alpha * t))
        height = 1.0 * t - vp
        u_exact = np.minimum(height, p.alpha * np.minimum(x, 1 - x))
        plateau = p.alpha * np.minimum(x, 1 - x) > height + 0.05
        ev.append(float(np.abs(ds["v"].values[-1] - vp)[plateau].max()))
        eu.append(float(np.abs(ds["u"].values[-1] - u_exact).max()))
    assert ev[-1] < 1e-4 and all(b < a for a, b in itertools.pairwise(ev))
    assert eu[-1] < 0.01 and all(b < a for a, b in itertools.pairwise(eu))


# --- BCRE ---------------------------------------------------------------------------------------


def test_bcre_carries_matter_left_and_conserves() -> None:
    sc = make_scenario(model={"name": "bcre", "s": 2.0}, grid={"n": 60},
                       initial={"u": "0.8*minimum(x, 1 - x)", "v": "0.02*(x > 0.6)*(x < 0.8)"},
                       run={"t_end": 0.6, "save_every": 0.2})
    ds = simulate(sc)
    assert ds.attrs["s"] == 2.0
    assert np.abs(ds["ledger_error"].values).max() <= 1e-14
    v = ds["v"].values
    x = ds["x"].values
    centre = [float((x * vi).sum() / vi.sum()) for vi in v if vi.sum() > 0]
    assert all(c1 < c0 for c0, c1 in itertools.pairwise(centre))


# --- every 1-D example runs with every continuum model ------------------------------------------


@pytest.mark.parametrize("name", CONTINUUM)
def test_continuum_models_run_every_1d_example(name: str) -> None:
    """Coarse, short runs: no step failure, guarantees hold, flux forms keep the ledger."""
    from grainflow.diagnostics import property_report
    from grainflow.examples import example_path, list_examples
    from grainflow.scenarios import Scenario

    for example in list_examples():
        base = Scenario.from_toml(example_path(example))
        if getattr(base.grid, "ndim", 1) != 1:
            continue
        overrides: dict[str, Any] = {"model.name": name, "grid.n": 40}
        if base.data["run"]["save_at"] is None:  # shorten the run (save_at fixes its times)
            t_end = min(base.run.t_end, 0.5)
            overrides.update({"run.t_end": t_end, "run.save_every": t_end / 4})
        sc = base.with_overrides(overrides)
        ds = simulate(sc)
        report = property_report(ds)
        assert report["5.2"] and report["5.3"] and report["5.4"], (example, report)
        if MODELS[name].conservative:
            assert np.abs(ds["ledger_error"].values).max() <= 1e-13, example
