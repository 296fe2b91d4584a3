"""The compiled time loop and the unphysical-state guard.

A run is a few jit-compiled segments (for progress and snapshots); inside a segment the steps are one loop, `advance`,
never a Python call per step. Fixed dt and CFL dt are two step-size rules of that loop (`TimeControl.step_size`), and
one condition and body run under a kind per use: a plain `lax.while_loop` for forward runs, equinox's checkpointed while
loop for reverse-mode gradients (calibration), so production runs and gradients go through the same code in both modes.
After every step a guard checks the new state: the first step that produces rho <= 0, p < 0, a non-finite value, a
particle moving one cell or more, or a non-positive particle volume is recorded (step, time, cell, what) and the state
of the step before is kept, so the driver can stop with a clear message and the last good state.

In CFL mode the time step is the driver's choice, so a step the guard rejects is first retried from the same
state with dt halved, a bounded number of times (`TimeControl.max_halvings`), inside the compiled loop; only a
step that no halving cures stops the run. The acoustic limit is taken from the state at the start of the step and
cannot see what the step's own stages do (a light gas accelerated by a pressure jump in the first step, an
expansion into near vacuum): the retry covers that. The retries are counted in the carry (`retried_steps`,
`retries`). A fixed dt is the user's: a failed step stops the run at once.
"""

from __future__ import annotations

import math
from typing import Literal

import equinox as eqx
import equinox.internal as eqxi
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

from .hierarchy import Levels
from .physics import Params
from .state import State
from .step import MAX_DISPLACEMENT_CELLS, StepInfo
from .stepper import AbstractStepper
from .xla_options import compile_lowered

Stepper = AbstractStepper
"""What the loop advances: one level, the two-level hierarchy, or their decomposed forms."""

FAILURES = {
    1: "non-finite value",
    2: "density <= 0",
    3: "pressure < 0",
    4: f"a particle would move {MAX_DISPLACEMENT_CELLS} cell or more in one step (reduce dt or cfl)",
    5: "particle volume <= 0 (Lagrangian CFL: dt |div u| too large)",
}


class Status(eqx.Module):
    """Where the run stands: ok, or the first failure (code, step, time, level, flat cell index, and how many
    times dt had been halved for the failing step)."""

    code: Int[Array, ""]
    step: Int[Array, ""]
    time: Float[Array, ""]
    cell: Int[Array, ""]
    level: Int[Array, ""]
    halvings: Int[Array, ""]

    @property
    def ok(self) -> Bool[Array, ""]:
        return self.code == 0


class Carry(eqx.Module):
    """The loop carry: state, time, step count, status, the largest displacement seen (in cells), and the
    retries of CFL mode: `halvings` of dt for the step being tried (0 for a fresh step), `retried_steps` (steps
    taken only after at least one halving) and `retries` (rejected tries in all); `heat_flux_capped_steps`: per
    level, the steps taken in which its heat flux's conductivity was capped at its stability limit (`StepInfo`)."""

    state: State | Levels
    t: Float[Array, ""]
    step: Int[Array, ""]
    status: Status
    max_displacement: Float[Array, ""]
    halvings: Int[Array, ""]
    retried_steps: Int[Array, ""]
    retries: Int[Array, ""]
    heat_flux_capped_steps: Int[Array, " levels"]

    @staticmethod
    def start(state: State | Levels, t0: float = 0.0, step0: int = 0) -> Carry:
        """A fresh carry; a restart passes the snapshot's time and step count."""
        dtype = levels_of(state)[0].rho.dtype
        zero_i = jnp.zeros((), jnp.int32)
        status = Status(zero_i, zero_i, jnp.zeros((), dtype), zero_i, zero_i, zero_i)
        t, step = jnp.asarray(t0, dtype), jnp.asarray(step0, jnp.int32)
        capped = jnp.zeros(len(levels_of(state)), jnp.int32)
        return Carry(state, t, step, status, jnp.zeros((), dtype), zero_i, zero_i, zero_i, capped)


def levels_of(state: State | Levels) -> tuple[State, ...]:
    """The per-level states: one for a single level, (coarse, fine) for two."""
    return (state,) if isinstance(state, State) else (state.coarse, state.fine)


def _first_bad(state: State | Levels, params: Params, info, guarded=None) -> tuple[Array, Array, Array]:
    """Failure code, level and flat cell index of the first violated check (0 if none). `guarded`: per level, the
    cells checked (a mask, or None for all; default all)."""
    zero = jnp.zeros((), jnp.int32)
    code = cell = level = zero

    def checks(rho, p, mom):
        finite = jnp.isfinite(rho) & jnp.isfinite(p)
        for k in range(mom.shape[0]):  # unrolled: a reduction over the short component axis is slow on CPU
            finite = finite & jnp.isfinite(mom[k])
        return [(1, ~finite), (2, rho <= 0.0), (3, p < 0.0)]

    def locate(fields):
        """The first failing check's code and flat cell, once one has failed: argmax is a variadic reduction,
        slow on CPU, so it runs in this branch only, not in every step. From the fields, not the masks, which as
        the branch's operands would be materialised every step."""
        c_lev, i_lev = zero, zero
        for c, bad in reversed(checks(*fields)):
            hit = jnp.any(bad)
            c_lev = jnp.where(hit, c, c_lev)
            i_lev = jnp.where(hit, jnp.argmax(bad.ravel()).astype(jnp.int32), i_lev)
        return c_lev, i_lev

    levels = levels_of(state)
    guarded = (None,) * len(levels) if guarded is None else guarded
    for lev, st in reversed(list(enumerate(levels))):
        fields = (st.rho, st.pressure(params), st.mom)
        if guarded[lev] is not None:
            # an unguarded cell's values are replaced before they are read: a state at rest there for the checks
            keep = guarded[lev]
            fields = (jnp.where(keep, fields[0], 1.0), jnp.where(keep, fields[1], 1.0), jnp.where(keep, fields[2], 0.0))
        (_, nonfinite), (_, empty), (_, negative) = checks(*fields)
        failed = jnp.any(nonfinite | empty | negative)
        c_lev, i_lev = jax.lax.cond(failed, locate, lambda _: (zero, zero), fields)
        code = jnp.where(failed, c_lev, code)
        cell = jnp.where(failed, i_lev, cell)
        level = jnp.where(failed, lev, level)
    move = info.max_displacement >= MAX_DISPLACEMENT_CELLS
    code = jnp.where(move, 4, code)
    code = jnp.where(info.min_jacobian <= 0.0, 5, code)
    code = jnp.where(~jnp.isfinite(info.max_displacement), 1, code)
    return code, level, cell


def _level_bits(flags: Int[Array, ""], levels: int) -> Int[Array, " levels"]:
    """Bit l of `flags` as entry l, for each of `levels` levels."""
    return (flags >> jnp.arange(levels, dtype=jnp.int32)) & 1


def guarded_step(solver: Stepper, params: Params, carry: Carry, dt, check=None, retry=False) -> Carry:
    """One step; on failure keep the old state and record the failure (only the first one counts).

    `solver` is anything with `step(params, state, t, dt) -> (state, info)`, info with the fields of StepInfo
    (and optionally `guarded(state)`, the cells the guard checks per level: `AbstractStepper.guarded`);
    `check(new, params, info) -> (code, level, cell)` finds the failure (default: the checks of the level states
    and of StepInfo). `retry` (a bool, possibly traced): a failure is not recorded but counted as a rejected
    try (`carry.halvings` goes up by one, the caller retries with a smaller dt); a good step resets it.

    The step runs in a `lax.cond` on the carry's status: after a failure nothing more is computed, and the new
    state is a buffer that the checks and the keep-the-old-state select read, for the reason given at
    `remesh.computed_apart` (XLA fused the final remesh into each reader: the checks cost a quarter of a 512^2
    step on CPU, a few per cent in the cond). Not `computed_apart` itself: its predicate is a NaN probe and its
    other branch poisons the outputs; here the other branch is the skip after a failure.
    """
    dtype = carry.max_displacement.dtype

    def stepped(state):
        new, info = solver.step(params, state, carry.t, dt)
        capped = jnp.asarray(getattr(info, "heat_flux_capped", 0), jnp.int32)  # a stepper's own info may lack it
        return new, StepInfo(jnp.asarray(info.max_displacement, dtype), jnp.asarray(info.min_jacobian, dtype), capped)

    def skipped(state):
        return state, StepInfo(jnp.zeros((), dtype), jnp.ones((), dtype), jnp.zeros((), jnp.int32))

    new, info = jax.lax.cond(carry.status.ok, stepped, skipped, carry.state)
    if check is None:
        guarded = solver.guarded(new) if hasattr(solver, "guarded") else None
        code, level, cell = _first_bad(new, params, info, guarded)
    else:
        code, level, cell = check(new, params, info)
    good = (code == 0) & carry.status.ok
    state = jax.tree.map(lambda a, b: jnp.where(good, a, b), new, carry.state)
    rejected = carry.status.ok & (code != 0) & retry
    capped = _level_bits(info.heat_flux_capped, carry.heat_flux_capped_steps.size)
    fresh_failure = carry.status.ok & (code != 0) & ~rejected
    status = jax.tree.map(
        lambda a, b: jnp.where(fresh_failure, a, b),
        Status(code, carry.step + 1, carry.t + dt, cell, level, carry.halvings),
        carry.status,
    )
    return Carry(
        state,
        jnp.where(good, carry.t + dt, carry.t),
        jnp.where(good, carry.step + 1, carry.step),
        status,
        jnp.where(good, jnp.maximum(carry.max_displacement, info.max_displacement), carry.max_displacement),
        jnp.where(rejected, carry.halvings + 1, jnp.where(good, 0, carry.halvings)),
        carry.retried_steps + (good & (carry.halvings > 0)).astype(jnp.int32),
        carry.retries + rejected.astype(jnp.int32),
        carry.heat_flux_capped_steps + jnp.where(good, capped, 0),
    )


class TimeControl(eqx.Module):
    """Fixed dt, or dt = cfl * acoustic limit; `t_end` is reached exactly (the last step is shortened).

    The two are step-size rules of one loop (`advance`, through `step_size`). `max_halvings`: in CFL mode, how
    many times a rejected step is retried with dt halved before the run stops (dt can shrink by 2^max_halvings for
    one step; the next step starts again from the CFL limit). `max_steps` bounds the steps of a CFL run.
    """

    t_end: float = eqx.field(static=True)
    dt: float | None = eqx.field(static=True, default=None)
    cfl: float | None = eqx.field(static=True, default=None)
    max_steps: int = eqx.field(static=True, default=10_000_000)
    max_halvings: int = eqx.field(static=True, default=6)

    def __check_init__(self):
        if (self.dt is None) == (self.cfl is None):
            raise ValueError("time: give exactly one of dt and cfl")

    def fixed_steps(self, t0: float = 0.0) -> int:
        """Number of steps of a fixed-dt run from t0 to t_end."""
        assert self.dt is not None
        return max(1, math.ceil((self.t_end - t0) / self.dt - 1e-9))

    @property
    def step_bound(self) -> int:
        """The most steps a run can take: the fixed-dt step count, or `max_steps` in CFL mode."""
        return self.fixed_steps() if self.dt is not None else self.max_steps

    def step_size(self, solver: Stepper, params: Params, c: Carry) -> tuple[Array, Array | bool]:
        """The next try's dt and whether a rejected try may be retried.

        Fixed dt: step k is at k dt from t = 0 (the last one lands on t_end) and a failure stops the run. CFL:
        cfl times the acoustic limit of the state at the start of the step (clipped at t_end), halved once per
        rejected try of this step, retried while fewer than `max_halvings` halvings have been made.
        """
        if self.dt is not None:
            return jnp.where(c.step == self.fixed_steps() - 1, self.t_end - c.t, self.dt), False
        dt = jnp.minimum(self.cfl * solver.stable_dt(params, c.state), self.t_end - c.t)
        return jnp.ldexp(dt, -c.halvings), c.halvings < self.max_halvings


LoopKind = Literal["lax", "checkpointed"]


def advance(
    solver: Stepper,
    params: Params,
    carry: Carry,
    tc: TimeControl,
    until_step=None,
    until_t=None,
    *,
    kind: LoopKind = "lax",
    checkpoints: int | None = None,
    check=None,
) -> Carry:
    """The time loop: guarded steps of `tc.step_size` until the first failure, step `until_step` or time
    `until_t` (defaults: the end of the run), whichever comes first.

    One loop for every use, the same condition and body with a `kind` per use: "lax" (a plain `lax.while_loop`; forward
    runs and forward-mode differentiation) or "checkpointed" (equinox's checkpointed while loop for reverse mode, with
    `checkpoints` stored states, by default one per step of a fixed-dt run). A CFL run is differentiable like a fixed-dt
    one: its dt depends on the state, so the derivative of dt flows through (the step count is piecewise constant, as in
    any such run). A rejected CFL try is one iteration (the carry keeps the old state and counts the halving), so a
    retry needs no inner loop. Only t_end clips a step, so the segmentation (progress, snapshots) never changes the
    result.
    `check` replaces the guard's failure test (see `guarded_step`).
    """
    until_step = tc.step_bound if until_step is None else until_step
    until_t = tc.t_end if until_t is None and tc.dt is None else until_t

    def cond(c: Carry):
        go = c.status.ok & (c.step < until_step)
        return go if until_t is None else go & (c.t < until_t)

    def body(c: Carry):
        dt, retry = tc.step_size(solver, params, c)
        return guarded_step(solver, params, c, dt, check, retry)

    if kind == "lax":  # what equinox's "lax" kind lowers to, without its step counter in the carry
        return jax.lax.while_loop(cond, body, carry)
    if checkpoints is None and tc.dt is not None:
        checkpoints = tc.step_bound
    carry = perturbed_from_the_start(carry, params, cfl=tc.dt is None)
    return eqxi.while_loop(cond, body, carry, kind=kind, max_steps=tc.step_bound, checkpoints=checkpoints)


def perturbed_from_the_start(carry: Carry, params: Params, cfl: bool) -> Carry:
    """The carry with the leaves that one step makes depend on the coefficients (the state and the largest
    displacement; in CFL mode the time and a failure's time too, through dt) times an exact one that depends on
    them, so the values keep their bits.

    Equinox's checkpointed loop finds which leaves of the carry are perturbed by a fixed point, linearising the whole
    body once per round: from an unperturbed initial state that takes a round per link of the chain (the state, then
    what the state sets). Perturbed from the start, the first round is the last."""
    coefficients = [x for x in jax.tree.leaves(params) if jnp.issubdtype(x.dtype, jnp.inexact)]
    if not coefficients:
        return carry
    one = 1.0 + 0.0 * sum(jnp.sum(x) for x in coefficients)

    def seeded(x):
        return x * one.astype(x.dtype) if jnp.issubdtype(x.dtype, jnp.inexact) else x

    out = eqx.tree_at(lambda c: (c.state, c.max_displacement), carry, replace_fn=lambda x: jax.tree.map(seeded, x))
    if cfl:
        out = eqx.tree_at(lambda c: (c.t, c.status.time), out, replace_fn=seeded)
    return out


advance_jit = eqx.filter_jit(advance)
"""`advance` compiled as one program (what `simulate` lowers; the stops are traced, so segments reuse it)."""


def failure_message(status: Status, shapes: tuple[int, ...] | tuple[tuple[int, ...], ...]) -> str | None:
    """A one-line description of a recorded failure, or None if the run is fine. `shapes`: the grid shape of
    each level (or the one level's shape)."""
    code = int(status.code)
    if code == 0:
        return None
    level = int(status.level)
    shape = shapes if isinstance(shapes[0], int) else shapes[level]
    cell = tuple(int(i) for i in np.unravel_index(int(status.cell), shape))
    where = f"cell {cell}" if code in (1, 2, 3) else "particles near the failing region"
    halvings = int(status.halvings)
    tried = f" (still so with dt halved {halvings} times)" if halvings else ""
    return (
        f"unphysical state at step {int(status.step)}, t = {float(status.time):.6g}, level {level}, "
        f"{where}: {FAILURES[code]}{tried}"
    )


class RunTimings(eqx.Module):
    """Wall-clock figures of a run: compile (first segment's lowering + compilation) and steady run time."""

    compile_s: float = eqx.field(static=True)
    wall_s: float = eqx.field(static=True)


def simulate(
    solver: Stepper,
    params: Params,
    state: State | Levels,
    tc: TimeControl,
    *,
    t0: float = 0.0,
    step0: int = 0,
    segments: int = 1,
    every: float | None = None,
    on_segment=None,
) -> tuple[Carry, RunTimings]:
    """Run from (t0, step0) to tc.t_end in compiled segments; stops at the first failure.

    Segments end every `every` (time; snapshots) if given, else there are `segments` equal ones (progress).
    `on_segment(carry)` is called after each. A segment never clips a step (cfl) nor moves the step grid
    (fixed dt: step k is at k dt from t = 0), so segmentation and restarts reproduce an uninterrupted run bit
    for bit. Compilation is done ahead of time (with `xla_options`) and timed apart from the steady run.
    """
    import time

    carry = Carry.start(state, t0, step0)
    dtype = carry.t.dtype
    if tc.dt is not None:
        n_steps = tc.fixed_steps(0.0)
        if every is not None:
            stops = sorted(
                {min(math.ceil(j * every / tc.dt - 1e-9), n_steps) for j in range(1, math.ceil(tc.t_end / every) + 1)}
                | {n_steps}
            )
        else:
            length = math.ceil((n_steps - step0) / segments)
            stops = [min(step0 + j * length, n_steps) for j in range(1, segments + 1)]
        stops = [(k, None) for k in stops if k > step0] or [(n_steps, None)]
    else:
        if every is not None:
            targets = [j * every for j in range(1, math.ceil(tc.t_end / every - 1e-9) + 1) if j * every > t0]
            targets = [min(x, tc.t_end) for x in targets] or [tc.t_end]
            if targets[-1] < tc.t_end:
                targets.append(tc.t_end)
        else:
            targets = list(np.linspace(t0, tc.t_end, segments + 1)[1:])
        stops = [(None, target) for target in targets]

    def args(stop):
        """Fixed dt stops at a step, CFL at a time: traced, so one program serves every segment. The other stop
        is left to `advance` (a CFL run's step bound stays a constant of the program)."""
        k, t = stop
        k = None if k is None else jnp.asarray(k, jnp.int32)
        return solver, params, carry, tc, k, None if t is None else jnp.asarray(t, dtype)

    tic = time.perf_counter()
    compiled = compile_lowered(advance_jit.lower(*args(stops[0])))
    compile_s = time.perf_counter() - tic
    tic = time.perf_counter()
    for stop in stops:
        carry = compiled(*args(stop))
        jax.block_until_ready(carry)
        if on_segment is not None:
            on_segment(carry)
        if not bool(carry.status.ok) or int(carry.step) >= tc.step_bound:
            break
    return carry, RunTimings(compile_s, time.perf_counter() - tic)
