"""Every preset is a promise that its scene runs: each one (the calibration configs apart, which are not runs)
reaches its end with status ok at a reduced size: fewer cells, and a short t_end (a fixed-dt preset's first
steps, a CFL preset's first tenth of its time, which holds the first steps where a remesher without the
positivity a scene needs stops). The full-size runs are measured apart (they take minutes).

A polar two-level preset keeps its grid: its fine block's edge must lie on a coarse cell face. The runs compile
with XLA's backend optimisation off (as the notebook tests do): compiling is most of a short run's time, and the
program computes the same to round-off.
"""

import jax
import pytest
from helpers import FAST_COMPILE

from pgamr_jax import list_presets, load_config, run, xla_options

SMALL = {"cartesian1d": [100], "radial1d": [100], "cartesian2d": [24, 24], "polar2d": [50]}
"""Cells per axis of the reduced runs, per geometry."""

FIXED_DT_STEPS = 20
CFL_FRACTION = 0.1

RUNS = [name for name in list_presets() if not name.startswith("calibrate_")]


def reduced(name: str):
    cfg = load_config(name)
    over = [] if cfg.refinement is not None else [f"grid.n={SMALL[cfg.grid.geometry]}"]
    if cfg.time.dt is not None:
        over.append(f"time.t_end={FIXED_DT_STEPS * cfg.time.dt!r}")
    else:
        over.append(f"time.t_end={CFL_FRACTION * cfg.time.t_end!r}")
    return cfg.with_overrides(*over)


def test_every_run_preset_is_covered():
    assert {"sod", "lax", "123", "leblanc", "toro3", "noh_polar", "noh_paper"} <= set(RUNS)
    assert all(load_config(name).calibrate is None for name in RUNS)


@pytest.mark.parametrize("name", RUNS)
def test_preset_reaches_its_end(name, monkeypatch):
    monkeypatch.setitem(xla_options.OPTIONS, "cpu", {**xla_options.OPTIONS.get("cpu", {}), **FAST_COMPILE})
    cfg = reduced(name)
    jax.config.update("jax_enable_x64", bool(cfg.precision.x64))
    try:
        result = run(cfg)
    finally:
        jax.config.update("jax_enable_x64", True)
    assert result.failure is None, f"{name}: {result.failure}"
    assert result.time == pytest.approx(cfg.time.t_end, rel=1e-12, abs=0.0)
    summary = result.summary()
    assert summary["status"] == "ok" and summary["t_end"] == result.time
