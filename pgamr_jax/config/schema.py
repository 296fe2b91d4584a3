"""What a scene declares to the config edge: its parameters, defaults, geometries, checks and how it is built.

Each scene file (`pgamr_jax/scenes/<x>.py`) holds a :class:`SceneSchema`; the scenes package discovers them
(`scenes/registry.py`), so `pgamr scenes`, the loader and the configuration reference read the scene files
themselves instead of a table of names kept here. Plain Python; the ``build`` hook is the scene file's own.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from .checks import Check, as_table, err, no_unknown, plain, real, record

if TYPE_CHECKING:  # annotations only: the tables build on the schemas, not the other way
    from .tables import GridConfig

__all__ = ["REQUIRED", "STATE_1D", "STATE_2D", "ParamSpec", "SceneSchema", "inside_axis0", "inside_box"]


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


REQUIRED: Any = _Required()
"""Default marker of a scene parameter that must be given."""


@dataclass(frozen=True)
class ParamSpec:
    """One scene parameter: default (or ``REQUIRED``), checker and a one-line doc."""

    default: Any
    check: Check
    doc: str

    @property
    def required(self) -> bool:
        return self.default is REQUIRED


@dataclass(frozen=True)
class SceneSchema:
    """Parameters of one scene, the geometries it runs on, its extra checks, and the scene object it builds.

    ``default_grid`` fills missing ``[grid]`` keys when the grid's geometry is (or defaults to)
    ``default_grid["geometry"]``. ``check`` validates the parameters together; ``check_grid`` validates them
    against the grid. ``build(params, cfg, geometry)`` makes the scene (an `AbstractScene`) from the validated
    parameters, the whole config and the level's geometry.
    """

    name: str
    description: str
    params: Mapping[str, ParamSpec]
    geometries: tuple[str, ...]
    build: Callable[[Mapping[str, Any], Any, Any], Any]
    default_grid: Mapping[str, Any] = field(default_factory=dict)
    check: Callable[[Mapping[str, Any]], None] | None = None
    check_grid: Callable[[Mapping[str, Any], GridConfig], None] | None = None

    def validate(self, params: Mapping[str, Any]) -> dict[str, Any]:
        """Checked parameters with defaults filled in (path prefix ``scene``)."""
        table = as_table("scene", params)
        no_unknown(table, "scene", ["name", *self.params])
        out: dict[str, Any] = {}
        for key, spec in self.params.items():
            path = f"scene.{key}"
            if key in table:
                out[key] = spec.check(path, table[key])
            elif spec.required:
                raise err(path, "missing")
            else:
                out[key] = spec.check(path, plain(spec.default))
        if self.check is not None:
            self.check(out)
        return out


STATE_1D = record({"rho": real(gt=0), "u": real(), "p": real(ge=0)})
"""A 1D primitive state {rho > 0, u, p >= 0}."""
STATE_2D = record({"rho": real(gt=0), "u": real(), "v": real(), "p": real(ge=0)})
"""A 2D primitive state {rho > 0, u, v, p >= 0}."""


def inside_axis0(key: str) -> Callable[[Mapping[str, Any], GridConfig], None]:
    """Cross check: ``scene.<key>`` lies strictly inside the grid on axis 0."""

    def check(params: Mapping[str, Any], grid: GridConfig) -> None:
        assert grid.lo is not None and grid.hi is not None
        x, lo, hi = params[key], grid.lo[0], grid.hi[0]
        if not lo < x < hi:
            where = f"strictly inside the grid ({lo!r}, {hi!r}) on axis 0"
            raise err(f"scene.{key}", f"must lie {where}, got {x!r}")

    return check


def inside_box(key: str, strict: bool) -> Callable[[Mapping[str, Any], GridConfig], None]:
    """Cross check: the point ``scene.<key>`` lies inside the 2D grid box."""

    def check(params: Mapping[str, Any], grid: GridConfig) -> None:
        assert grid.lo is not None and grid.hi is not None
        pt = params[key]
        ok = all((lo < x < hi) if strict else (lo <= x <= hi) for x, lo, hi in zip(pt, grid.lo, grid.hi, strict=True))
        if not ok:
            how = "strictly inside" if strict else "inside"
            box = f"lo={list(grid.lo)!r}, hi={list(grid.hi)!r}"
            raise err(f"scene.{key}", f"must lie {how} the grid ({box}), got {list(pt)!r}")

    return check
