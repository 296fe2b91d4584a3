"""The golden regression runs: small, fast cases that together reach every geometry, both levels, the plain and the
positive remeshers, the CFL and the fixed-dt loops. Their final snapshots are committed beside this file;
`python tests/golden/cases.py` writes them anew (only after a change whose new results have been checked)."""

from __future__ import annotations

from pathlib import Path

CASES: dict[str, tuple[str, tuple[str, ...]]] = {
    "sod": ("sod", ("grid.n=[100]", "time.t_end=0.05")),
    "noh_paper": ("noh_paper", ("grid.n_theta=16", "time.t_end=0.02")),
    "noh_spherical": ("noh_spherical", ("grid.n=[100]", "time.t_end=0.01")),
    "sedov_2d": ("sedov_2d", ("grid.n=[32, 32]", "time.t_end=0.02")),
}
"""Golden file name -> (preset, overrides)."""

HERE = Path(__file__).resolve().parent


def run_case(name: str):
    """The case's finished run (float64)."""
    from pgamr_jax import load_config, run

    preset, overrides = CASES[name]
    return run(load_config(preset, list(overrides)))


def main() -> None:
    import jax

    jax.config.update("jax_enable_x64", True)
    from pgamr_jax import io

    for name in CASES:
        result = run_case(name)
        assert result.failure is None, (name, result.failure)
        path = HERE / f"{name}.h5"
        io.write_snapshot(path, result.snapshot())
        for companion in HERE.glob(f"{name}.*"):
            if companion.suffix not in (".h5",):
                companion.unlink()
        print(f"wrote {path} (t = {result.time:.6g}, {result.steps} steps)")


if __name__ == "__main__":
    main()
