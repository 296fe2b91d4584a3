"""The classes of error a run can end with, one per cause, so that callers (the CLI's exit codes) sort them by
class and never by where they were raised.

- `InputError`: bad input that only shows once the run is being built or started (a restart file that does not
  fit the config, a fixed dt that moves particles a cell in the first step). Config errors proper are
  `config.ConfigError`, snapshot files that cannot be read `io.SnapshotError`; all three are the input's fault.
- `UnphysicalError`: the guard's finding raised as an exception where a caller cannot return a failed result
  (a calibration whose starting point, or every iteration, is unphysical).
- `RUNTIME_ERRORS`: the classes XLA reports runtime failures with (out of memory, a lost device): neither the
  input's fault nor the physics'.

Any other exception is a bug and is left to propagate with its traceback.
"""

from __future__ import annotations

import jax


class InputError(ValueError):
    """Bad input found while building or starting a run; the message names the key or file at fault."""


class UnphysicalError(RuntimeError):
    """The unphysical-state guard's finding, where it ends a computation that has no failed result to return."""


def _runtime_errors() -> tuple[type[BaseException], ...]:
    """jax.errors.JaxRuntimeError, and jaxlib's XlaRuntimeError where an older jaxlib raises that instead."""
    found = [getattr(jax.errors, "JaxRuntimeError", None)]
    try:
        from jaxlib.xla_extension import XlaRuntimeError  # jaxlib < 0.5

        found.append(XlaRuntimeError)
    except ImportError:
        pass
    return tuple(dict.fromkeys(c for c in found if c is not None))


RUNTIME_ERRORS = _runtime_errors()
