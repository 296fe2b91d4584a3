"""A run's HDF5 snapshot as a yt dataset (`load`), for analysis with yt (optional: `pip install pgamr-jax[yt]`).

yt's stream frontend takes the arrays in memory: one Cartesian level is a uniform grid (`yt.load_uniform_grid`),
two levels an AMR hierarchy (`yt.load_amr_grids`) whose refinement ratio is given per axis (a polar block is
refined in r only). The polar grid is yt's "polar" geometry with (r, theta) bounds, so yt's own cell volumes are
the solver's; a radial1d run is yt's "polar" (k = 2: (r, theta, z), the cylinder) or "spherical" (k = 3)
geometry with one cell in the other axes. yt's "cylindrical" geometry is not used: its `dz` is the theta width,
so its cell volumes come out 2 pi times too large with z on [0, 1]. yt wants three axes: the missing ones get one
cell on [0, 1] (the polar z, the 2D Cartesian z). Where a fine level covers a coarse cell yt uses the fine data
(its zone 2 included); the solver's own composite is the `owned` field, 1 where the cell belongs to it.

Fields (code units, the solver is dimensionless): `density`, `pressure`, `specific_thermal_energy`, `volume`
(the solver's cell volume), `owned`, and the Cartesian velocity `velocity_x`, `velocity_y` (radial1d:
`velocity_r`).
"""

from __future__ import annotations

import math
import os

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

import numpy as np

from . import io

__all__ = ["load"]

_UNITS = {
    "density": "code_mass/code_length**3",
    "pressure": "code_pressure",
    "specific_thermal_energy": "code_velocity**2",
    "velocity": "code_velocity",
    "volume": "",
    "owned": "",
}


def _symmetry(snap: io.Snapshot) -> int:
    """radial1d's k (1 planar, 2 cylindrical, 3 spherical) from the snapshot's resolved config (default 2)."""
    return int(tomllib.loads(snap.config).get("grid", {}).get("k", 2))


def _layout(snap: io.Snapshot) -> tuple[str, np.ndarray, list[np.ndarray]]:
    """yt geometry name, the domain bounds (3, 2) and each level's bounds (3, 2) in yt's axis order."""
    geometry = snap.levels[0].geometry
    bounds = []
    for k, level in enumerate(snap.levels):
        if level.nodes is None:
            raise io.SnapshotError(f"level{k} has no mesh (node coordinates): written before they were stored")
        nodes = np.asarray(level.nodes)
        if geometry in ("cartesian1d", "cartesian2d"):
            axes = [[nodes[..., a].min(), nodes[..., a].max()] for a in range(nodes.shape[-1])]
            axes += [[0.0, 1.0]] * (3 - len(axes))
        elif geometry == "polar2d":
            axes = [[0.0, float(np.hypot(nodes[..., 0], nodes[..., 1]).max())], [0.0, 2 * math.pi], [0.0, 1.0]]
        elif geometry == "radial1d":
            r_max = float(nodes[..., 0].max())
            axes = {
                1: [[0.0, r_max], [0.0, 1.0], [0.0, 1.0]],
                2: [[0.0, r_max], [0.0, 2 * math.pi], [0.0, 1.0]],
                3: [[0.0, r_max], [0.0, math.pi], [0.0, 2 * math.pi]],
            }[_symmetry(snap)]
        else:
            raise io.SnapshotError(f"geometry {geometry!r} has no yt layout")
        bounds.append(np.asarray(axes, dtype=np.float64))
    if geometry == "radial1d":
        name = {1: "cartesian", 2: "polar", 3: "spherical"}[_symmetry(snap)]
    else:
        name = "polar" if geometry == "polar2d" else "cartesian"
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
    names = ("velocity_r",) if level.geometry == "radial1d" else ("velocity_x", "velocity_y")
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
