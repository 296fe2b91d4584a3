"""Tests for the exact Euler Riemann solver (Toro, chapter 4)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pgamr_jax.exact import RiemannState, sample_riemann, solve_star

GAMMA = 1.4
SOD_L = RiemannState(1.0, 0.0, 1.0)
SOD_R = RiemannState(0.125, 0.0, 0.1)

# Toro, Table 4.3 (gamma = 1.4): initial data of tests 1-4 and printed p*, u*, rho*_L, rho*_R.
TORO_INITIAL = {
    "test1-sod": (RiemannState(1.0, 0.0, 1.0), RiemannState(0.125, 0.0, 0.1)),
    "test2-123": (RiemannState(1.0, -2.0, 0.4), RiemannState(1.0, 2.0, 0.4)),
    "test3-left-blast": (RiemannState(1.0, 0.0, 1000.0), RiemannState(1.0, 0.0, 0.01)),
    "test4-right-blast": (RiemannState(1.0, 0.0, 0.01), RiemannState(1.0, 0.0, 100.0)),
}
TORO_PRINTED = {
    "test1-sod": ("0.30313", "0.92745", "0.42632", "0.26557"),
    "test2-123": ("0.00189", "0.00000", "0.02185", "0.02185"),
    "test3-left-blast": ("460.894", "19.5975", "0.57506", "5.99924"),
    "test4-right-blast": ("46.0950", "-6.19633", "5.99242", "0.57511"),
    "test5-colliding-shocks": ("1691.64", "8.68975", "14.2823", "31.0426"),
}
# Test 5 initial data as Toro prints them: the star states of tests 3 and 4 rounded to 6 digits.
TORO_TEST5_ROUNDED = (RiemannState(5.99924, 19.5975, 460.894), RiemannState(5.99242, -6.19633, 46.0950))
TORO_NAMES = list(TORO_PRINTED)


def _toro_states(name: str) -> tuple[RiemannState, RiemannState]:
    """Initial data of a Toro test.

    Toro's Table 4.3 values for test 5 were computed from the *unrounded* star states of tests 3
    and 4 (with the rounded inputs u* = 8.689774, which is 2.4 units of the last printed digit away
    from 8.68975), so test 5 is rebuilt here from those star states.
    """
    if name != "test5-colliding-shocks":
        return TORO_INITIAL[name]
    sides = []
    for test, side in (("test3-left-blast", 1), ("test4-right-blast", 0)):
        left, right = TORO_INITIAL[test]
        p_star, u_star = solve_star(left, right, GAMMA)
        sides.append(RiemannState(_star_densities(left, right, GAMMA, u_star)[side], u_star, p_star))
    return sides[0], sides[1]


def _assert_printed(value: float, printed: str) -> None:
    """Assert ``value`` agrees with a printed table entry to within one unit of its last digit.

    One unit rather than half a unit, because Toro's table sometimes truncates rather than rounds
    (test 5 u* is 8.6897550 and is printed as 8.68975).
    """
    decimals = len(printed.split(".")[1]) if "." in printed else 0
    assert value == pytest.approx(float(printed), rel=0.0, abs=10.0**-decimals), (value, printed)


def _star_densities(left: RiemannState, right: RiemannState, gamma: float, u_star: float) -> tuple[float, float]:
    """Star densities either side of the contact, sampled at t = 1 just left/right of xi = u*."""
    rho, _, _ = sample_riemann(left, right, gamma, np.array([u_star - 1e-7, u_star + 1e-7]), 1.0)
    return float(rho[0]), float(rho[1])


def _trapezoid(f: np.ndarray, x: np.ndarray) -> float:
    return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(x)))


def _total_energy(rho: np.ndarray, u: np.ndarray, p: np.ndarray, gamma: float) -> np.ndarray:
    return p / (gamma - 1.0) + 0.5 * rho * u * u


def _right_shock_rh_residuals(
    right: RiemannState, rho_s: float, u_s: float, p_s: float, gamma: float
) -> tuple[float, float, float]:
    """Relative mass/momentum/energy flux jumps across a right shock in the shock frame.

    The shock speed is computed here from Toro's eq. 4.59, independently of the solver's own formula.
    """
    c_r = math.sqrt(gamma * right.p / right.rho)
    s = right.u + c_r * math.sqrt((gamma + 1.0) / (2.0 * gamma) * p_s / right.p + (gamma - 1.0) / (2.0 * gamma))
    w0, w1 = right.u - s, u_s - s
    m0, m1 = right.rho * w0, rho_s * w1
    mom0, mom1 = m0 * w0 + right.p, m1 * w1 + p_s
    h0 = gamma / (gamma - 1.0) * right.p / right.rho + 0.5 * w0 * w0
    h1 = gamma / (gamma - 1.0) * p_s / rho_s + 0.5 * w1 * w1
    return (
        abs(m1 - m0) / abs(m0),
        abs(mom1 - mom0) / abs(mom1),
        abs(m1 * h1 - m0 * h0) / abs(m0 * h0),
    )


@pytest.mark.parametrize("name", TORO_NAMES)
def test_star_state_matches_toro_table_4_3(name: str) -> None:
    p_star, u_star = solve_star(*_toro_states(name), GAMMA)
    _assert_printed(p_star, TORO_PRINTED[name][0])
    _assert_printed(u_star, TORO_PRINTED[name][1])


@pytest.mark.parametrize("name", TORO_NAMES)
def test_star_densities_match_toro_table_4_3(name: str) -> None:
    left, right = _toro_states(name)
    _, u_star = solve_star(left, right, GAMMA)
    rho_l, rho_r = _star_densities(left, right, GAMMA, u_star)
    _assert_printed(rho_l, TORO_PRINTED[name][2])
    _assert_printed(rho_r, TORO_PRINTED[name][3])


def test_toro_test5_with_rounded_inputs() -> None:
    """With Toro's 6-digit rounded test-5 inputs the star state moves by a few parts in 1e6."""
    p_star, u_star = solve_star(*TORO_TEST5_ROUNDED, GAMMA)
    assert p_star == pytest.approx(1691.64, rel=1e-5)
    assert u_star == pytest.approx(8.68975, rel=1e-5)


def test_sod_right_shock_satisfies_rankine_hugoniot() -> None:
    p_star, u_star = solve_star(SOD_L, SOD_R, GAMMA)
    _, rho_r = _star_densities(SOD_L, SOD_R, GAMMA, u_star)
    mass, momentum, energy = _right_shock_rh_residuals(SOD_R, rho_r, u_star, p_star, GAMMA)
    assert mass < 1e-10
    assert momentum < 1e-10
    assert energy < 1e-10


def test_sampled_shock_sits_at_rankine_hugoniot_speed() -> None:
    t, x0 = 0.2, 0.5
    p_star, u_star = solve_star(SOD_L, SOD_R, GAMMA)
    c_r = math.sqrt(GAMMA * SOD_R.p / SOD_R.rho)
    s = c_r * math.sqrt((GAMMA + 1.0) / (2.0 * GAMMA) * p_star / SOD_R.p + (GAMMA - 1.0) / (2.0 * GAMMA))
    x_shock = x0 + s * t
    rho, u, p = sample_riemann(SOD_L, SOD_R, GAMMA, np.array([x_shock - 1e-9, x_shock + 1e-9]), t, x0)
    _, rho_r = _star_densities(SOD_L, SOD_R, GAMMA, u_star)
    np.testing.assert_allclose([rho[0], u[0], p[0]], [rho_r, u_star, p_star], rtol=1e-12)
    np.testing.assert_allclose([rho[1], u[1], p[1]], [SOD_R.rho, SOD_R.u, SOD_R.p], rtol=1e-12)


@pytest.mark.parametrize("name", TORO_NAMES)
def test_far_field_equals_initial_states(name: str) -> None:
    left, right = _toro_states(name)
    x = np.array([-1e3, -50.0, 50.0, 1e3])
    rho, u, p = sample_riemann(left, right, GAMMA, x, t=0.01)
    np.testing.assert_array_equal(rho, [left.rho, left.rho, right.rho, right.rho])
    np.testing.assert_array_equal(u, [left.u, left.u, right.u, right.u])
    np.testing.assert_array_equal(p, [left.p, left.p, right.p, right.p])


def test_time_zero_returns_initial_step() -> None:
    x = np.array([[0.0, 0.4999], [0.5, 1.0]])
    rho, u, p = sample_riemann(SOD_L, SOD_R, GAMMA, x, t=0.0, x0=0.5)
    assert rho.shape == x.shape
    np.testing.assert_array_equal(rho, [[1.0, 1.0], [0.125, 0.125]])
    np.testing.assert_array_equal(u, np.zeros_like(x))
    np.testing.assert_array_equal(p, [[1.0, 1.0], [0.1, 0.1]])


def test_output_shape_follows_input_shape() -> None:
    x = np.linspace(0.0, 1.0, 12).reshape(3, 4)
    out = sample_riemann(SOD_L, SOD_R, GAMMA, x, t=0.2, x0=0.5)
    assert all(a.shape == (3, 4) for a in out)


@pytest.mark.parametrize("edge", ["head", "tail"])
def test_sod_rarefaction_fan_is_continuous_at_its_edges(edge: str) -> None:
    t, x0, dx = 0.2, 0.5, 1e-9
    p_star, u_star = solve_star(SOD_L, SOD_R, GAMMA)
    rho_star_l, _ = _star_densities(SOD_L, SOD_R, GAMMA, u_star)
    if edge == "head":
        speed = SOD_L.u - math.sqrt(GAMMA * SOD_L.p / SOD_L.rho)
    else:
        speed = u_star - math.sqrt(GAMMA * p_star / rho_star_l)
    x_edge = x0 + speed * t
    rho, u, p = sample_riemann(SOD_L, SOD_R, GAMMA, np.array([x_edge - dx / 2, x_edge + dx / 2]), t, x0)
    assert abs(rho[1] - rho[0]) < 1e-6
    assert abs(u[1] - u[0]) < 1e-6
    assert abs(p[1] - p[0]) < 1e-6


@pytest.mark.parametrize(
    "left",
    [pytest.param(SOD_L, id="sod"), pytest.param(RiemannState(1.0, 0.75, 1.0), id="sonic")],
)
def test_left_rarefaction_has_no_jump_anywhere(left: RiemannState) -> None:
    """A fine grid across the whole fan (and a bit beyond both edges) shows no jump in rho, u, p."""
    t, x0 = 0.2, 0.5
    p_star, u_star = solve_star(left, SOD_R, GAMMA)
    rho_star_l, _ = _star_densities(left, SOD_R, GAMMA, u_star)
    head = x0 + (left.u - math.sqrt(GAMMA * left.p / left.rho)) * t
    tail = x0 + (u_star - math.sqrt(GAMMA * p_star / rho_star_l)) * t
    x = np.linspace(head - 0.02, tail + 0.02, 100001)
    # Largest gradient in the fan is O(1 / t); neighbouring samples are ~3e-6 apart.
    for q in sample_riemann(left, SOD_R, GAMMA, x, t, x0):
        assert np.max(np.abs(np.diff(q))) < 1e-4


def test_sonic_rarefaction_is_smooth_through_xi_zero() -> None:
    left, right = RiemannState(1.0, 0.75, 1.0), RiemannState(0.125, 0.0, 0.1)
    t, x0 = 0.2, 0.3
    p_star, u_star = solve_star(left, right, GAMMA)
    c_l = math.sqrt(GAMMA * left.p / left.rho)
    rho_star_l, _ = _star_densities(left, right, GAMMA, u_star)
    # The fan straddles xi = 0: head moves left, tail moves right.
    assert left.u - c_l < 0.0 < u_star - math.sqrt(GAMMA * p_star / rho_star_l)

    rho, u, p = sample_riemann(left, right, GAMMA, np.array([x0 - 1e-9, x0, x0 + 1e-9]), t, x0)
    for q in (rho, u, p):
        assert np.ptp(q) < 1e-6
    # At xi = 0 the flow is exactly sonic, with u = 2/(gamma+1) (c_L + (gamma-1)/2 u_L).
    u_sonic = 2.0 / (GAMMA + 1.0) * (c_l + 0.5 * (GAMMA - 1.0) * left.u)
    assert u[1] == pytest.approx(u_sonic, rel=1e-12)
    assert u[1] == pytest.approx(math.sqrt(GAMMA * p[1] / rho[1]), rel=1e-12)

    # The fan is monotone: density and pressure fall, velocity rises, through the whole fan.
    x = np.linspace(x0 + (left.u - c_l) * t, x0 + 0.9 * u_star * t, 2001)
    rho, u, p = sample_riemann(left, right, GAMMA, x, t, x0)
    assert np.all(np.diff(rho) <= 0.0)
    assert np.all(np.diff(p) <= 0.0)
    assert np.all(np.diff(u) >= 0.0)


@pytest.mark.parametrize("name", TORO_NAMES)
def test_mirror_symmetry(name: str) -> None:
    left, right = _toro_states(name)
    mirrored_l = RiemannState(right.rho, -right.u, right.p)
    mirrored_r = RiemannState(left.rho, -left.u, left.p)
    p_star, u_star = solve_star(left, right, GAMMA)
    p_star_m, u_star_m = solve_star(mirrored_l, mirrored_r, GAMMA)
    assert p_star_m == pytest.approx(p_star, rel=1e-12)
    assert u_star_m == pytest.approx(-u_star, rel=1e-12, abs=1e-12 * max(1.0, abs(u_star)))

    # Irregular points, so that none falls exactly on a wave.
    x = np.sort(np.random.default_rng(0).uniform(-0.5, 0.5, 4001))
    t = 0.012
    rho, u, p = sample_riemann(left, right, GAMMA, x, t)
    rho_m, u_m, p_m = sample_riemann(mirrored_l, mirrored_r, GAMMA, -x, t)
    np.testing.assert_allclose(rho_m, rho, rtol=1e-10)
    np.testing.assert_allclose(p_m, p, rtol=1e-10)
    np.testing.assert_allclose(u_m, -u, rtol=1e-10, atol=1e-10)


def test_vacuum_generating_data_raise() -> None:
    with pytest.raises(ValueError, match="vacuum"):
        solve_star(RiemannState(1.0, -10.0, 0.4), RiemannState(1.0, 10.0, 0.4), GAMMA)
    with pytest.raises(ValueError, match="vacuum"):
        sample_riemann(RiemannState(1.0, -10.0, 0.4), RiemannState(1.0, 10.0, 0.4), GAMMA, np.zeros(3), 0.1)


@pytest.mark.parametrize(
    ("left", "right"),
    [
        pytest.param(RiemannState(0.0, 0.0, 1.0), SOD_R, id="zero-density"),
        pytest.param(SOD_L, RiemannState(-1.0, 0.0, 1.0), id="negative-density"),
        pytest.param(SOD_L, RiemannState(1.0, 0.0, -1e-3), id="negative-pressure"),
    ],
)
def test_unphysical_data_raise(left: RiemannState, right: RiemannState) -> None:
    with pytest.raises(ValueError, match="unphysical"):
        solve_star(left, right, GAMMA)


def test_non_convergence_raises() -> None:
    with pytest.raises(ValueError, match="converge"):
        solve_star(SOD_L, SOD_R, GAMMA, max_iter=1)


def test_sod_integral_conservation() -> None:
    t, x0 = 0.2, 0.5
    x = np.linspace(0.0, 1.0, 200001)
    rho0, u0, p0 = sample_riemann(SOD_L, SOD_R, GAMMA, x, 0.0, x0)
    rho, u, p = sample_riemann(SOD_L, SOD_R, GAMMA, x, t, x0)
    # Exact initial integrals (the trapezoid rule would smear the initial step over one cell).
    mass0 = x0 * SOD_L.rho + (1.0 - x0) * SOD_R.rho
    energy0 = (x0 * SOD_L.p + (1.0 - x0) * SOD_R.p) / (GAMMA - 1.0)
    assert _trapezoid(rho0, x) == pytest.approx(mass0, abs=1e-5)
    assert _trapezoid(rho0 * u0, x) == 0.0
    # Waves stay inside [0, 1], boundary states are at rest: mass and energy fluxes vanish and the
    # momentum flux difference is p_L - p_R.
    assert rho[0] == SOD_L.rho and u[0] == 0.0 and rho[-1] == SOD_R.rho and u[-1] == 0.0
    assert _trapezoid(rho, x) == pytest.approx(mass0, abs=1e-5)
    assert _trapezoid(rho * u, x) == pytest.approx((SOD_L.p - SOD_R.p) * t, abs=1e-5)
    assert _trapezoid(_total_energy(rho, u, p, GAMMA), x) == pytest.approx(energy0, abs=1e-5)


def test_leblanc_problem() -> None:
    gamma = 5.0 / 3.0
    left = RiemannState(1.0, 0.0, (gamma - 1.0) * 1.0 * 0.1)
    right = RiemannState(1e-3, 0.0, (gamma - 1.0) * 1e-3 * 1e-7)
    p_star, u_star = solve_star(left, right, gamma)
    assert p_star > 0.0
    assert u_star > 0.0
    assert p_star > right.p  # right-facing wave is a shock
    _, rho_r = _star_densities(left, right, gamma, u_star)
    mass, momentum, energy = _right_shock_rh_residuals(right, rho_r, u_star, p_star, gamma)
    assert mass < 1e-10
    assert momentum < 1e-10
    assert energy < 1e-10
    x = np.linspace(-1.0, 1.0, 1001)
    rho, u, p = sample_riemann(left, right, gamma, x, t=0.5)
    assert np.all(np.isfinite(rho) & np.isfinite(u) & np.isfinite(p))
    assert np.all(rho > 0.0) and np.all(p > 0.0)


def test_cold_gas_collision_without_vacuum() -> None:
    """Noh-like cold streams (p = 0, c = 0 on both sides) collide into two strong shocks."""
    gamma = 5.0 / 3.0
    left, right = RiemannState(1.0, 1.0, 0.0), RiemannState(1.0, -1.0, 0.0)
    p_star, u_star = solve_star(left, right, gamma)
    # Strong-shock limit: rho* = rho0 (gamma+1)/(gamma-1) = 4, shock speed 1/3, p* = 4/3.
    assert p_star == pytest.approx(4.0 / 3.0, rel=1e-12)
    assert u_star == pytest.approx(0.0, abs=1e-12)
    rho, u, p = sample_riemann(left, right, gamma, np.array([-0.34, -0.32, 0.32, 0.34]), t=1.0)
    np.testing.assert_allclose(rho, [1.0, 4.0, 4.0, 1.0], rtol=1e-12)
    np.testing.assert_allclose(u, [1.0, 0.0, 0.0, -1.0], atol=1e-12)
    np.testing.assert_allclose(p, [0.0, 4.0 / 3.0, 4.0 / 3.0, 0.0], atol=1e-12)
