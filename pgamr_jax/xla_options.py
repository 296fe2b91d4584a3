"""Compiler options for the time loop of a run, per backend.

On CPU the run's program is compiled with XLA's elemental fusion emitters instead of its newer MLIR fusion
emitters (`xla_cpu_use_fusion_emitters = False`). Most of a cold compile is LLVM optimising the emitted kernels,
and the elemental emitters hand it less to optimise: the run's programs compile faster, run no slower and give
the same final states to round-off (one-level polar Noh is the exception that compiles a little slower). The
comparison is in docs/design-decisions.md, "The run's loop compiled with XLA's elemental emitters on CPU".

The run's loop (`driver.simulate`, and `bench.profile`, which times that program) takes the options: it is the
program whose compile a user waits for. So do calibration's forward-mode gradients and forward runs
(`calibrate.evaluate`, through `filter_jit` here); its reverse-mode programs, whose compile the elemental emitters
lengthen, do not.
An XLA that does not know an option compiles without it (jax >= 0.4.35 is allowed; older XLAs lack the flag).
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp

OPTIONS: dict[str, dict[str, bool]] = {"cpu": {"xla_cpu_use_fusion_emitters": False}}
"""Options per platform (jax.default_backend()); a platform not named compiles with XLA's defaults."""


def for_platform(platform: str | None = None) -> dict[str, bool]:
    """The options of `platform` (default: the default backend's)."""
    return dict(OPTIONS.get(platform or jax.default_backend(), {}))


def _compiled_with_known(lowered, options: dict):
    """(the compiled `lowered`, the options it took): an option this XLA rejects as unknown is dropped and the
    compile retried."""
    options = dict(options)
    while options:
        try:
            return lowered.compile(compiler_options=options), options
        except Exception as err:  # jax raises JaxRuntimeError "No such compile option: '<name>'"
            unknown = [k for k in options if f"No such compile option: '{k}'" in str(err)]
            if not unknown:
                raise
            for k in unknown:
                options.pop(k)
    return lowered.compile(), {}


def compile_lowered(lowered, platform: str | None = None):
    """`lowered.compile()` with the platform's options, or without an option this XLA rejects as unknown."""
    return _compiled_with_known(lowered, for_platform(platform))[0]


def known_options() -> dict[str, bool]:
    """The default backend's options that this XLA knows, found by compiling a trivial program with them."""
    return _compiled_with_known(jax.jit(lambda x: x + 1).lower(jnp.zeros((), jnp.float32)), for_platform())[1]


def filter_jit(fun):
    """`eqx.filter_jit(fun)` compiling with the default backend's known options, resolved at the first call (so
    that importing a module does not start the backend)."""
    jitted = None

    @functools.wraps(fun)
    def call(*args, **kwargs):
        nonlocal jitted
        if jitted is None:
            jitted = eqx.filter_jit(fun, compiler_options=known_options() or None)
        return jitted(*args, **kwargs)

    return call
