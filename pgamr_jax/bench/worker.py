"""Run one benchmark case in this process and print its record as one JSON line.

    python -m pgamr_jax.bench.worker '<case as JSON>'

The first run compiles (its compile time is timed apart) and warms the caches; the steady wall time is the best
of `case.repeats` further runs, which reuse the compiled program. Process CPU time is recorded beside the wall
time: on a machine shared with other work the wall time counts the time other processes held the cores, and
the CPU time does not. Peak memory is the process's peak resident set (one case per process, so it is this
case's, runtime included).
"""

from __future__ import annotations

import json
import os
import platform
import resource
import sys
import time

from .cases import Case

MARK = "BENCH_RESULT "
"""Prefix of the one stdout line that carries the record (the suite ignores everything else)."""


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _pgamr(case: Case) -> dict:
    import jax

    jax.config.update("jax_enable_x64", case.x64)
    from ..config import load_config
    from ..runner import run, summary

    cfg = load_config(case.preset, list(case.overrides) + [f"precision.x64={'true' if case.x64 else 'false'}"])
    tic = time.perf_counter()
    first = run(cfg)
    total_first = time.perf_counter() - tic
    walls, cpus = [], []
    best = first
    for _ in range(case.repeats):
        cpu = time.process_time()
        res = run(cfg)
        cpus.append(time.process_time() - cpu)
        walls.append(res.timings.wall_s)
        if res.timings.wall_s <= min(walls):
            best = res
    out = summary(best)
    wall = min(walls) if walls else first.timings.wall_s
    cells = sum(out["cells_per_level"][k] * n for k, n in enumerate(best.problem.substeps))
    return {
        "wall_s": wall,
        "wall_first_s": first.timings.wall_s,
        "walls_s": walls,
        "cpu_s": min(cpus) if cpus else None,
        "compile_s": first.timings.compile_s,
        "recompile_s": best.timings.compile_s if walls else None,
        "total_first_s": total_first,
        "steps": best.steps,
        "cells": out["cells"],
        "cell_updates_per_step": cells,
        "cell_updates_per_s": cells * best.steps / max(wall, 1e-12),
        "errors": out["errors"],
        "status": out["status"],
        "failure": out["failure"],
        "precision": out["precision"],
        "device": out["device"],
        "levels": out["levels"],
        "t_end": out["t_end"],
    }


def run_case(case: Case) -> dict:
    """The record of one case: the case, where it ran, and its run's times, errors and peak memory."""
    load0 = os.getloadavg()[0]
    if case.code == "pgamr":
        measured = _pgamr(case)
    else:
        from . import peers

        measured = peers.run(case)
    return {
        "case": case.to_dict(),
        "id": case.id,
        **measured,
        "peak_rss_mb": peak_rss_mb(),
        "machine": platform.node(),
        "load_average": [load0, os.getloadavg()[0]],
    }


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    case = Case.from_dict(json.loads(args[0]))
    record = run_case(case)
    print(MARK + json.dumps(record), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
