"""A run's HDF5 snapshot as a yt dataset (`load`), for analysis with yt (optional: `pip install pgamr-jax[yt]`).

yt's stream frontend takes the arrays in memory: one Cartesian level is a uniform grid (`yt.load_uniform_grid`),
two levels an AMR hierarchy (`yt.load_amr_grids`) whose refinement ratio is given per axis (a polar block is
refined in r only). Each geometry declares its yt layout (`GeometrySpec.yt_axes`): the polar grid is yt's "polar"
geometry with (r, theta) bounds, so yt's own cell volumes are the solver's. yt wants three axes: the missing ones
get one cell. Where a fine level covers a coarse cell yt uses the fine data (its zone 2 included); the solver's own
composite is the `owned` field, 1 where the cell belongs to it.

Fields (code units, the solver is dimensionless): `density`, `pressure`, `specific_thermal_energy`, `volume`
(the solver's cell volume), `owned`, and the velocity named by the geometry's first coordinates (`velocity_x`,
`velocity_y`; radial1d: `velocity_r`).
"""

from __future__ import annotations

import os

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

import numpy as np

from . import io
from .geometry.registry import GEOMETRY_SPECS

__all__ = ["load"]

_UNITS = {
    "density": "code_mass/code_length**3",
    "pressure": "code_pressure",
    "specific_thermal_energy": "code_velocity**2",
    "velocity": "code_velocity",
    "volume": "",
    "owned": "",
}


def _layout(snap: io.Snapshot) -> tuple[str, np.ndarray, list[np.ndarray]]:
    """yt geometry name, the domain bounds (3, 2) and each level's bounds (3, 2) in yt's axis order, from the
    geometry's declared `GeometrySpec.yt_axes`."""
    geometry = snap.levels[0].geometry
    spec = GEOMETRY_SPECS.get(geometry)
    if spec is None or spec.yt_axes is None:
        raise io.SnapshotError(f"geometry {geometry!r} has no yt layout")
    grid = tomllib.loads(snap.config).get("grid", {})
    name, bounds = "", []
    for k, level in enumerate(snap.levels):
        if level.nodes is None:
            raise io.SnapshotError(f"level{k} has no mesh (node coordinates): written before they were stored")
        name, axes = spec.yt_axes(np.asarray(level.nodes), grid)
        bounds.append(np.asarray(axes, dtype=np.float64))
    return name, bounds[0], bounds


def _fields(level: io.LevelData) -> dict[str, tuple[np.ndarray, str]]:
    """A level's fields as 3D arrays (yt's shape: one cell along the axes the grid lacks), with units."""

    def cube(a) -> np.ndarray:
        a = np.asarray(a, dtype=np.float64)
        return a.reshape(a.shape + (1,) * (3 - a.ndim))

    out = {
        "density": (cube(level.rho), _UNITS["density"]),
        "pressure": (cube(level.p), _UNITS["pressure"]),
        "specific_thermal_energy": (cube(level.e), _UNITS["specific_thermal_energy"]),
        "volume": (cube(level.volume), _UNITS["volume"]),
        "owned": (cube(level.owned), _UNITS["owned"]),
    }
    names = tuple(f"velocity_{c}" for c in GEOMETRY_SPECS[level.geometry].coords)
    for a, name in enumerate(names[: level.u.shape[-1]]):
        out[name] = (cube(level.u[..., a]), _UNITS["velocity"])
    return out


def load(path: str | os.PathLike[str]):
    """The snapshot at `path` (final.h5, last_good.h5, snap_*.h5) as a yt dataset at its time."""
    import yt

    snap = io.read_snapshot(path)
    geometry, domain, bounds = _layout(snap)
    coarse = snap.levels[0]
    dims = _fields(coarse)["density"][0].shape
    common = {"bbox": domain, "sim_time": snap.time, "geometry": geometry, "unit_system": "code"}
    if geometry == "cartesian":
        common["periodicity"] = (False, False, False)
    if len(snap.levels) == 1:
        return yt.load_uniform_grid(_fields(coarse), dims, nprocs=1, **common)
    if len(snap.levels) > 2:
        raise io.SnapshotError(f"{path}: the yt loader reads one or two levels, the file has {len(snap.levels)}")
    grids, refine = [], None
    for k, (level, box) in enumerate(zip(snap.levels, bounds, strict=True)):
        fields = _fields(level)
        shape = fields["density"][0].shape
        if k == 1:
            coarse_width = (domain[:, 1] - domain[:, 0]) / np.asarray(dims)
            refine = np.rint(coarse_width / ((box[:, 1] - box[:, 0]) / np.asarray(shape))).astype(int)
        grids.append({"left_edge": box[:, 0], "right_edge": box[:, 1], "level": k, "dimensions": shape, **fields})
    return yt.load_amr_grids(grids, dims, refine_by=refine, **common)
