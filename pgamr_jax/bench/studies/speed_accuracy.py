"""Speed against accuracy: density L1 error and steady run time over resolutions and remeshing kernels.

    python -m pgamr_jax.bench.studies.speed_accuracy [--quick]

Sod and Lax (1D, cfl 0.4, RK2) at N = 100, 200, 400, 800 with `mp4`, `mp4_positive` and `mp4_limited`, and the
cylindrical Noh implosion on radial1d (the noh_radial numerics) at N = 100, 200, 400 with RK2 and RK4. Each run
records its L1 error against the exact solution (Noh: the relative L1 over r < 0.8), the steady wall time (compile
excluded; the least of --repeats runs, since this machine is shared), the compile time and the cell updates per
second. `notebooks/speed_vs_accuracy.ipynb` draws the Pareto
fronts. Writes benchmarks/results/speed_accuracy-DATE.json.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform

import jax

from pgamr_jax import load_config, run, set_precision
from pgamr_jax.bench.studies import RESULTS  # noqa: E402

SWEEPS = {
    "sod": (
        "l1_rho",
        [100, 200, 400, 800],
        [["numerics.limiter=none"], ["numerics.limiter=positive"], ["numerics.limiter=bounded"]],
    ),
    "lax": (
        "l1_rho",
        [100, 200, 400, 800],
        [["numerics.limiter=none"], ["numerics.limiter=positive"], ["numerics.limiter=bounded"]],
    ),
    "noh_radial": ("rel_l1_rho", [100, 200, 400], [["numerics.rk=rk2"], ["numerics.rk=rk4"]]),
}
"""preset -> (error metric, resolutions, variants)."""


def one(preset: str, metric: str, n: int, variant: list[str], repeats: int) -> dict:
    """One configuration: the error of its run and the least steady wall time over `repeats` runs."""
    overrides = [f"grid.n=[{n}]", *variant]
    if preset == "noh_radial":  # dt scaled with dr from the preset's dt = 5e-4 at dr = 1/400
        overrides.append(f"time.dt={5e-4 * 400 / n}")
    cfg = load_config(preset, overrides)
    set_precision(cfg)
    runs = [run(cfg) for _ in range(repeats)]
    r = min(runs, key=lambda x: x.timings.wall_s)
    return {
        "n": n,
        "variant": " ".join(v.split("=")[1] for v in variant),
        "ok": r.failure is None,
        "failure": r.failure,
        "error": r.errors().get(metric) if r.failure is None else None,
        "steps": r.steps,
        "wall_s": r.timings.wall_s,
        "wall_s_all": [x.timings.wall_s for x in runs],
        "compile_s": r.timings.compile_s,
        "cell_updates_per_s": r.cell_updates_per_s(),
    }


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the two smallest resolutions only")
    ap.add_argument("--repeats", type=int, default=2, help="runs per configuration; the least wall time is kept")
    args = ap.parse_args(argv)
    one("sod", "l1_rho", 100, [], 1)  # warm-up: the first run of a process pays one-time start-up costs
    out = {
        "date": datetime.date.today().isoformat(),
        "machine": platform.node(),
        "processor": platform.processor(),
        "cpu_count": os.cpu_count(),
        "load_average_start": os.getloadavg(),
        "device": jax.devices()[0].device_kind,
        "jax": jax.__version__,
        "quick": args.quick,
        "repeats": args.repeats,
        "runs": {},
    }
    for preset, (metric, sizes, variants) in SWEEPS.items():
        rows = []
        for variant in variants:
            for n in sizes[:2] if args.quick else sizes:
                row = one(preset, metric, n, variant, args.repeats)
                print(preset, row["variant"], n, row["error"], f"{row['wall_s']:.3g} s", flush=True)
                rows.append(row)
        out["runs"][preset] = {"metric": metric, "rows": rows}
    out["load_average_end"] = os.getloadavg()
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / f"speed_accuracy-{out['date']}.json"
    path.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
