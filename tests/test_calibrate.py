"""`pgamr calibrate`: the [calibrate] table, the positive reparametrisation, the objective over several runs, the
optimiser loop, and the command's outputs (history.h5, best.toml that `pgamr run --params` takes, history.png,
summary.json) and its one-line errors. Runs are tiny (Sod at 64 and 48 cells, 50 steps; the notebook test
calibrates radial Noh).
"""

import contextlib
import io
import json

import h5py
import jax.numpy as jnp
import numpy as np
import pytest

from pgamr_jax import cli, load_config
from pgamr_jax.calibrate import LOWER, build_objective, calibrate, evaluate, to_physical, to_unconstrained
from pgamr_jax.config import ConfigError, config_to_toml, load_config_text

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
SOD_TINY = ["grid.n=[64]", "time.dt=0.004"]


def run_main(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = cli.main(list(argv))
        except SystemExit as exc:
            rc = exc.code
    return rc, out.getvalue(), err.getvalue()


@pytest.mark.parametrize("name", sorted(LOWER))
def test_reparametrisation_round_trips_and_stays_above_the_bound(name):
    for value in (LOWER[name] + 1e-2, LOWER[name] + 0.5, LOWER[name] + 3.0, LOWER[name] + 40.0):
        z = to_unconstrained(name, value, floor=1e-3)
        assert float(to_physical(name, jnp.asarray(z))) == pytest.approx(value, rel=1e-12)
    assert float(to_physical(name, jnp.asarray(to_unconstrained(name, LOWER[name], 1e-3)))) == pytest.approx(
        LOWER[name] + 1e-3, rel=1e-9
    )  # a start at the bound begins at the floor
    assert float(to_physical(name, jnp.asarray(-800.0))) >= LOWER[name]


def test_calibrate_table_round_trips_and_validates():
    cfg = load_config("calibrate_multi")
    assert cfg.calibrate.also[0].config == "calibrate_sod" and cfg.calibrate.also[0].weight == 15.0
    assert load_config_text(config_to_toml(cfg)) == cfg
    bad = {
        "calibrate.params=['c_q', 'nu']": "calibrate.params[1]",
        "calibrate.params=[]": "calibrate.params",
        "calibrate.iterations=0": "calibrate.iterations",
        "calibrate.loss='l2'": "calibrate.loss",
        "calibrate.also=[{weight = 1.0}]": "calibrate.also[0].config",
        "calibrate.also=[{config = 'sod', weight = -1.0}]": "calibrate.also[0].weight",
        "calibrate.step=1": "calibrate.step",
        "calibrate.derivatives='backward'": "calibrate.derivatives",
    }
    for override, key in bad.items():
        with pytest.raises(ConfigError) as err:
            load_config("calibrate_noh_radial", [override])
        assert key in str(err.value) and "\n" not in str(err.value), override


def test_objective_sums_its_weighted_runs_and_the_loop_lowers_it():
    """Two runs (Sod at 64 and at 48 cells) share the coefficients; weights 2 and 3."""
    also = f"calibrate.also=[{{config = 'calibrate_sod', weight = 3.0, set = {[*SOD_TINY, 'grid.n=[48]']!r}}}]"
    both = load_config("calibrate_sod", [*SOD_TINY, "calibrate.weight=2.0", also])
    objective, start, problems = build_objective(both)
    assert start == {"c_q": 1.0, "c_l": 0.5, "g1": 0.0, "g2": 0.0}
    assert [p.cfg.grid.n for p in problems] == [(64,), (48,)]
    values = {n: jnp.asarray(v, jnp.float64) for n, v in start.items()}
    total, (losses, ok), grad = evaluate(objective, values)
    assert bool(jnp.all(ok))
    assert float(total) == pytest.approx(2.0 * float(losses[0]) + 3.0 * float(losses[1]), rel=1e-14)
    assert all(np.isfinite(float(grad[n])) for n in start)
    history = calibrate(objective, start, iterations=3, learning_rate=0.2, floor=0.01)
    assert len(history.loss) == 4 and all(history.ok)
    assert history.loss[history.best] < history.loss[0]
    assert history.values[0]["g1"] == pytest.approx(0.01)  # the floor of the softplus start
    assert all(v[n] > 0.0 for v in history.values for n in start)


@pytest.mark.parametrize("time_step", ["time.dt=0.004", "time.cfl=0.4"], ids=["fixed_dt", "cfl"])
def test_forward_and_reverse_derivatives_agree(time_step):
    """`calibrate.derivatives = "forward"` (a tangent per coefficient through the production loop) gives the
    reverse mode's value and gradient: the same derivative, summed in another order (measured within 1e-13 of
    each other; 1e-10 leaves room for the order of the sums only). c_l = 0.5 and g1 = g2 = 0.01, so that every
    coefficient acts."""
    overrides = ["grid.n=[64]", time_step, "viscosity.g1=0.01", "viscosity.g2=0.01"]
    results = {}
    for mode in ("reverse", "forward"):
        objective, start, _ = build_objective(
            load_config("calibrate_sod", [*overrides, f"calibrate.derivatives={mode!r}"])
        )
        assert objective.derivatives == mode
        total, (_, ok), grad = evaluate(objective, {n: jnp.asarray(v, jnp.float64) for n, v in start.items()})
        assert bool(jnp.all(ok))
        results[mode] = (float(total), {n: float(grad[n]) for n in start})
    (v_rev, g_rev), (v_fwd, g_fwd) = results["reverse"], results["forward"]
    assert v_fwd == pytest.approx(v_rev, rel=1e-12)
    for n in g_rev:
        assert g_rev[n] != 0.0, n
        assert g_fwd[n] == pytest.approx(g_rev[n], rel=1e-10), n


def _calibrate(out, overrides):
    """`pgamr calibrate calibrate_sod` for 2 iterations into `out`: its stdout and its summary.json."""
    args = [f"--set={o}" for o in overrides] + ["--set=calibrate.iterations=2", "--quiet"]
    rc, stdout, stderr = run_main(["calibrate", "calibrate_sod", "--out", str(out), *args])
    assert rc == 0, stderr
    return stdout, json.loads((out / "summary.json").read_text())


def _run_best(out, run_out, overrides):
    """`pgamr run calibrate_sod --params out/best.toml` into `run_out`: its summary.json."""
    rc, stdout, stderr = run_main(
        ["run", "calibrate_sod", "--params", str(out / "best.toml"), "--out", str(run_out), "--quiet"]
        + [f"--set={o}" for o in overrides]
    )
    assert rc == 0, stderr
    return json.loads((run_out / "summary.json").read_text())


def test_calibrate_command_writes_its_outputs_and_run_takes_best_toml(tmp_path):
    out = tmp_path / "cal"
    stdout, summary = _calibrate(out, SOD_TINY)
    assert len(stdout.strip().splitlines()) == 1 and "% lower" in stdout
    with h5py.File(out / "history.h5") as f:
        for name in ("loss", "grad_norm", "ok", "c_q", "c_l", "g1", "g2", "grad_c_q"):
            assert f[name].shape[0] == 3, name
        loss = f["loss"][()]
        assert "calibrate" in f.attrs["config"]
    assert (out / "history.png").read_bytes()[:8] == PNG_MAGIC
    best = summary["best"]
    assert best["loss"] == pytest.approx(float(np.min(loss)), rel=1e-14)
    assert summary["start"]["values"]["g1"] == 0.0
    # the summary's metrics (from the differentiable scan) are those of the production run (a while loop, fused
    # differently by XLA: 1e-11 measured in test_gradients) at the best coefficients
    ran = _run_best(out, tmp_path / "run", SOD_TINY)
    assert ran["errors"]["l1_rho"] == pytest.approx(best["runs"][0]["errors"]["l1_rho"], rel=1e-10)
    assert ran["errors"]["l1_rho"] == pytest.approx(best["loss"], rel=1e-10)  # the loss is that L1
    assert summary["start"]["runs"][0]["errors"]["l1_rho"] > ran["errors"]["l1_rho"]


def test_calibrate_command_takes_a_cfl_run(tmp_path):
    """A CFL-controlled calibration (the checkpointed loop with its step bound) lowers the loss, and its best loss
    is the production run's error at the best coefficients (the plain while loop, the same steps)."""
    tiny = ["grid.n=[64]", "time.cfl=0.4"]
    out = tmp_path / "cal"
    _, summary = _calibrate(out, tiny)
    assert summary["best"]["loss"] < summary["start"]["loss"]
    ran = _run_best(out, tmp_path / "run", tiny)
    assert ran["errors"]["l1_rho"] == pytest.approx(summary["best"]["loss"], rel=1e-10)


@pytest.mark.parametrize(
    "argv, key",
    [
        (["calibrate", "sod"], "calibrate: missing"),
        (["calibrate", "calibrate_sod", "--set", "calibrate.loss=rel_l1_rho"], "calibrate.loss"),
        (["calibrate", "calibrate_multi", "--set", "calibrate.also=[{config = 'nope'}]"], "calibrate.also[0]"),
        (["calibrate", "calibrate_sod", "--set", "calibrate.optimizer=lbfgs"], "calibrate.optimizer"),
        (["run", "sod", "--params", "/nonexistent/best.toml"], "best.toml"),
    ],
    ids=["no-table", "loss-scene", "also-config", "optimizer", "params-file"],
)
def test_bad_calibration_input_is_one_line_exit_2(argv, key, tmp_path):
    rc, stdout, stderr = run_main([*argv, "--out", str(tmp_path / "o"), "--quiet"])
    assert rc == 2
    assert len(stderr.strip().splitlines()) == 1 and key in stderr, stderr


def test_the_paper_two_level_config_builds_a_relative_l1_over_both_levels():
    """calibrate_noh_paper: noh_paper's two levels and fixed dt, cold gas, Noh's relative L1 of density over the
    composite solution (r < 0.8). Its weights are V / rho_exact / sum V, so sum w rho_exact = 1 over both levels."""
    objective, start, (problem,) = build_objective(load_config("calibrate_noh_paper"))
    paper = load_config("noh_paper")
    assert problem.cfg.refinement == paper.refinement and problem.cfg.numerics == paper.numerics
    assert problem.cfg.time.dt == paper.time.dt and problem.cfg.grid == paper.grid
    assert start == {n: getattr(paper.viscosity, n) for n in ("c_q", "c_l", "g1", "g2")}
    metric = objective.terms[0].loss.metric
    assert len(metric.weights) == 2
    total = sum(float(jnp.sum(w * t)) for w, t in zip(metric.weights, metric.targets, strict=True))
    assert total == pytest.approx(1.0, rel=1e-12)
