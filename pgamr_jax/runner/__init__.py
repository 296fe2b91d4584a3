"""From a validated config to a finished run: build the objects, run the compiled loop, report.

This is the one place that turns config strings into numerics objects (geometry, boundaries, kernel, scheme,
scene), and the Python API that the CLI and notebooks share: `build(cfg)`, `run(cfg)` -> `Result`. By concern::

    problem  config -> Problem (make_geometry, remesher_for, build, set_precision)
    loop     run: restart, the compiled loop with progress and snapshots, the failure message
    result   Result: state, fields, exact solution, errors (the scene's), snapshot
    report   summary.json, figures, write_outputs
"""

from ..driver import Carry, RunTimings
from .loop import RestartError, check_fixed_dt, gathered, restart_state, run
from .problem import (
    Problem,
    build,
    dtype_of,
    make_geometry,
    make_params,
    positivity_advice,
    remesher_for,
    set_precision,
)
from .report import figures, summary, write_outputs
from .result import Result

__all__ = [
    "Carry",
    "Problem",
    "RestartError",
    "Result",
    "RunTimings",
    "build",
    "check_fixed_dt",
    "dtype_of",
    "figures",
    "gathered",
    "make_geometry",
    "make_params",
    "positivity_advice",
    "remesher_for",
    "restart_state",
    "run",
    "set_precision",
    "summary",
    "write_outputs",
]
