"""Snapshots every output.every and `pgamr run --restart`: a restarted run equals the uninterrupted one bit
for bit; a snapshot of another problem is refused with exit 2."""

import numpy as np
import pytest

from pgamr_jax.cli import main
from pgamr_jax.io import read_snapshot

CASES = [
    pytest.param("sod", ["grid.n=[100]", "output.every=0.05"], id="sod-cfl"),
    pytest.param("sod", ["grid.n=[100]", "time.dt=0.001", "output.every=0.05"], id="sod-fixed-dt"),
    pytest.param(
        "noh_radial", ["grid.n=[100]", "time.dt=0.002", "time.t_end=0.3", "output.every=0.1"], id="noh-radial"
    ),
    pytest.param(
        "noh_paper",
        ["grid.n=[25]", "time.t_end=0.04", "output.every=0.01"],
        id="noh-two-level",  # both levels restart: 25 coarse rings, fine block of 10 (80 fine rings)
    ),
]


def _sets(overrides):
    return [a for o in overrides for a in ("--set", o)]


@pytest.mark.parametrize("preset, overrides", CASES)
def test_restart_is_bit_identical(tmp_path, preset, overrides):
    full = tmp_path / "full"
    assert main(["run", preset, "--out", str(full), "--quiet", *_sets(overrides)]) == 0
    snaps = sorted((full / "snapshots").glob("snap_*.h5"))
    assert len(snaps) >= 2
    middle = snaps[len(snaps) // 2]
    again = tmp_path / "again"
    assert main(["run", "--restart", str(middle), "--out", str(again), "--quiet"]) == 0
    a, b = read_snapshot(full / "final.h5"), read_snapshot(again / "final.h5")
    assert a.time == b.time and a.step == b.step
    assert len(a.levels) == len(b.levels)
    for la, lb in zip(a.levels, b.levels, strict=True):
        for name in ("rho", "mom", "ener"):
            np.testing.assert_array_equal(la.conserved[name], lb.conserved[name])


def test_restart_from_another_problem_is_refused(tmp_path, capsys):
    out = tmp_path / "sod"
    assert main(["run", "sod", "--out", str(out), "--quiet", "--set", "grid.n=[50]"]) == 0
    rc = main(
        [
            "run",
            "lax",
            "--restart",
            str(out / "final.h5"),
            "--out",
            str(tmp_path / "x"),
            "--quiet",
            "--set",
            "grid.n=[60]",
        ]
    )
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "\n" not in err and "restart" in err


def test_last_good_snapshot_restarts(tmp_path, capsys):
    """After an unphysical stop (123 with plain M'4), last_good.h5 carries the solver state of the step before."""
    out = tmp_path / "fail"
    assert main(["run", "123", "--out", str(out), "--set", "numerics.limiter=none", "--quiet"]) == 3
    capsys.readouterr()
    snap = read_snapshot(out / "last_good.h5")
    c = snap.levels[0].conserved
    assert c is not None and np.all(c["rho"] > 0)
    np.testing.assert_allclose(snap.levels[0].rho, c["rho"])
