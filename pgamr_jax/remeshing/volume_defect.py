"""Conservative correction of the remeshed volume defect on grids whose cell volumes vary (polar, radial).

Remeshing the particles' extensive quantities Q_p = q V_p onto node j gives Q_j = q V^r_j for a uniform state,
where V^r_j = sum_p V_p W_jp is the remeshed particle volume. Dividing by the cell volume V_j (which keeps the
mass exactly) then turns the defect d_j = V^r_j - V_j into a density error. On a Cartesian grid d = 0 for any
translation (the kernel is a partition of unity and the volumes are equal), but on a polar grid M'4 does not
reproduce the angular variation of the logical displacement (d ~ U dt cos(theta) dtheta^2 / 6 per cell), and at
r = 0 it does not reproduce the kink of the folded volumes |r| (a first-order defect in the first rings).

The correction moves the defect's volume between neighbouring nodes with its content:
    Q'_j = Q_j - sum_faces G_f q_f,   sum_faces G_f (outward) = d_j,   q_f = Q / V^r of the donor node,
so it is conservative (a difference of face fluxes) and keeps a uniform state exactly: Q'_j = q (V^r_j - d_j) =
q V_j. The fluxes are the smallest that a prefix sum gives, no Poisson solve: per ring the angular part of the
defect (its zero-mean residual) moves along the ring (a periodic cumulative sum of zero mean), and the rings'
totals move along r from the origin, where the face has no area (zero flux), out through the outer face (a flux
of the size of the whole grid's defect, which leaves through the boundary as the deposits into the outer ghost
rows do). For a field of r only the angular part is zero, so a symmetric polar run stays its radial1d model.

In smooth flow d is a truncation error, so the correction is one too; where particles compress (shocks) and at
the origin it is of the size of the displacement. The donor (upwind) face value keeps q's range.
"""

from __future__ import annotations

import jax.numpy as jnp
from jaxtyping import Array, Float

from ..boundary import set_slab


def _ratio(num: Array, den: Array) -> Array:
    """num / den where den > 0, else 0 (outer ghost nodes that no particle reached); a safe gradient."""
    ok = den > 0.0
    return jnp.where(ok, num / jnp.where(ok, den, 1.0), 0.0)


def _upwind(flux: Array, below: Array, above: Array) -> Array:
    """The flux times the donor's density: `below` where the flux leaves it (flux > 0), else `above`."""
    return flux * jnp.where(flux > 0.0, below, above)


def corrected(
    conserved: Float[Array, " q *padded"],
    remeshed_volume: Float[Array, " *padded"],
    volumes: Float[Array, " *padded"],
    ghost: int,
    preceding=None,
    zero_face=None,
    inner_face=None,
) -> Float[Array, " q *padded"]:
    """The stacked remeshed extensive fields with the volume defect moved conservatively (see the module).

    Grid axis 0 is r (rows ghost .. -ghost are the interior, the face below the first is r = 0 unless
    `preceding` says otherwise), an optional axis 1 is a whole periodic circle (its interior columns).
    `preceding(total)` returns the defect of the rows before this slab from this slab's total (sharded grids),
    or None (the grid starts at the origin).
    `zero_face` (an interior face index of axis 0, face k below row k; traced or static) moves the face through
    which no defect passes from the first to that one: the rows below it send their defect down and out, the rows
    above send it up, and neither side's fluxes depend on the other's defects. At `inner_face` (-1: none) the flux
    takes its content from the row below, whatever its sign. A fine level splits the sum so at the fronts of its
    open sides' ghosts (`LevelSolver.defect_split`).
    The ghost nodes are returned as they came (the boundary conditions refill them)."""
    g = ghost
    n_r = conserved.shape[1] - 2 * g
    angular = conserved.ndim == 3
    cols = (slice(g, -g),) if angular else ()
    band = (slice(g - 1, g + n_r + 1),) + cols  # the interior rows and one neighbour row on each side
    q = _ratio(conserved[(slice(None),) + band], remeshed_volume[band])
    inner = (slice(None), slice(1, -1))
    d = (remeshed_volume - volumes)[(slice(g, g + n_r),) + cols]

    ring = jnp.sum(d, axis=1) if angular else d
    before = None if preceding is None else preceding(jnp.sum(ring))
    start = jnp.zeros((1,), d.dtype) if before is None else jnp.reshape(before, (1,)).astype(d.dtype)
    if zero_face is None:
        faces = jnp.concatenate([start, start + jnp.cumsum(ring)])  # faces -1/2 .. n_r - 1/2 of the rows
    else:  # sums of the rows on each side alone (not a difference of two prefix sums): no round-off crosses it
        above = jnp.arange(n_r) >= zero_face
        up = jnp.cumsum(jnp.where(above, ring, 0.0))
        down = jnp.cumsum(jnp.where(above, 0.0, ring)[::-1])[::-1]
        faces = jnp.concatenate([jnp.zeros((1,), d.dtype), up]) - jnp.concatenate([down, jnp.zeros((1,), d.dtype)])
    if angular:
        n_t = d.shape[1]
        faces = jnp.broadcast_to(faces[:, None] / n_t, (n_r + 1, n_t))
        residual = d - ring[:, None] / n_t
        along = jnp.cumsum(residual, axis=1)
        along = along - jnp.mean(along, axis=1, keepdims=True)  # face j + 1/2 at j; periodic, of zero mean
    radial = _upwind(faces[None], q[:, :-1], q[:, 1:])
    if inner_face is not None:
        at = (jnp.arange(n_r + 1) == inner_face).reshape((1, -1) + (1,) * (faces.ndim - 1))
        radial = jnp.where(at, faces[None] * q[:, :-1], radial)
    change = radial[:, 1:] - radial[:, :-1]
    if angular:
        q_in = q[inner]
        tangential = _upwind(along[None], q_in, jnp.roll(q_in, -1, axis=2))
        change = change + tangential - jnp.roll(tangential, 1, axis=2)
    index = (slice(None), slice(g, g + n_r)) + cols
    return set_slab(conserved, index, conserved[index] - change)
