"""M'4 and the gather-stencil remeshing: moments, interpolation, conservation, symmetry."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pgamr_jax.remeshing import MPrime4, computed_apart, interpolate, remesh

K = MPrime4()
LAMS = np.linspace(-0.999, 0.999, 401)


def _weights(lam):
    w = K.weights(jnp.asarray(lam))
    return np.stack([np.asarray(w[s]) for s in K.shifts()])


@pytest.mark.parametrize("moment", [0, 1, 2])
def test_mp4_moments(moment):
    """sum_s W(s - lam) (s - lam)^k = [k == 0] for k = 0, 1, 2: M'4 reproduces quadratics."""
    w = _weights(LAMS)
    s = np.asarray(K.shifts())[:, None]
    got = np.sum(w * (s - LAMS) ** moment, axis=0)
    np.testing.assert_allclose(got, 1.0 if moment == 0 else 0.0, atol=1e-14)


def test_mp4_interpolating_and_minimum_weight():
    """W(0) = 1, W(+-1) = W(+-2) = 0, and the most negative weight is -2/27 (at offset 4/3)."""
    np.testing.assert_array_equal(np.asarray(K(jnp.asarray([0.0, 1.0, -1.0, 2.0, -2.0, 2.5]))), [1, 0, 0, 0, 0, 0])
    x = jnp.linspace(-3, 3, 600001)
    assert float(jnp.min(K(x))) == pytest.approx(-2.0 / 27.0, abs=1e-10)


def test_remesh_conserves_and_interpolate_reproduces_quadratics():
    """Away from the (garbage) edges, remeshing conserves the total; interpolation of a quadratic is exact."""
    rng = np.random.default_rng(0)
    n = 64
    lam = jnp.asarray(rng.uniform(-0.99, 0.99, (1, n)))
    q = jnp.asarray(rng.uniform(0.5, 1.5, n))
    q = q.at[:3].set(0.0).at[-3:].set(0.0)  # nothing near the wrap-around
    np.testing.assert_allclose(float(jnp.sum(remesh(K, lam, q))), float(jnp.sum(q)), rtol=1e-15)
    x = jnp.arange(n, dtype=float)
    f = 0.3 * x**2 - 2.0 * x + 1.0
    got = interpolate(K, lam, f)[3:-3]
    want = (0.3 * (x + lam[0]) ** 2 - 2.0 * (x + lam[0]) + 1.0)[3:-3]
    np.testing.assert_allclose(np.asarray(got), np.asarray(want), rtol=1e-13)


def test_remesh_is_transpose_of_interpolate():
    """<remesh(q), f> = <q, interpolate(f)> on a periodic grid: the conservative share relies on it."""
    rng = np.random.default_rng(1)
    lam = jnp.asarray(rng.uniform(-0.99, 0.99, (2, 16, 16)))
    q, f = (jnp.asarray(rng.normal(size=(16, 16))) for _ in range(2))
    lhs = jnp.sum(remesh(K, lam, q) * f)
    rhs = jnp.sum(q * interpolate(K, lam, f))
    assert float(lhs) == pytest.approx(float(rhs), rel=1e-13)


def test_remesh_2d_bitwise_symmetric_under_transpose():
    """A configuration symmetric about x = y remeshes to a field symmetric to the last bit."""
    rng = np.random.default_rng(2)
    a = rng.uniform(-0.9, 0.9, (20, 20))
    lam = jnp.asarray(np.stack([a, a.T]))
    q = rng.uniform(0.5, 1.5, (20, 20))
    q = jnp.asarray(q + q.T)
    out = np.asarray(remesh(K, lam, q))
    np.testing.assert_array_equal(out, out.T)
    g = np.asarray(interpolate(K, lam, q))
    np.testing.assert_array_equal(g, g.T)


def test_remesh_gradient_is_finite():
    """Gradients flow through the kernel's branches (needed for calibration)."""
    lam = jnp.linspace(-0.9, 0.9, 12)[None]
    q = jnp.linspace(1.0, 2.0, 12)
    g = jax.grad(lambda l: jnp.sum(remesh(K, l, q) ** 2))(lam)
    assert bool(jnp.all(jnp.isfinite(g)))


def test_remesh_gradient_matches_central_differences():
    """The gradient of the test above, and one in the remeshed quantity, agree with central differences along
    random directions: with |lam| < 1 off the kernel's breakpoints the remesh is a polynomial in lam within h,
    so h = 1e-6 leaves an O(h^2) error below round-off, bounded by 1e-8 relative."""
    lam = jnp.linspace(-0.9, 0.9, 12)[None]
    q = jnp.linspace(1.0, 2.0, 12)

    def f(lam, q):
        return jnp.sum(remesh(K, lam, q) ** 2)

    g_lam, g_q = jax.grad(f, argnums=(0, 1))(lam, q)
    rng = np.random.default_rng(3)
    h = 1e-6
    for _ in range(3):
        d_lam, d_q = jnp.asarray(rng.normal(size=lam.shape)), jnp.asarray(rng.normal(size=q.shape))
        fd_lam = (float(f(lam + h * d_lam, q)) - float(f(lam - h * d_lam, q))) / (2 * h)
        fd_q = (float(f(lam, q + h * d_q)) - float(f(lam, q - h * d_q))) / (2 * h)
        assert fd_lam == pytest.approx(float(jnp.sum(g_lam * d_lam)), rel=1e-8)
        assert fd_q == pytest.approx(float(jnp.sum(g_q * d_q)), rel=1e-8)


def test_computed_apart_is_fn_and_keeps_a_nan_input_loud():
    """computed_apart(fn, ...) gives fn's values (same pytree, None leaves included) and its gradient; with a NaN
    in the probed element every float output is NaN (the branch that is not fn), so the guard still sees it."""

    def fn(x, y):
        return {"a": jnp.sin(x) * y, "b": [x + 1.0, jnp.cumsum(y)], "none": None, "n": jnp.sum(x > 0)}

    x = jnp.linspace(0.1, 1.0, 7)
    y = jnp.cos(x)
    out, ref = jax.jit(lambda x, y: computed_apart(fn, x, y))(x, y), jax.jit(fn)(x, y)
    assert jax.tree.structure(out) == jax.tree.structure(ref)
    for a, b in zip(jax.tree.leaves(out), jax.tree.leaves(ref), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-15)
    g = jax.grad(lambda x: jnp.sum(computed_apart(fn, x, y)["a"]))(x)
    np.testing.assert_allclose(g, jnp.cos(x) * y, rtol=1e-14)
    bad = computed_apart(fn, x.at[0].set(jnp.nan), y)
    assert all(bool(jnp.all(jnp.isnan(a))) for a in (bad["a"], *bad["b"]))
    assert int(bad["n"]) == 0
