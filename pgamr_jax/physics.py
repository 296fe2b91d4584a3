"""Ideal-gas closure, artificial viscosity, the acoustic hyperviscosity and Noh's artificial heat flux.

Physical and dissipation coefficients live in `Params`, a Module of traced arrays: changing gamma or c_q
neither recompiles nor blocks `jax.grad`. Every branch here is finite on both sides of its `jnp.where`, and
square roots are taken of strictly positive arguments, so gradients stay finite where the forward run is.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Real

from .operators import component_sum

HYPERVISCOSITY = 0.1
"""Default c_4. Remeshing at small displacements with centred differences is linearly unstable in slow flow (0 < U/c <
0.5; `pgamr_jax/bench/studies/linear_stability.py`); 0.1 is the smallest round value above the c_4 that brings the
spectral radius of one step back to 1 at every sigma = c dt / h in (0, 1] (plain M'4, RK2; the damping applied once a
step, `LevelSolver.hyperviscous_rates`), with a margin (docs/design-decisions.md)."""

VISCOSITY_RADIUS = 1
"""q uses div u (one centred difference) before grad(p + q) differentiates it again."""

_TINY = 1e-300


class Params(eqx.Module):
    """Traced physical and numerical coefficients of a run."""

    gamma: Real[Array, ""]
    c_q: Real[Array, ""]
    c_l: Real[Array, ""]
    g1: Real[Array, ""]
    g2: Real[Array, ""]
    c_4: Real[Array, ""]

    @staticmethod
    def make(
        gamma: float,
        c_q: float = 1.0,
        c_l: float = 0.5,
        g1: float = 0.0,
        g2: float = 0.0,
        c_4: float = HYPERVISCOSITY,
        dtype=None,
    ):
        """Params from Python numbers, as arrays of the working float dtype."""
        dt = dtype or jnp.result_type(float)
        return Params(*(jnp.asarray(v, dtype=dt) for v in (gamma, c_q, c_l, g1, g2, c_4)))


def pressure(params: Params, rho, mom, ener):
    """p = (gamma - 1) (rho E - |rho u|^2 / (2 rho))."""
    kinetic = 0.5 * component_sum(mom**2) / rho
    return (params.gamma - 1.0) * (ener - kinetic)


def total_energy(params: Params, rho, u, p):
    """Total energy per volume rho E from primitives."""
    return p / (params.gamma - 1.0) + 0.5 * rho * component_sum(u**2)


def sound_speed(params: Params, rho, p):
    """c = sqrt(gamma p / rho), with p clipped at 0 (the guard reports p < 0; gradients stay finite)."""
    c2 = params.gamma * jnp.maximum(p, 0.0) / rho
    return jnp.sqrt(jnp.maximum(c2, _TINY))


def viscosity(params: Params, rho, c, divu, h):
    """q = rho (c_q h^2 (div u)^2 + c_l c h |div u|) in compression (div u < 0), else 0."""
    comp = jnp.minimum(divu, 0.0)
    return rho * (params.c_q * (h * comp) ** 2 - params.c_l * c * h * comp)


def hyperviscosity(params: Params, rho, c, dt, h):
    """nu = c_4 rho min(c^2 dt h^2, h^4 / dt) along an axis of cell length h: the fourth-order viscosity
    -d/dx(nu d^3u/dx^3) damps a mode by c_4 min(sigma, 1)^2 (2 - 2 cos kh)^2 per step (sigma = c dt / h). Its
    work goes into the energy, so total energy is kept. The remesh's mass transport at small displacements
    couples with the centred pressure gradient into growing acoustic modes a few cells long, at a rate per step
    that grows about like sigma^2: a damping of the same order in dt removes them and vanishes as dt -> 0 (its
    error is O(dt h^2), third order at fixed CFL). Capped at sigma = 1 so that axes whose cells the acoustic
    limit does not bound stay stable. The stability map is in docs/design-decisions.md, "An acoustic
    hyperviscosity against the slow-flow instability of remeshing"."""
    return params.c_4 * rho * jnp.minimum(c**2 * dt * h**2, h**4 / dt)


def heat_conductivity(params: Params, rho, c, divu, h):
    """Noh's kappa = rho h (g1 c + g2 h |div u|)."""
    return rho * h * (params.g1 * c + params.g2 * h * jnp.abs(divu))


HEAT_FLUX_DIFFUSION_NUMBER = 0.25
"""The largest kappa dt / (rho h^2) along an axis of cell length h: half the explicit limit of RK2 on a line (the
three-point second difference's largest eigenvalue 4 / h^2 times dt within 2), the whole limit when two axes
both reach it. Noh's conductivity grows with |div u| at a shock and the arc r dtheta of a polar ring shrinks
toward the origin, so without the cap a fixed dt that is acoustically stable can make the heat flux the unstable
term. Per axis, not shared between them: a symmetric flow's radial heat flux is then capped as on radial1d."""


def capped_conductivity(kappa, rho, h, dt):
    """kappa, at most HEAT_FLUX_DIFFUSION_NUMBER rho h^2 / dt along an axis of cell length h: the heat flux stays
    within the explicit stability limit of the step (`HEAT_FLUX_DIFFUSION_NUMBER`)."""
    return jnp.minimum(kappa, HEAT_FLUX_DIFFUSION_NUMBER * rho * h**2 / dt)


def specific_internal_energy(rho, p, gamma):
    """e = p / ((gamma - 1) rho)."""
    return p / ((gamma - 1.0) * rho)
