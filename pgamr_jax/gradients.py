"""Differentiable runs: losses over whole runs that `jax.grad` goes through, with bounded memory.

A loss runs the production loop (`driver.advance`) with its checkpointed kind: equinox's checkpointed while
loop, which keeps `checkpoints` states and recomputes the steps between them in reverse mode (by default one
state per step of a fixed-dt run, and recomputes one step at a time). Fixed dt and CFL dt both work: in CFL mode
the derivative of dt (through the acoustic limit of the state) is part of the gradient. Forward mode
(`jax.jvp`) needs the plain kind, "lax". The loop is written against a *stepper* (`stepper.AbstractStepper`),
so a multilevel hierarchy plugs in.

The guard of the production loop runs inside (`driver.guarded_step`): a failed step keeps the old state and is
recorded in `carry.status`; a loss over a failed run is finite but meaningless, so callers must read the status.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from .driver import Carry, LoopKind, TimeControl, advance, levels_of
from .hierarchy import Levels
from .physics import Params
from .state import State


def segment_checkpoints(n_steps: int, segment: int | None) -> int | None:
    """The checkpoints that keep as many states as segments of `segment` steps did (n / L + L; None or
    L >= n: one per step)."""
    if segment is None or segment >= n_steps:
        return None
    if segment < 1:
        raise ValueError(f"segment: must be >= 1, got {segment}")
    return min(n_steps, math.ceil(n_steps / segment) + segment)


def sqrt_checkpoints(n_steps: int) -> int:
    """The checkpoints of segments of about sqrt(n) steps, which minimise the states kept (2 sqrt(n))."""
    return segment_checkpoints(n_steps, max(1, round(math.sqrt(n_steps)))) or n_steps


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
    """loss(params) -> (scalar, final carry): initial state -> run from t = 0 to t_end -> metric of the final
    state.

    Every piece is swappable: `stepper` (a level or a hierarchy), `initial` (params -> state), `metric`
    (state -> scalar). `kind` and `checkpoints` are those of `driver.advance`: "checkpointed" for reverse mode,
    "lax" for forward mode and plain evaluation.
    """

    stepper: Any
    initial: Callable[[Params], Any]
    metric: Callable[[Any], Array]
    time: TimeControl
    checkpoints: int | None = eqx.field(static=True, default=None)
    kind: LoopKind = eqx.field(static=True, default="checkpointed")

    def __call__(self, params: Params) -> tuple[Float[Array, ""], Carry]:
        carry = Carry.start(self.initial(params))
        carry = advance(self.stepper, params, carry, self.time, kind=self.kind, checkpoints=self.checkpoints)
        return self.metric(carry.state), carry
