"""Studies: one script per figure family of docs/benchmarks.md, beside the `pgamr bench` suite.

Each is run from the checkout's root as `python -m pgamr_jax.bench.studies.NAME [options]` and writes its results
file into `benchmarks/results/` (RESULTS), the folder the docs cite. They measure; the tests assert.
"""

from pathlib import Path

RESULTS = Path("benchmarks/results")
"""Where every study writes: the results folder of the checkout the study is run from."""
