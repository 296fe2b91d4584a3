"""Studies: one script per figure family of docs/benchmarks.md, beside the `pgamr bench` suite.

Each is run from the checkout's root as `python -m pgamr_jax.bench.studies.NAME [options]` and writes its results
file into `benchmarks/results/` (RESULTS), the folder the docs cite. They measure; the tests assert.
"""

import datetime
import json
import platform
from pathlib import Path

RESULTS = Path("benchmarks/results")
"""Where every study writes: the results folder of the checkout the study is run from."""


def write_rows(name: str, rows: list[dict]) -> Path:
    """`rows` with the machine's description in RESULTS/<name>-<date>.json; says where."""
    import jax

    out = RESULTS / f"{name}-{datetime.date.today().isoformat()}.json"
    meta = {"machine": platform.platform(), "processor": platform.processor(), "jax": jax.__version__}
    out.write_text(json.dumps({"meta": meta, "rows": rows}, indent=1) + "\n")
    print(f"wrote {out}")
    return out
