"""The fine share that `studies.adaptive_window --history` follows over a run, on placements whose answer is known."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

from pgamr_jax.bench.studies.adaptive_window import fine_share
from pgamr_jax.config import load_config
from pgamr_jax.runner import build


def placed_at_origin(problem):
    """The initial levels with the window active on the first coarse cells (at t = 0 nothing is marked yet, so
    the window is inactive)."""
    state = problem.initial
    return eqx.tree_at(lambda s: (s.placement.offset, s.placement.active), state, (jnp.int32(0), jnp.bool_(True)))


def test_the_paper_window_on_the_origin_owns_a_disc():
    """At t = 0 the paper's window (0.3 wide, ratio 8) sits on r = 0, where the domain's edge leaves it no zone 2:
    it owns the rings r < R with R its outer zone 1 edge, so a disc of area R^2 of the unit disc's 1, and R / dr_f
    of the uniform 1/400 grid's rows (theta is not refined)."""
    problem = build(load_config("noh_paper_cold"))
    share = fine_share(problem.solver, placed_at_origin(problem))
    lo, hi = share["owns_axis0"]  # centres of the first and last owned rings
    edge = hi + 0.5 / 400
    assert lo == pytest.approx(0.5 / 400)
    assert share["area_fraction"] == pytest.approx(edge**2, rel=1e-12)
    assert share["cell_fraction"] == pytest.approx(edge * 400 / 400, rel=1e-12)
    assert share["active"]
    idle = fine_share(problem.solver, problem.initial)  # nothing marked at t = 0: no fine cell owned
    assert (idle["active"], idle["area_fraction"], idle["owns_axis0"]) == (False, 0.0, None)


def test_the_cartesian_window_share_is_its_owned_box():
    """A window along x over the static span y < 0.3 on a Cartesian grid: the owned cells are a box, whose share
    of the unit square's area equals its share of the uniform fine grid's cells."""
    overrides = ["grid.n=[100, 100]", "time.dt=0.001", "refinement.ratio=2", "refinement.window=0.3"]
    problem = build(load_config("noh_cartesian", [*overrides, "refinement.across=[0.0, 0.3]"]))
    state = placed_at_origin(problem)
    share = fine_share(problem.solver, state)
    _, owned = problem.solver.placed(state)
    rows, cols = np.nonzero(owned[1])
    box = (rows.max() - rows.min() + 1) * (cols.max() - cols.min() + 1)
    assert owned[1].sum() == box  # a box
    assert share["area_fraction"] == pytest.approx(box / 200**2, rel=1e-12)
    assert share["cell_fraction"] == pytest.approx(share["area_fraction"], rel=1e-12)
