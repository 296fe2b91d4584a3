"""The unphysical-state guard names the first violated check and its cell: a non-finite value before density <= 0
before pressure < 0, the coarse level before the fine one, and a clean state passes (the cell is located only
after a check has failed, `driver._first_bad`); a failed step is recorded once and the last good state is kept
(`driver.guarded_step`); in CFL mode a rejected step is retried from the same state with dt halved, a bounded
number of times, while a fixed-dt run stops at once (`driver.advance`, `TimeControl.step_size`)."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

from pgamr_jax.driver import (
    Carry,
    TimeControl,
    _first_bad,
    advance,
    failure_message,
    guarded_step,
)
from pgamr_jax.hierarchy import Levels
from pgamr_jax.physics import Params
from pgamr_jax.state import State
from pgamr_jax.step import StepInfo

PARAMS = Params.make(gamma=1.4)
CALM = StepInfo(jnp.asarray(0.1), jnp.asarray(1.0))


def uniform(shape=(6, 8)) -> State:
    rho, u, p = np.ones(shape), np.zeros((2, *shape)), np.ones(shape)
    return State.from_primitives(PARAMS, jnp.asarray(rho), jnp.asarray(u), jnp.asarray(p))


def spoiled(state: State, **cells) -> State:
    """Set rho (value), ener (value) or mom component 0 at flat cells: name=(flat cell, value)."""
    out = {k: np.array(getattr(state, k)) for k in ("rho", "mom", "ener")}
    for name, (cell, value) in cells.items():
        field = name.rstrip("0123456789")
        target = out[field][0] if field == "mom" else out[field]
        target.reshape(-1)[cell] = value
    return State(*(jnp.asarray(out[k]) for k in ("rho", "mom", "ener")))


def code_level_cell(state) -> tuple[int, int, int]:
    return tuple(int(x) for x in _first_bad(state, PARAMS, CALM))


def test_a_clean_state_passes():
    assert code_level_cell(uniform()) == (0, 0, 0)


@pytest.mark.parametrize(
    "cells, expected",
    [
        ({"ener": (13, -1.0)}, (3, 0, 13)),  # pressure < 0 only
        ({"rho": (20, -0.5), "ener": (13, -1.0)}, (2, 0, 20)),  # density <= 0 wins over pressure
        ({"rho": (20, -0.5), "mom": (41, np.nan)}, (1, 0, 41)),  # a NaN wins over both
        ({"rho": (7, -0.5), "rho1": (30, -0.5)}, (2, 0, 7)),  # the first such cell
    ],
)
def test_the_first_violated_check_and_its_cell(cells, expected):
    state = uniform()
    for name, (cell, value) in cells.items():
        state = spoiled(state, **{name.rstrip("1"): (cell, value)})
    assert code_level_cell(state) == expected


def test_the_coarse_level_is_reported_before_the_fine_one():
    fine = spoiled(uniform((12, 8)), rho=(50, -1.0))
    assert code_level_cell(Levels(uniform(), fine)) == (2, 1, 50)
    coarse = spoiled(uniform(), ener=(3, -1.0))
    assert code_level_cell(Levels(coarse, fine)) == (3, 0, 3)


def test_step_diagnostics_are_checked():
    moved = StepInfo(jnp.asarray(1.0), jnp.asarray(1.0))
    squeezed = StepInfo(jnp.asarray(0.1), jnp.asarray(-0.1))
    assert int(_first_bad(uniform(), PARAMS, moved)[0]) == 4
    assert int(_first_bad(uniform(), PARAMS, squeezed)[0]) == 5


class Draining(eqx.Module):
    """A stepper that takes 0.3 off the density of cell 5 at each step (1.0 -> 0.7 -> 0.4 -> 0.1 -> -0.2), and
    reports its diagnostics in float32 whatever the state's dtype."""

    def step(self, params, state, t, dt):
        rho = state.rho.at[..., 5].add(-0.3)
        return State(rho, state.mom, state.ener), StepInfo(jnp.float32(0.1), jnp.float32(1.0))


def test_a_failed_step_is_recorded_and_the_last_good_state_kept_through_the_later_steps():
    """Six fixed steps: step 4 drives rho to -0.2, so the run records (rho <= 0, step 4, t = 0.4, cell 5), stops
    and keeps the state of step 3; guarded steps after the failure change nothing."""
    state = uniform((2, 8))
    tc = TimeControl(t_end=0.6, dt=0.1)
    carry = advance(Draining(), PARAMS, Carry.start(state), tc)
    for _ in range(2):
        carry = guarded_step(Draining(), PARAMS, carry, 0.1)
    status = carry.status
    assert (int(status.code), int(status.step), int(status.cell), int(status.level)) == (2, 4, 5, 0)
    assert float(status.time) == pytest.approx(0.4, abs=1e-15)
    assert int(carry.step) == 3 and float(carry.t) == pytest.approx(0.3, abs=1e-15)
    expected = np.ones((2, 8))
    expected[:, 5] = 1.0 - 3 * 0.3
    np.testing.assert_allclose(np.asarray(carry.state.rho), expected, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(np.asarray(carry.state.ener), np.asarray(state.ener))
    assert carry.max_displacement.dtype == state.rho.dtype


class Jolted(eqx.Module):
    """A stepper whose first step moves particles 4 dt cells (an acceleration the acoustic limit cannot see) and
    every later one 0.5 dt cells; its acoustic limit is 1. With cfl = 0.9 the first step is rejected at dt = 0.9
    (3.6 cells) and 0.45 (1.8 cells) and taken at 0.225 (0.9 cells)."""

    def stable_dt(self, params, state):
        return jnp.asarray(1.0)

    def step(self, params, state, t, dt):
        moved = jnp.where(t == 0.0, 4.0, 0.5) * dt
        return State(state.rho, state.mom, state.ener + dt), StepInfo(moved, jnp.asarray(1.0))


class Emptying(eqx.Module):
    """A stepper that empties cell 5 whatever dt is: no halving cures it."""

    def stable_dt(self, params, state):
        return jnp.asarray(1.0)

    def step(self, params, state, t, dt):
        return State(state.rho.at[..., 5].set(-1.0), state.mom, state.ener), StepInfo(0.1 * dt, jnp.asarray(1.0))


def test_cfl_mode_retries_a_rejected_step_with_half_the_dt():
    """CFL mode: the first step of `Jolted` fails without the retry (max_halvings = 0: would move 3.6 cells); with
    it the step is taken at dt / 4 after two rejected tries from the same state, and the run reaches t_end."""
    state = uniform((2, 8))
    stopped = advance(Jolted(), PARAMS, Carry.start(state), TimeControl(3.0, cfl=0.9, max_halvings=0), 100)
    assert (int(stopped.status.code), int(stopped.status.step), int(stopped.step)) == (4, 1, 0)
    assert "particle would move" in failure_message(stopped.status, (2, 8))

    carry = advance(Jolted(), PARAMS, Carry.start(state), TimeControl(3.0, cfl=0.9), 100)
    assert bool(carry.status.ok) and float(carry.t) == pytest.approx(3.0, abs=1e-15)
    assert (int(carry.retries), int(carry.retried_steps), int(carry.halvings)) == (2, 1, 0)
    assert int(carry.step) == 5  # 0.225, then 0.9 three times, then the 0.075 to t_end
    np.testing.assert_allclose(np.asarray(carry.state.ener), np.asarray(state.ener) + 3.0, rtol=0, atol=1e-14)
    assert float(carry.max_displacement) == pytest.approx(0.9, abs=1e-15)


def test_a_failure_no_halving_cures_stops_with_the_guards_message():
    """`Emptying` fails at any dt: after max_halvings rejected tries the guard records the failure (step 1, the
    cell, and how often dt was halved) and keeps the starting state."""
    state = uniform((2, 8))
    carry = advance(Emptying(), PARAMS, Carry.start(state), TimeControl(1.0, cfl=0.5, max_halvings=6), 100)
    status = carry.status
    assert (int(status.code), int(status.step), int(status.cell), int(status.halvings)) == (2, 1, 5, 6)
    assert float(status.time) == pytest.approx(0.5 / 64, abs=1e-15)  # the last try's dt
    assert (int(carry.step), float(carry.t), int(carry.retries), int(carry.retried_steps)) == (0, 0.0, 6, 0)
    np.testing.assert_array_equal(np.asarray(carry.state.rho), np.asarray(state.rho))
    message = failure_message(status, (2, 8))
    assert "step 1" in message and "cell (0, 5)" in message and "density <= 0" in message
    assert "halved 6 times" in message


def test_a_fixed_dt_run_is_never_retried():
    """Fixed dt is the user's: the first step of `Jolted` at dt = 0.9 stops the run at once, without retries."""
    tc = TimeControl(t_end=3.0, dt=0.9)
    carry = advance(Jolted(), PARAMS, Carry.start(uniform((2, 8))), tc)
    assert (int(carry.status.code), int(carry.status.step), int(carry.status.halvings)) == (4, 1, 0)
    assert (int(carry.step), int(carry.retries), int(carry.retried_steps)) == (0, 0, 0)
    assert "halved" not in failure_message(carry.status, (2, 8))
