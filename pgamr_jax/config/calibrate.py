"""The ``[calibrate]`` table of a config: what `pgamr calibrate` minimises, and how.

A calibration config is a run config (its run is the first term of the loss, and its ``[viscosity]`` and
``[physics]`` give the start) plus this table; ``pgamr run`` ignores the table, so ``pgamr run CONFIG`` runs the
starting point. Further runs join the loss through ``also``, sharing the calibrated parameters. Plain Python, built
on `checks`; cross-checks that need the runs (fixed dt, a Noh scene for
``rel_l1_rho``) are done when the objective is built (`calibrate.build_objective`).

Keys (defaults)::

    params        = ["c_q", "c_l", "g1", "g2"]  the coefficients calibrated (also "gamma")
    iterations    = 40          optimiser steps (each one value-and-gradient of the whole loss)
    learning_rate = 0.05        of the optimiser, on the unconstrained variables (see `calibrate.py`)
    optimizer     = "adam"      "adam" or "sgd" (optax)
    loss          = "l1_rho"    "l1_rho" (volume-weighted L1 of density) or "rel_l1_rho" (Noh's, r < 0.8) against
                                the exact solution; "reference": L1 of density against a reference run
    reference     = (none)      the reference run of loss = "reference": {config = "NAME or PATH", set = [...]};
                                without config, this run's own resolved config with the ``set`` overrides
    weight        = 1.0         weight of this config's run in the loss
    floor         = 1e-3        smallest start value of a coefficient (softplus cannot reach 0)
    segment       = 0           checkpoint segment length of the time loop (reverse mode); 0: every step
    derivatives   = "reverse"   "reverse" (one backward pass through a checkpointed loop) or "forward" (one
                                tangent per calibrated coefficient, through the production loop)
    also          = []          further runs: [{config = "NAME or PATH", weight = 1.0, set = ["KEY=VALUE"],
                                loss = (this table's), reference = {...}}]

A reference is typically the same run on a finer grid (``reference = {set = ["grid.n=[400]"]}``): it is run once,
averaged onto the calibrated run's cells, and the loss is the L1 of density against that average
(`calibrate.reference_target`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .checks import ConfigError, as_str, as_table, choice, err, integer, join, no_unknown, real

FREE_PARAMS: tuple[str, ...] = ("c_q", "c_l", "g1", "g2", "c_4", "gamma")
"""Coefficients that can be calibrated (the fields of `physics.Params`)."""

LOSSES: tuple[str, ...] = ("l1_rho", "rel_l1_rho", "reference")
OPTIMIZERS: tuple[str, ...] = ("adam", "sgd")
DERIVATIVES: tuple[str, ...] = ("reverse", "forward")


@dataclass(frozen=True)
class ReferenceRun:
    """The run a ``loss = "reference"`` compares with: a config (None: the calibrated run's own) and overrides."""

    config: str | None = None
    set: tuple[str, ...] = ()

    @staticmethod
    def parse(path: str, value: Any) -> ReferenceRun:
        table = as_table(path, value)
        no_unknown(table, path, ["config", "set"])
        config = table.get("config")
        return ReferenceRun(
            None if config is None else as_str(join(path, "config"), config),
            _sets(join(path, "set"), table.get("set", [])),
        )


def _sets(path: str, sets: Any) -> tuple[str, ...]:
    if not isinstance(sets, (list, tuple)):
        raise err(path, f"expected a list of KEY=VALUE strings, got {sets!r}")
    return tuple(as_str(f"{path}[{i}]", s) for i, s in enumerate(sets))


def _reference(path: str, loss: str, value: Any) -> ReferenceRun | None:
    """The reference of a run whose loss is `loss`: required for "reference", refused otherwise."""
    if value is None:
        if loss == "reference":
            raise err(path, "missing: loss = 'reference' needs a reference run, e.g. {set = ['grid.n=[400]']}")
        return None
    if loss != "reference":
        raise err(path, f"given, but the loss is {loss!r} (a reference run is for loss = 'reference')")
    return ReferenceRun.parse(path, value)


@dataclass(frozen=True)
class AlsoRun:
    """A further run in the loss: a config (preset name or path), its weight, ``--set`` overrides, and its own
    loss (None: the table's) with its reference run."""

    config: str
    weight: float = 1.0
    set: tuple[str, ...] = ()
    loss: str | None = None
    reference: ReferenceRun | None = None

    @staticmethod
    def parse(path: str, value: Any, default_loss: str = "l1_rho") -> AlsoRun:
        table = as_table(path, value)
        no_unknown(table, path, ["config", "weight", "set", "loss", "reference"])
        if "config" not in table:
            raise err(join(path, "config"), "missing")
        loss = table.get("loss")
        loss = None if loss is None else choice(LOSSES)(join(path, "loss"), loss)
        return AlsoRun(
            as_str(join(path, "config"), table["config"]),
            real(gt=0)(join(path, "weight"), table.get("weight", 1.0)),
            _sets(join(path, "set"), table.get("set", [])),
            loss,
            _reference(join(path, "reference"), loss or default_loss, table.get("reference")),
        )


@dataclass(frozen=True)
class CalibrateConfig:
    """``[calibrate]``: the calibrated coefficients, the optimiser, the loss and its further runs."""

    params: tuple[str, ...] = ("c_q", "c_l", "g1", "g2")
    """the coefficients calibrated, from c_q, c_l, g1, g2, c_4, gamma"""
    iterations: int = 40
    """optimiser steps (each one value-and-gradient of the whole loss), >= 1"""
    learning_rate: float = 0.05
    """of the optimiser, on the unconstrained variables, > 0"""
    optimizer: str = "adam"
    """adam or sgd (optax)"""
    loss: str = "l1_rho"
    """l1_rho (volume-weighted L1 of density) or rel_l1_rho (Noh's, r < 0.8) against the exact solution, or
    reference (L1 of density against the reference run, averaged onto this run's cells)"""
    reference: ReferenceRun | None = None
    """the reference run of loss = reference: {config = "NAME or PATH" (default: this run's own config),
    set = ["KEY=VALUE"]}"""
    weight: float = 1.0
    """weight of this config's run in the loss, > 0"""
    floor: float = 1e-3
    """smallest start value of a coefficient (softplus cannot reach 0), > 0"""
    segment: int = 0
    """checkpoint segment length of the time loop (reverse mode); 0: every step"""
    derivatives: str = "reverse"
    """reverse (a backward pass through the checkpointed loop: its cost does not grow with the number of
    coefficients) or forward (a tangent per coefficient through the production loop: no stored states, a shorter
    compile; cheaper for a few coefficients on programs whose backward pass is costly)"""
    also: tuple[AlsoRun, ...] = ()
    """further runs: [{config = "NAME or PATH", weight = 1.0, set = ["KEY=VALUE"], loss, reference}] (loss: this
    table's unless given)"""

    @staticmethod
    def parse(value: Mapping[str, Any]) -> CalibrateConfig:
        table = as_table("calibrate", value)
        names = [
            "params",
            "iterations",
            "learning_rate",
            "optimizer",
            "loss",
            "reference",
            "weight",
            "floor",
            "segment",
            "derivatives",
            "also",
        ]
        no_unknown(table, "calibrate", names)
        d = CalibrateConfig()
        params = table.get("params", list(d.params))
        if not isinstance(params, (list, tuple)) or not params:
            raise err("calibrate.params", f"expected a non-empty list of names, got {params!r}")
        checked = tuple(choice(FREE_PARAMS)(f"calibrate.params[{i}]", p) for i, p in enumerate(params))
        if len(set(checked)) != len(checked):
            raise err("calibrate.params", f"names must not repeat, got {list(checked)!r}")
        also = table.get("also", [])
        if not isinstance(also, (list, tuple)):
            raise err("calibrate.also", f"expected a list of tables, got {also!r}")
        loss = choice(LOSSES)("calibrate.loss", table.get("loss", d.loss))
        return CalibrateConfig(
            params=checked,
            iterations=integer(ge=1)("calibrate.iterations", table.get("iterations", d.iterations)),
            learning_rate=real(gt=0)("calibrate.learning_rate", table.get("learning_rate", d.learning_rate)),
            optimizer=choice(OPTIMIZERS)("calibrate.optimizer", table.get("optimizer", d.optimizer)),
            loss=loss,
            reference=_reference("calibrate.reference", loss, table.get("reference")),
            weight=real(gt=0)("calibrate.weight", table.get("weight", d.weight)),
            floor=real(gt=0)("calibrate.floor", table.get("floor", d.floor)),
            segment=integer(ge=0)("calibrate.segment", table.get("segment", d.segment)),
            derivatives=choice(DERIVATIVES)("calibrate.derivatives", table.get("derivatives", d.derivatives)),
            also=tuple(AlsoRun.parse(f"calibrate.also[{i}]", a, loss) for i, a in enumerate(also)),
        )


__all__ = [
    "DERIVATIVES",
    "FREE_PARAMS",
    "LOSSES",
    "OPTIMIZERS",
    "AlsoRun",
    "CalibrateConfig",
    "ConfigError",
    "ReferenceRun",
]
