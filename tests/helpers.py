"""Small shared helpers for the solver tests: build a one-level solver and run a scene; compile fast."""

import equinox as eqx
import numpy as np

from pgamr_jax.driver import TimeControl, simulate
from pgamr_jax.geometry import Cartesian
from pgamr_jax.physics import Params
from pgamr_jax.remeshing import KernelRemesher, MPrime4
from pgamr_jax.rk import MIDPOINT
from pgamr_jax.step import LevelSolver

FAST_COMPILE = {"xla_backend_optimization_level": 0}
"""XLA's backend optimisation off, for tests whose time is the compile's: the values, gradients and central
differences of each comparison are compiled alike."""

FAST_COMPILE_FLAGS = " ".join(f"--{k}={v}" for k, v in FAST_COMPILE.items())
"""`FAST_COMPILE` as XLA_FLAGS, for the tests that compile in a child process (notebooks, several devices)."""


def fast_jit(fn):
    """`eqx.filter_jit(fn)` compiled with `FAST_COMPILE`."""
    return eqx.filter_jit(fn, compiler_options=FAST_COMPILE)


def run_scene(
    scene,
    n,
    lo,
    hi,
    t_end,
    *,
    cfl=None,
    dt=None,
    gamma=1.4,
    c_q=1.0,
    c_l=0.5,
    scheme=MIDPOINT,
    segments=1,
    remesher=None,
):
    """Run a scene on a Cartesian grid; returns (carry, geometry, params)."""
    geo = Cartesian(tuple(n), tuple(lo), tuple(hi))
    solver = LevelSolver(geo, scene.boundaries(geo), remesher or KernelRemesher(MPrime4()), scheme)
    params = Params.make(gamma, c_q, c_l)
    carry, _ = simulate(
        solver,
        params,
        scene.initial(geo, params),
        TimeControl(t_end=t_end, cfl=cfl, dt=dt),
        segments=segments,
    )
    return carry, geo, params


def l1_rho(scene, carry, geo, gamma=1.4):
    rho_ex = scene.exact(geo, float(carry.t), gamma)[0]
    return float(np.mean(np.abs(np.asarray(carry.state.rho) - rho_ex)))
