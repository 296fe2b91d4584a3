"""The run: restart from a snapshot, the compiled loop with progress and snapshots, the failure message."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import jax
import jax.numpy as jnp

from .. import io
from ..adaptive import AdaptiveTwoLevel
from ..config import Config
from ..driver import Carry, RunTimings, failure_message, levels_of, simulate
from ..errors import InputError
from ..hierarchy import Levels
from ..precision_check import CURE, warn_if_unresolved
from ..state import State
from .problem import Problem, build, dtype_of, positivity_advice
from .result import Result


class RestartError(InputError):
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
    if isinstance(problem.solver, AdaptiveTwoLevel):
        fine = snap.levels[1]
        state = problem.solver.restored(*states, fine.coords, fine.owned, int(snap.step))
    else:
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
    written = {step0}  # a CFL step can overshoot several `every` targets: the segments after it end where it did

    def on_segment(c: Carry):
        if bar is not None:
            bar.n = float(c.t)
            bar.refresh()
        if every is not None and bool(c.status.ok) and float(c.t) < cfg.time.t_end and int(c.step) not in written:
            written.add(int(c.step))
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
    """Refuse a fixed dt that moves particles a cell or more in the first step: `InputError` (bad input, not a
    failed run)."""
    dt = problem.time.dt
    if dt is None:
        return
    for k, (solver, st, sub) in enumerate(zip(problem.levels, levels_of(state), problem.substeps, strict=True)):
        still = jnp.zeros_like(st.rho)
        cells = float(dt / sub / solver.geometry.stable_dt(st.velocity(), still))
        if cells >= 1.0:
            where = f" on level {k}" if len(problem.levels) > 1 else ""
            raise InputError(
                f"time.dt: {dt:g} moves particles {cells:.3g} cells in the first step{where}; it must be < 1 cell "
                f"(dt < {dt / cells:.3g})"
            )
