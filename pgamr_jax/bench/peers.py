"""Peer codes on our problems, timed like our runs and scored by our exact solutions and metrics.

- pyro2 (`pyro-hydro`, python-hydro/pyro2): the `compressible` solver (unsplit CTU, piecewise-linear with its
  default 4th-order limited slopes, HLLC; numpy and numba, whose JIT makes the first run slower: reported as its
  compile time). Sod is its own problem on an nx x 4 strip (a 1D run of a 2D code: the 4 rows are counted as cells);
  Noh is written here with its public problem API (`Pyro.add_problem`) and a boundary condition registered
  with `pyro.mesh.boundary.define_bc` that fills the ghost cells with the exact time-dependent inflow state, as
  our runs do. x = 0 and y = 0 are its reflecting walls.
- jf1uids (a differentiable JAX finite-volume code) and astronomix, its continuation (the same configuration API;
  its default scheme is now finite-difference WENO, so the finite-volume one is asked for by name): SSP RK2,
  minmod-limited linear reconstruction, HLLC, float64, jit-compiled; the first run compiles, the steady time is the
  best later run. Neither has a time-dependent prescribed-inflow boundary (astronomix's fixed boundary holds a
  constant state), so on Noh their outer boundaries are open (zero gradient): the error that brings in travels
  inward at the inflow speed, 0.6 by t = 0.6, and so reaches the scored region r < 0.8; the record says so, and
  the "box 1.6" runs move the open edges out of its reach. astronomix also runs spherical radial1d problems
  (Sedov) with its 1D spherical scheme, which forces HLL and MUSCL-Hancock.

The peers are optional (`pip install -e ".[bench]"`); a peer that is not installed is skipped by the suite.
Errors come from `reference.errors_of_fields`: the same exact solution and metrics as our own runs.
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.metadata
import importlib.util
import os
import tempfile
import time

import numpy as np

from .cases import Case
from .reference import errors_of_fields, grid_of

AVAILABLE = {"pyro": "pyro", "jf1uids": "jf1uids", "astronomix": "astronomix"}
"""Peer code -> module that must import."""

JAX_FV = ("jf1uids", "astronomix")
"""The JAX finite-volume peers: astronomix is jf1uids continued, with the same configuration API."""

PYRO_SOD_ROWS = 4
"""Rows of pyro's Sod strip (its 4 ghost cells need no more)."""


def installed(code: str) -> bool:
    return importlib.util.find_spec(AVAILABLE[code]) is not None


def run(case: Case) -> dict:
    if case.code == "pyro":
        return _pyro(case)
    if case.code in JAX_FV:
        return _jax_fv(case)
    raise ValueError(f"unknown peer code {case.code!r}")


# -- pyro2 --------------------------------------------------------------------------------------------------------


def _noh_inflow(gamma: float, p0: float):
    """The exact inflow of cold-gas cylindrical Noh (rho = 1 + t / r, u = -r_hat, p = p0 (rho)^gamma) as a pyro
    boundary-condition function (it fills one variable's ghost cells on one edge)."""

    def fill(bc_name, bc_edge, variable, ccdata):
        g = ccdata.grid
        x, y, t = g.x2d, g.y2d, max(ccdata.t, 0.0)  # pyro fills the ghosts once at t = -1 before starting
        r = np.hypot(x, y)
        rho = 1.0 + t / r
        ux, uy = -x / r, -y / r
        values = {
            "density": rho,
            "x-momentum": rho * ux,
            "y-momentum": rho * uy,
            "energy": p0 * rho**gamma / (gamma - 1.0) + 0.5 * rho,
        }
        if variable not in values:
            return
        v = ccdata.get_var(variable)
        sl = (slice(g.ihi + 1, None), slice(None)) if bc_edge == "xrb" else (slice(None), slice(g.jhi + 1, None))
        v[sl] = values[variable][sl]

    return fill


def _noh_init(p0: float):
    def init_data(my_data, rp):
        g = my_data.grid
        gamma = rp.get_param("eos.gamma")
        r = np.hypot(g.x2d, g.y2d)
        r = np.where(r > 0.0, r, 1.0)
        dens = my_data.get_var("density")
        dens[:, :] = 1.0
        my_data.get_var("x-momentum")[:, :] = -g.x2d / r
        my_data.get_var("y-momentum")[:, :] = -g.y2d / r
        my_data.get_var("energy")[:, :] = p0 / (gamma - 1.0) + 0.5

    return init_data


@contextlib.contextmanager
def _scratch_dir():
    """Run inside a temporary directory: pyro writes its parameter file (inputs.auto) to the working directory."""
    old = os.getcwd()
    with tempfile.TemporaryDirectory() as tmp:
        os.chdir(tmp)
        try:
            yield
        finally:
            os.chdir(old)


def _pyro_once(case: Case, cfg) -> tuple[float, float, object]:
    with _scratch_dir():
        return _pyro_in_cwd(case, cfg)


def _pyro_in_cwd(case: Case, cfg) -> tuple[float, float, object]:
    from pyro import Pyro
    from pyro.mesh import boundary

    n = case.n
    common = {
        "driver.tmax": cfg.time.t_end,
        "driver.max_steps": 10**7,
        "driver.verbose": 0,
        "eos.gamma": cfg.physics.gamma,
        "compressible.limiter": 2,
    }
    if case.problem == "sod":
        left, right = cfg.scene.params["left"], cfg.scene.params["right"]
        pyro = Pyro("compressible")
        inputs = {
            **common,
            "mesh.nx": n,
            "mesh.ny": PYRO_SOD_ROWS,
            "mesh.xmax": 1.0,
            "mesh.ymax": PYRO_SOD_ROWS / n,
            "mesh.xlboundary": "outflow",
            "mesh.xrboundary": "outflow",
            "mesh.ylboundary": "periodic",
            "mesh.yrboundary": "periodic",
            "sod.direction": "x",
            "sod.dens_left": left["rho"],
            "sod.dens_right": right["rho"],
            "sod.u_left": left["u"],
            "sod.u_right": right["u"],
            "sod.p_left": left["p"],
            "sod.p_right": right["p"],
        }
        tic = time.perf_counter()
        pyro.initialize_problem("sod", inputs_dict=inputs)
    else:
        p0 = cfg.scene.params["p0"]
        boundary.define_bc("noh_inflow", _noh_inflow(cfg.physics.gamma, p0), is_solid=False)
        pyro = Pyro("compressible")
        pyro.add_problem("noh", _noh_init(p0))
        inputs = {
            **common,
            "mesh.nx": n,
            "mesh.ny": n,
            "mesh.xlboundary": "reflect",
            "mesh.ylboundary": "reflect",
            "mesh.xrboundary": "noh_inflow",
            "mesh.yrboundary": "noh_inflow",
        }
        tic = time.perf_counter()
        pyro.initialize_problem("noh", inputs_dict=inputs)
    setup = time.perf_counter() - tic
    tic = time.perf_counter()
    pyro.run_sim()
    return time.perf_counter() - tic, setup, pyro


def _pyro_fields(pyro, gamma: float):
    dens = np.asarray(pyro.get_var("density").v())
    mx, my = np.asarray(pyro.get_var("x-momentum").v()), np.asarray(pyro.get_var("y-momentum").v())
    ener = np.asarray(pyro.get_var("energy").v())
    u = np.stack([mx / dens, my / dens])
    p = (gamma - 1.0) * (ener - 0.5 * (mx**2 + my**2) / dens)
    return dens, u, p


def _pyro(case: Case) -> dict:
    cfg = grid_of(case)
    walls, cpus, firsts = [], [], []
    for k in range(1 + case.repeats):
        cpu = time.process_time()
        wall, setup, pyro = _pyro_once(case, cfg)
        firsts.append(wall)
        if k > 0 or case.repeats == 0:
            walls.append(wall)
            cpus.append(time.process_time() - cpu)
    first = firsts[0]
    gamma = cfg.physics.gamma
    rho, u, p = _pyro_fields(pyro, gamma)
    if case.problem == "sod":
        j = rho.shape[1] // 2
        rho, u, p = rho[:, j], u[:1, :, j], p[:, j]
    steps = int(pyro.sim.n)
    cells = int(np.prod(pyro.get_var("density").v().shape))
    wall = min(walls)
    return {
        "wall_s": wall,
        "wall_first_s": first,
        "walls_s": walls,
        "cpu_s": min(cpus),
        "compile_s": max(first - wall, 0.0),
        "setup_s": setup,
        "total_first_s": first + setup,
        "steps": steps,
        "cells": cells,
        "cell_updates_per_step": cells,
        "cell_updates_per_s": cells * steps / wall,
        "errors": errors_of_fields(case, rho, u, p, float(pyro.sim.cc_data.t)),
        "status": "ok",
        "failure": None,
        "precision": "float64",
        "device": "cpu (numpy)",
        "levels": 1,
        "t_end": float(pyro.sim.cc_data.t),
        "notes": f"pyro compressible (CTU, limiter 2, {pyro.rp.get_param('compressible.riemann')}), cfl "
        f"{pyro.rp.get_param('driver.cfl')}; compile_s: numba's JIT in the first run",
    }


# -- jf1uids and astronomix ---------------------------------------------------------------------------------------


def _initial_primitives(problem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The problem's state at t = 0 as primitives: its exact solution where it has one at t = 0 (Sod, Noh), else
    the primitives of its initial state (Sedov: the energy deposited in the first cell, as our runs start)."""
    geo, scene, params = problem.geometry, problem.scene, problem.params
    exact = scene.exact(geo, 0.0, problem.cfg.physics.gamma)
    if exact is not None:
        return tuple(np.asarray(a) for a in exact)
    state = scene.initial(geo, params)
    return np.asarray(state.rho), np.asarray(state.velocity()), np.asarray(state.pressure(params))


def _jax_fv_setup(case: Case, cfg):
    """The jf1uids or astronomix (`case.code`) state, configuration, parameters and registry of the case's problem,
    in the configuration both codes share: finite volume, SSP RK2, minmod, HLLC, float64; on a spherical radial1d
    grid (astronomix only) the code's own spherical scheme (it forces HLL and MUSCL-Hancock there)."""
    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp

    jf = importlib.import_module(case.code)
    opts = importlib.import_module(f"{case.code}.option_classes.simulation_config")

    from ..config import load_config
    from ..geometry.radial import Radial
    from ..runner import build

    if case.box != 1.0:  # the same cells on a larger box, so that the open edges are far from the scored region
        m = round(case.box * case.n)
        extra = [f"grid.n={[m] * cfg.grid.n.__len__()}", f"grid.hi={[case.box * h for h in cfg.grid.hi]}"]
        cfg = load_config(case.preset, list(case.overrides) + ["precision.x64=true"] + extra)
    problem = build(cfg)
    geo = problem.geometry
    rho0, u0, p0 = _initial_primitives(problem)
    dim = geo.ndim
    spherical = isinstance(geo, Radial)
    if spherical and (geo.k != 3 or case.code != "astronomix"):
        raise ValueError(f"{case.id}: {case.code} has no radial1d scheme with k = {geo.k}")
    extra_options = {}
    if case.code == "astronomix":  # its default is the finite-difference (WENO) scheme and a GPU-chosen backend
        extra_options = {"solver_mode": opts.FINITE_VOLUME, "backend": opts.NATIVE_JAX}
    if spherical:
        bounds = opts.BoundarySettings1D(jf.REFLECTIVE_BOUNDARY, jf.OPEN_BOUNDARY)
        extra_options["geometry"] = opts.SPHERICAL
        box = float(geo.r_max)
    elif dim == 1:
        bounds = opts.BoundarySettings1D(jf.OPEN_BOUNDARY, jf.OPEN_BOUNDARY)
        box = float(geo.hi[0] - geo.lo[0])
    else:
        side = opts.BoundarySettings1D(jf.REFLECTIVE_BOUNDARY, jf.OPEN_BOUNDARY)
        bounds = opts.BoundarySettings(x=side, y=side)
        box = float(geo.hi[0] - geo.lo[0])
    config = jf.SimulationConfig(
        numerical_precision=opts.DOUBLE_PRECISION,
        dimensionality=dim,
        box_size=box,
        num_cells=geo.shape[0],
        boundary_settings=bounds,
        riemann_solver=jf.HLLC,
        limiter=jf.MINMOD,
        time_integrator=opts.RK2_SSP,
        return_snapshots=True,
        num_snapshots=2,
        snapshot_settings=opts.SnapshotSettings(return_states=False, return_final_state=True),
        **extra_options,
    )
    params = jf.SimulationParams(C_cfl=0.4, gamma=cfg.physics.gamma, t_end=cfg.time.t_end, dt_max=1.0)
    registered = jf.get_registered_variables(config)
    f64 = jnp.float64
    velocity = {"velocity_x": jnp.asarray(u0[0], f64)}
    if dim == 2:
        velocity["velocity_y"] = jnp.asarray(u0[1], f64)
    state = jf.construct_primitive_state(
        config, registered, jnp.asarray(rho0, f64), gas_pressure=jnp.asarray(p0, f64), **velocity
    )
    config = jf.finalize_config(config, state.shape)
    return jf, state, config, params, registered


def _jax_fv_notes(case: Case, config, opts) -> str:
    """What the run used, read back from the finalized configuration (a code may override what was asked)."""
    integrator = "MUSCL-Hancock" if config.time_integrator == opts.MUSCL else "RK2 (SSP)"
    solver = "HLLC" if config.riemann_solver == opts.HLLC else "HLL"
    notes = f"finite volume, {integrator}, piecewise linear, minmod, {solver}, cfl 0.4, float64"
    if config.geometry == opts.SPHERICAL:
        notes += "; spherical 1D (the code forces HLL and MUSCL-Hancock there), reflecting r = 0, open r_max"
    elif case.problem != "sod":
        notes += "; open outer boundaries (" + (
            "no prescribed inflow in jf1uids)"
            if case.code == "jf1uids"
            else "its fixed boundary holds a constant state, not Noh's time-dependent inflow)"
        )
    if case.box != 1.0:
        notes += f"; run on [0, {case.box}]^d at the same cell size, scored on [0, 1]^d (all cells counted)"
    return notes


def _jax_fv(case: Case) -> dict:
    import jax

    cfg = grid_of(case)
    jf, state, config, params, registered = _jax_fv_setup(case, cfg)
    opts = importlib.import_module(f"{case.code}.option_classes.simulation_config")
    tic = time.perf_counter()
    out = jax.block_until_ready(jf.time_integration(state, config, params, registered))
    first = time.perf_counter() - tic
    walls, cpus = [], []
    for _ in range(case.repeats):
        cpu = time.process_time()
        tic = time.perf_counter()
        out = jax.block_until_ready(jf.time_integration(state, config, params, registered))
        walls.append(time.perf_counter() - tic)
        cpus.append(time.process_time() - cpu)
    final = np.asarray(out.final_state)
    steps = int(out.num_iterations)
    rho = final[registered.density_index]
    p = final[registered.pressure_index]
    if config.dimensionality == 1:
        u = final[registered.velocity_index][None]
    else:
        u = np.stack([final[registered.velocity_index.x], final[registered.velocity_index.y]])
    cells = int(np.prod(rho.shape))
    if case.box != 1.0:  # scored on the case's own grid: the first n cells per axis
        keep = (slice(0, case.n),) * rho.ndim
        rho, p, u = rho[keep], p[keep], u[(slice(None),) + keep]
    wall = min(walls) if walls else first
    t_end = float(np.asarray(out.time_points)[-1]) if out.time_points is not None else cfg.time.t_end
    return {
        "wall_s": wall,
        "wall_first_s": first,
        "walls_s": walls,
        "cpu_s": min(cpus) if cpus else None,
        "compile_s": max(first - wall, 0.0),
        "total_first_s": first,
        "steps": steps,
        "cells": cells,
        "cell_updates_per_step": cells,
        "cell_updates_per_s": cells * steps / wall,
        "errors": errors_of_fields(case, rho, u, p, cfg.time.t_end),
        "status": "ok",
        "failure": None,
        "precision": "float64",
        "device": jax.devices()[0].device_kind,
        "levels": 1,
        "t_end": t_end,
        "notes": _jax_fv_notes(case, config, opts),
        "version": importlib.metadata.version(case.code),
    }
