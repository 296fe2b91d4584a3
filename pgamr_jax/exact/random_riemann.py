"""Seeded random Riemann problems for fuzzing the solvers, and the wave extent that sizes a run for each.

A problem is drawn from log-uniform densities and pressures with bounded ratios, uniform velocities and gamma from
a short list, and kept only where the exact solution has no vacuum: Toro's pressure positivity condition
(eq. 4.40), 2 (c_L + c_R) / (gamma - 1) > u_R - u_L, with a margin so that p_star stays clear of zero. The draw
is plain numpy from `numpy.random.default_rng(seed)`: the same seed gives the same problems on every machine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .riemann import RiemannState, solve_star

__all__ = ["RandomRiemann", "no_vacuum", "random_riemann", "wave_extent"]

GAMMAS = (1.4, 5.0 / 3.0)


@dataclass(frozen=True)
class RandomRiemann:
    """One drawn problem: left and right states and gamma."""

    left: RiemannState
    right: RiemannState
    gamma: float


def no_vacuum(left: RiemannState, right: RiemannState, gamma: float, margin: float = 0.0) -> bool:
    """Toro's pressure positivity condition with a relative margin: u_R - u_L < (1 - margin) du_crit, where
    du_crit = 2 (c_L + c_R) / (gamma - 1); at margin 0 exactly the condition for p_star > 0."""
    c_l = math.sqrt(gamma * left.p / left.rho)
    c_r = math.sqrt(gamma * right.p / right.rho)
    return right.u - left.u < (1.0 - margin) * 2.0 * (c_l + c_r) / (gamma - 1.0)


def random_riemann(
    seed: int,
    count: int,
    *,
    rho_ratio: float = 1e3,
    p_ratio: float = 1e4,
    u_max: float = 2.0,
    gammas: tuple[float, ...] = GAMMAS,
    margin: float = 0.05,
) -> list[RandomRiemann]:
    """`count` problems: log10 rho_L uniform in [-1.5, 1.5], log10(rho_R / rho_L) in +-log10(rho_ratio); likewise
    p_L in [1e-2, 1e2] and p_R / p_L within p_ratio either way; u_L, u_R uniform in [-u_max, u_max]; gamma drawn
    from `gammas`. A draw that fails `no_vacuum(..., margin)` is replaced by the next one."""
    rng = np.random.default_rng(seed)
    out: list[RandomRiemann] = []
    lr, lp = math.log10(rho_ratio), math.log10(p_ratio)
    while len(out) < count:
        rho_l = 10.0 ** rng.uniform(-1.5, 1.5)
        p_l = 10.0 ** rng.uniform(-2.0, 2.0)
        rho_r = rho_l * 10.0 ** rng.uniform(-lr, lr)
        p_r = p_l * 10.0 ** rng.uniform(-lp, lp)
        u_l, u_r = rng.uniform(-u_max, u_max, size=2)
        gamma = float(gammas[int(rng.integers(len(gammas)))])
        left, right = RiemannState(float(rho_l), float(u_l), float(p_l)), RiemannState(float(rho_r), float(u_r), p_r)
        if no_vacuum(left, right, gamma, margin):
            out.append(RandomRiemann(left, right, gamma))
    return out


def wave_extent(left: RiemannState, right: RiemannState, gamma: float) -> tuple[float, float]:
    """(slowest, fastest) signal speed of the exact solution: the left wave's shock speed or rarefaction head, the
    right wave's likewise (Toro eq. 4.52, 4.55 and their mirror images). A run to time t with the discontinuity at
    x0 is untouched by its boundaries while x0 + t * slowest and x0 + t * fastest stay inside the domain."""
    p_star, _ = solve_star(left, right, gamma)

    def outer(state: RiemannState, sign: float) -> float:
        if p_star > state.p:  # shock: speed from the mass flux
            q = math.sqrt(state.rho * (0.5 * (gamma + 1.0) * p_star + 0.5 * (gamma - 1.0) * state.p))
            return state.u + sign * q / state.rho
        return state.u + sign * math.sqrt(gamma * state.p / state.rho)  # rarefaction head

    return outer(left, -1.0), outer(right, 1.0)
