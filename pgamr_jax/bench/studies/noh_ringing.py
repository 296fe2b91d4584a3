"""Post-shock ringing of Noh: what causes it, and the acoustic hyperviscosity that removes it.

Run: python -m pgamr_jax.bench.studies.noh_ringing [--only NAME ...] [--tag TAG] [--update]. Each case is a preset
with `--set` overrides, run as `pgamr run` would (float64). Recorded per case: the Noh errors (`Noh.errors`, with
the worst post-shock deviation `post_shock_dev`), and from the ring averages the extremes of rho over the last part
of the plateau (0.15 < r < r_s - 4 h), the ring-averaged peaks of rho and p behind the shock and the reference
pressure. The presets are run before (c_4 = 0.1) and after (their c_4), then the ablations switch one dissipation
at a time on noh_radial (dr = 1/400, the fine level's spacing). Writes
benchmarks/results/noh_ringing[-TAG]-<date>.json (with --update, the cases run replace theirs in that file and the
others are kept). Not a test: it measures, tests/scenes/test_noh.py asserts the bars.
"""

import argparse
import datetime
import json
import platform

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from pgamr_jax import load_config, metrics, run  # noqa: E402
from pgamr_jax.bench.studies import RESULTS  # noqa: E402
from pgamr_jax.exact import noh_jump  # noqa: E402
from pgamr_jax.scenes.noh import radius_and_direction  # noqa: E402

OLD = ["viscosity.c_4=0.1"]
"""The hyperviscosity before the Noh presets raised it (the library default)."""

CASES = {
    # the presets, before and after
    "noh_paper_old": ("noh_paper", OLD),
    "noh_paper": ("noh_paper", []),
    "noh_radial_old": ("noh_radial", OLD),
    "noh_radial": ("noh_radial", []),
    "noh_spherical_old": ("noh_spherical", OLD),
    "noh_spherical": ("noh_spherical", []),
    "noh_planar_old": ("noh_planar", OLD),
    "noh_planar": ("noh_planar", []),
    "noh_paper_cold_old": ("noh_paper_cold", OLD),
    "noh_paper_cold": ("noh_paper_cold", []),
    "noh_polar_old": ("noh_polar", OLD),
    "noh_polar": ("noh_polar", []),
    "noh_cartesian_old": ("noh_cartesian", OLD),
    "noh_cartesian": ("noh_cartesian", []),
    # ablations on noh_radial at the old setting: which dissipation holds the ringing down
    "radial_no_heat_flux": ("noh_radial", OLD + ["viscosity.g1=0", "viscosity.g2=0"]),
    "radial_g1_0": ("noh_radial", OLD + ["viscosity.g1=0"]),
    "radial_g2_0": ("noh_radial", OLD + ["viscosity.g2=0"]),
    "radial_c4_0": ("noh_radial", ["viscosity.c_4=0"]),
    "radial_cl_0.1": ("noh_radial", OLD + ["viscosity.c_l=0.1"]),
    "radial_cl_0.25": ("noh_radial", OLD + ["viscosity.c_l=0.25"]),
    "radial_cl_0.5": ("noh_radial", OLD + ["viscosity.c_l=0.5"]),
    "radial_cq_1": ("noh_radial", OLD + ["viscosity.c_q=1.0"]),
    "radial_cq_2": ("noh_radial", OLD + ["viscosity.c_q=2.0"]),
    "radial_bounded": ("noh_radial", OLD + ["numerics.limiter=bounded"]),
    "radial_positive_hat": ("noh_radial", OLD + ["numerics.limiter=positive_hat"]),
    "radial_dt_half": ("noh_radial", OLD + ["time.dt=0.00025"]),
    "radial_c4_0.2": ("noh_radial", ["viscosity.c_4=0.2"]),
    "radial_c4_0.3": ("noh_radial", ["viscosity.c_4=0.3"]),
    "radial_c4_0.75": ("noh_radial", ["viscosity.c_4=0.75"]),
    "radial_c4_1": ("noh_radial", ["viscosity.c_4=1.0"]),
}


def profile(result) -> dict[str, float]:
    """Ring-averaged extremes behind the shock: rho over 0.15 < r < r_s - 4 h, and the peaks of rho and p inside
    r_s + 4 h (the front's overshoot), with the reference post-shock pressure."""
    cfg = result.problem.cfg
    k = result.problem.scene.k
    jump = noh_jump(cfg.physics.gamma, cfg.scene.params["rho0"], cfg.scene.params["u0"], cfg.scene.params["p0"], k)
    r_s = jump.speed * result.time
    finest = result.problem.levels[-1].geometry
    h = getattr(finest, "dr", None) or min(finest.spacing)
    r = result.composite(lambda k, s, g: radius_and_direction(g.centres(0))[0])
    r_ring, rho = metrics.ring_average(r, result.composite(lambda k, s, g: s.rho), h)
    params = result.problem.params
    _, p = metrics.ring_average(r, result.composite(lambda k, s, g: s.pressure(params)), h)
    tail = (r_ring > 0.15) & (r_ring < r_s - metrics.POST_SHOCK_GAP * h)
    behind = r_ring < r_s + metrics.POST_SHOCK_GAP * h
    return {
        "shock_exact": float(r_s),
        "rho_min_tail": float(np.min(rho[tail])),
        "rho_max_tail": float(np.max(rho[tail])),
        "rho_peak": float(np.max(rho[behind])),
        "r_rho_peak": float(r_ring[behind][np.argmax(rho[behind])]),
        "p_peak": float(np.max(p[behind])),
        "p_exact": float(jump.p),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", choices=sorted(CASES), help="cases to run (default: all)")
    parser.add_argument("--tag", default="", help="added to the results file's name")
    parser.add_argument("--update", action="store_true", help="keep the other cases of today's results file")
    args = parser.parse_args()
    tag = f"-{args.tag}" if args.tag else ""
    out = RESULTS / f"noh_ringing{tag}-{datetime.date.today().isoformat()}.json"
    rows = []
    for name in args.only or list(CASES):
        preset, overrides = CASES[name]
        result = run(load_config(preset, overrides))
        row = {
            "case": name,
            "preset": preset,
            "overrides": overrides,
            "failure": None if result.failure is None else str(result.failure),
            "time": float(result.time),
            "steps": int(result.steps),
            "errors": {k: float(v) for k, v in result.errors().items()},
            "profile": profile(result) if result.failure is None else None,
        }
        rows.append(row)
        print(json.dumps(row), flush=True)
    if args.update and out.exists():
        done = {row["case"] for row in rows}
        rows = [row for row in json.loads(out.read_text())["rows"] if row["case"] not in done] + rows
        rows.sort(key=lambda row: list(CASES).index(row["case"]))
    meta = {"machine": platform.node(), "processor": platform.processor(), "jax": jax.__version__}
    out.write_text(json.dumps({**meta, "rows": rows}, indent=1) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
