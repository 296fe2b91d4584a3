"""Conservative repair of particles that the update left below the internal-energy floor (repair.py)."""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pgamr_jax import load_config, runner
from pgamr_jax.boundary import GridFields, interior
from pgamr_jax.hierarchy import CoarseFill, TwoLevel, block_axes
from pgamr_jax.physics import Params
from pgamr_jax.remeshing import PositiveRemesher
from pgamr_jax.remeshing.repair import FLOOR, REPAIR_RADIUS, _collide, internal_energy, repair_particles
from pgamr_jax.runner import build, run
from pgamr_jax.state import State
from pgamr_jax.step import Particles
from pgamr_jax.xla_options import compile_lowered


def _particles(shape, seed):
    """Admissible particles (mass, m u, m E) with mixed heavy and light masses, and an update that kicks some of
    the light ones (momentum without the energy that pays for it, as LeBlanc's light particles get)."""
    rng = np.random.default_rng(seed)
    d = len(shape)
    mass = np.where(rng.uniform(size=shape) < 0.3, 1e-3, rng.uniform(0.5, 2.0, shape))
    u = rng.normal(size=(d,) + shape)
    eps0 = mass * rng.uniform(0.5, 2.0, shape)
    mom0 = mass * u
    ener0 = eps0 + 0.5 * np.sum(mom0**2, axis=0) / mass
    light = mass < 0.01
    kick = np.where(light, 3.0, 0.0) * rng.normal(size=(d,) + shape)
    mom = mom0 + mass * kick
    return tuple(jnp.asarray(a) for a in (mass, mom0, ener0, mom, ener0.copy()))


@pytest.mark.parametrize("shape", [(48,), (20, 20)], ids=["1d", "2d"])
def test_repair_restores_the_floor_and_conserves(shape):
    """Kicked particles fall below the floor; after the repair every particle is at or above it, and total
    momentum and energy are unchanged to round-off (mass is never touched)."""
    mass, mom0, ener0, mom, ener = _particles(shape, 1)
    floor = FLOOR * np.asarray(internal_energy(mass, mom0, ener0))
    before = np.asarray(internal_energy(mass, mom, ener))
    assert np.sum(before < floor) >= 5  # the data really needs repairing
    mom1, ener1 = repair_particles(mass, mom0, ener0, mom, ener)
    after = np.asarray(internal_energy(mass, mom1, ener1))
    assert np.all(after >= floor * (1.0 - 1e-9))
    axes = tuple(range(1, 1 + len(shape)))
    np.testing.assert_allclose(np.sum(mom1, axis=axes), np.sum(mom, axis=axes), rtol=0, atol=1e-12)
    np.testing.assert_allclose(float(jnp.sum(ener1)), float(jnp.sum(ener)), rtol=1e-14)


@pytest.mark.parametrize("shape", [(48,), (20, 20)], ids=["1d", "2d"])
def test_inert_particles_take_no_part_in_the_repair(shape):
    """`inert` particles are neither held to the floor nor partners nor donors: with every particle below its
    floor inert the repair is the identity bit for bit; with half of the grid inert, the others' repaired
    values do not depend on the inert ones (structural zeros of the Jacobian), the inert keep their values bit
    for bit, the others end at their floor or above and the totals are kept; a mask with no inert particle is
    the repair without one."""
    mass, mom0, ener0, mom, ener = _particles(shape, 1)
    floor = FLOOR * np.asarray(internal_energy(mass, mom0, ener0))
    needy = np.asarray(internal_energy(mass, mom, ener)) < floor
    same = [
        np.array_equal(np.asarray(a), np.asarray(b))
        for a, b in zip(
            repair_particles(mass, mom0, ener0, mom, ener, inert=jnp.asarray(needy)), (mom, ener), strict=True
        )
    ]
    assert all(same)
    none = repair_particles(mass, mom0, ener0, mom, ener)
    unmasked = repair_particles(mass, mom0, ener0, mom, ener, inert=jnp.zeros(shape, bool))
    for a, b in zip(none, unmasked, strict=True):  # round-off: the mask changes XLA's fusion of the 2D sweeps
        np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=0, atol=1e-15 * float(jnp.max(jnp.abs(a))))
    half = np.indices(shape)[0] >= shape[0] // 2
    assert needy[half].any() and needy[~half].any()
    d = len(shape)

    def repaired(x):
        m1, e1 = repair_particles(mass, mom0, ener0, x[:d], x[d], inert=jnp.asarray(half))
        return jnp.concatenate([m1, e1[None]])

    x = jnp.concatenate([mom, ener[None]])
    out = repaired(x)
    jac = np.abs(np.asarray(jax.jit(jax.jacfwd(repaired))(x))).max(axis=(0, d + 1))
    assert np.all(jac[~half][:, half] == 0.0)
    assert np.array_equal(np.asarray(out)[:, half], np.asarray(x)[:, half])
    after = np.asarray(internal_energy(mass, out[:d], out[d]))
    assert np.all(after[~half] >= floor[~half] * (1.0 - 1e-9)) and np.any(after[half] < floor[half])
    axes = tuple(range(1, 1 + d))
    np.testing.assert_allclose(np.sum(out[:d], axis=axes), np.sum(mom, axis=axes), rtol=0, atol=1e-12)
    np.testing.assert_allclose(float(jnp.sum(out[d])), float(jnp.sum(ener)), rtol=1e-14)


def _ghost_depth(shape: tuple[int, ...], g: int) -> np.ndarray:
    """Per cell of the padded grid, how many cells it lies outside the interior (0 inside), along any axis."""
    depth = np.zeros(tuple(n + 2 * g for n in shape), int)
    for axis, n in enumerate(shape):
        index = np.arange(-g, n + g).reshape(tuple(-1 if b == axis else 1 for b in range(len(shape))))
        depth = np.maximum(depth, np.maximum(-index, index - (n - 1)))
    return depth


@pytest.mark.parametrize(
    ("preset", "overrides"),
    [
        ("noh_planar", ["grid.n=[16]", 'numerics.limiter="positive"']),
        ("noh_polar", ["grid.n=[8]", "grid.n_theta=8"]),
    ],
    ids=["radial1d", "polar2d"],
)
def test_the_cells_do_not_depend_on_the_inert_particles(preset, overrides, monkeypatch):
    """A level's inert particles (`LevelSolver.repair_inert`: the outer ghost layers whose rates read past the
    padded grid and whose remesh gives the cells nothing) are what the level's cells after the repair and the
    remesh do not depend on, from particles that the repair acts on, inert ones among them (structural zeros of
    the Jacobian); without the mask the repair carries them into the cells. The cells' dependence on the
    particles reaches no deeper than `received_depth` (a wall's mirror images and an inflow edge both)."""
    solver = build(load_config(preset, overrides)).solver
    g, shape, d = solver.ghost, solver.geometry.shape, solver.geometry.vector_dim
    depth = _ghost_depth(shape, g)
    kept = max(solver.received_depth, g - solver.operator_radius)
    inert = solver.repair_inert()
    assert kept < g and np.array_equal(inert, depth > kept)
    rng = np.random.default_rng(4)
    padded = depth.shape
    mass = jnp.asarray(rng.uniform(0.5, 2.0, padded))
    vol = solver.geometry.volumes(g)
    spacing = float(solver.geometry.length_scale(0).min())
    delta = jnp.asarray(0.45 * spacing * rng.uniform(-1.0, 1.0, (d,) + padded))
    mom0 = mass[None] * jnp.asarray(rng.normal(size=(d,) + padded))
    ener0 = 0.5 * jnp.sum(mom0**2, axis=0) / mass + mass * jnp.asarray(rng.uniform(0.5, 1.0, padded))
    mom = mom0 + mass[None] * jnp.asarray(2.0 * rng.normal(size=(d,) + padded))  # kicks without the energy
    x = jnp.concatenate([mom, ener0[None]])
    needy = np.asarray(internal_energy(mass, mom, ener0) < FLOOR * internal_energy(mass, mom0, ener0))
    assert needy[inert].any() and needy[depth == 0].any()

    def dependence():
        def received(x):
            y0 = Particles(delta, mom0, ener0, vol)
            repaired = solver._repaired(mass, y0, Particles(delta, x[:d], x[d], vol), 0)
            return interior(solver.remesh_particles(mass, repaired, with_volume=False)[0], g, 1)

        jac = np.abs(np.asarray(jax.jit(jax.jacfwd(received))(x)))
        return jac.reshape((-1, d + 1) + padded).max(axis=(0, 1))

    with_mask = dependence()
    assert np.all(with_mask[inert] == 0.0)
    assert np.all(with_mask[depth > solver.received_depth] == 0.0)
    monkeypatch.setattr(type(solver), "repair_inert", lambda self: None)
    assert np.max(dependence()[inert]) > 0.0


@pytest.mark.parametrize("shape", [(48,), (20, 20)], ids=["1d", "2d"])
def test_repair_is_the_identity_where_nothing_is_below_the_floor(shape):
    mass, mom0, ener0, _, _ = _particles(shape, 2)
    mom = mom0 * 1.01  # a small update: every particle stays far above 1 % of its internal energy
    mom1, ener1 = repair_particles(mass, mom0, ener0, mom, ener0)
    assert np.array_equal(np.asarray(mom1), np.asarray(mom)) and np.array_equal(np.asarray(ener1), np.asarray(ener0))


def test_collisions_heat_both_partners():
    """One collision pass lowers no particle's internal energy (each partner gains the kinetic energy of its
    motion relative to the pair's centre of mass), and lifts the poorer partner exactly to its floor."""
    mass, mom0, ener0, mom, ener = _particles((48,), 3)
    floor = FLOOR * internal_energy(mass, mom0, ener0)
    for parity in (0, 1):
        mom1, ener1 = _collide(mass, floor, mom, ener, 0, parity)
        before, after = internal_energy(mass, mom, ener), internal_energy(mass, mom1, ener1)
        assert float(jnp.min(after - before)) >= -1e-13
        mom, ener = mom1, ener1


def test_repair_is_galilean_invariant():
    """The same data in a frame moving at U gives the same internal energies, and momenta shifted by m U."""
    mass, mom0, ener0, mom, ener = _particles((48,), 4)
    shift_u = 3.7

    def boost(m, p, e):
        return p + m * shift_u, e + p[0] * shift_u + 0.5 * m * shift_u**2

    mom1, ener1 = repair_particles(mass, mom0, ener0, mom, ener)
    b0, b_e0 = boost(mass, mom0, ener0)
    b, b_e = boost(mass, mom, ener)
    mom2, ener2 = repair_particles(mass, b0, b_e0, b, b_e)
    np.testing.assert_allclose(np.asarray(mom2), np.asarray(mom1 + mass * shift_u), atol=1e-12)
    np.testing.assert_allclose(
        np.asarray(internal_energy(mass, mom2, ener2)), np.asarray(internal_energy(mass, mom1, ener1)), atol=1e-11
    )


def test_repair_is_symmetric_about_the_diagonal():
    mass, mom0, ener0, mom, ener = _particles((20, 20), 5)
    sym = (mass + mass.T) / 2
    m0, e0 = (mom0 + jnp.flip(mom0, 0).transpose(0, 2, 1)) / 2, (ener0 + ener0.T) / 2
    m1 = (mom + jnp.flip(mom, 0).transpose(0, 2, 1)) / 2
    out_mom, out_e = repair_particles(sym, m0, e0, m1, e0)
    np.testing.assert_allclose(np.asarray(out_e), np.asarray(out_e.T), rtol=1e-13)
    np.testing.assert_allclose(np.asarray(out_mom[0]), np.asarray(out_mom[1].T), rtol=1e-13, atol=1e-14)


def test_gradient_through_an_active_repair_matches_finite_differences():
    """d/ds of a weighted sum of the repaired internal energies, with the kick scaled by s, where the repair
    acts: jax.grad against central differences (the active set does not change within +- h)."""
    mass, mom0, ener0, mom, ener = _particles((48,), 6)
    w = jnp.linspace(0.5, 1.5, 48)

    def f(s):
        m1, e1 = repair_particles(mass, mom0, ener0, mom0 + s * (mom - mom0), ener)
        return jnp.sum(w * internal_energy(mass, m1, e1)) + jnp.sum(w * m1[0])

    s, h = 1.0, 1e-6
    fd = (f(s + h) - f(s - h)) / (2 * h)
    assert abs(float(jax.grad(f)(s)) - float(fd)) <= 1e-6 * abs(float(fd))


@pytest.mark.parametrize(
    ("preset", "overrides"),
    [
        ("leblanc", ['numerics.limiter="bounded"']),
        ("noh_planar", ['numerics.limiter="positive"', "time.dt=5e-4"]),
    ],
    ids=["leblanc", "noh_planar_dt5e-4"],
)
def test_runs_that_need_the_repair(preset, overrides, monkeypatch):
    """Without the repair LeBlanc (N = 400, cfl 0.4) stops at step 1 (a particle volume <= 0: the light particle
    next to the heavy gas is kicked to u = 40) and planar Noh at dt = 5e-4 stops at step 1 (p < 0 in the cold
    gas at the wall); with it both reach t_end: measured L1(rho) 2.21e-3 (LeBlanc) and relative L1 4.88e-3
    (Noh, the same as 5.00e-3 at dt = 1e-4)."""
    cfg = load_config(preset, overrides)
    done = run(cfg)
    assert done.failure is None and done.time == cfg.time.t_end
    errs = done.errors()
    if preset == "leblanc":
        assert errs["l1_rho"] < 2.5e-3
    else:
        assert errs["rel_l1_rho"] < 6e-3
    with_repair = runner.remesher_for  # build() looks it up in runner/problem.py
    monkeypatch.setattr(
        runner.problem, "remesher_for", lambda c, g: dataclasses.replace(with_repair(c, g), repair_particles=False)
    )
    assert run(cfg).failure is not None


def _two_leblanc_steps(limiter):
    """A weighted pressure after two LeBlanc steps (N = 100, cfl 0.4 of the initial state) as a function of
    c_q; the repair acts in both (without it the state goes unphysical at step 1)."""
    problem = build(load_config("leblanc", ["grid.n=[100]", f'numerics.limiter="{limiter}"']))
    solver, state = problem.solver, problem.initial
    dt = 0.4 * float(solver.stable_dt(problem.params, state))
    x = np.asarray(solver.geometry.centres(0))[0]
    w = jnp.asarray(np.exp(-(((x - 4.5) / 0.9) ** 2)))

    @jax.jit
    def f(c_q):
        params = eqx.tree_at(lambda p: p.c_q, problem.params, c_q)
        s = state
        for i in range(2):
            s, _ = solver.step(params, s, i * dt, dt)
        return jnp.sum(w * s.pressure(params))

    return f


def test_gradient_through_steps_with_the_repair_matches_finite_differences():
    """The positive limiter: jax.grad through two steps of remeshing, flux correction and repair agrees with central
    differences (measured 5e-10 relative)."""
    f = _two_leblanc_steps("positive")
    h = 1e-5
    fd = (float(f(1.0 + h)) - float(f(1.0 - h))) / (2 * h)
    assert abs(float(jax.grad(f)(1.0)) - fd) <= 1e-6 * abs(fd)


def test_gradient_through_the_bounded_remesh_is_finite_and_near_central_differences():
    """The local bounds make discrete choices that round-off can flip differently in the compiled forward and
    gradient programs (a stage density 33 % apart between eager and compiled evaluation, measured), so their
    gradients are those of a nearby branch: here 0.9 % (bounded_mapped) and 1.9 % (bounded) off central
    differences, up to 30 % with the hat base alone (measured). They are finite: the flux correction's quotients
    gave NaN gradients before they divided by where(used, x, 1). And within 5 % of central differences, which
    still catches a wrong sign, a dropped term or a gradient cut off at the limiter."""
    f = _two_leblanc_steps("bounded_mapped")
    grad = float(jax.grad(f)(1.0))
    assert np.isfinite(grad)
    h = 1e-5
    fd = (float(f(1.0 + h)) - float(f(1.0 - h))) / (2 * h)
    assert abs(grad - fd) <= 0.05 * abs(fd)


def _slow_warm_particles(n: int, seed: int):
    """Particles of random mass and internal energy (1 to 2) in slow flow: (rng, m, u, eps, m u, m E) at the start
    of a step, for a repair test to push some below the floor."""
    rng = np.random.default_rng(seed)
    mass = jnp.asarray(1.0 + rng.random(n))
    u0 = jnp.asarray(0.3 * (rng.random((1, n)) - 0.5))
    eps0 = jnp.asarray(1.0 + rng.random(n))
    return rng, mass, u0, eps0, mass * u0, mass * (eps0 + 0.5 * u0[0] ** 2)


def test_repair_dependence_stays_within_its_radius():
    """The repaired particles depend on the updated ones within REPAIR_RADIUS cells (the count that
    `LevelSolver.step_radius`, and so zone 2, adds per remesh), at a state where collisions and donation both act
    around two deficits three cells apart. Measured reach: 6 of the 8 of the structural count."""
    n = 40
    rng, mass, u0, eps0, mom0, ener0 = _slow_warm_particles(n, 7)
    k = int(rng.integers(15, 25))
    u = u0.at[0, k].add(2.0 * rng.normal()).at[0, k + 1].add(rng.normal())
    eps = eps0.at[k].set(-rng.random()).at[k + 1].set(1e-3 * rng.random()).at[k - 3].set(-0.3)
    mom, ener = mass * u, mass * (eps + 0.5 * u[0] ** 2)

    def repaired(x):
        m1, e1 = repair_particles(mass, mom0, ener0, x[0][None], x[1])
        return jnp.stack([m1[0], e1])

    jac = np.abs(np.asarray(jax.jit(jax.jacfwd(repaired))(jnp.stack([mom[0], ener])))).max(axis=(0, 2))
    dist = np.abs(np.arange(n)[:, None] - np.arange(n)[None, :])
    assert REPAIR_RADIUS == 8
    assert np.all(jac[dist > REPAIR_RADIUS] == 0.0)
    assert np.max(jac[dist == 6]) > 0.0


def _positive_solver(n: int):
    return build(load_config("entropy_wave", [f"grid.n=[{n}]", 'numerics.limiter="positive"'])).solver


def _repair_params() -> Params:
    """Viscosity and heat flux on, so that every operator of the step has its full radius."""
    return Params.make(1.4, 1.0, 0.5, 0.5, 2.0, dtype=jnp.float64)


def _state_the_repair_acts_on(params: Params, n: int, seed: int) -> State:
    """A third of the particles light (rho = 1e-3) and a third nearly cold (p = 1e-6) among heavy hot ones, in
    slow flow: the update leaves some below the internal-energy floor, and the repair acts."""
    rng = np.random.default_rng(seed)
    rho = np.where(rng.random(n) < 0.3, 1e-3, 1.0 + rng.random(n))
    u = 0.5 * (rng.random((1, n)) - 0.5)
    p = np.where(rng.random(n) < 0.3, 1e-6, 0.1 + 10.0 * rng.random(n))
    return State.from_primitives(params, jnp.asarray(rho), jnp.asarray(u), jnp.asarray(p))


@pytest.fixture(scope="module")
def positive_step_dependence():
    """The positive remesher's solver (RK2, periodic, 80 cells), and the largest |d(new) / d(old)| of one step per
    (output cell, input cell) with their periodic distance, at a state where the repair acts."""
    n = 80
    solver, params = _positive_solver(n), _repair_params()
    s0 = _state_the_repair_acts_on(params, n, 1)
    dt = 0.9 * float(solver.stable_dt(params, s0))

    def step(x):
        new = solver.step(params, State(x[0], x[1:2], x[2]), 0.0, dt)[0]
        return jnp.stack([new.rho, new.mom[0], new.ener])

    x0 = jnp.stack([s0.rho, s0.mom[0], s0.ener])
    jac = compile_lowered(jax.jit(jax.jacfwd(step)).lower(x0))(x0)
    jac = np.abs(np.asarray(jac)).max(axis=(0, 2))
    i = np.arange(n)
    dist = np.minimum(np.abs(i[:, None] - i[None, :]), n - np.abs(i[:, None] - i[None, :]))
    return solver, jac, dist


def test_positive_step_dependence_stays_within_the_step_radius(positive_step_dependence):
    """One step with the positive remesher (one level, the repair whole) depends on old values no farther than
    `step_radius`: the structural zeros of the Jacobian beyond it."""
    solver, jac, dist = positive_step_dependence
    assert solver.step_radius == 28
    assert np.all(np.isfinite(jac))
    assert np.all(jac[dist > solver.step_radius] == 0.0)


def test_step_radius_counts_the_repair(positive_step_dependence):
    """The repair widens the step's dependence: the measured reach of one step exceeds the radius the same
    step would have without the repair, so `step_radius` must count REPAIR_RADIUS per remesh (RK2 has two: stage
    2 and the end) to bound it; and it does bound it (previous test)."""
    solver, jac, dist = positive_step_dependence
    assert solver.remesher.repair_radius == REPAIR_RADIUS
    plain = eqx.tree_at(lambda s: s.remesher, solver, PositiveRemesher(repair_particles=False))
    reach = int(dist[jac > 0.0].max())
    assert plain.step_radius < reach <= solver.step_radius
    assert solver.step_radius == plain.step_radius + 2 * REPAIR_RADIUS


def _depth_seen_from_the_ghosts(two: TwoLevel, fine_solver, seed: int) -> tuple[int, np.ndarray]:
    """The deepest fine cell (cells from the block's edge) whose state after one sub-step of `fine_solver` depends
    on the ghost layers, and the mask of those cells (some must be), from a state where the repair acts."""
    params, n = _repair_params(), two.fine.geometry.shape[0]
    fine = _state_the_repair_acts_on(params, n, seed)
    ghosts = two.prolongate(params, _state_the_repair_acts_on(params, two.coarse.geometry.shape[0], seed + 1), 0.0)
    dt = 0.9 * float(two.fine.stable_dt(params, fine))

    def fine_after(data: GridFields):
        fill = CoarseFill(data, data, jnp.zeros(()), jnp.ones(()))
        solver = eqx.tree_at(lambda s: s.boundaries, fine_solver, ((fill, fill),))
        new = solver.step(params, fine, 0.0, dt)[0]
        return jnp.stack([new.rho, new.mom[0], new.ener])

    jac = compile_lowered(jax.jit(jax.jacfwd(fine_after)).lower(ghosts))(ghosts)
    seen = np.zeros(n, bool)
    for j in jax.tree.leaves(jac):  # (quantity, fine cell, *ghost-data shape)
        j = np.abs(np.asarray(j))
        seen |= j.reshape(j.shape[0], n, -1).max(axis=(0, 2)) > 0.0
    depth = np.minimum(np.arange(n), n - 1 - np.arange(n))
    assert seen.any()
    return int(depth[seen].max()), seen


def test_positive_zone1_does_not_see_the_ghosts_because_the_repair_is_split():
    """A fine block (ratio 2) with the positive remesher, from states where the repair acts: after one fine
    sub-step the cells that depend on the ghost layers (the coarse level's prolonged data) all lie in the derived
    zone 2 (12 cells), which has no room for the repair's radius, so zone 1 sees block data only. With the repair
    whole (not split at the ghosts' front) the ghosts reach deeper than zone 2: the split is load-bearing.
    Measured at these states: 11 and 10 cells split, 13 and 15 whole."""
    coarse = _positive_solver(80)
    two = TwoLevel.build(coarse, block_axes(coarse.geometry, (0.25, 0.75), 2))
    whole = dataclasses.replace(two.fine, open_sides=())
    assert two.zone2_width == two.fine.step_radius == whole.step_radius - 2 * REPAIR_RADIUS == 12
    for seed in (2, 5):
        depth, seen = _depth_seen_from_the_ghosts(two, two.fine, seed)
        assert depth < two.zone2_width
        assert np.all(np.asarray(two.zone2)[seen])
        assert _depth_seen_from_the_ghosts(two, whole, seed)[0] >= two.zone2_width


def test_split_repair_keeps_each_group_to_itself():
    """The repair with groups: each group's result depends on its own particles only (the Jacobian across the
    split is structurally zero), it conserves momentum and energy, and without a deficit it is the identity, as
    the whole repair."""
    n = 40
    rng, mass, u0, eps0, mom0, ener0 = _slow_warm_particles(n, 11)
    u = u0.at[0, 19].add(1.5).at[0, 20].add(-1.0)
    eps = eps0.at[19].set(-0.4).at[20].set(-0.2).at[22].set(-0.3)
    mom, ener = mass * u, mass * (eps + 0.5 * u[0] ** 2)
    groups = jnp.arange(n) >= 20

    def repaired(x, groups):
        m1, e1 = repair_particles(mass, mom0, ener0, x[0][None], x[1], groups)
        return jnp.stack([m1[0], e1])

    x = jnp.stack([mom[0], ener])
    jac = np.abs(np.asarray(jax.jit(jax.jacfwd(repaired))(x, groups))).max(axis=(0, 2))
    g = np.asarray(groups)
    assert np.all(jac[g][:, ~g] == 0.0) and np.all(jac[~g][:, g] == 0.0)
    out = repaired(x, groups)
    assert not np.allclose(out, x)  # the repair acted on both sides
    assert abs(float(jnp.sum(out[0]) - jnp.sum(x[0]))) < 1e-14
    assert abs(float(jnp.sum(out[1]) - jnp.sum(x[1]))) < 1e-14 * float(jnp.sum(x[1]))
    kept = jnp.stack([mom0[0], ener0])
    assert np.array_equal(np.asarray(repaired(kept, groups)), np.asarray(kept))


def test_repair_is_bitwise_symmetric_about_the_diagonal():
    """A state symmetric under transpose (x <-> y, momentum components swapped) stays so bit for bit through the
    repair evaluated op by op (`disable_jit`: the sweeps are loops, whose bodies XLA would otherwise compile and
    fuse differently along x and y): collisions average the x-first and y-first orders, and the donation's window
    sums are symmetric."""
    from pgamr_jax.remeshing.repair import _repair

    mass, mom0, ener0, mom, ener = _particles((20, 20), 1)
    mass, ener0, ener = (0.5 * (a + a.T) for a in (mass, ener0, ener))
    mom0, mom = (jnp.stack([0.5 * (m[0] + m[1].T), 0.5 * (m[0] + m[1].T).T]) for m in (mom0, mom))
    floor = FLOOR * jnp.maximum(internal_energy(mass, mom0, ener0), 0.0)
    with jax.disable_jit():
        mom1, ener1 = _repair(mass, floor, mom, ener, None)
    assert float(jnp.max(jnp.abs(ener1 - ener))) > 1e-3  # the repair acts
    assert jnp.array_equal(ener1, ener1.T) and jnp.array_equal(mom1[0], mom1[1].T)
