"""Calibration against a reference run (``loss = "reference"``): the conservative averaging of a finer run onto
the calibrated grid, the one-line errors of a reference that does not nest, and the loss itself (zero against
the same run, its gradient against central differences, a short calibration that lowers it). Runs are tiny:
Sod at 64 cells (50 steps) against 256 cells (200 steps).
"""

import math

import jax.numpy as jnp
import numpy as np
import pytest

from pgamr_jax import load_config
from pgamr_jax.calibrate import build_objective, calibrate, conservative_average, evaluate
from pgamr_jax.config import ConfigError, config_to_toml, load_config_text
from pgamr_jax.geometry import Cartesian, Polar, Radial

SOD_TINY = ["grid.n=[64]", "time.dt=0.004", "viscosity.c_l=0.0"]
FINER = "calibrate.reference={set = ['grid.n=[256]', 'time.dt=0.001']}"


def reference_sod(*extra):
    return load_config("calibrate_sod", [*SOD_TINY, "calibrate.loss='reference'", *extra])


def test_reference_table_round_trips_and_validates():
    also = "calibrate.also=[{config = 'sod', loss = 'reference', reference = {config = 'sod', set = ['grid.n=[800]']}}]"
    cfg = reference_sod(FINER, also)
    assert cfg.calibrate.reference.config is None and cfg.calibrate.reference.set == ("grid.n=[256]", "time.dt=0.001")
    assert cfg.calibrate.also[0].reference.config == "sod" and cfg.calibrate.also[0].loss == "reference"
    assert load_config_text(config_to_toml(cfg)) == cfg
    bad = {
        (): "calibrate.reference: missing",
        ("calibrate.reference={cfg = 'sod'}",): "calibrate.reference.cfg",
        ("calibrate.reference={set = 'grid.n=[256]'}",): "calibrate.reference.set",
        ("calibrate.loss='l1_rho'", FINER): "calibrate.reference: given, but the loss is 'l1_rho'",
        (FINER, "calibrate.also=[{config = 'sod', loss = 'l2'}]"): "calibrate.also[0].loss",
    }
    for overrides, key in bad.items():
        with pytest.raises(ConfigError) as err:
            reference_sod(*overrides)
        assert key in str(err.value) and "\n" not in str(err.value), overrides


@pytest.mark.parametrize(
    "fine, coarse, domain",
    [
        (Cartesian((400,), (0.0,), (1.0,)), Cartesian((100,), (0.0,), (1.0,)), True),
        (Cartesian((12, 8), (0.0, -1.0), (3.0, 1.0)), Cartesian((4, 2), (0.0, -1.0), (3.0, 1.0)), True),
        (Cartesian((12, 8), (0.0, -1.0), (3.0, 1.0)), Cartesian((4, 4), (0.5, -0.5), (1.5, 0.5)), False),
        (Radial(64, 1.2, 3), Radial(16, 1.2, 3), True),
        (Radial(64, 1.2, 2), Radial(32, 0.6, 2), False),
        (Polar(16, 24, 1.0), Polar(4, 6, 1.0), True),
    ],
    ids=["cartesian1d", "cartesian2d", "cartesian2d-block", "spherical", "cylindrical-block", "polar"],
)
def test_averaging_conserves_mass_and_keeps_a_constant(fine, coarse, domain):
    rho = np.random.default_rng(0).uniform(0.1, 2.0, fine.shape)
    avg = conservative_average(rho, fine, coarse, domain=domain)
    assert avg.shape == coarse.shape
    v_c, v_f = np.asarray(coarse.volumes(0)), np.broadcast_to(np.asarray(fine.volumes(0)), fine.shape)
    if domain:  # the fine cells inside the coarse ones are all the fine cells: total mass kept to round-off
        assert float(np.sum(v_c * avg)) == pytest.approx(float(np.sum(v_f * rho)), rel=1e-14)
    # the volumes nest exactly (sum of the fine cells' volumes = the coarse cell's), so a constant stays put
    np.testing.assert_allclose(conservative_average(np.full(fine.shape, 0.7), fine, coarse, domain=domain), 0.7, 1e-14)
    assert np.all((avg >= rho.min()) & (avg <= rho.max()))


def test_averaging_is_the_mean_of_the_fine_cells_inside():
    fine, coarse = Cartesian((6,), (0.0,), (3.0,)), Cartesian((2,), (0.0,), (3.0,))
    np.testing.assert_allclose(conservative_average(np.arange(6.0), fine, coarse), [1.0, 4.0], rtol=1e-15)
    r_fine, r_coarse = Radial(2, 1.0, 3), Radial(1, 1.0, 3)  # shells [0, 1/2] and [1/2, 1]: volumes 1 : 7
    assert conservative_average(np.array([8.0, 0.0]), r_fine, r_coarse)[0] == pytest.approx(1.0, rel=1e-14)


@pytest.mark.parametrize(
    "fine, coarse, message",
    [
        (Cartesian((300,), (0.0,), (1.0,)), Cartesian((200,), (0.0,), (1.0,)), "ratio of cell sizes on axis 0"),
        (Cartesian((400,), (0.0,), (2.0,)), Cartesian((100,), (0.0,), (1.0,)), "domain [0, 2] on axis 0"),
        (Radial(400, 1.0, 3), Radial(100, 1.0, 2), "geometry radial1d k = 3 differs"),
        (Polar(16, 24, 1.0), Polar(4, 10, 1.0), "ratio of cell sizes on axis 1"),
        (Radial(40, 1.0, 2), Cartesian((10,), (0.0,), (1.0,)), "geometry radial1d"),
    ],
    ids=["ratio", "domain", "k", "theta-ratio", "kind"],
)
def test_a_reference_that_does_not_nest_is_a_one_line_error(fine, coarse, message):
    with pytest.raises(ConfigError) as err:
        conservative_average(np.ones(fine.shape), fine, coarse)
    assert str(err.value).startswith("calibrate.reference: ") and message in str(err.value), err.value
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["calibrate.reference={set = ['time.t_end=0.1']}"], "time.t_end = 0.1 differs"),
        (["calibrate.reference={set = ['grid.n=[100]']}"], "ratio of cell sizes"),
        (["calibrate.reference={set = ['grid.hi=[2.0]', 'grid.n=[128]']}"], "domain [0, 2]"),
        (["calibrate.reference={config = 'noh_radial'}"], "scene 'noh' differs"),
        (["calibrate.reference={config = 'sod', set = ['precision.x64=false']}"], "precision.x64"),
        (["calibrate.reference={set = ['grid.m=1']}"], "grid.m"),
    ],
    ids=["t_end", "ratio", "domain", "scene", "precision", "bad-key"],
)
def test_bad_reference_runs_are_named_before_any_run(overrides, message):
    with pytest.raises(ConfigError) as err:
        build_objective(reference_sod(*overrides))
    assert str(err.value).startswith("calibrate.reference: ") and message in str(err.value), err.value
    assert "\n" not in str(err.value)


def test_an_also_run_names_its_own_reference():
    also = "calibrate.also=[{config = 'calibrate_sod', loss = 'reference', reference = {set = ['time.t_end=0.1']}}]"
    with pytest.raises(ConfigError, match=r"^calibrate\.also\[0\]\.reference: time.t_end"):
        build_objective(load_config("calibrate_sod", [*SOD_TINY, also]))
    with pytest.raises(ConfigError, match=r"^calibrate\.also\[0\]\.reference: missing"):
        load_config("calibrate_sod", ["calibrate.also=[{config = 'sod', loss = 'reference'}]"])


def test_the_loss_against_the_same_run_is_zero():
    """The reference is the production loop (a while loop) and the loss the differentiable scan of the same
    steps: the same arithmetic, fused differently by XLA, so the densities agree to about 1e-11 (test_gradients),
    against an L1 of a few 1e-3 against a finer run."""
    objective, start, _ = build_objective(reference_sod("calibrate.reference={}"))
    total, (losses, ok), _ = evaluate(objective, {n: jnp.asarray(v, jnp.float64) for n, v in start.items()})
    assert bool(jnp.all(ok)) and 0.0 <= float(total) < 1e-10


@pytest.fixture(scope="module")
def finer():
    """Sod at 64 cells against itself at 256: the objective and its start (c_l = 0: no viscosity switch)."""
    return build_objective(reference_sod(FINER))


def test_reference_gradient_matches_central_differences(finer):
    """c_l = 0 keeps the loss smooth in the coefficients (no switch at div u = 0 for a difference to straddle),
    so a central difference of step 1e-5 agrees with jax.grad to its truncation and round-off, about 1e-7."""
    objective, start, _ = finer
    values = {"c_q": 1.0, "c_l": 0.0, "g1": 0.05, "g2": 0.1}
    as_arrays = {n: jnp.asarray(v, jnp.float64) for n, v in values.items()}
    total, (losses, ok), grad = evaluate(objective, as_arrays)
    assert bool(jnp.all(ok)) and float(total) > 1e-3  # a coarse run is well away from the finer one
    h = 1e-5
    for name in ("c_q", "g1", "g2"):
        up = evaluate(objective, {**as_arrays, name: as_arrays[name] + h})[0]
        down = evaluate(objective, {**as_arrays, name: as_arrays[name] - h})[0]
        fd = (float(up) - float(down)) / (2 * h)
        assert math.isfinite(fd) and abs(fd) > 1e-6, name
        assert float(grad[name]) == pytest.approx(fd, rel=1e-5, abs=1e-9), name


def test_a_short_calibration_lowers_the_reference_loss(finer):
    objective, start, _ = finer
    history = calibrate(objective, {**start, "c_l": 0.5}, iterations=3, learning_rate=0.2, floor=0.01)
    assert all(history.ok)
    assert history.loss[history.best] < history.loss[0]
