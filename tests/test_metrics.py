"""The verification metrics on fields whose answer is known: the exact solution scores zero error and the exact
shock radius, and each kind of damage (a shifted shock, a wall dip, a ringing plateau) moves exactly the figure
that should see it."""

import numpy as np
import pytest

from pgamr_jax import metrics
from pgamr_jax.exact import noh_jump, sedov_shock
from pgamr_jax.exact.noh import noh_solution
from pgamr_jax.exact.sedov import sedov_solution

DR = 1.0 / 400
R = (np.arange(400) + 0.5) * DR
"""Cell centres of the radial presets (dr = 1/400 on [0, 1])."""


def _noh(rho, k=2, gamma=5.0 / 3.0, t=0.6):
    jump = noh_jump(gamma, 1.0, 1.0, 0.0, k)
    exact = noh_solution(R, t, gamma, k=k)[0]
    volume = R ** (k - 1)
    pre = (1.0 + 1.0 / jump.speed) ** (k - 1)
    return metrics.noh_metrics(R, rho, exact, volume, DR, jump.rho, pre, jump.speed * t), exact, jump


@pytest.mark.parametrize("k", [1, 2, 3])
def test_noh_metrics_of_the_exact_solution(k):
    """The exact profile: relative L1 0, plateau and wall the jump density, shock radius t/3 to half a cell (the
    ring average of a step crosses the mid level halfway between the two cells either side of it)."""
    exact = noh_solution(R, 0.6, 5.0 / 3.0, k=k)[0]
    err, _, jump = _noh(exact, k)
    assert err["rel_l1_rho"] == 0.0
    assert err["plateau"] == pytest.approx(jump.rho, rel=1e-14)
    assert err["wall_min"] == pytest.approx(jump.rho, rel=1e-14)
    assert abs(err["shock_radius"] - 0.2) <= 0.5 * DR
    assert err["post_shock_dev"] == pytest.approx(0.0, abs=1e-14)
    assert err["asymmetry"] == 0.0


def test_noh_metrics_see_a_shifted_shock():
    """A shock moved out by four cells moves the shock radius by four cells and costs the L1 of the band."""
    exact = noh_solution(R, 0.6, 5.0 / 3.0)[0]
    shifted = noh_solution(R - 4 * DR, 0.6, 5.0 / 3.0)[0]
    shifted[R < 4 * DR] = exact[0]
    err0 = _noh(exact)[0]
    err = _noh(shifted)[0]
    assert err["shock_radius"] - err0["shock_radius"] == pytest.approx(4 * DR, abs=1e-12)
    assert err["rel_l1_rho"] > 1e-3
    assert err["plateau"] == pytest.approx(err0["plateau"], rel=1e-14)


def test_noh_metrics_see_a_wall_dip_and_only_the_wall():
    """Wall heating (density 10 instead of 16 in the first cells) shows in the wall minimum, not in the plateau
    band (0.05 < r < 0.15) nor in the shock radius."""
    exact = noh_solution(R, 0.6, 5.0 / 3.0)[0]
    dipped = exact.copy()
    dipped[R < 0.02] = 10.0
    err0, err = _noh(exact)[0], _noh(dipped)[0]
    assert err["wall_min"] == 10.0
    assert err["plateau"] == err0["plateau"]
    assert err["shock_radius"] == err0["shock_radius"]
    volume = R
    inner = R < 0.8
    expected = np.sum((volume * 6.0 / 16.0)[R < 0.02]) / np.sum(volume[inner])
    assert err["rel_l1_rho"] == pytest.approx(expected, rel=1e-12)


def test_noh_plateau_mean_hides_ringing():
    """A ripple of 5 % over the plateau band with zero volume-weighted mean leaves the plateau at 16 to round-off:
    the mean alone cannot see post-shock oscillation, which is why it is not the only Noh figure."""
    exact = noh_solution(R, 0.6, 5.0 / 3.0)[0]
    i = np.nonzero((R > 0.05) & (R < 0.15))[0]
    i = i[: 2 * (i.size // 2)]
    sign = np.where(np.arange(i.size) % 2 == 0, 1.0, -1.0)
    ripple = exact.copy()
    ripple[i] += 0.05 * 16.0 * sign * np.mean(R[i]) / R[i]
    err = _noh(ripple)[0]
    assert err["plateau"] == pytest.approx(16.0, rel=1e-13)
    assert np.max(np.abs(ripple[i] - 16.0)) >= 0.05 * 16.0
    assert err["post_shock_dev"] == pytest.approx(np.max(np.abs(ripple[i] - 16.0)) / 16.0, rel=1e-12)


def test_post_shock_deviation_window():
    """The worst post-shock deviation is the largest |rho - plateau| / plateau over the rings with
    0.05 < r < r_s - 4 h: a spike just inside the window counts in full, one inside r = 0.05 (the wall's figure) or
    within 4 cells of the shock (the viscous front) does not; an oscillation over 0.15 < r < r_s - 4 h scores its
    largest swing."""
    exact = noh_solution(R, 0.6, 5.0 / 3.0)[0]
    last = np.nonzero(R < 0.2 - metrics.POST_SHOCK_GAP * DR)[0][-1]  # the outermost ring of the window
    first = np.nonzero(R > metrics.POST_SHOCK_INNER)[0][0]
    for i, counted in ((last, True), (last + 1, False), (first, True), (first - 1, False)):
        spiked = exact.copy()
        spiked[i] *= 1.1
        err = _noh(spiked)[0]
        assert err["post_shock_dev"] == pytest.approx(0.1 if counted else 0.0, abs=1e-12), i
    ringing = exact.copy()
    band = (R > 0.15) & (R < 0.2 - 4 * DR)
    ringing[band] *= 1.0 + 0.04 * np.sin(np.arange(band.sum()) * 2.0)
    assert _noh(ringing)[0]["post_shock_dev"] == pytest.approx(np.max(np.abs(ringing[band] / 16.0 - 1.0)), rel=1e-12)


def test_post_shock_deviation_of_ring_averages():
    """On a polar grid the figure takes the ring averages: an angular mode of zero ring mean leaves it at 0, a ring
    raised by 2 % on every angle gives 0.02."""
    theta = (np.arange(32) + 0.5) * 2 * np.pi / 32
    r = np.broadcast_to(R[:, None], (R.size, 32))
    plateau = np.full(r.shape, 16.0)
    mode = plateau * (1.0 + 0.1 * np.cos(2 * theta))[None, :]
    r_ring, ring = metrics.ring_average(r, mode, DR)
    assert metrics.post_shock_deviation(r_ring, ring, 16.0, 0.2, DR) == pytest.approx(0.0, abs=1e-14)
    raised = plateau.copy()
    raised[40] *= 1.02  # r = 0.10125
    r_ring, ring = metrics.ring_average(r, raised, DR)
    assert metrics.post_shock_deviation(r_ring, ring, 16.0, 0.2, DR) == pytest.approx(0.02, rel=1e-12)


def test_blast_metrics_of_the_exact_sedov_solution():
    """The exact cylindrical Sedov profile (gamma 1.4, e0 = 1, t = 1): L1 of rho, u and p all 0, the shock at the
    exact radius to a cell, the ring-averaged peak the cell value nearest the shock (a cell centre lies within
    half a cell of it, and the profile behind the shock is steep: at least 80 % of rho2)."""
    r = (np.arange(480) + 0.5) * (1.2 / 480)
    h = 1.2 / 480
    rho, u, p = sedov_solution(r, 1.0, 1.4, 2, 1.0)
    shock = sedov_shock(1.0, 1.4, 2, 1.0)
    err = metrics.blast_metrics(r, rho, rho, (u, u), (p, p), r, h, shock.radius, shock.rho)
    assert err["l1_rho"] == 0.0 and err["l1_rho_shocked"] == 0.0 and err["l1_u"] == 0.0 and err["l1_p"] == 0.0
    assert abs(err["shock_radius"] - shock.radius) <= h
    assert 0.8 * shock.rho <= err["peak_rho"] <= shock.rho


def test_shocked_l1_is_the_grid_l1_over_r_below_five_quarters_of_the_shock_radius():
    """A unit error in every cell: both L1 figures are 1. An error only ahead of 1.25 r_s counts in the grid-wide
    L1 only; an error inside the shocked region counts in both, in the shocked one by the share of the volume
    (here r dr, cylindrical) that lies below 1.25 r_s (t = 0.5: r_s = 0.71, so 1.25 r_s is inside the grid)."""
    h = 1.2 / 480
    r = (np.arange(480) + 0.5) * h
    rho, u, p = sedov_solution(r, 0.5, 1.4, 2, 1.0)
    shock = sedov_shock(0.5, 1.4, 2, 1.0)

    def score(num):
        return metrics.blast_metrics(r, num, rho, (u, u), (p, p), r, h, shock.radius, shock.rho)

    inside = r < 1.25 * shock.radius
    assert score(rho + 1.0)["l1_rho_shocked"] == pytest.approx(1.0, rel=1e-12)
    ahead = score(np.where(inside, rho, rho + 1.0))
    assert ahead["l1_rho_shocked"] == 0.0 and ahead["l1_rho"] > 0.0
    behind = score(np.where(inside, rho + 1.0, rho))
    assert behind["l1_rho_shocked"] == pytest.approx(1.0, rel=1e-12)
    assert behind["l1_rho"] == pytest.approx(np.sum(r[inside]) / np.sum(r), rel=1e-12)


def test_l1_and_drift_and_order_on_known_values():
    """l1 is the volume-weighted mean; relative_drift scales by the largest total; the order of an exact power law
    is its exponent."""
    assert metrics.l1(np.array([1.0, 3.0]), np.array([0.0, 0.0]), np.array([1.0, 3.0])) == pytest.approx(2.5)
    drift = metrics.relative_drift(np.array([2.0, 0.0]), np.array([2.0, 1e-3]))
    np.testing.assert_allclose(drift, [0.0, 5e-4])
    n = np.array([50, 100, 200, 400])
    assert metrics.convergence_order(n, 3.0 * n**-2.0) == pytest.approx(2.0, abs=1e-12)


def test_asymmetry_measures():
    """A field of r only on a polar grid has no asymmetry; a 1 % angular mode gives std / mean = 0.01/sqrt(2); a
    square field symmetric about x = y has none, and a transposed perturbation is seen."""
    theta = (np.arange(64) + 0.5) * 2 * np.pi / 64
    radial = np.broadcast_to((1.0 + R[:40])[:, None], (40, 64))
    assert metrics.asymmetry(radial, polar=True) <= 1e-15
    mode = radial * (1.0 + 0.01 * np.cos(2 * theta))[None, :]
    assert metrics.asymmetry(mode, polar=True) == pytest.approx(0.01 / np.sqrt(2.0), rel=1e-3)
    x = np.linspace(0, 1, 16)
    sym = np.add.outer(x, x) ** 2
    assert metrics.asymmetry(sym, polar=False) == 0.0
    bumped = sym.copy()
    bumped[3, 5] += 0.04
    assert metrics.asymmetry(bumped, polar=False) == pytest.approx(0.04 / np.max(bumped))
