"""The compiled time loop and the unphysical-state guard.

A run is a few jit-compiled segments (for progress and snapshots); inside a segment the steps are a
`lax.scan` (fixed dt) or a `lax.while_loop` (dt from the CFL number), never a Python call per step. After every
step a guard checks the new state: the first step that produces rho <= 0, p < 0, a non-finite value, a particle
moving one cell or more, or a non-positive particle volume is recorded (step, time, cell, what) and the state of
the step before is kept, so the driver can stop with a clear message and the last good state.

In CFL mode the time step is the driver's choice, so a step the guard rejects is first retried from the same
state with dt halved, a bounded number of times (`TimeControl.max_halvings`), inside the compiled loop; only a
step that no halving cures stops the run. The acoustic limit is taken from the state at the start of the step and
cannot see what the step's own stages do (a light gas accelerated by a pressure jump in the first step, an
expansion into near vacuum): the retry covers that. The retries are counted in the carry (`retried_steps`,
`retries`). A fixed dt is the user's: a failed step stops the run at once.
"""

from __future__ import annotations

import math

import equinox as eqx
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
    taken only after at least one halving) and `retries` (rejected tries in all)."""

    state: State | Levels
    t: Float[Array, ""]
    step: Int[Array, ""]
    status: Status
    max_displacement: Float[Array, ""]
    halvings: Int[Array, ""]
    retried_steps: Int[Array, ""]
    retries: Int[Array, ""]

    @staticmethod
    def start(state: State | Levels, t0: float = 0.0, step0: int = 0) -> Carry:
        """A fresh carry; a restart passes the snapshot's time and step count."""
        dtype = levels_of(state)[0].rho.dtype
        zero_i = jnp.zeros((), jnp.int32)
        status = Status(zero_i, zero_i, jnp.zeros((), dtype), zero_i, zero_i, zero_i)
        t, step = jnp.asarray(t0, dtype), jnp.asarray(step0, jnp.int32)
        return Carry(state, t, step, status, jnp.zeros((), dtype), zero_i, zero_i, zero_i)


def levels_of(state: State | Levels) -> tuple[State, ...]:
    """The per-level states: one for a single level, (coarse, fine) for two."""
    return (state,) if isinstance(state, State) else (state.coarse, state.fine)


def _first_bad(state: State | Levels, params: Params, info) -> tuple[Array, Array, Array]:
    """Failure code, level and flat cell index of the first violated check (0 if none)."""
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

    for lev, st in reversed(list(enumerate(levels_of(state)))):
        fields = (st.rho, st.pressure(params), st.mom)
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


def guarded_step(solver: Stepper, params: Params, carry: Carry, dt, check=None, retry=False) -> Carry:
    """One step; on failure keep the old state and record the failure (only the first one counts).

    `solver` is anything with `step(params, state, t, dt) -> (state, info)`, info with the fields of StepInfo;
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
        return new, StepInfo(jnp.asarray(info.max_displacement, dtype), jnp.asarray(info.min_jacobian, dtype))

    def skipped(state):
        return state, StepInfo(jnp.zeros((), dtype), jnp.ones((), dtype))

    new, info = jax.lax.cond(carry.status.ok, stepped, skipped, carry.state)
    code, level, cell = (check or _first_bad)(new, params, info)
    good = (code == 0) & carry.status.ok
    state = jax.tree.map(lambda a, b: jnp.where(good, a, b), new, carry.state)
    rejected = carry.status.ok & (code != 0) & retry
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
    )


class TimeControl(eqx.Module):
    """Fixed dt, or dt = cfl * acoustic limit; `t_end` is reached exactly (the last step is shortened).

    `max_halvings`: in CFL mode, how many times a rejected step is retried with dt halved before the run stops
    (dt can shrink by 2^max_halvings for one step; the next step starts again from the CFL limit).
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


@eqx.filter_jit
def advance_fixed(solver: Stepper, params: Params, carry: Carry, k0, n_steps, tc: TimeControl, length: int):
    """`length` scan steps (global step indices k0 ..); steps at or beyond n_steps do nothing."""
    dt = tc.dt
    t_last = tc.t_end

    def body(c: Carry, k):
        dt_k = jnp.where(k == n_steps - 1, t_last - c.t, dt)  # lands exactly on t_end
        active = (k < n_steps) & c.status.ok
        nxt = guarded_step(solver, params, c, dt_k)
        return jax.tree.map(lambda a, b: jnp.where(active, a, b), nxt, c), None

    ks = k0 + jnp.arange(length)
    carry, _ = jax.lax.scan(body, carry, ks)
    return carry


@eqx.filter_jit
def advance_fixed_until(solver: Stepper, params: Params, carry: Carry, k_stop, n_steps, tc: TimeControl):
    """Fixed-dt steps until step k_stop or the first failure (a while loop: nothing is computed after a failure,
    unlike the scan of `advance_fixed`, which reverse-mode differentiation needs)."""

    def cond(c: Carry):
        return (c.step < k_stop) & c.status.ok

    def body(c: Carry):
        dt_k = jnp.where(c.step == n_steps - 1, tc.t_end - c.t, tc.dt)  # lands exactly on t_end
        return guarded_step(solver, params, c, dt_k)

    return jax.lax.while_loop(cond, body, carry)


@eqx.filter_jit
def advance_cfl(solver: Stepper, params: Params, carry: Carry, t_target, tc: TimeControl, step_cap):
    """Steps of dt = cfl * acoustic limit until t >= t_target, a failure, or step_cap total steps.

    A rejected step is tried again from the same state with dt halved (one loop iteration per try, the count in
    `c.halvings`), up to `tc.max_halvings` times; then the guard's failure stops the run. Only t_end clips a
    step, so the segmentation (progress, snapshots) never changes the result.
    """

    def cond(c: Carry):
        return (c.t < t_target) & c.status.ok & (c.step < step_cap)

    def body(c: Carry):
        dt = jnp.minimum(tc.cfl * solver.stable_dt(params, c.state), tc.t_end - c.t)
        dt = jnp.ldexp(dt, -c.halvings)
        return guarded_step(solver, params, c, dt, retry=c.halvings < tc.max_halvings)

    return jax.lax.while_loop(cond, body, carry)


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
        stops = [k for k in stops if k > step0] or [n_steps]
        k_arg = jnp.asarray(stops[0], jnp.int32)
        tic = time.perf_counter()
        compiled = compile_lowered(advance_fixed_until.lower(solver, params, carry, k_arg, n_steps, tc))
        compile_s = time.perf_counter() - tic
        tic = time.perf_counter()
        for k_stop in stops:
            carry = compiled(solver, params, carry, jnp.asarray(k_stop, jnp.int32), n_steps, tc)
            jax.block_until_ready(carry)
            if on_segment is not None:
                on_segment(carry)
            if not bool(carry.status.ok):
                break
    else:
        if every is not None:
            targets = [j * every for j in range(1, math.ceil(tc.t_end / every - 1e-9) + 1) if j * every > t0]
            targets = [min(x, tc.t_end) for x in targets] or [tc.t_end]
            if targets[-1] < tc.t_end:
                targets.append(tc.t_end)
        else:
            targets = list(np.linspace(t0, tc.t_end, segments + 1)[1:])
        dtype = levels_of(state)[0].rho.dtype
        tic = time.perf_counter()
        lowered = advance_cfl.lower(solver, params, carry, jnp.asarray(targets[0], dtype), tc, tc.max_steps)
        compiled = compile_lowered(lowered)
        compile_s = time.perf_counter() - tic
        tic = time.perf_counter()
        for target in targets:
            carry = compiled(solver, params, carry, jnp.asarray(target, dtype), tc, tc.max_steps)
            jax.block_until_ready(carry)
            if on_segment is not None:
                on_segment(carry)
            if not bool(carry.status.ok) or int(carry.step) >= tc.max_steps:
                break
    return carry, RunTimings(compile_s, time.perf_counter() - tic)
