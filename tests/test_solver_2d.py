"""One level in 2D: conservation to round-off, 2D = 1D on planar data, diagonal symmetry, vortex order."""

import numpy as np
import pytest
from helpers import l1_rho, run_scene

from pgamr_jax.metrics import convergence_order, diagonal_asymmetry, relative_drift
from pgamr_jax.scenes import IsentropicVortex, Riemann, Riemann2D

SOD_L, SOD_R = (1.0, 0.0, 1.0), (0.125, 0.0, 0.1)


def test_periodic_2d_conserves_mass_momentum_energy():
    """Isentropic vortex on a periodic 32^2 box, 500 steps: totals drift < 1e-12 relative."""
    vortex = IsentropicVortex()
    carry0, geo, params = run_scene(vortex, (32, 32), (-5.0, -5.0), (5.0, 5.0), 1e-12, dt=1e-12)
    carry, _, _ = run_scene(vortex, (32, 32), (-5.0, -5.0), (5.0, 5.0), 500 * 0.05, dt=0.05)
    assert carry.status.ok and int(carry.step) == 500
    vol = np.asarray(geo.volumes(0))
    before = np.asarray(vortex.initial(geo, params).totals(vol))
    after = np.asarray(carry.state.totals(vol))
    assert np.max(relative_drift(before, after)) < 1e-12, relative_drift(before, after)


@pytest.mark.parametrize("axis", [0, 1], ids=["along-x", "along-y"])
def test_planar_sod_in_2d_equals_1d(axis):
    """Sod along x (and along y) on a 200 x 8 grid equals the 1D run to 1e-12 (fixed dt, outflow sides)."""
    one, _, _ = run_scene(Riemann(SOD_L, SOD_R, 0.5), (200,), (0.0,), (1.0,), 0.2, dt=1e-3)
    n = (200, 8) if axis == 0 else (8, 200)
    hi = (1.0, 0.04) if axis == 0 else (0.04, 1.0)
    two, _, _ = run_scene(Riemann(SOD_L, SOD_R, 0.5, axis=axis), n, (0.0, 0.0), hi, 0.2, dt=1e-3)
    rho2 = np.moveaxis(np.asarray(two.state.rho), axis, 0)
    ref = np.asarray(one.state.rho)[:, None]
    np.testing.assert_allclose(rho2, np.broadcast_to(ref, rho2.shape), rtol=0, atol=1e-12)
    mom2 = np.moveaxis(np.asarray(two.state.mom[axis]), axis, 0)
    np.testing.assert_allclose(mom2, np.broadcast_to(np.asarray(one.state.mom[0])[:, None], mom2.shape), atol=1e-12)
    assert float(np.max(np.abs(np.asarray(two.state.mom[1 - axis])))) <= 1e-12


def test_riemann2d_symmetric_about_diagonal():
    """Lax-Liu configuration 3 on 64^2 to t = 0.8 completes and is symmetric about x = y to 1e-10.

    Plain M'4 needs strong viscosity here (c_q = c_l = 2, the preset's values): with the textbook
    c_q = 1, c_l = 0.5 the pressure goes negative near the quadrant corner at t = 0.22 (measured).
    """
    scene = Riemann2D(
        (1.5, 0.0, 0.0, 1.5), (0.5323, 1.206, 0.0, 0.3), (0.138, 1.206, 1.206, 0.029), (0.5323, 0.0, 1.206, 0.3)
    )
    carry, _, _ = run_scene(scene, (64, 64), (0.0, 0.0), (1.0, 1.0), 0.8, cfl=0.4, c_q=2.0, c_l=2.0)
    assert carry.status.ok and float(carry.t) == 0.8
    assert diagonal_asymmetry(np.asarray(carry.state.rho)) <= 1e-10


VORTEX_L1_128 = 1.44e-4
"""Bound on L1(rho) of the isentropic vortex at 128^2 (t = 2, cfl 0.4): 5 % above what this set-up gives. The run
is deterministic, so the margin only covers round-off across compilers and platforms, orders of magnitude
smaller; an error constant grown by 5 % with the order kept fails here although it passes the order test."""


def test_isentropic_vortex_second_order():
    """Vortex carried across the periodic box to t = 2: fitted order over 32, 64, 128 >= 1.8, and the error at
    128^2 below VORTEX_L1_128 (the order alone does not see a larger error constant)."""
    vortex = IsentropicVortex()
    ns = (32, 64, 128)
    errs = [l1_rho(vortex, *run_scene(vortex, (n, n), (-5.0, -5.0), (5.0, 5.0), 2.0, cfl=0.4)[:2]) for n in ns]
    assert convergence_order(np.asarray(ns), np.asarray(errs)) >= 1.8, errs
    assert errs[-1] <= VORTEX_L1_128, errs
