"""The geometries the config knows: every module of this package that declares a `GeometrySpec`.

A geometry file exposes ``SPEC`` (or ``SPECS``, a tuple, for a file of several config names): the config name, the
``[grid]`` keys it takes with their checks, its dimension, whether it is mapped from a radial axis, the cell-centre
coordinates it writes, and how it is built from the validated grid. Config loading, `runner.make_geometry`, the HDF5
reader and the configuration reference read these; what the numerics need beyond (refinement, output coordinates,
the cut of a density map) are methods of the geometry class. Adding a geometry is one new file here (or, in code,
`register`). Discovery is lazy, as for the scenes.

Plain Python at the config edge: a key is declared as data (`GridKey`), and the config turns it into its own
checkers, so that a bad value is reported as every other config value is; the geometry files import no config.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from functools import cache
from typing import Any

from ..plugins import LazyRegistry, declarations
from .base import AbstractGeometry

__all__ = ["GEOMETRY_SPECS", "GeometrySpec", "GridKey", "register", "unregister"]

_NOT_GEOMETRIES = frozenset({"base", "registry"})


@dataclasses.dataclass(frozen=True)
class GridKey:
    """One ``[grid]`` key a geometry takes besides ``geometry`` and ``n``: its kind, bounds and default.

    ``kind``: "float" (ints accepted), "int", or "floats" (a list of ``length`` numbers; ``length`` None: one per
    axis of the geometry). ``gt`` / ``ge`` bound a number, ``multiple_of`` an int (n_theta: even), ``choices``
    lists the allowed values. ``default`` None: the key is required.
    """

    kind: str
    doc: str
    gt: float | None = None
    ge: float | None = None
    multiple_of: int | None = None
    choices: tuple[Any, ...] | None = None
    length: int | None = None
    default: Any = None

    def __post_init__(self) -> None:
        if self.kind not in ("float", "int", "floats"):
            raise ValueError(f"GridKey.kind: one of float, int, floats, got {self.kind!r}")


@dataclasses.dataclass(frozen=True)
class GeometrySpec:
    """What a geometry declares to the config edge.

    ``dim``: spatial dimension (2 for polar2d); ``n_axes``: entries of ``grid.n`` (polar2d: 1, the radial count;
    n_theta is its own key). ``keys``: the other ``[grid]`` keys it takes (the others are refused).
    ``check(grid)``: optional check of the keys together, raising ValueError naming the key. ``build(grid)``: the
    geometry from the validated `GridConfig`. ``mapped``: a radial axis from r = 0 mapped to the logical grid (a
    fine block is then a disc r < R_f, and the bounded limiter is ``bounded_mapped``). ``coords``: the cell-centre
    coordinate datasets of its HDF5 levels (`AbstractGeometry.output_coords`). ``example``: a small valid ``[grid]``
    table (without ``geometry``), which the registry tests build and check every geometry with. ``like``: the
    geometry that the scenes may take this one for (a variant with the same keys and the same kind of geometry
    object): a scene that runs on ``like`` runs on this one too; None: only scenes that name this one.
    ``yt_axes(nodes, grid)``: for the yt loader, yt's geometry name and the (3, 2) bounds in yt's axis order of a
    level whose node coordinates are ``nodes`` (``grid``: the run's ``[grid]`` table); None: no yt layout.
    """

    name: str
    description: str
    dim: int
    n_axes: int
    keys: Mapping[str, GridKey]
    build: Callable[[Any], AbstractGeometry]
    coords: tuple[str, ...]
    example: Mapping[str, Any]
    mapped: bool = False
    check: Callable[[Any], None] | None = None
    like: str | None = None
    yt_axes: Callable[[Any, Mapping[str, Any]], tuple[str, list[list[float]]]] | None = None


@cache
def _discover() -> dict[str, GeometrySpec]:
    found: dict[str, GeometrySpec] = {}
    for spec, where in declarations(__name__.rpartition(".")[0], "SPEC", "SPECS", _NOT_GEOMETRIES):
        _add(found, spec, where)
    return found


def _add(found: dict[str, GeometrySpec], spec: GeometrySpec, where: str) -> None:
    if not isinstance(spec, GeometrySpec):
        raise TypeError(f"{where}: {spec!r} is not a GeometrySpec")
    if spec.name in found:
        raise ValueError(f"geometry '{spec.name}' is declared twice ({where})")
    found[spec.name] = spec


def register(spec: GeometrySpec) -> None:
    """Add a geometry declared outside this package (a plug-in, a test); `unregister` removes it."""
    _add(_discover(), spec, "register")


def unregister(name: str) -> None:
    """Remove a geometry added by `register`."""
    del _discover()[name]


GEOMETRY_SPECS: Mapping[str, GeometrySpec] = LazyRegistry(_discover, "GEOMETRY_SPECS")
"""Registry of geometries by config name, in file order."""
