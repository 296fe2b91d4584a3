"""A level decomposed across devices: slabs of logical axis 0, halo exchange, global reductions.

The grid is cut into `parts` equal slabs along logical axis 0 (x on Cartesian grids, r on polar and radial grids,
so that the theta FFT of the pole filter stays on one device). Every device runs the ordinary `LevelSolver` step
on its slab, inside `jax.shard_map`:

* its geometry is the whole grid's with a `RowWindow` (the slab's rows; the offset comes from `lax.axis_index`),
  so position-dependent constants (centres, volumes, chords) are the whole grid's, sliced;
* the ghost layers of axis 0 are a `Halo`: the neighbouring slab's edge cells (`lax.ppermute`), refilled at every
  stage as any boundary is. The first and last slabs keep the domain's own conditions there (a periodic axis 0
  wraps around). The ghost width derived from the stencils (`LevelSolver.ghost`) is what makes the slab's step
  equal to the whole grid's: the halo carries exactly the cells whose particles reach the slab, and their rates;
* the step's diagnostics (largest displacement, smallest Jacobian) and the CFL limit are reduced over the slabs
  (`lax.pmax`, `lax.pmin`), so every device takes the same dt and the guard sees the whole grid.

Outside the step the state is an ordinary global array sharded along axis 0 (`NamedSharding`), so the driver's
loop, guard and outputs are the same code as on one device. Sums are added in another order than on one device,
so results agree to round-off (tested to 1e-12 relative in float64), not bit for bit.

Two levels (`ShardedTwoLevel`): the fine level is cut as above and the coarse level is replicated, every device
taking the coarse step (1/64 of the fine level's cell updates in the paper's run). Each slab prolongs the coarse
solution onto its own rows; the restriction adds the slabs' partial sums (`lax.psum`).

Where it is not exact: the ghost width counts the kernel, operator and interpolation radii, but not the flux limiter's
neighbour (`limiter_radius`) nor the particle repair's neighbourhood (`remeshing/repair.py`). Where the limiter or the
repair acts within about three cells of a slab boundary, the slab sees zero-filled data that the whole grid does not,
and the runs differ there by more than round-off (the same width is what the domain's own boundaries get). Slabs have an
even number of cells, so the repair pairs particles as on the whole grid.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P
from jaxtyping import Array

from .boundary import AbstractBoundary, GridFields, Periodic
from .errors import InputError
from .geometry.base import SLAB_AXIS, RowWindow
from .hierarchy import Levels, TwoLevel, _apply, restriction_ghost, subcycle
from .physics import Params
from .state import State
from .step import LevelSolver, StepInfo
from .stepper import AbstractStepper

AXIS = SLAB_AXIS
"""Name of the mesh axis along which the grid's logical axis 0 is cut."""


def _slab(a, start: int, stop: int, lead: int):
    return a[(slice(None),) * lead + (slice(start, stop),)]


def _fields_stack(fields: GridFields) -> jax.Array:
    return jnp.concatenate([fields.rho[None], fields.mom, fields.ener[None], fields.ratio[None]])


class Halo(AbstractBoundary):
    """A slab's side of axis 0: the neighbouring slab's edge cells; on the domain's edge, the domain's condition.

    `edge` is the whole grid's condition on this side. It acts on the first (lo) or last (hi) slab only, except a
    periodic one, which becomes a halo that wraps around."""

    edge: AbstractBoundary
    parts: int = eqx.field(static=True)

    @property
    def periodic(self) -> bool:
        return isinstance(self.edge, Periodic)

    def _at_edge(self, side: str):
        index = jax.lax.axis_index(AXIS)
        return index == (0 if side == "lo" else self.parts - 1)

    def fill(self, fields, axis, side, ghost, t, centres, params):
        if axis != 0:
            raise ValueError("Halo: only logical axis 0 is decomposed")
        g = ghost
        n = fields.rho.shape[0] - 2 * g
        stack = _fields_stack(fields)
        if side == "lo":  # my last interior cells go up to the next slab's lo ghosts
            send = _slab(stack, n, n + g, 1)
            perm = [(i, i + 1) for i in range(self.parts - 1)] + ([(self.parts - 1, 0)] if self.periodic else [])
            dest = slice(0, g)
        else:  # my first interior cells go down to the previous slab's hi ghosts
            send = _slab(stack, g, 2 * g, 1)
            perm = [(i + 1, i) for i in range(self.parts - 1)] + ([(0, self.parts - 1)] if self.periodic else [])
            dest = slice(n + g, n + 2 * g)
        got = jax.lax.ppermute(send, AXIS, perm)
        if not self.periodic:
            physical = _slab(
                _fields_stack(self.edge.fill(fields, axis, side, g, t, centres, params)), dest.start, dest.stop, 1
            )
            got = jnp.where(self._at_edge(side), physical, got)
        d = fields.mom.shape[0]
        new = stack.at[:, dest].set(got)
        return GridFields(new[0], new[1 : 1 + d], new[1 + d], new[2 + d])

    def image_sources(self, a, axis, side, ghost, lead):
        """The first or last slab keeps the domain's images (the polar fold); elsewhere the halo's sources are
        computed from the halo's fields, as the neighbour computes them."""
        if self.periodic or type(self.edge).image_sources is AbstractBoundary.image_sources:
            return a
        return jnp.where(self._at_edge(side), self.edge.image_sources(a, axis, side, ghost, lead), a)


def _across_slabs(info: StepInfo) -> StepInfo:
    """The step's diagnostics over all slabs: the levels' capped-heat-flux bits or-ed bit by bit (a pmax of the
    whole flag would drop a level's bit where another slab has a higher one), for the one or two levels."""
    capped = sum(jax.lax.pmax(info.heat_flux_capped & (1 << lev), AXIS) for lev in range(2))
    return StepInfo(jax.lax.pmax(info.max_displacement, AXIS), jax.lax.pmin(info.min_jacobian, AXIS), capped)


def _state_spec() -> State:
    return State(P(AXIS), P(None, AXIS), P(AXIS))


class ShardedLevel(AbstractStepper):
    """A uniform level whose logical axis 0 is cut into `parts` slabs, one per device of `mesh`; the same
    step / stable_dt interface as `LevelSolver` on global (sharded) states."""

    solver: LevelSolver
    mesh: Mesh = eqx.field(static=True)

    @property
    def parts(self) -> int:
        return int(self.mesh.devices.size)

    @property
    def geometry(self):
        return self.solver.geometry

    @property
    def levels(self) -> tuple[LevelSolver, ...]:
        return self.solver.levels

    @property
    def owned(self) -> tuple[np.ndarray, ...]:
        return self.solver.owned

    @property
    def substeps(self) -> tuple[int, ...]:
        return self.solver.substeps

    @property
    def count(self) -> int:
        """Rows of axis 0 per slab."""
        return self.solver.geometry.shape[0] // self.parts

    def local_solver(self, index) -> LevelSolver:
        """The solver of slab `index` (traced): the windowed geometry, halos on axis 0."""
        return slab_solver(self.solver, self.parts, index)

    def _map(self, fn, in_specs, out_specs):
        return jax.shard_map(fn, mesh=self.mesh, in_specs=in_specs, out_specs=out_specs, check_vma=False)

    def step(self, params: Params, state: State, t, dt) -> tuple[State, StepInfo]:
        def local(params, state, t, dt):
            new, info = self.local_solver(jax.lax.axis_index(AXIS)).step(params, state, t, dt)
            return new, _across_slabs(info)

        spec = _state_spec()
        return self._map(local, (P(), spec, P(), P()), (spec, P()))(params, state, t, dt)

    def stable_dt(self, params: Params, state: State, mask=None):
        if mask is not None:
            raise NotImplementedError("a decomposed level takes its dt over all its cells")

        def local(params, state):
            return jax.lax.pmin(self.local_solver(jax.lax.axis_index(AXIS)).stable_dt(params, state), AXIS)

        return self._map(local, (P(), _state_spec()), P())(params, state)

    def place(self, state: State) -> State:
        """The global state laid out across the slabs' devices."""
        spec = _state_spec()
        return jax.tree.map(lambda a, s: jax.device_put(a, NamedSharding(self.mesh, s)), state, spec)


def slab_solver(solver: LevelSolver, parts: int, index, edges=None) -> LevelSolver:
    """Slab `index` (traced) of `parts` of a level: the windowed geometry, halos on the sides of axis 0. `edges`
    replaces the level's own (lo, hi) conditions of axis 0 (the two-level fine slab's coarse fill)."""
    count = solver.geometry.shape[0] // parts
    geo = dataclasses.replace(solver.geometry, window=RowWindow(count, index * count))
    (lo, hi), *rest = solver.boundaries
    lo, hi = edges or (lo, hi)
    bounds = ((Halo(lo, parts), Halo(hi, parts)), *rest)
    return LevelSolver(geo, bounds, solver.remesher, solver.scheme, open_sides=solver.open_sides)


def _rows(a, index, count: int, extra: int, axis: int = 0):
    """Rows index * count .. + count + 2 extra of a static array (the slab's rows with `extra` padding)."""
    return jax.lax.dynamic_slice_in_dim(jnp.asarray(a), index * count, count + 2 * extra, axis)


class ShardedTwoLevel(AbstractStepper):
    """Two levels with the fine level cut into `parts` slabs of axis 0, one per device, and the coarse level
    replicated: every device takes the coarse step (the coarse level has 1 / ratio^(d+1) of the fine level's
    cell updates: 1/64 in the paper's run), so the exchange needs no coarse halo. Prolongation takes the slab's
    rows of the transfer matrices; restriction adds the slabs' partial sums (`lax.psum`)."""

    two: TwoLevel
    mesh: Mesh = eqx.field(static=True)

    @property
    def parts(self) -> int:
        return int(self.mesh.devices.size)

    @property
    def count(self) -> int:
        """Fine rows of axis 0 per slab."""
        return self.two.fine.geometry.shape[0] // self.parts

    @property
    def levels(self) -> tuple[LevelSolver, ...]:
        return self.two.levels

    @property
    def owned(self) -> tuple[np.ndarray, ...]:
        return self.two.owned

    @property
    def substeps(self) -> tuple[int, ...]:
        return self.two.substeps

    def _local(self, index) -> TwoLevel:
        """The two levels as slab `index` sees them: its rows of the fine level, of zone 2 and of the prolongation."""
        two, count = self.two, self.count
        prolong = (_rows(two.prolong[0], index, count, two.fine.ghost), *two.prolong[1:])
        positive = (_rows(two.prolong_positive[0], index, count, two.fine.ghost), *two.prolong_positive[1:])
        return dataclasses.replace(
            two,
            fine=slab_solver(two.fine, self.parts, index),
            prolong=prolong,
            prolong_positive=positive,
            zone2=_rows(two.zone2, index, count, 0),
            fine_owned=_rows(two.fine_owned, index, count, 0),
        )

    def _fine_solver(self, index, old: GridFields, new: GridFields, t0, dt) -> LevelSolver:
        """The fine slab with the open sides' ghosts filled from the prolonged coarse fields (axis 0: at the
        domain's edge slab only, halos elsewhere)."""
        return slab_solver(self.two.fine_solver(old, new, t0, dt), self.parts, index)

    def _restrict(self, local: TwoLevel, params: Params, coarse: State, fine: State, t, index) -> State:
        """`TwoLevel.restrict_into` over slabs: each slab remeshes its own fine particles (padded with the
        domain's closed conditions on the edge slabs only, zeros elsewhere), and the partial sums are added."""
        two = self.two

        def at_edge(axis, side):  # only the edge slab has the domain's side of axis 0; the others' pads stay zero
            return (index == (0 if side == "lo" else self.parts - 1)) if axis == 0 else None

        fields, vol = two.restriction_fields(params, fine, t, local.fine.geometry, at_edge)
        stacked, inner, cvol = two.restriction_sources(fields, vol)
        gr = restriction_ghost(two.axes)
        cols = lambda m: (_rows(m[0].T, index, self.count, gr).T, *m[1:])  # noqa: E731
        high = jax.lax.psum(_apply(cols(two.restrict), stacked, 1, inner), AXIS) / cvol
        low = jax.lax.psum(_apply(cols(two.restrict_positive), stacked, 1, inner), AXIS) / cvol
        return two.restricted_state(coarse, high, low)

    def _map(self, fn, in_specs, out_specs):
        return jax.shard_map(fn, mesh=self.mesh, in_specs=in_specs, out_specs=out_specs, check_vma=False)

    @staticmethod
    def _spec() -> Levels:
        return Levels(State(P(), P(), P()), _state_spec())

    def step(self, params: Params, levels: Levels, t, dt) -> tuple[Levels, StepInfo]:
        """`TwoLevel.step` on every slab: the coarse step (replicated), the fine sub-steps on the slab, the
        restriction's partial sums added."""

        def local(params, levels, t, dt):
            index = jax.lax.axis_index(AXIS)
            two = self._local(index)
            coarse_new, info_c = two.coarse.step(params, levels.coarse, t, dt)
            old = two.prolongate(params, levels.coarse, t)
            new = two.prolongate(params, coarse_new, t + dt)
            solver = self._fine_solver(index, old, new, t, dt)
            fine_new, info = subcycle(
                solver, two.overwrite_zone2, params, levels.fine, info_c, old, new, t, dt, two.time_ratio
            )
            coarse_new = self._restrict(two, params, coarse_new, fine_new, t + dt, index)
            return Levels(coarse_new, fine_new), _across_slabs(info)

        spec = self._spec()
        return self._map(local, (P(), spec, P(), P()), (spec, P()))(params, levels, t, dt)

    def guarded(self, levels: Levels) -> tuple[Array | None, ...]:
        return self.two.guarded(levels)

    def stable_dt(self, params: Params, levels: Levels):
        def local(params, levels):
            two = self._local(jax.lax.axis_index(AXIS))
            fine = jax.lax.pmin(two.fine.stable_dt(params, levels.fine, ~two.zone2), AXIS)
            return jnp.minimum(two.coarse.stable_dt(params, levels.coarse), two.time_ratio * fine)

        return self._map(local, (P(), self._spec()), P())(params, levels)

    def place(self, levels: Levels) -> Levels:
        """The coarse level on every device, the fine level's slabs one per device."""
        return jax.tree.map(lambda a, s: jax.device_put(a, NamedSharding(self.mesh, s)), levels, self._spec())


def decompose_two(two: TwoLevel, parts: int, devices=None) -> ShardedTwoLevel:
    """Cut a two-level run's fine level into `parts` slabs of axis 0 (the coarse level replicated)."""
    devices = _check_cut(two.fine, parts, devices, at_least=restriction_ghost(two.axes))
    return ShardedTwoLevel(two, Mesh(np.asarray(devices[:parts]), (AXIS,)))


def decompose(solver: LevelSolver, parts: int, devices=None) -> ShardedLevel:
    """Cut a uniform level into `parts` slabs of axis 0 over the first `parts` of `devices` (default: all of
    jax's devices, every host's). Raises ValueError naming `parallel.devices` when the cut is impossible."""
    devices = _check_cut(solver, parts, devices)
    return ShardedLevel(solver, Mesh(np.asarray(devices[:parts]), (AXIS,)))


def _check_cut(solver: LevelSolver, parts: int, devices, at_least: int = 0) -> list:
    """The devices, after checking that the level can be cut into `parts` slabs (ValueError naming the key)."""
    devices = list(jax.devices() if devices is None else devices)
    geo = solver.geometry
    if parts > len(devices):
        hint = " (on CPU: XLA_FLAGS=--xla_force_host_platform_device_count=N before jax starts)"
        raise InputError(f"parallel.devices: {parts} requested, {len(devices)} available{hint}")
    n = geo.shape[0]
    if n % parts:
        raise InputError(f"parallel.devices: {parts} does not divide the {n} cells of axis 0 (grid.n[0])")
    count = n // parts
    if count % 2:
        raise InputError(f"parallel.devices: {parts} slabs of {count} cells: a slab needs an even number of cells")
    if count < max(solver.ghost, at_least):
        raise InputError(
            f"parallel.devices: {parts} slabs of {count} cells are thinner than the {max(solver.ghost, at_least)} "
            "ghost layers"
        )
    geo.check_cut(count, solver.ghost)
    return devices
