"""Uniform Cartesian grids in 1D and 2D: the identity mapping."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .. import operators
from .base import AbstractGeometry, RowWindow, _masked, rows


class Cartesian(AbstractGeometry):
    """A box [lo, hi] per axis with n cells per axis; cell-centred. With a `window`, the slab of rows (axis 0)
    that one device holds (`sharding.py`); n, lo and hi still describe the whole box."""

    n: tuple[int, ...]
    lo: tuple[float, ...]
    hi: tuple[float, ...]
    window: RowWindow | None = None

    operator_radius = operators.CENTRAL_RADIUS

    def __check_init__(self):
        if not (len(self.n) == len(self.lo) == len(self.hi)):
            raise ValueError("grid.n, grid.lo and grid.hi must have the same length")

    @property
    def name(self) -> str:
        return f"cartesian{len(self.n)}d"

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(self.n) if self.window is None else (self.window.count,) + tuple(self.n[1:])

    @property
    def vector_dim(self) -> int:
        return len(self.n)

    @property
    def spacing(self) -> tuple[float, ...]:
        return tuple((h - l) / n for l, h, n in zip(self.lo, self.hi, self.n, strict=True))

    def centres(self, ghost: int) -> Float[Array, " d *padded"]:
        axes = [
            l + (np.arange(-ghost, n + ghost) + 0.5) * dx
            for l, n, dx in zip(self.lo, self.n, self.spacing, strict=True)
        ]
        return rows(self.window, jnp.stack(jnp.meshgrid(*[jnp.asarray(a) for a in axes], indexing="ij")), ghost, 1)

    def output_nodes(self) -> np.ndarray:
        """The corners lo + i dx (i = 0 .. n per axis) of the whole box."""
        axes = [np.linspace(l, h, n + 1) for l, h, n in zip(self.lo, self.hi, self.n, strict=True)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)

    def volumes(self, ghost: int) -> Float[Array, " *padded"]:
        shape = tuple(n + 2 * ghost for n in self.shape)
        return jnp.full(shape, float(np.prod(self.spacing)))

    def logical_displacement(self, delta, ghost):
        h = jnp.asarray(self.spacing).reshape((-1,) + (1,) * self.ndim)
        return delta / h

    def gradient(self, f):
        return jnp.stack([operators.central(f, a, h) for a, h in enumerate(self.spacing)])

    def divergence(self, v):
        out = operators.central(v[0], 0, self.spacing[0])
        for a in range(1, self.ndim):
            out = out + operators.central(v[a], a, self.spacing[a])
        return out

    def axis_flux_divergence(self, flux, axis, lead=0):
        return operators.face_divergence(flux, axis + lead) / self.spacing[axis]

    def axis_spacing(self, axis, ghost):
        return jnp.asarray(self.spacing[axis])

    def length_scale(self, ghost):
        shape = tuple(n + 2 * ghost for n in self.shape)
        return jnp.full(shape, min(self.spacing))

    def stable_dt(self, u, c, mask=None):
        """Unsplit limit: the sum over axes of (|u_a| + c) / h_a, so 2D is as safe as 1D."""
        rates = [(jnp.abs(u[a]) + c) / h for a, h in enumerate(self.spacing)]
        total = rates[0]
        for r in rates[1:]:
            total = total + r
        return 1.0 / jnp.max(_masked(total, mask))
