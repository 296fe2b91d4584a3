"""Noh's implosion on every geometry: radial1d (k = 1, 2, 3), polar2d, cartesian2d (quarter or full domain).

Boundaries: the exact (time-dependent) inflow state in the ghost cells at the outer edge; a reflecting centre
on radial1d; the fold through the origin on polar2d; symmetry planes x = 0 and y = 0 on the quarter domain.
"""

import jax.numpy as jnp
import numpy as np

from .. import metrics
from ..boundary import AxisFold, Inflow, Periodic, Reflect
from ..config.checks import real
from ..config.schema import ParamSpec, SceneSchema
from ..errors import InputError
from ..exact import noh_jump, noh_solution
from ..geometry import Cartesian, Polar, Radial
from ..state import State
from .base import AbstractScene, centres


def symmetry_of(geometry) -> int:
    """k: 1 planar, 2 cylindrical, 3 spherical."""
    if isinstance(geometry, Radial):
        return geometry.k
    return geometry.ndim


def radius_and_direction(x):
    """Distance from the centre and the outward unit vector (carried components) at points x; one component
    means a radial (or planar) coordinate."""
    if x.shape[0] == 1:
        return jnp.abs(x[0]), jnp.where(x[0] < 0, -1.0, 1.0)[None]
    r = jnp.sqrt(jnp.sum(x**2, axis=0))
    return r, x / jnp.where(r > 0, r, 1.0)


class Noh(AbstractScene):
    """Cold (p0 -> 0) or warm gas of density rho0 falling at speed u0 onto the centre; k = symmetry_of(geometry)."""

    rho0: float = 1.0
    u0: float = 1.0
    p0: float = 1e-6
    k: int = 2

    name = "noh"
    radially_symmetric = True

    def inflow_state(self, t, x, params):
        """The exact pre-shock state: converging flow, adiabatically compressed."""
        r, out = radius_and_direction(x)
        rho = self.rho0 * (1.0 + self.u0 * t / r) ** (self.k - 1)
        p = self.p0 * (rho / self.rho0) ** params.gamma
        return rho, -self.u0 * out, p

    def boundaries(self, geometry):
        inflow = Inflow(self.inflow_state)
        if isinstance(geometry, Radial):
            return ((Reflect(), inflow),)
        if isinstance(geometry, Polar):
            return ((AxisFold(), inflow), (Periodic(), Periodic()))
        if isinstance(geometry, Cartesian):
            return tuple((Reflect() if lo == 0.0 else inflow, inflow) for lo in geometry.lo)
        raise InputError(f"scene 'noh' does not support geometry {geometry.name}")

    def initial(self, geometry, params) -> State:
        x = jnp.asarray(centres(geometry))
        _, out = radius_and_direction(x)
        dt = params.gamma.dtype
        rho = jnp.full(geometry.shape, self.rho0, dt)
        return State.from_primitives(params, rho, (-self.u0 * out).astype(dt), jnp.full(geometry.shape, self.p0, dt))

    def exact(self, geometry, t, gamma):
        r, out = (np.asarray(a) for a in radius_and_direction(jnp.asarray(centres(geometry))))
        rho, ur, p = noh_solution(r, t, gamma, self.rho0, self.u0, self.p0, self.k)
        return rho, ur[None] * out, p

    def errors(self, result) -> dict[str, float]:
        """Noh's metrics (`metrics.noh_metrics`: relative L1, plateau, wall, shock radius, the worst post-shock
        deviation behind the reference shock radius) over the composite solution, and on 2D grids the largest ring
        asymmetry of any level."""
        levels = result.problem.levels
        exact = [result.exact(k) for k in range(len(levels))]
        jump = noh_jump(result.problem.cfg.physics.gamma, self.rho0, self.u0, self.p0, self.k)
        pre = self.rho0 * (1.0 + self.u0 / jump.speed) ** (self.k - 1)
        finest = levels[-1].geometry
        h = getattr(finest, "dr", None) or min(finest.spacing)
        out = metrics.noh_metrics(
            result.composite(lambda k, s, g: radius_and_direction(g.centres(0))[0]),
            result.composite(lambda k, s, g: s.rho),
            result.composite(lambda k, s, g: exact[k][0]),
            result.composite(lambda k, s, g: g.volumes(0)),
            h,
            jump.rho,
            pre,
            jump.speed * result.time,
            rings=False,
        )
        if finest.ndim == 2:  # symmetry of each level's whole grid (about x = y: the square ones)
            polar = isinstance(finest, Polar)
            rhos = [np.asarray(s.rho) for s in result.states]
            out["asymmetry"] = max(metrics.asymmetry(r, polar) for r in rhos if polar or r.shape[0] == r.shape[1])
        return out


SCHEMA = SceneSchema(
    name="noh",
    description="Noh implosion: cold gas moving towards the origin at speed u0",
    params={
        "rho0": ParamSpec(1.0, real(gt=0), "initial density, > 0"),
        "u0": ParamSpec(1.0, real(gt=0), "inflow speed towards the origin, > 0"),
        "p0": ParamSpec(1e-6, real(ge=0), "initial pressure, >= 0"),
    },
    geometries=("cartesian1d", "cartesian2d", "polar2d", "radial1d"),
    build=lambda p, cfg, geometry: Noh(p["rho0"], p["u0"], p["p0"], symmetry_of(geometry)),
    default_grid={"geometry": "radial1d", "r_max": 1.0},
)
