"""Sedov blasts against the exact solution: the presets, a viscosity scan, and a finite-volume peer on one grid.

Run: python -m pgamr_jax.bench.studies.sedov_scan [--scan] [--peer] [--two-d N]. The cases are the radial presets at N =
400 for gamma = 1.4 and 5/3 and the spherical case compared with a peer (e0 = 2, t = 0.4); `--scan` adds a grid of
viscosity coefficients (c_q, c_l) on that spherical case (the coefficients are traced: one compile serves it), `--peer`
runs jf1uids on the same planar and spherical grids (HLL, MUSCL, minmod, cfl 0.4, float64; a reflecting wall at r = 0;
it has no 1D cylindrical mode) scored by the same metrics, and `--two-d N` adds sedov_2d at N^2 (the preset's 200^2 is
slow on CPU), once as compiled by default and once in a child process without fused multiply-adds (XLA_FLAGS caps the
CPU instruction set at AVX; the flag is read when the backend starts): the two rows differ by round-off only, and the
second is symmetric about x = y to the last bit. Writes benchmarks/results/sedov_scan-<date>.json: per run the
overrides, whether it finished, and `Result.errors()` (L1 of rho over the grid and over r < 1.25 r_s, shock radius,
ring-averaged peak, asymmetry).
"""

import argparse
import datetime
import itertools
import json
import os
import subprocess
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from pgamr_jax import load_config, metrics, run  # noqa: E402
from pgamr_jax.bench.studies import RESULTS  # noqa: E402
from pgamr_jax.exact import sedov_shock  # noqa: E402
from pgamr_jax.runner import build  # noqa: E402

PEER_CASE = ("sedov_spherical", ("scene.e0=2", "time.t_end=0.4"))
"""The spherical case compared with a peer: gamma = 1.4, e0 = 2, t = 0.4, N = 400 on [0, 1.2]; shock at r = 0.822."""

GAMMAS = {"1.4": "physics.gamma=1.4", "5/3": f"physics.gamma={5.0 / 3.0!r}"}


def score(preset: str, overrides: tuple[str, ...]) -> dict:
    tic = time.perf_counter()
    result = run(load_config(preset, list(overrides)))
    row = {"preset": preset, "overrides": list(overrides), "failure": result.failure}
    row.update(result.errors() if result.failure is None else {})
    row["seconds"] = round(time.perf_counter() - tic, 1)
    print(row, flush=True)
    return row


NO_FMA = "--xla_cpu_max_isa=AVX"
"""The XLA flag that keeps the compiled CPU code from fusing multiply-adds (AVX has none)."""


def score_without_fma(preset: str, overrides: tuple[str, ...]) -> dict:
    """`score` in a child process whose XLA compiles without fused multiply-adds."""
    env = dict(os.environ, XLA_FLAGS=f"{os.environ.get('XLA_FLAGS', '')} {NO_FMA}".strip())
    cmd = [sys.executable, "-m", "pgamr_jax.bench.studies.sedov_scan", "--row", preset, *overrides]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    row = json.loads(out.stdout.strip().splitlines()[-1]) | {"xla_flags": NO_FMA}
    print(row, flush=True)
    return row


def jf1uids_radial(preset: str, overrides: tuple[str, ...]) -> dict:
    """jf1uids' 1D mode of the preset's symmetry (planar: Cartesian with a reflecting wall at r = 0; spherical;
    it has no 1D cylindrical mode) on the same grid and initial state (e0 in the first cell), scored like ours."""
    import jax.numpy as jnp
    import jf1uids as jf
    from jf1uids.option_classes.simulation_config import (
        CARTESIAN,
        CYLINDRICAL,
        DOUBLE_PRECISION,
        OPEN_BOUNDARY,
        REFLECTIVE_BOUNDARY,
        SPHERICAL,
        BoundarySettings1D,
        SnapshotSettings,
    )

    cfg = load_config(preset, list(overrides))
    problem = build(cfg)
    geo = problem.geometry
    gamma = cfg.physics.gamma
    s = problem.initial
    rho0 = np.asarray(s.rho)
    p0 = np.asarray(s.pressure(problem.params))
    k = problem.scene.k
    # spherical sets its own (reflecting at r = 0, open outside); planar needs them spelled out
    walls = {"boundary_settings": BoundarySettings1D(REFLECTIVE_BOUNDARY, OPEN_BOUNDARY)} if k == 1 else {}
    config = jf.SimulationConfig(
        numerical_precision=DOUBLE_PRECISION,
        geometry={1: CARTESIAN, 2: CYLINDRICAL, 3: SPHERICAL}[k],
        dimensionality=1,
        **walls,
        box_size=float(geo.r_max),
        num_cells=geo.shape[0],
        return_snapshots=True,
        num_snapshots=2,
        snapshot_settings=SnapshotSettings(return_states=False, return_final_state=True),
    )
    params = jf.SimulationParams(C_cfl=0.4, gamma=gamma, t_end=cfg.time.t_end, dt_max=1.0)
    registered = jf.get_registered_variables(config)
    state = jf.construct_primitive_state(
        config,
        registered,
        jnp.asarray(rho0),
        velocity_x=jnp.zeros_like(jnp.asarray(rho0)),
        gas_pressure=jnp.asarray(p0),
    )
    config = jf.finalize_config(config, state.shape)
    tic = time.perf_counter()
    out = jax.block_until_ready(jf.time_integration(state, config, params, registered))
    final = np.asarray(out.final_state)
    rho, u, p = (final[i] for i in (registered.density_index, registered.velocity_index, registered.pressure_index))
    r = np.asarray(geo.centres(0)).ravel()
    ex_rho, ex_u, ex_p = problem.scene.exact(geo, cfg.time.t_end, gamma)
    shock = sedov_shock(cfg.time.t_end, gamma, problem.scene.k, problem.scene.e0, problem.scene.rho0)
    vol = np.asarray(geo.volumes(0))
    err = metrics.blast_metrics(
        r,
        rho,
        np.asarray(ex_rho),
        (u, np.asarray(ex_u)[0]),
        (p, np.asarray(ex_p)),
        vol,
        geo.dr,
        shock.radius,
        shock.rho,
    )
    row = {"preset": preset, "overrides": list(overrides), "code": "jf1uids", "failure": None, **err}
    row["notes"] = f"jf1uids 1D, k = {k}: HLL, MUSCL, minmod, cfl 0.4, float64 (its defaults)"
    row["seconds"] = round(time.perf_counter() - tic, 1)
    print(row, flush=True)
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scan", action="store_true", help="scan c_q, c_l on the spherical peer case")
    parser.add_argument("--peer", action="store_true", help="jf1uids on the spherical peer case")
    parser.add_argument("--two-d", type=int, default=0, metavar="N", help="sedov_2d at N^2 (200: the preset)")
    parser.add_argument("--row", nargs="+", metavar="ARG", help=argparse.SUPPRESS)  # one run, its row on stdout
    args = parser.parse_args()
    if args.row:
        print(json.dumps(score(args.row[0], tuple(args.row[1:]))))
        return
    rows = [score(*PEER_CASE)]
    radial = list(itertools.product(("sedov_planar", "sedov_cylindrical", "sedov_spherical"), GAMMAS.items()))
    for preset, (label, gamma) in radial:
        rows.append(score(preset, (gamma,)) | {"gamma": label})
    if args.two_d:
        two_d = ("sedov_2d", (f"grid.n=[{args.two_d}, {args.two_d}]",))
        rows.append(score(*two_d))
        rows.append(score_without_fma(*two_d))
    if args.scan:
        for c_q, c_l in itertools.product([0.25, 0.5, 1.0], [0.0, 0.1, 0.5]):
            rows.append(score(PEER_CASE[0], PEER_CASE[1] + (f"viscosity.c_q={c_q}", f"viscosity.c_l={c_l}")))
    if args.peer:
        rows.append(jf1uids_radial(*PEER_CASE))
        for preset, (label, gamma) in radial:
            if preset == "sedov_planar":  # jf1uids has no 1D cylindrical mode; spherical is the case above
                rows.append(jf1uids_radial(preset, (gamma,)) | {"gamma": label})
    out = RESULTS / f"sedov_scan-{datetime.date.today().isoformat()}.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(rows, indent=1) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
