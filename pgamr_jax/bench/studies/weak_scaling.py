"""Weak scaling of a decomposed level: cell updates per second per device at 1, 2, 4 devices, same cells per device.

    python -m pgamr_jax.bench.studies.weak_scaling [--devices 1 2 4] [--steps 40] [--quick]

Without a GPU (or several) the devices are virtual CPU devices (XLA_FLAGS=--xla_force_host_platform_device_count, set
here before jax starts its backends, which importing jax does not do) that share this machine's cores: the figure then
measures the overhead of the decomposition (halo exchange, reductions, the slab program), not a speed-up. The same
command on a node with several GPUs measures the real thing. Cases: cartesian2d (isentropic vortex, 64 x 256 cells per
device on the same box, plain M'4) and polar2d (cold Noh, 100 rings x 60 angles per device, the noh_polar numerics).
Each case also runs unsplit on one device (`parallel.devices = 1`: no shard_map) and as one slab under shard_map, to
separate the wrapper's cost.
Writes benchmarks/results/weak_scaling-DATE.json and .png.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform

if "--xla_force_host_platform_device_count" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=4").strip()

import jax  # noqa: E402
import numpy as np  # noqa: E402

from pgamr_jax import load_config, run, set_precision  # noqa: E402
from pgamr_jax.bench.studies import RESULTS  # noqa: E402
from pgamr_jax.driver import simulate  # noqa: E402
from pgamr_jax.runner import build  # noqa: E402
from pgamr_jax.sharding import decompose, decompose_two  # noqa: E402
from pgamr_jax.step import LevelSolver  # noqa: E402

CASES = {
    "cartesian2d": ("isentropic_vortex", lambda k: [f"grid.n=[{64 * k}, 256]"], 0.01),
    "polar2d": ("noh_polar", lambda k: [f"grid.n=[{100 * k}]", f"grid.r_max={0.25 * k}"], 0.0005),
    "two_level": ("noh_paper", lambda k: [], 0.004),
}
"""name -> (preset, overrides for k devices (cells per device fixed), dt). `two_level` is the paper's run at its
own size on every device count (strong scaling: its fine level is cut, the coarse level replicated)."""


def measure(preset: str, overrides: list[str], devices: int, steps: int, dt: float, one_slab: bool = False) -> dict:
    cfg = load_config(preset, [*overrides, f"time.dt={dt}", f"time.t_end={steps * dt}", f"parallel.devices={devices}"])
    set_precision(cfg)
    if one_slab:  # the shard_map program on a single device
        problem = build(cfg)
        whole = problem.solver
        sharded = decompose(whole, 1) if isinstance(whole, LevelSolver) else decompose_two(whole, 1)
        carry, timings = simulate(sharded, problem.params, sharded.place(problem.initial), problem.time)
        n_steps, wall, compile_s, ok = int(carry.step), timings.wall_s, timings.compile_s, bool(carry.status.ok)
    else:
        result = run(cfg)
        problem = result.problem
        n_steps, wall, compile_s = result.steps, result.timings.wall_s, result.timings.compile_s
        ok = result.failure is None
    # cell updates per step: every level's cells times its sub-steps
    cells = sum(int(np.prod(lv.geometry.shape)) * n for lv, n in zip(problem.levels, problem.substeps, strict=True))
    rate = cells * n_steps / wall
    return {
        "devices": devices,
        "shard_map": devices > 1 or one_slab,
        "cells": cells,  # cell updates per step: cells times sub-steps, summed over the levels
        "cells_per_device": cells // devices,
        "steps": n_steps,
        "ok": ok,
        "wall_s": wall,
        "compile_s": compile_s,
        "cell_updates_per_s": rate,
        "cell_updates_per_s_per_device": rate / devices,
    }


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--devices", type=int, nargs="+", default=[1, 2, 4])
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--quick", action="store_true", help="10 steps, for a smoke test")
    ap.add_argument("--cases", nargs="+", default=list(CASES))
    ap.add_argument("--merge", action="store_true", help="add the cases to today's results file instead of a new one")
    args = ap.parse_args(argv)
    steps = 10 if args.quick else args.steps
    out = {
        "date": datetime.date.today().isoformat(),
        "machine": platform.node(),
        "processor": platform.processor(),
        "cpu_count": os.cpu_count(),
        "load_average_start": os.getloadavg(),
        "platform": jax.devices()[0].platform,
        "device_kind": jax.devices()[0].device_kind,
        "device_count": len(jax.devices()),
        "virtual_devices": jax.devices()[0].platform == "cpu",
        "jax": jax.__version__,
        "steps": steps,
        "cases": {},
    }
    stem = RESULTS / f"weak_scaling-{out['date']}"
    if args.merge and stem.with_suffix(".json").exists():
        old = json.loads(stem.with_suffix(".json").read_text())
        out["cases"] = old["cases"]
        out["merged_from"] = {k: old.get(k) for k in ("load_average_start", "load_average_end", "steps")}
    for name in args.cases:
        preset, overrides, dt = CASES[name]
        rows = [measure(preset, overrides(1), 1, steps, dt)]
        rows.append(measure(preset, overrides(1), 1, steps, dt, one_slab=True))
        for k in args.devices:
            if k > 1:
                rows.append(measure(preset, overrides(k), k, steps, dt))
        for r in rows:
            print(
                name,
                {
                    k: r[k]
                    for k in ("devices", "shard_map", "cells_per_device", "wall_s", "cell_updates_per_s_per_device")
                },
                flush=True,
            )
        out["cases"][name] = rows
    out["load_average_end"] = os.getloadavg()
    RESULTS.mkdir(exist_ok=True)
    stem.with_suffix(".json").write_text(json.dumps(out, indent=1) + "\n")
    figure(out).savefig(stem.with_suffix(".png"), dpi=120)
    print(f"wrote {stem}.json and .png")


def figure(data: dict):
    """Cell updates per second per device against the device count, one line per case (unsplit run as a star)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.4), layout="constrained")
    ax = fig.subplots()
    for k, (name, rows) in enumerate(data["cases"].items()):
        colour = f"C{k}"
        sharded = [r for r in rows if r["shard_map"]]
        ax.plot(
            [r["devices"] for r in sharded],
            [r["cell_updates_per_s_per_device"] for r in sharded],
            "o-",
            color=colour,
            label=f"{name} (shard_map)",
        )
        plain = [r for r in rows if not r["shard_map"]]
        ax.plot(
            [r["devices"] for r in plain],
            [r["cell_updates_per_s_per_device"] for r in plain],
            "*",
            color=colour,
            ms=12,
            label=f"{name}, one device, no shard_map",
        )
    kind = (
        "virtual CPU devices sharing {} cores".format(data["cpu_count"])
        if data["virtual_devices"]
        else data["device_kind"]
    )
    ax.set_title(f"weak scaling, {kind}")
    ax.set_xlabel("devices")
    ax.set_ylabel("cell updates / s / device")
    ax.set_xticks(sorted({r["devices"] for rows in data["cases"].values() for r in rows}))
    ax.set_ylim(bottom=0)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    return fig


if __name__ == "__main__":
    main()
