"""A finished (or stopped) run: its state, per-level fields, exact solution, errors and outputs.

Error metrics are the scene's (`AbstractScene.errors`); summary, figures and files are written by `report.py`.
"""

from __future__ import annotations

import dataclasses
import functools
import os
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .. import io
from ..config import config_to_toml
from ..driver import Carry, RunTimings, levels_of
from ..geometry.base import AbstractGeometry
from ..hierarchy import Levels
from ..state import State
from .problem import Problem
from .report import figures, summary, write_outputs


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

    @functools.cached_property
    def placement(self) -> tuple[tuple[AbstractGeometry, ...], tuple[np.ndarray, ...]]:
        """Per level, the geometry of the cells the final state holds and the cells it owns
        (`AbstractStepper.placed`)."""
        return self.problem.solver.placed(self.carry.state)

    @property
    def time(self) -> float:
        return float(self.carry.t)

    @property
    def steps(self) -> int:
        return int(self.carry.step)

    def exact(self, level: int = 0):
        """Exact primitives (rho, u, p) on a level at the final time, or None."""
        p = self.problem
        return p.scene.exact(self.placement[0][level], self.time, p.cfg.physics.gamma)

    def composite(self, fn) -> np.ndarray:
        """fn(level index, state, geometry) -> cell array, over the owned cells of every level, concatenated."""
        parts = []
        geos, owned = self.placement
        for k, (geo, st, own) in enumerate(zip(geos, self.states, owned, strict=True)):
            parts.append(np.asarray(fn(k, st, geo))[..., own])
        return np.concatenate(parts, axis=-1)

    def errors(self) -> dict[str, float]:
        """The error metrics that the scene supports (`AbstractScene.errors`), over the composite solution; empty
        without an exact solution."""
        if self.exact() is None:
            return {}
        return self.problem.scene.errors(self)

    def cell_updates_per_s(self) -> float:
        p = self.problem
        per_step = sum(int(np.prod(lv.geometry.shape)) * n for lv, n in zip(p.levels, p.substeps, strict=True))
        return per_step * (self.steps - self.start_step) / max(self.timings.wall_s, 1e-12)

    def level_data(self) -> tuple[io.LevelData, ...]:
        """Every level's fields, coordinates, owned mask and conserved state (for restarts)."""
        return tuple(self._level_data(k) for k in range(len(self.problem.levels)))

    def _level_data(self, k: int) -> io.LevelData:
        p = self.problem
        geo, owned = self.placement[0][k], self.placement[1][k]
        s = self.states[k]
        return io.LevelData(
            geometry=geo.name,
            rho=np.asarray(s.rho),
            p=np.asarray(s.pressure(p.params)),
            e=np.asarray(s.internal_energy(p.params)),
            u=np.moveaxis(np.asarray(s.velocity()), 0, -1),
            volume=np.asarray(geo.volumes(0)),
            owned=owned,
            coords=geo.output_coords(),
            conserved={"rho": np.asarray(s.rho), "mom": np.asarray(s.mom), "ener": np.asarray(s.ener)},
            nodes=geo.output_nodes(),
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
