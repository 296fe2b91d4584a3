"""What the time loop drives: one interface for a level, the two-level hierarchies and their decomposed forms.

The loop (`driver`), the differentiable losses (`gradients`), the run report and the calibration only ever ask a
stepper to step, to give its stable dt, and to describe its levels (solvers coarse first, the cells each owns in
the composite solution, where a state's levels lie, the steps each takes per step of the run) and to lay a state
out on its devices. Each stepper says this about itself, so nothing outside it tells the kinds apart.
"""

from __future__ import annotations

import abc
from typing import TYPE_CHECKING, Any

import equinox as eqx
import numpy as np

if TYPE_CHECKING:
    from .geometry.base import AbstractGeometry
    from .physics import Params
    from .step import LevelSolver, StepInfo


class AbstractStepper(eqx.Module):
    """One step of the whole run and the static description of its levels."""

    @abc.abstractmethod
    def step(self, params: Params, state: Any, t, dt) -> tuple[Any, StepInfo]:
        """The state after one step of size dt from time t, and what the guard reads of the step."""

    @abc.abstractmethod
    def stable_dt(self, params: Params, state: Any):
        """The acoustic (CFL 1) time step of the state; the loop multiplies it by the CFL number."""

    @property
    @abc.abstractmethod
    def levels(self) -> tuple[LevelSolver, ...]:
        """The level solvers of the whole grid, coarse first (a decomposed level's undecomposed solver)."""

    @property
    @abc.abstractmethod
    def owned(self) -> tuple[np.ndarray, ...]:
        """Per level, the cells that belong to the composite solution."""

    def placed(self, state: Any) -> tuple[tuple[AbstractGeometry, ...], tuple[np.ndarray, ...]]:
        """Per level of a concrete state: the geometry of the cells it holds and the cells it owns in the composite
        solution. The static ones (`levels`, `owned`), unless placement is data (`adaptive.AdaptiveTwoLevel`)."""
        return tuple(lv.geometry for lv in self.levels), self.owned

    def guarded(self, state: Any) -> tuple[Any, ...]:
        """Per level of a state after a step, the cells whose values the next step reads (a boolean mask, or None for
        all): the guard checks these only. A fine level's zone 2 is overwritten from the coarse level before it is
        read, so what a sub-step left there (the fine scheme run up to the array's edge) is not part of the run."""
        return (None,) * len(self.levels)

    @property
    @abc.abstractmethod
    def substeps(self) -> tuple[int, ...]:
        """Per level, the steps it takes per step of the run."""

    @abc.abstractmethod
    def place(self, state: Any) -> Any:
        """The state laid out on the stepper's devices (as it is, on one device)."""
