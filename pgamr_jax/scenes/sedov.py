"""The Sedov-Taylor blast wave on radial1d (k = 1, 2, 3) and cartesian2d (a quarter, half or full domain).

Gas at rest (rho0, p0) receives the energy e0 in the cells around the origin: those whose centres lie within
`cells` cell widths of it (the first cell on radial1d by default; on cartesian2d with lo = 0 on both axes, the
corner cell of the quarter domain). e0 is the energy of the whole symmetric blast in the convention of
`exact.sedov` (j = 1: per unit area of the half-space r > 0, which is what radial1d k = 1 holds; j = 2: per unit
length; j = 3: in total); a Cartesian domain that stops at a symmetry plane x = 0 or y = 0 gets its share (a
quarter domain e0 / 4). Boundaries: a reflecting centre on radial1d, symmetry planes where lo = 0 on cartesian2d,
outflow at the outer edges (the gas there is at rest until the shock arrives). The exact solution is that of
p0 = 0, which a small p0 (default 1e-5, about 1e-4 of the post-shock pressure of the presets) changes by
O(p0 / p2); p0 > 0 keeps a margin for the positivity floors in the gas ahead of the shock.
"""

import jax.numpy as jnp
import numpy as np

from .. import metrics
from ..boundary import Outflow, Reflect
from ..config.checks import err, integer, real
from ..config.schema import ParamSpec, SceneSchema
from ..errors import InputError
from ..exact import SedovFunctions, sedov_shock, sedov_solution
from ..geometry import Cartesian, Radial
from ..state import State
from .base import AbstractScene, centres
from .noh import radius_and_direction, symmetry_of


def _cell_size(geometry) -> float:
    return geometry.dr if isinstance(geometry, Radial) else min(geometry.spacing)


class Sedov(AbstractScene):
    """Energy e0 released at the origin in gas at rest of density rho0 and pressure p0; k = symmetry_of(geometry)."""

    rho0: float = 1.0
    e0: float = 1.0
    p0: float = 1e-5
    cells: int = 1
    k: int = 3

    name = "sedov"
    radially_symmetric = True

    def boundaries(self, geometry):
        if isinstance(geometry, Radial):
            return ((Reflect(), Outflow()),)
        if isinstance(geometry, Cartesian):
            return tuple((Reflect() if lo == 0.0 else Outflow(), Outflow()) for lo in geometry.lo)
        raise InputError(f"scene 'sedov' does not support geometry {geometry.name}")

    def share(self, geometry) -> float:
        """The fraction of e0 that the domain holds (1/2 per Cartesian axis cut at a symmetry plane)."""
        if isinstance(geometry, Cartesian):
            return 0.5 ** sum(lo == 0.0 for lo in geometry.lo)
        return 1.0

    def deposit(self, geometry) -> np.ndarray:
        """The cells that receive the energy: centres within `cells` cell widths of the origin."""
        r = np.asarray(radius_and_direction(jnp.asarray(centres(geometry)))[0])
        return r < self.cells * _cell_size(geometry)

    def initial(self, geometry, params) -> State:
        dt = params.gamma.dtype
        vol = np.asarray(geometry.volumes(0))
        hot = self.deposit(geometry)
        energy = np.where(hot, self.e0 * self.share(geometry) / np.sum(vol[hot]), 0.0)
        rho = jnp.full(geometry.shape, self.rho0, dt)
        u = jnp.zeros((geometry.vector_dim,) + geometry.shape, dt)
        state = State.from_primitives(params, rho, u, jnp.full(geometry.shape, self.p0, dt))
        return State(state.rho, state.mom, state.ener + jnp.asarray(energy, dt))

    def exact(self, geometry, t, gamma):
        if t <= 0.0:
            return None
        r, out = (np.asarray(a) for a in radius_and_direction(jnp.asarray(centres(geometry))))
        rho, ur, p = sedov_solution(r, t, gamma, self.k, self.e0, self.rho0, self.p0)
        return rho, ur[None] * out, p

    def errors(self, result) -> dict[str, float]:
        """Blast-wave metrics (`metrics.blast_metrics`: L1 of rho, u_r, p, shock radius and peak) against the
        similarity solution, over the composite solution (one level: the grid's shape, whose symmetry they read)."""
        levels, states = result.problem.levels, result.states
        exact = [result.exact(k) for k in range(len(levels))]
        finest = levels[-1].geometry
        if len(levels) > 1:
            pick = result.composite
        else:  # keep the grid's shape (the 2D metrics read its symmetry)
            pick = lambda fn: np.asarray(fn(0, states[0], finest))  # noqa: E731

        def out_dir(g):
            return np.asarray(radius_and_direction(g.centres(0))[1])

        r = pick(lambda k, s, g: radius_and_direction(g.centres(0))[0])
        u_r = pick(lambda k, s, g: np.sum(np.asarray(s.velocity()) * out_dir(g), axis=0))
        u_r_ex = pick(lambda k, s, g: np.sum(exact[k][1] * out_dir(g), axis=0))
        shock = sedov_shock(result.time, result.problem.cfg.physics.gamma, self.k, self.e0, self.rho0)
        h = getattr(finest, "dr", None) or min(finest.spacing)
        params = result.problem.params
        return metrics.blast_metrics(
            r,
            pick(lambda k, s, g: s.rho),
            pick(lambda k, s, g: exact[k][0]),
            (u_r, u_r_ex),
            (pick(lambda k, s, g: s.pressure(params)), pick(lambda k, s, g: exact[k][2])),
            pick(lambda k, s, g: g.volumes(0)),
            h,
            shock.radius,
            shock.rho,
        )


def _origin_on_grid(params, grid) -> None:
    """Cross check: a Cartesian box either starts at the origin (a symmetry plane) or contains it."""
    if grid.lo is None or grid.hi is None:
        return
    for a, (lo, hi) in enumerate(zip(grid.lo, grid.hi, strict=True)):
        if not (lo == 0.0 or lo < 0.0 < hi):
            raise err("grid.lo", f"axis {a} must start at 0 (a symmetry plane) or contain 0, got [{lo!r}, {hi!r}]")


def _build(p, cfg, geometry) -> Sedov:
    k = symmetry_of(geometry)
    try:
        SedovFunctions(cfg.physics.gamma, k)  # refuses a gamma without a standard similarity solution
    except ValueError as e:
        raise InputError(str(e)) from None
    return Sedov(p["rho0"], p["e0"], p["p0"], int(p["cells"]), k)


SCHEMA = SceneSchema(
    name="sedov",
    description="Sedov-Taylor blast wave: energy e0 released at the origin in gas at rest",
    params={
        "rho0": ParamSpec(1.0, real(gt=0), "ambient density, > 0"),
        "e0": ParamSpec(1.0, real(gt=0), "blast energy of the whole symmetric problem, > 0"),
        "p0": ParamSpec(1e-5, real(gt=0), "ambient pressure, > 0 (the exact solution is that of p0 = 0)"),
        "cells": ParamSpec(1, integer(ge=1), "e0 fills the cells within this many cell widths of the origin"),
    },
    geometries=("radial1d", "cartesian2d"),
    build=_build,
    default_grid={"geometry": "radial1d", "r_max": 1.2},
    check_grid=_origin_on_grid,
)
