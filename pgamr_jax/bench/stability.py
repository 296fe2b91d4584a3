"""Von Neumann analysis of one step: the spectral radius of the step's Jacobian at a uniform periodic flow.

A periodic 1D grid of n cells holds rho = 1, p = 1 / gamma (sound speed c = 1) and velocity U = Mach; the acoustic
Courant number is sigma = c dt / h, and the particles move lambda = U dt / h cells a step. The Jacobian of
`LevelSolver.step` at that state (`jax.jacfwd`, float64) is the amplification matrix of all modes at once; its largest
eigenvalue modulus above 1 is the growth of a small perturbation per step. Used by
`pgamr_jax/bench/studies/linear_stability.py` (the map over sigma and Mach) and the tests (the hyperviscosity's
default).
"""

from __future__ import annotations

from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from ..config import load_config
from ..runner import build
from ..state import State


def spectral_radii(sigma: float, machs: Sequence[float], n: int = 64, overrides: Sequence[str] = ()) -> list[float]:
    """Largest |eigenvalue| of one step's Jacobian at rho = 1, c = 1, u = Mach, for each Mach number (float64;
    `overrides` are config --set strings, e.g. the kernel, the time scheme or viscosity.c_4)."""
    if not jax.config.jax_enable_x64:
        raise RuntimeError("spectral_radii needs float64: jax.config.update('jax_enable_x64', True)")
    dt = sigma / n
    cfg = load_config(
        "entropy_wave",
        [f"grid.n=[{n}]", "scene.amplitude=0.0", f"time.dt={dt!r}", "time.t_end=1.0", *overrides],
    )
    problem = build(cfg)
    params, solver = problem.params, problem.solver
    gamma = float(cfg.physics.gamma)

    @jax.jit
    def jacobian(v):
        def step(v):
            state = State(v[:n], v[n : 2 * n][None], v[2 * n :])
            new, _ = solver.step(params, state, 0.0, dt)
            return jnp.concatenate([new.rho, new.mom[0], new.ener])

        return jax.jacfwd(step)(v)

    out = []
    for mach in machs:
        rho = jnp.ones(n)
        state = State.from_primitives(params, rho, jnp.full((1, n), mach), rho / gamma)
        v = jnp.concatenate([state.rho, state.mom[0], state.ener])
        out.append(float(np.max(np.abs(np.linalg.eigvals(np.asarray(jacobian(v)))))))
    return out
