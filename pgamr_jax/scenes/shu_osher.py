"""Shu-Osher: a Mach 3 shock running into an entropy (density) sine wave. No exact solution."""

import jax.numpy as jnp
import numpy as np

from ..boundary import Inflow, Outflow
from ..config.checks import real
from ..config.schema import ParamSpec, SceneSchema, inside_axis0
from ..state import State
from .base import AbstractScene, centres

POST_SHOCK = (27.0 / 7.0, 2.629369, 31.0 / 3.0)
"""Left state (rho, u, p) of the standard set-up (Shu & Osher 1989)."""


def _post_shock(t, x, params):
    rho, u, p = POST_SHOCK
    return jnp.asarray(rho), jnp.full((1,), u).reshape((1,) + (1,) * (x.ndim - 1)), jnp.asarray(p)


class ShuOsher(AbstractScene):
    amplitude: float = 0.2
    wavenumber: float = 5.0
    x0: float = -4.0

    name = "shu_osher"

    def boundaries(self, geometry):
        return ((Inflow(_post_shock), Outflow()),)

    def initial(self, geometry, params) -> State:
        x = centres(geometry)[0]
        left = x < self.x0
        rho = np.where(left, POST_SHOCK[0], 1.0 + self.amplitude * np.sin(self.wavenumber * x))
        u = np.where(left, POST_SHOCK[1], 0.0)[None]
        p = np.where(left, POST_SHOCK[2], 1.0)
        dt = params.gamma.dtype
        return State.from_primitives(params, jnp.asarray(rho, dt), jnp.asarray(u, dt), jnp.asarray(p, dt))


SCHEMA = SceneSchema(
    name="shu_osher",
    description="Shu-Osher shock / entropy-wave interaction (Mach 3 shock into a sine density)",
    params={
        "amplitude": ParamSpec(0.2, real(ge=0, lt=1), "amplitude of the density sine, 0 <= a < 1"),
        "wavenumber": ParamSpec(5.0, real(), "wavenumber of the density sine"),
        "x0": ParamSpec(-4.0, real(), "initial shock position, inside the grid"),
    },
    geometries=("cartesian1d",),
    build=lambda p, cfg, geometry: ShuOsher(p["amplitude"], p["wavenumber"], p["x0"]),
    default_grid={"geometry": "cartesian1d", "lo": [-5.0], "hi": [5.0]},
    check_grid=inside_axis0("x0"),
)
