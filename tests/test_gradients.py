"""Gradients through whole runs: against central finite differences (fixed dt and CFL dt), forward against reverse
mode, checkpointing that does not change them, and the differentiable loss against the production run.

Small runs (100 cells, 100-150 steps) keep this fast; the >= 400-step checks are in bench/studies/gradients.py.
Central differences with h = 1e-5 agree with jax.grad to <= 1e-7 relative on these runs (measured: 8.5e-8 at
worst, Sod's c_l); the tolerance 1e-6 leaves a factor 10. The loss is only piecewise smooth (|.| in the L1,
the limiter, the linear viscosity's switch at div u = 0), so a larger h straddles kinks (measured 6e-5 at h = 1e-4)
and a smaller one loses digits to round-off (2e-7 at h = 1e-6).
"""

import dataclasses
import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import fast_jit

from pgamr_jax import load_config, run
from pgamr_jax.calibrate import density_metric, problem_loss, with_values
from pgamr_jax.driver import Carry, TimeControl, advance
from pgamr_jax.physics import Params
from pgamr_jax.remeshing import CubicBSpline, MPrime4
from pgamr_jax.remeshing.positive import positive_remesh
from pgamr_jax.runner import build
from pgamr_jax.state import State
from pgamr_jax.step import StepInfo

NAMES = ("c_q", "c_l", "g1", "g2", "c_4", "gamma")
FD_STEP = {"gamma": 1e-6, ("sod_cfl", "g1"): 1e-6}
"""Central-difference steps other than 1e-5, by coefficient or by (case, coefficient). The losses are piecewise
smooth (the linear viscosity switches off where div u crosses zero in the post-shock gas), and on noh_radial a
switch lies within 1e-5 of gamma: there the difference quotient is 4.4e-6 off the gradient at h = 1e-5 (1.3e-3 at
1e-4), 1.3e-8 at 1e-6; for the other coefficients h = 1e-6 is roundoff-bound (g2: 1.0e-6 off, 7e-8 at 1e-5). A CFL
run adds the switches of its dt (the acoustic limit is a maximum over cells, and which cell sets it can change):
on sod_cfl one lies within 1e-5 of g1 = 0, so g1 takes h = 1e-6 there."""
SMALL = {
    "sod": ("calibrate_sod", ["grid.n=[100]", "time.dt=0.002"]),
    "sod_cfl": ("calibrate_sod", ["grid.n=[100]", "time.cfl=0.4"]),
    "noh_radial": ("calibrate_noh_radial", ["grid.n=[100]", "time.dt=0.002", "time.t_end=0.3"]),
}


class Case:
    """A small problem, its loss as a function of the named coefficients, compiled once."""

    def __init__(self, name):
        self.name = name
        preset, overrides = SMALL[name]
        self.cfg = load_config(preset, overrides)
        self.problem = build(self.cfg)
        self.loss = problem_loss(self.problem)
        self.values = {n: getattr(self.problem.params, n) for n in NAMES}
        self.f = fast_jit(lambda v: self.loss(with_values(self.problem.params, v))[0])
        self.vg = fast_jit(jax.value_and_grad(lambda v: self.loss(with_values(self.problem.params, v))[0]))


@functools.cache
def small(name: str) -> Case:
    return Case(name)


@pytest.fixture(params=list(SMALL))
def case(request):
    return small(request.param)


def test_gradient_matches_central_differences(case):
    value, grad = case.vg(case.values)
    assert np.isfinite(float(value))
    for n in NAMES:
        h = FD_STEP.get((case.name, n), FD_STEP.get(n, 1e-5))
        up, down = dict(case.values), dict(case.values)
        up[n] = case.values[n] + h
        down[n] = case.values[n] - h
        fd = (float(case.f(up)) - float(case.f(down))) / (2 * h)
        assert fd == pytest.approx(float(grad[n]), rel=1e-6), n


@pytest.mark.parametrize("name", ["sod", "sod_cfl"])
def test_a_carry_perturbed_from_the_start_takes_one_round_and_changes_no_bit(name, monkeypatch):
    """The checkpointed loop's carry is perturbed from the start (`driver.perturbed_from_the_start`): equinox's
    fixed point of the perturbed leaves then linearises the body once in the forward and once in the backward
    (without the seed twice each: the state becomes perturbed in the first round, what it sets in the second), and
    the value and gradient keep every bit."""
    import pgamr_jax.driver as driver

    case = small(name)
    linearize, rounds = jax.linearize, []

    def counted(*args, **kwargs):
        rounds.append(1)
        return linearize(*args, **kwargs)

    monkeypatch.setattr(jax, "linearize", counted)

    def value_and_grad():
        rounds.clear()
        f = jax.value_and_grad(lambda v: case.loss(with_values(case.problem.params, v))[0])
        out = jax.jit(f)(case.values)
        return len(rounds), out

    seeded_rounds, seeded = value_and_grad()
    monkeypatch.setattr(driver, "perturbed_from_the_start", lambda carry, params, cfl: carry)
    plain_rounds, plain = value_and_grad()
    assert seeded_rounds == 2
    assert plain_rounds == 4
    for a, b in zip(jax.tree.leaves(seeded), jax.tree.leaves(plain), strict=True):
        assert np.array_equal(np.asarray(a), np.asarray(b))


def test_forward_mode_agrees_with_reverse_mode():
    c = small("sod")
    _, grad = c.vg(c.values)
    tangents = {n: jnp.zeros_like(v) for n, v in c.values.items()}
    forward = dataclasses.replace(c.loss, kind="lax")  # forward mode goes through the plain loop
    f = eqx.filter_jit(lambda v: forward(with_values(c.problem.params, v))[0])
    jvp = eqx.filter_jit(lambda t: jax.jvp(f, (c.values,), (t,))[1])
    for n in NAMES:
        t = dict(tangents)
        t[n] = jnp.ones_like(t[n])
        assert float(jvp(t)) == pytest.approx(float(grad[n]), rel=1e-10, abs=1e-16), n


class ToyStepper(eqx.Module):
    """Any object with step(params, state, t, dt) -> (state, info) drives a differentiable run; this one decays
    the density (d rho/dt = -c_q rho^2 + g1 sin t) and keeps momentum and energy."""

    def step(self, params, state, t, dt):
        rho = state.rho + dt * (-params.c_q * state.rho**2 + params.g1 * jnp.sin(t))
        return State(rho, state.mom, state.ener), StepInfo(jnp.zeros_like(t), jnp.ones_like(t))


def _no_failure(new, params, info):
    zero = jnp.zeros((), jnp.int32)
    return zero, zero, zero


@pytest.mark.parametrize("checkpoints", [None, 1, 7, 100, 150], ids=lambda s: f"checkpoints={s}")
def test_checkpoints_do_not_change_the_run_nor_its_gradient(checkpoints):
    """100 steps of the toy stepper: one state kept per step (None, 100, and 150 capped at 100), 7, and 1
    (recomputing from the start for every step)."""
    params = Params.make(1.4, c_q=0.7, g1=0.2)
    state = State(jnp.linspace(0.5, 1.5, 8), jnp.zeros((1, 8)), jnp.ones(8))
    tc = TimeControl(t_end=1.0, dt=0.01)

    def loss(c_q, g1, checkpoints):
        p = with_values(params, {"c_q": c_q, "g1": g1})
        start = Carry.start(state)
        carry = advance(ToyStepper(), p, start, tc, kind="checkpointed", checkpoints=checkpoints, check=_no_failure)
        return jnp.sum(carry.state.rho**2), carry

    grad_of = jax.value_and_grad(loss, argnums=(0, 1), has_aux=True)
    (value, carry), grad = grad_of(params.c_q, params.g1, checkpoints)
    (ref, ref_carry), ref_grad = grad_of(params.c_q, params.g1, None)
    assert int(carry.step) == 100 and float(carry.t) == pytest.approx(1.0, abs=1e-15)
    assert float(value) == pytest.approx(float(ref), rel=1e-14)
    for a, b in zip(grad, ref_grad, strict=True):
        assert float(a) == pytest.approx(float(b), rel=1e-12)
    # and against central differences of the toy (smooth) run
    h = 1e-6
    fd = (float(loss(params.c_q + h, params.g1, None)[0]) - float(loss(params.c_q - h, params.g1, None)[0])) / (2 * h)
    assert fd == pytest.approx(float(grad[0]), rel=1e-7)


def test_differentiable_loss_is_the_production_runs_metric():
    """The loss of the differentiable run (the loop's checkpointed kind) equals the metric of the production run
    (its plain kind), which equals the error the run reports."""
    for name, key in (("sod", "l1_rho"), ("noh_radial", "rel_l1_rho")):
        c = small(name)
        result = run(c.cfg)
        assert result.steps == c.problem.time.fixed_steps()
        metric = density_metric(result.problem, key)
        assert float(metric(result.state)) == pytest.approx(result.errors()[key], rel=1e-13), name
        if key == "l1_rho":  # same arithmetic compiled in another loop: XLA may fuse (and contract) differently
            assert float(c.f(c.values)) == pytest.approx(float(metric(result.state)), rel=1e-11), name


def test_limited_remesh_has_finite_gradients_at_rest_and_at_the_edges():
    """Particles at rest (zero fluxes), a strong jump (the limiter cuts fluxes) and the zero-filled array edges:
    the forward values there are capped or discarded, and the gradient must stay finite (it was nan)."""
    n = 24
    x = jnp.arange(n, dtype=jnp.float64)
    rho = jnp.where(x < 12, 1.0, 1e-3)
    mom = jnp.zeros(n)
    ener = jnp.where(x < 12, 1.0, 1e-9)
    lam = jnp.where((x > 8) & (x < 16), 0.3, 0.0)[None]

    def total(lam, u):
        return jnp.sum(positive_remesh(lam, u, 1, kernel=MPrime4(), base=CubicBSpline()) ** 2)

    g_lam, g_u = jax.jit(jax.grad(total, argnums=(0, 1)))(lam, jnp.stack([rho, mom, ener]))
    assert bool(jnp.all(jnp.isfinite(g_lam))) and bool(jnp.all(jnp.isfinite(g_u)))


def test_limited_remesh_gradient_matches_central_differences():
    """The finite gradients of the test above are also right: along random directions in lam and in the remeshed
    quantities, jax.grad agrees with central differences. In lam the function is only C1 where particles sit at
    rest (M'4's second derivative jumps at integer arguments), so the central difference has an O(h) error: at
    h = 1e-6 it stays below 1e-6 relative. In the quantities the remesh is smooth here (the limiter's active set
    does not change within h), so h = 1e-5 leaves only round-off, bounded by 1e-8 relative."""
    n = 24
    x = jnp.arange(n, dtype=jnp.float64)
    u = jnp.stack([jnp.where(x < 12, 1.0, 1e-3), jnp.zeros(n), jnp.where(x < 12, 1.0, 1e-9)])
    lam = jnp.where((x > 8) & (x < 16), 0.3, 0.0)[None]

    def total(lam, u):
        return jnp.sum(positive_remesh(lam, u, 1, kernel=MPrime4(), base=CubicBSpline()) ** 2)

    f = jax.jit(total)
    g_lam, g_u = jax.jit(jax.grad(total, argnums=(0, 1)))(lam, u)
    rng = np.random.default_rng(0)
    for _ in range(3):
        d_lam = jnp.asarray(rng.normal(size=lam.shape))
        d_u = jnp.asarray(rng.normal(size=u.shape)) * jnp.abs(u)  # relative perturbations: 1e-9 stays positive
        h = 1e-6
        fd = (float(f(lam + h * d_lam, u)) - float(f(lam - h * d_lam, u))) / (2 * h)
        assert fd == pytest.approx(float(jnp.sum(g_lam * d_lam)), rel=1e-6)
        h = 1e-5
        fd = (float(f(lam, u + h * d_u)) - float(f(lam, u - h * d_u))) / (2 * h)
        assert fd == pytest.approx(float(jnp.sum(g_u * d_u)), rel=1e-8)


def test_two_level_directional_derivative_matches_central_differences():
    """Through the hierarchy (radial Noh, 32 coarse cells, a fine block r < 0.5 at ratio 4 in r and t): the
    forward-mode derivative along (1, 1, 1, 1) in (c_q, c_l, g1, g2) against central differences (measured
    6.7e-7 relative at h = 1e-5; one jvp program serves both, its primal output is the loss)."""
    cfg = load_config(
        "calibrate_noh_radial",
        ["grid.n=[32]", "time.dt=0.004", "time.t_end=0.08", "refinement={ratio = 4, extent = [0.5]}"],
    )
    problem = build(cfg)
    assert problem.substeps == (1, 4)
    loss = dataclasses.replace(problem_loss(problem), kind="lax")  # forward mode goes through the plain loop
    names = NAMES[:4]
    v0 = {n: getattr(problem.params, n) for n in names}
    ones = {n: jnp.ones_like(v) for n, v in v0.items()}
    jvp = eqx.filter_jit(lambda v: jax.jvp(lambda w: loss(with_values(problem.params, w))[0], (v,), (ones,)))
    _, derivative = jvp(v0)
    h = 1e-5
    up, _ = jvp({n: v + h for n, v in v0.items()})
    down, _ = jvp({n: v - h for n, v in v0.items()})
    fd = (float(up) - float(down)) / (2 * h)
    assert fd == pytest.approx(float(derivative), rel=1e-5)
