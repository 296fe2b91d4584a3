"""The budget of a two-level run: the composite solution's change of mass, momentum and energy against the coarse
level's boundary budget, step by step (with the flux correction, `--reflux`, they are equal to round-off).

    python -m pgamr_jax.bench.studies.conservation [PRESET] [--set KEY=VALUE ...] [--reflux]
        ->   benchmarks/results/conservation-<preset>-<date>.json

A fixed-dt preset with a `[refinement]` table (default `noh_paper`). The boundary budget of a step is the change of
the coarse level's totals over its own step (each level conserves on its own: what it gains crosses the domain's
boundary); the composite totals sum the coarse cells outside the restricted set and the fine cells inside it.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from pgamr_jax.bench.studies import RESULTS  # noqa: E402
from pgamr_jax.config import load_config  # noqa: E402
from pgamr_jax.hierarchy import Levels, TwoLevel  # noqa: E402
from pgamr_jax.runner import build  # noqa: E402


def _totals(geo, state, mask=None) -> np.ndarray:
    vol = np.asarray(geo.volumes(0))
    ext = np.concatenate([np.asarray(state.rho)[None], np.asarray(state.mom), np.asarray(state.ener)[None]]) * vol
    return ext.sum(axis=tuple(range(1, ext.ndim))) if mask is None else ext[:, np.asarray(mask)].sum(axis=1)


def composite(two: TwoLevel, levels: Levels) -> np.ndarray:
    """Mass, momentum components and energy of the composite solution."""
    return _totals(two.coarse.geometry, levels.coarse, two.coarse_owned) + _totals(
        two.fine.geometry, levels.fine, two.fine_owned
    )


def budget(preset: str, sets: list[str], reflux: bool = False) -> dict:
    cfg = load_config(preset, sets)
    problem = build(cfg)
    two, params = problem.solver, problem.params
    two = dataclasses.replace(two, conservative=reflux)
    dt = float(cfg.time.dt)
    n = round(cfg.time.t_end / dt)
    step = jax.jit(lambda lv, t: two.step(params, lv, t, dt)[0])
    coarse_step = jax.jit(lambda c, t: two.coarse.step(params, c, t, dt)[0])
    levels = problem.initial
    start = composite(two, levels)
    boundary = np.zeros_like(start)
    for k in range(n):
        t = k * dt
        boundary += _totals(two.coarse.geometry, coarse_step(levels.coarse, t)) - _totals(
            two.coarse.geometry, levels.coarse
        )
        levels = step(levels, t)
    change = composite(two, levels) - start
    scale = np.abs(start).max()
    return {
        "preset": preset,
        "sets": sets,
        "reflux": reflux,
        "steps": n,
        "start": start.tolist(),
        "change": change.tolist(),
        "boundary_budget": boundary.tolist(),
        "mismatch_relative_to_largest_total": (np.abs(change - boundary) / scale).tolist(),
        "mass_mismatch_relative_to_mass_change": float(abs(change[0] - boundary[0]) / abs(boundary[0])),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("preset", nargs="?", default="noh_paper")
    ap.add_argument("--set", action="append", default=[], dest="sets")
    ap.add_argument("--reflux", action="store_true", help="apply the flux correction (TwoLevel.conservative)")
    args = ap.parse_args()
    out = budget(args.preset, args.sets, args.reflux)
    print(json.dumps(out, indent=1))
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / f"conservation-{args.preset}-{datetime.date.today()}.json"
    path.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
