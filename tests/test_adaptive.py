"""The adaptive window: placement as data, regridding, the limits of the indicator, zone 2, runs against exact."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pgamr_jax import io
from pgamr_jax.adaptive import AdaptiveTwoLevel, PlacedLevels, Placement, WindowEdge, indicator
from pgamr_jax.boundary import GridFields
from pgamr_jax.config import ConfigError, load_config
from pgamr_jax.driver import TimeControl, simulate
from pgamr_jax.hierarchy import CoarseFill, TwoLevel, block_axes
from pgamr_jax.physics import Params
from pgamr_jax.runner import build, run
from pgamr_jax.runner.loop import restart_state
from pgamr_jax.state import State

_SOD_2D = ['grid.geometry="cartesian2d"', "grid.n=[48, 48]", "grid.lo=[0.0, 0.0]", "grid.hi=[1.0, 1.0]"]


def _sod(n: int, *overrides: str):
    return build(load_config("sod", [f"grid.n=[{n}]", *overrides]))


def _window(problem, ratio: int, count: int, threshold: float, **kw) -> AdaptiveTwoLevel:
    return AdaptiveTwoLevel.build(problem.solver, ratio, count, threshold, **kw)


def _at(offset: int, active: bool = True) -> Placement:
    return Placement(jnp.asarray(offset, jnp.int32), jnp.asarray(active), jnp.zeros((), jnp.int32))


def _uniform(params: Params, geometry) -> State:
    shape = geometry.shape
    u = np.full((geometry.vector_dim,) + shape, 0.3)
    return State.from_primitives(params, jnp.ones(shape), jnp.asarray(u), jnp.full(shape, 0.7))


def test_regridding_keeps_a_uniform_state_uniform():
    """Every cell marked (threshold < 0): the window moves from the edge to the middle, and the cells it takes
    from the coarse level (interpolated) keep the uniform state to round-off."""
    problem = _sod(60)
    ad = _window(problem, 4, 20, -1.0)
    params = problem.params
    coarse = _uniform(params, ad.coarse.geometry)
    fine = _uniform(params, ad.fine.geometry)
    moved = ad.regrid(params, PlacedLevels(coarse, fine, _at(0)), 0.0)
    assert int(moved.placement.offset) == 20 and bool(moved.placement.active)
    for q in ("rho", "mom", "ener"):
        np.testing.assert_allclose(np.asarray(getattr(moved.fine, q)), np.asarray(getattr(fine, q)), rtol=1e-12)


def test_the_window_goes_where_the_marked_cells_are():
    """The offset covers the most marked cells and centres a feature narrower than the window; nothing marked
    leaves it inactive."""
    problem = _sod(100)
    ad = _window(problem, 2, 20, 0.1, buffer=0)
    state = problem.initial  # one jump, at x = 0.5 (cells 49 and 50 marked)
    assert np.flatnonzero(np.asarray(indicator(problem.params, state)) > 0.1).tolist() == [49, 50]
    offset, active = ad.placement_for(problem.params, state)
    assert bool(active) and int(offset) == 40  # cells 40 .. 59: the jump in the middle
    offset, active = ad.placement_for(problem.params, _uniform(problem.params, ad.coarse.geometry))
    assert not bool(active)


def test_a_front_across_axis_0_marks_its_rows():
    """On a 2D grid, a jump along y (a front whose normal lies across axis 0) marks every row of x, and a span of
    y that leaves the front out marks none (the Cartesian Noh shock meets the y axis so)."""
    params = _sod(10).params
    below = np.broadcast_to(np.arange(40) < 20, (8, 40))  # the front between cells 19 and 20 of y
    rho, p = np.where(below, 1.0, 0.125), np.where(below, 1.0, 0.1)
    state = State.from_primitives(params, jnp.asarray(rho), jnp.zeros((2, 8, 40)), jnp.asarray(p))
    assert (np.asarray(indicator(params, state)) > 0.5).all()
    assert (np.asarray(indicator(params, state, jnp.asarray(np.arange(40) < 16))) == 0.0).all()


def test_nothing_marked_is_the_coarse_run():
    """An indicator that marks nothing (threshold 2 > every scaled jump): the window stays inactive and the run
    is the one-level coarse run, to round-off."""
    cfg = ["refinement.ratio=4", "refinement.window=0.3", "refinement.threshold=2.0"]
    adaptive = run(load_config("sod", ["grid.n=[100]", *cfg]))
    coarse = run(load_config("sod", ["grid.n=[100]"]))
    assert adaptive.failure is None and adaptive.steps == coarse.steps
    assert not bool(adaptive.state.placement.active)
    assert not adaptive.placement[1][1].any()
    np.testing.assert_allclose(np.asarray(adaptive.states[0].rho), np.asarray(coarse.state.rho), rtol=1e-12)
    np.testing.assert_allclose(np.asarray(adaptive.states[0].ener), np.asarray(coarse.state.ener), rtol=1e-12)


def test_everything_marked_is_the_uniform_fine_run():
    """A window over the whole axis with every cell marked: the fine level is the uniform fine run (dt / ratio),
    the composite solution is all fine, to round-off."""
    problem = _sod(50)
    ad = _window(problem, 2, 50, -1.0)
    levels = ad.initial(lambda g: problem.scene.initial(g, problem.params), problem.params)
    carry, _ = simulate(ad, problem.params, levels, TimeControl(t_end=0.1, dt=0.004))
    fine = _sod(100)
    ref, _ = simulate(fine.solver, fine.params, fine.initial, TimeControl(t_end=0.1, dt=0.002))
    assert bool(carry.status.ok) and bool(ref.status.ok)
    _, owned = ad.placed(carry.state)
    assert owned[1].all() and not owned[0].any()
    for q in ("rho", "mom", "ener"):
        np.testing.assert_allclose(
            np.asarray(getattr(carry.state.fine, q)), np.asarray(getattr(ref.state, q)), rtol=1e-12, atol=1e-14
        )


def _zone1_jacobian_on_ghosts(ad: AdaptiveTwoLevel, placement: Placement) -> float:
    """Largest |d(fine zone 1 after one sub-step) / d(ghost data)| of the window at `placement`, both sides
    facing the coarse level, at a state with strong contrasts (tests/test_hierarchy.py's)."""
    from test_hierarchy import _params, _random_state

    params = _params()
    solver0 = ad.placed_solver(placement)
    fine = _random_state(params, solver0.geometry, 3)
    ghosts = ad.prolongate(params, _random_state(params, ad.coarse.geometry, 4), 0.0, placement.offset)
    zone1 = ~np.asarray(ad.zone2(placement))
    dt = 0.4 * solver0.geometry.spacing[0]

    def zone1_after(data: GridFields):
        fill = CoarseFill(data, data, jnp.zeros(()), jnp.ones(()))
        edges = tuple(WindowEdge(b, fill, jnp.asarray(False)) for b in ad.domain_edges)
        new = ad.placed_solver(placement, edges).step(params, fine, 0.0, dt)[0]
        return jnp.stack([new.rho, new.mom[0], new.ener])[:, zone1]

    jac = jax.jit(jax.jacfwd(zone1_after))(ghosts)
    return max(float(np.max(np.abs(np.asarray(j)))) for j in (jac.rho, jac.mom, jac.ener))


@pytest.mark.parametrize("limiter, width", [("none", 10), ("positive", 12)])
def test_window_zone2_is_the_dependence_on_both_sides_ghosts(limiter, width):
    """The window's zone 2 is the static block's (10 fine cells for RK2 + M'4, 12 with the positive remesher,
    whose repair is split at the ghosts' front of both sides): fine zone 1 after a sub-step does not depend on
    the ghosts of either side; at 6 cells it does."""
    problem = _sod(96, f'numerics.limiter="{limiter}"')
    ad = _window(problem, 2, 48, 0.1)
    placement = _at(24)
    assert ad.zone2_width == width
    assert _zone1_jacobian_on_ghosts(ad, placement) == 0.0
    assert _zone1_jacobian_on_ghosts(dataclasses.replace(ad, zone2_width=6), placement) > 1e-13


def test_window_repair_groups_are_the_static_blocks():
    """At a placement the window's traced repair groups are those of the static block at the same place."""
    problem = _sod(96, 'numerics.limiter="positive"')
    ad = _window(problem, 2, 48, 0.1)
    static = TwoLevel.build(problem.solver, block_axes(problem.solver.geometry, (0.25, 0.75), 2))
    np.testing.assert_array_equal(np.asarray(ad.placed_solver(_at(24)).repair_groups()), static.fine.repair_groups())


def test_sod_window_follows_the_waves():
    """Sod with a window of 0.4 (ratio 4 on 100 cells): the window ends over the contact and the shock, the
    composite L1(rho) is within 10 % of the uniform fine run's (measured 0.003278 against 0.003046; the coarse
    run alone 0.01022)."""
    result = run(load_config("sod", ["grid.n=[100]", "refinement.ratio=4", "refinement.window=0.4"]))
    fine = run(load_config("sod", ["grid.n=[400]"]))
    assert result.failure is None
    geos, owned = result.placement
    x_fine = np.asarray(geos[1].centres(0))[0][owned[1]]
    contact, shock = 0.6854, 0.8504  # exact positions at t = 0.2
    assert x_fine.min() < contact and shock < x_fine.max()
    assert result.errors()["l1_rho"] < 1.1 * fine.errors()["l1_rho"]


def test_cartesian2d_band_window_is_the_1d_run_column_by_column():
    """A planar Sod along x on a 2D grid: the window is a band over all y, and every column is the 1D adaptive
    run's, to round-off (fixed dt: the 2D CFL limit sums the axes' rates)."""
    window = ["refinement.ratio=2", "refinement.window=0.4"]
    two_d = ['grid.geometry="cartesian2d"', "grid.n=[40, 8]", "grid.lo=[0.0, 0.0]", "grid.hi=[1.0, 0.2]"]
    tc = TimeControl(t_end=0.1, dt=0.005)
    out = []
    for grid in (["grid.n=[40]"], two_d):
        problem = build(load_config("sod", [*grid, *window]))
        carry, _ = simulate(problem.solver, problem.params, problem.initial, tc)
        assert bool(carry.status.ok) and bool(carry.state.placement.active)
        out.append(carry.state)
    one, two = out
    assert int(one.placement.offset) == int(two.placement.offset) > 0
    for a, b in ((one.coarse, two.coarse), (one.fine, two.fine)):
        a, b = np.asarray(a.rho), np.asarray(b.rho)
        np.testing.assert_allclose(b, np.broadcast_to(a[:, None], b.shape), rtol=1e-12)


def test_a_snapshot_restores_the_placement(tmp_path):
    """The window's offset and activity come back from a snapshot (its fine cell centres and owned cells)."""
    cfg = load_config("sod", ["grid.n=[100]", "refinement.ratio=2", "refinement.window=0.4", "time.t_end=0.1"])
    result = run(cfg)
    path = tmp_path / "snap.h5"
    io.write_snapshot(path, result.snapshot())
    state, t, step = restart_state(result.problem, path)
    assert int(state.placement.offset) == int(result.state.placement.offset) > 0
    assert bool(state.placement.active) and step == result.steps
    np.testing.assert_array_equal(np.asarray(state.fine.rho), np.asarray(result.state.fine.rho))


@pytest.mark.parametrize(
    "overrides, key",
    [
        (["refinement.window=0.4", "refinement.extent=[0.2, 0.6]"], "refinement"),
        (["refinement.window=0.405"], "refinement.window"),
        (["refinement.extent=[0.2, 0.6]", "refinement.threshold=0.2"], "refinement.threshold"),
        (["refinement.window=0.4", "refinement.every=0"], "refinement.every"),
        (["refinement.window=0.4", "parallel.devices=2"], "parallel.devices"),
        (["refinement.extent=[0.2, 0.6]", "refinement.across=[0.0, 0.5]"], "refinement.across"),
        (["refinement.window=0.4", "refinement.across=[0.0, 0.5]"], "refinement.across"),
        ([*_SOD_2D, "refinement.window=0.5", "refinement.across=[0.0, 0.505]"], "refinement.across"),
        ([*_SOD_2D, "refinement.window=0.5", "refinement.across=[0.0, 1.5]"], "refinement.across"),
    ],
)
def test_window_config_errors_name_the_key(overrides, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        cfg = load_config("sod", ["grid.n=[100]", *overrides])
        build(cfg)


def _zone1_gradients_on_ghosts(ad: AdaptiveTwoLevel, placement: Placement, dt: float, zones) -> list[float]:
    """For the zone 2 of each window in `zones` (`ad` with its derived width, or narrower), the largest |gradient|
    of a random weighting of fine zone 1 after one sub-step of `ad` of `dt` with respect to the ghost data of every
    side that faces the coarse level (axis 0's through `WindowEdge`, a static span's through the coarse fill), at
    a state with strong contrasts: zero exactly when that zone 1 does not see the ghosts. One reverse pass, compiled
    once, instead of a Jacobian, which the ghost data make too large."""
    from test_hierarchy import _params, _random_state

    params = _params()
    solver0 = ad.placed_solver(placement)
    fine = _random_state(params, solver0.geometry, 3)
    ghosts = ad.prolongate(params, _random_state(params, ad.coarse.geometry, 4), 0.0, placement.offset)
    weights = np.random.default_rng(5).random((4,) + solver0.geometry.shape)

    def weighted(data: GridFields, w):
        fill = CoarseFill(data, data, jnp.zeros(()), jnp.ones(()))
        edges = tuple(WindowEdge(b, fill, jnp.asarray(False)) for b in ad.domain_edges)
        new = ad.placed_solver(placement, edges, fill).step(params, fine, 0.0, dt)[0]
        return jnp.sum(w * jnp.concatenate([new.rho[None], new.mom, new.ener[None]]))

    grad = jax.jit(jax.grad(weighted))
    out = []
    for zone in zones:
        g = grad(ghosts, jnp.asarray(weights * ~np.asarray(zone.zone2(placement))[None]))
        out.append(max(float(np.max(np.abs(np.asarray(x)))) for x in (g.rho, g.mom, g.ener)))
    return out


def test_polar_window_zone1_does_not_see_the_ghosts(monkeypatch):
    """A polar window away from the origin (both sides facing the coarse level): fine zone 1 after a sub-step does
    not depend on the ghosts. The volume-defect correction's radial sum is split at the lo side's front and takes
    the row below's content at the hi side's (`LevelSolver.defect_split`): without the split the lo ghosts reach
    zone 1 through the sum, and a zone 2 of 6 cells leaks too. (Plain M'4: the split repair of the positive
    remesher is shown on the Cartesian window above, and it compiles several times slower.)"""
    problem = build(load_config("noh_polar", ["grid.n=[48]", "grid.n_theta=8", 'numerics.limiter="none"']))
    ad = AdaptiveTwoLevel.build(problem.solver, 2, 24, 0.1)
    placement, dt = _at(12), 0.2 * ad.fine.geometry.dr
    assert ad.zone2_width == 10
    derived, narrow = _zone1_gradients_on_ghosts(ad, placement, dt, [ad, dataclasses.replace(ad, zone2_width=6)])
    assert derived == 0.0 and narrow > 1e-12
    monkeypatch.setattr(type(ad.fine), "defect_split", lambda self, row: (None, None))
    assert _zone1_gradients_on_ghosts(ad, placement, dt, [ad])[0] > 1e-12


def test_the_paper_run_adaptive():
    """`noh_paper_cold` (cold gas, coarse 1/50, a window 0.3 wide at ratio 8) to t = 0.6: the window ends
    over the shock; relative L1 at most 0.0034 (measured 0.003095, the uniform 1/400 grid 0.003107), the plateau
    within 1 % of 16 (15.93), the wall minimum at least 15.3 (15.33) and the shock within 0.002 of t / 3 (0.1994).
    Mutation: a window of 0.2 gives 0.00408 and a wall of 15.19."""
    result = run(load_config("noh_paper_cold"))
    assert result.failure is None
    errors = result.errors()
    geos, owned = result.placement
    r = np.hypot(*np.asarray(geos[1].centres(0)))[owned[1]]
    assert r.min() < errors["shock_radius"] < r.max()
    assert errors["rel_l1_rho"] <= 0.0034
    assert abs(errors["plateau"] / 16.0 - 1.0) <= 0.01
    assert errors["wall_min"] >= 15.3
    assert abs(errors["shock_radius"] - 0.2) <= 0.002


def test_radial_window_follows_the_noh_shock():
    """Cylindrical Noh on radial1d (coarse 1/100, ratio 4, a window 0.2 wide): the window ends over the shock, the
    relative L1 is within 1.1x of the uniform 1/400 run's (measured 0.00263 against 0.00311: the coarse level at
    the origin has no wall dip to lose) and the shock within 0.002 of t / 3 (0.1995)."""
    window = ["grid.n=[100]", "time.dt=0.002", "refinement.ratio=4", "refinement.window=0.2"]
    result = run(load_config("noh_radial", window))
    fine = run(load_config("noh_radial"))
    assert result.failure is None and fine.failure is None
    errors, reference = result.errors(), fine.errors()
    geos, owned = result.placement
    r = np.asarray(geos[1].centres(0))[0][owned[1]]
    assert r.min() < errors["shock_radius"] < r.max()
    assert errors["rel_l1_rho"] <= 1.1 * reference["rel_l1_rho"]
    assert abs(errors["shock_radius"] - 0.2) <= 0.002


def _spanned_window(limiter: str) -> AdaptiveTwoLevel:
    """A window of 24 coarse cells along x over the static span y in [0.25, 0.75] (both of its y sides face the
    coarse level) on a 48^2 Cartesian grid."""
    problem = build(load_config("sod", [*_SOD_2D, f'numerics.limiter="{limiter}"']))
    return AdaptiveTwoLevel.build(problem.solver, 2, 24, 0.1, across=((12, 36),))


@pytest.mark.parametrize("limiter, width", [("none", 10), ("positive_hat", 12)])
def test_spanned_window_zone2_is_the_dependence_on_all_four_sides(limiter, width):
    """A window over a static span of y: zone 2 lies along all four sides (the span's two as a static block's),
    and fine zone 1 after a sub-step does not depend on any side's ghosts; at 6 cells it does. The positive
    remesher's repair is split at the ghosts' front of the span's sides too."""
    ad = _spanned_window(limiter)
    placement = _at(12)
    assert ad.zone2_width == width
    z2 = np.asarray(ad.zone2(placement))
    assert z2[:, :width].all() and z2[:, -width:].all() and not z2[width:-width, width:-width].any()
    dt = 0.2 * ad.fine.geometry.spacing[0]
    narrow = dataclasses.replace(ad, zone2_width=6, zone2_across=jnp.asarray(_band(48, 6)))
    derived, leak = _zone1_gradients_on_ghosts(ad, placement, dt, [ad, narrow])
    assert derived == 0.0 and leak > 1e-12


def _band(n: int, width: int) -> np.ndarray:
    i = np.arange(n)
    return (i < width) | (i >= n - width)


def test_a_spanned_window_keeps_a_uniform_state_uniform():
    """A whole coarse step of the spanned window on a uniform moving gas (prolongation, sub-steps with every
    side's ghosts from the coarse level, restriction into the span's cells only, regridding): both levels stay
    uniform to round-off, and the restriction writes the span's cells and no other."""
    ad = _spanned_window("positive_hat")
    params = _sod(10).params
    coarse, fine = _uniform(params, ad.coarse.geometry), _uniform(params, ad.block_geometry(12))
    stepped, info = ad.step(params, PlacedLevels(coarse, fine, _at(12)), 0.0, 0.005)
    for level, ref in ((stepped.coarse, coarse), (stepped.fine, fine)):
        for q in ("rho", "mom", "ener"):
            np.testing.assert_allclose(np.asarray(getattr(level, q)), np.asarray(getattr(ref, q)), rtol=1e-12)
    owned = np.asarray(ad.restricted(_at(12)))
    assert owned.any() and not owned[:, :12].any() and not owned[:, 36:].any() and not owned[:12].any()


def test_the_quarter_domain_noh_in_a_spanned_window():
    """The quarter-domain Cartesian Noh (coarse 60^2, ratio 2) in a window 0.5 wide along x over y < 0.5, to
    t = 0.3: the window sits on the origin and holds the shock, and the run is as accurate as the static box
    [0, 0.5]^2 at the same resolution (relative L1 measured 0.00668 against 0.00668; the coarse run alone 0.0140,
    the uniform fine 120^2 0.00636)."""
    coarse = ["grid.n=[60, 60]", "time.dt=0.0016", "time.t_end=0.3", "refinement.ratio=2"]
    window = run(load_config("noh_cartesian", [*coarse, "refinement.window=0.5", "refinement.across=[0.0, 0.5]"]))
    box = run(load_config("noh_cartesian", [*coarse, "refinement.extent=[0.0, 0.5, 0.0, 0.5]"]))
    assert window.failure is None and box.failure is None
    assert int(window.state.placement.offset) == 0 and bool(window.state.placement.active)
    errors = window.errors()
    geos, owned = window.placement
    r = np.hypot(*np.asarray(geos[1].centres(0)))[owned[1]]
    assert r.min() < errors["shock_radius"] < r.max()
    assert errors["rel_l1_rho"] <= 1.02 * box.errors()["rel_l1_rho"]
