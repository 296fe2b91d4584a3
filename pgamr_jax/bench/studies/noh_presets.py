"""Noh at t = 0.6 on each geometry's preset: the figures of the Noh table in docs/benchmarks.md.

Run: python -m pgamr_jax.bench.studies.noh_presets [--only NAME ...] [--tag TAG]. Runs each preset as `pgamr run PRESET`
would (float64) and records its errors (relative L1 over r < 0.8, plateau, wall minimum, shock radius,
asymmetry), wall and compile time. Writes benchmarks/results/noh_presets[-TAG]-<date>.json. Not a test: it
measures, tests/scenes/test_noh.py asserts the bars.
"""

import argparse
import datetime
import json
import platform

import jax

jax.config.update("jax_enable_x64", True)

from pgamr_jax import load_config, run  # noqa: E402
from pgamr_jax.bench.studies import RESULTS  # noqa: E402

CASES = {
    "noh_radial": ("noh_radial", []),
    "noh_polar": ("noh_polar", []),
    "noh_cartesian": ("noh_cartesian", []),
    "noh_paper_cold": ("noh_paper_cold", []),
    "noh_paper_static_block": ("noh_paper_cold", ["refinement.extent=[0.4]"]),
    "noh_paper": ("noh_paper", []),
    "noh_radial_no_heat_flux": ("noh_radial", ["viscosity.g1=0", "viscosity.g2=0"]),
    "noh_spherical": ("noh_spherical", []),
    "noh_planar": ("noh_planar", []),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", choices=sorted(CASES), help="cases to run (default: all)")
    parser.add_argument("--tag", default="", help="added to the results file's name")
    args = parser.parse_args()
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
            "heat_flux_capped_steps": [int(n) for n in result.carry.heat_flux_capped_steps],
            "wall_s": float(result.timings.wall_s),
            "compile_s": float(result.timings.compile_s),
            "errors": {k: float(v) for k, v in result.errors().items()},
        }
        rows.append(row)
        print(json.dumps(row), flush=True)
    tag = f"-{args.tag}" if args.tag else ""
    out = RESULTS / f"noh_presets{tag}-{datetime.date.today().isoformat()}.json"
    meta = {"machine": platform.node(), "processor": platform.processor(), "jax": jax.__version__}
    out.write_text(json.dumps({**meta, "rows": rows}, indent=1) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
