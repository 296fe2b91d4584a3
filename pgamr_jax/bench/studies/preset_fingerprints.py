"""Every preset at a reduced size: final states saved, so a refactor can be checked to round-off.

Run: python -m pgamr_jax.bench.studies.preset_fingerprints --save DIR (before a change), then python -m
pgamr_jax.bench.studies.preset_fingerprints --compare DIR (after it). Each preset runs a few steps (float64) on a
smaller grid; --save writes DIR/<preset>.npz (every level's conserved arrays) and DIR/errors.json; --compare reruns and
prints the largest relative difference per preset, and the errors before and after. Not a test: it compares two versions
of the code, which a test of one version cannot.
"""

import argparse
import json
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from pgamr_jax import list_presets, load_config, run  # noqa: E402

SMALL = {
    "cartesian1d": ["grid.n=[100]"],
    "radial1d": ["grid.n=[100]"],
    "cartesian2d": ["grid.n=[40, 40]"],
    "polar2d": [],
}
"""Grid overrides per geometry (polar presets keep their grid: a two-level block sits on coarse faces)."""


def reduced(name: str):
    cfg = load_config(name)
    if cfg.calibrate is not None:
        return None
    steps = 12
    over = list(SMALL[cfg.grid.geometry]) if cfg.refinement is None else []
    if cfg.time.dt is not None:
        over.append(f"time.t_end={steps * cfg.time.dt!r}")
    else:
        over.append(f"time.t_end={cfg.time.t_end * 0.05!r}")
    return cfg.with_overrides(*over)


def arrays(result) -> dict[str, np.ndarray]:
    out = {}
    for k, s in enumerate(result.states):
        for q in ("rho", "mom", "ener"):
            out[f"level{k}_{q}"] = np.asarray(getattr(s, q))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--save", type=Path)
    group.add_argument("--compare", type=Path)
    parser.add_argument("--only", nargs="*")
    args = parser.parse_args()
    folder = args.save or args.compare
    folder.mkdir(parents=True, exist_ok=True)
    errors = {}
    before = json.loads((folder / "errors.json").read_text()) if args.compare else {}
    for name in args.only or list_presets():
        cfg = reduced(name)
        if cfg is None:
            continue
        result = run(cfg)
        errors[name] = {"failure": result.failure, "steps": result.steps, **result.errors()}
        got = arrays(result)
        if args.save:
            np.savez(folder / f"{name}.npz", **got)
            print(name, errors[name], flush=True)
            continue
        if not (folder / f"{name}.npz").exists():
            print(f"{name}: new preset, nothing saved to compare with; now {errors[name]}")
            continue
        ref = np.load(folder / f"{name}.npz")
        worst = max(float(np.max(np.abs(got[k] - ref[k])) / max(np.max(np.abs(ref[k])), 1e-300)) for k in ref.files)
        print(f"{name}: max relative difference {worst:.3g}; before {before.get(name)}; after {errors[name]}")
    if args.save:
        (folder / "errors.json").write_text(json.dumps(errors, indent=1, default=str) + "\n")


if __name__ == "__main__":
    main()
