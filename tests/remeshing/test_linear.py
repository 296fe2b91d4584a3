"""The batching rule of `linear_call`: the remesh and interpolation (whose derivatives are linear calls with a
hand-written transpose) under vmap, jacfwd, vmap of a gradient and a gradient of a vmap, against the same stencil
sums differentiated automatically.

Why: without the rule, jax.jacfwd (the linear stability map, the zone-2 Jacobian tests) and vmap of gradients of
anything that remeshes fail; with a wrong rule they would give another Jacobian. The two forms add the same
products in another order, so they agree to round-off (atol 1e-13 on O(1) values), not bitwise.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pgamr_jax.remeshing import MPrime4, plain

KERNEL = MPrime4()
SHAPE = (9, 8)
ATOL = 1e-13


def _reference(lam, q):
    return plain.symmetric_sum(plain._terms(KERNEL, plain.kernel_weights(KERNEL, lam), q, +1))


def _ours(lam, q):
    return plain.remesh(KERNEL, lam, q)


def _inputs(batch: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    lam = jnp.asarray(rng.uniform(-0.9, 0.9, (batch, len(SHAPE)) + SHAPE))
    q = jnp.asarray(rng.normal(size=(batch, 2) + SHAPE))
    return lam, q


def _loss(fn, lam, q):
    return jnp.sum(jnp.sin(fn(lam, q)) * fn(lam, q))


@pytest.mark.parametrize(
    "transform",
    [
        pytest.param(lambda fn: jax.vmap(fn), id="vmap"),
        pytest.param(lambda fn: jax.vmap(jax.grad(functools.partial(_loss, fn), argnums=(0, 1))), id="vmap_of_grad"),
        pytest.param(
            lambda fn: jax.grad(lambda lam, q: jnp.sum(jax.vmap(functools.partial(_loss, fn))(lam, q)), argnums=(0, 1)),
            id="grad_of_vmap",
        ),
    ],
)
def test_batched_transforms_match_automatic_differentiation(transform):
    lam, q = _inputs(3)
    ours, reference = jax.jit(lambda: (transform(_ours)(lam, q), transform(_reference)(lam, q)))()
    for a, b in zip(jax.tree.leaves(ours), jax.tree.leaves(reference), strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=ATOL)


@pytest.mark.parametrize("argnum", [0, 1], ids=["displacement", "quantity"])
def test_forward_and_reverse_jacobians_agree(argnum):
    """jacfwd (vmap of the jvp: the batched linear call) and jacrev (vmap of the batched transpose) of the remesh
    equal the automatic Jacobian of the stencil sums."""
    lam, q = (a[0] for a in _inputs(1, seed=1))
    q = q[:1]
    got_fwd = jax.jit(jax.jacfwd(_ours, argnums=argnum))(lam, q)
    got_rev = jax.jit(jax.jacrev(_ours, argnums=argnum))(lam, q)
    want = jax.jit(jax.jacfwd(_reference, argnums=argnum))(lam, q)
    np.testing.assert_allclose(got_fwd, want, rtol=0, atol=ATOL)
    np.testing.assert_allclose(got_rev, want, rtol=0, atol=ATOL)
