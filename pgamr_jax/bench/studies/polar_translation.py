"""Translating free stream on polar2d: how far a uniform state moving across the origin stays uniform.

Run: python -m pgamr_jax.bench.studies.polar_translation. A uniform gas (rho = 1, p = 1) translating at U = 0.1 in x
over a disc of radius 1 (fold at r = 0, outflow at r = 1), 100 steps of dt = 0.08 / n_r, at 20 x 8 .. 160 x 64 rings,
plain M'4 and mp4_positive_polar. Records max |rho - 1| and |u - U| over r < 0.5 after 100 steps, and the change of each
of the first rings after one step. Writes benchmarks/results/polar_translation-<date>.json.

Expected: uniform to round-off on every ring. Without the volume-defect correction
(`pgamr_jax/remeshing/volume_defect.py`) the remeshed particle volumes do not tile the cells: away from the origin one
step changed the density by the remesh's truncation error -U dt cos(theta) (1 - sin(dtheta) / dtheta) / r, and the kink
of the folded volumes |r| at r = 0 gave the first rings an error first order in the displacement
(results/polar_translation-2026-12-13.json, measured before the correction). Both are tested in
tests/scenes/test_noh.py.
"""

import datetime
import json

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

from pgamr_jax.bench.studies import RESULTS  # noqa: E402
from pgamr_jax.boundary import AxisFold, Outflow, Periodic  # noqa: E402
from pgamr_jax.driver import TimeControl, simulate  # noqa: E402
from pgamr_jax.geometry import Polar  # noqa: E402
from pgamr_jax.physics import Params  # noqa: E402
from pgamr_jax.remeshing import CubicBSpline, KernelRemesher, LinearHat, MPrime4, PositiveRemesher  # noqa: E402
from pgamr_jax.rk import MIDPOINT  # noqa: E402
from pgamr_jax.state import State  # noqa: E402
from pgamr_jax.step import LevelSolver  # noqa: E402

U = 0.1
REMESHERS = {
    "mp4": KernelRemesher(MPrime4()),
    "mp4_positive_polar": PositiveRemesher(base=(CubicBSpline(), LinearHat()), split_by_flux=True),
}


def translate(n: int, n_theta: int, remesher, steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    params = Params.make(1.4, 1.0, 0.5, 0.5, 2.0)
    geo = Polar(n, n_theta, 1.0)
    solver = LevelSolver(geo, ((AxisFold(), Outflow()), (Periodic(), Periodic())), remesher, MIDPOINT)
    u = jnp.stack([jnp.full(geo.shape, U), jnp.zeros(geo.shape)])
    state = State.from_primitives(params, jnp.ones(geo.shape), u, jnp.ones(geo.shape))
    dt = 0.08 / n
    carry, _ = simulate(solver, params, state, TimeControl(t_end=steps * dt, dt=dt))
    assert int(carry.step) == steps
    return np.asarray(carry.state.rho), np.asarray(carry.state.velocity()), (np.arange(n) + 0.5) / n


def main() -> None:
    rows = []
    for name, remesher in REMESHERS.items():
        for n, n_theta in ((20, 8), (40, 16), (80, 32), (160, 64)):
            rho, vel, r = translate(n, n_theta, remesher, 100)
            inner = r < 0.5
            rho1, _, _ = translate(n, n_theta, remesher, 1)
            row = {
                "remesher": name,
                "n_r": n,
                "n_theta": n_theta,
                "steps": 100,
                "max_rho_error_r_lt_0.5": float(np.abs(rho[inner] - 1).max()),
                "max_u_error_r_lt_0.5": float(np.abs(vel[:, inner] - np.array([U, 0.0])[:, None, None]).max()),
                "one_step_ring_errors": [float(e) for e in np.abs(rho1 - 1).max(axis=1)[:8]],
            }
            rows.append(row)
            print(json.dumps(row), flush=True)
    out = RESULTS / f"polar_translation-{datetime.date.today().isoformat()}.json"
    out.write_text(json.dumps({"U": U, "rows": rows}, indent=1) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
