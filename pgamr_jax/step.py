"""One level, one time step: derivatives on the grid -> Runge-Kutta stages -> push -> remesh.

At the start of a step every particle sits at a cell centre (J = 1), so particle arrays are the (padded) grid
arrays. A particle carries mass m, momentum m u, energy m E and volume V; between two remeshes it obeys
    dx/dt = u_p,  d(m u)/dt = -V grad P,  d(m E)/dt = -V div(P u) + V div(kappa grad e),  dV/dt = V div u,
with P = p + q. The right-hand side of a Runge-Kutta stage is evaluated through the grid: the stage particles
are remeshed (M'4), the ghost layers refilled from the boundary conditions at the stage time, the centred
differences taken, and the results interpolated back to the particles with the same kernel.

Conservative share. A stage source is V_p * interp(F / r), with r = (remeshed particle volume) / (cell volume).
Since interpolation and remeshing use the same weights, sum_p V_p interp_p(F / r) = sum_j V_j F_j exactly, so
centred differences in conservative form keep mass, momentum and energy to round-off. To leading order it is
the plain V_p interp(F) of the paper (r = 1 + O(h^2)), and at the first stage (particles on the nodes) it is
exactly that.

On grids whose cell volumes vary (polar, cylindrical and spherical radial) every remesh is followed by the
conservative volume-defect correction (`remeshing/volume_defect.py`), which keeps uniform states, and there the volume
source takes the conservative share too (V_p interp(div u / r)), so that the particles' total volume changes only
by what crosses the boundary.

Before each remesh the remesher may repair the particles whose internal energy the update drove below a floor
(the positive remeshers do, conservatively: `remeshing/repair.py`); for the plain kernels this is the identity.

The module is longer than most because `LevelSolver` is one static object whose sub-steps (fields, rates, stages,
push, remesh, the derived radii) read each other's static data; split apart they would pass it all around.
"""

from __future__ import annotations

import dataclasses
import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

from . import operators
from .boundary import AbstractBoundary, GridFields, fill_ghosts, interior, pad
from .geometry.base import AbstractGeometry
from .physics import (
    VISCOSITY_RADIUS,
    Params,
    capped_conductivity,
    heat_conductivity,
    hyperviscosity,
    pressure,
    sound_speed,
    viscosity,
)
from .remeshing import AbstractRemesher, computed_apart, interpolate, remesh, symmetric_sum, volume_defect
from .rk import ButcherTableau
from .state import State
from .stepper import AbstractStepper

MAX_DISPLACEMENT_CELLS = 1
"""A particle may move less than one cell per step: the fixed gather stencil relies on it."""


class Particles(eqx.Module):
    """What a particle carries besides its (constant) mass: displacement from its cell centre, m u, m E, V."""

    delta: Float[Array, " d *padded"]
    mom: Float[Array, " d *padded"]
    ener: Float[Array, " *padded"]
    vol: Float[Array, " *padded"]


class StepInfo(eqx.Module):
    """Per-step diagnostics over the particles that reach the interior, and on which levels the heat flux's
    conductivity was capped at its explicit stability limit (`physics.capped_conductivity`) in an interior cell
    whose length along the capped axis is at least the viscosity's h (bit l for level l): the coefficients then ask
    for more heat flux than the step allows, which the summary reports. A stepper without a heat flux leaves it 0."""

    max_displacement: Float[Array, ""]
    min_jacobian: Float[Array, ""]
    heat_flux_capped: Int[Array, ""] | int = 0

    def merged(self, other: StepInfo) -> StepInfo:
        """The diagnostics of two steps (or levels) together: the worst of each."""
        return StepInfo(
            jnp.maximum(self.max_displacement, other.max_displacement),
            jnp.minimum(self.min_jacobian, other.min_jacobian),
            self.heat_flux_capped | other.heat_flux_capped,
        )

    def on_level(self, level: int) -> StepInfo:
        """A level solver's diagnostics (its flag on bit 0) as those of level `level` of a hierarchy."""
        return dataclasses.replace(self, heat_flux_capped=self.heat_flux_capped << level)


class LevelSolver(AbstractStepper):
    """Everything static about one level: geometry, boundaries, kernel, time scheme; derived ghost width."""

    geometry: AbstractGeometry
    boundaries: tuple[tuple[AbstractBoundary, AbstractBoundary], ...]
    remesher: AbstractRemesher
    scheme: ButcherTableau
    loop_stages: bool = eqx.field(static=True, default=False)
    """Run the Runge-Kutta stages as one loop, compiled once (`_stages`): set for the levels of a two-level run
    with a positive remesher, where compile time dominates."""
    open_sides: tuple[tuple[bool, bool], ...] = eqx.field(static=True, default=())
    """(lo, hi) per axis: the sides whose ghosts hold another level's data (a fine block's sides facing the coarse
    level; empty: none). The repair is split at the front those ghosts' influence has reached at each remesh
    (`repair_groups`), so it adds nothing to the step's dependence on them and zone 2 need not hold its radius."""

    @property
    def kernel(self):
        """The interpolation kernel (also the remeshing stencil)."""
        return self.remesher.kernel

    @property
    def reach(self) -> int:
        """Ghost layers whose particles can deposit into the interior (|lam| < 1, support < radius)."""
        return MAX_DISPLACEMENT_CELLS + self.kernel.radius - 1

    @property
    def operator_radius(self) -> int:
        """Radius of the grid operators of one evaluation: grad(p + q) differentiates q(div u) again."""
        return self.geometry.operator_radius + VISCOSITY_RADIUS

    @property
    def ghost(self) -> int:
        """Ghost layers: depositing particles (reach), their interpolation stencil (reach), the operators."""
        return 2 * self.reach + self.operator_radius

    @property
    def step_radius(self) -> int:
        """One step's domain of numerical dependence (cells): a new node value depends on old values no farther.

        Stage 1 rates read the grid operators (operator_radius). Stage i > 1 rates interpolate (reach) the
        grid fields, which take the operators of a remeshed grid (reach + limiter), whose particles moved with
        the earlier stages' rates and were repaired (repair radius) first. The final remesh adds reach + limiter +
        repair. With `open_sides` this is the dependence on those sides' ghosts, to which the split repair adds
        nothing. Zone 2 of a fine block has this width.
        """
        radii, remesh_reach = self._rate_radii()
        used = [r for r, b in zip(radii, self.scheme.b, strict=True) if b != 0.0]
        return max(used) + remesh_reach

    def _rate_radii(self) -> tuple[list[int], int]:
        """The dependence radius of each stage's rates, and what a remesh adds (reach, limiter and, unless split
        by `open_sides`, the repair)."""
        repair = 0 if self.open_sides else self.remesher.repair_radius
        remesh_reach = self.reach + self.remesher.limiter_radius + repair
        radii: list[int] = []
        for i in range(self.scheme.stages):
            used = [radii[j] for j, a in enumerate(self.scheme.a[i]) if a != 0.0]
            if i == 0:
                radii.append(self.operator_radius)
            else:
                radii.append(max(used, default=0) + remesh_reach + self.operator_radius + self.reach)
        return radii, remesh_reach

    def _repair_fronts(self) -> list[int]:
        """Per tableau row 0 .. stages (b last): how deep (cells from an open side) the ghosts' influence has
        reached in the particles that row's combination of rates gives, before their repair."""
        radii, _ = self._rate_radii()
        return [
            max((r for r, c in zip(radii, row, strict=True) if c != 0.0), default=0)
            for row in _tableau_rows(self.scheme)
        ]

    def repair_groups(self) -> Array | None:
        """Per tableau row, the particles (padded grid) out of the open sides' ghosts' reach: the repair takes
        them apart from the others (`remeshing/repair.py`), so neither group's repair reads the other's. None
        without open sides. Stacked on a leading row axis. Axis 0 is taken in the frame of the block's sides
        (`_split_frame`: a slab's rows of the whole grid, or a moving window's own, traced)."""
        if not self.open_sides:
            return None
        g = self.ghost
        shape = self.geometry.shape
        lo, hi, n0, offset = self._split_frame()
        depth0 = (jnp.arange(-g, shape[0] + g) + offset).reshape((-1,) + (1,) * (len(shape) - 1))
        masks = []
        for front in self._repair_fronts():
            clear = np.ones(tuple(n + 2 * g for n in shape), bool)
            for axis, ((lo_b, hi_b), n) in enumerate(zip(self.open_sides[1:], shape[1:], strict=True), start=1):
                depth = _padded_index(shape, axis, g)
                if lo_b:
                    clear &= depth >= front
                if hi_b:
                    clear &= n - 1 - depth >= front
            rows = jnp.logical_or(jnp.logical_not(lo), depth0 >= front)
            rows &= jnp.logical_or(jnp.logical_not(hi), n0 - 1 - depth0 >= front)
            masks.append(rows & clear)
        return jnp.stack(masks)

    @property
    def received_depth(self) -> int:
        """Ghost layers whose particles a remesh gives the level's cells anything of: their deposits (`reach`),
        the limiter's neighbours and, on grids that correct the volume defect, the row whose content its flux
        takes."""
        return self.reach + self.remesher.limiter_radius + int(self.geometry.corrects_volume_defect)

    def repair_inert(self) -> np.ndarray | None:
        """The particles (padded grid) of the outer ghost layers whose rates read past the padded grid (the
        operators' refilled edge) and which give the level's cells nothing in a remesh (`received_depth`): the
        repair takes no account of them (`remeshing/repair.py`), so they neither start it nor move energy to or
        from the others, and the cells do not depend on them at all. None where there is no such layer."""
        g = self.ghost
        kept = max(self.received_depth, g - self.operator_radius)
        if kept >= g:
            return None
        shape = self.geometry.shape
        inert = np.zeros(tuple(n + 2 * g for n in shape), bool)
        for axis, n in enumerate(shape):
            index = _padded_index(shape, axis, g)
            inert |= (index < -kept) | (index >= n + kept)
        return inert

    def _defect_fronts(self) -> list[int]:
        """Per tableau row, how deep (cells from an open side) the ghosts' influence reaches in the remeshed grid:
        the particles' front (`_repair_fronts`) plus what the remesh reads (reach and limiter)."""
        _, remesh_reach = self._rate_radii()
        return [front + remesh_reach for front in self._repair_fronts()]

    def _split_frame(self):
        """(lo open, hi open, rows, offset) of axis 0 in the frame of the block's sides: the whole grid's rows and
        the slab's offset in them (a decomposed level); `adaptive.WindowSolver` gives its window's, traced."""
        (lo, hi), n = self.open_sides[0], dataclasses.replace(self.geometry, window=None).shape[0]
        return lo, hi, n, 0 if self.geometry.window is None else self.geometry.window.offset

    def defect_split(self, row):
        """Where the volume-defect correction's radial sum is split for the remesh of tableau row `row`
        (`remeshing/volume_defect.py`): the face of axis 0 through which no defect moves (the ghosts' front of an
        open lo side; None: the first face), and the face at the ghosts' front of an open hi side (None: none),
        whose flux takes its content from the row below. Then the rows out of the ghosts' reach neither receive
        nor lend anything that depends on them. (None, None) without open sides."""
        if not self.open_sides or row is None:
            return None, None
        lo, hi, n, offset = self._split_frame()
        front = jnp.asarray(self._defect_fronts())[row]
        zero = None if lo is False else jnp.where(lo, jnp.minimum(front, n), 0) - offset
        inner = None if hi is False else jnp.where(hi, jnp.maximum(n - front, 0) - offset, -1)
        return zero, inner

    # -- the stepper's description of its one level ----------------------------------------------------------

    @property
    def levels(self) -> tuple[LevelSolver, ...]:
        return (self,)

    @property
    def owned(self) -> tuple[np.ndarray, ...]:
        return (np.ones(self.geometry.shape, bool),)

    @property
    def substeps(self) -> tuple[int, ...]:
        return (1,)

    def place(self, state: State) -> State:
        return state

    # -- the pieces of a step ------------------------------------------------------------------------------

    def padded_fields(self, params: Params, state: State, t) -> GridFields:
        """Interior state padded and ghost-filled at time t."""
        g = self.ghost
        fields = GridFields(pad(state.rho, g), pad(state.mom, g, 1), pad(state.ener, g), pad(state.rho, g) * 0 + 1)
        return fill_ghosts(fields, self.boundaries, g, t, self.geometry.centres(g), params)

    def remesh_particles(
        self, mass, parts: Particles, with_volume: bool = True, row=None
    ) -> tuple[Array, Array | None, Array]:
        """Remesh particles (m, m u, m E, and V if asked) onto the padded grid: (stacked extensive sums, V, lam).
        `row` is the tableau row that gave the particles (static or traced; `defect_split`)."""
        g = self.ghost
        geo = self.geometry
        lam = geo.logical_displacement(parts.delta, g)
        vol = geo.volumes(g)
        corrects = geo.corrects_volume_defect
        extra = parts.vol[None] if with_volume or corrects else None

        def remeshed(lam, stacked, extra):
            return self.remesher.remesh_conserved(
                lam, stacked, geo.vector_dim, extra, volumes=vol, particle_volumes=parts.vol
            )

        stacked = _stack(mass, parts.mom, parts.ener)
        if not corrects:
            conserved, extra = remeshed(lam, stacked, extra)
            return conserved, None if extra is None else extra[0], lam
        # computed apart: the correction reads the remeshed fields at several offsets, and XLA would fuse the
        # remesh's stencil sums into each of those reads
        conserved, extra = computed_apart(remeshed, lam, stacked, extra)
        zero_face, inner_face = self.defect_split(row)
        conserved = volume_defect.corrected(conserved, extra[0], vol, g, geo.preceding_defect, zero_face, inner_face)
        return conserved, extra[0], lam

    def stage_fields(self, params: Params, conserved, volume, t) -> GridFields:
        """Grid fields of remeshed stage particles, the ghosts refilled at time t."""
        g = self.ghost
        vol = self.geometry.volumes(g)
        m, mom, ener = _unstack(conserved, 0, self.geometry.vector_dim, 0)
        fields = GridFields(m / vol, mom / vol, ener / vol, volume / vol)
        return fill_ghosts(fields, self.boundaries, g, t, self.geometry.centres(g), params)

    def rates(
        self, params: Params, fields: GridFields, lam, mass, parts: Particles, dt, moved=None
    ) -> tuple[Particles, Bool[Array, ""]]:
        """Time derivatives of the particle quantities, evaluated through the grid fields: interpolated to the
        particles at lam (none if lam is None, or where the traced flag `moved` is false: particles on nodes).
        Without the hyperviscosity, which `hyperviscous_rates` evaluates once a step. The step's `dt` caps the heat
        flux's conductivity at its explicit stability limit (`physics.capped_conductivity`); the flag returned
        says whether the cap bound in an interior cell at least h long along the axis."""
        geo = self.geometry
        u = fields.mom / fields.rho
        p = pressure(params, fields.rho, fields.mom, fields.ener)
        c = sound_speed(params, fields.rho, p)
        h = geo.length_scale(self.ghost)
        divu = geo.divergence(u)
        # the ghost rows' divergence replaced by their images' (the polar fold): the signed-r faces of the rows
        # below r = 0 do not close for a flow across the origin, and grad q at the first ring reads them
        divu = self._image_sources(divu)[0]
        big_p = p + viscosity(params, fields.rho, c, divu, h)
        e = p / ((params.gamma - 1.0) * fields.rho)
        kappa = heat_conductivity(params, fields.rho, c, divu, h)
        bound = []

        def capped(k, axis):
            h_axis = geo.axis_spacing(axis, self.ghost)
            k_axis = capped_conductivity(k, fields.rho, h_axis, dt)
            # reported where the cell is not narrower than h, the length the coefficients are set on: where it is
            # (a polar ring's arc near the origin) the cap is the grid's, whatever the coefficients
            bound.append(jnp.any(interior((k_axis < k) & (h_axis >= h), self.ghost)))
            return k_axis

        heat = geo.diffusion(kappa, e, capped)
        s_mom = -geo.gradient(big_p) / fields.ratio
        s_ener = (heat - geo.divergence(big_p * u)) / fields.ratio
        # where the volume defect is corrected, the volume source takes the conservative share too: the particles'
        # total volume then changes by what crosses the boundary, not by the stages' interpolation error, which
        # the correction would carry out through the outer face (`remeshing/volume_defect.py`)
        s_div = divu / fields.ratio if geo.corrects_volume_defect else divu
        s_mom, scalars = geo.filter_sources(s_mom, jnp.stack([s_ener, s_div]), self.ghost)
        s_mom, s_ener, s_vol = self._image_sources(s_mom, scalars[0], scalars[1])
        if lam is not None:
            stacked = _stack(s_mom, s_ener, s_vol)
            if moved is None:
                stacked = interpolate(self.kernel, lam, stacked)
            else:
                stacked = jax.lax.cond(moved, lambda f: interpolate(self.kernel, lam, f), lambda f: f, stacked)
            s_mom, s_ener, s_vol = _unstack(stacked, self.geometry.vector_dim, 0, 0)
        rates = Particles(parts.mom / mass, parts.vol * s_mom, parts.vol * s_ener, parts.vol * s_vol)
        return rates, functools.reduce(jnp.logical_or, bound)

    def hyperviscous_rates(self, params: Params, fields0: GridFields, y0: Particles, dt) -> Particles:
        """The hyperviscosity's share of the rates, from the state at the start of the step (particles on the
        nodes, r = 1) and added to every stage's rates: the damping is applied once a step, explicitly, at 1/stages
        the cost of a term in every stage (its own error is O(dt h^2) per unit time; the spectral radius stays 1
        on the whole map, `pgamr_jax/bench/studies/linear_stability.py`). Filtered and imaged like the other sources."""
        u = fields0.mom / fields0.rho
        c = sound_speed(params, fields0.rho, pressure(params, fields0.rho, fields0.mom, fields0.ener))
        force, work = self._hyperviscous(params, fields0.rho, c, u, dt)
        force, scalars = self.geometry.filter_sources(force, jnp.stack([work, jnp.zeros_like(work)]), self.ghost)
        force, work, _ = self._image_sources(force, scalars[0], scalars[1])
        zero = jnp.zeros_like(y0.delta)
        return Particles(zero, y0.vol * force, y0.vol * work, jnp.zeros_like(y0.vol))

    def _hyperviscous(self, params: Params, rho, c, u, dt):
        """Force and work of the fourth-order viscosity (`physics.hyperviscosity`), axis by axis: the momentum flux
        nu d(d^2 u / dn^2)/dn through the faces normal to each logical axis, and its work with the face velocity
        (Galilean invariant, total energy kept to round-off). Radius 2, as grad(p + q). On polar2d along r only
        (`Polar.hyperviscous_axes`)."""
        geo = self.geometry
        force = jnp.zeros_like(u)
        work = {}
        for axis in geo.hyperviscous_axes:
            nu = hyperviscosity(params, rho, c, dt, geo.axis_spacing(axis, self.ghost))
            curvature = geo.axis_flux_divergence(geo.axis_flux(None, u, axis, 1), axis, 1)
            flux = geo.axis_flux(nu, curvature, axis, 1)
            force = force - geo.axis_flux_divergence(flux, axis, 1)
            face_u = operators.face_average(u, axis + 1)
            power = geo.axis_flux_divergence(flux * face_u, axis, 1)
            work.update({(axis, k): power[k] for k in range(u.shape[0])})
        # the work's (axis, component) terms summed with their images about the diagonal (the other axis, the other
        # component) first: bitwise symmetric in 2D
        last = geo.ndim - 1
        return force, -symmetric_sum(work, mirror=lambda key: (last - key[0], last - key[1]))

    def _image_sources(self, *fields):
        """Let boundaries whose ghosts are images replace the ghost-layer values of fields (sources, div u) by the
        images' (then the ghost particles move exactly like the interior particles they mirror), then refill the
        periodic axes."""
        g = self.ghost
        out = list(fields)
        for axis, (lo, hi) in enumerate(self.boundaries):
            for side, b in (("lo", lo), ("hi", hi)):
                out = [b.image_sources(a, axis, side, g, a.ndim - self.geometry.ndim) for a in out]
        return tuple(out)

    def _reaching(self, a: Array, lead: int = 0) -> Array:
        """The interior plus the ghost layers whose particles reach it."""
        cut = self.ghost - self.reach
        return a[(slice(None),) * lead + (slice(cut, -cut),) * (a.ndim - lead)]

    def stable_dt(self, params: Params, state: State, mask=None):
        """The acoustic limit dt with (|u| + c) dt / h = 1 (multiply by the CFL number), over the cells in mask."""
        c = sound_speed(params, state.rho, state.pressure(params))
        return self.geometry.stable_dt(state.velocity(), c, mask)

    def _start(self, params: Params, state: State, t):
        """The particles on the nodes at t (mass, y0) and the grid fields they are."""
        vol = self.geometry.volumes(self.ghost)
        fields0 = self.padded_fields(params, state, t)
        mass = fields0.rho * vol
        y0 = Particles(jnp.zeros_like(fields0.mom), fields0.mom * vol, fields0.ener * vol, vol)
        return mass, y0, fields0

    def _stages(self, params: Params, mass, y0: Particles, fields0: GridFields, t, dt, last: int):
        """Stages 0 .. `last`: stage 0 takes the rates of the particles on the nodes (no remesh, no
        interpolation); stage s > 0 combines the rates so far with row s of the tableau (row `stages` is b),
        repairs and remeshes, and below the scheme's last stage evaluates its rates. Returns the rates, the
        remeshed state of stage `last` and the diagnostics (displacement, Jacobian, heat flux capped).

        Unrolled, or with `loop_stages` as one `lax.scan` over the stages, so that the update, repair, remesh and
        rates are compiled once. The loop shortens the compile of a two-level step, which holds two levels' stages,
        at the same step time; on one level the compile it saves is small and it costs steady time (the carried
        stage rates and the `cond`s cut fusions), so one-level runs stay unrolled (docs/design-decisions.md, "The
        stages as one loop for the positive remeshers"). Zero tableau entries add exact zeros: both give the same
        results.
        """
        hyper = self.hyperviscous_rates(params, fields0, y0, dt)
        if not self.loop_stages:
            return self._unrolled_stages(params, mass, y0, fields0, t, dt, last, hyper)
        scheme = self.scheme
        n = scheme.stages
        dtype = y0.ener.dtype
        coef = jnp.asarray(_tableau_rows(scheme), dtype=dtype)
        nodes = jnp.asarray(list(scheme.c) + [1.0], dtype=dtype)
        ks = jax.tree.map(lambda a: jnp.zeros((n,) + a.shape, a.dtype), y0)
        vol = self.geometry.volumes(self.ghost)
        lam0 = jnp.zeros((self.geometry.ndim,) + mass.shape, dtype)  # the particles on the nodes
        blank = jnp.zeros((self.geometry.vector_dim + 2,) + mass.shape, dtype)

        def stage(carry, s):
            ks, max_lam, min_jac, capped, _ = carry

            corrects = self.geometry.corrects_volume_defect  # then the remesh returns the volume too

            def moved(ks):
                y = self._repaired(mass, y0, _combine_stacked(y0, dt, coef[s], ks), s)
                conserved, volume, lam = self.remesh_particles(mass, y, with_volume=False, row=s)
                return (y, conserved, lam) + ((volume,) if corrects else ())

            skip = (y0, blank, lam0) + ((vol,) if corrects else ())
            y, conserved, lam, *moved_volume = jax.lax.cond(s > 0, moved, lambda ks: skip, ks)
            tracked = self._track(max_lam, min_jac, lam, y, vol)
            max_lam, min_jac = jax.tree.map(lambda a, b: jnp.where(s > 0, a, b), tracked, (max_lam, min_jac))

            def with_rates(ks, capped):
                def remeshed(_):
                    # the volume as `remesh_conserved` remeshes its `extra` fields (plain kernel); apart here, as the
                    # last stage (traced s) needs none, unless the volume-defect correction remeshed it already
                    if corrects:
                        volume = moved_volume[0]
                    else:
                        volume = remesh(self.kernel, lam, y.vol[None])[0]
                    return self.stage_fields(params, conserved, volume, t + nodes[s] * dt)

                fields = jax.lax.cond(s > 0, remeshed, lambda _: fields0, None)
                k, bound = self.rates(params, fields, lam, mass, y, dt, moved=s > 0)
                k = _plus(k, hyper)
                # an update slice, not .at[s].set: that scatter became a bounds-checked select over all the rates
                ks = jax.tree.map(lambda a, b: jax.lax.dynamic_update_index_in_dim(a, b, s, 0), ks, k)
                return ks, capped | bound

            ks, capped = jax.lax.cond(s < n, with_rates, lambda ks, capped: (ks, capped), ks, capped)
            return (ks, max_lam, min_jac, capped, conserved), None

        zero = jnp.zeros((), dtype)
        start = (ks, zero, zero + 1.0, jnp.zeros((), bool), blank)
        (ks, max_lam, min_jac, capped, conserved), _ = jax.lax.scan(stage, start, jnp.arange(last + 1))
        return ks, conserved, StepInfo(max_lam, min_jac, capped.astype(jnp.int32))

    def _unrolled_stages(self, params: Params, mass, y0: Particles, fields0: GridFields, t, dt, last: int, hyper):
        """`_stages` with the stages unrolled (rates kept as a list)."""
        scheme = self.scheme
        rows = _tableau_rows(scheme)
        vol = self.geometry.volumes(self.ghost)
        max_lam = jnp.zeros((), dtype=y0.ener.dtype)
        min_jac = jnp.ones((), dtype=y0.ener.dtype)
        capped = jnp.zeros((), bool)
        ks: list[Particles] = []
        conserved = None
        for s in range(last + 1):
            if s == 0:
                y, fields, lam = y0, fields0, None
            else:
                y = self._repaired(mass, y0, _combine(y0, dt, rows[s], ks), s)
                conserved, volume, lam = self.remesh_particles(mass, y, with_volume=s < scheme.stages, row=s)
                max_lam, min_jac = self._track(max_lam, min_jac, lam, y, vol)
            if s < scheme.stages:
                if s > 0:
                    fields = self.stage_fields(params, conserved, volume, t + scheme.c[s] * dt)
                k, bound = self.rates(params, fields, lam, mass, y, dt)
                ks.append(_plus(k, hyper))
                capped = capped | bound
        return ks, conserved, StepInfo(max_lam, min_jac, capped.astype(jnp.int32))

    def final_particles(self, params: Params, state: State, t, dt) -> tuple[Array, Particles, Array, StepInfo]:
        """The particles at the end of the step from t, before their remesh: (mass, particles, lam, info), on the
        padded grid (lam: logical displacements in cells). The tests read the exchange with the boundaries from
        them; `step` remeshes them as its last stage."""
        mass, y0, fields0 = self._start(params, state, t)
        n = self.scheme.stages
        ks, _, info = self._stages(params, mass, y0, fields0, t, dt, n - 1)
        if isinstance(ks, list):
            y1 = _combine(y0, dt, self.scheme.b, ks)
        else:
            y1 = _combine_stacked(y0, dt, jnp.asarray(self.scheme.b, dtype=y0.ener.dtype), ks)
        y1 = self._repaired(mass, y0, y1, n)
        lam = self.geometry.logical_displacement(y1.delta, self.ghost)
        vol = self.geometry.volumes(self.ghost)
        max_lam, min_jac = self._track(info.max_displacement, info.min_jacobian, lam, y1, vol)
        return mass, y1, lam, StepInfo(max_lam, min_jac, info.heat_flux_capped)

    def step(self, params: Params, state: State, t, dt) -> tuple[State, StepInfo]:
        """Advance the level by dt from time t."""
        g = self.ghost
        mass, y0, fields0 = self._start(params, state, t)
        _, conserved, info = self._stages(params, mass, y0, fields0, t, dt, self.scheme.stages)
        m, mom, ener = _unstack(conserved, 0, self.geometry.vector_dim, 0)
        v = interior(self.geometry.volumes(g), g)
        new = State(*self.geometry.filter_state(interior(m, g) / v, interior(mom, g, 1) / v, interior(ener, g) / v))
        return new, info

    def _repaired(self, mass, y0: Particles, y: Particles, row) -> Particles:
        """Particles after an update (tableau row `row`, static or traced), with the states that lost positivity
        repaired as the remesher needs (in groups, with open sides: `repair_groups`)."""
        groups = self.repair_groups()
        groups = None if groups is None else jnp.asarray(groups)[row]
        inert = self.repair_inert()
        inert = None if inert is None else jnp.asarray(inert)
        mom, ener = self.remesher.repair(mass, y0.mom, y0.ener, y.mom, y.ener, groups, inert)
        return Particles(y.delta, mom, ener, y.vol)

    def _track(self, max_lam, min_jac, lam, parts: Particles, vol):
        max_lam = jnp.maximum(max_lam, jnp.max(jnp.abs(self._reaching(lam, 1))))
        min_jac = jnp.minimum(min_jac, jnp.min(self._reaching(parts.vol / vol)))
        return max_lam, min_jac


def _padded_index(shape: tuple[int, ...], axis: int, ghost: int) -> np.ndarray:
    """The interior index of each cell of the padded grid along `axis` (-ghost .. n + ghost - 1), shaped to
    broadcast over the other axes."""
    return np.arange(-ghost, shape[axis] + ghost).reshape(tuple(-1 if b == axis else 1 for b in range(len(shape))))


def _tableau_rows(scheme: ButcherTableau) -> list[tuple[float, ...]]:
    """Rows 0 .. stages of the stage combinations: a's rows padded with zeros, then b."""
    n = scheme.stages
    return [tuple(scheme.a[i]) + (0.0,) * (n - len(scheme.a[i])) for i in range(n)] + [tuple(scheme.b)]


def _combine(y0: Particles, dt, coeffs: tuple[float, ...], ks: list[Particles]) -> Particles:
    """y0 + dt * sum_j coeffs[j] k_j, skipping zero coefficients."""
    terms = [(c, k) for c, k in zip(coeffs, ks, strict=False) if c != 0.0]
    if not terms:
        return y0

    def comb(base, *ders):
        acc = terms[0][0] * ders[0]
        for (c, _), d in zip(terms[1:], ders[1:], strict=True):
            acc = acc + c * d
        return base + dt * acc

    return jax.tree.map(comb, y0, *[k for _, k in terms])


def _combine_stacked(y0: Particles, dt, coeffs: Array, ks: Particles) -> Particles:
    """y0 + dt * sum_j coeffs[j] k_j with a traced row of coefficients and the rates stacked along axis 0; the
    zero coefficients add exact zeros, so the result equals the sum over the nonzero ones."""

    def comb(base, stacked):
        acc = coeffs[0] * stacked[0]
        for j in range(1, stacked.shape[0]):
            acc = acc + coeffs[j] * stacked[j]
        return base + dt * acc

    return jax.tree.map(comb, y0, ks)


def _plus(k: Particles, hyper: Particles) -> Particles:
    """Stage rates plus the hyperviscosity's (momentum and energy only)."""
    return Particles(k.delta, k.mom + hyper.mom, k.ener + hyper.ener, k.vol)


def _stack(*arrays: Array) -> Array:
    """Stack scalar fields (grid shape) and vector fields (components first) along one leading axis."""
    grid_ndim = min(a.ndim for a in arrays)
    return jnp.concatenate([a[None] if a.ndim == grid_ndim else a for a in arrays])


def _unstack(stacked: Array, *sizes: int) -> tuple[Array, ...]:
    """Split a stacked array back: size 0 gives a scalar field, n > 0 a vector field of n components."""
    out, i = [], 0
    for n in sizes:
        out.append(stacked[i] if n == 0 else stacked[i : i + n])
        i += max(n, 1)
    return tuple(out)
