"""Linear stability of one step at a uniform flow: the spectral radius of the step's Jacobian over (sigma, Mach).

See `pgamr_jax.bench.stability` for the set-up (periodic 1D grid, rho = 1, c = 1, velocity U = Mach, sigma = c dt /
h, lambda = U dt / h). What the maps showed, without and with the hyperviscosity, is in docs/design-decisions.md
("An acoustic hyperviscosity against the slow-flow instability of remeshing").

Run: python -m pgamr_jax.bench.studies.linear_stability [--kernel mp4] [--limiter none] [--rk rk2] [--n 64] [--c4 0.1].
Writes benchmarks/results/linear_stability-<kernel>-<rk>-c4_<c4>-<date>.json and a PNG map.
"""

import argparse
import datetime
import json

import jax
import numpy as np

jax.config.update("jax_enable_x64", True)

from matplotlib.figure import Figure  # noqa: E402

from pgamr_jax.bench.stability import spectral_radii  # noqa: E402
from pgamr_jax.bench.studies import RESULTS  # noqa: E402
from pgamr_jax.config import HYPERVISCOSITY  # noqa: E402

SIGMAS = (0.1, 0.2, 0.4, 0.8)
LAMBDA_OVER_SIGMA = (0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0, 1.25)
"""lambda / sigma = U / c: the Mach number of the uniform flow."""


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--kernel", default="mp4")
    ap.add_argument("--limiter", default="none")
    ap.add_argument("--rk", default="rk2")
    ap.add_argument("--n", type=int, default=64)
    ap.add_argument("--c4", type=float, default=HYPERVISCOSITY)
    args = ap.parse_args()
    overrides = [
        f'numerics.kernel="{args.kernel}"',
        f'numerics.limiter="{args.limiter}"',
        f'numerics.rk="{args.rk}"',
        f"viscosity.c_4={args.c4!r}",
    ]
    rows = []
    for sigma in SIGMAS:
        radii = spectral_radii(sigma, LAMBDA_OVER_SIGMA, args.n, overrides)
        rows.append({"sigma": sigma, "lambda": [m * sigma for m in LAMBDA_OVER_SIGMA], "radius": radii})
        pairs = zip(LAMBDA_OVER_SIGMA, radii, strict=True)
        print(f"sigma {sigma}: " + " ".join(f"{m * sigma:.3f}:{r:.5f}" for m, r in pairs))
    out = RESULTS
    out.mkdir(parents=True, exist_ok=True)
    stem = f"linear_stability-{args.kernel}-{args.rk}-c4_{args.c4:g}-{datetime.date.today().isoformat()}"
    result = {
        "kernel": args.kernel,
        "rk": args.rk,
        "n": args.n,
        "c_4": args.c4,
        "mach": list(LAMBDA_OVER_SIGMA),
        "rows": rows,
    }
    (out / f"{stem}.json").write_text(json.dumps(result, indent=1) + "\n")
    fig = Figure(figsize=(7, 4))
    ax = fig.subplots()
    for row in rows:
        ax.plot(LAMBDA_OVER_SIGMA, np.asarray(row["radius"]) - 1.0, "o-", label=f"sigma = {row['sigma']}")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel("Mach number U / c = lambda / sigma")
    ax.set_ylabel("spectral radius of one step - 1")
    ax.set_title(f"{args.kernel}, {args.rk}, c_4 = {args.c4:g}: growth per step at a uniform flow (n = {args.n})")
    ax.legend()
    fig.savefig(out / f"{stem}.png", dpi=110, bbox_inches="tight")
    print(f"wrote {out / stem}.json and .png")


if __name__ == "__main__":
    main()
