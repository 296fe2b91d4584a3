"""Woodward-Colella blast waves (`scenes/woodward_colella.py`): no exact solution, so the checks are that a
positivity-limited run reaches t_end and that the closed box between two reflecting walls keeps its mass and energy."""

import numpy as np
import pytest

from pgamr_jax import load_config, run
from pgamr_jax.config import ConfigError
from pgamr_jax.runner import build


def _totals(state, volume):
    return np.array([np.sum(np.asarray(state.rho) * volume), np.sum(np.asarray(state.ener) * volume)])


def test_runs_to_t_end_and_conserves_mass_and_energy_between_walls():
    """N = 64, the preset's bounded limiter, to t_end = 0.038 (a few hundred steps through the collision of the
    two blast waves): mass and total energy are conserved to round-off (each step moves them by a few ulps of the
    totals; the walls are mirror images, so what is remeshed into the ghosts is what comes back)."""
    cfg = load_config("woodward_colella", ["grid.n=[64]"])
    assert cfg.numerics.limiter == "bounded" and cfg.physics.gamma == 1.4
    problem = build(cfg)
    volume = np.asarray(problem.geometry.volumes(0))
    before = _totals(problem.initial, volume)
    result = run(cfg)
    assert result.failure is None and result.time == pytest.approx(0.038, rel=0, abs=0)
    after = _totals(result.states[0], volume)
    np.testing.assert_allclose(after, before, rtol=1e-12, atol=0)
    fields = result.fields()
    assert np.all(fields["rho"] > 0) and np.all(fields["p"] > 0)
    assert result.errors() == {}  # no exact solution


def test_initial_state_is_the_standard_one():
    problem = build(load_config("woodward_colella", ["grid.n=[100]"]))
    fields = {
        "x": np.asarray(problem.geometry.centres(0))[0],
        "p": np.asarray(problem.initial.pressure(problem.params)),
    }
    x, p = fields["x"], fields["p"]
    np.testing.assert_allclose(p[x < 0.1], 1000.0, rtol=1e-14)
    np.testing.assert_allclose(p[(x > 0.1) & (x < 0.9)], 0.01, rtol=1e-12)
    np.testing.assert_allclose(p[x > 0.9], 100.0, rtol=1e-14)
    assert np.all(np.asarray(problem.initial.mom) == 0.0) and np.all(np.asarray(problem.initial.rho) == 1.0)


def test_split_points_must_be_ordered_inside_the_grid():
    with pytest.raises(ConfigError, match="^scene.x_right: need 0.0 < x_left < x_right < 1.0"):
        load_config("woodward_colella", ["scene.x_left=0.95"])
