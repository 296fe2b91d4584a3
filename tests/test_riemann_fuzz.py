"""Random Riemann fuzz: the seeded generator (`exact.random_riemann`) and a few of its problems run with the positive
limiter (the study `bench.studies.riemann_fuzz` runs 300 of them).

The runs share one compiled loop: states, gamma and the stopping time are data, so only the first compiles.
"""

import math

import numpy as np
import pytest

from pgamr_jax.bench.studies.riemann_fuzz import REACH, run_case
from pgamr_jax.exact import RiemannState, sample_riemann, solve_star
from pgamr_jax.exact.random_riemann import GAMMAS, no_vacuum, random_riemann, wave_extent

SEED = 2026  # the study's default seed: these are its first problems


def test_generator_is_seeded_and_keeps_its_bounds():
    """Same seed, same problems; every problem has ratios within the bounds, |u| <= 2, gamma from the list, and
    a star pressure that the exact solver finds positive (no vacuum)."""
    cases = random_riemann(SEED, 200)
    assert cases == random_riemann(SEED, 200)
    assert cases != random_riemann(SEED + 1, 200)
    for c in cases:
        assert 1.0 <= max(c.left.rho, c.right.rho) / min(c.left.rho, c.right.rho) <= 1e3
        assert 1.0 <= max(c.left.p, c.right.p) / min(c.left.p, c.right.p) <= 1e4
        assert abs(c.left.u) <= 2.0 and abs(c.right.u) <= 2.0
        assert c.gamma in GAMMAS
        assert no_vacuum(c.left, c.right, c.gamma, 0.05)
        assert solve_star(c.left, c.right, c.gamma)[0] > 0.0
    # the draw spans its range: strong ratios both ways and both gammas occur
    log_rho = [math.log10(c.right.rho / c.left.rho) for c in cases]
    assert min(log_rho) < -2.5 and max(log_rho) > 2.5
    assert {c.gamma for c in cases} == set(GAMMAS)


def test_no_vacuum_is_the_exact_solvers_condition():
    """At margin 0, `no_vacuum` is exactly where the exact solver stops raising for vacuum: either side of
    du_crit = 2 (c_L + c_R) / (gamma - 1)."""
    gamma, left = 1.4, RiemannState(1.0, -1.0, 0.4)
    c = math.sqrt(gamma * 0.4)
    du_crit = 2.0 * 2.0 * c / (gamma - 1.0)
    for factor, allowed in ((0.999, True), (1.001, False)):
        right = RiemannState(1.0, left.u + factor * du_crit, 0.4)
        assert no_vacuum(left, right, gamma) is allowed
        if allowed:
            assert solve_star(left, right, gamma)[0] > 0.0
        else:
            with pytest.raises(ValueError, match="vacuum"):
                solve_star(left, right, gamma)


@pytest.mark.parametrize("index", range(6))
def test_wave_extent_bounds_the_disturbed_region(index):
    """Outside (slowest, fastest) the exact solution is the initial state; just inside it is not (the outer
    waves are a shock or a rarefaction head, found at their speeds to 1e-6 relative)."""
    c = random_riemann(SEED, 6)[index]
    slow, fast = wave_extent(c.left, c.right, c.gamma)
    eps = 1e-6 * max(abs(slow), abs(fast))
    rho, u, p = sample_riemann(c.left, c.right, c.gamma, np.array([slow - eps, fast + eps]), 1.0)
    assert (rho[0], u[0], p[0]) == (c.left.rho, c.left.u, c.left.p)
    assert (rho[1], u[1], p[1]) == (c.right.rho, c.right.u, c.right.p)
    rho_in, u_in, p_in = sample_riemann(c.left, c.right, c.gamma, np.array([slow + eps, fast - eps]), 1.0)
    assert p_in[0] != c.left.p and p_in[1] != c.right.p


def test_random_riemann_problems_stay_positive_and_near_the_exact_solution(compilations):
    """Five of the study's problems at N = 100 with the positive limiter: its first four, and problem 41 (a warm
    gas moving away from a dense one at 1/8000 of its pressure), which goes unphysical in the first step without
    the particle repair. Each reaches its time (the fastest wave travelled REACH) with rho > 0 and p >= 0, and
    L1(rho) is at most 5 % of the exact density range (a bound above the worst of the study's 300,
    benchmarks/results/riemann_fuzz-2026-12-21.json, with a margin for round-off across machines). Only the first
    run compiles."""
    drawn = random_riemann(SEED, 42)
    cases = [drawn[k] for k in (0, 1, 2, 3, 41)]
    first = run_case(cases[0])
    with compilations() as n:
        rest = [run_case(c) for c in cases[1:]]
    assert n[0] == 0, f"{n[0]} backend compilations for problems that differ only in their data"
    for rec in [first, *rest]:
        assert rec["status"] == "ok", rec
        assert rec["t"] >= rec["t_target"] > 0.0
        assert rec["rho_min"] > 0.0 and rec["p_min"] >= 0.0
        assert rec["l1_over_range"] <= 0.05, rec
    assert REACH < 0.5  # x0 = 1/2: the waves stay inside the unit domain
