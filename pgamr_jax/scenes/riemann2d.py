"""Four-quadrant 2D Riemann problems (Schulz-Rinne; Lax & Liu 1998). No exact solution; outflow sides."""

import jax.numpy as jnp
import numpy as np

from ..boundary import Outflow
from ..config.checks import vector
from ..config.schema import STATE_2D, ParamSpec, SceneSchema, inside_box
from ..state import State
from .base import AbstractScene, centres

Quadrant = tuple[float, float, float, float]
"""(rho, u, v, p)."""


class Riemann2D(AbstractScene):
    ne: Quadrant
    nw: Quadrant
    sw: Quadrant
    se: Quadrant
    split: tuple[float, float] = (0.8, 0.8)

    name = "riemann2d"

    def boundaries(self, geometry):
        return ((Outflow(), Outflow()), (Outflow(), Outflow()))

    def initial(self, geometry, params) -> State:
        x, y = centres(geometry)
        east, north = x >= self.split[0], y >= self.split[1]
        q = np.empty((4,) + x.shape)
        for quad, mask in (
            (self.ne, east & north),
            (self.nw, ~east & north),
            (self.sw, ~east & ~north),
            (self.se, east & ~north),
        ):
            q[:, mask] = np.asarray(quad)[:, None]
        dt = params.gamma.dtype
        return State.from_primitives(params, jnp.asarray(q[0], dt), jnp.asarray(q[1:3], dt), jnp.asarray(q[3], dt))


def _quadrant(rho: float, u: float, v: float, p: float) -> dict[str, float]:
    return {"rho": rho, "u": u, "v": v, "p": p}


def _build(p, cfg, geometry) -> Riemann2D:
    def quad(t):
        return (float(t["rho"]), float(t["u"]), float(t["v"]), float(t["p"]))

    return Riemann2D(quad(p["ne"]), quad(p["nw"]), quad(p["sw"]), quad(p["se"]), tuple(p["split"]))


SCHEMA = SceneSchema(
    name="riemann2d",
    description="2D four-quadrant Riemann problem (Lax-Liu); defaults are configuration 3",
    params={
        "split": ParamSpec([0.8, 0.8], vector(2), "[x, y] where the quadrants meet"),
        "ne": ParamSpec(_quadrant(1.5, 0.0, 0.0, 1.5), STATE_2D, "x > split.x, y > split.y"),
        "nw": ParamSpec(_quadrant(0.5323, 1.206, 0.0, 0.3), STATE_2D, "x < split.x, y > split.y"),
        "sw": ParamSpec(_quadrant(0.138, 1.206, 1.206, 0.029), STATE_2D, "x < split.x, y < split.y"),
        "se": ParamSpec(_quadrant(0.5323, 0.0, 1.206, 0.3), STATE_2D, "x > split.x, y < split.y"),
    },
    geometries=("cartesian2d",),
    build=_build,
    default_grid={"geometry": "cartesian2d", "lo": [0.0, 0.0], "hi": [1.0, 1.0]},
    check_grid=inside_box("split", strict=True),
)
