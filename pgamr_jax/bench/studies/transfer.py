"""Held-out transfer of calibrated coefficients: train (c_q, c_l, g1, g2) on Sod + radial Noh, test elsewhere.

Run: python -m pgamr_jax.bench.studies.transfer [--iterations N] [--only SCENE ...] [--tag TAG]. Calibrates on
`calibrate_transfer` (cylindrical Noh at 200 cells + 15 x Sod at 200 cells, from the textbook start), then runs
each held-out scene as `pgamr run PRESET` would (float64), with its preset's numerics (kernel, limiter, rk, grid,
time step) and only the four coefficients swapped: the preset's own, the textbook start (c_q = 1, c_l = 0.5,
g1 = g2 = 0) and the calibrated ones. The training presets (Sod, radial Noh at their preset sizes) are rows too,
marked as such. The metric of a scene is its density error against the exact solution (`l1_rho`; Noh's
`rel_l1_rho`); the 2D Riemann problem has none, so its metric is the density L1 against a 4x finer run of its
preset (averaged onto the coarse cells by `calibrate.conservative_average`), which is a biased yardstick: that
reference uses the preset's coefficients. Writes benchmarks/results/transfer[-TAG]-<date>.json. Not a test: it
measures. The runs share compiled programs through JAX's persistent cache (in a temporary folder), since the
coefficients are traced and do not change the program.
"""

import argparse
import datetime
import json
import platform
import subprocess
import tempfile
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from pgamr_jax import compile_cache, load_config, run  # noqa: E402
from pgamr_jax.bench.studies import RESULTS  # noqa: E402
from pgamr_jax.calibrate import conservative_average, run_calibration  # noqa: E402

TRAIN = "calibrate_transfer"
NAMES = ("c_q", "c_l", "g1", "g2")
TEXTBOOK = {"c_q": 1.0, "c_l": 0.5, "g1": 0.0, "g2": 0.0}
REFERENCE_2D = ["grid.n=[200, 200]"]

SCENES = {  # name: (preset, overrides, metric, role)
    "sod": ("sod", [], "l1_rho", "train"),
    "noh_radial": ("noh_radial", [], "rel_l1_rho", "train"),
    "lax": ("lax", [], "l1_rho", "held-out"),
    "123": ("123", [], "l1_rho", "held-out"),
    "leblanc": ("leblanc", [], "l1_rho", "held-out"),
    "sedov_spherical": ("sedov_spherical", [], "l1_rho", "held-out"),
    "noh_spherical": ("noh_spherical", [], "rel_l1_rho", "held-out"),
    "riemann2d": ("riemann2d", ["grid.n=[50, 50]"], "l1_rho_reference", "held-out"),
}


def _coefficients(values: dict[str, float]) -> list[str]:
    return [f"viscosity.{n}={float(values[n])!r}" for n in NAMES]


def _reference_2d() -> tuple:
    """The finer riemann2d run (preset coefficients) that stands in for an exact solution."""
    result = run(load_config("riemann2d", REFERENCE_2D))
    if result.failure is not None:
        raise RuntimeError(f"riemann2d reference: {result.failure}")
    return result.problem.geometry, np.asarray(result.states[0].rho)


def _evaluate(preset: str, overrides: list[str], metric: str, values: dict[str, float], reference) -> dict:
    tic = time.perf_counter()
    result = run(load_config(preset, [*overrides, *_coefficients(values)]))
    row = {"failure": result.failure, "steps": int(result.steps), "wall_s": time.perf_counter() - tic}
    if result.failure is not None:
        return {**row, "metric": None, "errors": {}}
    errors = {k: float(v) for k, v in result.errors().items()}
    if metric == "l1_rho_reference":
        geometry, rho_ref = reference
        coarse = result.problem.geometry
        target = conservative_average(rho_ref, geometry, coarse)
        vol = np.broadcast_to(np.asarray(coarse.volumes(0)), coarse.shape)
        errors[metric] = float(np.sum(vol * np.abs(np.asarray(result.states[0].rho) - target)) / np.sum(vol))
    return {**row, "metric": errors[metric], "errors": errors}


def _change(after, before):
    return None if after is None or before is None else after / before - 1.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=None, help=f"Adam steps (default: {TRAIN}'s)")
    parser.add_argument("--only", nargs="*", choices=sorted(SCENES), help="scenes to evaluate (default: all)")
    parser.add_argument("--tag", default="", help="added to the results file's name")
    args = parser.parse_args()
    tic = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        compile_cache.enable(Path(tmp) / "xla")
        sets = [] if args.iterations is None else [f"calibrate.iterations={args.iterations}"]
        report = run_calibration(load_config(TRAIN, sets), Path(tmp) / "cal", progress=False)
        print(report, flush=True)
        training = json.loads((Path(tmp) / "cal" / "summary.json").read_text())
        calibrated = training["best"]["values"]
        names = args.only or list(SCENES)
        reference = _reference_2d() if "riemann2d" in names else None
        rows = []
        for name in names:
            preset, overrides, metric, role = SCENES[name]
            own = load_config(preset).viscosity
            coefficient_sets = {
                "preset": {n: float(getattr(own, n)) for n in NAMES},
                "textbook": TEXTBOOK,
                "calibrated": calibrated,
            }
            runs = {k: _evaluate(preset, overrides, metric, v, reference) for k, v in coefficient_sets.items()}
            after = runs["calibrated"]["metric"]
            row = {
                "scene": name,
                "role": role,
                "preset": preset,
                "overrides": overrides,
                "metric": metric,
                "coefficients": coefficient_sets,
                "runs": runs,
                "change_vs_preset": _change(after, runs["preset"]["metric"]),
                "change_vs_textbook": _change(after, runs["textbook"]["metric"]),
            }
            rows.append(row)
            print(json.dumps({k: row[k] for k in ("scene", "metric", "change_vs_preset", "change_vs_textbook")}))
            print("   ", {k: (r["metric"], r["failure"]) for k, r in runs.items()}, flush=True)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    meta = {
        "command": "python -m pgamr_jax.bench.studies.transfer" + (f" --iterations {args.iterations}" * bool(sets)),
        "code": commit,
        "machine": platform.node(),
        "device": jax.devices()[0].device_kind,
        "jax": jax.__version__,
        "wall_s": time.perf_counter() - tic,
        "reference_2d": REFERENCE_2D,
    }
    train = {k: training[k] for k in ("config", "iterations", "wall_s", "start", "best", "rejected")}
    tag = f"-{args.tag}" if args.tag else ""
    out = RESULTS / f"transfer{tag}-{datetime.date.today().isoformat()}.json"
    out.write_text(json.dumps({**meta, "training": train, "rows": rows}, indent=1) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
