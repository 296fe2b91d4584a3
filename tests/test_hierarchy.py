"""The two-level hierarchy: derived zone widths, exchange operators, agreement with the uniform fine run."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pgamr_jax import metrics
from pgamr_jax.boundary import GridFields
from pgamr_jax.config import ConfigError, load_config
from pgamr_jax.driver import TimeControl, simulate
from pgamr_jax.hierarchy import CoarseFill, Levels, TwoLevel, block_axes
from pgamr_jax.physics import Params
from pgamr_jax.remeshing.repair import REPAIR_RADIUS
from pgamr_jax.runner import build, run
from pgamr_jax.state import State

# A state with strong pressure contrasts between neighbouring cells and slow flow: particles' velocities reverse
# within a step, which is what the worst case of the dependence count needs (measured: with p in [1, 2] and
# |u| < 0.3 the one-step dependence reaches 9 cells of the 10).
CONTRAST = {"u": 0.02, "p_lo": 0.1, "p_span": 10.0}


def _random_state(params: Params, geometry, seed: int) -> State:
    rng = np.random.default_rng(seed)
    shape = geometry.shape
    rho = 1.0 + rng.random(shape)
    u = CONTRAST["u"] * (rng.random((geometry.vector_dim,) + shape) - 0.5)
    p = CONTRAST["p_lo"] + CONTRAST["p_span"] * rng.random(shape)
    return State.from_primitives(params, jnp.asarray(rho), jnp.asarray(u), jnp.asarray(p))


def _params() -> Params:
    """Viscosity and heat flux on, so that every operator of the step has its full radius. g1 and g2 are small
    enough that at these states' sound speeds (up to 3.8) and dt = 0.4 h the heat flux stays under its stability
    cap (`physics.capped_conductivity`): a capped conductivity no longer depends on c and div u, and zone 2's
    last cells would not be seen to couple."""
    return Params.make(1.4, 1.0, 0.5, 0.1, 0.4, dtype=jnp.float64)


def _periodic_1d(n: int, kernel: str = "mp4", rk: str = "rk2", limiter: str = "none"):
    overrides = [f"grid.n=[{n}]", f'numerics.kernel="{kernel}"', f'numerics.rk="{rk}"', f'numerics.limiter="{limiter}"']
    return build(load_config("entropy_wave", overrides))


@pytest.mark.parametrize("kernel, rk, radius, attained", [("mp4", "rk2", 10, 10), ("mp4", "rk4", 22, 21)])
def test_step_radius_is_the_one_step_dependence(kernel, rk, radius, attained):
    """The derived radius is METHOD-NOTES' hand count (10 cells for RK2 + M'4), it bounds the Jacobian of one
    step, and it is attained at a state with velocity reversals (RK2; RK4's last cell needs reversals at two
    stages, and this state reaches 21 of 22): it is not padded."""
    problem = _periodic_1d(64, kernel, rk)
    solver, params = problem.solver, _params()
    assert solver.step_radius == radius
    s0 = _random_state(params, solver.geometry, 1)
    dt = 0.4 / 64

    def step(x):
        new = solver.step(params, State(x[0], x[1:2], x[2]), 0.0, dt)[0]
        return jnp.stack([new.rho, new.mom[0], new.ener])

    jac = np.abs(np.asarray(jax.jit(jax.jacfwd(step))(jnp.stack([s0.rho, s0.mom[0], s0.ener])))).max(axis=(0, 2))
    i = np.arange(64)
    dist = np.minimum(np.abs(i[:, None] - i[None, :]), 64 - np.abs(i[:, None] - i[None, :]))
    assert np.all(jac[dist > radius] == 0.0)
    assert np.max(jac[dist == attained]) > 0.0


def _two_level_1d(zone2_width=None, ghosts_from_coarse=True, ratio=2, limiter="none", n=48):
    problem = _periodic_1d(n, limiter=limiter)
    axes = block_axes(problem.solver.geometry, (0.25, 0.75), ratio)
    return TwoLevel.build(problem.solver, axes, zone2_width=zone2_width, ghosts_from_coarse=ghosts_from_coarse)


def _zone1_jacobian_on_ghosts(two: TwoLevel) -> float:
    """Largest |d(fine zone 1 after one sub-step) / d(fine ghost data)|, at a block state with strong contrasts
    (whatever zone 2 holds: the claim is that zone 1 sees block data only)."""
    params = _params()
    fine = _random_state(params, two.fine.geometry, 3)
    ghosts = two.prolongate(params, _random_state(params, two.coarse.geometry, 4), 0.0)
    zone1 = ~np.asarray(two.zone2)
    dt = 0.4 * two.fine.geometry.spacing[0]

    def zone1_after(data: GridFields):
        fill = CoarseFill(data, data, jnp.zeros(()), jnp.ones(()))
        solver = eqx.tree_at(lambda s: s.boundaries, two.fine, ((fill, fill),))
        new = solver.step(params, fine, 0.0, dt)[0]
        return jnp.stack([new.rho, new.mom[0], new.ener])[:, zone1]

    jac = jax.jit(jax.jacfwd(zone1_after))(ghosts)
    return max(float(np.max(np.abs(np.asarray(j)))) for j in (jac.rho, jac.mom, jac.ener))


def test_zone2_width_is_load_bearing():
    """With the derived zone 2, fine zone 1 after a sub-step does not depend on the fine ghost layers at all
    (structurally zero derivative); with a narrower zone 2 it does, and more the narrower it is.

    Measured at this state: zone 2 of 9 and 8 cells still shows no coupling (the last cells of the bound need a
    particle whose velocity reverses within the step at a particular place, which the single-level test above
    produces but this block edge does not); 7 cells couple at 8e-13, 6 cells at 3e-10."""
    derived = _two_level_1d()
    assert derived.zone2_width == derived.fine.step_radius == 10
    assert _zone1_jacobian_on_ghosts(derived) == 0.0
    w = derived.zone2_width
    leak7, leak6 = (_zone1_jacobian_on_ghosts(_two_level_1d(zone2_width=w - k)) for k in (3, 4))
    assert 1e-13 < leak7 < leak6


def test_zone2_width_with_the_repairing_remesher():
    """With the positive remesher (flux limiter and particle repair) the derived zone 2 is 12 fine cells: 10 for
    RK2 + M'4 and one per remesh (two) for the limiter. The repair adds nothing: on the fine level it is split at
    the front of the ghosts' influence (`LevelSolver.repair_groups`), so its radius (REPAIR_RADIUS = 8 per remesh
    on one level) stays out of zone 2. Fine zone 1 after a sub-step does not depend on the fine ghosts at that
    width; at 6 cells it does. That the split is what keeps the repair out is shown where the repair acts, in
    tests/remeshing/test_repair.py."""
    derived = _two_level_1d(limiter="positive", n=96)
    assert derived.fine.remesher.repair_radius == REPAIR_RADIUS == 8
    assert derived.zone2_width == derived.fine.step_radius == 12
    assert derived.coarse.step_radius == 12 + 2 * REPAIR_RADIUS
    assert _zone1_jacobian_on_ghosts(derived) == 0.0
    assert _zone1_jacobian_on_ghosts(_two_level_1d(zone2_width=6, limiter="positive", n=96)) > 1e-13


def _composite_totals(two: TwoLevel, levels: Levels) -> np.ndarray:
    """Mass, momentum and energy of the composite solution (coarse cells outside the restricted set, fine cells
    inside it)."""
    out = []
    for solver, st, own in ((two.coarse, levels.coarse, two.coarse_owned), (two.fine, levels.fine, two.fine_owned)):
        vol = np.asarray(solver.geometry.volumes(0))
        ext = np.concatenate([np.asarray(st.rho)[None], np.asarray(st.mom), np.asarray(st.ener)[None]]) * vol
        out.append(ext[:, np.asarray(own)].sum(axis=1))
    return out[0] + out[1]


def _pulse(params: Params, geometry) -> State:
    """A strong pressure pulse inside the block: its waves cross both interfaces within a few steps."""
    x = np.asarray(geometry.centres(0))
    r2 = sum((c - 0.5 * (0.25 + 0.75 if geometry.ndim == 1 else 0.0)) ** 2 for c in x)
    width = 0.05 if geometry.ndim == 1 else 1.0
    rho = 1.0 + 0.0 * r2
    p = 1.0 + 4.0 * np.exp(-r2 / width**2)
    u = np.zeros((geometry.vector_dim,) + rho.shape)
    return State.from_primitives(params, jnp.asarray(rho), jnp.asarray(u), jnp.asarray(p))


@pytest.mark.parametrize("conservative", [True, False], ids=["reflux", "no_reflux"])
def test_two_level_run_conserves_in_a_periodic_box(conservative):
    """A periodic 1D box (zero boundary budget) with a block (ratio 2) and a pressure pulse whose waves cross the
    interfaces: with the flux correction the composite mass, momentum and energy are constant to round-off; without
    it they drift by the levels' differing interface fluxes, orders of magnitude more."""
    problem = _periodic_1d(48)
    axes = block_axes(problem.solver.geometry, (0.25, 0.75), 2)
    two = TwoLevel.build(problem.solver, axes, conservative=conservative)
    params = problem.params
    levels = two.initial(lambda g: _pulse(params, g))
    carry, _ = simulate(two, params, levels, TimeControl(t_end=0.1, cfl=0.4))
    assert bool(carry.status.ok) and int(carry.step) > 10
    before, after = _composite_totals(two, levels), _composite_totals(two, carry.state)
    scale = np.array([before[0], before[0], before[2]])  # momentum starts at zero: measured against the mass
    drift = np.abs(after - before) / scale
    if conservative:
        assert np.all(drift < 1e-13), drift
    else:
        assert drift[0] > 1e-6 and drift[2] > 1e-6, drift


def _sod_two_level(extent, ratio, ghosts_from_coarse=True, t_end=0.2):
    problem = build(load_config("sod", ["grid.n=[100]"]))
    two = TwoLevel.build(
        problem.solver, block_axes(problem.solver.geometry, extent, ratio), ghosts_from_coarse=ghosts_from_coarse
    )
    levels = two.initial(lambda g: problem.scene.initial(g, problem.params))
    carry, _ = simulate(two, problem.params, levels, TimeControl(t_end=t_end, cfl=0.4))
    assert bool(carry.status.ok)
    return problem, two, carry.state


def test_zone1_ignores_fine_ghosts_over_a_run():
    """Over a whole Sod run whose waves cross both block edges, the coarse level and fine zone 1 are bit for bit
    the same whether the fine ghosts come from the coarse level or are extrapolated (zero gradient)."""
    _, two, a = _sod_two_level((0.4, 0.62), 4, True, t_end=0.1)
    _, _, b = _sod_two_level((0.4, 0.62), 4, False, t_end=0.1)
    zone1 = ~np.asarray(two.zone2)
    np.testing.assert_array_equal(np.asarray(a.coarse.rho), np.asarray(b.coarse.rho))
    np.testing.assert_array_equal(np.asarray(a.fine.ener)[zone1], np.asarray(b.fine.ener)[zone1])


def _composite_l1(problem, two: TwoLevel, levels: Levels, t: float) -> float:
    parts = []
    for solver, st, own in ((two.coarse, levels.coarse, two.coarse_owned), (two.fine, levels.fine, two.fine_owned)):
        exact = problem.scene.exact(solver.geometry, t, 1.4)[0]
        vol = np.asarray(solver.geometry.volumes(0))
        parts.append(np.sum((vol * np.abs(np.asarray(st.rho) - exact))[np.asarray(own)]))
    return float(sum(parts))  # the domain has length 1


def test_sod_two_level_matches_uniform_fine():
    """A fine block (ratio 4) over the waves of Sod: composite L1(rho) within 10 % of the uniform fine run
    (measured ratio 0.954: the coarse level alone is 3.6x worse)."""
    problem, two, levels = _sod_two_level((0.2, 0.95), 4)
    two_l1 = _composite_l1(problem, two, levels, 0.2)
    fine = build(load_config("sod", ["grid.n=[400]"]))
    carry, _ = simulate(fine.solver, fine.params, fine.initial, TimeControl(t_end=0.2, cfl=0.4))
    exact = fine.scene.exact(fine.solver.geometry, 0.2, 1.4)[0]
    uniform_l1 = metrics.l1(np.asarray(carry.state.rho), exact, np.asarray(fine.solver.geometry.volumes(0)))
    assert two_l1 <= 1.10 * uniform_l1
    coarse = build(load_config("sod", ["grid.n=[100]"]))
    carry, _ = simulate(coarse.solver, coarse.params, coarse.initial, TimeControl(t_end=0.2, cfl=0.4))
    exact = coarse.scene.exact(coarse.solver.geometry, 0.2, 1.4)[0]
    assert two_l1 < 0.5 * metrics.l1(np.asarray(carry.state.rho), exact, np.asarray(coarse.solver.geometry.volumes(0)))


def test_transfers_are_exact_for_quadratics_and_restriction_conserves():
    """Prolongation interpolates quadratics exactly; restriction (M'4 remeshing of fine particles at ratio 8)
    reproduces quadratics at the coarse centres, and each fine particle's weights sum to one over the coarse
    nodes (conservative)."""
    problem = build(load_config("sod", ["grid.n=[40]"]))
    two = TwoLevel.build(problem.solver, block_axes(problem.solver.geometry, (0.25, 0.75), 8))
    ax = two.axes[0]
    gc, gf = two.coarse.ghost, two.fine.ghost
    xc = np.arange(-gc, ax.n_coarse + gc, dtype=float)
    q = lambda x: 0.3 + 0.7 * x - 0.05 * x**2  # noqa: E731
    np.testing.assert_allclose(np.asarray(two.prolong[0]) @ q(xc), q(ax.coarse_position(gf)), rtol=0, atol=1e-12)
    from pgamr_jax.hierarchy import restriction_ghost

    xf = ax.coarse_position(restriction_ghost(two.axes))
    w = np.asarray(two.restrict[0])
    nodes = np.arange(ax.start, ax.start + ax.count, dtype=float)
    np.testing.assert_allclose(w @ q(xf) / ax.ratio, q(nodes), rtol=0, atol=1e-12)
    inner = (xf > ax.start + 1.5) & (xf < ax.start + ax.count - 2.5)  # particles whose stencil is all in the block
    np.testing.assert_allclose(w.sum(axis=0)[inner], 1.0, rtol=0, atol=1e-14)


def test_free_stream_two_level_2d():
    """A uniform translating state stays uniform on both levels (2D, block inside a periodic box) to 1e-12."""
    cfg = load_config(
        "isentropic_vortex",
        [
            "scene.beta=0.0",
            "grid.n=[32, 32]",
            "time.t_end=1.0",
            "refinement.ratio=2",
            "refinement.extent=[-2.5, 2.5, -1.25, 3.75]",
        ],
    )
    result = run(cfg)
    assert result.failure is None and result.steps > 20
    for st in result.states:
        assert np.max(np.abs(np.asarray(st.rho) - 1.0)) < 1e-12
        assert np.max(np.abs(np.asarray(st.velocity()) - 1.0)) < 1e-12


def test_refinement_config_errors_name_the_key():
    with pytest.raises(ConfigError, match="refinement.extent"):
        load_config("sod", ["refinement.ratio=4", "refinement.extent=[0.5, 1.5]"])
    with pytest.raises(ConfigError, match="refinement.extent"):
        load_config("sod", ["refinement.ratio=4", "refinement.extent=[0.503, 0.9]"])  # not on a coarse face
    with pytest.raises(ConfigError, match="refinement.extent"):
        load_config("noh_paper", ["refinement.extent=[0.2, 0.4]"])
    with pytest.raises(ValueError, match="too small"):
        build(load_config("sod", ["grid.n=[100]", "refinement.ratio=2", "refinement.extent=[0.4, 0.5]"]))


def test_flux_correction_is_refused_off_a_1d_cartesian_block():
    """The correction is the interface flux on a 1D Cartesian block only (module docstring): elsewhere it is
    refused with a one-line error rather than silently putting transverse fluxes at the interface."""
    two = build(load_config("noh_paper", ["grid.n=[20]", "grid.n_theta=8"])).solver
    with pytest.raises(ValueError, match="1D Cartesian block only"):
        TwoLevel.build(two.coarse, two.axes, conservative=True)


def _sod_block(ratio: int = 4):
    problem = build(load_config("sod", ["grid.n=[40]"]))
    return problem, TwoLevel.build(problem.solver, block_axes(problem.solver.geometry, (0.25, 0.75), ratio))


def test_prolongation_next_to_a_shock_in_cold_gas_stays_admissible():
    """Hot dense gas at rest against cold gas (p = 1e-6): M'4's negative lobes alone make rho e < 0 on the cold
    side of the fine grid (zone 2 and the ghosts read this). The blend toward the B-spline keeps rho and rho e > 0
    everywhere, and away from the jump it is M'4's prolongation to the bit."""
    problem, two = _sod_block()
    params = problem.params
    n = two.coarse.geometry.shape[0]
    hot = np.arange(n) < n // 2
    state = State.from_primitives(
        params,
        jnp.asarray(np.where(hot, 4.0, 1.0)),
        jnp.zeros((1, n)),
        jnp.asarray(np.where(hot, 1.0, 1e-6)),
    )

    def internal(f):
        return np.asarray(f.ener - 0.5 * f.mom[0] ** 2 / f.rho)

    sharp_only = eqx.tree_at(lambda t: t.prolong_positive, two, two.prolong)
    sharp, blended = sharp_only.prolongate(params, state, 0.0), two.prolongate(params, state, 0.0)
    assert internal(sharp).min() < 0.0
    assert np.asarray(blended.rho).min() > 0.0 and internal(blended).min() > 0.0
    ax = two.axes[0]
    x = ax.coarse_position(two.fine.ghost)  # fine centres in coarse cell units
    far = np.abs(x - n // 2) > 3.0
    assert far.sum() > 10
    for a, b in ((sharp.rho, blended.rho), (sharp.ener, blended.ener)):
        assert np.array_equal(np.asarray(a)[far], np.asarray(b)[far])


def test_the_guard_reads_the_fine_zone_1_only():
    """What a sub-step leaves in the fine zone 2 is overwritten before it is read: a negative density there stops
    nothing, one in zone 1 stops the run (and without the mask the zone-2 cell would)."""
    from pgamr_jax.driver import _first_bad
    from pgamr_jax.step import StepInfo

    problem, two = _sod_block()
    params = problem.params
    coarse = problem.initial
    nf = two.fine.geometry.shape[0]
    fine = State.from_primitives(params, jnp.ones(nf), jnp.zeros((1, nf)), jnp.ones(nf))
    zone2 = np.asarray(two.zone2)
    info = StepInfo(jnp.asarray(0.0), jnp.asarray(1.0))

    def poisoned(cell):
        return Levels(coarse, State(fine.rho.at[cell].set(-1.0), fine.mom, fine.ener))

    in_zone2, in_zone1 = int(np.flatnonzero(zone2)[0]), int(np.flatnonzero(~zone2)[0])
    levels = poisoned(in_zone2)
    assert int(_first_bad(levels, params, info, two.guarded(levels))[0]) == 0
    assert int(_first_bad(levels, params, info)[0]) == 2
    levels = poisoned(in_zone1)
    code, level, cell = _first_bad(levels, params, info, two.guarded(levels))
    assert (int(code), int(level), int(cell)) == (2, 1, in_zone1)


def test_a_blast_runs_through_a_static_block_in_cold_gas():
    """The planar blast (p0 = 1e-5 ahead of the shock) on coarse 1/100 with a block r < 0.6 at ratio 2. Before the
    admissible prolongation it stopped at t = 0.91 with p < 0 in the fine level (M'4's negative lobes at the coarse
    shock in the cold gas of zone 2), and without the blend it still does (t = 0.93, in zone 1). Its L1(rho) over
    r < 1.25 r_s, measured 0.087, lies between the uniform coarse (0.119) and fine (0.054) grids' figures."""
    cfg = load_config("sedov_planar", ["grid.n=[100]", "refinement.ratio=2", "refinement.extent=[0.6]"])
    result = run(cfg)
    assert result.failure is None and result.time == pytest.approx(1.0)
    assert 0.054 < result.errors()["l1_rho_shocked"] < 0.1
