"""The `pgamr` command line: `pgamr_jax.cli.main(argv)` in-process, and the installed entry point by subprocess.

Checks the contract in README.md and cli.py: exit codes (0 ok, 2 bad input, 3 unphysical run, 4 XLA runtime
error), the one-line messages, and the output files (final.h5 / last_good.h5, summary.json, PNG figures) and their
contents.
Runs are kept tiny (N = 100 in 1D, 16 x 16 in 2D, short t_end).
"""

import contextlib
import io
import json
import math
import re
import shutil
import subprocess
import sys
import warnings

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

import jax
import numpy as np
import pytest

from pgamr_jax import cli
from pgamr_jax.config import DEFAULT_PRESET, SCENES, config_to_toml, dumps_toml, list_presets, load_config
from pgamr_jax.errors import InputError, UnphysicalError
from pgamr_jax.exact import RiemannState, sample_riemann
from pgamr_jax.io import read_snapshot

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
SUMMARY_KEYS = (
    "scene",
    "geometry",
    "levels",
    "steps",
    "t_end",
    "wall_s",
    "compile_s",
    "cell_updates_per_s",
    "errors",
    "status",
)


def run_main(argv):
    """Exit code of cli.main(argv), with its stdout and stderr.

    argparse errors (and --help) leave main through SystemExit rather than a return value; the exit code is
    the same either way (2 for bad usage), so both count.
    """
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = cli.main(list(argv))
        except SystemExit as exc:
            rc = exc.code
    return rc, out.getvalue(), err.getvalue()


def one_line(text):
    """The single line of `text` (fails if there are none or several)."""
    lines = text.splitlines()
    assert len(lines) == 1, f"expected exactly one line, got {len(lines)}:\n{text}"
    assert "Traceback" not in text
    return lines[0]


def is_png(path):
    return path.is_file() and path.read_bytes()[:8] == PNG_MAGIC


def read_summary(out):
    return json.loads((out / "summary.json").read_text())


def l1(num, exact, volume):
    v = np.broadcast_to(volume, num.shape)
    return float(np.sum(v * np.abs(num - exact)) / np.sum(v))


@pytest.fixture(scope="module")
def sod_run(tmp_path_factory):
    """The Sod preset at N = 100 in float64, run once for the tests that inspect its outputs."""
    jax.config.update("jax_enable_x64", True)
    out = tmp_path_factory.mktemp("sod") / "out"
    rc, stdout, stderr = run_main(["run", "sod", "--out", str(out), "--set", "grid.n=[100]", "--quiet"])
    jax.config.update("jax_enable_x64", True)
    return {"rc": rc, "out": out, "stdout": stdout, "stderr": stderr}


# --------------------------------------------------------------------------------------------
# 1. a 1D run and its outputs
# --------------------------------------------------------------------------------------------


def test_sod_run_exit_code_and_files(sod_run):
    out = sod_run["out"]
    assert sod_run["rc"] == 0, sod_run["stderr"]
    assert sod_run["stderr"] == ""
    line = one_line(sod_run["stdout"])
    assert line.startswith("riemann: t = 0.2 in ")
    assert "l1_rho = " in line and str(out) in line
    assert (out / "final.h5").is_file()
    assert not (out / "last_good.h5").exists()
    assert is_png(out / "profiles.png")
    assert (out / "summary.json").is_file()
    assert not list(out.glob("*.tmp*")), "temporary files left behind"


def test_sod_summary_json(sod_run):
    s = read_summary(sod_run["out"])
    for key in SUMMARY_KEYS:
        assert key in s, key
    assert s["status"] == "ok"
    assert s.get("failure") is None
    assert s["scene"] == "riemann"
    assert s["geometry"] == "cartesian1d"
    assert s["levels"] == 1
    assert s["t_end"] == 0.2
    assert isinstance(s["steps"], int) and s["steps"] > 0
    assert s["wall_s"] >= 0.0 and s["compile_s"] >= 0.0
    assert s["cell_updates_per_s"] > 0.0
    assert s.get("precision", "float64") == "float64"
    assert s["heat_flux_capped_steps"] == [0]  # Sod has no heat flux: one level, never capped
    l1_rho = s["errors"]["l1_rho"]
    assert math.isfinite(l1_rho) and 0.0 < l1_rho < 0.05


def test_sod_final_snapshot(sod_run, tmp_path):
    out = sod_run["out"]
    summary = read_summary(out)
    snap = read_snapshot(out / "final.h5")
    assert snap.time == 0.2
    assert snap.step == summary["steps"]
    assert snap.scene == "riemann"
    assert snap.gamma == 1.4

    # the stored config is TOML that load_config accepts, and it is the config that was run
    cfg_file = tmp_path / "stored.toml"
    cfg_file.write_text(snap.config)
    cfg = load_config(str(cfg_file))
    assert cfg.grid.n == (100,)
    assert cfg == load_config("sod", ["grid.n=[100]"])

    assert len(snap.levels) == 1
    lvl = snap.levels[0]
    assert lvl.geometry == "cartesian1d"
    assert lvl.rho.shape == (100,)
    assert lvl.u.shape == (100, 1)
    for name in ("p", "e", "volume"):
        assert getattr(lvl, name).shape == (100,), name
    assert lvl.owned.shape == (100,) and lvl.owned.dtype == np.bool_
    assert lvl.owned.all()
    x = lvl.coords["x"]
    assert x.shape == (100,)
    assert np.all(np.diff(x) > 0) and 0.0 < x[0] and x[-1] < 1.0
    assert lvl.rho.dtype == np.float64
    for name in ("rho", "p", "e", "volume"):
        assert np.all(np.isfinite(getattr(lvl, name))), name
    assert np.all(lvl.rho > 0) and np.all(lvl.p > 0)
    np.testing.assert_allclose(lvl.e, lvl.p / ((snap.gamma - 1.0) * lvl.rho), rtol=1e-12)


def test_sod_errors_recomputed_from_file(sod_run):
    """The L1 errors in summary.json are those of the fields stored in final.h5 against the exact solution."""
    out = sod_run["out"]
    errors = read_summary(out)["errors"]
    snap = read_snapshot(out / "final.h5")
    cfg = tomllib.loads(snap.config)
    scene = cfg["scene"]
    left = RiemannState(scene["left"]["rho"], scene["left"]["u"], scene["left"]["p"])
    right = RiemannState(scene["right"]["rho"], scene["right"]["u"], scene["right"]["p"])
    lvl = snap.levels[0]
    rho_ex, u_ex, p_ex = sample_riemann(left, right, snap.gamma, lvl.coords["x"], snap.time, scene["x0"])
    assert abs(l1(lvl.rho, rho_ex, lvl.volume) - errors["l1_rho"]) <= 1e-12
    assert abs(l1(lvl.u[:, 0], u_ex, lvl.volume) - errors["l1_u"]) <= 1e-12
    assert abs(l1(lvl.p, p_ex, lvl.volume) - errors["l1_p"]) <= 1e-12


# --------------------------------------------------------------------------------------------
# 2. a 2D run
# --------------------------------------------------------------------------------------------


def test_2d_vortex_run(tmp_path):
    out = tmp_path / "out"
    argv = ["run", "isentropic_vortex", "--out", str(out), "--set", "grid.n=[16,16]", "--set", "time.t_end=0.1"]
    rc, stdout, stderr = run_main([*argv, "--quiet"])
    assert rc == 0, stderr
    one_line(stdout)
    assert is_png(out / "density.png")
    s = read_summary(out)
    assert s["status"] == "ok"
    assert s["scene"] == "isentropic_vortex"
    assert s["geometry"] == "cartesian2d"
    assert s["t_end"] == 0.1
    assert "l1_rho" in s["errors"]
    snap = read_snapshot(out / "final.h5")
    assert snap.time == 0.1
    lvl = snap.levels[0]
    assert lvl.geometry == "cartesian2d"
    assert lvl.rho.shape == (16, 16)
    assert lvl.u.shape == (16, 16, 2)
    assert lvl.coords["x"].shape == (16, 16) and lvl.coords["y"].shape == (16, 16)
    assert lvl.owned.all()
    assert np.all(np.isfinite(lvl.rho)) and np.all(lvl.rho > 0)


# --------------------------------------------------------------------------------------------
# 3. bad input: exit 2, one line naming the key, no traceback, nothing run
# --------------------------------------------------------------------------------------------

CONFIG_ERRORS = [
    pytest.param(["sod", "--set", "viscosity.cq=1"], ["viscosity.cq"], id="unknown-key"),
    pytest.param(["sod", "--set", "scene.left.rho=-1"], ["scene.left.rho"], id="rho-negative"),
    pytest.param(["sod", "--set", "scene.right.rho=0"], ["scene.right.rho"], id="rho-zero"),
    pytest.param(["sod", "--set", "physics.gamma=1"], ["physics.gamma"], id="gamma-one"),
    pytest.param(["sod", "--set", "physics.gamma=0.5"], ["physics.gamma"], id="gamma-below-one"),
    pytest.param(["sod", "--set", "grid.n=[4]"], ["grid.n"], id="n-too-small"),
    pytest.param(["no_such_preset"], ["no_such_preset"], id="missing-preset"),
    pytest.param(["sod", "--set", "abc"], ["abc", "KEY=VALUE"], id="malformed-set"),
    pytest.param(["sod", "--set", "=1"], ["KEY=VALUE"], id="set-empty-key"),
    pytest.param(["sod", "--set", "grid.n.x=1"], ["grid.n"], id="set-into-non-table"),
    pytest.param(["sod", "--set", "time.dt=0.01", "--set", "time.cfl=0.3"], ["time", "cfl", "dt"], id="cfl-and-dt"),
]


@pytest.mark.parametrize(("args", "names"), CONFIG_ERRORS)
def test_bad_config_exits_2_with_one_line(tmp_path, args, names):
    out = tmp_path / "out"
    rc, stdout, stderr = run_main(["run", *args, "--out", str(out), "--quiet"])
    assert rc == 2
    line = one_line(stderr)
    for name in names:
        assert name in line, (name, line)
    assert stdout == ""
    assert not out.exists(), "bad input must be refused before anything is run or written"


ARGPARSE_ERRORS = [
    pytest.param(["frobnicate"], ["frobnicate"], id="unknown-subcommand"),
    pytest.param([], ["command"], id="no-subcommand"),
    pytest.param(["run", "sod", "--bogus"], ["--bogus"], id="unknown-option"),
    pytest.param(["run", "sod", "--set"], ["--set"], id="set-without-value"),
]


@pytest.mark.parametrize(("argv", "names"), ARGPARSE_ERRORS)
def test_bad_usage_exits_2_with_one_line(argv, names):
    rc, stdout, stderr = run_main(argv)
    assert rc == 2
    line = one_line(stderr)
    assert line.startswith("pgamr: ")
    for name in names:
        assert name in line, (name, line)
    assert stdout == ""


def test_bad_config_file_exits_2(tmp_path):
    """A TOML syntax error and a missing file are bad input too (one line naming the file)."""
    bad = tmp_path / "broken.toml"
    bad.write_text('[scene]\nname = "riemann\n')
    rc, stdout, stderr = run_main(["run", str(bad), "--out", str(tmp_path / "o1"), "--quiet"])
    assert rc == 2
    assert "broken.toml" in one_line(stderr)
    assert stdout == ""

    missing = tmp_path / "missing.toml"
    rc, stdout, stderr = run_main(["run", str(missing), "--out", str(tmp_path / "o2"), "--quiet"])
    assert rc == 2
    assert "missing.toml" in one_line(stderr)


def test_minimal_noh_config_runs_on_radial1d(tmp_path):
    """A minimal Noh config (geometry, r_max, k from the scene's defaults) runs, writes r as its coordinate and
    reports the Noh metrics."""
    cfg = tmp_path / "noh.toml"
    cfg.write_text('[scene]\nname = "noh"\n\n[grid]\nn = [64]\n\n[time]\nt_end = 0.1\ncfl = 0.4\n')
    out = tmp_path / "out"
    rc, stdout, stderr = run_main(["run", str(cfg), "--out", str(out), "--quiet"])
    assert rc == 0, stderr
    snap = read_snapshot(out / "final.h5")
    assert snap.levels[0].geometry == "radial1d" and set(snap.levels[0].coords) == {"r"}
    errors = json.loads((out / "summary.json").read_text())["errors"]
    assert {"rel_l1_rho", "plateau", "wall_min", "shock_radius"} <= set(errors)


# --------------------------------------------------------------------------------------------
# 4./5. unphysical runs: exit 3, message, last_good.h5
# --------------------------------------------------------------------------------------------


def _failure_step(line):
    m = re.search(r"\bstep (\d+)\b", line)
    assert m, line
    return int(m.group(1))


@pytest.mark.parametrize(
    ("kernel", "limiter", "geometry", "code", "advised"),
    [
        ("mp4", "none", "cartesian1d", 3, "bounded"),
        ("bspline4", "none", "cartesian2d", 2, "bounded"),
        ("mp4", "none", "radial1d", 2, "bounded_mapped"),
        ("mp4", "none", "polar2d", 3, "bounded_mapped"),
        ("mp4", "none", "cartesian1d", 1, None),  # NaN: not a positivity loss
        ("mp4", "none", "cartesian1d", 5, None),  # particle volume: dt too large, not the remesh
        ("mp4", "positive", "cartesian1d", 3, None),  # already positive: the advice would be wrong
        ("mp4", "bounded_mapped", "radial1d", 2, None),
    ],
)
def test_positivity_advice_names_the_limiter_for_the_geometry(kernel, limiter, geometry, code, advised):
    from pgamr_jax.runner import positivity_advice

    preset = {"cartesian1d": "sod", "cartesian2d": "riemann2d", "radial1d": "noh_radial", "polar2d": "noh_polar"}
    cfg = load_config(preset[geometry], [f'numerics.kernel="{kernel}"', f'numerics.limiter="{limiter}"'])
    assert cfg.grid.geometry == geometry
    advice = positivity_advice(cfg, code)
    if advised is None:
        assert advice is None
    else:
        assert advice.endswith(f"--set numerics.limiter={advised}") and f'"{limiter}"' in advice


def test_unphysical_123_run(tmp_path):
    """123 with plain M'4 (its preset has a positive remesher): negative pressure in the first steps, which no
    halving of dt cures."""
    out = tmp_path / "out"
    argv = ["run", "123", "--out", str(out), "--set", "grid.n=[100]", "--set", "numerics.limiter=none", "--quiet"]
    rc, stdout, stderr = run_main(argv)
    assert rc == 3
    assert stdout == ""
    line = one_line(stderr)
    for part in ("step", "t =", "cell ("):
        assert part in line, (part, line)
    assert "pressure" in line or "density" in line
    assert "dt halved 6 times" in line
    assert "last_good.h5" in line
    assert "rerun with --set numerics.limiter=bounded;" in line  # the limiter that runs 123 (test_limiting)
    fail_step = _failure_step(line)
    assert fail_step >= 1

    assert not (out / "final.h5").exists()
    snap = read_snapshot(out / "last_good.h5")
    lvl = snap.levels[0]
    assert lvl.rho.shape == (100,)
    assert np.all(np.isfinite(lvl.rho)) and np.all(lvl.rho > 0)
    assert np.all(np.isfinite(lvl.p)) and np.all(lvl.p >= 0)
    assert snap.step == fail_step - 1
    assert snap.scene == "riemann"

    s = read_summary(out)
    assert s["status"] == "failed"
    assert isinstance(s["failure"], str) and s["failure"]
    assert s["failure"] in line
    assert s["steps"] == fail_step - 1
    assert s["t_end"] == snap.time
    assert s["errors"] == {}


RANDOM_RIEMANN = [
    "--set",
    "scene.left={rho=0.03402456763596983, u=0.8644427629982996, p=0.09038521311151572}",
    "--set",
    "scene.right={rho=11.22290113635221, u=0.19256679686443867, p=19.249474632571445}",
    "--set",
    "time.t_end=0.0419",
    "--set",
    "grid.n=[200]",
    "--set",
    "numerics.limiter=bounded",
]
"""A Riemann problem drawn at random: a light gas hit by a heavy one at 213 times its pressure."""


@pytest.mark.parametrize("limiter", ["bounded", "positive"])
def test_a_step_the_cfl_limit_cannot_foresee_is_retried(tmp_path, limiter):
    """The acoustic limit of the initial state does not see the first stage's acceleration of the light gas:
    the first step at the CFL dt would move a particle a cell or more. It is retried with dt halved and the run
    reaches t_end with rho > 0 and p >= 0, with either positivity limiter; summary.json counts the retried step."""
    out = tmp_path / "out"
    argv = ["run", "sod", *RANDOM_RIEMANN, "--set", f"numerics.limiter={limiter}", "--out", str(out), "--quiet"]
    rc, stdout, stderr = run_main(argv)
    assert rc == 0, stderr
    assert one_line(stdout).startswith("riemann: t = 0.0419 in ")
    s = read_summary(out)
    assert s["status"] == "ok" and s["t_end"] == 0.0419
    assert s["retried_steps"] >= 1 and s["retries"] >= s["retried_steps"]
    assert s["max_displacement_cells"] < 1.0
    final = read_snapshot(out / "final.h5").levels[0]
    assert np.all(final.rho > 0) and np.all(final.p >= 0)


def _entropy_wave_file(path, **time):
    """The entropy_wave preset at N = 64 with its [time] table replaced by `time` (e.g. dt and no cfl)."""
    data = tomllib.loads(config_to_toml(load_config("entropy_wave", ["grid.n=[64]"])))
    data["time"] = dict(time)
    path.write_text(dumps_toml(data))
    return path


def test_fixed_dt_moving_particles_a_cell_is_bad_input(tmp_path):
    # u = 1, dx = 1/64: dt = 0.05 moves particles 3.2 cells in the first step: refused before running
    cfg = _entropy_wave_file(tmp_path / "ew_dt.toml", t_end=0.5, dt=0.05)
    rc, stdout, stderr = run_main(["run", str(cfg), "--out", str(tmp_path / "out"), "--quiet"])
    assert rc == 2 and stdout == ""
    line = one_line(stderr)
    assert "time.dt" in line and "3.2 cells" in line


def test_too_large_fixed_dt_exits_3(tmp_path):
    # Sod starts at rest, so no first-step check can catch dt = 0.05 at dx = 1/100: acoustic CFL about 6 makes
    # the particle volumes collapse at step 1 (Lagrangian CFL), which the guard reports
    cfg = tmp_path / "sod_dt.toml"
    data = tomllib.loads(config_to_toml(load_config("sod", ["grid.n=[100]"])))
    data["time"] = {"t_end": 0.2, "dt": 0.05}
    cfg.write_text(dumps_toml(data))
    assert load_config(str(cfg)).time.cfl is None
    out = tmp_path / "out"
    rc, stdout, stderr = run_main(["run", str(cfg), "--out", str(out), "--quiet"])
    assert rc == 3
    assert stdout == ""
    line = one_line(stderr)
    assert "unphysical state at step 1" in line and "particle volume <= 0" in line
    assert _failure_step(line) == 1
    assert not (out / "final.h5").exists()
    snap = read_snapshot(out / "last_good.h5")
    assert snap.step == 0 and snap.time == 0.0
    assert np.all(np.isfinite(snap.levels[0].rho)) and np.all(snap.levels[0].rho > 0)
    assert read_summary(out)["status"] == "failed"


def test_fixed_dt_run_reaches_t_end_exactly(tmp_path):
    """driver.TimeControl promises that t_end is reached exactly (the last step is shortened).

    The last step must be t_end - (carried t), not t_end - k * dt: the carried time is the running sum of the
    dt's, which drifts from k * dt (with t_end - k * dt this run ended at 0.20000000000000004).
    """
    cfg = _entropy_wave_file(tmp_path / "ew_dt.toml", t_end=0.2, dt=0.01)
    out = tmp_path / "out"
    rc, _, stderr = run_main(["run", str(cfg), "--out", str(out), "--quiet"])
    assert rc == 0, stderr
    s = read_summary(out)
    assert s["steps"] == 20
    t_file = read_snapshot(out / "final.h5").time
    assert s["t_end"] == 0.2 and t_file == 0.2, (
        f"fixed-dt run ended at t = {s['t_end']!r} (final.h5 time {t_file!r}), not exactly t_end = 0.2: "
        "the last step must be t_end - carried t, not t_end - k * dt"
    )


def test_cfl_snapshots_are_written_once_per_step_when_a_step_overshoots_several_targets(tmp_path, monkeypatch):
    """output.every far below the CFL dt: every step crosses several snapshot times, and the segments after it
    end where it did. Each state is written once, under its own step's name (the name used to repeat, one write
    per target), and every step before t_end has its snapshot, holding that step's time."""
    from pgamr_jax import io as pio
    from pgamr_jax import runner

    jax.config.update("jax_enable_x64", True)
    written = []
    real_write = pio.write_snapshot

    def recording_write(path, snap):
        written.append(path.name)
        real_write(path, snap)

    monkeypatch.setattr(pio, "write_snapshot", recording_write)
    cfg = load_config("sod", ["grid.n=[50]", "time.t_end=0.02", "output.every=0.001"])
    result = runner.run(cfg, snapshot_dir=tmp_path / "snapshots")
    assert result.failure is None and result.time == 0.02
    assert 2 <= result.steps < 20  # dt > every: each step overshoots at least one target
    assert len(written) == len(set(written)), written
    assert written == [f"snap_{k:06d}.h5" for k in range(1, result.steps)]
    times = [read_snapshot(tmp_path / "snapshots" / name).time for name in written]
    assert 0.0 < times[0] and bool(np.all(np.diff(times) > 0)) and times[-1] < 0.02


# --------------------------------------------------------------------------------------------
# 5b. errors in their class: the output directory before any compile; XLA runtime errors apart
# --------------------------------------------------------------------------------------------


def _no_run(*args, **kwargs):
    raise AssertionError("the run must not start")


@pytest.mark.parametrize("command", ["run", "calibrate", "bench"])
def test_out_under_a_file_exits_2_before_any_compile(tmp_path, monkeypatch, command):
    """`--out FILE/out` (FILE a regular file) cannot be created: one line, exit 2, and nothing is compiled or run
    (the run, the calibration and the suite are replaced by a function that fails if called)."""
    from pgamr_jax import calibrate, driver
    from pgamr_jax.bench import suite

    monkeypatch.setattr(driver, "compile_lowered", _no_run)
    monkeypatch.setattr(calibrate, "run_calibration", _no_run)
    monkeypatch.setattr(suite, "run_suite", _no_run)
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory\n")
    argv = {"run": ["sod", "--quiet"], "calibrate": ["calibrate_sod", "--quiet"], "bench": ["--quick"]}[command]
    rc, stdout, stderr = run_main([command, *argv, "--out", str(blocker / "out")])
    assert rc == cli.EXIT_BAD_INPUT, stderr
    line = one_line(stderr)
    assert "--out" in line and "a_file" in line and "not a directory" in line, line
    assert stdout == ""
    assert blocker.read_text() == "not a directory\n"


def _raise_in_compile(error):
    def compile_lowered(*args, **kwargs):
        raise error

    return compile_lowered


def test_xla_runtime_error_has_its_own_exit_code(tmp_path, monkeypatch):
    """An XLA runtime error (here a simulated out-of-memory from the compile inside `driver.simulate`) is neither
    bad input (2) nor an unphysical run (3): exit 4, one line that keeps XLA's status, no outputs."""
    from pgamr_jax import driver

    oom = jax.errors.JaxRuntimeError("RESOURCE_EXHAUSTED: Out of memory while trying to allocate 8.00GiB.\ndetails")
    monkeypatch.setattr(driver, "compile_lowered", _raise_in_compile(oom))
    out = tmp_path / "out"
    rc, stdout, stderr = run_main(["run", "sod", "--out", str(out), "--set", "grid.n=[50]", "--quiet"])
    assert rc == cli.EXIT_RUNTIME == 4
    line = one_line(stderr)
    assert "XLA runtime error" in line and "RESOURCE_EXHAUSTED: Out of memory" in line, line
    assert stdout == "" and not (out / "final.h5").exists() and not (out / "last_good.h5").exists()


def test_value_error_from_inside_the_run_is_not_bad_input(tmp_path, monkeypatch):
    """A ValueError raised inside the compiled run is a bug, not the input's: it is not turned into exit 2."""
    from pgamr_jax import driver

    monkeypatch.setattr(driver, "compile_lowered", _raise_in_compile(ValueError("a shape the code got wrong")))
    with pytest.raises(ValueError, match="a shape the code got wrong"):
        cli.main(["run", "sod", "--out", str(tmp_path / "out"), "--set", "grid.n=[50]", "--quiet"])


def test_exit_codes_follow_the_error_class_not_where_it_is_raised(tmp_path, monkeypatch):
    """An `InputError` is bad input (2) even when raised from inside `driver.simulate`, and a plain ValueError
    raised while building the problem (before the run) is a bug that keeps its traceback: the class decides."""
    from pgamr_jax import driver
    from pgamr_jax.runner import loop

    argv = ["run", "sod", "--out", str(tmp_path / "out"), "--set", "grid.n=[50]", "--quiet"]
    with monkeypatch.context() as m:
        m.setattr(driver, "compile_lowered", _raise_in_compile(InputError("time.dt: a check made in the run")))
        rc, stdout, stderr = run_main(argv)
    assert rc == cli.EXIT_BAD_INPUT == 2 and stdout == ""
    assert one_line(stderr) == "pgamr: time.dt: a check made in the run"

    def bad_build(cfg):
        raise ValueError("a bug while building")

    monkeypatch.setattr(loop, "build", bad_build)
    with pytest.raises(ValueError, match="a bug while building"):
        cli.main(argv)


def _raise_in_calibration(error):
    def run_calibration(*args, **kwargs):
        raise error

    return run_calibration


@pytest.mark.parametrize(
    "error, code, text",
    [
        (InputError("restart: a file that does not fit"), 2, "pgamr: restart: a file that does not fit"),
        (UnphysicalError("calibration: the run at the starting point is not physical"), 3, "not physical"),
        (jax.errors.JaxRuntimeError("INTERNAL: device lost\nmore"), 4, "XLA runtime error"),
    ],
    ids=["input-2", "unphysical-3", "xla-4"],
)
def test_calibrate_exit_codes_by_class(tmp_path, monkeypatch, error, code, text):
    """`pgamr calibrate`: an `InputError` exits 2, the guard's finding (`UnphysicalError`) 3, an XLA runtime
    error 4, each with one line; nothing is compiled (the calibration is replaced by a raiser)."""
    from pgamr_jax import calibrate

    monkeypatch.setattr(calibrate, "run_calibration", _raise_in_calibration(error))
    rc, stdout, stderr = run_main(["calibrate", "calibrate_sod", "--out", str(tmp_path / "out"), "--quiet"])
    assert rc == code and stdout == ""
    assert text in one_line(stderr)


def test_calibrate_runtime_error_that_is_not_the_guards_is_not_exit_3(tmp_path, monkeypatch):
    """A RuntimeError of no known class (a bug, or jax's own) is not taken for an unphysical run: it propagates."""
    from pgamr_jax import calibrate

    monkeypatch.setattr(calibrate, "run_calibration", _raise_in_calibration(RuntimeError("not the guard")))
    with pytest.raises(RuntimeError, match="not the guard"):
        cli.main(["calibrate", "calibrate_sod", "--out", str(tmp_path / "out"), "--quiet"])


def test_a_calibration_with_no_physical_iteration_raises_the_guards_class():
    """The calibration's own unphysical stops raise `UnphysicalError` (what the CLI maps to exit 3)."""
    from pgamr_jax.calibrate import History

    history = History(("c_q",), loss=[1.0], ok=[False])
    with pytest.raises(UnphysicalError, match="no iteration had a physical run"):
        _ = history.best


# --------------------------------------------------------------------------------------------
# 6. float32
# --------------------------------------------------------------------------------------------


def test_float32_run(sod_run, tmp_path, x64):
    out = tmp_path / "out"
    try:
        rc, _, stderr = run_main(
            ["run", "sod", "--out", str(out), "--set", "grid.n=[100]", "--set", "precision.x64=false", "--quiet"]
        )
    finally:
        jax.config.update("jax_enable_x64", True)
    assert rc == 0, stderr
    snap = read_snapshot(out / "final.h5")
    assert snap.levels[0].rho.dtype == np.float32
    assert np.all(np.isfinite(snap.levels[0].rho))
    s = read_summary(out)
    assert s["status"] == "ok"
    assert s.get("precision", "float32") == "float32"
    l1_32 = s["errors"]["l1_rho"]
    l1_64 = read_summary(sod_run["out"])["errors"]["l1_rho"]
    assert abs(l1_32 - l1_64) <= 0.1 * l1_64, (l1_32, l1_64)
    assert jax.config.jax_enable_x64


def test_float32_cold_gas_is_warned_about_in_one_line_and_the_stop_says_why(tmp_path, x64, monkeypatch):
    from pgamr_jax.precision_check import PrecisionWarning

    monkeypatch.setattr(warnings, "formatwarning", warnings.formatwarning)  # main sets its own: restore it after
    out = tmp_path / "cold32"
    try:
        with pytest.warns(PrecisionWarning) as caught:  # pytest records warnings instead of printing them
            argv = ["run", "noh_radial", "--out", str(out), "--set", "precision.x64=false", "--quiet"]
            rc, _, stderr = run_main(argv)
    finally:
        jax.config.update("jax_enable_x64", True)
    assert rc == cli.EXIT_UNPHYSICAL, stderr
    w = caught[0]
    shown = warnings.formatwarning(w.message, w.category, w.filename, w.lineno)  # as main formats it
    assert shown.startswith("pgamr: warning: float32 does not resolve the internal energy") and shown.count("\n") == 1
    line = one_line(stderr)
    assert line.startswith("pgamr: unphysical state at step") and "use precision.x64 = true" in line, line
    assert (out / "last_good.h5").exists()


# --------------------------------------------------------------------------------------------
# 7. scenes
# --------------------------------------------------------------------------------------------


def test_scenes_lists_scenes_and_presets():
    rc, stdout, stderr = run_main(["scenes"])
    assert rc == 0
    assert stderr == ""
    lines = stdout.splitlines()
    for name, schema in SCENES.items():
        assert any(line.startswith(f"{name} (") for line in lines), name
        for pname in schema.params:
            assert re.search(rf"^\s+{re.escape(pname)} \(", stdout, re.M), (name, pname)
    presets = list_presets()
    assert presets and DEFAULT_PRESET in presets
    preset_lines = [line for line in lines if line.startswith("presets: ")]
    assert len(preset_lines) == 1
    listed = [p.strip() for p in preset_lines[0].removeprefix("presets: ").split(",")]
    assert sorted(listed) == sorted(presets)


# --------------------------------------------------------------------------------------------
# 8. no CONFIG: the default preset
# --------------------------------------------------------------------------------------------


def test_run_without_config_uses_default_preset(tmp_path):
    default = load_config(DEFAULT_PRESET)
    # keep it fast whatever the default preset is: few cells, and a short run in 2D
    small = [100] if len(default.grid.n) == 1 else [16] * len(default.grid.n)
    if default.refinement is not None:  # the paper's two-level run: a coarse grid of 25 rings, fine block 10 of them
        small = [25]
    overrides = ["--set", f"grid.n={small}"]
    if default.grid.ndim == 2:
        overrides += ["--set", f"time.t_end={min(default.time.t_end, 0.05)!r}"]
    expected = load_config(DEFAULT_PRESET, overrides[1::2])
    out = tmp_path / "out"
    rc, stdout, stderr = run_main(["run", "--out", str(out), *overrides, "--quiet"])
    assert rc == 0, stderr
    one_line(stdout)
    s = read_summary(out)
    assert s["status"] == "ok"
    assert s["scene"] == default.scene.name
    assert s["t_end"] == pytest.approx(expected.time.t_end, rel=1e-12)
    snap = read_snapshot(out / "final.h5")
    assert snap.levels[0].rho.shape[0] == small[0]
    assert len(snap.levels) == (1 if default.refinement is None else 2)


# --------------------------------------------------------------------------------------------
# 9. the installed entry point
# --------------------------------------------------------------------------------------------


def test_entry_point_subprocess(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "pgamr_jax.cli", "run", "sod", "--out", str(out), "--set", "grid.n=[50]", "--quiet"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    line = one_line(proc.stdout)
    assert line.startswith("riemann: t = 0.2 in ")
    assert "Traceback" not in proc.stderr
    assert (out / "final.h5").is_file()
    assert read_snapshot(out / "final.h5").levels[0].rho.shape == (50,)
    assert read_summary(out)["status"] == "ok"

    bad = subprocess.run(
        [sys.executable, "-m", "pgamr_jax.cli", "run", "sod", "--set", "physics.gamma=1", "--quiet"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 2
    assert "physics.gamma" in one_line(bad.stderr)

    exe = shutil.which("pgamr")
    if exe is not None:
        helped = subprocess.run([exe, "--help"], capture_output=True, text=True, timeout=120)
        assert helped.returncode == 0, helped.stderr
        assert "run" in helped.stdout and "scenes" in helped.stdout
