"""From a validated config to a finished run: build the objects, run the compiled loop, report.

This is the one place that turns config strings into numerics objects (geometry, boundaries, kernel, scheme,
scene), and the Python API that the CLI and notebooks share: `build(cfg)`, `run(cfg)` -> `Result`.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from matplotlib.figure import Figure

from . import io, metrics, plots
from .config import MAPPED_GEOMETRIES, Config, ConfigError, config_to_toml
from .driver import Carry, RunTimings, Stepper, TimeControl, failure_message, levels_of, simulate
from .exact import SedovFunctions, noh_jump, sedov_shock
from .geometry import Cartesian, Polar, Radial
from .geometry.base import AbstractGeometry
from .hierarchy import Levels, TwoLevel, block_axes
from .kernels import CubicBSpline, MPrime4
from .limiting import EXCHANGE, PositiveRemesher
from .physics import Params
from .precision_check import CURE, warn_if_unresolved
from .remesh import AbstractRemesher, KernelRemesher
from .rk import SCHEMES
from .scenes import EntropyWave, IsentropicVortex, Noh, Riemann, Riemann2D, Sedov, ShuOsher
from .scenes.base import AbstractScene
from .scenes.noh import radius_and_direction, symmetry_of
from .sharding import ShardedLevel, ShardedTwoLevel, decompose, decompose_two
from .state import State
from .step import LevelSolver


def make_geometry(cfg: Config) -> AbstractGeometry:
    g = cfg.grid
    if g.geometry in ("cartesian1d", "cartesian2d"):
        return Cartesian(tuple(g.n), tuple(g.lo), tuple(g.hi))
    if g.geometry == "radial1d":
        return Radial(g.n[0], g.r_max, g.k)
    if g.geometry == "polar2d":
        return Polar(g.n[0], g.n_theta, g.r_max)
    raise NotImplementedError(f"grid.geometry: '{g.geometry}' is not implemented yet")


def make_scene(cfg: Config, geometry: AbstractGeometry) -> AbstractScene:
    p = dict(cfg.scene.params)
    name = cfg.scene.name

    def state(t):
        return (float(t["rho"]), float(t["u"]), float(t["p"]))

    def quad(t):
        return (float(t["rho"]), float(t["u"]), float(t["v"]), float(t["p"]))

    if name == "riemann":
        return Riemann(state(p["left"]), state(p["right"]), float(p["x0"]))
    if name == "shu_osher":
        return ShuOsher(p["amplitude"], p["wavenumber"], p["x0"])
    if name == "riemann2d":
        return Riemann2D(quad(p["ne"]), quad(p["nw"]), quad(p["sw"]), quad(p["se"]), tuple(p["split"]))
    if name == "entropy_wave":
        box = (tuple(cfg.grid.lo), tuple(cfg.grid.hi))  # the domain, also for a fine block's geometry
        return EntropyWave(p["rho0"], p["amplitude"], p["u"], p["v"], p["p"], int(p["periods"]), box)
    if name == "noh":
        return Noh(p["rho0"], p["u0"], p["p0"], symmetry_of(geometry))
    if name == "sedov":
        k = symmetry_of(geometry)
        SedovFunctions(cfg.physics.gamma, k)  # refuses a gamma without a standard similarity solution
        return Sedov(p["rho0"], p["e0"], p["p0"], int(p["cells"]), k)
    if name == "isentropic_vortex":
        box = (tuple(cfg.grid.lo), tuple(cfg.grid.hi))
        return IsentropicVortex(p["beta"], p["u_inf"], p["v_inf"], tuple(p["centre"]), box)
    raise NotImplementedError(f"scene.name: '{name}' is not implemented yet")


REMESHERS: dict[str, AbstractRemesher] = {
    "mp4": KernelRemesher(MPrime4()),
    "bspline4": KernelRemesher(CubicBSpline()),
    "mp4_positive": PositiveRemesher(),
    "mp4_limited": PositiveRemesher(bounded=True),
    "mp4_positive_hat": PositiveRemesher(base="hat"),
    "mp4_positive_polar": PositiveRemesher(base=("bspline", "hat")),
    "mp4_limited_mapped": PositiveRemesher(bounded=True, base="hat", diffusion=EXCHANGE),
}
"""`numerics.kernel`: plain M'4; the positive (smoothing) cubic B-spline; M'4 with positivity-preserving flux
correction (B-spline base); the same with local density bounds (no new extrema at contacts); the hat base (rest
states exact on mapped grids, weaker at strong shocks); for polar grids, B-spline in r and hat in theta (no
angular smoothing of Cartesian momentum, which heats converging flow: measured pre-shock e = 0.01 in Noh); local
density bounds on the hat plus a positive exchange of densities (exact at rest on radial and polar grids, where
the B-spline base changes densities near the origin and lets mass in at the outer edge). Every positive remesher
first repairs the particles that the update left below the internal-energy floor (`repair.py`)."""


def positivity_advice(cfg: Config, code: int) -> str | None:
    """What to rerun with when a run whose remeshing has no positivity limiter lost rho > 0 or p >= 0 (failure
    codes 2, 3): plain remeshing stops at step 1 or 2 of strong shocks (123, Toro 3-4, LeBlanc; measured)."""
    if code not in (2, 3) or isinstance(REMESHERS[cfg.numerics.kernel], PositiveRemesher):
        return None
    limited = "mp4_limited_mapped" if cfg.grid.geometry in MAPPED_GEOMETRIES else "mp4_limited"
    return (
        f'numerics.kernel = "{cfg.numerics.kernel}" does not keep rho and p positive at strong shocks: rerun with '
        f"--set numerics.kernel={limited}"
    )


def remesher_for(cfg: Config, geometry: AbstractGeometry) -> AbstractRemesher:
    """`numerics.kernel`'s remesher; a positive one splits its limiter between the axes by their fluxes where the
    geometry asks (polar grids: a symmetric run is then its radial1d model, docs/design-decisions.md)."""
    remesher = REMESHERS[cfg.numerics.kernel]
    if isinstance(remesher, PositiveRemesher) and geometry.limiter_splits_by_flux:
        remesher = dataclasses.replace(remesher, split_by_flux=True)
    return remesher


def dtype_of(cfg: Config):
    return jnp.float64 if cfg.precision.x64 else jnp.float32


def make_params(cfg: Config) -> Params:
    v = cfg.viscosity
    return Params.make(cfg.physics.gamma, v.c_q, v.c_l, v.g1, v.g2, v.c_4, dtype=dtype_of(cfg))


@dataclasses.dataclass(frozen=True)
class Problem:
    """Everything a run needs, built from a config."""

    cfg: Config
    scene: AbstractScene
    solver: Stepper
    params: Params
    time: TimeControl
    initial: State | Levels

    @property
    def whole(self) -> LevelSolver | TwoLevel:
        """The stepper of the whole grid (a decomposed run's solver, undecomposed)."""
        s = self.solver
        if isinstance(s, ShardedLevel):
            return s.solver
        return s.two if isinstance(s, ShardedTwoLevel) else s

    @property
    def levels(self) -> tuple[LevelSolver, ...]:
        """The level solvers, coarse first."""
        s = self.whole
        return (s.coarse, s.fine) if isinstance(s, TwoLevel) else (s,)

    @property
    def owned(self) -> tuple[np.ndarray, ...]:
        """Per level, the cells that belong to the composite solution."""
        s = self.whole
        if isinstance(s, TwoLevel):
            return (np.asarray(s.coarse_owned), np.asarray(s.fine_owned))
        return (np.ones(s.geometry.shape, bool),)

    @property
    def geometry(self) -> AbstractGeometry:
        """The coarse (or only) level's geometry: the whole domain."""
        return self.levels[0].geometry

    @property
    def substeps(self) -> tuple[int, ...]:
        """Steps each level takes per step of the run."""
        s = self.whole
        return (1, s.time_ratio) if isinstance(s, TwoLevel) else (1,)


def build(cfg: Config) -> Problem:
    """Turn a config into numerics objects. Needs jax's x64 flag set as cfg.precision asks (see `set_precision`)."""
    if cfg.precision.x64 and not jax.config.jax_enable_x64:
        raise RuntimeError("precision.x64 = true but jax_enable_x64 is off: call pgamr_jax.set_precision(cfg)")
    geometry = make_geometry(cfg)
    scene = make_scene(cfg, geometry)
    solver = LevelSolver(geometry, scene.boundaries(geometry), remesher_for(cfg, geometry), SCHEMES[cfg.numerics.rk])
    params = make_params(cfg)
    tc = TimeControl(t_end=cfg.time.t_end, dt=cfg.time.dt, cfl=cfg.time.cfl)
    if cfg.refinement is None:
        stepper, initial, split = solver, scene.initial(geometry, params), decompose
    else:
        ref = cfg.refinement
        stepper = TwoLevel.build(solver, block_axes(geometry, tuple(ref.extent), ref.ratio))
        initial, split = stepper.initial(lambda g: scene.initial(g, params)), decompose_two
    if cfg.devices > 1:
        try:
            stepper = split(stepper, cfg.devices)
        except ValueError as err:
            raise ConfigError(err) from None
        initial = stepper.place(initial)
    return Problem(cfg, scene, stepper, params, tc, initial)


def set_precision(cfg: Config) -> None:
    """Set jax's float64 flag as the config asks (the library never does it on import)."""
    jax.config.update("jax_enable_x64", bool(cfg.precision.x64))


@dataclasses.dataclass(frozen=True)
class Result:
    """A finished (or stopped) run: final state, time, steps, timings, failure message (None if fine)."""

    problem: Problem
    carry: Carry
    timings: RunTimings
    failure: str | None
    start_step: int = 0

    @property
    def state(self) -> State | Levels:
        return self.carry.state

    @property
    def states(self) -> tuple[State, ...]:
        """Per-level states, coarse first."""
        return levels_of(self.carry.state)

    @property
    def time(self) -> float:
        return float(self.carry.t)

    @property
    def steps(self) -> int:
        return int(self.carry.step)

    def exact(self, level: int = 0):
        """Exact primitives (rho, u, p) on a level at the final time, or None."""
        p = self.problem
        return p.scene.exact(p.levels[level].geometry, self.time, p.cfg.physics.gamma)

    def composite(self, fn) -> np.ndarray:
        """fn(level index, state, geometry) -> cell array, over the owned cells of every level, concatenated."""
        parts = []
        for k, (solver, st, own) in enumerate(zip(self.problem.levels, self.states, self.problem.owned, strict=True)):
            parts.append(np.asarray(fn(k, st, solver.geometry))[..., own])
        return np.concatenate(parts, axis=-1)

    def errors(self) -> dict[str, float]:
        """The error metrics that the scene supports, over the composite solution (empty without an exact one)."""
        if self.exact() is None:
            return {}
        exact = [self.exact(k) for k in range(len(self.problem.levels))]
        vol = self.composite(lambda k, s, g: g.volumes(0))
        params = self.problem.params
        if isinstance(self.problem.scene, Noh):
            return self._noh_errors(exact)
        if isinstance(self.problem.scene, Sedov):
            return self._sedov_errors(exact)
        pick = self.composite
        return {
            "l1_rho": metrics.l1(pick(lambda k, s, g: s.rho), pick(lambda k, s, g: exact[k][0]), vol),
            "l1_u": metrics.l1(pick(lambda k, s, g: s.velocity()), pick(lambda k, s, g: exact[k][1]), vol[None]),
            "l1_p": metrics.l1(pick(lambda k, s, g: s.pressure(params)), pick(lambda k, s, g: exact[k][2]), vol),
        }

    def _noh_errors(self, exact) -> dict[str, float]:
        scene, levels = self.problem.scene, self.problem.levels
        jump = noh_jump(self.problem.cfg.physics.gamma, scene.rho0, scene.u0, scene.p0, scene.k)
        pre = scene.rho0 * (1.0 + scene.u0 / jump.speed) ** (scene.k - 1)
        finest = levels[-1].geometry
        h = getattr(finest, "dr", None) or min(finest.spacing)
        polar = isinstance(finest, Polar)
        out = metrics.noh_metrics(
            self.composite(lambda k, s, g: radius_and_direction(g.centres(0))[0]),
            self.composite(lambda k, s, g: s.rho),
            self.composite(lambda k, s, g: exact[k][0]),
            self.composite(lambda k, s, g: g.volumes(0)),
            h,
            jump.rho,
            pre,
            rings=False,
        )
        if finest.ndim == 2:  # symmetry of each level's whole grid
            out["asymmetry"] = max(metrics.asymmetry(np.asarray(s.rho), polar) for s in self.states)
        return out

    def _sedov_errors(self, exact) -> dict[str, float]:
        scene, finest = self.problem.scene, self.problem.levels[-1].geometry
        if len(self.problem.levels) > 1:
            pick = self.composite
        else:  # keep the grid's shape (the 2D metrics read its symmetry)
            pick = lambda fn: np.asarray(fn(0, self.states[0], finest))  # noqa: E731

        def out_dir(g):
            return np.asarray(radius_and_direction(g.centres(0))[1])

        r = pick(lambda k, s, g: radius_and_direction(g.centres(0))[0])
        u_r = pick(lambda k, s, g: np.sum(np.asarray(s.velocity()) * out_dir(g), axis=0))
        u_r_ex = pick(lambda k, s, g: np.sum(exact[k][1] * out_dir(g), axis=0))
        shock = sedov_shock(self.time, self.problem.cfg.physics.gamma, scene.k, scene.e0, scene.rho0)
        h = getattr(finest, "dr", None) or min(finest.spacing)
        return metrics.blast_metrics(
            r,
            pick(lambda k, s, g: s.rho),
            pick(lambda k, s, g: exact[k][0]),
            (u_r, u_r_ex),
            (pick(lambda k, s, g: s.pressure(self.problem.params)), pick(lambda k, s, g: exact[k][2])),
            pick(lambda k, s, g: g.volumes(0)),
            h,
            shock.radius,
            shock.rho,
        )

    def cell_updates_per_s(self) -> float:
        p = self.problem
        per_step = sum(int(np.prod(lv.geometry.shape)) * n for lv, n in zip(p.levels, p.substeps, strict=True))
        return per_step * (self.steps - self.start_step) / max(self.timings.wall_s, 1e-12)

    def level_data(self) -> tuple[io.LevelData, ...]:
        """Every level's fields, coordinates, owned mask and conserved state (for restarts)."""
        return tuple(self._level_data(k) for k in range(len(self.problem.levels)))

    def _level_data(self, k: int) -> io.LevelData:
        p = self.problem
        geo = p.levels[k].geometry
        s = self.states[k]
        x = np.asarray(geo.centres(0))
        if isinstance(geo, Radial):
            coords = {"r": x[0]}
        elif isinstance(geo, Polar):
            theta = np.broadcast_to(np.arctan2(x[1], x[0]) % (2 * np.pi), geo.shape)
            coords = {"x": x[0], "y": x[1], "r": np.hypot(x[0], x[1]), "theta": theta}
        else:
            coords = {"x": x[0]} if geo.ndim == 1 else {"x": x[0], "y": x[1]}
        return io.LevelData(
            geometry=geo.name,
            rho=np.asarray(s.rho),
            p=np.asarray(s.pressure(p.params)),
            e=np.asarray(s.internal_energy(p.params)),
            u=np.moveaxis(np.asarray(s.velocity()), 0, -1),
            volume=np.asarray(geo.volumes(0)),
            owned=p.owned[k],
            coords=coords,
            conserved={"rho": np.asarray(s.rho), "mom": np.asarray(s.mom), "ener": np.asarray(s.ener)},
        )

    def fields(self, level: int = 0) -> dict[str, np.ndarray]:
        """A level's cell fields as numpy: rho, u (trailing axis = component), p, e, volume, owned, and the
        cell-centre coordinates (x; x, y; r; r, theta, as the geometry has them)."""
        d = self.level_data()[level]
        return {"rho": d.rho, "u": d.u, "p": d.p, "e": d.e, "volume": d.volume, "owned": d.owned, **d.coords}

    def summary(self) -> dict:
        """The summary.json contents (timings, errors, status)."""
        return summary(self)

    def figures(self) -> dict[str, Figure]:
        """The run's figures by file name (what `write_outputs` saves), for display in a notebook."""
        return figures(self)

    def plot(self) -> Figure:
        """The main figure: rho, u, p, e against x or r with the exact solution (1D, and 2D Noh), else the
        density map."""
        figs = self.figures()
        return figs.get("profiles.png", figs.get("density.png"))

    def write(self, out_dir: str | os.PathLike) -> list[Path]:
        """final.h5 (or last_good.h5), summary.json and the figures in out_dir, as `pgamr run` writes them."""
        return write_outputs(self, out_dir)

    def snapshot(self) -> io.Snapshot:
        cfg = self.problem.cfg
        return io.Snapshot(
            self.time,
            self.steps,
            cfg.scene.name,
            cfg.physics.gamma,
            config_to_toml(cfg),
            self.level_data(),
        )


class RestartError(ValueError):
    """A restart file that does not fit the config (other scene, geometry or grid) or lacks the solver state."""


def restart_state(problem: Problem, path: str | os.PathLike) -> tuple[State | Levels, float, int]:
    """The state, time and step count stored in a snapshot, checked against the problem."""
    snap = io.read_snapshot(path)
    cfg = problem.cfg
    shapes = tuple(lv.geometry.shape for lv in problem.levels)
    names = tuple(lv.geometry.name for lv in problem.levels)
    held = tuple(lv.rho.shape for lv in snap.levels)
    if snap.scene != cfg.scene.name or tuple(lv.geometry for lv in snap.levels) != names or held != shapes:
        raise RestartError(
            f"restart: {path} holds a '{snap.scene}' run on {snap.levels[0].geometry} with levels {list(held)}, "
            f"the config is '{cfg.scene.name}' on {names[0]} with levels {list(shapes)}"
        )
    dtype = dtype_of(cfg)
    states = []
    for k, level in enumerate(snap.levels):
        if level.conserved is None:
            raise RestartError(f"restart: {path} carries no solver state (group level{k}/conserved)")
        c = level.conserved
        states.append(State(*(jnp.asarray(c[q], dtype) for q in ("rho", "mom", "ener"))))
    state = states[0] if len(states) == 1 else Levels(*states)
    return state, float(snap.time), int(snap.step)


def run(
    cfg: Config,
    *,
    progress: bool = False,
    segments: int | None = None,
    restart: str | os.PathLike | None = None,
    snapshot_dir: str | os.PathLike | None = None,
) -> Result:
    """Build and run a config (optionally from a restart snapshot); never raises on an unphysical state
    (see Result.failure). With output.every and a snapshot_dir, writes snap_<step>.h5 every `every`. Warns
    (`precision_check.PrecisionWarning`) when the precision cannot resolve the starting state's internal energy,
    and then says so in a failure message too."""
    problem = build(cfg)
    state, t0, step0 = problem.initial, 0.0, 0
    if restart is not None:
        state, t0, step0 = restart_state(problem, restart)
        if isinstance(problem.solver, ShardedLevel | ShardedTwoLevel):
            state = problem.solver.place(state)
    check_fixed_dt(problem, state)
    unresolved = warn_if_unresolved(levels_of(state)) if jax.process_count() == 1 else None
    n_seg = segments if segments is not None else (20 if progress else 1)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(
            total=cfg.time.t_end,
            unit="t",
            leave=False,
            disable=None,
            bar_format="{l_bar}{bar}| t = {n:.4g}/{total:.4g} [{elapsed}<{remaining}]",
        )
    every = cfg.output.every if snapshot_dir is not None else None

    def on_segment(c: Carry):
        if bar is not None:
            bar.n = float(c.t)
            bar.refresh()
        if every is not None and bool(c.status.ok) and float(c.t) < cfg.time.t_end:
            snap = Result(problem, gathered(c), RunTimings(0.0, 0.0), None).snapshot()
            if jax.process_index() == 0:
                io.write_snapshot(Path(snapshot_dir) / f"snap_{int(c.step):06d}.h5", snap)

    carry, timings = simulate(
        problem.solver,
        problem.params,
        state,
        problem.time,
        t0=t0,
        step0=step0,
        segments=n_seg,
        every=every,
        on_segment=on_segment,
    )
    if bar is not None:
        bar.close()
    failure = failure_message(carry.status, tuple(lv.geometry.shape for lv in problem.levels))
    if failure is not None and unresolved is not None:
        failure = f"{failure}; {unresolved}: {CURE}"
    advice = positivity_advice(cfg, int(carry.status.code)) if failure is not None else None
    if advice is not None:
        failure = f"{failure}; {advice}"
    return Result(problem, gathered(carry), timings, failure, step0)


def gathered(carry: Carry) -> Carry:
    """The carry with a state spread over several hosts gathered on each (a one-host state is returned as is)."""
    leaves = jax.tree.leaves(carry.state)
    if all(a.is_fully_addressable for a in leaves):
        return carry
    from jax.experimental import multihost_utils

    state = jax.tree.map(jnp.asarray, multihost_utils.process_allgather(carry.state, tiled=True))
    return dataclasses.replace(carry, state=state)


def check_fixed_dt(problem: Problem, state: State | Levels) -> None:
    """Refuse a fixed dt that moves particles a cell or more in the first step (bad input, not a failed run)."""
    dt = problem.time.dt
    if dt is None:
        return
    for k, (solver, st, sub) in enumerate(zip(problem.levels, levels_of(state), problem.substeps, strict=True)):
        still = jnp.zeros_like(st.rho)
        cells = float(dt / sub / solver.geometry.stable_dt(st.velocity(), still))
        if cells >= 1.0:
            where = f" on level {k}" if len(problem.levels) > 1 else ""
            raise ValueError(
                f"time.dt: {dt:g} moves particles {cells:.3g} cells in the first step{where}; it must be < 1 cell "
                f"(dt < {dt / cells:.3g})"
            )


def summary(result: Result) -> dict:
    """The summary.json contract."""
    p = result.problem
    return {
        "scene": p.cfg.scene.name,
        "geometry": p.geometry.name,
        "levels": len(p.levels),
        "cells": int(sum(np.prod(lv.geometry.shape) for lv in p.levels)),
        "cells_per_level": [int(np.prod(lv.geometry.shape)) for lv in p.levels],
        "steps": result.steps,
        "t_end": result.time,
        "t_end_requested": p.cfg.time.t_end,
        "wall_s": result.timings.wall_s,
        "compile_s": result.timings.compile_s,
        "cell_updates_per_s": result.cell_updates_per_s(),
        "precision": "float64" if p.cfg.precision.x64 else "float32",
        "device": jax.devices()[0].device_kind,
        "devices": p.cfg.devices,
        "max_displacement_cells": float(result.carry.max_displacement),
        "retried_steps": int(result.carry.retried_steps),
        "retries": int(result.carry.retries),
        "errors": result.errors() if result.failure is None else {},
        "status": "ok" if result.failure is None else "failed",
        "failure": result.failure,
    }


def write_outputs(result: Result, out_dir: str | os.PathLike) -> list[Path]:
    """final.h5 (or last_good.h5 after a failure), summary.json and PNG figures; returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    h5 = out / ("final.h5" if result.failure is None else "last_good.h5")
    io.write_snapshot(h5, result.snapshot())
    written.append(h5)
    js = out / "summary.json"
    tmp = js.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(summary(result), indent=2) + "\n")
    os.replace(tmp, js)
    written.append(js)
    for name, fig in figures(result).items():
        plots.save(fig, out / name)
        written.append(out / name)
    return written


def _specific_energy(p, rho, gamma):
    """Exact e for the figures; left out (NaN) where the exact density vanishes (the Sedov centre, e -> inf)."""
    tiny = rho < 1e-6 * np.max(rho)
    return np.where(tiny, np.nan, p / ((gamma - 1.0) * np.where(tiny, 1.0, rho)))


def figures(result: Result) -> dict[str, Figure]:
    """The run's figures by file name: profiles.png (1D; 2D Noh and Sedov: every cell against r, coloured by
    level, with the interface) and density maps (2D)."""
    p = result.problem
    gamma = p.cfg.physics.gamma
    data = result.level_data()
    n_levels = len(data)
    owned = p.owned
    cells = "+".join("x".join(map(str, lv.geometry.shape)) for lv in p.levels)
    title = f"{p.cfg.scene.name}, t = {result.time:.4g}, {cells} cells"
    exact_levels = [result.exact(k) for k in range(n_levels)]
    has_exact = exact_levels[0] is not None
    sizes = [int(np.count_nonzero(o)) for o in owned]
    masks = [np.repeat(np.arange(n_levels) == k, sizes) for k in range(n_levels)] if n_levels > 1 else None

    def composite(get):
        return np.concatenate([np.asarray(get(k, d))[o] for k, (d, o) in enumerate(zip(data, owned, strict=True))])

    def exact_fields(u_of):
        if not has_exact:
            return None
        rho = composite(lambda k, d: exact_levels[k][0])
        pe = composite(lambda k, d: exact_levels[k][2])
        u = composite(lambda k, d: u_of(d, np.asarray(exact_levels[k][1])))
        return {"rho": rho, "u": u, "p": pe, "e": _specific_energy(pe, rho, gamma)}

    written: dict[str, Figure] = {}
    geo = p.geometry
    if geo.ndim == 1:
        key = "r" if "r" in data[0].coords else "x"
        xs = composite(lambda k, d: d.coords[key])
        fields = {q: composite(lambda k, d, q=q: getattr(d, q)) for q in ("rho", "p", "e")}
        fields["u"] = composite(lambda k, d: d.u[..., 0])
        return {
            "profiles.png": plots.profiles_figure(
                xs,
                fields,
                exact=exact_fields(lambda d, u: u[0]),
                title=title,
                xlabel=key,
                markers_by_level=masks,
                interfaces=_interfaces(xs, masks),
            )
        }
    if isinstance(p.scene, Noh | Sedov):  # radially symmetric scenes: every cell against r
        r = composite(lambda k, d: np.hypot(d.coords["x"], d.coords["y"]))

        def radial(d, u):  # u: (..., 2) Cartesian components, trailing
            xy = np.stack([d.coords["x"], d.coords["y"]], axis=-1)
            return np.sum(u * xy, axis=-1) / np.maximum(np.hypot(d.coords["x"], d.coords["y"]), 1e-300)

        fields = {"rho": composite(lambda k, d: d.rho), "u": composite(lambda k, d: radial(d, d.u))}
        fields["p"] = composite(lambda k, d: d.p)
        fields["e"] = composite(lambda k, d: d.e)
        edges = _interfaces(r, masks) if isinstance(geo, Polar) else []  # a disc block: one interface radius
        written["profiles.png"] = plots.scatter_radial_figure(
            r,
            fields,
            exact=exact_fields(lambda d, u: radial(d, np.moveaxis(u, 0, -1))),
            title=title,
            level_masks=masks,
            interface_r=edges[0] if edges else None,
        )
    for k, d in enumerate(data):
        lv_geo = p.levels[k].geometry
        ex = exact_levels[k]
        x, y = d.coords["x"], d.coords["y"]
        j = 0 if isinstance(lv_geo, Polar) else lv_geo.shape[1] // 2
        s_cut = np.hypot(x[:, j], y[:, j]) if isinstance(lv_geo, Polar) else x[:, j]
        cut = (s_cut, d.rho[:, j], None if ex is None else ex[0][:, j])
        written["density.png" if k == 0 else f"density_level{k}.png"] = plots.map_figure(
            x,
            y,
            d.rho,
            title=f"{title}, level {k}" if n_levels > 1 else title,
            cut=cut,
            cut_label="r (along the first theta column)" if isinstance(lv_geo, Polar) else f"y = {y[0, j]:.4g}",
        )
    return written


def _interfaces(x: np.ndarray, masks: list[np.ndarray] | None) -> list[float]:
    """Positions between the points of different levels (sorted by x): the fine/coarse interfaces."""
    if masks is None:
        return []
    level = np.argmax(np.stack(masks), axis=0)
    order = np.argsort(x, kind="stable")
    xs, lv = x[order], level[order]
    change = np.nonzero(lv[1:] != lv[:-1])[0]
    return [float(0.5 * (xs[i] + xs[i + 1])) for i in change]
