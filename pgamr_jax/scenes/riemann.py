"""Riemann problems: two constant states separated at x0 along one axis; exact solution by `exact.riemann`."""

import jax.numpy as jnp
import numpy as np

from ..boundary import Outflow
from ..config.checks import real
from ..config.schema import REQUIRED, STATE_1D, ParamSpec, SceneSchema, inside_axis0
from ..exact import RiemannState, sample_riemann
from ..physics import Params
from ..state import State
from .base import AbstractScene, centres


class Riemann(AbstractScene):
    """Left/right states (rho, u, p); u is the velocity along `axis`. Outflow on every side."""

    left: tuple[float, float, float]
    right: tuple[float, float, float]
    x0: float
    axis: int = 0

    name = "riemann"

    def boundaries(self, geometry):
        return tuple((Outflow(), Outflow()) for _ in range(geometry.ndim))

    def _profile(self, x, left, right):
        return tuple(np.where(x < self.x0, a, b) for a, b in zip(left, right, strict=True))

    def initial(self, geometry, params: Params) -> State:
        x = centres(geometry)
        rho, un, p = self._profile(x[self.axis], self.left, self.right)
        u = np.zeros((geometry.vector_dim,) + rho.shape)
        u[self.axis] = un
        dtype = params.gamma.dtype
        return State.from_primitives(params, jnp.asarray(rho, dtype), jnp.asarray(u, dtype), jnp.asarray(p, dtype))

    def exact(self, geometry, t, gamma):
        x = centres(geometry)
        rho, un, p = sample_riemann(
            RiemannState(*self.left), RiemannState(*self.right), gamma, x[self.axis], t, self.x0
        )
        u = np.zeros((geometry.vector_dim,) + rho.shape)
        u[self.axis] = un
        return rho, u, p


def _state(t) -> tuple[float, float, float]:
    return (float(t["rho"]), float(t["u"]), float(t["p"]))


SCHEMA = SceneSchema(
    name="riemann",
    description="1D Riemann problem (shock tube): left/right states separated at x0",
    params={
        "left": ParamSpec(REQUIRED, STATE_1D, "left state {rho > 0, u, p >= 0}"),
        "right": ParamSpec(REQUIRED, STATE_1D, "right state {rho > 0, u, p >= 0}"),
        "x0": ParamSpec(0.5, real(), "initial discontinuity position on axis 0, inside the grid"),
    },
    geometries=("cartesian1d", "cartesian2d"),
    build=lambda p, cfg, geometry: Riemann(_state(p["left"]), _state(p["right"]), float(p["x0"])),
    default_grid={"geometry": "cartesian1d", "lo": [0.0], "hi": [1.0]},
    check_grid=inside_axis0("x0"),
)
