"""HDF5 snapshot output for pgamr-jax (plain numpy; the coordinates each geometry writes are its `GeometrySpec`'s).

Why: runs must leave self-describing, crash-safe files that post-processing (plots, convergence
studies) can read back without re-running the solver or knowing its internals.

File contract (one snapshot per file):

* root attributes ``time`` (float), ``step`` (int), ``scene`` (str), ``gamma`` (float) and
  ``config`` (str: the fully resolved configuration as TOML text);
* one group per level, ``level0``, ``level1``, ..., numbered contiguously from 0, each with the
  attribute ``geometry`` (e.g. ``"cartesian1d"``, ``"cartesian2d"``, ``"polar2d"``, ``"radial1d"``)
  and the datasets

  - ``rho``, ``p``, ``e`` (specific internal energy), ``volume`` (physical cell volume) and
    ``owned`` (bool: the cell belongs to the composite solution), all of the cell shape,
  - ``u``: Cartesian velocity of shape ``cell_shape + (dim,)`` (trailing axis = dimension),
  - one dataset per cell-centre coordinate, of the cell shape, as the geometry declares them
    (`GeometrySpec.coords`, written by `AbstractGeometry.output_coords`): ``x`` (cartesian1d); ``x``, ``y``
    (cartesian2d); ``x``, ``y``, ``r``, ``theta`` (polar2d); ``r`` (radial1d).

Where a level carries node coordinates (``LevelData.nodes``, from the geometry), its subgroup ``mesh``
holds the cell corners for viewers (``points``, node_shape + (3,), and in 1D ``lines``; see ``xdmf.py``), and
the file gets an XDMF companion ``<name>.xdmf`` (a run's snapshots also ``snapshots.xdmf``) that ParaView and
VisIt open.

Writes are atomic: the file is written to ``<path>.tmp-<pid>`` in the same directory and then
``os.replace``-d onto ``path``, so a crash never leaves a truncated file nor corrupts an existing
one. Arrays larger than :data:`GZIP_MIN_SIZE` elements are gzip-compressed; smaller ones are not, to
keep small files fast. Reading problems raise :class:`SnapshotError` with a one-line message.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from . import xdmf
from .geometry.registry import GEOMETRY_SPECS

__all__ = [
    "FIELD_NAMES",
    "GEOMETRY_COORDS",
    "GZIP_MIN_SIZE",
    "LevelData",
    "Snapshot",
    "SnapshotError",
    "read_snapshot",
    "write_history",
    "write_snapshot",
]

#: Per-level datasets other than the coordinates.
FIELD_NAMES: tuple[str, ...] = ("rho", "p", "e", "u", "volume", "owned")


class _Coords(Mapping[str, tuple[str, ...]]):
    """Geometry name -> its cell-centre coordinates, read from the geometry registry on every use."""

    def __getitem__(self, name: str) -> tuple[str, ...]:
        return GEOMETRY_SPECS[name].coords

    def __iter__(self) -> Iterator[str]:
        return iter(GEOMETRY_SPECS)

    def __len__(self) -> int:
        return len(GEOMETRY_SPECS)


#: Coordinates required for each known geometry (its `GeometrySpec.coords`; other geometries may carry any).
GEOMETRY_COORDS: Mapping[str, tuple[str, ...]] = _Coords()
#: Arrays with more elements than this are stored gzip-compressed.
GZIP_MIN_SIZE = 100_000

_ROOT_ATTRS: tuple[str, ...] = ("time", "step", "scene", "gamma", "config")


class SnapshotError(ValueError):
    """A snapshot file is missing, not HDF5, or does not follow the contract."""


@dataclass(frozen=True)
class LevelData:
    """Cell data of one refinement level (numpy arrays of the cell shape unless noted)."""

    geometry: str
    rho: np.ndarray
    p: np.ndarray
    e: np.ndarray
    u: np.ndarray  # cell_shape + (dim,)
    volume: np.ndarray
    owned: np.ndarray  # bool
    coords: dict[str, np.ndarray]
    conserved: dict[str, np.ndarray] | None = None  # the solver's own state (rho, mom, ener), for restarts
    nodes: np.ndarray | None = None  # cell corners, node_shape + (dim,): the mesh viewers show (xdmf.py)


@dataclass(frozen=True)
class Snapshot:
    """One output time of a run: metadata plus all levels (coarsest first)."""

    time: float
    step: int
    scene: str
    gamma: float
    config: str
    levels: tuple[LevelData, ...]


def _level_arrays(index: int, level: LevelData) -> dict[str, np.ndarray]:
    """Return the level's datasets by name, checking shapes and coordinate names."""
    arrays = {name: np.asarray(getattr(level, name)) for name in FIELD_NAMES}
    arrays["owned"] = arrays["owned"].astype(bool, copy=False)
    shape = arrays["rho"].shape
    for name in ("p", "e", "volume", "owned"):
        if arrays[name].shape != shape:
            raise ValueError(f"level{index}: {name} has shape {arrays[name].shape}, rho has {shape}")
    u = arrays["u"]
    if u.ndim != len(shape) + 1 or u.shape[:-1] != shape:
        raise ValueError(f"level{index}: u has shape {u.shape}, expected {shape} + (dim,)")
    missing = [c for c in GEOMETRY_COORDS.get(level.geometry, ()) if c not in level.coords]
    if missing:
        raise ValueError(f"level{index}: geometry {level.geometry!r} needs coordinates {missing}")
    for name, values in level.coords.items():
        if name in FIELD_NAMES:
            raise ValueError(f"level{index}: coordinate name {name!r} clashes with a field")
        values = np.asarray(values)
        if values.shape != shape:
            raise ValueError(f"level{index}: coordinate {name} has shape {values.shape}, rho has {shape}")
        arrays[name] = values
    if level.nodes is not None:
        nodes = np.shape(level.nodes)
        if nodes[:-1] != tuple(n + 1 for n in shape) or nodes[-1:] != u.shape[-1:]:
            raise ValueError(f"level{index}: nodes have shape {nodes}, expected cell shape + 1 per axis + (dim,)")
    return arrays


def _fsync_path(path: str | os.PathLike[str], directory: bool = False) -> None:
    """Flush a file (or directory entry) to disk; best effort where unsupported."""
    flags = os.O_RDONLY | (getattr(os, "O_DIRECTORY", 0) if directory else 0)
    try:
        fd = os.open(path, flags)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _dataset(group: h5py.Group, name: str, values: np.ndarray) -> None:
    if values.size > GZIP_MIN_SIZE:
        group.create_dataset(name, data=values, compression="gzip", compression_opts=4)
    else:
        group.create_dataset(name, data=values)


def write_snapshot(path: str | os.PathLike[str], snap: Snapshot) -> None:
    """Write ``snap`` to ``path`` atomically (temp file in the same directory + ``os.replace``)."""
    path = Path(path)
    level_arrays = [_level_arrays(i, level) for i, level in enumerate(snap.levels)]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.tmp-{os.getpid()}")
    try:
        with h5py.File(tmp, "w") as f:
            f.attrs["time"] = float(snap.time)
            f.attrs["step"] = int(snap.step)
            f.attrs["scene"] = str(snap.scene)
            f.attrs["gamma"] = float(snap.gamma)
            f.attrs["config"] = str(snap.config)
            for i, (level, arrays) in enumerate(zip(snap.levels, level_arrays, strict=True)):
                group = f.create_group(f"level{i}")
                group.attrs["geometry"] = str(level.geometry)
                for name, values in arrays.items():
                    _dataset(group, name, values)
                if level.conserved is not None:
                    sub = group.create_group("conserved")
                    for name, values in level.conserved.items():
                        _dataset(sub, name, np.asarray(values))
                if level.nodes is not None:
                    sub = group.create_group("mesh")
                    for name, values in xdmf.mesh_arrays(level.nodes).items():
                        _dataset(sub, name, values)
        _fsync_path(tmp)
        os.replace(tmp, path)
    except BaseException:
        try:
            tmp.unlink()
        except FileNotFoundError:
            pass
        raise
    _fsync_path(path.parent, directory=True)
    xdmf.describe(path)


def _as_str(value: object) -> str:
    """Decode an HDF5 string attribute (h5py may hand back bytes)."""
    return value.decode("utf-8") if isinstance(value, bytes) else str(value)


def _read_level(path: Path, name: str, group: h5py.Group) -> LevelData:
    """Read one ``levelN`` group."""
    if "geometry" not in group.attrs:
        raise SnapshotError(f"{path}: group {name} lacks attribute 'geometry'")
    geometry = _as_str(group.attrs["geometry"])
    data: dict[str, np.ndarray] = {}
    for field in FIELD_NAMES:
        obj = group.get(field)
        if not isinstance(obj, h5py.Dataset):
            raise SnapshotError(f"{path}: group {name} lacks dataset '{field}'")
        data[field] = obj[()]
    required = GEOMETRY_COORDS.get(geometry, ())
    missing = [c for c in required if not isinstance(group.get(c), h5py.Dataset)]
    if missing:
        raise SnapshotError(f"{path}: group {name} ({geometry}) lacks coordinate dataset(s) {missing}")
    extra = sorted(k for k, v in group.items() if isinstance(v, h5py.Dataset) and k not in FIELD_NAMES)
    coords = {c: group[c][()] for c in (*required, *(k for k in extra if k not in required))}
    sub = group.get("conserved")
    conserved = {k: v[()] for k, v in sub.items()} if isinstance(sub, h5py.Group) else None
    mesh = group.get("mesh")
    nodes = mesh["points"][..., : data["u"].shape[-1]] if isinstance(mesh, h5py.Group) else None
    return LevelData(geometry=geometry, coords=coords, conserved=conserved, nodes=nodes, **data)


def read_snapshot(path: str | os.PathLike[str]) -> Snapshot:
    """Read a file written by :func:`write_snapshot`; raise :class:`SnapshotError` on any problem."""
    path = Path(path)
    if not path.is_file():
        raise SnapshotError(f"{path}: no such snapshot file")
    try:
        is_hdf5 = h5py.is_hdf5(path)
    except OSError as exc:
        raise SnapshotError(f"{path}: cannot be read ({exc})") from exc
    if not is_hdf5:
        raise SnapshotError(f"{path}: not an HDF5 file")
    try:
        with h5py.File(path, "r") as f:
            for key in _ROOT_ATTRS:
                if key not in f.attrs:
                    raise SnapshotError(f"{path}: lacks root attribute '{key}'")
            levels = []
            while f"level{len(levels)}" in f:
                name = f"level{len(levels)}"
                group = f[name]
                if not isinstance(group, h5py.Group):
                    raise SnapshotError(f"{path}: {name} is not a group")
                levels.append(_read_level(path, name, group))
            if not levels:
                raise SnapshotError(f"{path}: lacks group 'level0'")
            return Snapshot(
                time=float(f.attrs["time"]),
                step=int(f.attrs["step"]),
                scene=_as_str(f.attrs["scene"]),
                gamma=float(f.attrs["gamma"]),
                config=_as_str(f.attrs["config"]),
                levels=tuple(levels),
            )
    except OSError as exc:
        raise SnapshotError(f"{path}: cannot be read ({' '.join(str(exc).split())})") from exc


def write_history(path: str | os.PathLike[str], arrays: dict[str, np.ndarray], attrs: dict[str, object]) -> None:
    """Write a calibration history (one dataset per name, one entry per iteration) atomically, with root
    attributes (e.g. the config as TOML text)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.tmp-{os.getpid()}")
    try:
        with h5py.File(tmp, "w") as f:
            for key, value in attrs.items():
                f.attrs[key] = value
            for name, values in arrays.items():
                _dataset(f, name, np.asarray(values))
        _fsync_path(tmp)
        os.replace(tmp, path)
    except BaseException:
        try:
            tmp.unlink()
        except FileNotFoundError:
            pass
        raise
