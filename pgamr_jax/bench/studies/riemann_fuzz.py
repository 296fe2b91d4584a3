"""Random Riemann fuzz: seeded problems (`exact.random_riemann`) run with a positivity-preserving limiter.

Run: python -m pgamr_jax.bench.studies.riemann_fuzz [--count 300] [--seed 2026] [--n 100] [--limiter positive].
Each problem is the `riemann` scene on [0, 1] (x0 = 1/2, outflow) at N cells, CFL 0.4, run until its fastest wave
has travelled `REACH` (so no wave meets a boundary), and records its status, min rho, min p, and L1(rho) against
the exact solution at the time reached, divided by the jump |rho_L - rho_R| and by the exact solution's density
range. Writes benchmarks/results/riemann_fuzz-<date>.json with every case and the worst ones.

One compile for all problems: the states and gamma are data (the initial arrays and the traced `Params`), and so
is the stopping time (`driver.advance`'s `until_t`), while the config's `t_end` is a common bound that no
run reaches. A run therefore stops at its first step past its target time, not on it, and is compared with the
exact solution at that time.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import time

import jax
import jax.numpy as jnp
import numpy as np

from pgamr_jax.config import load_config
from pgamr_jax.driver import Carry, advance_jit, failure_message
from pgamr_jax.exact.random_riemann import RandomRiemann, random_riemann, wave_extent
from pgamr_jax.metrics import l1

REACH = 0.4
"""How far (domain lengths) the fastest wave travels: from x0 = 1/2 it stays 0.1 inside the boundaries."""
T_BOUND = 1.0e3
"""The config's t_end: static, the same for every problem, never reached (each run stops at its own target)."""
STEP_CAP = 100_000


def _state(s) -> str:
    return f"{{rho={s.rho!r}, u={s.u!r}, p={s.p!r}}}"


def config_for(case: RandomRiemann, n: int = 100, limiter: str = "positive", cfl: float = 0.4):
    """The Sod preset with the drawn states and gamma, N cells and the limiter; t_end is the common bound."""
    return load_config(
        "sod",
        [
            f"scene.left={_state(case.left)}",
            f"scene.right={_state(case.right)}",
            f"physics.gamma={case.gamma!r}",
            f"grid.n=[{n}]",
            f'numerics.limiter="{limiter}"',
            f"time.t_end={T_BOUND!r}",
            f"time.cfl={cfl!r}",
        ],
    )


def target_time(case: RandomRiemann) -> float:
    """The time at which the fastest wave has travelled REACH."""
    slow, fast = wave_extent(case.left, case.right, case.gamma)
    return REACH / max(-slow, fast)


def run_case(case: RandomRiemann, n: int = 100, limiter: str = "positive") -> dict:
    """Run one problem to its target time; status, extremes and L1(rho) against the exact solution."""
    from pgamr_jax.runner import build

    problem = build(config_for(case, n, limiter))
    dtype = problem.initial.rho.dtype
    t_target = target_time(case)
    carry = advance_jit(
        problem.solver,
        problem.params,
        Carry.start(problem.initial),
        problem.time,
        STEP_CAP,
        jnp.asarray(t_target, dtype),
    )
    state = carry.state
    rho = np.asarray(state.rho)
    p = np.asarray(state.pressure(problem.params))
    t = float(carry.t)
    failure = failure_message(carry.status, problem.geometry.shape)
    finished = failure is None and t >= t_target
    out = {
        "left": dataclasses.asdict(case.left),
        "right": dataclasses.asdict(case.right),
        "gamma": case.gamma,
        "t_target": t_target,
        "t": t,
        "steps": int(carry.step),
        "retries": int(carry.retries),
        "status": "ok" if finished else (failure or f"stopped at t = {t:.6g} after {int(carry.step)} steps"),
        "rho_min": float(rho.min()),
        "p_min": float(p.min()),
    }
    rho_ex = problem.scene.exact(problem.geometry, t, case.gamma)[0]
    err = l1(rho, rho_ex, np.asarray(problem.geometry.volumes(0)))
    out["l1_rho"] = err
    out["l1_over_jump"] = err / abs(case.left.rho - case.right.rho)
    out["l1_over_range"] = err / float(rho_ex.max() - rho_ex.min())
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--count", type=int, default=300)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--n", type=int, default=100)
    ap.add_argument("--limiter", default="positive")
    ap.add_argument("--out", default=None, help="results file (default benchmarks/results/riemann_fuzz-<date>.json)")
    args = ap.parse_args()
    jax.config.update("jax_enable_x64", True)
    from pgamr_jax.bench.studies import RESULTS

    out = args.out or RESULTS / f"riemann_fuzz-{datetime.date.today().isoformat()}.json"
    cases = random_riemann(args.seed, args.count)
    tic = time.perf_counter()
    records = []
    for k, case in enumerate(cases):
        rec = {"index": k, **run_case(case, args.n, args.limiter)}
        records.append(rec)
        print(
            json.dumps({key: rec[key] for key in ("index", "status", "rho_min", "p_min", "l1_over_jump")}), flush=True
        )
    ok = [r for r in records if r["status"] == "ok"]
    summary = {
        "seed": args.seed,
        "count": args.count,
        "n": args.n,
        "limiter": args.limiter,
        "reach": REACH,
        "device": jax.devices()[0].device_kind,
        "wall_s": time.perf_counter() - tic,
        "finished": len(ok),
        "all_positive": all(r["rho_min"] > 0 and r["p_min"] >= 0 for r in records),
        "rho_min": min(r["rho_min"] for r in records),
        "p_min": min(r["p_min"] for r in records),
        "worst_l1_over_jump": max(records, key=lambda r: r["l1_over_jump"]),
        "worst_l1_over_range": max(records, key=lambda r: r["l1_over_range"]),
        "failures": [r for r in records if r["status"] != "ok"],
        "cases": records,
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    with open(out, "w") as f:
        json.dump(summary, f, indent=1)
    print(json.dumps({k: v for k, v in summary.items() if k not in ("cases",)}, indent=1))


if __name__ == "__main__":
    main()
