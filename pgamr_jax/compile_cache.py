"""A persistent cache of compiled programs for the command line.

Compiling a run costs more than many runs take (the paper's two-level Noh step among them). Programs depend on
the scene, the grid, the numerics and the precision, not on the traced parameters (gamma, c_q, c_l, g1, g2), so a
second `pgamr run` or `pgamr calibrate` of the same set-up can load its program from disk, and only tracing and
lowering remain (docs/design-decisions.md, "A persistent compile cache for the command line"). The cache is JAX's
own (keyed by the program, the jax version and the device), so a changed program never loads a stale one.

A directory that cannot be written or read only makes JAX warn; the run compiles as without the cache. Only
the command line turns it on; the library, the tests and the benchmarks (which time cold compiles) do not.
"""

from __future__ import annotations

import os
from pathlib import Path

ENV = "PGAMR_COMPILE_CACHE"
"""A directory for the cache, or "off" to compile every run afresh."""

OFF = ("off", "0", "false", "no", "")


def default_dir() -> Path:
    """$XDG_CACHE_HOME/pgamr-jax/xla (~/.cache/pgamr-jax/xla): private to the user, as JAX asks of its cache."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "pgamr-jax" / "xla"


def enable(path: str | os.PathLike | None = None) -> Path | None:
    """Point JAX's persistent compilation cache at `path` (default: $PGAMR_COMPILE_CACHE, else `default_dir()`),
    before the first compile; returns the directory, or None where it stays off. JAX_COMPILATION_CACHE_DIR, when
    set, wins: JAX reads it itself."""
    import jax

    if os.environ.get("JAX_COMPILATION_CACHE_DIR"):
        return Path(os.environ["JAX_COMPILATION_CACHE_DIR"])
    if path is None:
        setting = os.environ.get(ENV)
        if setting is not None and setting.strip().lower() in OFF:
            return None
        path = setting or default_dir()
    directory = Path(path).expanduser()
    jax.config.update("jax_compilation_cache_dir", str(directory))
    return directory
