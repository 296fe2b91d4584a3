"""What a scene is: boundary conditions, an initial state and, where one exists, the exact solution.

Scenes are small final Modules built from validated config parameters; each scene file also declares its
`SceneSchema` (``SCHEMA``, or ``SCHEMAS`` for several), which `registry.py` discovers. The initial state is built
once, before the compiled loop, from primitives through `Params` (gamma); the exact solution is numpy, at cell
centres. Error metrics and the kind of figure are the scene's too, so the runner names no scene.
"""

import abc
from typing import ClassVar

import equinox as eqx
import numpy as np

from .. import metrics
from ..boundary import AbstractBoundary
from ..geometry.base import AbstractGeometry
from ..physics import Params
from ..state import State

Primitives = tuple[np.ndarray, np.ndarray, np.ndarray]
"""(rho, u with vector components first, p)."""


class AbstractScene(eqx.Module):
    """A test problem on a given geometry."""

    name: eqx.AbstractClassVar[str]
    radially_symmetric: ClassVar[bool] = False
    """Whether the 2D figures plot every cell against the distance from the origin (`runner.figures`)."""

    @abc.abstractmethod
    def boundaries(self, geometry: AbstractGeometry) -> tuple[tuple[AbstractBoundary, AbstractBoundary], ...]:
        """One (lo, hi) pair of conditions per logical axis."""

    @abc.abstractmethod
    def initial(self, geometry: AbstractGeometry, params: Params) -> State:
        """The state at t = 0 on the interior cells."""

    def exact(self, geometry: AbstractGeometry, t: float, gamma: float) -> Primitives | None:
        """The exact solution at the cell centres at time t, or None where none is known."""
        return None

    def errors(self, result) -> dict[str, float]:
        """The error metrics of a finished run (`runner.Result`) against `exact`: volume-weighted L1 of rho, u
        and p over the composite solution. Called only where an exact solution exists."""
        exact = [result.exact(k) for k in range(len(result.problem.levels))]
        vol = result.composite(lambda k, s, g: g.volumes(0))
        params, pick = result.problem.params, result.composite
        return {
            "l1_rho": metrics.l1(pick(lambda k, s, g: s.rho), pick(lambda k, s, g: exact[k][0]), vol),
            "l1_u": metrics.l1(pick(lambda k, s, g: s.velocity()), pick(lambda k, s, g: exact[k][1]), vol[None]),
            "l1_p": metrics.l1(pick(lambda k, s, g: s.pressure(params)), pick(lambda k, s, g: exact[k][2]), vol),
        }


def centres(geometry: AbstractGeometry) -> np.ndarray:
    """Interior cell centres as numpy (vector components first)."""
    return np.asarray(geometry.centres(0))
