"""Uniform Cartesian grids in 1D and 2D: the identity mapping."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .. import operators
from ..errors import InputError
from .base import AbstractGeometry, RowWindow, _masked, node_rows, rows
from .registry import GeometrySpec, GridKey


class Cartesian(AbstractGeometry):
    """A box [lo, hi] per axis with n cells per axis; cell-centred. With a `window`, the slab of rows (axis 0)
    that one device holds (`sharding.py`); n, lo and hi still describe the whole box."""

    n: tuple[int, ...]
    lo: tuple[float, ...]
    hi: tuple[float, ...]
    window: RowWindow | None = None

    operator_radius = operators.CENTRAL_RADIUS
    block_is_disc = False

    def __check_init__(self):
        if not (len(self.n) == len(self.lo) == len(self.hi)):
            raise InputError("grid.n, grid.lo and grid.hi must have the same length")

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
        return node_rows(self.window, np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1))

    def output_coords(self) -> dict[str, np.ndarray]:
        x = np.asarray(self.centres(0))
        return {"x": x[0]} if self.ndim == 1 else {"x": x[0], "y": x[1]}

    def map_cut(self, x, y):
        """The middle column of axis 1: the profile along x at the centre's y."""
        j = self.shape[1] // 2
        return j, x[:, j], f"y = {y[0, j]:.4g}"

    @property
    def logical_axes(self):
        return tuple(zip(self.lo, self.hi, self.n, strict=True))

    @property
    def block_box(self):
        return tuple(zip(self.lo, self.hi, self.n, strict=True))

    def block_spans(self, cells, ratio):
        return tuple((ratio, i0, i1 - i0, n) for (i0, i1), n in zip(cells, self.n, strict=True))

    def refine(self, axes):
        """The box of the block's coarse cells, with `n_fine` cells per axis."""
        h = self.spacing
        lo = tuple(l + ax.start * dx for l, ax, dx in zip(self.lo, axes, h, strict=True))
        hi = tuple(l + (ax.start + ax.count) * dx for l, ax, dx in zip(self.lo, axes, h, strict=True))
        return Cartesian(tuple(ax.n_fine for ax in axes), lo, hi)

    def check_cut(self, count, ghost):
        pass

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


def _hi_above_lo(grid) -> None:
    if not all(h > l for l, h in zip(grid.lo, grid.hi, strict=True)):
        got = f"lo={list(grid.lo)!r}, hi={list(grid.hi)!r}"
        raise InputError(f"grid.hi: each entry must be > the grid.lo entry, got {got}")


def _yt_axes(nodes, grid) -> tuple[str, list[list[float]]]:
    """yt's Cartesian layout: the nodes' extent per axis, one cell on [0, 1] along the axes yt has beyond ours."""
    nodes = np.asarray(nodes)
    axes = [[float(nodes[..., a].min()), float(nodes[..., a].max())] for a in range(nodes.shape[-1])]
    return "cartesian", axes + [[0.0, 1.0]] * (3 - len(axes))


def _spec(d: int) -> GeometrySpec:
    return GeometrySpec(
        name=f"cartesian{d}d",
        description=f"a box [lo, hi] of {d} ax{'i' if d == 1 else 'e'}s, the identity mapping",
        dim=d,
        n_axes=d,
        keys={"lo": GridKey("floats", "lower corner, one number per axis"), "hi": GridKey("floats", "upper corner")},
        build=lambda g: Cartesian(tuple(g.n), tuple(g.lo), tuple(g.hi)),
        coords=("x", "y")[:d],
        example={"n": [8] * d, "lo": [0.0] * d, "hi": [1.0] * d},
        check=_hi_above_lo,
        yt_axes=_yt_axes,
    )


SPECS = (_spec(1), _spec(2))
