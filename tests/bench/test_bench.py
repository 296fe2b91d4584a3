"""The benchmark's own logic (no timing): equal-error interpolation and ratios, the matrix, the command line.

The suite itself is measured, not tested; these check what its figures are computed with.
"""

import contextlib
import dataclasses
import io
import math

import numpy as np
import pytest

from pgamr_jax import cli
from pgamr_jax.bench.cases import Case, matrix
from pgamr_jax.bench.pareto import best_config, compare, power_law, time_at_error
from pgamr_jax.config import load_config


def _curve(scale: float, order: float = 2.0, ns=(100, 200, 400, 800)):
    """Error C / n^order in time scale * n^2 (a 1D explicit scheme): time ~ error^(-2 / order)."""
    return [(n, scale * (n / 100.0) ** 2, 0.5 / n**order) for n in ns]


def test_time_at_error_is_exact_on_a_power_law_and_never_extrapolates():
    curve = _curve(1.0, order=1.0)
    for e in np.geomspace(0.5 / 800, 0.5 / 100, 7):
        expected = (0.5 / e / 100.0) ** 2  # n = 0.5 / e
        assert time_at_error(curve, float(e)) == pytest.approx(expected, rel=1e-12)
    assert time_at_error(curve, 0.5 / 1000) is None
    assert time_at_error(curve, 0.5 / 50) is None


def test_compare_gives_the_time_ratio_at_equal_error():
    ours, peer = _curve(1.0), _curve(3.0)
    out = compare(ours, peer)
    assert out["ratio_geomean"] == pytest.approx(3.0, rel=1e-12)
    assert out["ours_ahead"]
    # a peer twice as accurate at every n: the same error costs ours (2^(1/2))^2 = 2x the cells' time
    better = [(n, t, e / 2.0) for n, t, e in _curve(1.0)]
    out = compare(ours, better)
    assert out["ratio_geomean"] == pytest.approx(0.5, rel=1e-12)
    assert not out["ours_ahead"]
    disjoint = [(n, t, e * 1e3) for n, t, e in _curve(1.0)]
    assert compare(ours, disjoint)["overlap"] is None


def test_best_config_is_the_fastest_at_equal_error_and_power_law_fits_the_exponent():
    cs = {("pgamr", "slow"): _curve(2.0), ("pgamr", "fast"): _curve(0.5), ("pyro", "x"): _curve(0.1)}
    assert best_config(cs) == "fast"
    cells = [128.0**2, 256.0**2, 512.0**2, 1024.0**2]
    assert power_law(cells, [c**1.05 for c in cells]) == pytest.approx(1.05, rel=1e-12)


@pytest.mark.parametrize("quick", [True, False], ids=["quick", "full"])
def test_every_case_of_the_matrix_is_a_valid_config(quick):
    cases = matrix(quick)
    assert len({c.id for c in cases}) == len(cases)
    for case in cases:
        cfg = load_config(case.preset, list(case.overrides))
        assert math.prod(cfg.grid.n) == case.n ** len(cfg.grid.n) or cfg.refinement is not None
        assert Case.from_dict(case.to_dict()) == case


def test_bench_bad_problem_is_one_line_exit_2():
    err = io.StringIO()
    with contextlib.redirect_stderr(err), pytest.raises(SystemExit) as exc:
        cli.main(["bench", "--only", "nosuchproblem"])
    assert exc.value.code == 2
    lines = err.getvalue().strip().splitlines()
    assert len(lines) == 1 and "nosuchproblem" in lines[0]


SOD_64 = Case("sod", "astronomix", "RK2 minmod HLLC f64", 64, "sod", ("grid.n=[64]",), repeats=0)
"""Sod at 64 cells to its own t_end = 0.2: a few dozen steps, so the test's time is the compile."""


def test_astronomix_on_sod_is_scored_by_our_exact_solution():
    """astronomix's finite-volume scheme (asked for by name: its default is finite-difference WENO) on Sod at 64
    cells, scored by our exact solution. A second-order limited scheme smears the contact and the shock over a few
    cells each, so its L1 of density is about the two density jumps (0.16 and 0.14) times three cells out of 64,
    about 0.014; the bounds hold this configuration's figure with a fifth to spare above and a third below (the
    figure is in the bench's design notes). Below the range would mean the fields scored were not the run's (the
    exact solution scores 0); above it, more smearing or overshoot than a limited second-order scheme has."""
    pytest.importorskip("astronomix", reason="astronomix: bench extra only (it brings orbax, astropy)")
    from pgamr_jax.bench import peers

    record = peers.run(SOD_64)
    assert record["status"] == "ok" and record["t_end"] == pytest.approx(0.2, abs=1e-12)
    assert record["notes"].startswith("finite volume, RK2 (SSP), piecewise linear, minmod, HLLC")
    assert record["cells"] == 64 and 50 <= record["steps"] <= 90  # 0.2 / (0.4 h / s) with Sod's fastest speed s ~ 2
    assert 0.008 < record["errors"]["l1_rho"] < 0.0135


def test_astronomix_finite_volume_is_jf1uids_continued():
    """The same configuration gives the same fields to round-off in both codes (astronomix continues jf1uids), so
    their bench rows differ only in time."""
    pytest.importorskip("astronomix", reason="astronomix: bench extra only (it brings orbax, astropy)")
    pytest.importorskip("jf1uids", reason="jf1uids is a peer of the bench extra, not of dev")
    from pgamr_jax.bench import peers

    a = peers.run(SOD_64)
    j = peers.run(dataclasses.replace(SOD_64, code="jf1uids"))
    assert a["steps"] == j["steps"]
    for key in ("l1_rho", "l1_u", "l1_p"):
        assert a["errors"][key] == pytest.approx(j["errors"][key], rel=1e-10)
