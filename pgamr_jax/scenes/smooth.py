"""Smooth periodic scenes for convergence: an entropy wave and the isentropic vortex (exact = translation)."""

import jax.numpy as jnp
import numpy as np

from ..boundary import Periodic
from ..config.checks import err, integer, real, vector
from ..config.schema import ParamSpec, SceneSchema, inside_box
from ..state import State
from .base import AbstractScene, centres


def _periodic(geometry):
    return tuple((Periodic(), Periodic()) for _ in range(geometry.ndim))


def _box(scene, geometry):
    """The periodic box: the scene's (the whole domain, also on a fine block) or else the geometry's."""
    return (geometry.lo, geometry.hi) if scene.box is None else scene.box


def _wrap(x, lo, hi):
    """Minimum-image coordinate in [lo, hi)."""
    return lo + np.mod(x - lo, hi - lo)


class EntropyWave(AbstractScene):
    """rho = rho0 + amplitude sin(2 pi periods x / L), carried at constant velocity (u, v) and pressure p."""

    rho0: float = 1.0
    amplitude: float = 0.2
    u: float = 1.0
    v: float = 0.0
    p: float = 1.0
    periods: int = 1
    box: tuple[tuple[float, ...], tuple[float, ...]] | None = None

    name = "entropy_wave"

    def boundaries(self, geometry):
        return _periodic(geometry)

    def _fields(self, geometry, t):
        x = centres(geometry)
        vel = (self.u, self.v)[: geometry.vector_dim]
        (lo, *_), (hi, *_) = _box(self, geometry)
        xs = _wrap(x[0] - vel[0] * t, lo, hi)
        rho = self.rho0 + self.amplitude * np.sin(2 * np.pi * self.periods * (xs - lo) / (hi - lo))
        u = np.stack([np.full_like(rho, c) for c in vel])
        return rho, u, np.full_like(rho, self.p)

    def initial(self, geometry, params) -> State:
        dt = params.gamma.dtype
        return State.from_primitives(params, *(jnp.asarray(a, dt) for a in self._fields(geometry, 0.0)))

    def exact(self, geometry, t, gamma):
        return self._fields(geometry, t)


class IsentropicVortex(AbstractScene):
    """Yee-Shu vortex of strength beta in a uniform flow (u_inf, v_inf) on a periodic box."""

    beta: float = 5.0
    u_inf: float = 1.0
    v_inf: float = 1.0
    centre: tuple[float, float] = (0.0, 0.0)
    box: tuple[tuple[float, ...], tuple[float, ...]] | None = None

    name = "isentropic_vortex"

    def boundaries(self, geometry):
        return _periodic(geometry)

    def _fields(self, geometry, t, gamma):
        x, y = centres(geometry)
        (x_lo, y_lo), (x_hi, y_hi) = _box(self, geometry)
        lx, ly = x_hi - x_lo, y_hi - y_lo
        dx = x - self.centre[0] - self.u_inf * t
        dy = y - self.centre[1] - self.v_inf * t
        dx = dx - lx * np.round(dx / lx)
        dy = dy - ly * np.round(dy / ly)
        r2 = dx**2 + dy**2
        bump = self.beta / (2 * np.pi) * np.exp(0.5 * (1.0 - r2))
        temp = 1.0 - (gamma - 1.0) * self.beta**2 / (8.0 * gamma * np.pi**2) * np.exp(1.0 - r2)
        rho = temp ** (1.0 / (gamma - 1.0))
        u = np.stack([self.u_inf - bump * dy, self.v_inf + bump * dx])
        return rho, u, rho**gamma

    def initial(self, geometry, params) -> State:
        dt = params.gamma.dtype
        gamma = float(params.gamma)
        return State.from_primitives(params, *(jnp.asarray(a, dt) for a in self._fields(geometry, 0.0, gamma)))

    def exact(self, geometry, t, gamma):
        return self._fields(geometry, t, gamma)


def _check_entropy_wave(params) -> None:
    a, rho0 = params["amplitude"], params["rho0"]
    if not 0.0 <= a < rho0:
        raise err("scene.amplitude", f"must satisfy 0 <= amplitude < rho0 ({rho0!r}), got {a!r}")


def _domain(cfg):
    """The config's whole domain: the periodic box, also for a fine block's geometry."""
    return (tuple(cfg.grid.lo), tuple(cfg.grid.hi))


SCHEMAS = (
    SceneSchema(
        name="entropy_wave",
        description="smooth density wave advected at constant velocity and pressure (exact: translation)",
        params={
            "rho0": ParamSpec(1.0, real(gt=0), "mean density, > 0"),
            "amplitude": ParamSpec(0.2, real(), "density amplitude, 0 <= amplitude < rho0"),
            "u": ParamSpec(1.0, real(), "advection velocity along x"),
            "v": ParamSpec(0.0, real(), "advection velocity along y (2D only)"),
            "p": ParamSpec(1.0, real(gt=0), "uniform pressure, > 0"),
            "periods": ParamSpec(1, integer(ge=1), "number of wavelengths across the domain, >= 1"),
        },
        geometries=("cartesian1d", "cartesian2d"),
        build=lambda p, cfg, geometry: EntropyWave(
            p["rho0"], p["amplitude"], p["u"], p["v"], p["p"], int(p["periods"]), _domain(cfg)
        ),
        default_grid={"geometry": "cartesian1d", "lo": [0.0], "hi": [1.0]},
        check=_check_entropy_wave,
    ),
    SceneSchema(
        name="isentropic_vortex",
        description="isentropic vortex advected by a uniform flow (exact: translation)",
        params={
            "beta": ParamSpec(5.0, real(ge=0), "vortex strength, >= 0"),
            "u_inf": ParamSpec(1.0, real(), "free-stream velocity along x"),
            "v_inf": ParamSpec(1.0, real(), "free-stream velocity along y"),
            "centre": ParamSpec([0.0, 0.0], vector(2), "[x, y] initial vortex centre, inside the grid"),
        },
        geometries=("cartesian2d",),
        build=lambda p, cfg, geometry: IsentropicVortex(
            p["beta"], p["u_inf"], p["v_inf"], tuple(p["centre"]), _domain(cfg)
        ),
        default_grid={"geometry": "cartesian2d", "lo": [-5.0, -5.0], "hi": [5.0, 5.0]},
        check_grid=inside_box("centre", strict=False),
    ),
)
