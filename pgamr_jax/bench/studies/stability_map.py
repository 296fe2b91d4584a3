"""Stability map: which (CFL, c_q) let sod, lax and noh_radial run to t_end, and where the others fail.

Run: python -m pgamr_jax.bench.studies.stability_map [--kernel mp4] [--limiter none] [--quick]. Writes
benchmarks/results/stability-<kernel>-<date>.json and a PNG heat map (green: ran to t_end; red, labelled with the step:
went unphysical). Uses the cfl control for every scene (noh_radial's preset has a fixed dt; here dt = cfl * acoustic
limit).
"""

import argparse
import datetime
import json

import jax
import numpy as np

jax.config.update("jax_enable_x64", True)

from matplotlib.figure import Figure  # noqa: E402

from pgamr_jax import load_config  # noqa: E402
from pgamr_jax.bench.studies import RESULTS  # noqa: E402
from pgamr_jax.runner import run  # noqa: E402

SCENES = ("sod", "lax", "noh_radial")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--kernel", default="mp4")
    ap.add_argument("--limiter", default="none")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    cfls = [0.1, 0.3, 0.5, 0.7, 0.9] if args.quick else [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]
    cqs = [0.25, 1.0, 4.0] if args.quick else [0.0, 0.25, 0.5, 1.0, 2.0, 4.0]
    results = {}
    for scene in SCENES:
        grid = np.zeros((len(cqs), len(cfls)), dtype=int)  # 0: ran; k > 0: failed at step k
        for j, cfl in enumerate(cfls):
            for i, cq in enumerate(cqs):
                cfg = load_config(
                    scene,
                    [
                        f"time.cfl={cfl}",
                        f"viscosity.c_q={cq}",
                        f'numerics.kernel="{args.kernel}"',
                        f'numerics.limiter="{args.limiter}"',
                    ],
                )
                r = run(cfg)
                grid[i, j] = 0 if r.failure is None else int(r.carry.status.step)
                print(f"{scene} cfl={cfl} c_q={cq}: {r.failure or 'ok'}", flush=True)
        results[scene] = {
            "cfl": cfls,
            "c_q": cqs,
            "failed_at_step": grid.tolist(),
            "stable_cfl": [c for j, c in enumerate(cfls) if np.all(grid[:, j] == 0)],
        }
    out = RESULTS
    out.mkdir(exist_ok=True)
    stem = f"stability-{args.kernel}-{datetime.date.today().isoformat()}"
    (out / f"{stem}.json").write_text(json.dumps(results, indent=1) + "\n")
    fig = Figure(figsize=(4.2 * len(SCENES), 3.6))
    for k, scene in enumerate(SCENES):
        ax = fig.add_subplot(1, len(SCENES), k + 1)
        grid = np.asarray(results[scene]["failed_at_step"])
        ax.imshow(grid == 0, origin="lower", cmap="RdYlGn", vmin=0, vmax=1, aspect="auto")
        for (i, j), v in np.ndenumerate(grid):
            ax.text(j, i, "ok" if v == 0 else str(v), ha="center", va="center", fontsize=7)
        ax.set_xticks(range(len(cfls)), [str(c) for c in cfls])
        ax.set_yticks(range(len(cqs)), [str(c) for c in cqs])
        ax.set_xlabel("CFL")
        ax.set_ylabel("c_q")
        ax.set_title(f"{scene} ({args.kernel})")
    fig.tight_layout()
    fig.savefig(out / f"{stem}.png", dpi=110)
    print(f"wrote {out / stem}.json and .png")


if __name__ == "__main__":
    main()
