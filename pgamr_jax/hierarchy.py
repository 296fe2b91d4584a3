"""Two levels: a coarse level everywhere and a static fine block, coupled through zone 1 / zone 2.

After Bergdorf, Cottet and Koumoutsakos, as the paper uses it (see ../shared/METHOD-NOTES.md section 2):

* The fine block covers whole coarse cells; its axes are refined by `ratio` (the polar block only in r). The
  coarse level exists everywhere, under the block too.
* Zone 2 is the band of the block along the sides that face the coarse level, as wide as one fine step's domain
  of dependence on those sides' ghosts (`LevelSolver.step_radius`, derived from the stencils; the fine level's
  particle repair is split at the ghosts' front, `LevelSolver.open_sides`, so its radius is not in it). Zone 1 is
  the rest. Before every fine sub-step zone 2 is overwritten by the coarse solution, interpolated with M'4 in
  space and linearly in time (`subcycle`); so a zone-1 value after the sub-step depends only on block data and
  never on the fine ghost layers (tested: the result does not change when the ghosts are filled differently, and
  it does with a zone one cell narrower). The ghost layers are filled from the coarse level too, at every stage
  time.
* A coarse step advances the coarse level by dt, then the fine level by `time_ratio` sub-steps of dt / time_ratio
  (a lax.scan), then restricts: every coarse cell whose transfer stencil (M'4 in coarse cells, radius 2) lies in
  fine zone 1 gets the fine extensive quantities remeshed onto it. Σ_j W(x - j) = 1 makes the transfer
  conservative, and at ratio 8 it is exact for quadratics.
* The composite solution: the restricted coarse cells are owned by the fine level (by its cells inside them), the
  others by the coarse level.
* The flux correction (`reflux`, `conservative=True`): each level conserves on its own, so what the coarse step
  moved into the restricted cells, less what the fine sub-steps moved into the fine cells inside them, is what the
  two levels counted differently across the interface; it is taken from the coarse cells just outside, so the
  exchange is counted once, as the fine level saw it. The composite solution then changes by the coarse level's
  boundary budget only, to round-off (tested in a periodic box). Off by default: it is the interface flux only on
  a 1D Cartesian block. Elsewhere a restricted cell's share also holds the levels' differing fluxes across the
  faces transverse to its line (and, on polar grids, the net radial force of the pressure on a column's sides),
  which the correction would put at the interface (on the paper's Noh run: the force of the coarse level's viscous
  pressure q, 64 times the fine level's in the converging inflow, on the columns' sides). The correct correction
  needs each level's fluxes through the interface faces, from inside the level step.

Without the correction the coupling is not conservative (each level counts the interface flux itself): keep
shocks inside the block.

The module is longer than most because the transfer matrices, the zone masks and the sub-cycled step are built
and used together by `TwoLevel`; the adaptive hierarchy is where it will be split (placement apart from transfer).
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

from .boundary import AbstractBoundary, GridFields, Outflow, pad, set_slab
from .errors import InputError
from .geometry.base import AbstractGeometry
from .physics import Params
from .remeshing import CubicBSpline, MPrime4, admissible_fraction
from .state import State
from .step import LevelSolver, StepInfo
from .stepper import AbstractStepper

TRANSFER_KERNEL = MPrime4()
"""Prolongation (interpolation of coarse values at fine centres) and restriction (remeshing of fine particles onto
coarse nodes) use M'4 in coarse cells."""

POSITIVE_TRANSFER_KERNEL = CubicBSpline()
"""Restriction falls back toward the B-spline transfer (weights >= 0, same support) where M'4's would make rho or
rho e non-positive, as its negative lobes do for cold gas next to a shock (docs/design-decisions.md, "Restriction
by M'4 remeshing with a positive fallback")."""


class AxisBlock(eqx.Module):
    """The block along one logical axis: coarse cells start .. start + count, refined `ratio` times; a side is
    open when it faces the coarse level (not the domain's edge)."""

    ratio: int = eqx.field(static=True)
    start: int = eqx.field(static=True)
    count: int = eqx.field(static=True)
    n_coarse: int = eqx.field(static=True)

    @property
    def n_fine(self) -> int:
        return self.ratio * self.count

    @property
    def lo_open(self) -> bool:
        return self.start > 0

    @property
    def hi_open(self) -> bool:
        return self.start + self.count < self.n_coarse

    def coarse_position(self, ghost: int) -> np.ndarray:
        """Centres of the fine cells -ghost .. n_fine + ghost in coarse logical units (coarse centre j at j)."""
        i = np.arange(-ghost, self.n_fine + ghost)
        return self.start + (i + 0.5) / self.ratio - 0.5


class AxisTransfer(NamedTuple):
    """The static coupling along one refined axis of a block: the transfer matrices, the fine zone 2 and the coarse
    cells of the block that the restriction may set."""

    prolong: np.ndarray
    """(padded fine, padded coarse): M'4 weights of the coarse nodes at the fine centres."""
    prolong_positive: np.ndarray
    """The same with the B-spline's weights (>= 0)."""
    restrict: np.ndarray
    """(count, padded fine): M'4 weights of the fine particles at the block's coarse nodes."""
    restrict_positive: np.ndarray
    zone2: np.ndarray
    """(n_fine,): the fine cells within `w2` of an open side."""
    restricted: np.ndarray
    """(count,): the block's coarse cells whose restriction stencil reaches neither zone 2 nor an open side's
    ghosts."""

    @staticmethod
    def of(ax: AxisBlock, w2: int, gf: int, gc: int, gr: int) -> AxisTransfer:
        """For zone 2 `w2` fine cells wide, fine and coarse ghost layers `gf`, `gc`, restriction ghost `gr`."""
        x_p, c_nodes = ax.coarse_position(gf), np.arange(-gc, ax.n_coarse + gc)
        x = ax.coarse_position(gr)
        nodes = np.arange(ax.start, ax.start + ax.count, dtype=float)
        w = _transfer(nodes, x)
        z2, ok = zone2_and_restricted(w, ax.n_fine, w2, gr, ax.lo_open, ax.hi_open)
        return AxisTransfer(
            _transfer(x_p, c_nodes),
            _transfer(x_p, c_nodes, POSITIVE_TRANSFER_KERNEL),
            w,
            _transfer(nodes, x, POSITIVE_TRANSFER_KERNEL),
            z2,
            ok,
        )


def zone2_and_restricted(
    w: np.ndarray, n_fine: int, w2: int, gr: int, lo_open: bool, hi_open: bool
) -> tuple[np.ndarray, np.ndarray]:
    """Along one axis of a block with restriction weights `w` (count, n_fine + 2 gr): the fine zone 2 (the cells
    within `w2` of an open side) and the coarse cells whose restriction stencil reaches neither zone 2 nor an open
    side's ghosts."""
    i = np.arange(n_fine)
    z2 = (lo_open & (i < w2)) | (hi_open & (i >= n_fine - w2))
    i_pad = np.arange(-gr, n_fine + gr)
    bad = (i_pad < 0) & lo_open | (i_pad >= n_fine) & hi_open
    bad[gr : gr + n_fine] |= z2
    return z2, ~np.any((w != 0.0) & bad[None, :], axis=1)


def _transfer(x: np.ndarray, nodes: np.ndarray, kernel=TRANSFER_KERNEL) -> np.ndarray:
    """Kernel weights W(x_t - node_s), shape (targets, sources)."""
    return np.asarray(kernel(jnp.asarray(x[:, None] - nodes[None, :])))


def admissible_prolongation(
    sharp: tuple[Array | None, ...], positive: tuple[Array | None, ...], fields: GridFields, keep: tuple[slice, ...]
) -> GridFields:
    """Coarse fields prolonged with the sharp (M'4) matrices, blended toward their prolongation with the positive
    (B-spline) ones by the largest fraction that keeps rho and rho e positive (`admissible_fraction`); where the
    sharp values are admissible they are kept as they are, to the bit. A convex combination in time of admissible
    fields stays admissible (rho e is concave in the conserved densities), so a fine level's zone 2 and ghosts are
    admissible at every stage. Field by field: the stacked fields would round differently in the products."""

    def prolonged(mats):
        parts = (_apply(mats, fields.rho, 0, keep)[None], _apply(mats, fields.mom, 1, keep))
        return jnp.concatenate([*parts, _apply(mats, fields.ener, 0, keep)[None]])

    high, low = prolonged(sharp), prolonged(positive)
    d = fields.mom.shape[0]
    c = admissible_fraction(low, high - low, d)
    out = jnp.where(c >= 1.0, high, low + c * (high - low))
    return GridFields(out[0], out[1 : 1 + d], out[1 + d], jnp.ones_like(out[0]))


def _apply(mats: tuple[Array | None, ...], a: Array, lead: int, slices: tuple[slice, ...]) -> Array:
    """Apply one matrix per grid axis (None: take `slices[axis]` of that axis) to the grid axes of `a`."""
    for axis, m in enumerate(mats):
        ax = lead + axis
        if m is None:
            idx = [slice(None)] * a.ndim
            idx[ax] = slices[axis]
            a = a[tuple(idx)]
        else:
            a = jnp.moveaxis(jnp.tensordot(m.astype(a.dtype), a, axes=([1], [ax])), 0, ax)
    return a


class CoarseFill(AbstractBoundary):
    """Fine ghost layers from the coarse level: prolonged coarse fields at t0 and t0 + dt, linear in time."""

    old: GridFields
    new: GridFields
    t0: Float[Array, ""]
    dt: Float[Array, ""]

    def fill(self, fields, axis, side, ghost, t, centres, params):
        s = jnp.clip((t - self.t0) / self.dt, 0.0, 1.0)
        nd = fields.rho.ndim
        sl = [slice(None)] * nd
        sl[axis] = slice(0, ghost) if side == "lo" else slice(-ghost, None)
        sl = tuple(sl)

        def blend(f, o, n, lead):
            idx = (slice(None),) * lead + sl
            return set_slab(f, idx, o[idx] + s * (n[idx] - o[idx]))

        return GridFields(
            blend(fields.rho, self.old.rho, self.new.rho, 0),
            blend(fields.mom, self.old.mom, self.new.mom, 1),
            blend(fields.ener, self.old.ener, self.new.ener, 0),
            set_slab(fields.ratio, sl, 1.0),
        )


class Levels(eqx.Module):
    """The states of the two levels."""

    coarse: State
    fine: State


class TwoLevel(AbstractStepper):
    """A coarse LevelSolver everywhere, a fine one on the block, and the static data that couples them."""

    coarse: LevelSolver
    fine: LevelSolver
    axes: tuple[AxisBlock, ...]
    time_ratio: int = eqx.field(static=True)
    zone2_width: int = eqx.field(static=True)
    prolong: tuple[Array | None, ...]
    prolong_positive: tuple[Array | None, ...]
    """The same with the B-spline's weights (>= 0): the fallback where M'4's prolongation is inadmissible."""
    restrict: tuple[Array | None, ...]
    restrict_positive: tuple[Array | None, ...]
    zone2: Bool[Array, " *fine"]
    restricted: Bool[Array, " *coarse"]
    fine_owned: Bool[Array, " *fine"]
    reflux_target: Int[Array, " *block"]
    """For each coarse cell of the block, the flat coarse index of the cell that takes its share of the flux
    correction (`reflux`): for a restricted cell the cell just outside the restricted set, otherwise itself (its
    share is zero)."""
    ghosts_from_coarse: bool = eqx.field(static=True, default=True)
    """False fills the open sides' ghosts by zero-gradient extrapolation instead: zone 1 must not notice (tests)."""
    conservative: bool = eqx.field(static=True, default=False)
    """Apply the flux correction (`reflux`): the interface flux on a 1D Cartesian block (see the module docstring)."""

    @staticmethod
    def build(
        coarse: LevelSolver,
        axes: tuple[AxisBlock, ...],
        time_ratio: int | None = None,
        zone2_width: int | None = None,
        ghosts_from_coarse: bool = True,
        conservative: bool = False,
    ) -> TwoLevel:
        """Derive the fine level, zone widths, transfer matrices and masks. `zone2_width` (fine cells) overrides
        the derived width: only for showing that the derived one is needed."""
        if conservative and (len(axes) != 1 or coarse.geometry.name != "cartesian1d"):
            raise InputError("refinement: the flux correction (conservative=True) holds on a 1D Cartesian block only")
        fine_geo = refine_geometry(coarse.geometry, axes)
        # Two level steps in one program: their stages as loops compile once each (see `LevelSolver._stages`)
        coarse = dataclasses.replace(coarse, loop_stages=coarse.remesher.compiles_slowly)
        bounds = tuple(
            (_placeholder() if ax.lo_open else lo, _placeholder() if ax.hi_open else hi)
            for ax, (lo, hi) in zip(axes, coarse.boundaries, strict=True)
        )
        open_sides = tuple((ax.lo_open, ax.hi_open) for ax in axes)
        fine = LevelSolver(fine_geo, bounds, coarse.remesher, coarse.scheme, coarse.loop_stages, open_sides)
        w2 = fine.step_radius if zone2_width is None else zone2_width
        ratio_t = max(ax.ratio for ax in axes) if time_ratio is None else time_ratio
        gf, gc, gr = fine.ghost, coarse.ghost, restriction_ghost(axes)
        prolong, prolong_positive, restrict, positive, zone2_1d, restricted_1d, owned_1d = [], [], [], [], [], [], []
        for ax in axes:
            if ax.ratio == 1:
                if ax.count != ax.n_coarse or gf != gc:
                    raise ValueError("an axis that is not refined must be covered whole by the block")
                prolong.append(None)
                prolong_positive.append(None)
                restrict.append(None)
                positive.append(None)
                zone2_1d.append(np.zeros(ax.n_fine, bool))
                ok = np.ones(ax.count, bool)
            else:
                tr = AxisTransfer.of(ax, w2, gf, gc, gr)
                prolong.append(jnp.asarray(tr.prolong))
                prolong_positive.append(jnp.asarray(tr.prolong_positive))
                restrict.append(jnp.asarray(tr.restrict))
                positive.append(jnp.asarray(tr.restrict_positive))
                zone2_1d.append(tr.zone2)
                ok = tr.restricted
            restricted_1d.append(ok)
            owned_1d.append(np.repeat(ok, ax.ratio))
        if not all(r.any() for r in restricted_1d):
            raise InputError(
                f"refinement: the fine block is too small: its zone 2 ({w2} fine cells) leaves no coarse cell to "
                "restrict; enlarge the block"
            )
        restricted = np.zeros(coarse.geometry.shape, bool)
        block = tuple(slice(ax.start, ax.start + ax.count) for ax in axes)
        restricted[block] = _outer(restricted_1d)
        return TwoLevel(
            coarse,
            fine,
            tuple(axes),
            ratio_t,
            w2,
            tuple(prolong),
            tuple(prolong_positive),
            tuple(restrict),
            tuple(positive),
            jnp.asarray(_outer(zone2_1d, np.logical_or)),
            jnp.asarray(restricted),
            jnp.asarray(_outer(owned_1d)),
            jnp.asarray(_reflux_targets(restricted, axes) if conservative else _own_indices(restricted, axes)),
            ghosts_from_coarse,
            conservative,
        )

    # -- static views ------------------------------------------------------------------------------------------

    @property
    def block(self) -> tuple[slice, ...]:
        """The coarse cells under the fine block."""
        return tuple(slice(ax.start, ax.start + ax.count) for ax in self.axes)

    @property
    def coarse_owned(self) -> Bool[Array, " *coarse"]:
        return ~self.restricted

    @property
    def levels(self) -> tuple[LevelSolver, ...]:
        return (self.coarse, self.fine)

    @property
    def owned(self) -> tuple[np.ndarray, ...]:
        return (np.asarray(self.coarse_owned), np.asarray(self.fine_owned))

    @property
    def substeps(self) -> tuple[int, ...]:
        return (1, self.time_ratio)

    def place(self, levels: Levels) -> Levels:
        return levels

    def initial(self, state_of) -> Levels:
        """Both levels' initial states from `state_of(geometry) -> State`."""
        return Levels(state_of(self.coarse.geometry), state_of(self.fine.geometry))

    # -- exchange ----------------------------------------------------------------------------------------------

    def prolongate(self, params: Params, coarse: State, t) -> GridFields:
        """The coarse solution at time t interpolated at the centres of the padded fine grid: M'4, blended toward
        the B-spline's weights where M'4's negative lobes would make rho or rho e non-positive
        (`admissible_prolongation`: cold gas next to a shock that reaches zone 2 or the ghosts)."""
        fields = self.coarse.padded_fields(params, coarse, t)
        keep = tuple(slice(None) for _ in self.axes)  # an axis not refined: fine and coarse padded alike
        return admissible_prolongation(self.prolong, self.prolong_positive, fields, keep)

    def overwrite_zone2(self, fine: State, fields: GridFields) -> State:
        """Fine zone 2 takes the prolonged coarse values."""
        return overwritten(fine, fields, self.zone2, self.fine.ghost)

    def restriction_fields(self, params: Params, fine: State, t, geo=None, at_edge=None) -> tuple[GridFields, Array]:
        """The fine state padded by the restriction ghost with the domain's closed sides filled, and the padded
        volumes. `geo` is the fine geometry (a slab's, when decomposed); `at_edge(axis, side)`, when given, says
        where a closed side is the domain's (traced; None: everywhere), elsewhere the pad stays zero."""
        gr = restriction_ghost(self.axes)
        geo = self.fine.geometry if geo is None else geo
        fields = GridFields(pad(fine.rho, gr), pad(fine.mom, gr, 1), pad(fine.ener, gr), pad(fine.rho, gr))
        centres = geo.centres(gr)
        for axis, (ax, (lo, hi)) in enumerate(zip(self.axes, self.fine.boundaries, strict=True)):
            for side, b, is_open in (("lo", lo, ax.lo_open), ("hi", hi, ax.hi_open)):
                if is_open:
                    continue
                filled = b.fill(fields, axis, side, gr, t, centres, params)
                edge = None if at_edge is None else at_edge(axis, side)
                if edge is not None:
                    filled = jax.tree.map(lambda f, z, e=edge: jnp.where(e, f, z), filled, fields)
                fields = filled
        return fields, geo.volumes(gr)

    def restriction_sources(self, fields: GridFields, vol) -> tuple[Array, tuple[slice, ...], Array]:
        """The stacked fine extensive quantities, the interior window of the transfer and the coarse volumes."""
        gr = restriction_ghost(self.axes)
        stacked = jnp.concatenate([fields.rho[None], fields.mom, fields.ener[None]]) * vol
        return stacked, tuple(slice(gr, -gr) for _ in self.axes), self.coarse.geometry.volumes(0)[self.block]

    def restricted_state(self, coarse: State, high: Array, low: Array) -> State:
        """The coarse state with its restricted cells set to the M'4 transfer `high`, blended toward the positive
        transfer `low` where `high` is inadmissible (both stacked densities over the block)."""
        d = self.fine.geometry.vector_dim
        c = admissible_fraction(low, high - low, d)  # 1 wherever M'4's transfer is admissible
        out = low + c * (high - low)
        rho, mom, ener = out[0], out[1 : 1 + d], out[1 + d]
        mask = self.restricted[self.block]
        blk = self.block
        return State(
            set_slab(coarse.rho, blk, jnp.where(mask, rho, coarse.rho[blk])),
            set_slab(coarse.mom, (slice(None),) + blk, jnp.where(mask, mom, coarse.mom[(slice(None),) + blk])),
            set_slab(coarse.ener, blk, jnp.where(mask, ener, coarse.ener[blk])),
        )

    def restrict_into(self, params: Params, coarse: State, fine: State, t) -> State:
        """Coarse cells whose transfer stencil lies in fine zone 1 get the fine particles remeshed onto them."""
        stacked, inner, cvol = self.restriction_sources(*self.restriction_fields(params, fine, t))
        high = _apply(self.restrict, stacked, 1, inner) / cvol
        low = _apply(self.restrict_positive, stacked, 1, inner) / cvol
        return self.restricted_state(coarse, high, low)

    def reflux(self, coarse: State, before: State, stepped: State, fine_gained: Array) -> State:
        """The coarse state with the flux correction: what the coarse step moved into the restricted cells, less
        what the fine sub-steps moved into the fine cells they cover, goes to the coarse cells next to them.

        Each level conserves on its own, so the difference is what the two levels counted differently across the
        interface of the restricted set (and across the domain boundary inside it), summed over the sub-steps:
        taking it from the cells outside that interface counts the exchange once, as the fine level saw it, and
        the composite solution (coarse cells outside the restricted set, fine cells inside) then changes by the
        coarse level's boundary budget only, to round-off. Each restricted cell hands its share to the nearest
        cell outside the set along a grid line (`reflux_target`): in a disc, the same angle. The sum over a line
        is its interface flux difference plus the difference of the levels' fluxes across the line's sides inside
        the set, so this is refluxing only where the line has no sides (a 1D Cartesian block).

        `coarse` is the restricted state, `before` and `stepped` the coarse level before and after its step, and
        `fine_gained` what the sub-steps added to each fine cell's mass, momentum and energy (`fine_gain`)."""
        d = self.fine.geometry.vector_dim
        gained_c = _extensive(stepped, self.coarse.geometry) - _extensive(before, self.coarse.geometry)
        per_coarse = _coarsen(jnp.where(self.fine_owned, fine_gained, 0.0), self.axes)  # over the block
        diff = jnp.where(self.restricted[self.block], gained_c[(slice(None),) + self.block] - per_coarse, 0.0)
        k, n = diff.shape[0], math.prod(self.coarse.geometry.shape)
        flat = diff.reshape(k, -1)
        share = jnp.zeros((k, n), diff.dtype).at[:, self.reflux_target.reshape(-1)].add(flat)
        vol = self.coarse.geometry.volumes(0)
        share = share.reshape((k,) + vol.shape) / vol
        return State(coarse.rho + share[0], coarse.mom + share[1 : 1 + d], coarse.ener + share[1 + d])

    def fine_gain(self, before: State, after: State, geo: AbstractGeometry | None = None) -> Array:
        """Mass, momentum and energy that the fine sub-steps added to each fine cell (of `geo`, the fine geometry
        or a slab's), stacked."""
        geo = self.fine.geometry if geo is None else geo
        return _extensive(after, geo) - _extensive(before, geo)

    def fine_solver(self, old: GridFields, new: GridFields, t0, dt) -> LevelSolver:
        """The fine level with its open sides' ghosts filled from the prolonged coarse fields."""
        fill = CoarseFill(old, new, jnp.asarray(t0), jnp.asarray(dt)) if self.ghosts_from_coarse else Outflow()
        bounds = tuple(
            (fill if ax.lo_open else lo, fill if ax.hi_open else hi)
            for ax, (lo, hi) in zip(self.axes, self.fine.boundaries, strict=True)
        )
        return eqx.tree_at(lambda s: s.boundaries, self.fine, bounds)

    # -- the step ----------------------------------------------------------------------------------------------

    def step(self, params: Params, levels: Levels, t, dt) -> tuple[Levels, StepInfo]:
        """One coarse step: coarse dt, `time_ratio` fine sub-steps fed by the coarse level, restriction."""
        coarse_new, info_c = self.coarse.step(params, levels.coarse, t, dt)
        old = self.prolongate(params, levels.coarse, t)
        new = self.prolongate(params, coarse_new, t + dt)
        solver = self.fine_solver(old, new, t, dt)
        fine_new, info = subcycle(
            solver, self.overwrite_zone2, params, levels.fine, info_c, old, new, t, dt, self.time_ratio
        )
        restricted = self.restrict_into(params, coarse_new, fine_new, t + dt)
        if self.conservative:
            restricted = self.reflux(restricted, levels.coarse, coarse_new, self.fine_gain(levels.fine, fine_new))
        return Levels(restricted, fine_new), info

    def guarded(self, levels: Levels) -> tuple[Array | None, ...]:
        """All coarse cells and the fine level's zone 1: its zone 2 is overwritten before the next sub-step."""
        return None, ~self.zone2

    def stable_dt(self, params: Params, levels: Levels):
        """The coarse step limit: the coarse level's, and time_ratio times the fine level's over zone 1 (zone 2 is
        about to take coarse values, whose limit the coarse level's already is)."""
        fine = self.fine.stable_dt(params, levels.fine, ~self.zone2)
        return jnp.minimum(self.coarse.stable_dt(params, levels.coarse), self.time_ratio * fine)


def overwritten(fine: State, fields: GridFields, zone2: Array, ghost: int) -> State:
    """The fine state with its `zone2` cells set to the interior of the padded (`ghost` layers) prolonged fields."""
    inner = (slice(ghost, -ghost),) * zone2.ndim
    return State(
        jnp.where(zone2, fields.rho[inner], fine.rho),
        jnp.where(zone2, fields.mom[(slice(None),) + inner], fine.mom),
        jnp.where(zone2, fields.ener[inner], fine.ener),
    )


def subcycle(
    solver: LevelSolver,
    overwrite,
    params: Params,
    fine: State,
    info: StepInfo,
    old: GridFields,
    new: GridFields,
    t,
    dt,
    n: int,
) -> tuple[State, StepInfo]:
    """`n` fine sub-steps of dt / n from t, zone 2 overwritten before each (`overwrite(fine, fields)`) by the
    coarse fields interpolated linearly in time between `old` (at t) and `new` (at t + dt); the diagnostics are
    combined with `info`'s. Reverse mode keeps each sub-step's carry and recomputes its inside (`jax.checkpoint`),
    instead of the residuals of all of them."""
    dt_f = dt / n

    def sub(carry, k):
        fine, info = carry
        s = k / n
        now = jax.tree.map(lambda o, w: o + s * (w - o), old, new)
        fine, info_f = solver.step(params, overwrite(fine, now), t + k * dt_f, dt_f)
        return (fine, info.merged(info_f.on_level(1))), None

    ks = jnp.arange(n, dtype=fine.rho.dtype)
    (fine, info), _ = jax.lax.scan(jax.checkpoint(sub), (fine, info), ks)
    return fine, info


def restriction_ghost(axes: tuple[AxisBlock, ...]) -> int:
    """Fine ghost layers that the restriction stencil (radius 2 coarse cells) can reach past a closed side."""
    return TRANSFER_KERNEL.radius * max(ax.ratio for ax in axes)


def _placeholder() -> AbstractBoundary:
    """Stands for an open side until `fine_solver` gives it the coarse data of the step."""
    zero = jnp.zeros(())
    fields = GridFields(zero, zero, zero, zero)
    return CoarseFill(fields, fields, zero, zero + 1.0)


def _extensive(state: State, geo: AbstractGeometry) -> Array:
    """Mass, momentum and energy per cell, stacked (quantities first)."""
    return jnp.concatenate([state.rho[None], state.mom, state.ener[None]]) * geo.volumes(0)


def _coarsen(a: Array, axes: tuple[AxisBlock, ...]) -> Array:
    """Sums of fine-cell values over each coarse cell of the block (quantities first)."""
    for axis, ax in enumerate(axes):
        if ax.ratio > 1:
            k = axis + 1
            a = a.reshape(a.shape[:k] + (ax.count, ax.ratio) + a.shape[k + 1 :]).sum(axis=k + 1)
    return a


def _own_indices(restricted: np.ndarray, axes: tuple[AxisBlock, ...]) -> np.ndarray:
    """The flat coarse index of each coarse cell of the block (no flux correction: every share stays put)."""
    block = tuple(slice(ax.start, ax.start + ax.count) for ax in axes)
    return np.arange(restricted.size).reshape(restricted.shape)[block]


def _reflux_targets(restricted: np.ndarray, axes: tuple[AxisBlock, ...]) -> np.ndarray:
    """For each coarse cell of the block, the flat coarse index that takes its flux correction: for a restricted
    cell the cell just outside the restricted box across its nearest open side (ties: the first axis, then lo),
    the cell next to the interface; for the others their own index."""
    span = []
    for axis, ax in enumerate(axes):
        line = np.any(restricted, axis=tuple(b for b in range(restricted.ndim) if b != axis))
        idx = np.flatnonzero(line)
        span.append((int(idx[0]), int(idx[-1]) + 1, ax.lo_open, ax.hi_open))
    targets = np.arange(restricted.size).reshape(restricted.shape)
    for cell in np.argwhere(restricted):
        best = None
        for axis, (lo, hi, lo_open, hi_open) in enumerate(span):
            for dist, outside, is_open in ((cell[axis] - lo, lo - 1, lo_open), (hi - 1 - cell[axis], hi, hi_open)):
                if is_open and (best is None or dist < best[0]):
                    best = (dist, axis, outside)
        if best is None:
            raise InputError("refinement: the restricted cells have no side facing the coarse level")
        target = cell.copy()
        target[best[1]] = best[2]
        targets[tuple(cell)] = np.ravel_multi_index(tuple(target), restricted.shape)
    return targets[tuple(slice(ax.start, ax.start + ax.count) for ax in axes)]


def _outer(parts: list[np.ndarray], op=np.logical_and) -> np.ndarray:
    """The tensor product of per-axis masks (op = and for boxes, or for bands)."""
    out = parts[0]
    for p in parts[1:]:
        out = op(out[..., None], p[(None,) * out.ndim])
    return out


def refine_geometry(geo: AbstractGeometry, axes: tuple[AxisBlock, ...]) -> AbstractGeometry:
    """The fine block's geometry (`AbstractGeometry.refine`)."""
    return geo.refine(axes)


def block_cells(
    extent: tuple[float, ...], box: tuple[tuple[float, float, int], ...], disc: bool, key: str = "refinement.extent"
) -> tuple[tuple[int, int], ...]:
    """The fine block as (start, stop) coarse cells per axis, from its physical extent and the grid's (lo, hi, n)
    per axis: on a box (lo_0, hi_0, lo_1, hi_1, ...), on a disc (polar, radial: axis 0 only) the radius (R_f,).
    Raises ValueError naming `key` where the block leaves the domain or an edge is off a coarse
    face. Plain numbers, so the config checks a block with the same rule as the solver builds it."""
    if disc:
        if len(extent) != 1:
            raise InputError(f"{key}: give the block radius R_f (one number), got {list(extent)}")
        spans = [(0.0, extent[0])]
        box = box[:1]
    else:
        if len(extent) != 2 * len(box):
            raise InputError(f"{key}: give lo, hi per axis ({2 * len(box)} numbers), got {list(extent)}")
        spans = [(extent[2 * a], extent[2 * a + 1]) for a in range(len(box))]
    cells = []
    for a, ((b0, b1), (lo, hi, n)) in enumerate(zip(spans, box, strict=True)):
        if not (lo <= b0 < b1 <= hi):
            raise InputError(f"{key}: axis {a}: block [{b0}, {b1}] is not inside the domain [{lo}, {hi}]")
        scale = n / (hi - lo)
        cells.append((_snap((b0 - lo) * scale, "lo", a, key), _snap((b1 - lo) * scale, "hi", a, key)))
    return tuple(cells)


def block_axes(geo: AbstractGeometry, extent: tuple[float, ...], ratio: int) -> tuple[AxisBlock, ...]:
    """Per-axis block description from a physical extent, snapped to coarse faces (`block_cells`) along the
    geometry's `block_box` axes: a box (lo_0, hi_0, lo_1, hi_1, ...), or a disc's radius (R_f,); the geometry says
    how every logical axis is refined (`block_spans`: a polar disc covers the whole circle, theta unrefined)."""
    cells = block_cells(extent, geo.block_box, disc=geo.block_is_disc)
    return tuple(AxisBlock(*span) for span in geo.block_spans(cells, ratio))


def _snap(x: float, side: str, axis: int, key: str) -> int:
    """A block edge must be a coarse cell face (`key`: the config key that gave it)."""
    k = round(x)
    if not math.isclose(x, k, abs_tol=1e-9):
        raise InputError(f"{key}: axis {axis} {side} edge is not on a coarse cell face ({x:.6g} cells)")
    return int(k)
