"""One time loop for every use (`driver.advance`): a CFL run through the loop's checkpointed kind (what gradients
use) is the production run, step for step, retries included."""

import dataclasses

import jax
import numpy as np
import pytest

from pgamr_jax import load_config, run
from pgamr_jax.calibrate import problem_loss
from pgamr_jax.runner import build


@pytest.fixture(scope="module")
def sod_cfl():
    return load_config("sod", ["grid.n=[100]", "time.cfl=0.4"])


def test_the_checkpointed_kind_runs_the_production_cfl_run(sod_cfl):
    """The loss's final carry (checkpointed kind, reverse-mode ready) and the production run (plain kind, through
    `driver.simulate`): same step count, time and retry counters, states equal to round-off (another program,
    which XLA may fuse differently)."""
    result = run(sod_cfl)
    loss = problem_loss(build(sod_cfl))
    _, carry = jax.jit(lambda p: loss(p))(result.problem.params)
    _, plain = jax.jit(lambda p: dataclasses.replace(loss, kind="lax")(p))(result.problem.params)
    for c in (carry, plain):
        assert bool(c.status.ok) and int(c.step) == result.steps
        assert float(c.t) == pytest.approx(sod_cfl.time.t_end, abs=1e-15)
        assert (int(c.retries), int(c.retried_steps)) == (int(result.carry.retries), int(result.carry.retried_steps))
        np.testing.assert_allclose(np.asarray(c.state.rho), np.asarray(result.state.rho), rtol=1e-12, atol=0)
