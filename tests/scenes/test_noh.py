"""Mapped geometries and Noh: exact solution, free-stream preservation at rest, the radial Noh run."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pgamr_jax.boundary import AxisFold, Outflow, Periodic, Reflect
from pgamr_jax.config import load_config
from pgamr_jax.driver import TimeControl, simulate
from pgamr_jax.exact import noh_jump, noh_solution
from pgamr_jax.geometry import Polar, Radial
from pgamr_jax.physics import Params
from pgamr_jax.remeshing import EXCHANGE, CubicBSpline, KernelRemesher, LinearHat, MPrime4, PositiveRemesher
from pgamr_jax.rk import MIDPOINT
from pgamr_jax.runner import build, run
from pgamr_jax.state import State
from pgamr_jax.step import LevelSolver


@pytest.mark.parametrize("k, rho, p", [(1, 4.0, 4.0 / 3.0), (2, 16.0, 16.0 / 3.0), (3, 64.0, 64.0 / 3.0)])
def test_cold_noh_jump(k, rho, p):
    """gamma = 5/3, p0 = 0: shock speed 1/3, plateau ((g+1)/(g-1))^k, p = rho0 u0^2 (g+1)^k / (2 (g-1)^(k-1))."""
    jump = noh_jump(5.0 / 3.0, k=k)
    assert jump.speed == pytest.approx(1.0 / 3.0, rel=1e-14)
    assert jump.rho == pytest.approx(rho, rel=1e-14) and jump.p == pytest.approx(p, rel=1e-14)


def test_warm_noh_reference_matches_the_paper_state():
    """p0 = 1e-3 (the paper): plateau 15.78 and shock radius 0.2019 at t = 0.6, and the cold limit from p0 -> 0."""
    warm = noh_jump(5.0 / 3.0, p0=1e-3, k=2)
    assert warm.rho == pytest.approx(15.7777, abs=1e-3)
    assert 0.6 * warm.speed == pytest.approx(0.20188, abs=1e-4)
    assert noh_jump(5.0 / 3.0, p0=1e-12, k=2).rho == pytest.approx(16.0, rel=1e-6)


def test_noh_solution_profile():
    """Pre-shock rho0 (1 + u0 t / r)^(k-1), u = -u0; post-shock plateau at rest."""
    r = np.array([0.1, 0.3, 0.5])
    rho, u, p = noh_solution(r, 0.6, 5.0 / 3.0, k=2)
    np.testing.assert_allclose(rho, [16.0, 3.0, 2.2])
    np.testing.assert_allclose(u, [0.0, -1.0, -1.0])
    assert p[0] == pytest.approx(16.0 / 3.0)


GEOMETRIES = [
    pytest.param(Polar(40, 16, 1.0), ((AxisFold(), Outflow()), (Periodic(), Periodic())), id="polar2d"),
    pytest.param(Radial(40, 1.0, 2), ((Reflect(), Outflow()),), id="radial1d-k2"),
    pytest.param(Radial(40, 1.0, 3), ((Reflect(), Outflow()),), id="radial1d-k3"),
]


REST_CASES = (
    [
        pytest.param(*g.values, remesher, id=f"{name}-{g.id}")
        for name, remesher in (("mp4", KernelRemesher(MPrime4())), ("hat", PositiveRemesher(base=LinearHat())))
        for g in GEOMETRIES
    ]
    + [  # radial only: the polar compile of the bounded 2D remesh and repair costs a minute
        pytest.param(
            *g.values, PositiveRemesher(bounded=True, base=LinearHat(), diffusion=EXCHANGE), id=f"mapped-{g.id}"
        )
        for g in GEOMETRIES[1:]
    ]
)


@pytest.mark.parametrize("geo, bcs, remesher", REST_CASES)
def test_state_at_rest_stays_at_rest(geo, bcs, remesher):
    """A uniform state at rest stays uniform to 1e-12 over 100 steps, origin/centre included (measured 7e-14):
    the finite-volume faces close exactly, and the fold through the origin is exact."""
    params = Params.make(1.4, 1.0, 0.5, 0.5, 2.0)
    u = jnp.zeros((geo.vector_dim,) + geo.shape)
    state = State.from_primitives(params, jnp.ones(geo.shape), u, jnp.ones(geo.shape))
    carry, _ = simulate(LevelSolver(geo, bcs, remesher, MIDPOINT), params, state, TimeControl(t_end=0.2, dt=0.002))
    assert int(carry.step) == 100
    assert np.max(np.abs(np.asarray(carry.state.rho) - 1.0)) < 1e-12
    assert np.max(np.abs(np.asarray(carry.state.velocity()))) < 1e-12


def _translating(n=40, n_theta=16, lam=0.0125, speed=(0.1, 0.03)):
    """A uniform gas moving at `speed` across a 40 x 16 polar disc (outflow edge), dt = lam dr / speed_x."""
    geo = Polar(n, n_theta, 1.0)
    bcs = ((AxisFold(), Outflow()), (Periodic(), Periodic()))
    params = Params.make(1.4, 1.0, 0.5, 0.5, 2.0)
    u = jnp.stack([jnp.full(geo.shape, v) for v in speed])
    state = State.from_primitives(params, jnp.ones(geo.shape), u, jnp.ones(geo.shape))
    return geo, bcs, params, state, lam * geo.dr / speed[0]


def test_polar_remeshed_volume_defect_is_the_remesh_truncation_error():
    """Why a translating uniform state needs the volume-defect correction on polar2d (`volume_defect.py`): the
    remeshed particle volumes V^r do not tile the cells. To first order in the displacement the remesh of the
    volumes r is minus the centred logical differences of r lambda (M'4 is 1 at 0 and has slope -/+ 1/2 at
    -/+ 1). For x += U dt, lambda_xi = U dt cos(theta) / dr is independent of r, so the r-difference is U dt
    cos(theta) exactly, while the theta-difference of r lambda_eta = -U dt sin(theta) / dtheta is -U dt cos(theta)
    sin(dtheta) / dtheta: V^r / V - 1 = -U dt cos(theta) (1 - sin(dtheta) / dtheta) / r away from the origin, a
    second-order truncation error (dtheta^2 / 6). Measured at 40 x 16, U dt = dr / 80, rings n/4 .. 3n/4: within
    3.8 % of that (the second-order-in-displacement terms: 15 % at four times the displacement); the bound is
    10 %. At the origin the kink of the folded volumes |r| adds a first-order defect (1.2e-2 in the first ring)."""
    from pgamr_jax.boundary import interior
    from pgamr_jax.remeshing import remesh

    geo, bcs, params, state, dt = _translating(speed=(0.1, 0.0))
    solver = LevelSolver(geo, bcs, KernelRemesher(MPrime4()), MIDPOINT)
    g = solver.ghost
    _, parts, lam, _ = solver.final_particles(params, state, 0.0, dt)
    defect = np.asarray(interior(remesh(MPrime4(), lam, parts.vol[None])[0] / geo.volumes(g) - 1.0, g))
    n, n_theta = geo.n_r, geo.n_theta
    dtheta = 2 * np.pi / n_theta
    r = (np.arange(n) + 0.5) * geo.dr
    theta = (np.arange(n_theta) + 0.5) * dtheta
    predicted = -0.1 * dt * np.cos(theta)[None, :] * (1 - np.sin(dtheta) / dtheta) / r[:, None]
    bulk = slice(n // 4, 3 * n // 4)
    assert np.max(np.abs(defect[bulk] - predicted[bulk])) <= 0.1 * np.max(np.abs(predicted[bulk]))
    assert np.max(np.abs(defect[0])) > 1e-2


@pytest.mark.parametrize(
    "remesher",
    [
        pytest.param(KernelRemesher(MPrime4()), id="mp4"),
        pytest.param(PositiveRemesher(base=(CubicBSpline(), LinearHat()), split_by_flux=True), id="positive_polar"),
    ],
)
def test_translating_state_stays_uniform_on_polar2d(remesher):
    """A uniform state translating at U = (0.1, 0.03) (across the grid's axes and through the origin) stays
    uniform to 1e-12 over 100 steps on every ring, the first included (measured 2.5e-14 and 7.3e-14 in density,
    1.4e-14 and 4.5e-14 in velocity, plain and positive M'4): the remeshed volume defect is moved conservatively
    (`volume_defect.py`), and the divergence in the ghost rows below r = 0 is their images' (without either, the
    first ring's density is off by more than 1e-3 after one step). U dt = dr / 80 (c dt / dr = 0.15); at
    c dt / dr = 0.59 a state at rest itself grows from round-off near the origin (1.5e-7 after 100 steps), with or
    without the correction."""
    geo, bcs, params, state, dt = _translating()
    carry, _ = simulate(LevelSolver(geo, bcs, remesher, MIDPOINT), params, state, TimeControl(t_end=100 * dt, dt=dt))
    assert int(carry.step) == 100
    assert np.max(np.abs(np.asarray(carry.state.rho) - 1.0)) < 1e-12
    u = np.asarray(carry.state.velocity())
    assert np.max(np.abs(u[0] - 0.1)) < 1e-12 and np.max(np.abs(u[1] - 0.03)) < 1e-12


def test_noh_radial_preset():
    """noh_radial (k = 2, dr = 1/400, dt = 5e-4, t = 0.6) against the cold exact solution, at the figures of
    benchmarks/results/noh_ringing-2026-12-21.json with margins: relative L1 over r < 0.8 <= 0.0040 (0.00311 there;
    without the heat flux 0.00697), plateau within 1 % of 16 (15.87), wall minimum >= 15.3 (15.66; without the heat
    flux 9.49), shock within 0.002 of 0.2, under one cell (0.2004), and the ring-averaged density within 2.5 % of 16
    over 0.05 < r < r_s - 4 dr (worst 1.75 %; 5.51 % with the library's c_4 = 0.1)."""
    result = run(load_config("noh_radial"))
    assert result.failure is None and result.time == 0.6
    err = result.errors()
    assert err["rel_l1_rho"] <= 0.0040
    assert abs(err["plateau"] - 16.0) <= 0.01 * 16.0
    assert err["wall_min"] >= 15.3
    assert abs(err["shock_radius"] - 0.2) <= 0.002
    assert err["post_shock_dev"] <= 0.025


def test_noh_paper_default_run():
    """The default run (`pgamr run`: noh_paper, two levels, p0 = 1e-3) against its reference state (plateau 15.78,
    shock 0.2019 at t = 0.6), at the figures of block_edge-2026-12-23.json (R_f = 0.4) with margins: relative L1
    <= 0.0040 (0.00354 there; 0.00372 while the fine repair reached into zone 2), plateau within 2 % of 15.78
    (15.63), wall minimum >= 15.2 (15.45), shock within 0.002 of 0.2019 (0.2022), angular symmetry to 1e-10, and
    no ringing behind the shock: the ring-averaged density within 3 % of the plateau over 0.05 < r < r_s - 4 dr =
    0.192 (worst 2.86 %; 4.74 % with the library's c_4 = 0.1, which rang between 15.03 and 16.41 there,
    noh_ringing-2026-12-21.json)."""
    result = run(load_config("noh_paper"))
    assert result.failure is None and result.time == pytest.approx(0.6, abs=1e-12)
    err = result.errors()
    assert err["plateau_exact"] == pytest.approx(15.78, abs=0.005)
    assert err["rel_l1_rho"] <= 0.0040
    assert abs(err["plateau"] - 15.78) <= 0.02 * 15.78
    assert err["wall_min"] >= 15.2
    assert abs(err["shock_radius"] - 0.2019) <= 0.002
    assert err["asymmetry"] <= 1e-10
    assert err["post_shock_dev"] <= 0.03


def test_noh_paper_cold_with_its_block_edge_near_the_shock():
    """noh_paper_cold with the block's edge at R_f = 0.3 (the shock ends at 0.2): the fine level owns r < 0.24 with
    the derived zone 2 of 12 fine cells, so the shock stays in zone 1 to t = 0.6. At the figures of
    block_edge-2026-12-23.json with margins: relative L1 <= 0.0055 (0.00467; 0.0186 when zone 2 also held the
    repair's radius, 28 cells, and the fine level owned r < 0.20 only, with the shock at 0.2053), plateau within
    1.5 % of 16 (15.77), wall minimum >= 15.3 (15.60), shock within 0.002 of 0.2 (0.2008)."""
    result = run(load_config("noh_paper_cold", ["refinement.extent=[0.3]"]))
    assert result.failure is None and result.time == pytest.approx(0.6, abs=1e-12)
    two = result.problem.solver
    assert two.zone2_width == 12
    owned_rows = np.flatnonzero(np.asarray(two.fine_owned).any(axis=1))
    assert (owned_rows[-1] + 1) * two.fine.geometry.dr == pytest.approx(0.24)
    err = result.errors()
    assert err["rel_l1_rho"] <= 0.0055
    assert abs(err["plateau"] - 16.0) <= 0.015 * 16.0
    assert err["wall_min"] >= 15.3
    assert abs(err["shock_radius"] - 0.2) <= 0.002


def test_polar_geometry_builds_from_config():
    """The polar preset builds the fold at the origin and periodic theta."""
    problem = build(load_config("noh_polar", ["grid.n=[40]", "grid.n_theta=16"]))
    (lo, hi), (t_lo, t_hi) = problem.solver.boundaries
    assert isinstance(lo, AxisFold) and isinstance(t_lo, Periodic)


def test_noh_polar_coarse_keeps_angular_symmetry_and_is_the_radial_run():
    """noh_polar at dr = 1/100 (dt = 2e-3, t = 0.6): angular symmetry to 1e-10 (measured 2.6e-13) with the pole
    filter; relative L1 <= 0.02 and the shock within 0.005 of 0.2 (measured 0.0129, 0.2016); and its ring average
    equals noh_radial (k = 2) at the same dr: max relative density difference over r > 0.05 at most 1e-10
    (measured 3.7e-13; the bar set for it is 1 %). The full dr = 1/400 presets (noh_ringing-2026-12-21.json: relative
    L1 0.00311, plateau 15.87, shock 0.2004, wall minimum 15.66, worst post-shock deviation 1.75 %, asymmetry
    6.9e-12) are a benchmark (`bench/studies/noh_presets.py`, `bench/studies/noh_ringing.py`)."""
    over = ["grid.n=[100]", "time.dt=0.002"]
    result = run(load_config("noh_polar", over))
    assert result.failure is None
    err = result.errors()
    assert err["asymmetry"] <= 1e-10
    assert err["rel_l1_rho"] <= 0.02 and abs(err["shock_radius"] - 0.2) <= 0.005
    radial = run(load_config("noh_radial", over))
    r = (np.arange(100) + 0.5) / 100
    ring = np.asarray(result.state.rho).mean(axis=1)
    rel = np.abs(ring - np.asarray(radial.state.rho)) / np.asarray(radial.state.rho)
    assert np.max(rel[r > 0.05]) <= 1e-10


def _polar_and_radial_fields(n=24, n_theta=16):
    """The same f(r) and radial vector field v(r) e_r on polar2d and on radial1d (k = 2), padded by 3 layers."""
    ghost = 3
    polar, radial = Polar(n, n_theta, 1.0), Radial(n, 1.0, 2)
    r = (np.arange(-ghost, n + ghost) + 0.5) / n  # signed: the ghost rows lie across the origin
    f = 1.0 + np.cos(3.0 * r) + r**2
    v = r * np.exp(-r)  # odd in r: the image of a radial field across the origin
    th = (np.arange(-ghost, n_theta + ghost) + 0.5) * polar.dtheta
    e_r = np.stack([np.cos(th), np.sin(th)])[:, None, :]
    f2 = jnp.asarray(np.repeat(f[:, None], th.size, axis=1))
    v2 = jnp.asarray(v[None, :, None] * e_r)
    return polar, radial, f, v, f2, v2, e_r, ghost


def test_polar_operators_on_fields_of_r_are_the_radial_operators():
    """For f(r) and v(r) e_r the polar gradient, divergence and diffusion equal radial1d's (k = 2) on every
    physical ring to round-off, the first ring included: the gradient is centred in r, and the chord faces' sums
    are divided by 2 r dr sin(dtheta / 2), the area they enclose in the operators' sense."""
    polar, radial, f, v, f2, v2, e_r, g = _polar_and_radial_fields()
    inner = slice(g, -g)
    grad_p = np.sum(np.asarray(polar.gradient(f2)) * e_r, axis=0)[inner]
    grad_r = np.asarray(radial.gradient(jnp.asarray(f)))[0][inner]
    np.testing.assert_allclose(grad_p, grad_r[:, None] * np.ones_like(grad_p), rtol=1e-12, atol=1e-12)
    div_p = np.asarray(polar.divergence(v2))[inner]
    div_r = np.asarray(radial.divergence(jnp.asarray(v)[None]))[inner]
    np.testing.assert_allclose(div_p, div_r[:, None] * np.ones_like(div_p), rtol=1e-12, atol=1e-12)
    kappa = 0.5 + f
    dif_p = np.asarray(polar.diffusion(jnp.asarray(kappa[:, None] * np.ones(f2.shape)), f2))[inner]
    dif_r = np.asarray(radial.diffusion(jnp.asarray(kappa), jnp.asarray(f)))[inner]
    np.testing.assert_allclose(dif_p, dif_r[:, None] * np.ones_like(dif_p), rtol=1e-12, atol=1e-12)


def test_noh_cartesian_coarse_is_symmetric_about_the_diagonal_and_exact_in_the_inflow():
    """noh_cartesian on 50^2 (dt = 2e-3): symmetric about x = y to 1e-10 (measured 1.7e-14); relative L1 below
    0.032 (measured 0.0288; 0.039 on the B-spline base). The cold inflow ahead of the shock (0.3 < r < 0.8) within
    0.15 % of the exact density on average, and within 0.3 % in the sector around the diagonal (measured 0.11 % and
    0.21 %): on the B-spline base the limiter's fallback smoothed a ridge along x = y there (0.73 % and 1.7 %)."""
    result = run(load_config("noh_cartesian", ["grid.n=[50, 50]", "time.dt=0.002"]))
    assert result.failure is None
    err = result.errors()
    assert err["asymmetry"] <= 1e-10 and err["rel_l1_rho"] <= 0.032
    f = result.fields(0)
    r, theta = np.hypot(f["x"], f["y"]), np.arctan2(f["y"], f["x"])
    rel = np.abs(f["rho"] / np.asarray(result.exact(0)[0]) - 1.0)
    inflow = (r > 0.3) & (r < 0.8)
    diagonal = inflow & (np.abs(theta - np.pi / 4) < 0.085)
    assert rel[inflow].mean() <= 1.5e-3 and rel[diagonal].mean() <= 3e-3


def test_polar_fold_through_the_origin_conserves_mass():
    """What the first rows' particles deposit into the ghost rows below r = 0 equals what those ghost particles
    (their images rotated by pi) deposit back into the physical rows, to round-off (measured 7e-16), with
    random displacements filled by the boundary conditions as the solver fills velocities."""
    from pgamr_jax.boundary import GridFields, fill_ghosts, pad
    from pgamr_jax.remeshing import remesh

    problem = build(load_config("noh_polar", ["grid.n=[40]", "grid.n_theta=16"]))
    solver, geo = problem.solver, problem.solver.geometry
    g = solver.ghost
    fields = solver.padded_fields(problem.params, problem.initial, 0.0)
    mass = fields.rho * geo.volumes(g)
    rng = np.random.default_rng(0)
    inner = jnp.asarray(rng.uniform(-0.4, 0.4, (2,) + geo.shape) * geo.dr)
    one = jnp.ones(mass.shape)
    delta = fill_ghosts(
        GridFields(one, pad(inner, g, 1), one, one), solver.boundaries, g, 0.0, geo.centres(g), problem.params
    ).mom
    lam = geo.logical_displacement(delta, g)
    rows = jnp.broadcast_to(jnp.arange(mass.shape[0])[:, None], mass.shape)
    below, physical = rows < g, (rows >= g) & (rows < g + geo.n_r)
    cols = (slice(None), slice(g, g + geo.n_theta))
    back = jnp.sum(jnp.where(physical, remesh(MPrime4(), lam, jnp.where(below, mass, 0.0)), 0.0)[cols])
    lost = jnp.sum(jnp.where(below, remesh(MPrime4(), lam, jnp.where(physical, mass, 0.0)), 0.0)[cols])
    assert abs(float(back) - float(lost)) <= 1e-12 * abs(float(lost))


def test_noh_spherical_preset():
    """Spherical Noh (k = 3, dr = 1/400, t = 0.6) at the figures of noh_ringing-2026-12-21.json with margins:
    relative L1 <= 0.0020 (0.00140 there), plateau within 3 % of 64 (62.73), wall minimum >= 57 (59.8), shock within
    0.002 of 0.2 (0.2008), the ring-averaged density within 4 % of 64 over 0.05 < r < r_s - 4 dr (worst 3.19 %, the
    plateau's own 2 % deficit included; 7.42 % with the library's c_4 = 0.1)."""
    err = run(load_config("noh_spherical")).errors()
    assert err["rel_l1_rho"] <= 0.0020
    assert abs(err["plateau"] - 64.0) <= 0.03 * 64.0 and err["wall_min"] >= 57.0
    assert abs(err["shock_radius"] - 0.2) <= 0.002
    assert err["post_shock_dev"] <= 0.04


def test_noh_planar_preset():
    """Planar Noh (k = 1, wall at r = 0, dt = 5e-4 with the particle repair; it needed 1e-4 before): plateau
    within 1 % of 4 and no wall heating left with the scanned heat flux, and the density within 4 % of 4 over
    0.05 < r < r_s - 4 dr (noh_ringing-2026-12-21.json: plateau 4.000, wall minimum 4.004, shock 0.1992, relative L1
    0.00385, worst post-shock deviation 3.13 %; with the library's c_4 = 0.1: 4.000, 4.003, 0.1994, 0.00433,
    5.30 %)."""
    err = run(load_config("noh_planar")).errors()
    assert abs(err["plateau"] - 4.0) <= 0.04 and err["wall_min"] >= 3.9
    assert abs(err["shock_radius"] - 0.2) <= 0.005 and err["rel_l1_rho"] <= 0.01
    assert err["post_shock_dev"] <= 0.04


def test_polar_mass_change_is_the_mass_that_entered_through_the_outer_boundary():
    """polar2d (noh_polar at 40 x 16 rings, warm gas, plain M'4): over 10 steps, the change of the total mass
    equals what the inflow ghost particles remeshed into the disc minus what the disc's particles remeshed into
    the outer ghost rows, less what the volume-defect correction carried out through the outer face, to 1e-12
    relative (measured 1.6e-16; 0.256 entered over the 10 steps, and the defect's outflow, up to 2.8e-6 a step,
    is 8.7e-7 of the mass when left out). The exchange is read from each step's final particles: M'4 is linear
    in the mass, so the two transfers are remeshes of the masses of one region each. The fold at r = 0 nets zero
    (its ghosts are images), the correction only moves mass between rings inside, and the pole filter keeps each
    ring's mass."""
    from pgamr_jax.remeshing import remesh

    over = ["grid.n=[40]", "grid.n_theta=16", "time.dt=0.004", "scene.p0=1e-3", "numerics.kernel=mp4"]
    cfg = load_config("noh_polar", over)
    problem = build(cfg)
    solver, params, geo = problem.solver, problem.params, problem.solver.geometry
    g = solver.ghost
    rows = np.arange(geo.n_r + 2 * g)[:, None] * np.ones((1, geo.n_theta + 2 * g), int)
    cols = np.ones((geo.n_r + 2 * g, 1), int) * np.arange(geo.n_theta + 2 * g)[None, :]
    inside_theta = (cols >= g) & (cols < g + geo.n_theta)
    disc_rows, outer_rows = (rows >= g) & (rows < g + geo.n_r), rows >= g + geo.n_r
    disc, outer = disc_rows & inside_theta, outer_rows & inside_theta  # what the step keeps (theta ghosts: images)
    vol = np.asarray(geo.volumes(0))
    step = jax.jit(solver.step)
    final = jax.jit(solver.final_particles)
    state, t, dt = problem.initial, 0.0, 0.004
    worst, entered_total, defects = 0.0, 0.0, []
    vol_padded = geo.volumes(g)
    edge = g + geo.n_r - 1  # the last ring
    for _ in range(10):
        mass, parts, lam, _ = final(params, state, t, dt)
        into = remesh(MPrime4(), lam, jnp.where(outer_rows, mass, 0.0))  # sources: their periodic images too
        out_of = remesh(MPrime4(), lam, jnp.where(disc_rows, mass, 0.0))
        entered = float(jnp.sum(jnp.where(disc, into, 0.0)) - jnp.sum(jnp.where(outer, out_of, 0.0)))
        # the volume defect's flux through the outer face: the disc's whole defect, split over the columns, with
        # the density of its donor ring (`volume_defect.py`)
        m_r, v_r = remesh(MPrime4(), lam, jnp.stack([mass, parts.vol]))
        defect = float(jnp.sum(jnp.where(disc, v_r - vol_padded, 0.0)))
        donor = edge if defect > 0 else edge + 1
        density = m_r[donor, g : g + geo.n_theta] / v_r[donor, g : g + geo.n_theta]
        entered -= defect / geo.n_theta * float(jnp.sum(density))
        defects.append(abs(defect * float(jnp.mean(density))))
        new, _ = step(params, state, t, dt)
        change = float(np.sum(np.asarray(new.rho) * vol) - np.sum(np.asarray(state.rho) * vol))
        worst = max(worst, abs(change - entered) / float(np.sum(np.asarray(new.rho) * vol)))
        entered_total += entered
        state, t = new, t + dt
    assert entered_total > 0.1  # about 2 pi (1 + t) u0 R dt per step: mass does come in
    print(f"worst {worst:.3g}, largest defect outflow {max(defects):.3g}")
    assert worst <= 1e-12, worst
