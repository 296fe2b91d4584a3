"""Adaptive two levels: a fine window along logical axis 0 that the flow places, moved between coarse steps.

The window is `count` coarse cells of axis 0 (x, or r), refined `ratio` times in space and time (the other axes
whole, refined as the static block refines them: polar theta not at all; or, on Cartesian grids, a static span of
them, whose sides that face the coarse level are a static block's), at an offset that is data: the state
carries it (`Placement`), so the shapes never change and one compiled step serves every placement. The fine
level's geometry is the whole fine grid's with a `BlockWindow` at the offset, as a device's slab is
(`sharding.py`): its position-dependent constants are the whole grid's rows.

The coupling is `hierarchy.TwoLevel`'s: zone 2 (`LevelSolver.step_radius` fine cells) along each side of the
window that faces the coarse level, overwritten by the coarse solution before every sub-step; ghosts filled from
the coarse level there and by the domain's condition where the window touches the domain's edge (`WindowEdge`);
M'4 prolongation and restriction with the positive fallback. The transfer weights depend only on positions
relative to the window, so one matrix per side configuration serves every offset, applied to a dynamic slice of
the coarse rows. The fine level's repair is split at the ghosts' front of both sides (`WindowSolver`), and so is
the volume-defect correction's radial sum on polar and radial grids (`LevelSolver.defect_split`), so zone 2 holds
neither's reach.

Regridding, every `every` coarse steps, after the restriction (`regrid`):

* the indicator on the coarse level (`indicator`): the scaled jumps |f_j+1 - f_j-1| / (f_j+1 + f_j-1) along every
  axis of density and of pressure (against the momentum flux p + rho u^2, so that a cold gas' pressure noise does
  not count), the largest over the other axes (over the span): dimensionless in [0, 1], about 1 at a shock or
  contact whatever its strength, of the order of h |f'| / f in smooth flow, so one threshold serves every scene;
* the cells above `threshold`, widened by `buffer` coarse cells, are marked;
* the window takes the offset that covers the most marked cells (the middle of the best offsets, so that a
  feature narrower than the window is centred in it); with none marked the window is inactive and the composite
  solution is the coarse level's until some are;
* the fine cells that stay inside the window keep their values; the others take the coarse solution interpolated
  (M'4, blended toward the B-spline's positive weights where M'4 would make rho or rho e non-positive), which
  keeps a uniform state uniform.

Like the static block, the coupling is not conservative; the window keeps the marked features (shocks) inside,
so they do not cross its interface.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

from .boundary import AbstractBoundary, GridFields, Periodic, interior, pad, set_slab
from .errors import InputError
from .geometry.base import AbstractGeometry, BlockWindow
from .hierarchy import (
    TRANSFER_KERNEL,
    AxisBlock,
    AxisTransfer,
    CoarseFill,
    Levels,
    _apply,
    _outer,
    _placeholder,
    admissible_prolongation,
    overwritten,
    subcycle,
    zone2_and_restricted,
)
from .physics import Params
from .remeshing import admissible_fraction
from .state import State
from .step import LevelSolver, StepInfo
from .stepper import AbstractStepper


class Placement(eqx.Module):
    """Where the fine window is: its first coarse cell of axis 0, whether it is active (some cells marked), and
    the coarse steps taken (regridding every `every` of them)."""

    offset: Int[Array, ""]
    active: Bool[Array, ""]
    steps: Int[Array, ""]


class PlacedLevels(Levels):
    """The two levels' states and the fine window's placement."""

    placement: Placement


class WindowEdge(AbstractBoundary):
    """A window side's ghosts: the domain's condition where the window touches the domain's edge (traced),
    the coarse level's data elsewhere."""

    domain: AbstractBoundary
    coarse: AbstractBoundary
    at_edge: Bool[Array, ""]

    def fill(self, fields, axis, side, ghost, t, centres, params):
        own = self.domain.fill(fields, axis, side, ghost, t, centres, params)
        other = self.coarse.fill(fields, axis, side, ghost, t, centres, params)
        n = fields.rho.shape[axis]
        cut = slice(0, ghost) if side == "lo" else slice(n - ghost, n)

        def pick(f, a, b, lead):
            idx = (slice(None),) * (lead + axis) + (cut,)
            return set_slab(f, idx, jnp.where(self.at_edge, a[idx], b[idx]))

        return GridFields(
            pick(fields.rho, own.rho, other.rho, 0),
            pick(fields.mom, own.mom, other.mom, 1),
            pick(fields.ener, own.ener, other.ener, 0),
            pick(fields.ratio, own.ratio, other.ratio, 0),
        )

    def image_sources(self, a, axis, side, ghost, lead):
        return jnp.where(self.at_edge, self.domain.image_sources(a, axis, side, ghost, lead), a)


class WindowSolver(LevelSolver):
    """The fine window's level: its repair and volume-defect sum split at the front of the ghosts' influence from
    the sides of axis 0 that face the coarse level, which are traced (`sides_open`: lo, hi), in the window's own
    frame (`LevelSolver._split_frame`)."""

    sides_open: Bool[Array, " 2"] | None = None

    def _split_frame(self):
        return self.sides_open[0], self.sides_open[1], self.geometry.shape[0], 0


class AdaptiveTwoLevel(AbstractStepper):
    """A coarse LevelSolver everywhere and a fine window along axis 0 placed by the coarse solution."""

    coarse: LevelSolver
    fine: WindowSolver
    domain_edges: tuple[AbstractBoundary, AbstractBoundary]
    """The domain's conditions on the sides of axis 0."""
    ratio: int = eqx.field(static=True)
    count: int = eqx.field(static=True)
    """Coarse cells of axis 0 in the window."""
    zone2_width: int = eqx.field(static=True)
    every: int = eqx.field(static=True)
    buffer: int = eqx.field(static=True)
    threshold: float = eqx.field(static=True)
    prolong: tuple[Array | None, ...]
    """Per axis: axis 0 from the window's coarse rows (`coarse.ghost` beyond each side) to its padded fine rows;
    the others as `TwoLevel`'s."""
    prolong_positive: tuple[Array | None, ...]
    """The same with the B-spline's weights (>= 0): the fallback of the cells that regridding fills."""
    restrict: tuple[Array | None, ...]
    restrict_positive: tuple[Array | None, ...]
    restricted_rows: Bool[Array, "4 count"]
    """The window's coarse rows that get the fine solution, for each side configuration (2 lo_open + hi_open)."""
    across: Bool[Array, " *other"]
    """The coarse cells of the other axes that a restricted row restricts: all of them where those axes are
    refined whole, else those of the static span whose restriction stencil stays in zone 1."""
    spans: tuple[AxisBlock, ...]
    """The window along the other axes: the whole of each, or the static span `across` of `build`."""
    zone2_across: Bool[Array, " *fine_other"]
    """Fine zone 2 along the other axes (next to a static span's sides that face the coarse level)."""
    owned_across: Bool[Array, " *fine_other"]
    """The fine cells of the other axes under `across`."""

    @staticmethod
    def build(
        coarse: LevelSolver,
        ratio: int,
        count: int,
        threshold: float,
        every: int = 1,
        buffer: int = 2,
        across: tuple[tuple[int, int], ...] | None = None,
    ) -> AdaptiveTwoLevel:
        """Derive the window's fine level, zone 2 and transfer matrices. `across`: (start, stop) coarse cells of
        each other axis that the window spans (Cartesian grids; default the whole axes). Raises InputError naming
        `refinement.window` (or `refinement.across`) where the geometry or the domain cannot hold the window."""
        geo = coarse.geometry
        n = geo.shape[0]
        lo_b, hi_b = coarse.boundaries[0]
        if not 0 < count <= n:
            raise InputError(f"refinement.window: {count} coarse cells, the grid has {n} along axis 0")
        if count < n and (isinstance(lo_b, Periodic) or isinstance(hi_b, Periodic)):
            raise InputError("refinement.window: a moving window needs a non-periodic axis 0")
        coarse = dataclasses.replace(coarse, loop_stages=coarse.remesher.compiles_slowly)
        if across is not None and (geo.block_is_disc or len(across) != geo.ndim - 1):
            raise InputError(
                f"refinement.across: lo, hi for each of the {geo.ndim - 1} axes after axis 0 of a cartesian grid"
            )
        cells = ((0, n),) if geo.block_is_disc else ((0, n),) + (across or tuple((0, k) for k in geo.shape[1:]))
        whole = tuple(AxisBlock(*span) for span in geo.block_spans(cells, ratio))
        window = BlockWindow(count * ratio, jnp.zeros((), jnp.int32))
        fine_geo = dataclasses.replace(geo.refine(whole), window=window)
        bounds = ((_placeholder(), _placeholder()),) + tuple(
            (_placeholder() if ax.lo_open else lo, _placeholder() if ax.hi_open else hi)
            for ax, (lo, hi) in zip(whole[1:], coarse.boundaries[1:], strict=True)
        )
        sides = ((True, True),) + tuple((ax.lo_open, ax.hi_open) for ax in whole[1:])
        fine = WindowSolver(
            fine_geo, bounds, coarse.remesher, coarse.scheme, coarse.loop_stages, sides, jnp.ones(2, bool)
        )
        w2 = fine.step_radius
        nf, gf, gc, gr = count * ratio, fine.ghost, coarse.ghost, TRANSFER_KERNEL.radius * ratio
        # Axis 0 in the window's own frame (its coarse rows 0 .. count): the matrices hold at every offset, and the
        # sides' configuration (open or at the domain's edge) only selects the rows that may be restricted.
        tr0 = AxisTransfer.of(AxisBlock(ratio, 0, count, count), w2, gf, gc, gr)
        if np.any(tr0.prolong[:, [0, -1]] != 0.0):
            raise InputError("refinement.ratio: the coarse ghost layers are too thin for the window's prolongation")
        sides_configs = ((False, False), (False, True), (True, False), (True, True))
        rows = [zone2_and_restricted(tr0.restrict, nf, w2, gr, lo, hi)[1] for lo, hi in sides_configs]
        if not rows[3].any():
            raise InputError(
                f"refinement.window: {count} coarse cells leave no cell to restrict inside zone 2 ({w2} fine cells "
                "on each side): widen the window"
            )
        prolong, restrict = [jnp.asarray(tr0.prolong)], [jnp.asarray(tr0.restrict)]
        positive, prolong_positive = [jnp.asarray(tr0.restrict_positive)], [jnp.asarray(tr0.prolong_positive)]
        across_1d, zone2_1d, owned_1d = [], [], []
        for ax in whole[1:]:
            if ax.ratio == 1:  # an axis not refined (polar theta): fine and coarse padded alike
                if gf != gc:
                    raise InputError("refinement.window: an axis not refined needs equal ghost layers on both levels")
                prolong.append(None)
                prolong_positive.append(None)
                restrict.append(None)
                positive.append(None)
                across_1d.append(np.ones(ax.n_coarse, bool))
                zone2_1d.append(np.zeros(ax.n_fine, bool))
                owned_1d.append(np.ones(ax.n_fine, bool))
                continue
            tr = AxisTransfer.of(ax, w2, gf, gc, gr)
            if not tr.restricted.any():
                raise InputError(
                    f"refinement.across: {ax.count} coarse cells leave no cell to restrict inside zone 2 ({w2} fine "
                    "cells on each side that faces the coarse level): widen the span"
                )
            prolong.append(jnp.asarray(tr.prolong))
            prolong_positive.append(jnp.asarray(tr.prolong_positive))
            restrict.append(jnp.asarray(tr.restrict))
            positive.append(jnp.asarray(tr.restrict_positive))
            cells_1d = np.zeros(ax.n_coarse, bool)
            cells_1d[ax.start : ax.start + ax.count] = tr.restricted
            across_1d.append(cells_1d)
            zone2_1d.append(tr.zone2)
            owned_1d.append(np.repeat(tr.restricted, ax.ratio))
        if geo.ndim > 1:
            across, zone2_across = _outer(across_1d), _outer(zone2_1d, np.logical_or)
            owned_across = _outer(owned_1d)
        else:
            across, zone2_across, owned_across = (np.ones((), bool), np.zeros((), bool), np.ones((), bool))
        return AdaptiveTwoLevel(
            coarse,
            fine,
            (lo_b, hi_b),
            ratio,
            count,
            w2,
            every,
            buffer,
            float(threshold),
            tuple(prolong),
            tuple(prolong_positive),
            tuple(restrict),
            tuple(positive),
            jnp.asarray(np.stack(rows)),
            jnp.asarray(across),
            tuple(whole[1:]),
            jnp.asarray(zone2_across),
            jnp.asarray(owned_across),
        )

    # -- what a placement means ----------------------------------------------------------------------------

    @property
    def n(self) -> int:
        """Coarse cells of axis 0."""
        return self.coarse.geometry.shape[0]

    def sides_open(self, offset) -> tuple[Array, Array]:
        """Whether the window's lo and hi sides face the coarse level (not the domain's edge)."""
        return offset > 0, offset + self.count < self.n

    def zone2(self, placement: Placement) -> Bool[Array, " *fine"]:
        lo, hi = self.sides_open(placement.offset)
        nf, w2 = self.count * self.ratio, self.zone2_width
        i = jnp.arange(nf)
        band = (lo & (i < w2)) | (hi & (i >= nf - w2))
        return band.reshape((-1,) + (1,) * (self.coarse.geometry.ndim - 1)) | self.zone2_across[None]

    def _rows_restricted(self, placement: Placement) -> Bool[Array, " count"]:
        lo, hi = self.sides_open(placement.offset)
        return self.restricted_rows[2 * lo.astype(jnp.int32) + hi.astype(jnp.int32)] & placement.active

    def restricted(self, placement: Placement) -> Bool[Array, " *coarse"]:
        """The coarse cells that the fine level owns (they get its solution at every step)."""
        rows = self._rows_restricted(placement)
        window = rows.reshape((-1,) + (1,) * self.across.ndim) & self.across[None]
        zero = jnp.zeros((), placement.offset.dtype)
        start = (placement.offset,) + (zero,) * (self.coarse.geometry.ndim - 1)
        return jax.lax.dynamic_update_slice(jnp.zeros(self.coarse.geometry.shape, bool), window, start)

    def fine_owned(self, placement: Placement) -> Bool[Array, " *fine"]:
        rows = jnp.repeat(self._rows_restricted(placement), self.ratio)
        return rows.reshape((-1,) + (1,) * (self.coarse.geometry.ndim - 1)) & self.owned_across[None]

    def block_geometry(self, offset: int) -> AbstractGeometry:
        """The fine level's geometry with the window at a concrete offset (outputs, exact solutions, initial
        states)."""
        window = BlockWindow(self.count * self.ratio, jnp.asarray(int(offset) * self.ratio, jnp.int32))
        return dataclasses.replace(self.fine.geometry, window=window)

    def placed_solver(self, placement: Placement, boundaries=None, fill=None) -> WindowSolver:
        """The fine level with its window at the placement (ghosts of axis 0 as `boundaries`, default unchanged;
        those of a static span's sides that face the coarse level from `fill`)."""
        lo, hi = self.sides_open(placement.offset)
        window = BlockWindow(self.count * self.ratio, (placement.offset * self.ratio).astype(jnp.int32))
        solver = eqx.tree_at(lambda s: (s.geometry.window, s.sides_open), self.fine, (window, jnp.stack([lo, hi])))
        if boundaries is not None:
            others = tuple(
                (fill if ax.lo_open else lo_b, fill if ax.hi_open else hi_b)
                for ax, (lo_b, hi_b) in zip(self.spans, self.fine.boundaries[1:], strict=True)
            )
            solver = eqx.tree_at(lambda s: s.boundaries, solver, (boundaries,) + others)
        return solver

    # -- the stepper's description -------------------------------------------------------------------------

    @property
    def levels(self) -> tuple[LevelSolver, ...]:
        return (self.coarse, self.fine)

    @property
    def owned(self) -> tuple[np.ndarray, ...]:
        raise AttributeError("AdaptiveTwoLevel.owned: the owned cells move with the window, use placed(state)")

    def placed(self, state: PlacedLevels):
        pl = state.placement
        geos = (self.coarse.geometry, self.block_geometry(int(pl.offset)))
        return geos, (~np.asarray(self.restricted(pl)), np.asarray(self.fine_owned(pl)))

    @property
    def substeps(self) -> tuple[int, ...]:
        return (1, self.ratio)

    def place(self, state):
        return state

    def initial(self, state_of, params: Params) -> PlacedLevels:
        """Both levels' initial states from `state_of(geometry) -> State`, the window where the indicator puts it."""
        coarse = state_of(self.coarse.geometry)
        offset, active = self.placement_for(params, coarse)
        fine = state_of(self.block_geometry(int(offset)))
        return PlacedLevels(coarse, fine, Placement(offset, active, jnp.zeros((), jnp.int32)))

    def restored(self, coarse: State, fine: State, coords: dict, fine_owned: np.ndarray, steps: int):
        """The placed levels of a snapshot: the offset from the fine level's cell centres along axis 0 (`coords`:
        its output coordinates, r or x), active where it owns cells (a restart)."""
        lo, hi, n = self.coarse.geometry.logical_axes[0]
        first = float(np.asarray(coords.get("r", coords.get("x"))).reshape(fine.rho.shape)[(0,) * fine.rho.ndim])
        offset = round(((first - lo) * n * self.ratio / (hi - lo) - 0.5) / self.ratio)
        placement = Placement(
            jnp.asarray(offset, jnp.int32), jnp.asarray(bool(np.any(fine_owned))), jnp.asarray(steps, jnp.int32)
        )
        return PlacedLevels(coarse, fine, placement)

    def _block(self, a: Array, offset, lead: int) -> Array:
        """The window's coarse cells of a coarse array (grid axes from `lead`): its rows at the offset, and the
        static span of the other axes."""
        a = jax.lax.dynamic_slice_in_dim(a, offset, self.count, lead)
        idx = (slice(None),) * (lead + 1) + tuple(slice(ax.start, ax.start + ax.count) for ax in self.spans)
        return a[idx]

    # -- the exchange --------------------------------------------------------------------------------------

    def prolongate(self, params: Params, coarse: State, t, offset) -> GridFields:
        """The coarse solution at time t interpolated at the centres of the window's padded fine grid: M'4,
        blended toward the B-spline's weights where M'4's negative lobes would make rho or rho e non-positive
        (`hierarchy.admissible_prolongation`)."""
        fields = self.coarse.padded_fields(params, coarse, t)
        rows = self.count + 2 * self.coarse.ghost

        def rows_of(a, lead):
            return jax.lax.dynamic_slice_in_dim(a, offset, rows, lead)

        window = GridFields(rows_of(fields.rho, 0), rows_of(fields.mom, 1), rows_of(fields.ener, 0), fields.ratio)
        keep = tuple(slice(None) for _ in self.prolong)
        return admissible_prolongation(self.prolong, self.prolong_positive, window, keep)

    def restrict_into(self, params: Params, coarse: State, fine: State, t, placement: Placement) -> State:
        """The restricted coarse rows get the fine particles remeshed onto them (M'4, toward the B-spline where
        M'4 is inadmissible), as `TwoLevel.restrict_into` on the window."""
        gr = TRANSFER_KERNEL.radius * self.ratio
        solver = self.placed_solver(placement)
        geo = solver.geometry
        fields = GridFields(pad(fine.rho, gr), pad(fine.mom, gr, 1), pad(fine.ener, gr), pad(fine.rho, gr))
        centres = geo.centres(gr)
        lo, hi = self.sides_open(placement.offset)
        for side, b, is_open in (("lo", self.domain_edges[0], lo), ("hi", self.domain_edges[1], hi)):
            filled = b.fill(fields, 0, side, gr, t, centres, params)
            fields = jax.tree.map(lambda f, z, o=is_open: jnp.where(o, z, f), filled, fields)
        for axis, (ax, (lo_b, hi_b)) in enumerate(zip(self.spans, self.coarse.boundaries[1:], strict=True), start=1):
            for side, b, is_open in (("lo", lo_b, ax.lo_open), ("hi", hi_b, ax.hi_open)):
                if not is_open:  # an open side's pad stays zero: no restricted cell's stencil reaches it
                    fields = b.fill(fields, axis, side, gr, t, centres, params)
        stacked = jnp.concatenate([fields.rho[None], fields.mom, fields.ener[None]]) * geo.volumes(gr)
        inner = tuple(slice(gr, -gr) for _ in self.prolong)
        cvol = self._block(self.coarse.geometry.volumes(0), placement.offset, 0)
        high = _apply(self.restrict, stacked, 1, inner) / cvol
        low = _apply(self.restrict_positive, stacked, 1, inner) / cvol
        d = geo.vector_dim
        c = admissible_fraction(low, high - low, d)
        out = low + c * (high - low)
        mask = self._block(self.restricted(placement), placement.offset, 0)

        def put(a, new, lead):
            old = self._block(a, placement.offset, lead)
            start = (0,) * lead + (placement.offset,) + tuple(ax.start for ax in self.spans)
            start = tuple(jnp.asarray(k, placement.offset.dtype) for k in start)
            return jax.lax.dynamic_update_slice(a, jnp.where(mask, new, old), start)

        return State(put(coarse.rho, out[0], 0), put(coarse.mom, out[1 : 1 + d], 1), put(coarse.ener, out[1 + d], 0))

    # -- the step ------------------------------------------------------------------------------------------

    def step(self, params: Params, levels: PlacedLevels, t, dt) -> tuple[PlacedLevels, StepInfo]:
        """One coarse step: coarse dt; while the window is active, `ratio` fine sub-steps fed by the coarse level
        and the restriction; then, every `every` steps, the regridding."""
        pl = levels.placement
        coarse_new, info_c = self.coarse.step(params, levels.coarse, t, dt)

        def refined(_):
            old = self.prolongate(params, levels.coarse, t, pl.offset)
            new = self.prolongate(params, coarse_new, t + dt, pl.offset)
            lo, hi = self.sides_open(pl.offset)
            fill = CoarseFill(old, new, jnp.asarray(t), jnp.asarray(dt))
            edges = (WindowEdge(self.domain_edges[0], fill, ~lo), WindowEdge(self.domain_edges[1], fill, ~hi))
            solver = self.placed_solver(pl, edges, fill)
            zone2 = self.zone2(pl)

            def overwrite(fine, fields):
                return overwritten(fine, fields, zone2, solver.ghost)

            fine, info = subcycle(solver, overwrite, params, levels.fine, info_c, old, new, t, dt, self.ratio)
            return self.restrict_into(params, coarse_new, fine, t + dt, pl), fine, info

        def coarse_only(_):
            return coarse_new, levels.fine, info_c

        coarse, fine, info = jax.lax.cond(pl.active, refined, coarse_only, None)
        steps = pl.steps + 1
        placed = PlacedLevels(coarse, fine, Placement(pl.offset, pl.active, steps))
        if self.every == 1:
            return self.regrid(params, placed, t + dt), info
        due = steps % self.every == 0
        return jax.lax.cond(due, lambda s: self.regrid(params, s, t + dt), lambda s: s, placed), info

    def guarded(self, levels: PlacedLevels) -> tuple[Array | None, ...]:
        """All coarse cells and, while the window is active, the fine level's zone 1 at its placement (zone 2 is
        overwritten before the next sub-step; an inactive window's cells are filled anew when it activates)."""
        pl = levels.placement
        return None, ~self.zone2(pl) & pl.active

    def stable_dt(self, params: Params, levels: PlacedLevels):
        """The coarse level's limit and, while the window is active, `ratio` times the fine level's over zone 1."""
        pl = levels.placement
        c = self.coarse.stable_dt(params, levels.coarse)
        f = self.placed_solver(pl).stable_dt(params, levels.fine, ~self.zone2(pl))
        return jnp.where(pl.active, jnp.minimum(c, self.ratio * f), c)

    # -- placement ---------------------------------------------------------------------------------------

    def placement_for(self, params: Params, coarse: State) -> tuple[Int[Array, ""], Bool[Array, ""]]:
        """The offset that covers the most marked coarse cells (the middle of the best), and whether any is."""
        marked = indicator(params, coarse, self.across) > self.threshold
        if self.buffer:
            k = jnp.ones(2 * self.buffer + 1)
            marked = jnp.convolve(marked.astype(k.dtype), k, mode="same") > 0.5
        cum = jnp.concatenate([jnp.zeros(1, jnp.int32), jnp.cumsum(marked.astype(jnp.int32))])
        covered = cum[self.count :] - cum[: self.n - self.count + 1]
        best = covered == jnp.max(covered)
        first = jnp.argmax(best).astype(jnp.int32)
        last = self.n - self.count - jnp.argmax(best[::-1]).astype(jnp.int32)
        return ((first + last) // 2).astype(jnp.int32), jnp.any(marked)

    def fresh_cells(self, params: Params, coarse: State, t, offset) -> State:
        """The window's cells from the coarse solution, as `prolongate` gives it (admissible: cold gas next to a
        shock)."""
        g = self.fine.ghost
        f = self.prolongate(params, coarse, t, offset)
        return State(interior(f.rho, g), interior(f.mom, g, 1), interior(f.ener, g))

    def regrid(self, params: Params, levels: PlacedLevels, t) -> PlacedLevels:
        """The window moved to where the indicator puts it (kept where nothing is marked): the fine cells that
        stay inside keep their values, the others take the coarse solution interpolated."""
        pl = levels.placement
        offset, active = self.placement_for(params, levels.coarse)
        offset = jnp.where(active, offset, pl.offset)
        nf = self.count * self.ratio
        src = jnp.arange(nf, dtype=offset.dtype) + (offset - pl.offset) * self.ratio
        kept = pl.active & (src >= 0) & (src < nf)
        src = jnp.clip(src, 0, nf - 1)
        fresh = self.fresh_cells(params, levels.coarse, t, offset)

        def moved(a, new, lead):
            shape = (1,) * lead + (nf,) + (1,) * (a.ndim - lead - 1)
            return jnp.where(kept.reshape(shape), jnp.take(a, src, axis=lead), new)

        fine = State(
            moved(levels.fine.rho, fresh.rho, 0),
            moved(levels.fine.mom, fresh.mom, 1),
            moved(levels.fine.ener, fresh.ener, 0),
        )
        return PlacedLevels(levels.coarse, fine, Placement(offset, active, pl.steps))


def indicator(params: Params, state: State, across: Bool[Array, " *other"] | None = None) -> Float[Array, " n"]:
    """Per coarse cell of axis 0, the largest scaled jump along any axis over the other axes (over the cells
    `across` of them, if given), in [0, 1]: of density, |rho_j+1 - rho_j-1| / (rho_j+1 + rho_j-1), and of pressure
    against the momentum flux, |p_j+1 - p_j-1| / (p_j+1 + p_j-1 + (rho u^2)_j+1 + (rho u^2)_j-1), so that the
    relative noise of a cold gas' tiny pressure does not count (the edge cells are compared with themselves).
    Jumps along the other axes count too: a front whose normal lies across axis 0 (the quarter circle of a
    Cartesian Noh shock where it meets the y axis) marks its rows."""
    p = state.pressure(params)
    flux = p + jnp.sum(state.mom * state.velocity(), axis=0)
    out = None
    for axis in range(state.rho.ndim):
        for f, scale in ((state.rho, state.rho), (p, flux)):
            up, down = _neighbours(f, axis)
            s_up, s_down = _neighbours(scale, axis)
            den = s_up + s_down
            jump = jnp.where(den > 0.0, jnp.abs(up - down) / jnp.where(den > 0.0, den, 1.0), 0.0)
            if across is not None:
                jump = jnp.where(across[None], jump, 0.0)
            jump = jnp.max(jump.reshape(jump.shape[0], -1), axis=1)
            out = jump if out is None else jnp.maximum(out, jump)
    return out


def _neighbours(f: Array, axis: int = 0) -> tuple[Array, Array]:
    """f at j + 1 and j - 1 along `axis`, the edge cells repeated."""
    n = f.shape[axis]
    first, last = jax.lax.slice_in_dim(f, 0, 1, axis=axis), jax.lax.slice_in_dim(f, n - 1, n, axis=axis)
    padded = jnp.concatenate([first, f, last], axis=axis)
    return jax.lax.slice_in_dim(padded, 2, n + 2, axis=axis), jax.lax.slice_in_dim(padded, 0, n, axis=axis)
