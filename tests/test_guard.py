"""The unphysical-state guard names the first violated check and its cell: a non-finite value before density <= 0
before pressure < 0, the coarse level before the fine one, and a clean state passes (the cell is located only
after a check has failed, `driver._first_bad`)."""

import jax.numpy as jnp
import numpy as np
import pytest

from pgamr_jax.driver import _first_bad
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
