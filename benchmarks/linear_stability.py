"""Linear stability of one step at a uniform flow: the spectral radius of the step's Jacobian.

A periodic 1D grid of n cells holds rho = 1, p = 1 / gamma (sound speed c = 1) and velocity U; the acoustic Courant
number is sigma = c dt / h and the particles move lambda = U dt / h cells a step. The Jacobian of
`LevelSolver.step` at that state (jax.jacfwd, float64) is the von Neumann amplification matrix of all modes at once;
its largest eigenvalue modulus above 1 is the growth of a small perturbation per step.

Measured (n = 64, plain M'4): at lambda = 0 and lambda >= sigma / 2 the radius is 1 (the conserved mean), but in
between it is above 1: 1.0166 at sigma = 0.2, lambda = 0.05, and 1.05 at sigma = 0.4, lambda = 0.1, for RK2 and RK4
alike; the positive remeshers linearise to M'4 there (their limiters are inactive on smooth states). The growing
modes are 2-3 cells long (k h = 2.4-3.0); M'4 remeshing alone damps them. This is the amplification seen in Sod's
rarefaction fan at N = 3200 (README, "Precision and devices").

Run: python benchmarks/linear_stability.py [--kernel mp4] [--rk rk2] [--n 64]. Writes
benchmarks/results/linear_stability-<kernel>-<rk>-<date>.json and a PNG map.
"""

import argparse
import datetime
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

from matplotlib.figure import Figure  # noqa: E402

from pgamr_jax import load_config  # noqa: E402
from pgamr_jax.runner import build  # noqa: E402
from pgamr_jax.state import State  # noqa: E402

SIGMAS = (0.1, 0.2, 0.4, 0.8)
LAMBDA_OVER_SIGMA = (0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0, 1.25)
"""lambda / sigma = U / c: the Mach number of the uniform flow."""


def spectral_radii(kernel: str, rk: str, n: int, sigma: float, machs) -> list[float]:
    """Largest |eigenvalue| of one step's Jacobian at rho = 1, c = 1, u = Mach, for each Mach number."""
    dt = sigma / n
    cfg = load_config(
        "entropy_wave",
        [f"grid.n=[{n}]", "scene.amplitude=0.0", f"time.dt={dt!r}", "time.t_end=1.0"]
        + [f'numerics.kernel="{kernel}"', f'numerics.rk="{rk}"'],
    )
    problem = build(cfg)
    params, solver = problem.params, problem.solver
    gamma = float(cfg.physics.gamma)

    @jax.jit
    def jacobian(v):
        def step(v):
            state = State(v[:n], v[n : 2 * n][None], v[2 * n :])
            new, _ = solver.step(params, state, 0.0, dt)
            return jnp.concatenate([new.rho, new.mom[0], new.ener])

        return jax.jacfwd(step)(v)

    out = []
    for mach in machs:
        rho = jnp.ones(n)
        state = State.from_primitives(params, rho, jnp.full((1, n), mach), rho / gamma)
        v = jnp.concatenate([state.rho, state.mom[0], state.ener])
        out.append(float(np.max(np.abs(np.linalg.eigvals(np.asarray(jacobian(v)))))))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--kernel", default="mp4")
    ap.add_argument("--rk", default="rk2")
    ap.add_argument("--n", type=int, default=64)
    args = ap.parse_args()
    rows = []
    for sigma in SIGMAS:
        radii = spectral_radii(args.kernel, args.rk, args.n, sigma, LAMBDA_OVER_SIGMA)
        rows.append({"sigma": sigma, "lambda": [m * sigma for m in LAMBDA_OVER_SIGMA], "radius": radii})
        pairs = zip(LAMBDA_OVER_SIGMA, radii, strict=True)
        print(f"sigma {sigma}: " + " ".join(f"{m * sigma:.3f}:{r:.5f}" for m, r in pairs))
    out = Path("benchmarks/results")
    out.mkdir(parents=True, exist_ok=True)
    stem = f"linear_stability-{args.kernel}-{args.rk}-{datetime.date.today().isoformat()}"
    result = {"kernel": args.kernel, "rk": args.rk, "n": args.n, "mach": list(LAMBDA_OVER_SIGMA), "rows": rows}
    (out / f"{stem}.json").write_text(json.dumps(result, indent=1) + "\n")
    fig = Figure(figsize=(7, 4))
    ax = fig.subplots()
    for row in rows:
        ax.plot(LAMBDA_OVER_SIGMA, np.asarray(row["radius"]) - 1.0, "o-", label=f"sigma = {row['sigma']}")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel("Mach number U / c = lambda / sigma")
    ax.set_ylabel("spectral radius of one step - 1")
    ax.set_title(f"{args.kernel}, {args.rk}: growth per step at a uniform flow (n = {args.n})")
    ax.legend()
    fig.savefig(out / f"{stem}.png", dpi=110, bbox_inches="tight")
    print(f"wrote {out / stem}.json and .png")


if __name__ == "__main__":
    main()
