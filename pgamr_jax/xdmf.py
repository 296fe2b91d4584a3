"""XDMF descriptions of the HDF5 snapshots, so that ParaView and VisIt open a run's output as it is.

XDMF is a small XML file that tells a reader where the heavy data lies in an HDF5 file and on which mesh; the
arrays stay in the snapshot (`io.py`), nothing is copied. Every snapshot `name.h5` gets `name.xdmf` beside it:
a spatial collection of one grid per level (coarsest first), with the snapshot's time. The cell data sit on a
mesh of cell corners that the geometry gives in physical coordinates (`AbstractGeometry.output_nodes`), stored
by `io.write_snapshot` in each level's `mesh` group: a curvilinear grid (`2DSMesh`) in 2D, so a polar grid is a
full disc, and a line of 2-node segments (`Polyline`) in 1D (the XDMF 2 reader drops cell data of a
structured grid with one row of nodes). Cells not `owned` by the composite solution are written too, with
`owned` as a cell field to threshold them. A run's snapshots `snap_*.h5` are also described together as a
time series, `snapshots.xdmf`, rewritten whenever one is added.

Why XDMF (version 2) rather than VTKHDF: it describes the existing files without changing their layout (the
HDF5 contract stays), and VTK's `vtkXdmfReader`, ParaView's and VisIt's XDMF readers all read it.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np

__all__ = ["SERIES_NAME", "SNAPSHOT_GLOB", "describe", "mesh_arrays", "write_companion", "write_series"]

#: The file names of a run's snapshots, described together by `write_series`.
SNAPSHOT_GLOB = "snap_*.h5"
#: The time series file of a directory's snapshots.
SERIES_NAME = "snapshots.xdmf"


def mesh_arrays(nodes: np.ndarray) -> dict[str, np.ndarray]:
    """The datasets of a level's `mesh` group for node coordinates `nodes` (node_shape + (d,)): `points`
    (node_shape + (3,), z = 0 where d < 3, as XDMF's XYZ geometry wants) and, in 1D, `lines` (n, 2): the node
    indices of each cell's segment."""
    nodes = np.asarray(nodes, dtype=np.float64)
    points = np.zeros(nodes.shape[:-1] + (3,))
    points[..., : nodes.shape[-1]] = nodes
    out = {"points": points}
    if nodes.ndim == 2:
        i = np.arange(nodes.shape[0] - 1)
        out["lines"] = np.stack([i, i + 1], axis=-1)
    return out


def _number_type(dtype: np.dtype) -> tuple[str, int]:
    """XDMF NumberType and Precision of a dataset's dtype (h5py stores bool as an int8 enum)."""
    if dtype == np.bool_ or dtype.kind == "u":
        return ("UChar" if dtype.itemsize == 1 else "UInt"), dtype.itemsize
    if dtype.kind == "i":
        return ("Char" if dtype.itemsize == 1 else "Int"), dtype.itemsize
    if dtype.kind == "f":
        return "Float", dtype.itemsize
    raise ValueError(f"no XDMF number type for dtype {dtype}")


def _data_item(parent: ET.Element, href: str, dataset: h5py.Dataset) -> ET.Element:
    number, precision = _number_type(dataset.dtype)
    item = ET.SubElement(
        parent,
        "DataItem",
        Dimensions=" ".join(str(n) for n in dataset.shape),
        NumberType=number,
        Precision=str(precision),
        Format="HDF",
    )
    item.text = f"{href}:{dataset.name}"
    return item


def _level_grid(parent: ET.Element, href: str, name: str, group: h5py.Group) -> None:
    """One level as a uniform grid: its mesh, then every cell dataset as a cell attribute (u as a vector in 2D
    and 3D, a scalar in 1D)."""
    mesh = group["mesh"]
    points = mesh["points"]
    grid = ET.SubElement(parent, "Grid", Name=name, GridType="Uniform")
    if "lines" in mesh:
        lines = mesh["lines"]
        topology = ET.SubElement(
            grid, "Topology", TopologyType="Polyline", NodesPerElement="2", NumberOfElements=str(lines.shape[0])
        )
        _data_item(topology, href, lines)
        cell_shape = (lines.shape[0],)
    else:
        node_shape = points.shape[:-1]
        kind = {2: "2DSMesh", 3: "3DSMesh"}[len(node_shape)]
        ET.SubElement(grid, "Topology", TopologyType=kind, Dimensions=" ".join(str(n) for n in node_shape))
        cell_shape = tuple(n - 1 for n in node_shape)
    _data_item(ET.SubElement(grid, "Geometry", GeometryType="XYZ"), href, points)
    for key, dataset in group.items():
        if not isinstance(dataset, h5py.Dataset):
            continue
        if dataset.shape == cell_shape or dataset.shape == cell_shape + (1,):
            kind = "Scalar"  # one component (1D velocity) too: the reader pads only vectors of 2 or 3
        elif dataset.shape[:-1] == cell_shape and dataset.ndim == len(cell_shape) + 1:
            kind = "Vector"
        else:
            continue
        _data_item(ET.SubElement(grid, "Attribute", Name=key, Center="Cell", AttributeType=kind), href, dataset)


def _levels(f: h5py.File) -> list[str]:
    names = []
    while f"level{len(names)}" in f:
        names.append(f"level{len(names)}")
    return names


def _snapshot_grid(parent: ET.Element, path: Path, name: str) -> float | None:
    """A snapshot file's levels as a spatial collection with its time; None (nothing added) when a level has
    no mesh (a file written without node coordinates)."""
    with h5py.File(path, "r") as f:
        levels = _levels(f)
        if not levels or any(not isinstance(f[k].get("mesh"), h5py.Group) for k in levels):
            return None
        time = float(f.attrs["time"])
        collection = ET.SubElement(parent, "Grid", Name=name, GridType="Collection", CollectionType="Spatial")
        ET.SubElement(collection, "Time", Value=repr(time))
        for level in levels:
            _level_grid(collection, path.name, level, f[level])
    return time


def _write_xml(path: Path, domain: ET.Element) -> None:
    """Write an XDMF document atomically (temp file in the same directory + os.replace)."""
    root = ET.Element("Xdmf", Version="2.0")
    root.append(domain)
    ET.indent(root)
    tmp = path.with_name(f"{path.name}.tmp-{os.getpid()}")
    try:
        tmp.write_text('<?xml version="1.0" ?>\n' + ET.tostring(root, encoding="unicode") + "\n")
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_companion(h5_path: str | os.PathLike[str]) -> Path | None:
    """Write `<name>.xdmf` beside the snapshot `<name>.h5`; None (nothing written) when the file has no
    meshes. The XDMF refers to the HDF5 file by its name, so the two move together."""
    h5_path = Path(h5_path)
    domain = ET.Element("Domain")
    if _snapshot_grid(domain, h5_path, h5_path.stem) is None:
        return None
    out = h5_path.with_suffix(".xdmf")
    _write_xml(out, domain)
    return out


def write_series(directory: str | os.PathLike[str], pattern: str = SNAPSHOT_GLOB, name: str = SERIES_NAME) -> Path:
    """Write `directory/name`: a temporal collection of every snapshot matching `pattern` there, in the order
    of their times (files without meshes left out)."""
    directory = Path(directory)
    grids = []
    for path in sorted(directory.glob(pattern)):
        holder = ET.Element("Grid")
        time = _snapshot_grid(holder, path, path.stem)
        if time is not None:
            grids.append((time, path.name, holder[0]))
    domain = ET.Element("Domain")
    series = ET.SubElement(domain, "Grid", Name="snapshots", GridType="Collection", CollectionType="Temporal")
    for _, _, grid in sorted(grids, key=lambda g: g[:2]):
        series.append(grid)
    out = directory / name
    _write_xml(out, domain)
    return out


def describe(h5_path: str | os.PathLike[str]) -> list[Path]:
    """The XDMF files for a snapshot just written: its companion, and its directory's time series when it is
    one of a run's snapshots (`SNAPSHOT_GLOB`). Returns the paths written."""
    h5_path = Path(h5_path)
    companion = write_companion(h5_path)
    if companion is None:
        return []
    written = [companion]
    if h5_path.match(SNAPSHOT_GLOB):
        written.append(write_series(h5_path.parent))
    return written
