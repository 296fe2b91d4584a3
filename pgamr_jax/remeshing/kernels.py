"""Remeshing kernels.

A kernel is a small final Module that evaluates its weights W(s - lam) for the integer shifts s of a fixed
gather stencil. Particles start every step at cell centres and move by lam cells with |lam| < 1, so a kernel of
radius R sends a particle only to the nodes s = -R .. R around its origin: remeshing is a gather over 2R + 1
shifts per axis, with no scatter. Each kernel declares `radius`, from which ghost widths and zone widths are
derived.
"""

import abc

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float


class AbstractKernel(eqx.Module):
    """A 1D remeshing / interpolation kernel W with compact support |x| < radius (in cells)."""

    radius: eqx.AbstractClassVar[int]
    nonnegative: eqx.AbstractClassVar[bool]
    """Whether every weight is >= 0 (then remeshing keeps rho e >= 0: a positive limiter's base)."""

    @abc.abstractmethod
    def __call__(self, x: Float[Array, "..."]) -> Float[Array, "..."]:
        """Kernel value at offset x (in cells)."""

    def shifts(self) -> tuple[int, ...]:
        """The integer shifts of the gather stencil: -radius .. radius."""
        return tuple(range(-self.radius, self.radius + 1))

    def weights(self, lam: Float[Array, "..."]) -> dict[int, Array]:
        """Weights W(s - lam) that a particle displaced by lam cells gives to the node at shift s."""
        return {s: self(s - lam) for s in self.shifts()}


class MPrime4(AbstractKernel):
    """Monaghan's M'4: interpolating, C1, reproduces quadratics; weights can be negative (min -2/27)."""

    radius = 2
    nonnegative = False

    def __call__(self, x: Float[Array, "..."]) -> Float[Array, "..."]:
        a = jnp.abs(x)
        inner = 1.0 - 2.5 * a**2 + 1.5 * a**3
        outer = 0.5 * (2.0 - a) ** 2 * (1.0 - a)
        return jnp.where(a <= 1.0, inner, jnp.where(a < 2.0, outer, jnp.zeros_like(a)))


class CubicBSpline(AbstractKernel):
    """The cubic B-spline M4: all weights >= 0 (so remeshing keeps rho e >= 0), but smoothing, not interpolating."""

    radius = 2
    nonnegative = True

    def __call__(self, x: Float[Array, "..."]) -> Float[Array, "..."]:
        a = jnp.abs(x)
        inner = 2.0 / 3.0 - a**2 + 0.5 * a**3
        outer = (2.0 - a) ** 3 / 6.0
        return jnp.where(a <= 1.0, inner, jnp.where(a < 2.0, outer, jnp.zeros_like(a)))


class LinearHat(AbstractKernel):
    """The hat (cloud-in-cell) kernel 1 - |x|: weights >= 0 and interpolating (the identity for particles that
    have not moved), first order. The positive base of the flux-corrected remesh (see `positive.py`)."""

    radius = 1
    nonnegative = True

    def __call__(self, x: Float[Array, "..."]) -> Float[Array, "..."]:
        return jnp.maximum(1.0 - jnp.abs(x), 0.0)
