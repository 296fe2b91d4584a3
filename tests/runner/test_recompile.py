"""New values of the traced coefficients (gamma, c_q, ...) reuse the compiled time loop: no new compilation.

jax reports every backend compilation to `jax.monitoring` listeners (event BACKEND_COMPILE); a run whose only
difference is a coefficient must report none, in both loops (cfl: while loop on the acoustic dt; fixed dt).
"""

import pytest

from pgamr_jax import load_config, run


@pytest.mark.parametrize(
    "preset, grid",
    [("sod", ["grid.n=[64]", "time.t_end=0.02"]), ("noh_radial", ["grid.n=[32]", "time.t_end=0.01"])],
    ids=["cfl-while-loop", "fixed-dt"],
)
def test_new_coefficients_do_not_recompile(preset, grid, compilations):
    first = run(load_config(preset, grid))
    assert first.failure is None
    with compilations() as n:
        second = run(load_config(preset, grid + ["viscosity.c_q=1.7", "physics.gamma=1.55", "viscosity.c_l=0.3"]))
    assert second.failure is None
    assert second.timings.compile_s < 0.05 * first.timings.compile_s  # the compiled program was found, not rebuilt
    assert n[0] == 0, f"{n[0]} backend compilations for a run that changed only traced coefficients"
    with compilations() as n:
        run(load_config(preset, [g.replace("64", "72").replace("32", "40") for g in grid]))
    assert n[0] > 0  # the counter sees compilations: a new grid shape compiles
