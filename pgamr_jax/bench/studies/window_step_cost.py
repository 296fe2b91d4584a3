"""What one step costs against the cells it updates: the polar Noh step at several radial counts (dr = 1/400, the
domain cut to r < n / 400), and the adaptive paper run's coarse step (its coarse level alone, and with the
window's `ratio` fine sub-steps and the exchange), each from its state at t = T_STATE.

    python -m pgamr_jax.bench.studies.window_step_cost [--rounds 15]
        ->   benchmarks/results/window_step_cost-<date>.json

A fine window a third of the domain wide would take a third of the uniform run's time if a step cost its cell
count; the linear fit of the uniform step's time against the radial count says how much of a step costs the same
at any count. The fit is taken on the steps with the particle repair off (`repair_particles = False`), and both
are reported: a cut domain's edge takes in cold gas, where the outermost ghost row started the repair in every
step until the outer ghost layers were made inert in it (`LevelSolver.repair_inert`); on the whole domain it
does not act. Each program is compiled as a run's loop is (`xla_options`); the programs are timed in turn, round
after round in one process, and each keeps its minimum. float64.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from pgamr_jax import load_config, run  # noqa: E402
from pgamr_jax.bench.studies import write_rows  # noqa: E402
from pgamr_jax.runner import build  # noqa: E402
from pgamr_jax.xla_options import compile_lowered  # noqa: E402

T_STATE = 0.15
"""The state's time: the shock at r = 0.05, inside every cut domain."""

RADIAL_COUNTS = (40, 80, 120, 200, 400)


def _without_repair(solver):
    return dataclasses.replace(solver, remesher=dataclasses.replace(solver.remesher, repair_particles=False))


def _state_at(name: str, overrides: list[str]):
    """The run's state at T_STATE, and the problem built from the config."""
    state = run(load_config(name, [*overrides, f"time.t_end={T_STATE}"])).carry.state
    return state, build(load_config(name, overrides))


def _timed(solver, params, state, dt):
    """A call of `solver`'s step from `state`, compiled as a run's loop is and run once."""
    compiled = compile_lowered(jax.jit(lambda p, s: solver.step(p, s, T_STATE, dt)[0]).lower(params, state))
    jax.block_until_ready(compiled(params, state))
    return lambda: jax.block_until_ready(compiled(params, state))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=15)
    args = ap.parse_args(argv)
    programs = {}
    for n in RADIAL_COUNTS:
        state, cut = _state_at("noh_polar", [f"grid.n=[{n}]", f"grid.r_max={n / 400}"])
        dt = cut.cfg.time.dt
        programs[f"noh_polar n={n}"] = _timed(cut.solver, cut.params, state, dt)
        programs[f"noh_polar n={n}, no repair"] = _timed(_without_repair(cut.solver), cut.params, state, dt)
    levels, problem = _state_at("noh_paper_cold", [])
    dt = problem.cfg.time.dt
    programs["noh_paper_cold coarse step"] = _timed(problem.solver, problem.params, levels, dt)
    programs["noh_paper_cold coarse level alone"] = _timed(problem.solver.coarse, problem.params, levels.coarse, dt)
    best = dict.fromkeys(programs, float("inf"))
    for _ in range(args.rounds):
        for name, call in programs.items():
            tic = time.perf_counter()
            call()
            best[name] = min(best[name], time.perf_counter() - tic)
    ms = {k: v * 1e3 for k, v in best.items()}
    counts = np.asarray(RADIAL_COUNTS, float)
    slope, intercept = np.polyfit(counts, [ms[f"noh_polar n={n}, no repair"] for n in RADIAL_COUNTS], 1)
    ratio = problem.solver.ratio
    rows_fine = problem.solver.count * ratio
    sub = (ms["noh_paper_cold coarse step"] - ms["noh_paper_cold coarse level alone"]) / ratio
    rows = [{"program": k, "ms": v} for k, v in ms.items()]
    rows.append(
        {
            "fit": "uniform step ms, no repair = intercept + slope * radial count",
            "intercept_ms": float(intercept),
            "slope_ms_per_row": float(slope),
            "fine_rows": rows_fine,
            "fine_substep_and_exchange_ms": sub,
            "fit_at_fine_rows_ms": float(intercept + slope * rows_fine),
            "coarse_step_over_ratio_uniform_steps": ms["noh_paper_cold coarse step"] / (ratio * ms["noh_polar n=400"]),
            "cell_count_floor": (ratio * rows_fine + problem.solver.n) / (ratio * 400),
        }
    )
    for row in rows:
        print(row)
    write_rows("window_step_cost", rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
