"""Positivity-preserving remeshing (M'4 = positive low-order remesh + limited antidiffusive fluxes)."""

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import l1_rho, run_scene

from pgamr_jax.boundary import Outflow, Reflect
from pgamr_jax.driver import TimeControl, simulate
from pgamr_jax.geometry import Radial
from pgamr_jax.physics import Params
from pgamr_jax.remeshing import (
    EXCHANGE,
    AbstractKernel,
    CubicBSpline,
    LinearHat,
    MPrime4,
    PositiveRemesher,
    positive,
    remesh,
)
from pgamr_jax.remeshing.positive import antidiffusive_fluxes, positive_remesh
from pgamr_jax.rk import MIDPOINT
from pgamr_jax.scenes import Riemann
from pgamr_jax.state import State
from pgamr_jax.step import LevelSolver


@pytest.mark.parametrize(
    "sharp, base",
    [(MPrime4(), CubicBSpline()), (MPrime4(), LinearHat()), (CubicBSpline(), LinearHat())],
    ids=["mp4-bspline", "mp4-hat", "bspline-hat"],
)
@pytest.mark.parametrize("shape", [(40,), (18, 18)], ids=["1d", "2d"])
def test_flux_decomposition_is_exact(shape, sharp, base):
    """remesh_base(q) - sum_a D_a(Phi_a) equals the sharp kernel's remesh to round-off, so C = 1 is the plain sharp
    remesh; the decomposition needs only two partitions of unity, the base's stencil within the sharp one's."""
    rng = np.random.default_rng(0)
    lam = jnp.asarray(rng.uniform(-0.95, 0.95, (len(shape),) + shape))
    q = jnp.asarray(rng.normal(size=(3,) + shape))
    rebuilt = remesh(base, lam, q)
    for a, phi in enumerate(antidiffusive_fluxes(lam, q, sharp, base)):
        rebuilt = rebuilt - (phi - jnp.roll(phi, 1, 1 + a))
    inner = (slice(None),) + tuple(slice(3, -3) for _ in shape)  # the edges miss particles beyond the array
    np.testing.assert_allclose(np.asarray(rebuilt)[inner], np.asarray(remesh(sharp, lam, q))[inner], atol=5e-15)


class _WideHat(AbstractKernel):
    """A positive kernel of radius 3 (the hat stretched by 3): wider than M'4 and than the repair's donation."""

    radius = 3
    nonnegative = True

    def __call__(self, x):
        return jnp.maximum(1.0 - jnp.abs(x) / 3.0, 0.0) / 3.0


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"base": MPrime4()}, "negative weights"),
        ({"base": (CubicBSpline(), MPrime4())}, "negative weights"),
        ({"base": _WideHat()}, "wider than the sharp kernel"),
        ({"kernel": _WideHat(), "base": LinearHat()}, "donates within"),
    ],
    ids=["negative-base", "negative-axis-base", "wide-base", "wide-kernel-repair"],
)
def test_positive_remesher_refuses_what_its_maths_does_not_cover(kwargs, message):
    """A base with negative weights is not positive, a base wider than the sharp kernel has no face fluxes on its
    stencil, and the repair's donation reaches only the radius it was built for."""
    with pytest.raises(ValueError, match=message):
        PositiveRemesher(**kwargs)
    if "kernel" in kwargs:  # without the repair the wide sharp kernel is fine
        PositiveRemesher(**kwargs, repair_particles=False)


MARGIN = 4


def _strong_jumps(shape, rng):
    """Admissible extensive states (m, m u, m E) with density and pressure jumps of 1e6 between cells, inside
    a margin of MARGIN cells of a uniform state at rest."""
    inner = tuple(slice(MARGIN, -MARGIN) for _ in shape)
    m, p = np.ones(shape), np.ones(shape)
    u = np.zeros((len(shape),) + shape)
    m[inner] = np.where(rng.uniform(size=m[inner].shape) < 0.5, 1.0, 1e-6)
    p[inner] = np.where(rng.uniform(size=m[inner].shape) < 0.5, 1e3, 1e-6)
    u[(slice(None),) + inner] = rng.normal(size=u[(slice(None),) + inner].shape) * 3.0
    e = p / 0.4 + 0.5 * m * np.sum(u**2, axis=0)
    return np.concatenate([m[None], m * u, e[None]])


def _rho_e(q, n_mom):
    return q[-1] - 0.5 * np.sum(q[1 : 1 + n_mom] ** 2, axis=0) / q[0]


BASES = {
    "bspline": {"kernel": MPrime4(), "base": CubicBSpline()},
    "exchange-bounded": {"kernel": MPrime4(), "base": LinearHat(), "diffusion": EXCHANGE, "bounded": True},
}


@pytest.mark.parametrize("base", list(BASES))
@pytest.mark.parametrize("shape", [(64,), (24, 24)], ids=["1d", "2d"])
def test_positive_remesh_keeps_states_admissible_and_conserves(shape, base):
    """Where plain M'4 creates negative rho e, the limited remesh keeps rho > 0 and rho e > 0, and the totals
    of every conserved quantity are unchanged (the margin at rest keeps everything inside the array); with the
    B-spline base and with the hat plus positive exchange (and local density bounds, unequal volumes)."""
    rng = np.random.default_rng(3)
    q = _strong_jumps(shape, rng)
    lam = np.zeros((len(shape),) + shape)
    inner = (slice(None),) + tuple(slice(MARGIN, -MARGIN) for _ in shape)
    lam[inner] = rng.uniform(-0.9, 0.9, lam[inner].shape)
    lam = jnp.asarray(lam)
    plain = np.asarray(remesh(MPrime4(), lam, jnp.asarray(q)))
    assert np.min(_rho_e(plain, len(shape))) < 0.0  # the hazard is real for this data
    kw = dict(BASES[base])
    if kw:  # unequal volumes inside, equal in the margin (there the state stays uniform)
        vol = np.ones(shape)
        vol[inner[1:]] = rng.uniform(0.5, 2.0, vol[inner[1:]].shape)
        kw["volumes"] = jnp.asarray(vol)
    limited = np.asarray(positive_remesh(lam, jnp.asarray(q), len(shape), **kw))
    assert np.min(limited[0]) > 0.0 and np.min(_rho_e(limited, len(shape))) > 0.0
    grid_axes = tuple(range(1, 1 + len(shape)))
    core = (slice(None),) + tuple(slice(2, -2) for _ in shape)
    np.testing.assert_allclose(limited[core].sum(axis=grid_axes), q[core].sum(axis=grid_axes), rtol=1e-13)


@pytest.mark.parametrize("shape", [(40,), (18, 18)], ids=["1d", "2d"])
def test_exchange_base_is_plain_mp4_where_no_limiter_acts(shape):
    """Smooth admissible data and displacements, volumes growing along x: the hat-plus-exchange base with its
    antidiffusive fluxes gives the M'4 remesh to round-off (the exchange is a flux, so the decomposition stays
    exact, and no limiter acts)."""
    d = len(shape)
    x = np.stack(np.meshgrid(*[np.arange(n) / n for n in shape], indexing="ij"))
    wave = np.sin(2 * np.pi * np.sum(x, axis=0))
    lam = jnp.asarray(0.4 * np.stack([np.cos(2 * np.pi * x[a]) for a in range(d)]))
    vol = jnp.asarray(1.0 + 0.3 * x[0])  # growing like a radial shell volume
    m = vol * (1.0 + 0.1 * wave)
    mom = m * 0.1 * np.stack([wave] * d)
    ener = 2.5 * vol + 0.5 * np.sum(np.asarray(mom) ** 2, axis=0) / m
    q = jnp.concatenate([jnp.asarray(m)[None], jnp.asarray(mom), jnp.asarray(ener)[None]])
    out = positive_remesh(lam, q, d, kernel=MPrime4(), base=LinearHat(), volumes=vol, diffusion=EXCHANGE)
    inner = (slice(None),) + tuple(slice(3, -3) for _ in shape)
    ref = remesh(MPrime4(), lam, q)
    np.testing.assert_allclose(np.asarray(out)[inner], np.asarray(ref)[inner], rtol=1e-13, atol=1e-15)


def test_bounded_bspline_base_drifts_at_rest_on_a_radial_grid_and_the_exchange_base_does_not():
    """A uniform gas at rest on radial1d (k = 2, 40 cells, 100 steps): with local bounds the B-spline base's
    smoothing of masses shows through (first-cell density off by 0.91 and 2.1 % more mass, entering at the outer
    edge, measured), the hat plus positive exchange keeps the state to round-off (2e-16)."""
    geo = Radial(40, 1.0, 2)
    params = Params.make(1.4)
    state = State.from_primitives(params, jnp.ones(geo.shape), jnp.zeros((1,) + geo.shape), jnp.ones(geo.shape))
    drift = {}
    for name, remesher in (
        ("bspline", PositiveRemesher(bounded=True)),
        ("exchange", PositiveRemesher(bounded=True, base=LinearHat(), diffusion=EXCHANGE)),
    ):
        solver = LevelSolver(geo, ((Reflect(), Outflow()),), remesher, MIDPOINT)
        carry, _ = simulate(solver, params, state, TimeControl(t_end=0.2, dt=0.002))
        drift[name] = float(np.max(np.abs(np.asarray(carry.state.rho) - 1.0)))
    assert drift["bspline"] > 0.1 and drift["exchange"] < 1e-12, drift


def test_positive_remesh_runs_123_and_keeps_sod_accuracy():
    """123 (near vacuum) fails at step 2 with plain M'4 but runs to t = 0.15 with the limited remesh
    (measured L1 4.1e-3 at N = 400); Sod keeps its accuracy (measured 2.83e-3 against 3.47e-3 plain)."""
    scene = Riemann((1.0, -2.0, 0.4), (1.0, 2.0, 0.4), 0.5)
    carry, geo, params = run_scene(scene, (400,), (0.0,), (1.0,), 0.15, cfl=0.4, remesher=PositiveRemesher())
    assert carry.status.ok and float(carry.t) == 0.15
    assert np.min(np.asarray(carry.state.rho)) > 0 and np.min(np.asarray(carry.state.pressure(params))) >= 0
    assert l1_rho(scene, carry, geo) < 6e-3
    sod = Riemann((1.0, 0.0, 1.0), (0.125, 0.0, 0.1), 0.5)
    assert l1_rho(sod, *run_scene(sod, (400,), (0.0,), (1.0,), 0.2, cfl=0.4, remesher=PositiveRemesher())[:2]) < 3.0e-3


def test_limited_remesh_protects_the_lax_contact():
    """Plain M'4 undershoots at the Lax contact (rho_min 0.134 against 0.345 exact, measured); with local bounds
    the minimum is within 5 % of 0.345 and the maximum within 2 % of 1.304 (measured 0.3433 and 1.3061)."""
    scene = Riemann((0.445, 0.698, 3.528), (0.5, 0.0, 0.571), 0.5)
    carry, geo, _ = run_scene(scene, (400,), (0.0,), (1.0,), 0.14, cfl=0.4, remesher=PositiveRemesher(bounded=True))
    rho = np.asarray(carry.state.rho)
    assert abs(rho.min() - 0.345) <= 0.05 * 0.345 and rho.max() <= 1.02 * 1.304
    assert l1_rho(scene, carry, geo) < 1.0e-2


@pytest.mark.parametrize("base", list(BASES))
def test_2d_limiter_on_a_flow_along_one_axis_is_the_1d_limiter(base):
    """Data and displacements varying along x only, on a 2D grid: with `split_by_flux` (polar grids) the limited
    remesh of every row equals the 1D limited remesh to round-off. The bar states split their convex weight
    between the axes in proportion to the axes' antidiffusive fluxes, so the axis without flux takes none. The
    equal split (U -/+ 4 Phi instead of 1D's U -/+ 2 Phi, the Cartesian default) cuts the same fluxes harder:
    it differs here, and made polar Noh differ from radial by 10 %."""
    rng = np.random.default_rng(5)
    q1 = _strong_jumps((64,), rng)
    lam1 = np.zeros((1, 64))
    lam1[0, MARGIN:-MARGIN] = rng.uniform(-0.9, 0.9, 64 - 2 * MARGIN)
    kw1, kw2 = dict(BASES[base]), dict(BASES[base])
    ny = 6
    if kw1:
        vol = np.ones(64)
        vol[MARGIN:-MARGIN] = rng.uniform(0.5, 2.0, 64 - 2 * MARGIN)
        kw1["volumes"] = jnp.asarray(vol)
        kw2["volumes"] = jnp.asarray(np.repeat(vol[:, None], ny, axis=1))
    one = np.asarray(positive_remesh(jnp.asarray(lam1), jnp.asarray(q1), 1, **kw1))
    plain = np.asarray(remesh(MPrime4(), jnp.asarray(lam1), jnp.asarray(q1)))
    assert np.max(np.abs(one - plain)) > 1e-2 * np.max(np.abs(plain))  # the limiter acts on this data
    rows = lambda a: np.repeat(a[:, :, None], ny, axis=2)  # noqa: E731
    q2 = np.concatenate([rows(q1[:2]), np.zeros((1, 64, ny)), rows(q1[2:])])
    lam2 = np.concatenate([rows(lam1), np.zeros((1, 64, ny))])
    two = np.asarray(positive_remesh(jnp.asarray(lam2), jnp.asarray(q2), 2, split_by_flux=True, **kw2))
    inner = slice(1, -1)  # the first and last rows miss the particles beyond the array
    np.testing.assert_allclose(two[[0, 1, 3]][:, :, inner], rows(one)[:, :, inner], rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(two[2], 0.0, atol=1e-15)
    equal = np.asarray(positive_remesh(jnp.asarray(lam2), jnp.asarray(q2), 2, **kw2))
    assert np.max(np.abs(equal[0][:, inner] - rows(one)[0][:, inner])) > 1e-3 * np.max(np.abs(one[0]))


@pytest.mark.parametrize("push", [1e-17, -1e-17, 0.0])
def test_a_cell_on_its_bound_keeps_the_face_flux_off_whatever_the_sign_of_a_round_off_push(push):
    """A cell whose density sits on its upper bound (room up zero; room down one, or round-off short of zero)
    with a density push of round-off size: the fraction is 0 for either sign of the push, so that a cell and its
    mirror image, whose round-off differs, make the same choice (the fraction min(1, room / |push|) without the
    tolerance is 1 for a push of -1e-17 and 0 for +1e-17). A push above the tolerance keeps the old rule: toward
    the far bound the whole flux passes, toward the bound it is cut."""
    base = jnp.asarray([[1.0], [0.0], [2.0]])  # m, m u, m E: rho e = 2
    bounds = (jnp.asarray([0.0]), jnp.asarray([1.0]))  # on the upper bound, one of room below

    def fraction(rho_push, lo=bounds[0]):
        push = jnp.asarray([[rho_push], [0.0], [0.5]])  # an energy push that positivity alone allows
        return float(positive.admissible_fraction(base, push, 1, (lo, bounds[1]))[0])

    assert fraction(push) == 0.0
    assert fraction(push, lo=jnp.asarray([1.0 - 1e-16])) == 0.0  # both rooms at round-off
    assert fraction(-1e-3) == 1.0 and fraction(1e-3) == 0.0
    assert fraction(-1e-3, lo=jnp.asarray([1.0 - 1e-16])) == 0.0  # a room of round-off counts as none
