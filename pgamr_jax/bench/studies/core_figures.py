"""Figures for the single-level core (issue 2): errors, orders, conservation, symmetry, failures, throughput.

Run: python -m pgamr_jax.bench.studies.core_figures [--quick]. Writes benchmarks/results/core_figures-<date>.json and
prints a table. Not a test: it measures, the tests assert.
"""

import argparse
import datetime
import json
import platform
import sys

import jax
import numpy as np

jax.config.update("jax_enable_x64", True)

from pgamr_jax import load_config, run  # noqa: E402
from pgamr_jax.bench.studies import RESULTS  # noqa: E402
from pgamr_jax.metrics import convergence_order, diagonal_asymmetry  # noqa: E402


def _run(preset, *overrides):
    cfg = load_config(preset, list(overrides))
    return run(cfg)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    out: dict = {
        "machine": platform.node(),
        "date": datetime.datetime.now().isoformat(timespec="seconds"),
        "device": jax.devices()[0].device_kind,
        "jax": jax.__version__,
    }

    for limiter in ("none", "positive", "bounded"):
        errs = {}
        for n in (100, 200, 400, 800):
            r = _run("sod", f"grid.n=[{n}]", f'numerics.limiter="{limiter}"')
            errs[n] = r.errors()["l1_rho"]
        out[f"sod_l1_rho_{limiter}"] = errs
        print(f"sod L1(rho) {limiter}: " + ", ".join(f"N={n}: {e:.3e}" for n, e in errs.items()), flush=True)

    for rk in ("rk2", "rk4"):
        ns = [64, 128, 256, 512]
        e = [_run("entropy_wave", f"grid.n=[{n}]", f'numerics.rk="{rk}"').errors()["l1_rho"] for n in ns]
        out[f"entropy_wave_{rk}"] = {"n": ns, "l1_rho": e, "order": convergence_order(np.array(ns), np.array(e))}
        print(f"entropy_wave {rk}: order {out[f'entropy_wave_{rk}']['order']:.3f} ({e})", flush=True)

    ns = [32, 64, 128]
    e = [_run("isentropic_vortex", f"grid.n=[{n},{n}]").errors()["l1_rho"] for n in ns]
    out["isentropic_vortex"] = {"n": ns, "l1_rho": e, "order": convergence_order(np.array(ns), np.array(e))}
    print(f"isentropic_vortex: order {out['isentropic_vortex']['order']:.3f} ({e})", flush=True)

    for name in ("lax", "123", "leblanc", "toro3", "toro4", "toro5"):
        for limiter in ("none", "bounded"):
            r = _run(name, f'numerics.limiter="{limiter}"')
            rho = np.asarray(r.state.rho)
            entry = {
                "failure": r.failure,
                "t": r.time,
                "steps": r.steps,
                "rho_min": float(rho.min()),
                "rho_max": float(rho.max()),
                "errors": r.errors() if r.failure is None else {},
            }
            out[f"{name}_{limiter}"] = entry
            print(
                f"{name} {limiter}: {r.failure or 'ok'}; L1 {entry['errors'].get('l1_rho')}; "
                f"rho in [{entry['rho_min']:.4g}, {entry['rho_max']:.4g}]",
                flush=True,
            )

    for n, limiter, cq, cl in ((64, "none", 2.0, 2.0), (200, "none", 2.0, 2.0), (128, "bounded", 1.0, 0.5)):
        r = _run(
            "riemann2d",
            f"grid.n=[{n},{n}]",
            f'numerics.limiter="{limiter}"',
            f"viscosity.c_q={cq}",
            f"viscosity.c_l={cl}",
        )
        out[f"riemann2d_{n}_{limiter}"] = {
            "failure": r.failure,
            "t": r.time,
            "asymmetry": diagonal_asymmetry(np.asarray(r.state.rho)),
        }
        print(
            f"riemann2d {n}^2 {limiter} c_q={cq} c_l={cl}: {r.failure or 'ok'}, t = {r.time:.4g}, "
            f"asymmetry {out[f'riemann2d_{n}_{limiter}']['asymmetry']:.3e}",
            flush=True,
        )

    sizes = (256,) if args.quick else (256, 1024)
    for n in sizes:
        steps = 40 if n == 1024 else 100
        r = _run("isentropic_vortex", f"grid.n=[{n},{n}]", f"time.t_end={steps * 0.005}", "time.dt=0.005")
        out[f"throughput_{n}"] = {
            "cell_updates_per_s": r.cell_updates_per_s(),
            "wall_s": r.timings.wall_s,
            "compile_s": r.timings.compile_s,
            "steps": r.steps,
        }
        print(
            f"throughput {n}^2: {r.cell_updates_per_s():.3e} cell updates/s, compile {r.timings.compile_s:.2f} s",
            flush=True,
        )

    res = RESULTS
    res.mkdir(exist_ok=True)
    path = res / f"core_figures-{datetime.date.today().isoformat()}.json"
    path.write_text(json.dumps(out, indent=2, default=float) + "\n")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
