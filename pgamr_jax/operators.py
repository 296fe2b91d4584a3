"""Centred finite differences on padded arrays.

Every operator reads its neighbours by static slices and leaves its outermost `radius` layers zero (they have
no neighbour there); callers pad with enough ghost layers that those never reach the cells that matter. Each
operator declares its radius. The valid part is sliced and the result padded once, rather than each operand
shifted with zero fill: on XLA CPU every fused pad costs a select per element (docs/design-decisions.md, "Static
windows of once-padded arrays; fusion boundaries chosen, not hoped for").
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Float

CENTRAL_RADIUS = 1
"""Stencil radius (in cells) of `central`, `forward` and `face_divergence`."""


def _part(f: Array, axis: int, start: int, stop: int) -> Array:
    """f[start : n + stop] along `axis` (stop <= 0)."""
    index = [slice(None)] * f.ndim
    index[axis] = slice(start, f.shape[axis] + stop)
    return f[tuple(index)]


def _refill(d: Array, axis: int, lo: int, hi: int) -> Array:
    """Zero layers (lo, hi) around the valid part d along `axis`: back to the padded shape."""
    width = [(0, 0)] * d.ndim
    width[axis] = (lo, hi)
    return jnp.pad(d, width)


def central(f: Float[Array, "..."], axis: int, h: float) -> Float[Array, "..."]:
    """Second-order centred difference (f_{i+1} - f_{i-1}) / 2h along `axis`."""
    return _refill((_part(f, axis, 2, 0) - _part(f, axis, 0, -2)) / (2.0 * h), axis, 1, 1)


def forward(f: Float[Array, "..."], axis: int) -> Float[Array, "..."]:
    """Face difference f_{i+1} - f_i, stored at face i + 1/2."""
    return _refill(_part(f, axis, 1, 0) - _part(f, axis, 0, -1), axis, 0, 1)


def face_average(f: Float[Array, "..."], axis: int) -> Float[Array, "..."]:
    """Arithmetic mean (f_i + f_{i+1}) / 2, stored at face i + 1/2."""
    return _refill(0.5 * (_part(f, axis, 0, -1) + _part(f, axis, 1, 0)), axis, 0, 1)


def face_divergence(flux: Float[Array, "..."], axis: int) -> Float[Array, "..."]:
    """Difference of face fluxes F_{i+1/2} - F_{i-1/2} along `axis` (not yet divided by a volume)."""
    return _refill(_part(flux, axis, 1, 0) - _part(flux, axis, 0, -1), axis, 1, 0)


def component_sum(v: Float[Array, " d ..."]) -> Float[Array, "..."]:
    """v[0] + v[1] + ... over the leading (vector component) axis, unrolled: XLA on CPU turns a reduce over
    this short axis into a library fusion, several times slower than the plain sum in a loop fusion."""
    out = v[0]
    for k in range(1, v.shape[0]):
        out = out + v[k]
    return out
