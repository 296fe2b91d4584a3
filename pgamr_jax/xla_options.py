"""Compiler options for the time loop of a run, per backend.

On CPU the run's program is compiled with XLA's elemental fusion emitters instead of its newer MLIR fusion
emitters (`xla_cpu_use_fusion_emitters = False`). LLVM's optimisation of the emitted kernels is most of a cold
compile (the paper's two-level step: 2.2 s of HLO passes, then about 9 s of LLVM codegen on 2 cores), and the
elemental emitters hand it less to optimise. `pgamr bench --quick --no-peers` with each setting
(2 CPU cores, jax 0.10.2, one after the other): the sum of the 18 compile times 72.5 s -> 63.2 s, the sum of the
steady times 13.6 s -> 12.3 s (no case more than noise slower), the matrix 190 s -> 166 s; the two-level Noh
program 11.3-14.7 s -> 9.2-12.4 s of compile. One-level polar Noh compiles 1-2 s slower (7.6-8.3 s -> 9.3-9.5 s).
Final states agree with the default emitters' to round-off (1e-12 after 30 two-level Noh steps).

Only the run's loop (`driver.simulate`, and `bench.profile`, which times that program) takes the options: it is
the program whose compile a user waits for.
An XLA that does not know an option compiles without it (jax >= 0.4.35 is allowed; older XLAs lack the flag).
"""

from __future__ import annotations

import jax

OPTIONS: dict[str, dict[str, bool]] = {"cpu": {"xla_cpu_use_fusion_emitters": False}}
"""Options per platform (jax.default_backend()); a platform not named compiles with XLA's defaults."""


def for_platform(platform: str | None = None) -> dict[str, bool]:
    """The options of `platform` (default: the default backend's)."""
    return dict(OPTIONS.get(platform or jax.default_backend(), {}))


def compile_lowered(lowered, platform: str | None = None):
    """`lowered.compile()` with the platform's options, or without an option this XLA rejects as unknown."""
    options = for_platform(platform)
    while options:
        try:
            return lowered.compile(compiler_options=options)
        except Exception as err:  # jax raises JaxRuntimeError "No such compile option: '<name>'"
            unknown = [k for k in options if f"No such compile option: '{k}'" in str(err)]
            if not unknown:
                raise
            for k in unknown:
                options.pop(k)
    return lowered.compile()
