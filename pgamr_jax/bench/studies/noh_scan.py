"""Scan of artificial viscosity (c_q, c_l) and Noh heat flux (g1, g2) on noh_radial (k = 2, dr = 1/400, t = 0.6).

Run: python -m pgamr_jax.bench.studies.noh_scan. One compiled program serves the whole scan (the coefficients are
traced). Writes benchmarks/results/noh_scan-<date>.json and prints the best five by relative L1. The noh presets'
coefficients come from this scan.
"""

import datetime
import itertools
import json

import jax

jax.config.update("jax_enable_x64", True)

from pgamr_jax import load_config  # noqa: E402
from pgamr_jax.bench.studies import RESULTS  # noqa: E402
from pgamr_jax.driver import Carry, advance_jit  # noqa: E402
from pgamr_jax.physics import Params  # noqa: E402
from pgamr_jax.runner import Result, RunTimings, build  # noqa: E402


def main() -> None:
    problem = build(load_config("noh_radial"))
    tc, solver = problem.time, problem.solver
    rows = []
    for c_q, c_l, g1, g2 in itertools.product([0.5, 1.0, 1.5], [0.0, 0.1], [0.0, 0.5, 1.0, 2.0], [0.0, 1.0, 2.0]):
        params = Params.make(problem.cfg.physics.gamma, c_q, c_l, g1, g2)
        carry = advance_jit(solver, params, Carry.start(problem.initial), tc)
        result = Result(problem, carry, RunTimings(0.0, 0.0), None if bool(carry.status.ok) else "failed")
        err = result.errors() if result.failure is None else {}
        rows.append({"c_q": c_q, "c_l": c_l, "g1": g1, "g2": g2, "ok": result.failure is None, **err})
        print(rows[-1], flush=True)
    good = sorted((r for r in rows if r["ok"]), key=lambda r: r["rel_l1_rho"])
    print("best:", *good[:5], sep="\n  ")
    out = RESULTS / f"noh_scan-{datetime.date.today().isoformat()}.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(rows, indent=1) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
