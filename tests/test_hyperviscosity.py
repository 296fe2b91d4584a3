"""The acoustic hyperviscosity (`physics.hyperviscosity`, `LevelSolver._hyperviscous`): its damping rate against
the formula, Galilean invariance of its heating, conservation, and bitwise diagonal symmetry in 2D."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from pgamr_jax import load_config
from pgamr_jax.physics import Params, hyperviscosity
from pgamr_jax.runner import build

jax.config.update("jax_enable_x64", True)


def _solver(preset, n):
    problem = build(load_config(preset, [f"grid.n={list(n)}"]))
    return problem.solver, Params.make(1.4, c_4=0.1, dtype=jnp.float64)


def test_damping_of_a_mode_is_the_formula():
    """On a periodic 1D grid, u = sin(k x) with rho, c uniform: the force is -nu (2 - 2 cos kh)^2 / h^4 u exactly
    (compact second differences twice), i.e. a damping of c_4 sigma^2 (2 - 2 cos kh)^2 per step; and at
    sigma > 1 it is capped at c_4 (2 - 2 cos kh)^2."""
    solver, params = _solver("entropy_wave", (32,))
    g = solver.ghost
    n = 32 + 2 * g
    h = 1.0 / 32
    x = (np.arange(n) - g + 0.5) * h
    for m, sigma in ((5, 0.4), (13, 0.4), (13, 2.0)):
        k = 2 * np.pi * m
        u = jnp.asarray(np.sin(k * x))[None]
        rho, c = jnp.ones(n), jnp.ones(n)
        dt = sigma * h
        force, _ = solver._hyperviscous(params, rho, c, u, dt)
        inner = slice(3, n - 3)
        rate = np.asarray(force[0])[inner] / np.asarray(u[0])[inner]
        per_step = 0.1 * min(sigma, 1.0) ** 2 * (2 - 2 * np.cos(k * h)) ** 2
        assert rate * dt == pytest.approx(np.full(rate.shape, -per_step), rel=1e-9, abs=1e-12)


def test_heating_is_galilean_invariant_and_energy_is_conserved():
    """Adding a uniform velocity U changes the work by U . force (kinetic energy) and leaves the heating
    work - u . force unchanged (to round-off); on a periodic grid force and work sum to zero (conservative)."""
    solver, params = _solver("entropy_wave", (32,))
    g = solver.ghost
    n = 32 + 2 * g
    rng = np.random.default_rng(1)
    inner = 32
    periodic = lambda a: np.concatenate([a[-g:], a, a[:g]])  # noqa: E731
    u0 = periodic(0.1 * rng.standard_normal(inner))
    rho = jnp.asarray(periodic(1.0 + 0.1 * rng.random(inner)))
    c = jnp.asarray(periodic(1.0 + 0.1 * rng.random(inner)))
    assert u0.shape == (n,)
    heat = []
    for shift in (0.0, 0.7):
        u = jnp.asarray(u0 + shift)[None]
        force, work = solver._hyperviscous(params, rho, c, u, 0.01)
        body = slice(g, g + inner)
        assert abs(float(jnp.sum(force[0][body]))) <= 1e-12 * float(jnp.sum(jnp.abs(force[0][body])))
        assert abs(float(jnp.sum(work[body]))) <= 1e-12 * float(jnp.sum(jnp.abs(work[body])))
        heat.append(np.asarray(work - u[0] * force[0])[body])
    assert np.max(np.abs(heat[1] - heat[0])) <= 1e-12 * np.max(np.abs(heat[0]))


def test_uniform_flow_feels_nothing():
    solver, params = _solver("entropy_wave", (32,))
    n = 32 + 2 * solver.ghost
    force, work = solver._hyperviscous(params, jnp.ones(n), jnp.ones(n), jnp.full((1, n), 0.3), 0.01)
    assert float(jnp.max(jnp.abs(force[:, 3:-3]))) == 0.0 and float(jnp.max(jnp.abs(work[3:-3]))) == 0.0


def test_diagonal_symmetry_to_the_last_bit():
    """A state symmetric about the diagonal (u_y = u_x transposed) gets force_y = force_x transposed and a
    symmetric work, bitwise: the work's axis-component terms are summed in mirror pairs."""
    solver, params = _solver("noh_cartesian", (20, 20))
    n = 20 + 2 * solver.ghost
    rng = np.random.default_rng(0)
    a, b, d = rng.random((3, n, n))
    rho, c = jnp.asarray(a + a.T + 1.0), jnp.asarray(d + d.T + 1.0)
    u = jnp.stack([jnp.asarray(b), jnp.asarray(b.T)])
    force, work = solver._hyperviscous(params, rho, c, u, 1e-3)
    assert np.array_equal(np.asarray(force[0]), np.asarray(force[1]).T)
    assert np.array_equal(np.asarray(work), np.asarray(work).T)
    assert float(jnp.max(jnp.abs(work))) > 0.0


def test_nu_switches_to_the_cap_at_sigma_one():
    params = Params.make(1.4, c_4=0.1, dtype=jnp.float64)
    h, c, rho = 0.01, 2.0, 3.0
    for sigma in (0.5, 1.0, 4.0):
        dt = sigma * h / c
        expected = 0.1 * rho * c**2 * dt * h**2 * min(1.0, 1.0 / sigma**2)
        assert float(hyperviscosity(params, rho, c, dt, h)) == pytest.approx(expected, rel=1e-14)
