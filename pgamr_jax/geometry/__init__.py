"""Geometries: mappings from a uniform logical grid to physical space.

Each file declares its config name(s) in a `GeometrySpec`; `registry.GEOMETRY_SPECS` discovers them, so a new
geometry is one new file here (the classes below are re-exported for the Python API).
"""

from .base import AbstractGeometry
from .cartesian import Cartesian
from .polar import Polar
from .radial import Radial
from .registry import GEOMETRY_SPECS, GeometrySpec, GridKey

__all__ = ["GEOMETRY_SPECS", "AbstractGeometry", "Cartesian", "GeometrySpec", "GridKey", "Polar", "Radial"]
