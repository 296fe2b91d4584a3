"""The paper's two-level Noh runs with the block's edge moved toward the shock: what the fine level owns, and the
errors, as the block radius R_f shrinks from the preset's 0.4 to 0.22 (the shock is at 0.2 at t = 0.6).

    python -m pgamr_jax.bench.studies.block_edge [--radii 0.4 0.3 0.22] [--presets noh_paper noh_paper_cold]
        ->   benchmarks/results/block_edge-<date>.json

Per run: the Noh errors (`Noh.errors`), the fine zone 2 width, the outer radius of what the fine level owns, and
steady / compile time (one process, back to back; float64). Not a test: tests/scenes/test_noh.py asserts the bars.
"""

from __future__ import annotations

import argparse
import json

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from pgamr_jax import load_config, run  # noqa: E402
from pgamr_jax.bench.studies import write_rows  # noqa: E402


def owned_radius(result) -> float:
    """The outer edge of the fine rings that the composite solution takes from the fine level."""
    two = result.problem.solver
    owned_rows = np.flatnonzero(np.asarray(two.fine_owned).any(axis=1))
    return float((owned_rows[-1] + 1) * two.fine.geometry.dr)


def measure(preset: str, radius: float) -> dict:
    result = run(load_config(preset, [f"refinement.extent=[{radius}]"]))
    two = result.problem.solver
    row = {"preset": preset, "R_f": radius, "failure": None if result.failure is None else str(result.failure)}
    row |= {"zone2_fine_cells": two.zone2_width, "fine_owns_r_below": owned_radius(result)}
    row |= {"wall_s": result.timings.wall_s, "compile_s": result.timings.compile_s, "steps": result.steps}
    return row | {k: float(v) for k, v in result.errors().items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--radii", nargs="*", type=float, default=[0.4, 0.3, 0.22])
    parser.add_argument("--presets", nargs="*", default=["noh_paper", "noh_paper_cold"])
    args = parser.parse_args()
    rows = []
    for preset in args.presets:
        for radius in args.radii:
            rows.append(measure(preset, radius))
            print(json.dumps(rows[-1]), flush=True)
    write_rows("block_edge", rows)


if __name__ == "__main__":
    main()
