"""The Python API a notebook uses: a config from a preset or from a dict, overrides, run, the result's fields,
exact solution, errors and figures (the same objects and files as the CLI)."""

import json

import numpy as np
import pytest
from matplotlib.figure import Figure

from pgamr_jax import ConfigError, config_from_dict, list_presets, load_config, run


@pytest.fixture(scope="module")
def sod():
    cfg = config_from_dict(
        {
            "scene": {
                "name": "riemann",
                "left": {"rho": 1.0, "u": 0.0, "p": 1.0},
                "right": {"rho": 0.125, "u": 0.0, "p": 0.1},
            },
            "grid": {"n": [100]},
            "time": {"t_end": 0.1, "cfl": 0.4},
        }
    )
    return cfg, run(cfg)


def test_config_in_code_equals_the_preset_with_overrides(sod):
    cfg, _ = sod
    preset = load_config("sod", ["grid.n=[100]", "time.t_end=0.1"])
    assert (cfg.scene, cfg.grid, cfg.time, cfg.numerics, cfg.viscosity) == (
        preset.scene,
        preset.grid,
        preset.time,
        preset.numerics,
        preset.viscosity,
    )
    assert "sod" in list_presets() and "noh_paper" in list_presets()


def test_with_overrides_validates_and_switches_dt(sod):
    cfg, _ = sod
    fixed = cfg.with_overrides("time.dt=1e-3", "numerics.limiter=positive")
    assert fixed.time.dt == 1e-3 and fixed.time.cfl is None and fixed.numerics.limiter == "positive"
    assert cfg.time.cfl == 0.4  # the original is unchanged
    with pytest.raises(ConfigError, match="numerics.kernel: must be one of"):
        cfg.with_overrides("numerics.kernel=nope")


def test_result_fields_exact_and_errors(sod):
    _, result = sod
    f = result.fields()
    assert f["rho"].shape == (100,) and f["u"].shape == (100, 1) and f["x"].shape == (100,)
    assert result.failure is None and result.time == pytest.approx(0.1)
    rho_exact = result.exact()[0]
    l1 = float(np.sum(f["volume"] * np.abs(f["rho"] - rho_exact)) / np.sum(f["volume"]))
    assert result.errors()["l1_rho"] == pytest.approx(l1, rel=1e-12)  # one metric, computed once
    assert 0.0 < l1 < 0.02  # Sod at N = 100, t = 0.1 (N = 100 to t = 0.2 measures 0.012)


def test_plot_and_write_give_the_cli_outputs(sod, tmp_path):
    _, result = sod
    fig = result.plot()
    assert isinstance(fig, Figure)
    assert [a.get_title() for a in fig.axes][:2] == [r"density $\rho$", "velocity $u$"]
    assert set(result.figures()) == {"profiles.png"}
    written = {p.name for p in result.write(tmp_path)}
    assert written == {"final.h5", "summary.json", "profiles.png"}
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary == json.loads(json.dumps(result.summary()))
    assert summary["devices"] == 1
