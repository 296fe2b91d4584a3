"""The backward pass through the polar and two-level steps: the hand-written derivatives against automatic
differentiation of the same sums, and gradients of whole (small) runs against central differences.

Central differences at h = 1e-5 on these runs: the losses are piecewise smooth (the limiter, the repair and the
viscosity switch), so a step much larger straddles kinks and one much smaller loses digits to round-off (see
tests/test_gradients.py). The tolerance 1e-5 is the issue's acceptance bound for c_q and g2; c_l and g1 must be
finite (c_l = 0 and g1 act only through switches and small terms on these grids).
"""

import functools
import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import fast_jit

from pgamr_jax import load_config
from pgamr_jax.calibrate import problem_loss, with_values
from pgamr_jax.remeshing import LinearHat, MPrime4, plain, positive
from pgamr_jax.runner import build

NAMES = ("c_q", "c_l", "g1", "g2")
CHECKED = ("c_q", "g2")
H = 1e-5


def _autodiff_remesh(kernel, lam, q):
    return plain.symmetric_sum(plain._terms(kernel, plain.kernel_weights(kernel, lam), q, +1))


def _autodiff_interpolate(kernel, lam, f):
    return plain.symmetric_sum(plain._terms(kernel, plain.kernel_weights(kernel, lam), f, -1))


@pytest.mark.parametrize("kernel", [MPrime4(), LinearHat()], ids=["mp4", "hat"])
@pytest.mark.parametrize("shape", [(12,), (9, 8)], ids=["1d", "2d"])
@pytest.mark.parametrize(
    "ours, reference",
    [(plain.remesh, _autodiff_remesh), (plain.interpolate, _autodiff_interpolate)],
    ids=["remesh", "interpolate"],
)
def test_gather_derivatives_are_the_automatic_ones(kernel, shape, ours, reference):
    """The gather-form derivatives (reverse and forward) equal automatic differentiation of the stencil sums to
    round-off (they add the same products in another order), and the values are the same bits."""
    rng = np.random.default_rng(0)
    lam = jnp.asarray(rng.uniform(-0.9, 0.9, (len(shape),) + shape))
    q = jnp.asarray(rng.normal(size=(3,) + shape))
    ct = jnp.asarray(rng.normal(size=(3,) + shape))
    tangents = (jnp.asarray(rng.normal(size=lam.shape)), jnp.asarray(rng.normal(size=q.shape)))

    def both(fn):
        return fn(lam, q), jax.vjp(fn, lam, q)[1](ct), jax.jvp(fn, (lam, q), tangents)[1]

    (value, (ct_lam, ct_q), tangent), (ref_value, (ref_lam, ref_q), ref_tangent) = jax.jit(
        lambda: (both(functools.partial(ours, kernel)), both(functools.partial(reference, kernel)))
    )()
    assert bool(jnp.all(value == ref_value))
    for a, b in ((ct_lam, ref_lam), (ct_q, ref_q), (tangent, ref_tangent)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-13)


def _autodiff_shifted_sum(weights, starts, q, combine):
    ndim = len(weights)
    terms = {}
    for key in itertools.product(*[range(s, s + w.shape[0]) for s, w in zip(starts, weights, strict=True)]):
        w = functools.reduce(jnp.multiply, [weights[b][key[b] - starts[b]] for b in range(ndim)])
        terms[key] = plain.shift(w * q, key, q.ndim - ndim)
    return combine(terms)


@pytest.mark.parametrize("shape", [(12,), (9, 8)], ids=["1d", "2d"])
def test_limiter_shifted_sums_differentiate_as_automatic(shape):
    """The positive limiter's weighted shifted sums (the low-order remesh and the face fluxes, with weights on
    shifts -2 .. 1 on one axis as the fluxes have): gather-form derivatives in the weights and the fields equal
    automatic differentiation to round-off, the values the same bits."""
    rng = np.random.default_rng(2)
    ndim = len(shape)
    weights = tuple(jnp.asarray(rng.normal(size=(4 if b == 0 else 5,) + shape)) for b in range(ndim))
    starts = (-2,) * ndim
    q = jnp.asarray(rng.normal(size=(3,) + shape))
    ct = jnp.asarray(rng.normal(size=(3,) + shape))
    tangents = (tuple(jnp.asarray(rng.normal(size=w.shape)) for w in weights), jnp.asarray(rng.normal(size=q.shape)))

    def both(shifted_sum):
        def fn(w, x):
            return shifted_sum(w, starts, x, plain.symmetric_sum)

        return fn(weights, q), jax.vjp(fn, weights, q)[1](ct), jax.jvp(fn, (weights, q), tangents)[1]

    ours, reference = jax.jit(lambda: (both(positive.shifted_sum), both(_autodiff_shifted_sum)))()
    assert bool(jnp.all(ours[0] == reference[0]))
    for a, b in zip(jax.tree.leaves(ours[1:]), jax.tree.leaves(reference[1:]), strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-13)


SMALL = {
    "polar": ("noh_polar", ["grid.n=[16]", "grid.n_theta=8", "time.dt=0.01", "time.t_end=0.04"]),
    "two_level": (
        "noh_paper",
        ["grid.n=[20]", "grid.n_theta=8", "time.dt=0.02", "time.t_end=0.04", "refinement={ratio = 4, extent = [0.8]}"],
    ),
}


@functools.cache
def _case(name):
    preset, overrides = SMALL[name]
    problem = build(load_config(preset, overrides))
    loss = problem_loss(problem)
    values = {n: getattr(problem.params, n) for n in NAMES}

    def f(v):
        return loss(with_values(problem.params, v))[0]

    return values, fast_jit(f), fast_jit(jax.value_and_grad(f))


def test_forward_mode_through_two_levels_matches_central_differences():
    """`calibrate.derivatives = "forward"` through the two-level run: the tangent along c_q + g2, carried through
    the production loop, against the central difference of the loss along that direction (1e-5, as the reverse
    gradients below)."""
    values, f, _ = _case("two_level")
    preset, overrides = SMALL["two_level"]
    problem = build(load_config(preset, overrides))
    tangent_loss = problem_loss(problem, derivatives="forward")
    direction = {n: 1.0 if n in CHECKED else 0.0 for n in NAMES}

    @fast_jit
    def along(v):
        tangent = {n: jnp.asarray(direction[n], jnp.asarray(v[n]).dtype) for n in NAMES}
        return jax.jvp(lambda v: tangent_loss(with_values(problem.params, v))[0], (v,), (tangent,))

    value, slope = along(values)
    assert float(value) == pytest.approx(float(f(values)), rel=1e-12)
    up = {n: values[n] + H * direction[n] for n in NAMES}
    down = {n: values[n] - H * direction[n] for n in NAMES}
    fd = (float(f(up)) - float(f(down))) / (2 * H)
    assert fd != 0.0
    assert float(slope) == pytest.approx(fd, rel=1e-5)


@pytest.mark.parametrize("name", list(SMALL))
def test_gradient_matches_central_differences(name):
    values, f, vg = _case(name)
    value, grad = vg(values)
    assert float(value) == pytest.approx(float(f(values)), rel=1e-12)
    for n in NAMES:
        assert np.isfinite(float(grad[n])), n
    for n in CHECKED:
        up, down = dict(values), dict(values)
        up[n], down[n] = values[n] + H, values[n] - H
        fd = (float(f(up)) - float(f(down))) / (2 * H)
        assert fd == pytest.approx(float(grad[n]), rel=1e-5), n
