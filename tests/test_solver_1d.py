"""One level in 1D against exact solutions: Sod, the entropy wave's order, RK4, failure reporting."""

import numpy as np
import pytest
from helpers import l1_rho, run_scene

from pgamr_jax.driver import failure_message
from pgamr_jax.metrics import convergence_order
from pgamr_jax.rk import RK4
from pgamr_jax.scenes import EntropyWave, Riemann

SOD = Riemann((1.0, 0.0, 1.0), (0.125, 0.0, 0.1), 0.5)


@pytest.fixture(scope="module")
def sod_errors():
    return {n: l1_rho(SOD, *run_scene(SOD, (n,), (0.0,), (1.0,), 0.2, cfl=0.4)[:2]) for n in (100, 200, 400, 800)}


def test_sod_converges(sod_errors):
    """L1(rho) falls with N; at N = 400 at most 3.5e-3 (issue bar; measured 3.47e-3 at cfl 0.4)."""
    e = [sod_errors[n] for n in (100, 200, 400, 800)]
    assert all(b < a for a, b in zip(e, e[1:], strict=False)), e
    assert sod_errors[400] <= 3.5e-3


def test_sod_reaches_t_end_exactly():
    carry, _, _ = run_scene(SOD, (100,), (0.0,), (1.0,), 0.2, cfl=0.4)
    assert float(carry.t) == 0.2
    assert carry.status.ok


ENTROPY_WAVE_L1_512 = 1.15e-5
"""Bound on L1(rho) of the entropy wave at N = 512 (t = 1, cfl 0.4): 5 % above what this set-up gives (the same
for RK2 and RK4: u and p are constant, so the error is the remeshing's alone). The run is deterministic, so the
margin only covers round-off across compilers and platforms, orders of magnitude smaller; an error constant that
grows by 5 % with the order kept (more remeshes per unit time from a wrong CFL limit, a kernel with a larger
error constant) fails here although it passes the order test."""


@pytest.mark.parametrize("scheme", ["rk2", "rk4"])
def test_entropy_wave_second_order(scheme):
    """Density sine carried at constant u, p: fitted order over N = 64..512 >= 1.9, and the error at N = 512 below
    ENTROPY_WAVE_L1_512 (the order alone does not see a larger error constant)."""
    wave = EntropyWave()
    ns = (64, 128, 256, 512)
    kw = {"scheme": RK4} if scheme == "rk4" else {}
    errs = [l1_rho(wave, *run_scene(wave, (n,), (0.0,), (1.0,), 1.0, cfl=0.4, **kw)[:2]) for n in ns]
    assert convergence_order(np.asarray(ns), np.asarray(errs)) >= 1.9, errs
    assert errs[-1] <= ENTROPY_WAVE_L1_512, errs


def test_failure_is_reported_not_nan():
    """123 with plain M'4 goes unphysical early: the run stops with step, time, cell and quantity, and keeps
    the last good state (finite, positive density)."""
    scene = Riemann((1.0, -2.0, 0.4), (1.0, 2.0, 0.4), 0.5)
    carry, geo, params = run_scene(scene, (400,), (0.0,), (1.0,), 0.15, cfl=0.4)
    msg = failure_message(carry.status, geo.shape)
    assert msg is not None and "step" in msg and "cell (" in msg
    assert "pressure < 0" in msg or "density <= 0" in msg
    s = carry.state
    assert np.all(np.isfinite(np.asarray(s.rho))) and np.all(np.asarray(s.rho) > 0)
    assert np.all(np.asarray(s.pressure(params)) >= 0)
    assert int(carry.step) == int(carry.status.step) - 1


def test_too_large_dt_is_refused():
    """A fixed dt that moves particles a cell or more stops at the first step with that message."""
    carry, geo, _ = run_scene(EntropyWave(), (100,), (0.0,), (1.0,), 0.2, dt=0.015)
    msg = failure_message(carry.status, geo.shape)
    assert msg is not None and "cell or more" in msg and "step 1," in msg


@pytest.mark.parametrize("mode", [{"cfl": 0.4}, {"dt": 1e-3}], ids=["cfl", "fixed-dt"])
def test_segmented_run_equals_single_segment(mode):
    """Progress segments (7 compiled calls instead of 1) change nothing: same steps, same bits."""
    one, _, _ = run_scene(SOD, (100,), (0.0,), (1.0,), 0.2, segments=1, **mode)
    seven, _, _ = run_scene(SOD, (100,), (0.0,), (1.0,), 0.2, segments=7, **mode)
    assert int(one.step) == int(seven.step) and float(seven.t) == 0.2
    np.testing.assert_array_equal(np.asarray(one.state.rho), np.asarray(seven.state.rho))
