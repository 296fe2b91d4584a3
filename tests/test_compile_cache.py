"""The command line's persistent compile cache: a second run of the same set-up loads its program, unchanged."""

import os
import subprocess
import sys

import numpy as np

from pgamr_jax.io import read_snapshot


def _run(out, env):
    cmd = [sys.executable, "-m", "pgamr_jax.cli", "run", "sod", "--out", str(out), "--set", "grid.n=[50]", "--quiet"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr
    return read_snapshot(out / "final.h5").levels[0].rho, proc.stderr


def test_second_run_loads_the_compiled_program_and_gives_the_same_result(tmp_path):
    """The first run writes its time loop's program to $PGAMR_COMPILE_CACHE, the second loads it (JAX logs the hit
    under JAX_LOG_COMPILES) and gives the same density bitwise; with "off" nothing is written. (JAX caches only
    programs that took jax_persistent_cache_min_compile_time_secs to compile; 0 here for the small test run.)"""
    cache = tmp_path / "cache"
    env = dict(
        os.environ,
        PGAMR_COMPILE_CACHE=str(cache),
        JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0",
        JAX_LOG_COMPILES="1",
    )
    first, log = _run(tmp_path / "a", env)
    loops = [p.name for p in cache.iterdir() if p.name.startswith("jit_advance")]
    assert loops, "the first run wrote no time loop to the cache"
    assert "cache hit for 'jit_advance" not in log
    second, log = _run(tmp_path / "b", env)
    assert "Persistent compilation cache hit for 'jit_advance" in log
    np.testing.assert_array_equal(second, first)

    off = tmp_path / "off"
    _, log = _run(tmp_path / "c", dict(env, PGAMR_COMPILE_CACHE="off", XDG_CACHE_HOME=str(off)))
    assert not (off / "pgamr-jax").exists()
    assert "cache hit" not in log
