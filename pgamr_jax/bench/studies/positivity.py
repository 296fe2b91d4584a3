"""Where methods fail: the positivity-preserving options on 123, LeBlanc, Toro 3-5, Lax, Sod, Sedov, entropy wave.

Run: python -m pgamr_jax.bench.studies.positivity [--limiters bounded,bounded_mapped] [--skip-2d] [--n2d 200]. For each
limiter (kernel mp4): every 1D case at N = 400 (t_end of its preset; 123 at t = 0.15) with status, min rho, min p,
L1(rho) and steps (Lax's rho_min / rho_max are its contact extremes); Sod with plain M'4 as the baseline; the three
radial Sedov presets and (unless --skip-2d) sedov_2d at n2d^2 (about an hour on 2 busy CPU cores); the entropy wave's
fitted order over N = 64..512. Appends one JSON line per case to benchmarks/results/positivity-<date>.jsonl as it goes.
"""

import argparse
import datetime
import json
import time

import jax
import numpy as np

jax.config.update("jax_enable_x64", True)

from pgamr_jax import load_config  # noqa: E402
from pgamr_jax.bench.studies import RESULTS  # noqa: E402
from pgamr_jax.metrics import convergence_order  # noqa: E402
from pgamr_jax.runner import run  # noqa: E402

RIEMANN = {"123": ["time.t_end=0.15"], "leblanc": [], "toro3": [], "toro4": [], "toro5": [], "lax": [], "sod": []}
SEDOV = ("sedov_planar", "sedov_cylindrical", "sedov_spherical")


OUT = RESULTS / f"positivity-{datetime.date.today().isoformat()}.jsonl"


def record(entry: dict) -> dict:
    OUT.parent.mkdir(exist_ok=True)
    with OUT.open("a") as f:
        f.write(json.dumps(entry) + "\n")
    print(json.dumps({k: v for k, v in entry.items() if k != "overrides"}), flush=True)
    return entry


def case(preset: str, limiter: str, extra: list[str]) -> dict:
    cfg = load_config(preset, ['numerics.kernel="mp4"', f'numerics.limiter="{limiter}"', *extra])
    tic = time.perf_counter()
    r = run(cfg)
    rho = np.asarray(r.state.rho)
    p = np.asarray(r.state.pressure(r.problem.params))
    out = {
        "preset": preset,
        "limiter": limiter,
        "overrides": extra,
        "cells": int(rho.size),
        "status": "ok" if r.failure is None else r.failure,
        "t": r.time,
        "t_end": cfg.time.t_end,
        "steps": r.steps,
        "rho_min": float(rho.min()),
        "rho_max": float(rho.max()),
        "p_min": float(p.min()),
        "wall_s": time.perf_counter() - tic,
    }
    out.update(r.errors() if r.failure is None else {})
    return record(out)


def entropy_order(limiter: str) -> dict:
    ns = (64, 128, 256, 512)
    errs = []
    for n in ns:
        cfg = load_config("entropy_wave", [f'numerics.limiter="{limiter}"', f"grid.n=[{n}]"])
        errs.append(run(cfg).errors()["l1_rho"])
    order = convergence_order(np.asarray(ns), np.asarray(errs))
    return record({"preset": "entropy_wave", "limiter": limiter, "n": list(ns), "l1_rho": errs, "order": order})


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--limiters", default="bounded,bounded_mapped")
    ap.add_argument("--skip-2d", action="store_true")
    ap.add_argument("--n2d", type=int, default=200)
    args = ap.parse_args()
    record({"device": jax.devices()[0].device_kind})
    case("sod", "none", [])
    for limiter in args.limiters.split(","):
        for name, extra in RIEMANN.items():
            case(name, limiter, extra)
        for name in SEDOV:
            case(name, limiter, [])
        entropy_order(limiter)
        if not args.skip_2d:
            case("sedov_2d", limiter, [f"grid.n=[{args.n2d}, {args.n2d}]"])
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
