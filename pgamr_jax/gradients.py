"""Differentiable runs: a fixed-dt time loop that `jax.grad` and `jax.jvp` go through, with bounded memory.

The production loop (`driver.advance_fixed_until`) is a `while_loop`, which reverse mode cannot differentiate.
Here a run of n steps is a `lax.scan`, and every step is `jax.checkpoint`-ed: reverse mode keeps one state per
step and recomputes one step at a time, instead of storing every intermediate of every stage, which takes more
memory and time (docs/design-decisions.md, "Differentiable runs are a scan with every step checkpointed"). With
`segment = L` the steps are also grouped into checkpointed segments of L steps: then it keeps one state per
segment plus the L states of the segment being differentiated, O(n / L + L) states (L ~ sqrt(n) is best), for
one more forward pass. Both are plain scans, so forward mode (`jax.jvp`) works too. The loop is written against
a *stepper*: anything with `step(params, state, t, dt) -> (state, info)`, as `LevelSolver` is, so a multilevel
hierarchy plugs in.

The guard of the production loop runs inside (`driver.guarded_step`): a failed step keeps the old state and is
recorded in `carry.status`; a loss over a failed run is finite but meaningless, so callers must read the status.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, Protocol

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .driver import Carry, TimeControl, guarded_step, levels_of
from .hierarchy import Levels
from .physics import Params
from .state import State


class Stepper(Protocol):
    """One step of a level (or of a hierarchy of levels)."""

    def step(self, params: Params, state: Any, t, dt) -> tuple[Any, Any]: ...


def rollout(
    stepper: Stepper,
    params: Params,
    state: Any,
    tc: TimeControl,
    *,
    segment: int | None = None,
    check: Callable | None = None,
) -> Carry:
    """Run from t = 0 to tc.t_end in fixed steps of tc.dt (the last one shortened to land on t_end).

    Differentiable in `params` and `state` in both modes. `segment`: None (or >= the step count) checkpoints
    every step (memory: n states); L > 0 also checkpoints segments of L steps (memory: n / L + L states, one
    more forward pass). `check` replaces the guard's failure test (see `driver.guarded_step`).
    """
    if tc.dt is None:
        raise ValueError("time: a differentiable run needs a fixed dt (the number of steps must be static)")
    n = tc.fixed_steps()

    @functools.partial(jax.checkpoint, prevent_cse=False)  # inside a scan CSE cannot undo the remat
    def one(c: Carry, k):
        dt_k = jnp.where(k == n - 1, tc.t_end - c.t, tc.dt)
        return guarded_step(stepper, params, c, dt_k, check), None

    def steps(c: Carry, ks):
        return jax.lax.scan(one, c, ks)[0]

    carry = Carry.start(state)
    ks = jnp.arange(n, dtype=jnp.int32)
    if segment is None or segment >= n:
        return steps(carry, ks)
    if segment < 1:
        raise ValueError(f"segment: must be >= 1, got {segment}")
    full = (n // segment) * segment
    seg = jax.checkpoint(lambda c, kk: (steps(c, kk), None), prevent_cse=False)
    carry, _ = jax.lax.scan(seg, carry, ks[:full].reshape(-1, segment))
    if full < n:
        carry = jax.checkpoint(steps, prevent_cse=False)(carry, ks[full:])
    return carry


def sqrt_segment(n_steps: int) -> int:
    """The segment length that minimises the states kept (n / L + L): about sqrt(n)."""
    return max(1, round(float(np.sqrt(n_steps))))


class PrimitiveInitial(eqx.Module):
    """An initial state given by primitives (rho, u, p) per level: its conserved form depends on params (gamma),
    and rho, u, p are arrays that gradients can reach too. One level gives a State, two give Levels."""

    levels: tuple[tuple[Array, Array, Array], ...]

    @staticmethod
    def of(state: State | Levels, params: Params) -> PrimitiveInitial:
        return PrimitiveInitial(tuple((s.rho, s.velocity(), s.pressure(params)) for s in levels_of(state)))

    def __call__(self, params: Params) -> State | Levels:
        states = [State.from_primitives(params, *prim) for prim in self.levels]
        return states[0] if len(states) == 1 else Levels(*states)


class DensityL1(eqx.Module):
    """sum over levels and cells of weights |rho - target|: with weights V / sum V over the composite solution
    (each level's owned cells), the volume-weighted L1 of density; with V / rho_exact / sum V over r < 0.8, Noh's
    relative L1. The target is fixed (the exact solution at t_end)."""

    weights: tuple[Float[Array, " *grid"], ...]
    targets: tuple[Float[Array, " *grid"], ...]

    def __call__(self, state: State | Levels) -> Float[Array, ""]:
        terms = [
            jnp.sum(w * jnp.abs(s.rho - t))
            for w, t, s in zip(self.weights, self.targets, levels_of(state), strict=True)
        ]
        return sum(terms[1:], terms[0])


class RunLoss(eqx.Module):
    """loss(params) -> (scalar, final carry): initial state -> differentiable run -> metric of the final state.

    Every piece is swappable: `stepper` (a level or a hierarchy), `initial` (params -> state), `metric`
    (state -> scalar).
    """

    stepper: Any
    initial: Callable[[Params], Any]
    metric: Callable[[Any], Array]
    time: TimeControl
    segment: int | None = eqx.field(static=True, default=None)

    def __call__(self, params: Params) -> tuple[Float[Array, ""], Carry]:
        carry = rollout(self.stepper, params, self.initial(params), self.time, segment=self.segment)
        return self.metric(carry.state), carry
