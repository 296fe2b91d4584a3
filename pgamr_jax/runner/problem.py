"""Config -> Problem: the one place that turns config strings into numerics objects (geometry, boundaries,
remesher, scheme, scene) and places a run on its devices."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from ..adaptive import AdaptiveTwoLevel
from ..config import Config, ConfigError
from ..driver import TimeControl
from ..geometry.base import AbstractGeometry
from ..hierarchy import Levels, TwoLevel, block_axes
from ..physics import Params
from ..remeshing import make_remesher
from ..rk import SCHEMES
from ..scenes.base import AbstractScene
from ..sharding import decompose, decompose_two
from ..state import State
from ..step import LevelSolver
from ..stepper import AbstractStepper


def make_geometry(cfg: Config) -> AbstractGeometry:
    """The geometry of `grid.geometry`, built by its `GeometrySpec` from the validated [grid] table."""
    return cfg.grid.spec.build(cfg.grid)


def positivity_advice(cfg: Config, code: int) -> str | None:
    """What to rerun with when a run whose remeshing has no positivity limiter lost rho > 0 or p >= 0 (failure
    codes 2, 3): plain remeshing stops in the first steps of strong shocks (123, Toro 3-4, LeBlanc)."""
    if code not in (2, 3) or cfg.numerics.limiter != "none":
        return None
    limiter = "bounded_mapped" if cfg.grid.spec.mapped else "bounded"
    return (
        f'numerics.limiter = "{cfg.numerics.limiter}" does not keep rho and p positive at strong shocks: rerun with '
        f"--set numerics.limiter={limiter}"
    )


def remesher_for(cfg: Config, geometry: AbstractGeometry):
    """The remesher of `numerics.kernel` and `numerics.limiter` (`remeshing.make_remesher`); a limited one splits
    its limiter between the axes by their fluxes where the geometry asks (polar grids: a symmetric run is then its
    radial1d model, docs/design-decisions.md)."""
    remesher = make_remesher(cfg.numerics.kernel, cfg.numerics.limiter)
    if cfg.numerics.limiter != "none" and geometry.limiter_splits_by_flux:
        remesher = dataclasses.replace(remesher, split_by_flux=True)
    return remesher


def dtype_of(cfg: Config):
    return jnp.float64 if cfg.precision.x64 else jnp.float32


def make_params(cfg: Config) -> Params:
    v = cfg.viscosity
    return Params.make(cfg.physics.gamma, v.c_q, v.c_l, v.g1, v.g2, v.c_4, dtype=dtype_of(cfg))


@dataclasses.dataclass(frozen=True)
class Problem:
    """Everything a run needs, built from a config."""

    cfg: Config
    scene: AbstractScene
    solver: AbstractStepper
    params: Params
    time: TimeControl
    initial: State | Levels

    @property
    def levels(self) -> tuple[LevelSolver, ...]:
        """The level solvers, coarse first."""
        return self.solver.levels

    @property
    def owned(self) -> tuple[np.ndarray, ...]:
        """Per level, the cells that belong to the composite solution."""
        return self.solver.owned

    @property
    def geometry(self) -> AbstractGeometry:
        """The coarse (or only) level's geometry: the whole domain."""
        return self.levels[0].geometry

    @property
    def substeps(self) -> tuple[int, ...]:
        """Steps each level takes per step of the run."""
        return self.solver.substeps


def build(cfg: Config) -> Problem:
    """Turn a config into numerics objects. Needs jax's x64 flag set as cfg.precision asks (see `set_precision`)."""
    if cfg.precision.x64 and not jax.config.jax_enable_x64:
        raise RuntimeError("precision.x64 = true but jax_enable_x64 is off: call pgamr_jax.set_precision(cfg)")
    geometry = make_geometry(cfg)
    scene = cfg.scene.schema.build(cfg.scene.params, cfg, geometry)
    solver = LevelSolver(geometry, scene.boundaries(geometry), remesher_for(cfg, geometry), SCHEMES[cfg.numerics.rk])
    params = make_params(cfg)
    tc = TimeControl(t_end=cfg.time.t_end, dt=cfg.time.dt, cfl=cfg.time.cfl)
    if cfg.refinement is None:
        stepper, initial, split = solver, scene.initial(geometry, params), decompose
    else:
        ref = cfg.refinement
        if ref.window is not None:
            if cfg.devices > 1:
                raise ConfigError("parallel.devices: an adaptive window (refinement.window) runs on one device")
            try:
                stepper = AdaptiveTwoLevel.build(
                    solver,
                    ref.ratio,
                    ref.window_cells(cfg.grid),
                    ref.threshold,
                    ref.every,
                    ref.buffer,
                    ref.across_cells(cfg.grid),
                )
            except ValueError as err:
                raise ConfigError(err) from None
            initial, split = stepper.initial(lambda g: scene.initial(g, params), params), None
        else:
            stepper = TwoLevel.build(solver, block_axes(geometry, tuple(ref.extent), ref.ratio))
            initial, split = stepper.initial(lambda g: scene.initial(g, params)), decompose_two
    if cfg.devices > 1:
        try:
            stepper = split(stepper, cfg.devices)
        except ValueError as err:
            raise ConfigError(err) from None
        initial = stepper.place(initial)
    return Problem(cfg, scene, stepper, params, tc, initial)


def set_precision(cfg: Config) -> None:
    """Set jax's float64 flag as the config asks (the library never does it on import)."""
    jax.config.update("jax_enable_x64", bool(cfg.precision.x64))
