"""A level decomposed over 4 virtual CPU devices equals the one-device run; bad [parallel] input is refused.

The comparison runs in a fresh process (`sharded_runs.py`), since the device count has to be set before jax starts.
Cases: cartesian2d (periodic: the halo wraps around), polar Noh (fold and pole filter on the first slab, inflow on
the last), two levels on radial Noh (the fine level cut, the coarse replicated, the restriction summed over slabs).
Tolerance: 1e-12 relative in float64. The slabs add their sums in another order than one device does, so round-off
(measured 2e-15 on the vortex, 6e-14 on polar Noh after 10 steps) is all that may differ; a wrong halo or a wrong
slab offset moves values by the size of the solution's differences, orders of magnitude above it.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import FAST_COMPILE_FLAGS

from pgamr_jax import ConfigError, build, load_config
from pgamr_jax.cli import main

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def sharded():
    flags = f"--xla_force_host_platform_device_count=4 {FAST_COMPILE_FLAGS}"
    env = dict(os.environ, XLA_FLAGS=flags, PYTHONPATH=str(ROOT))
    proc = subprocess.run(
        [sys.executable, str(ROOT / "tests" / "sharded_runs.py")],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=900,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("case", ["cartesian2d", "noh_polar", "two_level_radial"])
def test_sharded_float64_run_equals_one_device(sharded, case):
    out = sharded[case]
    assert out["failure"] == [None, None]
    assert out["steps"][0] == out["steps"][1] > 5
    assert out["devices_used"] == 4 and out["spec"] == "P('slabs',)" and out["dtype"] == "float64"
    for field, diff in out["rel_diff"].items():
        assert diff < 1e-12, (field, diff)
    one, many = out["heat_flux_capped_steps"]
    assert one == many  # the levels' bits gathered over the slabs
    if case == "two_level_radial":  # both levels capped in some steps (the coarse dt at the wall): both bits seen
        assert min(one) > 0, one


def test_sharded_float32_runs(sharded):
    out = sharded["sod_float32"]
    assert out["failure"] == [None, None] and out["dtype"] == "float32" and out["devices_used"] == 4
    assert out["steps"][0] == out["steps"][1]
    for field, diff in out["rel_diff"].items():
        assert diff < 1e-5, (field, diff)  # float32 round-off, 100 eps


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["parallel.devices=0"], "parallel.devices: must be an integer >= 1"),
        (["parallel.devices=2.0"], "parallel.devices: expected an integer"),
        (["parallel.devices=3"], "parallel.devices: 3 does not divide grid.n[0] = 400"),
        (["parallel.cores=2"], "unknown key 'parallel.cores'"),
    ],
)
def test_bad_parallel_config_is_refused(overrides, message):
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("]", r"\]")):
        load_config("sod", overrides)


def test_two_level_fine_slabs_must_hold_the_restriction_stencil():
    from pgamr_jax.sharding import decompose_two

    two = build(load_config("noh_paper")).solver  # 160 fine rings; restriction reaches 2 coarse = 16 fine cells
    with pytest.raises(ValueError, match="slabs of 10 cells are thinner than the 16 ghost layers"):
        decompose_two(two, 16, [object()] * 16)
    with pytest.raises(ValueError, match="parallel.devices: 3 does not divide the 160 cells"):
        decompose_two(two, 3, [object()] * 3)


def test_more_devices_than_available_is_refused():
    cfg = load_config("sod", ["parallel.devices=4"])
    with pytest.raises(ConfigError, match="parallel.devices: 4 requested, 1 available"):
        build(cfg)


def test_cli_bad_parallel_input_exits_2(capsys, tmp_path):
    assert main(["run", "sod", "--set", "parallel.devices=4", "--out", str(tmp_path), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("pgamr: parallel.devices: 4 requested") and "\n" not in err


def test_thin_slabs_and_pole_filter_are_refused():
    from pgamr_jax.sharding import decompose

    solver = build(load_config("noh_polar", ["grid.n=[16]"])).solver
    fake = [object()] * 8  # only counted: decompose refuses before it uses a device
    with pytest.raises(ValueError, match="thinner than the 6 ghost layers"):
        decompose(solver, 4, fake)
    with pytest.raises(ValueError, match="pole filter"):
        decompose(solver, 2, fake)


def test_two_processes_run_as_one(tmp_path):
    """Two processes of 2 virtual CPU devices each (gloo collectives on localhost) run one 4-slab Sod, as a
    multi-host run would: `pgamr run --distributed`, process 0 writes; the errors equal the one-device run's."""
    import socket

    from pgamr_jax import run

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    overrides = ["grid.n=[64]", "time.t_end=0.05"]
    env = dict(
        os.environ,
        XLA_FLAGS=f"--xla_force_host_platform_device_count=2 {FAST_COMPILE_FLAGS}",
        PYTHONPATH=str(ROOT),
        JAX_CPU_COLLECTIVES_IMPLEMENTATION="gloo",
    )
    sets = [a for o in [*overrides, "parallel.devices=4"] for a in ("--set", o)]
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "pgamr_jax.cli",
                "run",
                "sod",
                *sets,
                "--quiet",
                "--out",
                str(tmp_path),
                "--distributed",
                f"127.0.0.1:{port},2,{rank}",
            ],
            env=env,
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for rank in (0, 1)
    ]
    outs = [p.communicate(timeout=600) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], [o[1][-2000:] for o in outs]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["devices"] == 4 and summary["status"] == "ok"
    one = run(load_config("sod", overrides))
    assert summary["steps"] == one.steps
    for key, value in one.errors().items():
        assert summary["errors"][key] == pytest.approx(value, rel=1e-12), key
