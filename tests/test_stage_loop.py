"""The Runge-Kutta stages as one loop (the levels of two-level runs) give the unrolled stages' results."""

import dataclasses

import jax
import numpy as np
import pytest

from pgamr_jax import load_config
from pgamr_jax.runner import build

LEBLANC = ("leblanc", ["grid.n=[100]", 'numerics.limiter="positive"'], 3)
NOH_2D = ("noh_cartesian", ["grid.n=[24, 24]", "time.dt=0.004", 'numerics.limiter="bounded"'], 1)
CASES = [
    pytest.param(*LEBLANC, "rk2", id="leblanc-1d-rk2"),
    pytest.param(*LEBLANC, "rk4", id="leblanc-1d-rk4"),
    pytest.param(*NOH_2D, "rk2", id="noh-2d-bounded-rk2"),  # RK4 in 2D measured equal too (a minute more)
]


@pytest.mark.parametrize("preset, over, steps, rk", CASES)
def test_looped_stages_equal_the_unrolled_stages(preset, over, steps, rk):
    """Steps (the repair acts in LeBlanc's first) and, in 1D, the first step's particles before their remesh: the loop
    over the stages (traced tableau rows, zero entries adding exact zeros) agrees with the unrolled stages to round-off
    (measured 4e-18 absolute in LeBlanc's density after 3 steps, 4e-16 in Noh's after one), and the diagnostics
    are the same. Cold 2D Noh is compared over one step: the compiled programs fuse differently, and the local
    bounds and the repair at the cold centre amplify that 1e-16 to 5e-4 by the second step (as they do the
    diagonal asymmetry, docs/design-decisions.md)."""
    problem = build(load_config(preset, over + [f'numerics.rk="{rk}"']))
    unrolled = problem.solver
    assert not unrolled.loop_stages and unrolled.remesher.compiles_slowly
    looped = dataclasses.replace(unrolled, loop_stages=True)
    params, state = problem.params, problem.initial
    dt = 0.4 * float(looped.stable_dt(params, state))
    results = []
    for solver in (looped, unrolled):
        step = jax.jit(solver.step)
        s, infos = state, []
        for i in range(steps):
            s, info = step(params, s, i * dt, dt)
            infos.append((float(info.max_displacement), float(info.min_jacobian)))
        if solver.geometry.ndim == 1:  # (in 2D it would double the test's compile time)
            _, y1, lam, _ = jax.jit(solver.final_particles)(params, state, 0.0, dt)
        else:
            y1, lam = s, s.rho
        results.append((s, infos, y1, lam))
    (s_a, info_a, y_a, lam_a), (s_b, info_b, y_b, lam_b) = results
    for a, b in [(s_a.rho, s_b.rho), (s_a.mom, s_b.mom), (s_a.ener, s_b.ener), (y_a.ener, y_b.ener), (lam_a, lam_b)]:
        a, b = np.asarray(a), np.asarray(b)
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-13 * np.max(np.abs(b)))
    np.testing.assert_allclose(info_a, info_b, rtol=1e-13)
    assert max(i[0] for i in info_a) > 0.1  # the particles really moved (a tenth of a cell and more)
