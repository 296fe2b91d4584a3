"""float32 and cold gas: the run says before it starts, and in its failure, that the precision cannot resolve the
internal energy (`precision_check`)."""

import jax
import numpy as np
import pytest

from pgamr_jax import runner
from pgamr_jax.config import load_config
from pgamr_jax.precision_check import (
    RESOLUTION_LIMIT,
    PrecisionWarning,
    rounding_of_internal_energy,
    unresolved_message,
)

EPS32 = float(np.finfo(np.float32).eps)


def _initial(preset: str, *overrides: str, dtype=np.float64):
    state = runner.build(load_config(preset, list(overrides))).initial
    return (jax.tree.map(lambda a: np.asarray(a).astype(dtype), state),)


def test_cold_noh_in_float32_is_flagged_with_its_rounding():
    # inflow rho = u0 = 1, p0 = 1e-6, gamma = 5/3: rho e = 1.5e-6 of E = 0.5 + 1.5e-6
    states = _initial("noh_radial", dtype=np.float32)
    expected = EPS32 * (0.5 + 1.5e-6) / 1.5e-6  # 4.0 %
    # rho e from the float32-rounded E and rho u^2 / 2 carries the rounding it measures: ulp(0.5) / 1.5e-6 = 2 %
    assert rounding_of_internal_energy(states) == pytest.approx(expected, rel=0.05)
    message = unresolved_message(states)
    assert message is not None and "float32" in message and "4.0%" in message


@pytest.mark.parametrize(
    ("preset", "overrides", "dtype"),
    [
        ("noh_radial", (), np.float64),  # cold gas in float64: eps / 3e-6 = 7e-11
        ("noh_radial", ("scene.p0=1e-3",), np.float32),  # warm Noh: 4e-5
        ("sod", (), np.float32),  # gas at rest: rho e = E
    ],
)
def test_resolved_states_are_not_flagged(preset, overrides, dtype):
    states = _initial(preset, *overrides, dtype=dtype)
    assert rounding_of_internal_energy(states) < 0.05 * RESOLUTION_LIMIT
    assert unresolved_message(states) is None


def test_cold_radial_noh_in_float32_warns_and_its_failure_says_why(x64):
    # measured: float32 cold noh_radial goes unphysical at step 233 (t = 0.1165), pressure < 0 near the outer edge
    cfg = load_config("noh_radial", ["precision.x64=false"])
    runner.set_precision(cfg)
    with pytest.warns(PrecisionWarning, match="use precision.x64 = true"):
        result = runner.run(cfg)
    assert result.failure is not None
    assert "pressure < 0" in result.failure
    assert "does not resolve the internal energy" in result.failure and "precision.x64 = true" in result.failure


def test_warm_noh_in_float32_runs_without_a_warning(x64):
    cfg = load_config("noh_radial", ["precision.x64=false", "scene.p0=1e-3", "time.t_end=0.05"])
    runner.set_precision(cfg)
    result = runner.run(cfg)  # warnings are errors in the tests: a PrecisionWarning would fail this
    assert result.failure is None


def test_a_float32_calibration_of_cold_gas_warns(x64):
    from pgamr_jax.calibrate import build_objective

    cfg = load_config("calibrate_noh_radial", ["precision.x64=false"])
    runner.set_precision(cfg)
    with pytest.warns(PrecisionWarning, match="cold, fast gas"):
        build_objective(cfg)
