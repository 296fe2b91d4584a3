"""Remeshing and interpolation as fixed gather stencils on padded arrays.

A particle that started at node i and moved by lam cells (|lam| < 1 per axis) gives W(s - lam) of its quantity
to node i + s. Remeshing is therefore the gather Q_j = sum_s W(s - lam_{j-s}) Q_{j-s} over the shifts of the
kernel, and interpolation of a grid field to the particle is f_p = sum_s W(s - lam_p) f_{p+s}: the same weights
read in the other direction, so the conservative "share" of a grid source (see `step.py`) is exact.

Each field is zero-padded once by the kernel radius and each term reads a static window of it (the values of a
zero-filled shift, without a pad per term). The arrays are padded with ghost layers: what the outermost ghost
layers get or lose is wrong, and the caller refills or discards them. The sum over multi-dimensional shifts is taken in
pairs {s, t} = {(a, b), (b, a)}, so that a scene symmetric about the diagonal stays symmetric to the last bit
(floating-point addition is commutative, not associative).

Derivatives. Remeshing and interpolation with the same weights are each other's transpose in the transported
quantity, so their derivatives are written with each other (`_gathered`): the transpose that reverse mode needs is
then the other's static-window gather, not the sum of padded copies that transposing each window gives (one pad,
a select per element, per shift). The derivative in the displacement is the same gather with the kernel's slope on
one axis. Forward mode evaluates the same rules, so `jax.jvp` and `jax.grad` agree; the values are unchanged.
"""

from __future__ import annotations

import abc
import functools
import itertools

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from .kernels import AbstractKernel
from .linear import linear_call, linear_in_second


def shift(a: Array, offset: tuple[int, ...], first_axis: int) -> Array:
    """out[j] = a[j - offset] along the axes from `first_axis`, zero-filled (static pad + slice: fuses well)."""
    if all(o == 0 for o in offset):
        return a
    width = [(0, 0)] * a.ndim
    index = [slice(None)] * a.ndim
    for k, o in enumerate(offset):
        ax = first_axis + k
        width[ax] = (abs(o), abs(o))
        index[ax] = slice(abs(o) - o, abs(o) - o + a.shape[ax])
    return jnp.pad(a, width)[tuple(index)]


def _swapped(key: tuple[int, ...]) -> tuple[int, ...]:
    """A 2D shift's image under the swap of the two axes."""
    return tuple(reversed(key)) if len(key) == 2 else key


def symmetric_sum(terms: dict[tuple[int, ...], Array], mirror=_swapped) -> Array:
    """Sum terms keyed by shift (or any key with a `mirror` image) so that swapping the two axes of every key
    gives the same bits: each term is added to its mirror's first (addition commutes, it does not associate)."""
    done: set[tuple[int, ...]] = set()
    total = None
    for key in sorted(terms, key=lambda k: (tuple(sorted(k)), k)):
        if key in done:
            continue
        partner = mirror(key)
        done.update({key, partner})
        group = terms[key] if partner == key or partner not in terms else terms[key] + terms[partner]
        total = group if total is None else total + group
    assert total is not None
    return total


Weights = tuple[tuple[Array, ...], ...]
"""W(s - lam) per axis (outer) and per shift s = -R .. R (inner), each on the grid padded by R."""


def kernel_weights(kernel: AbstractKernel, lam: Float[Array, " d *grid"]) -> Weights:
    """W(s - lam) per axis and shift on lam's grid padded by the kernel radius (with lam = 0 there: remeshing
    multiplies those by zero-padded quantities). Stacked, which XLA computes once into memory instead of
    evaluating the kernel polynomials inside every one of the (2R + 1)^d terms that use them."""
    r = kernel.radius
    lam_pad = jnp.pad(lam, [(0, 0)] + [(r, r)] * (lam.ndim - 1))
    w = jnp.stack([jnp.stack([kernel(s - lam_pad[a]) for s in kernel.shifts()]) for a in range(lam.shape[0])])
    return tuple(tuple(w[a, k] for k in range(w.shape[1])) for a in range(w.shape[0]))


def computed_apart(fn, *args):
    """fn(*args), compiled as its own computation, whose results XLA writes to memory before any consumer reads.

    XLA on CPU removes optimisation barriers before it fuses, and it fuses a cheap producer into every consumer:
    a stencil sum read at several offsets by several consumers is then recomputed in each (the limiter's step
    would be several times larger and slower). The branches of a conditional are compiled apart.
    The predicate is a NaN test of one input element, which XLA cannot fold; the other branch fills the outputs
    with NaN (zeros for integers), so a NaN input stays a NaN output for the guard to report, and only `fn` is
    compiled (with `fn` in both branches a program would hold two copies of it, e.g. of the limiter's fluxes at
    every level). Gradients and vmap pass through `lax.cond` as through `fn`."""
    probe = jax.tree.leaves(args)[0]
    probe = probe[(0,) * probe.ndim]

    def poisoned(*a):
        def fill(s):
            return jnp.full(s.shape, jnp.nan if jnp.issubdtype(s.dtype, jnp.inexact) else 0, s.dtype)

        return jax.tree.map(fill, jax.eval_shape(fn, *a))

    return jax.lax.cond(probe == probe, fn, poisoned, *args)


def pad_grid(a: Array, radius: int, first_axis: int) -> Array:
    """Zero-pad the axes from `first_axis` by `radius` on both sides."""
    width = [(0, 0)] * first_axis + [(radius, radius)] * (a.ndim - first_axis)
    return jnp.pad(a, width)


def window(padded: Array, offset: tuple[int, ...], first_axis: int, radius: int) -> Array:
    """out[j] = a[j - offset] (zero outside a), read from `padded` = a zero-padded by radius >= |offset|:
    the values of `shift(a, offset, first_axis)`, as one static slice."""
    index = [slice(None)] * padded.ndim
    for k, o in enumerate(offset):
        ax = first_axis + k
        index[ax] = slice(radius - o, padded.shape[ax] - radius - o)
    return padded[tuple(index)]


def product_weight(w: Weights, key: tuple[int, ...], offset: tuple[int, ...], radius: int) -> Array:
    """prod_a w[a][key_a] read at offset (see `window`): the tensor-product weight of shift `key`."""
    out = window(w[0][key[0] + radius], offset, 0, radius)
    for a in range(1, len(w)):
        out = out * window(w[a][key[a] + radius], offset, 0, radius)
    return out


def _terms(kernel: AbstractKernel, w: Weights, q: Array, sign: int) -> dict[tuple[int, ...], Array]:
    """The weighted, shifted terms of remeshing (sign +1) or interpolation (sign -1), keyed by shift.

    Remeshing shifts the products weight * q, interpolation shifts q: q is padded once and every term reads
    static windows of it and of the padded weights (one pad per call, not one per term)."""
    ndim = len(w)
    lead = q.ndim - ndim
    radius = kernel.radius
    q_pad = pad_grid(q, radius, lead)
    zero = (0,) * ndim
    out = {}
    for key in itertools.product(kernel.shifts(), repeat=ndim):
        if sign > 0:
            out[key] = product_weight(w, key, key, radius) * window(q_pad, key, lead, radius)
        else:
            out[key] = product_weight(w, key, zero, radius) * window(q_pad, tuple(-k for k in key), lead, radius)
    return out


def remesh(kernel: AbstractKernel, lam: Float[Array, " d *grid"], q: Float[Array, " *lead *grid"]) -> Array:
    """Remesh particle quantities (one particle per node, displaced by lam cells) onto the nodes.

    The quantity may have leading axes (stacked fields, vector components) before the grid axes: stacking all
    fields into one array lets one set of weights serve them all.
    """
    return _gathered(kernel)[0](lam, q)


def interpolate(kernel: AbstractKernel, lam: Float[Array, " d *grid"], f: Float[Array, " *lead *grid"]) -> Array:
    """Interpolate grid fields to the displaced particles with the same kernel weights as `remesh`."""
    return _gathered(kernel)[1](lam, f)


def _slope_weights(kernel: AbstractKernel, lam: Array, axis: int) -> Weights:
    """`kernel_weights` with the kernel's slope W'(s - lam) on `axis`: d/d lam_axis of the weights is minus these."""
    w = kernel_weights(kernel, lam)
    slope = kernel_weights(_Slope(kernel), lam)
    return tuple(slope[a] if a == axis else w[a] for a in range(len(w)))


def _lead_sum(a: Array, ndim: int) -> Array:
    """Sum over the leading (stacked field) axes down to the `ndim` grid axes."""
    return jnp.sum(a, axis=tuple(range(a.ndim - ndim))) if a.ndim > ndim else a


@functools.cache
def _gathered(kernel: AbstractKernel):
    """remesh(lam, q) and interpolate(lam, f) for one kernel, with their derivatives written as gathers.

    In q (f) each is linear with the other as its transpose (`linear_call`). In lam: remesh's tangent is
    -sum_a remesh with the slope on axis a of q lam_dot_a (a linear map whose transpose is the interpolation
    with that slope, times q); interpolation's is -sum_a lam_dot_a interp_a'(f), elementwise in lam_dot.
    """

    def remesh_w(w: Weights, q):
        return symmetric_sum(_terms(kernel, w, q, +1))

    def interp_w(w: Weights, f):
        return symmetric_sum(_terms(kernel, w, f, -1))

    def remesh_lin(lam, q):
        return remesh_w(kernel_weights(kernel, lam), q)

    def interp_lin(lam, f):
        return interp_w(kernel_weights(kernel, lam), f)

    def remesh_slope(res, lam_dot):
        lam, q = res
        terms = [remesh_w(_slope_weights(kernel, lam, a), q * lam_dot[a]) for a in range(lam.shape[0])]
        return -functools.reduce(jnp.add, terms)

    def remesh_slope_t(res, ct):
        lam, q = res
        d = lam.shape[0]
        return -jnp.stack([_lead_sum(q * interp_w(_slope_weights(kernel, lam, a), ct), d) for a in range(d)])

    def remesh_add_lam(lam, q, lam_dot, t):
        return t + linear_call(remesh_slope, remesh_slope_t, (lam, q), lam_dot)

    def interp_add_lam(lam, f, lam_dot, t):
        slopes = [interp_w(_slope_weights(kernel, lam, a), f) for a in range(lam.shape[0])]
        return t - functools.reduce(jnp.add, [lam_dot[a] * slopes[a] for a in range(lam.shape[0])])

    remesh_fn = linear_in_second(remesh_lin, interp_lin, remesh_add_lam)
    interp_fn = linear_in_second(interp_lin, remesh_lin, interp_add_lam)
    return remesh_fn, interp_fn


class _Slope(eqx.Module):
    """The derivative W' of a kernel, evaluated as `jax.jvp` evaluates it (so its kinks give what AD gave)."""

    kernel: AbstractKernel

    @property
    def radius(self) -> int:
        return self.kernel.radius

    def __call__(self, x):
        return jax.jvp(self.kernel, (x,), (jnp.ones_like(x),))[1]

    def shifts(self) -> tuple[int, ...]:
        return self.kernel.shifts()


class AbstractRemesher(eqx.Module):
    """How a step remeshes the conserved particle quantities; `kernel` also serves interpolation."""

    kernel: eqx.AbstractVar[AbstractKernel]

    @property
    def limiter_radius(self) -> int:
        """Cells beyond the kernel's reach that a remeshed node depends on (a flux limiter's neighbours)."""
        return 0

    @property
    def repair_radius(self) -> int:
        """Cells that a repaired particle depends on, before it is remeshed (0: no repair)."""
        return 0

    @property
    def compiles_slowly(self) -> bool:
        """Whether the level steps of a two-level program run their stages as loops (`LevelSolver.loop_stages`)."""
        return False

    @abc.abstractmethod
    def remesh_conserved(
        self,
        lam: Array,
        conserved: Array,
        n_mom: int,
        extra: Array | None = None,
        volumes: Array | None = None,
        particle_volumes: Array | None = None,
    ):
        """Remesh stacked (m, m u, m E) and, with the plain kernel, the stacked `extra` fields; `volumes` are the
        cell volumes of the padded grid and `particle_volumes` the particles' own (for limiters that compare
        densities).

        Returns (conserved, extra) on the nodes (extra is None if not given).
        """

    @abc.abstractmethod
    def repair(
        self,
        mass: Array,
        mom0: Array,
        ener0: Array,
        mom: Array,
        ener: Array,
        groups: Array | None = None,
        inert: Array | None = None,
    ) -> tuple[Array, Array]:
        """(m u, m E) of particles after an update from (mom0, ener0), made fit for this remesher (see
        `repair.py`; `groups` splits the particles into two groups repaired apart, the `inert` ones take no
        part); the identity for remeshers that do not promise admissible states."""


class KernelRemesher(AbstractRemesher):
    """Plain remeshing with one kernel (M'4 by default)."""

    kernel: AbstractKernel

    def repair(self, mass, mom0, ener0, mom, ener, groups=None, inert=None):
        return mom, ener

    def remesh_conserved(self, lam, conserved, n_mom, extra=None, volumes=None, particle_volumes=None):
        if extra is None:
            return remesh(self.kernel, lam, conserved), None
        both = remesh(self.kernel, lam, jnp.concatenate([conserved, extra]))
        return both[: conserved.shape[0]], both[conserved.shape[0] :]
