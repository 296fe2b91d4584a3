"""Score fields computed by another code exactly as our runs are scored.

The case's preset and overrides define the problem (grid, times, exact solution); the fields are put into our
State on that grid and scored by `Result.errors`, the one definition of every metric (DESIGN.md section 4).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ..config import Config, load_config
from .cases import Case


def grid_of(case: Case) -> Config:
    """The config that defines the case's problem (float64)."""
    return load_config(case.preset, list(case.overrides) + ["precision.x64=true"])


def errors_of_fields(case: Case, rho: np.ndarray, u: np.ndarray, p: np.ndarray, t: float) -> dict[str, float]:
    """Our error metrics of primitive fields (rho, u with components first, p) on the case's grid at time t."""
    from ..driver import Carry, RunTimings
    from ..runner import Result, build
    from ..state import State

    jax.config.update("jax_enable_x64", True)
    problem = build(grid_of(case))
    shape = problem.geometry.shape
    if rho.shape != shape:
        raise ValueError(f"{case.id}: fields of shape {rho.shape}, the problem's grid is {shape}")
    f64 = jnp.float64
    state = State.from_primitives(problem.params, jnp.asarray(rho, f64), jnp.asarray(u, f64), jnp.asarray(p, f64))
    result = Result(problem, Carry.start(state, t), RunTimings(0.0, 0.0), None)
    return result.errors()
