"""`pgamr bench`: run the matrix, one process per case, and write the results, the headline and the charts.

Each case runs in a fresh Python process (`worker.py`): compile caches, allocator state and peak memory are
then the case's own, and a case that crashes or hangs costs only itself (it is recorded with its error). The
results go to `<out>/bench-<machine>-<date>[-quick].json` with the machine, the date, the load average and
every record, and the charts beside them.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

from .cases import FULL_CUTS, Case, matrix
from .charts import write_charts
from .pareto import summarise
from .worker import MARK


def _environment() -> dict:
    import jax

    return {
        "machine": platform.node(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "jax": jax.__version__,
        "device": jax.devices()[0].device_kind,
        "platform": jax.default_backend(),
    }


def _package_root() -> str:
    """The directory holding this pgamr_jax package, so that the workers import this very copy."""
    return str(Path(__file__).resolve().parents[2])


def run_one(case: Case) -> dict:
    """Run a case in a fresh process; a failure becomes a record with status "error" and the stderr tail."""
    env = dict(os.environ)
    env["PYTHONPATH"] = _package_root() + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("JAX_COMPILATION_CACHE_DIR", None)  # compile times are of cold compiles
    cmd = [sys.executable, "-m", "pgamr_jax.bench.worker", json.dumps(case.to_dict())]
    tic = time.perf_counter()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=case.timeout_s, env=env)
    except subprocess.TimeoutExpired:
        return {"case": case.to_dict(), "id": case.id, "status": "error", "error": f"timeout after {case.timeout_s} s"}
    elapsed = time.perf_counter() - tic
    for line in proc.stdout.splitlines():
        if line.startswith(MARK):
            record = json.loads(line[len(MARK) :])
            record["process_s"] = elapsed
            return record
    tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
    return {"case": case.to_dict(), "id": case.id, "status": "error", "error": " | ".join(tail), "process_s": elapsed}


def _line(r: dict) -> str:
    if r.get("status") != "ok":
        return f"{r['id']:60s} {r.get('status')}: {r.get('error') or r.get('failure')}"
    errs = ", ".join(f"{k} {v:.3g}" for k, v in r.get("errors", {}).items() if k in ("l1_rho", "rel_l1_rho"))
    return (
        f"{r['id']:60s} {r['wall_s']:8.3f} s steady, {r['compile_s']:5.1f} s compile, "
        f"{r['cell_updates_per_s'] / 1e6:6.2f} M cells/s; {errs}"
    )


def run_suite(
    quick: bool = False,
    only: tuple[str, ...] = (),
    peers: bool = True,
    out_dir: str | os.PathLike = "benchmarks/results",
    echo=print,
) -> Path:
    """Run the matrix and write results and charts; returns the JSON path."""
    from . import peers as peer_mod

    cases = matrix(quick, only, peers)
    missing = sorted({c.code for c in cases if c.code != "pgamr" and not peer_mod.installed(c.code)})
    records: list[dict] = []
    for code in missing:
        echo(f"{code} is not installed (pip install -e '.[bench]'): its cases are skipped")
    start = time.perf_counter()
    load0 = os.getloadavg()
    for case in cases:
        if case.code in missing:
            records.append({"case": case.to_dict(), "id": case.id, "status": "skipped", "error": "not installed"})
            continue
        record = run_one(case)
        records.append(record)
        echo(_line(record))
    total = time.perf_counter() - start
    now = datetime.datetime.now()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    env = _environment()
    tag = (
        f"{env['machine']}-{now.date().isoformat()}"
        + ("-quick" if quick else "")
        + ("-" + "-".join(only) if only else "")
    )
    result = {
        "date": now.isoformat(timespec="seconds"),
        "quick": quick,
        "only": list(only),
        **env,
        "total_s": total,
        "load_average_start": list(load0),
        "load_average_end": list(os.getloadavg()),
        "cut_from_full_matrix": list(FULL_CUTS),
        "headline": summarise(records),
        "records": records,
    }
    path = out / f"bench-{tag}.json"
    path.write_text(json.dumps(result, indent=1) + "\n")
    charts = write_charts(records, out, tag)
    echo(f"{len(records)} cases in {total:.0f} s; results {path}; charts " + ", ".join(str(c) for c in charts))
    return path
