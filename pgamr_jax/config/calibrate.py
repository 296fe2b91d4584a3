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
    loss          = "l1_rho"    "l1_rho" (volume-weighted L1 of density) or "rel_l1_rho" (Noh's, r < 0.8)
    weight        = 1.0         weight of this config's run in the loss
    floor         = 1e-3        smallest start value of a coefficient (softplus cannot reach 0)
    segment       = 0           checkpoint segment length of the time loop; 0: every step
    also          = []          further runs: [{config = "NAME or PATH", weight = 1.0, set = ["KEY=VALUE"]}]
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .checks import ConfigError, as_str, as_table, choice, err, integer, join, no_unknown, real

FREE_PARAMS: tuple[str, ...] = ("c_q", "c_l", "g1", "g2", "c_4", "gamma")
"""Coefficients that can be calibrated (the fields of `physics.Params`)."""

LOSSES: tuple[str, ...] = ("l1_rho", "rel_l1_rho")
OPTIMIZERS: tuple[str, ...] = ("adam", "sgd")


@dataclass(frozen=True)
class AlsoRun:
    """A further run in the loss: a config (preset name or path), its weight, and ``--set`` overrides."""

    config: str
    weight: float = 1.0
    set: tuple[str, ...] = ()

    @staticmethod
    def parse(path: str, value: Any) -> AlsoRun:
        table = as_table(path, value)
        no_unknown(table, path, ["config", "weight", "set"])
        if "config" not in table:
            raise err(join(path, "config"), "missing")
        sets = table.get("set", [])
        if not isinstance(sets, (list, tuple)):
            raise err(join(path, "set"), f"expected a list of KEY=VALUE strings, got {sets!r}")
        return AlsoRun(
            as_str(join(path, "config"), table["config"]),
            real(gt=0)(join(path, "weight"), table.get("weight", 1.0)),
            tuple(as_str(f"{join(path, 'set')}[{i}]", s) for i, s in enumerate(sets)),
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
    """l1_rho (volume-weighted L1 of density) or rel_l1_rho (Noh's, r < 0.8)"""
    weight: float = 1.0
    """weight of this config's run in the loss, > 0"""
    floor: float = 1e-3
    """smallest start value of a coefficient (softplus cannot reach 0), > 0"""
    segment: int = 0
    """checkpoint segment length of the time loop; 0: every step"""
    also: tuple[AlsoRun, ...] = ()
    """further runs: [{config = "NAME or PATH", weight = 1.0, set = ["KEY=VALUE"]}]"""

    @staticmethod
    def parse(value: Mapping[str, Any]) -> CalibrateConfig:
        table = as_table("calibrate", value)
        names = [
            "params",
            "iterations",
            "learning_rate",
            "optimizer",
            "loss",
            "weight",
            "floor",
            "segment",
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
        return CalibrateConfig(
            params=checked,
            iterations=integer(ge=1)("calibrate.iterations", table.get("iterations", d.iterations)),
            learning_rate=real(gt=0)("calibrate.learning_rate", table.get("learning_rate", d.learning_rate)),
            optimizer=choice(OPTIMIZERS)("calibrate.optimizer", table.get("optimizer", d.optimizer)),
            loss=choice(LOSSES)("calibrate.loss", table.get("loss", d.loss)),
            weight=real(gt=0)("calibrate.weight", table.get("weight", d.weight)),
            floor=real(gt=0)("calibrate.floor", table.get("floor", d.floor)),
            segment=integer(ge=0)("calibrate.segment", table.get("segment", d.segment)),
            also=tuple(AlsoRun.parse(f"calibrate.also[{i}]", a) for i, a in enumerate(also)),
        )


__all__ = ["FREE_PARAMS", "LOSSES", "OPTIMIZERS", "AlsoRun", "CalibrateConfig", "ConfigError"]
