"""The adaptive window against the uniform grids and the static block: error and steady time on Sod, in 1D and as
a planar problem on a 2D band, with the indicator's threshold and width; and on the paper's polar Noh run.

    python -m pgamr_jax.bench.studies.adaptive_window [--grids 1d 2d_band]   ->   adaptive_window-<date>.json
    python -m pgamr_jax.bench.studies.adaptive_window --noh --grids          ->   adaptive_window_noh-<date>.json
    python -m pgamr_jax.bench.studies.adaptive_window --cartesian-noh --grids
        ->   adaptive_window_noh_cartesian-<date>.json
    python -m pgamr_jax.bench.studies.adaptive_window --history --grids
        ->   adaptive_window_history-<date>.json, docs/figures/adaptive-fine-share.png
(in benchmarks/results/)

Per run: L1(rho) against the exact solution over the composite solution, steady and compile time, steps, and for
the window its final offset and the fraction of the domain it covers. With --history, the fine level's share of the
domain over time on the adaptive Noh runs (polar and Cartesian). "every = 1000" regrids once in the run
(at its start), so its time against "every = 1" is the cost of regridding every step. One process, back to back,
float64. Not a test: tests/test_adaptive.py asserts the bars.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from pgamr_jax import load_config, run  # noqa: E402
from pgamr_jax.bench.charts import fine_share_chart  # noqa: E402
from pgamr_jax.bench.studies import write_rows  # noqa: E402
from pgamr_jax.driver import simulate  # noqa: E402
from pgamr_jax.geometry.polar import Polar  # noqa: E402
from pgamr_jax.runner import build  # noqa: E402


def band_cells(n: int) -> int:
    """Cells across y of the 2D band: about n / 6, even, square cells."""
    return n // 6 + (n // 6) % 2


def grid_keys(grid: str, n: int, coarse_n: int) -> list[str]:
    """Sod along x on n cells: 1D, or a 2D band of height band_cells(coarse_n) / coarse_n (the same band at
    every n, so that its cost is a 2D grid's)."""
    if grid == "1d":
        return [f"grid.n=[{n}]"]
    height = band_cells(coarse_n) / coarse_n
    return [
        'grid.geometry="cartesian2d"',
        f"grid.n=[{n}, {band_cells(coarse_n) * n // coarse_n}]",
        "grid.lo=[0.0, 0.0]",
        f"grid.hi=[1.0, {height}]",
    ]


def runs(grid: str, n: int, ratio: int) -> list[tuple[str, list[str]]]:
    coarse = grid_keys(grid, n, n)
    static = [0.2, 0.95] + ([] if grid == "1d" else [0.0, band_cells(n) / n])
    window = [*coarse, f"refinement.ratio={ratio}"]
    return [
        (f"uniform {n}", coarse),
        (f"uniform {n * ratio}", grid_keys(grid, n * ratio, n)),
        ("static block [0.2, 0.95]", [*window, f"refinement.extent={static}"]),
        ("window 0.4", [*window, "refinement.window=0.4"]),
        ("window 0.4, every = 1000", [*window, "refinement.window=0.4", "refinement.every=1000"]),
        ("window 0.4, threshold 0.05", [*window, "refinement.window=0.4", "refinement.threshold=0.05"]),
        ("window 0.4, threshold 0.2", [*window, "refinement.window=0.4", "refinement.threshold=0.2"]),
        ("window 0.3", [*window, "refinement.window=0.3"]),
    ]


NOH_RUNS = [
    ("noh_polar", "uniform 1/400", []),
    ("noh_paper_cold", "static block R_f = 0.4", ["refinement.extent=[0.4]"]),
    ("noh_paper_cold", "window 0.2", ["refinement.window=0.2"]),
    ("noh_paper_cold", "window 0.3 (the preset)", []),
    ("noh_paper", "static block R_f = 0.4", []),
    ("noh_paper", "window 0.2", ["refinement.window=0.2"]),
    ("noh_paper", "window 0.3", ["refinement.window=0.3"]),
]
"""The paper's Noh run (coarse 1/50, ratio 8, polar) with its static block and with windows (noh_paper_cold has the
window 0.3, noh_paper the block), and the uniform run on the fine grid (noh_polar: cold gas, dr = 1/400)."""


_COARSE_CARTESIAN = ["grid.n=[100, 100]", "time.dt=0.001"]
CARTESIAN_NOH_RUNS = [
    ("noh_cartesian", "uniform 200^2", []),
    ("noh_cartesian", "uniform 100^2", _COARSE_CARTESIAN),
    (
        "noh_cartesian",
        "static band [0, 0.3] (ratio 2)",
        [*_COARSE_CARTESIAN, "refinement.ratio=2", "refinement.extent=[0.0, 0.3, 0.0, 1.0]"],
    ),
    ("noh_cartesian", "window 0.3 (ratio 2)", [*_COARSE_CARTESIAN, "refinement.ratio=2", "refinement.window=0.3"]),
    ("noh_cartesian", "window 0.25 (ratio 2)", [*_COARSE_CARTESIAN, "refinement.ratio=2", "refinement.window=0.25"]),
]
"""The quarter-domain Cartesian Noh (cold gas) on the uniform 200^2 grid and with a band window over the whole of
y on a 100^2 coarse grid: the quarter circle of the shock (radius 0.2) lies in x < 0.3."""


def measure_noh(preset: str, label: str, overrides: list[str]) -> dict:
    cfg = load_config(preset, overrides)
    result = run(cfg)
    row = {"grid": cfg.grid.geometry, "preset": preset, "run": label, "failure": result.failure}
    row |= {"steps": result.steps}
    row |= {"wall_s": result.timings.wall_s, "compile_s": result.timings.compile_s}
    row |= {k: float(v) for k, v in result.errors().items()}
    if cfg.refinement is not None and cfg.refinement.window is not None:
        key = "fine_owns_r" if cfg.grid.geometry == "polar2d" else "fine_owns_x"
        row |= {key: owned_range(*result.placement), "fine_fraction": cfg.refinement.window}
    return row


FIGURES = Path("docs/figures")

HISTORY_RUNS = [
    ("noh_paper_cold", "window 0.3 (the preset)", []),
    (
        "noh_cartesian",
        "window 0.3 over y < 0.3 (ratio 2, coarse 100^2)",
        [*_COARSE_CARTESIAN, "refinement.ratio=2", "refinement.window=0.3", "refinement.across=[0.0, 0.3]"],
    ),
]
"""The adaptive runs whose fine share is followed over time: the paper's polar window, and the quarter-domain
Cartesian Noh's window along x over the static span y < 0.3 (the bench's case at fine 200^2)."""


def fine_share(solver, state) -> dict:
    """Where the window is and how much of the domain it refines: the fine-owned cells' share of the domain's
    volume (area) and of the cells of the uniform fine grid (its cost against that grid's), and the range of
    axis 0 it owns."""
    geos, owned = solver.placed(state)
    coarse_vol = np.asarray(geos[0].volumes(0))
    fine_vol = np.asarray(geos[1].volumes(0))
    fine_cells = math.prod(
        round(nf * (hi_c - lo_c) / (hi_f - lo_f))
        for (lo_c, hi_c, _), (lo_f, hi_f, nf) in zip(geos[0].logical_axes, geos[1].logical_axes, strict=True)
    )  # the uniform grid at the fine spacing: the axes that are not refined keep their cells (polar theta)
    row = {"active": bool(state.placement.active)}
    row |= {"area_fraction": float(fine_vol[owned[1]].sum() / coarse_vol.sum())}
    row |= {"cell_fraction": float(owned[1].sum() / fine_cells)}
    return row | {"owns_axis0": owned_range(geos, owned)}


def owned_range(geos, owned) -> list[float] | None:
    """The first and last cell centre along axis 0 (r on polar grids, x else) that the fine level owns (None: none)."""
    x = np.asarray(geos[1].centres(0))
    inside = (np.hypot(*x) if isinstance(geos[1], Polar) else x[0])[owned[1]]
    return [float(inside.min()), float(inside.max())] if inside.size else None


def history(preset: str, label: str, overrides: list[str], segments: int = 40) -> dict:
    """The fine share (`fine_share`) at the end of each of `segments` equal segments of the production loop."""
    problem = build(load_config(preset, overrides))
    series = []

    def record(carry):
        series.append({"t": float(carry.t), "step": int(carry.step)} | fine_share(problem.solver, carry.state))

    series.append({"t": 0.0, "step": 0} | fine_share(problem.solver, problem.initial))
    carry, _ = simulate(
        problem.solver, problem.params, problem.initial, problem.time, segments=segments, on_segment=record
    )
    return {"preset": preset, "run": label, "overrides": overrides, "status": int(carry.status.code), "series": series}


def measure(grid: str, label: str, overrides: list[str]) -> dict:
    cfg = load_config("sod", overrides)
    result = run(cfg)
    row = {"grid": grid, "run": label, "cells": [list(lv.geometry.shape) for lv in result.problem.levels]}
    row |= {"failure": result.failure, "steps": result.steps}
    row |= {"wall_s": result.timings.wall_s, "compile_s": result.timings.compile_s}
    row |= {"l1_rho": float(result.errors()["l1_rho"])}
    ref = cfg.refinement
    if ref is not None and ref.window is not None:
        lo, hi, n = result.problem.geometry.logical_axes[0]
        row |= {"offset_x": lo + int(result.state.placement.offset) * (hi - lo) / n, "fine_fraction": ref.window}
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=100, help="coarse cells along x")
    parser.add_argument("--ratio", type=int, default=4)
    parser.add_argument("--grids", nargs="*", default=["1d", "2d_band"])
    parser.add_argument("--noh", action="store_true", help="the paper's polar Noh runs too")
    parser.add_argument("--cartesian-noh", action="store_true", help="the quarter-domain Cartesian Noh runs too")
    parser.add_argument("--history", action="store_true", help="the fine share over time of the adaptive Noh runs")
    args = parser.parse_args()
    if args.history:
        rows = [history(*spec) for spec in HISTORY_RUNS]
        for row in rows:
            print(json.dumps({k: v for k, v in row.items() if k != "series"} | {"last": row["series"][-1]}))
        write_rows("adaptive_window_history", rows)
        print(f"wrote {fine_share_chart(rows, FIGURES / 'adaptive-fine-share.png', shock_speed=1.0 / 3.0)}")
    for wanted, runs_of, name in (
        (args.cartesian_noh, CARTESIAN_NOH_RUNS, "adaptive_window_noh_cartesian"),
        (args.noh, NOH_RUNS, "adaptive_window_noh"),
    ):
        if wanted:
            rows = []
            for preset, label, overrides in runs_of:
                rows.append(measure_noh(preset, label, overrides))
                print(json.dumps(rows[-1]), flush=True)
            write_rows(name, rows)
    rows = []
    for grid in args.grids:
        for label, overrides in runs(grid, args.n, args.ratio):
            rows.append(measure(grid, label, overrides))
            print(json.dumps(rows[-1]), flush=True)
    if rows:
        write_rows("adaptive_window", rows)


if __name__ == "__main__":
    main()
