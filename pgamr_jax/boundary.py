"""Ghost layers: boundary conditions as ghost particles.

Before each evaluation on the grid the padded arrays get their ghost layers filled, axis by axis (corners take
the value of the later axis' rule applied to the earlier axis' ghosts). Ghost cells become ghost particles that
move and are remeshed like interior ones; what they deposit into the interior is the boundary flux, what the
interior deposits into the ghosts is discarded. Clipping deposits at the last cell instead destroys the solution
at inflow and outflow boundaries (a known hazard from the 1D prototype, DESIGN.md).

Each condition is a small Module; `GridFields` is what they fill: density, momentum (vector components first),
total energy, and the ratio of remeshed particle volume to cell volume used by the conservative source share.
"""

from __future__ import annotations

import abc
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from .physics import Params, total_energy


class GridFields(eqx.Module):
    """Padded grid fields that boundary conditions fill."""

    rho: Float[Array, " *padded"]
    mom: Float[Array, " d *padded"]
    ener: Float[Array, " *padded"]
    ratio: Float[Array, " *padded"]


def _slab(axis: int, start: int | None, stop: int | None, ndim: int, lead: int = 0):
    idx = [slice(None)] * (lead + ndim)
    idx[lead + axis] = slice(start, stop)
    return tuple(idx)


def set_slab(a: Array, index: tuple, value) -> Array:
    """`a.at[index].set(value)` for an index of static ints and unit-step slices, as one dynamic_update_slice.

    `.at[].set` lowers to a scatter, which XLA on CPU turned into a select over the whole padded array for every
    ghost slab; an update slice is written in place. The values are the same."""
    index = tuple(index) + (slice(None),) * (a.ndim - len(index))
    starts, shape = [], []
    for i, n in zip(index, a.shape, strict=True):
        if isinstance(i, slice):
            start, stop, step = i.indices(n)
            if step != 1:
                raise ValueError("set_slab: slices of unit step only")
            starts.append(start)
            shape.append(stop - start)
        else:
            starts.append(i % n)
            shape.append(1)
    value = jnp.broadcast_to(jnp.asarray(value, a.dtype), _squeezed(shape, index))
    return jax.lax.dynamic_update_slice(a, value.reshape(shape), starts)


def _squeezed(shape: list[int], index: tuple) -> tuple[int, ...]:
    """The shape that a[index] has (the int axes dropped)."""
    return tuple(n for n, i in zip(shape, index, strict=True) if isinstance(i, slice))


def _map_scalars(fields: GridFields, fn) -> GridFields:
    """Apply fn(array, lead) to every field (lead = number of component axes before the grid axes)."""
    return GridFields(fn(fields.rho, 0), fn(fields.mom, 1), fn(fields.ener, 0), fn(fields.ratio, 0))


class AbstractBoundary(eqx.Module):
    """A condition for one side ("lo" or "hi") of one logical axis."""

    @abc.abstractmethod
    def fill(self, fields: GridFields, axis: int, side: str, ghost: int, t, centres, params: Params) -> GridFields:
        """Return fields with the ghost layers of (axis, side) set."""

    def image_sources(self, a: Array, axis: int, side: str, ghost: int, lead: int) -> Array:
        """Ghost-layer values of a source field: kept as computed, except where the ghosts are images of
        interior cells that the grid operators cannot see as such (periodic copies; the polar fold)."""
        return a


def _interior_count(a: Array, axis: int, lead: int, ghost: int) -> int:
    return a.shape[lead + axis] - 2 * ghost


def _periodic(a: Array, axis: int, side: str, ghost: int, lead: int) -> Array:
    n = _interior_count(a, axis, lead, ghost)
    nd = a.ndim - lead
    if side == "lo":
        return set_slab(a, _slab(axis, 0, ghost, nd, lead), a[_slab(axis, n, n + ghost, nd, lead)])
    return set_slab(a, _slab(axis, n + ghost, None, nd, lead), a[_slab(axis, ghost, 2 * ghost, nd, lead)])


class Periodic(AbstractBoundary):
    """Ghosts are copies of the cells on the opposite side."""

    def fill(self, fields, axis, side, ghost, t, centres, params):
        return _map_scalars(fields, lambda a, lead: _periodic(a, axis, side, ghost, lead))

    def image_sources(self, a, axis, side, ghost, lead):
        return _periodic(a, axis, side, ghost, lead)


def _mirror(a: Array, axis: int, side: str, ghost: int, lead: int) -> Array:
    n = _interior_count(a, axis, lead, ghost)
    nd = a.ndim - lead
    if side == "lo":
        src = jnp.flip(a[_slab(axis, ghost, 2 * ghost, nd, lead)], axis=lead + axis)
        return set_slab(a, _slab(axis, 0, ghost, nd, lead), src)
    src = jnp.flip(a[_slab(axis, n, n + ghost, nd, lead)], axis=lead + axis)
    return set_slab(a, _slab(axis, n + ghost, None, nd, lead), src)


class Reflect(AbstractBoundary):
    """A wall or symmetry plane: mirror images, with the normal momentum component reversed."""

    def fill(self, fields, axis, side, ghost, t, centres, params):
        out = _map_scalars(fields, lambda a, lead: _mirror(a, axis, side, ghost, lead))
        nd = fields.rho.ndim
        sl = (axis,) + _slab(axis, 0, ghost, nd) if side == "lo" else (axis,) + _slab(axis, -ghost, None, nd)
        mom = set_slab(out.mom, sl, -out.mom[sl])
        return GridFields(out.rho, mom, out.ener, out.ratio)


class Outflow(AbstractBoundary):
    """Zero gradient: ghosts repeat the edge cell."""

    def fill(self, fields, axis, side, ghost, t, centres, params):
        def fn(a, lead):
            n = _interior_count(a, axis, lead, ghost)
            nd = a.ndim - lead
            # set_slab broadcasts the edge layer over the ghost layers
            if side == "lo":
                return set_slab(a, _slab(axis, 0, ghost, nd, lead), a[_slab(axis, ghost, ghost + 1, nd, lead)])
            edge = a[_slab(axis, n + ghost - 1, n + ghost, nd, lead)]
            return set_slab(a, _slab(axis, n + ghost, None, nd, lead), edge)

        return _map_scalars(fields, fn)


def _fold(a: Array, axis: int, ghost: int, lead: int, theta_axis: int) -> Array:
    """Ghost rows -1-k of `axis` (lo side) = rows k rotated by half a turn along `theta_axis`."""
    nd = a.ndim - lead
    src = jnp.flip(a[_slab(axis, ghost, 2 * ghost, nd, lead)], axis=lead + axis)
    n_theta = a.shape[lead + theta_axis] - 2 * ghost
    inner = _slab(theta_axis, ghost, ghost + n_theta, nd, lead)
    rotated = jnp.roll(src[inner], n_theta // 2, axis=lead + theta_axis)
    dest = list(_slab(axis, 0, ghost, nd, lead))
    dest[lead + theta_axis] = slice(ghost, ghost + n_theta)
    return set_slab(a, tuple(dest), rotated)


class AxisFold(AbstractBoundary):
    """The polar origin: ghost rows below r = 0 are the first rows rotated by pi (Cartesian vectors unchanged).

    The theta ghost columns are filled afterwards by the periodic condition of the theta axis.
    """

    theta_axis: int = eqx.field(static=True, default=1)

    def fill(self, fields, axis, side, ghost, t, centres, params):
        if side != "lo":
            raise ValueError("AxisFold applies at the lower radial edge only")
        return _map_scalars(fields, lambda a, lead: _fold(a, axis, ghost, lead, self.theta_axis))

    def image_sources(self, a, axis, side, ghost, lead):
        return _fold(a, axis, ghost, lead, self.theta_axis)


StateFn = Callable[[Array, Array, Params], tuple[Array, Array, Array]]
"""(t, x (d, *slab) physical centres, params) -> (rho, u (d, *slab), p): a prescribed state."""


class Inflow(AbstractBoundary):
    """A prescribed (possibly time-dependent) state in the ghost cells."""

    state: StateFn = eqx.field(static=True)

    def fill(self, fields, axis, side, ghost, t, centres, params):
        nd = fields.rho.ndim
        sl = _slab(axis, 0, ghost, nd) if side == "lo" else _slab(axis, -ghost, None, nd)
        x = centres[(slice(None),) + sl]
        rho, u, p = self.state(t, x, params)
        shape = fields.rho[sl].shape
        rho = jnp.broadcast_to(rho, shape)
        u = jnp.broadcast_to(u, (fields.mom.shape[0],) + shape)
        p = jnp.broadcast_to(p, shape)
        return GridFields(
            set_slab(fields.rho, sl, rho),
            set_slab(fields.mom, (slice(None),) + sl, rho * u),
            set_slab(fields.ener, sl, total_energy(params, rho, u, p)),
            set_slab(fields.ratio, sl, 1.0),
        )


def fill_ghosts(
    fields: GridFields,
    boundaries: tuple[tuple[AbstractBoundary, AbstractBoundary], ...],
    ghost: int,
    t,
    centres,
    params: Params,
) -> GridFields:
    """Fill every ghost layer, axis by axis, lo side then hi side."""
    for axis, (lo, hi) in enumerate(boundaries):
        fields = lo.fill(fields, axis, "lo", ghost, t, centres, params)
        fields = hi.fill(fields, axis, "hi", ghost, t, centres, params)
    return fields


def pad(a: Array, ghost: int, lead: int = 0) -> Array:
    """Zero-pad the grid axes of `a` with `ghost` layers (the boundary conditions fill them)."""
    width = [(0, 0)] * lead + [(ghost, ghost)] * (a.ndim - lead)
    return jnp.pad(a, width)


def interior(a: Array, ghost: int, lead: int = 0) -> Array:
    """The interior cells of a padded array."""
    idx = (slice(None),) * lead + (slice(ghost, -ghost),) * (a.ndim - lead)
    return a[idx]
