"""Woodward and Colella's interacting blast waves: gas at rest between two reflecting walls, hot at both ends.

On [0, 1] with rho = 1 and u = 0 the pressure is 1000 for x < 0.1, 0.01 between and 100 for x > 0.9 (Woodward &
Colella, J. Comput. Phys. 54 (1984) 115-173): two strong blast waves, their reflections off the walls and their
collision near x = 0.69 at t = 0.028 (the standard end time is 0.038). There is no exact solution; between closed
walls the total mass and energy are conserved, which is what a run can be checked against.
"""

import jax.numpy as jnp
import numpy as np

from ..boundary import Reflect
from ..config.checks import err, real
from ..config.schema import ParamSpec, SceneSchema
from ..state import State
from .base import AbstractScene, centres


class WoodwardColella(AbstractScene):
    """Pressures p_left | p_mid | p_right split at x_left and x_right, density rho0, at rest; walls at both ends."""

    rho0: float = 1.0
    p_left: float = 1000.0
    p_mid: float = 0.01
    p_right: float = 100.0
    x_left: float = 0.1
    x_right: float = 0.9

    name = "woodward_colella"

    def boundaries(self, geometry):
        return ((Reflect(), Reflect()),)

    def initial(self, geometry, params) -> State:
        x = centres(geometry)[0]
        p = np.where(x < self.x_left, self.p_left, np.where(x > self.x_right, self.p_right, self.p_mid))
        dt = params.gamma.dtype
        rho = jnp.full(geometry.shape, self.rho0, dt)
        u = jnp.zeros((1,) + geometry.shape, dt)
        return State.from_primitives(params, rho, u, jnp.asarray(p, dt))


def _check_grid(params, grid) -> None:
    lo, hi = grid.lo[0], grid.hi[0]
    if not lo < params["x_left"] < params["x_right"] < hi:
        got = f"x_left = {params['x_left']!r}, x_right = {params['x_right']!r}"
        raise err("scene.x_right", f"need {lo!r} < x_left < x_right < {hi!r} (the grid), got {got}")


SCHEMA = SceneSchema(
    name="woodward_colella",
    description="Woodward-Colella interacting blast waves between two reflecting walls (no exact solution)",
    params={
        "rho0": ParamSpec(1.0, real(gt=0), "density everywhere, > 0"),
        "p_left": ParamSpec(1000.0, real(ge=0), "pressure for x < x_left, >= 0"),
        "p_mid": ParamSpec(0.01, real(ge=0), "pressure between x_left and x_right, >= 0"),
        "p_right": ParamSpec(100.0, real(ge=0), "pressure for x > x_right, >= 0"),
        "x_left": ParamSpec(0.1, real(), "left hot region ends here, inside the grid"),
        "x_right": ParamSpec(0.9, real(), "right hot region starts here, x_left < x_right, inside the grid"),
    },
    geometries=("cartesian1d",),
    build=lambda p, cfg, geometry: WoodwardColella(
        p["rho0"], p["p_left"], p["p_mid"], p["p_right"], p["x_left"], p["x_right"]
    ),
    default_grid={"geometry": "cartesian1d", "lo": [0.0], "hi": [1.0]},
    check_grid=_check_grid,
)
