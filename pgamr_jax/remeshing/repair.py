"""Conservative repair of particles whose internal energy the particle update drove below a floor.

Why: the positive remeshers keep the remeshed states admissible only if the particles are (`positive.py`), and
positivity can be lost before remeshing, in the Runge-Kutta update of (m u, m E). At the first step of LeBlanc the
first light particle is pushed by the heavy gas's pressure to several times the post-shock speed: a force without
the work that pays for it, since the centred energy flux div(P u) sees the heavy neighbour's velocity, not its
own. Its kinetic energy exceeds its total energy, so m E - |m u|^2 / 2m < 0, and its neighbours go negative
through the stage remesh. In cold gas (Noh) the internal energy is the small difference of two large numbers and
any O(dt^2) error in the kinetic energy makes it negative.

A particle p is repaired where eps_p = m E - |m u|^2 / 2m falls below FLOOR times its value at the start of the
step, in two conservative steps; both are the identity (bit for bit) where no particle is below its floor:

1. Inelastic collisions with its index neighbours (the particles of the adjacent cells). Across one pair (L, R)
   the momentum delta = theta mu (u_L - u_R) (mu = m_L m_R / (m_L + m_R), theta in [0, 1]) goes from L to R,
   with the energy delta . u_c (u_c the pair's mass-weighted velocity). Momentum and energy are conserved, the
   pair's relative velocity shrinks by (1 - theta), and each partner gains the heat theta (1 - theta / 2)
   |mu (u_L - u_R)|^2 / m >= 0: the kinetic energy of its motion relative to u_c, as in an inelastic
   collision. It is Galilean invariant and lowers no particle's internal energy. theta is the smallest value that
   lifts the poorer partner back to its floor (at most 1: full stop relative to the partner). This is an
   artificial viscosity between neighbours that acts only where the update overshot; it removes the spurious
   velocity (LeBlanc's light particle) rather than feeding it. Pairs are taken in passes, even then odd faces
   per axis, so a particle meets one partner at a time and the heat formula is exact; in 2D the result is the
   mean of the x-first and the y-first orders (symmetric about the diagonal; the mean of admissible states is
   admissible, by the concavity of eps).
2. Donation: a particle still below its floor receives internal energy from the particles within DONOR_RADIUS
   cells (the remeshing kernel's radius: the stage remesh and interpolation spread a deficit that far),
   each giving at most DONOR_SHARE of its own margin above its floor, shared in proportion to the margins. Total
   energy is conserved (every transfer is pairwise) and no donor falls below its floor.

With `groups` (a boolean mask of the grid) the particles form two groups repaired apart: no collision pairs a
particle with one of the other group and none donates to it, so the repaired particles of each group depend on
their own group only. A fine block splits its particles at the depth that its ghost data (the coarse level's)
has reached by that remesh (`LevelSolver.open_sides`): the repair then widens no step's dependence on the ghosts,
and zone 2 need not hold its radius.

With `inert` (a boolean mask of the grid) the particles inside it take no part: none is held to a floor, pairs in
a collision or donates. A level passes its outer ghost layers whose rates read past the padded grid
(`LevelSolver.repair_inert`): their values are the operators' refilled edge, so they neither start the repair
over the whole grid (the outermost row of a cold inflow would at every stage) nor move energy to or from the
particles the level keeps.

Mass is untouched. A particle whose neighbourhood cannot cover its deficit stays below the floor, and the guard
reports it if the remeshed state is unphysical. The repair runs under `lax.cond` only when some particle is below
its floor, so the common step pays for one comparison, not for the repair. Every branch is a `jnp.where` with finite
operands on both sides, so gradients pass (through the active branch where a repair acts). A periodic axis with an
odd number of cells pairs its seam differently on the two sides; the repair is then conservative only up to what
acts at the seam.
"""

import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float

from ..operators import component_sum
from .plain import shift

FLOOR = 0.01
"""A particle keeps at least this fraction of its internal energy at the start of the step (as positive.EPS)."""

DONOR_RADIUS = 2
"""Donation reaches the particles within this many cells (per axis): the M'4 radius."""

DONOR_SHARE = 0.5
"""A donor gives at most this fraction of its internal energy above its own floor."""

COLLISION_RADIUS = 2
"""Cells (per axis) that one repaired particle's collisions read: a pass over the even faces, then the odd ones."""

REPAIR_RADIUS = COLLISION_RADIUS + 3 * DONOR_RADIUS
"""Dependence radius of the whole repair (cells per axis). Donation reads three nested neighbourhoods: the spare
energy offered to a particle, the share each donor is asked for, and the scaled spares it receives."""


def internal_energy(mass: Array, mom: Array, ener: Array, unrolled: bool = False) -> Array:
    """m e = m E - |m u|^2 / (2 m) per particle (vector components first in mom).

    `unrolled` sums the components as v[0] + v[1] (`operators.component_sum`) instead of a reduce, which XLA on
    CPU runs as a slow library fusion: the test that runs at every stage uses it. Inside the repair the reduce
    stays: there it bounds XLA's fusion of the collision passes into each other, which unrolled made the repair
    compile markedly slower."""
    squares = component_sum(mom**2) if unrolled else jnp.sum(mom**2, axis=0)
    return ener - 0.5 * squares / mass


def _offset(axis: int, ndim: int, k: int) -> tuple[int, ...]:
    return tuple(k if b == axis else 0 for b in range(ndim))


def _collide(
    mass: Array,
    floor: Array,
    mom: Array,
    ener: Array,
    axis: int,
    parity: int,
    groups: Array | None = None,
    inert: Array | None = None,
) -> tuple[Array, Array]:
    """One pass of collisions across the faces (i, i + 1) of `axis` with i = parity (mod 2), between partners of
    the same group, neither of them inert."""
    ndim = mass.ndim
    n = mass.shape[axis]
    idx = jnp.arange(n).reshape(tuple(-1 if b == axis else 1 for b in range(ndim)))
    left = (idx % 2 == parity) & (idx < n - 1)
    right_of = _offset(axis, ndim, -1)  # out[j] = f[j + 1]
    if groups is not None:
        left = left & (groups == shift(groups, right_of, 0))
    if inert is not None:
        left = left & ~inert & ~shift(inert, right_of, 0)
    m_r = jnp.where(left, shift(mass, right_of, 0), 1.0)
    mom_r = shift(mom, right_of, 1)
    deficit = jnp.maximum(floor - internal_energy(mass, mom, ener), 0.0) * mass
    need = jnp.maximum(deficit, jnp.where(left, shift(deficit, right_of, 0), 0.0))  # the poorer partner's
    a = (mom * m_r - mom_r * mass) / (mass + m_r)  # mu (u_L - u_R)
    a2 = jnp.sum(a**2, axis=0)
    active = left & (need > 0.0) & (a2 > 0.0)
    r = jnp.where(active, need / jnp.where(active, a2, 1.0), 0.0)  # theta (1 - theta / 2) = r restores the floor
    short = jnp.minimum(r, 0.5)
    theta = jnp.where(r >= 0.5, 1.0, 2.0 * short / (1.0 + jnp.sqrt(jnp.maximum(1.0 - 2.0 * short, 1e-12))))
    theta = jnp.where(active, theta, 0.0)
    delta = theta * a
    work = jnp.sum(delta * (mom + mom_r), axis=0) / (mass + m_r)  # delta . u_c
    left_of = _offset(axis, ndim, 1)  # out[j] = f[j - 1]
    return mom - delta + shift(delta, left_of, 1), ener - work + shift(work, left_of, 0)


def _sweep(
    mass: Array, floor: Array, mom: Array, ener: Array, axis: int, groups: Array | None, inert: Array | None
) -> tuple[Array, Array]:
    """The even-face pass then the odd-face pass of `axis`, as one loop over the (traced) parity: the passes are
    compiled once (the repair is at every stage of every level; unrolled it was the largest part of the two-level
    program)."""

    def one_pass(parity, carry):
        return _collide(mass, floor, *carry, axis, parity, groups, inert)

    return jax.lax.fori_loop(0, 2, one_pass, (mom, ener))


def _both_orders(
    mass: Array, floor: Array, mom: Array, ener: Array, groups: Array | None, inert: Array | None
) -> tuple[Array, Array]:
    """The mean of the x-first and the y-first collisions (2D), with each axis's sweep compiled once: two turns of
    (P, Q) -> (sweep_y(Q), sweep_x(P)) from (P, Q) = (s, s) give (sweep_y(sweep_x(s)), sweep_x(sweep_y(s)))."""

    def turn(_, carry):
        p, q = carry
        return _sweep(mass, floor, *q, 1, groups, inert), _sweep(mass, floor, *p, 0, groups, inert)

    x_first, y_first = jax.lax.fori_loop(0, 2, turn, ((mom, ener), (mom, ener)))
    return 0.5 * (x_first[0] + y_first[0]), 0.5 * (x_first[1] + y_first[1])


def _box_sum(f: Array, radius: int) -> Array:
    """Sum of f over the (2 radius + 1)^d neighbours of each cell, the cell itself excluded (zero beyond).

    One `reduce_window` per axis rather than a sum of shifted copies: three box sums at two call sites per RK2
    step made that a large, slow-compiling program. A single 2D window would add its terms row by row, an order
    that the mirror image about x = y does not share; the mean of the x-first and the y-first sums does."""
    total = _axis_box_sums(f, radius, tuple(range(f.ndim)))
    if f.ndim == 2:  # the mean of the x-first and y-first sums: the same bits as its image under x <-> y
        total = 0.5 * (total + _axis_box_sums(f, radius, (1, 0)))
    return total - f


def _axis_box_sums(f: Array, radius: int, axes: tuple[int, ...]) -> Array:
    """The box sum as window sums along one axis after another, in the order `axes`."""
    for axis in axes:
        window = tuple(2 * radius + 1 if b == axis else 1 for b in range(f.ndim))
        pads = [(radius, radius) if b == axis else (0, 0) for b in range(f.ndim)]
        f = jax.lax.reduce_window(f, 0.0, jax.lax.add, window, (1,) * f.ndim, pads)
    return f


def _group_box_sum(f: Array, groups: Array | None) -> Array:
    """`_box_sum` over the DONOR_RADIUS box, each cell summing the cells of its own group only."""
    if groups is None:
        return _box_sum(f, DONOR_RADIUS)
    inside = _box_sum(jnp.where(groups, f, 0.0), DONOR_RADIUS)
    outside = _box_sum(jnp.where(groups, 0.0, f), DONOR_RADIUS)
    return jnp.where(groups, inside, outside)


def _donate(mass: Array, floor: Array, mom: Array, ener: Array, groups: Array | None, inert: Array | None) -> Array:
    eps = internal_energy(mass, mom, ener)
    deficit = jnp.maximum(floor - eps, 0.0)
    spare = DONOR_SHARE * jnp.maximum(eps - floor, 0.0)
    if inert is not None:  # inert particles neither ask nor give (and collide with none: `_collide`)
        deficit, spare = jnp.where(inert, 0.0, deficit), jnp.where(inert, 0.0, spare)
    offered = _group_box_sum(spare, groups)
    asked = jnp.where(offered > 0.0, deficit / jnp.where(offered > 0.0, offered, 1.0), 0.0)
    asked_of = _group_box_sum(asked, groups)  # fraction of its spare each donor is asked for
    scale = 1.0 / jnp.maximum(asked_of, 1.0)
    return ener - spare * jnp.minimum(asked_of, 1.0) + asked * _group_box_sum(spare * scale, groups)


def repair_particles(
    mass: Float[Array, " *grid"],
    mom0: Float[Array, " d *grid"],
    ener0: Float[Array, " *grid"],
    mom: Float[Array, " d *grid"],
    ener: Float[Array, " *grid"],
    groups: Bool[Array, " *grid"] | None = None,
    inert: Bool[Array, " *grid"] | None = None,
) -> tuple[Array, Array]:
    """(m u, m E) of particles with mass m after an update from (mom0, ener0), repaired so that each keeps at
    least FLOOR of its initial internal energy where collisions and donation can provide it; conservative.
    `groups`, when given, splits the particles into two groups repaired apart; the `inert` ones take no part
    (see the module docstring)."""
    floor = FLOOR * jnp.maximum(internal_energy(mass, mom0, ener0, unrolled=True), 0.0)
    below = internal_energy(mass, mom, ener, unrolled=True) < floor
    needed = jnp.any(below if inert is None else below & ~inert)

    def unchanged(mass, floor, mom, ener, groups, inert):
        return mom, ener

    return jax.lax.cond(needed, _repair, unchanged, mass, floor, mom, ener, groups, inert)


def _repair(
    mass: Array, floor: Array, mom: Array, ener: Array, groups: Array | None, inert: Array | None = None
) -> tuple[Array, Array]:
    ndim = mass.ndim
    if ndim == 1:
        mom, ener = _sweep(mass, floor, mom, ener, 0, groups, inert)
    elif ndim == 2:
        mom, ener = _both_orders(mass, floor, mom, ener, groups, inert)
    else:
        raise NotImplementedError(f"particle repair in {ndim}D")
    return mom, _donate(mass, floor, mom, ener, groups, inert)
