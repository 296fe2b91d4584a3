"""The XDMF companions of the HDF5 output, read back with VTK's own XDMF reader (what ParaView uses), and the
yt loader.

Why: users open results in ParaView or VisIt and analyse them with yt, so what those readers see must be the
solver's arrays on the right mesh: every cell array and every node coordinate of each level is compared with
the in-memory values to round-off (the reader copies float64 data, so equality is exact up to the z = 0 pad),
the polar disc must be closed at the seam, and the snapshot series must carry the snapshot times.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import vtk
import yt
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkIOXdmf2 import vtkXdmfReader

from pgamr_jax import io as snapio
from pgamr_jax import load_config, runner, xdmf
from pgamr_jax.geometry.cartesian import Cartesian
from pgamr_jax.geometry.polar import Polar
from pgamr_jax.geometry.radial import Radial

EVERY = 0.004
"""Snapshot interval of the runs below: two snapshots before t_end."""


def _run(tmp_path_factory, name: str, sets: list[str], tag: str):
    cfg = load_config(name, [*sets, f"output.every={EVERY}", f"time.t_end={3 * EVERY}"])
    out = tmp_path_factory.mktemp(tag)
    result = runner.run(cfg, snapshot_dir=out / "snapshots")
    assert result.failure is None
    runner.write_outputs(result, out)
    return result, out


@pytest.fixture(scope="module")
def polar_run(tmp_path_factory):
    """The paper's two-level polar Noh run, 3 coarse steps (24 fine ones)."""
    return _run(tmp_path_factory, "noh_paper", [], "polar")


@pytest.fixture(scope="module")
def cartesian_run(tmp_path_factory):
    """A small Cartesian 2D four-quadrant Riemann run (fixed dt: the snapshots fall at their times)."""
    return _run(tmp_path_factory, "riemann2d", ["grid.n=[12, 10]", "time.dt=0.001"], "cartesian")


@pytest.fixture(scope="module")
def line_run(tmp_path_factory):
    """A small 1D Sod run."""
    return _run(tmp_path_factory, "sod", ["grid.n=[30]"], "line")


def _read(path: Path, time: float | None = None):
    """The blocks (name -> dataset) that vtkXdmfReader gives for an XDMF file, at `time` if given."""
    reader = vtkXdmfReader()
    reader.SetFileName(str(path))
    reader.UpdateInformation()
    if time is None:
        reader.Update()
    else:
        reader.UpdateTimeStep(time)
    out = reader.GetOutputDataObject(0)
    names = vtk.vtkCompositeDataSet.NAME()
    return {out.GetMetaData(b).Get(names): out.GetBlock(b) for b in range(out.GetNumberOfBlocks())}, reader


def _times(reader) -> tuple[float, ...]:
    info = reader.GetOutputInformation(0)
    return tuple(info.Get(vtk.vtkStreamingDemandDrivenPipeline.TIME_STEPS()) or ())


def _assert_level(ds, level: snapio.LevelData) -> None:
    """Every cell array and the node coordinates of a VTK block equal the level's (C order = VTK's order)."""
    cells = ds.GetCellData()
    got = {cells.GetArrayName(i): vtk_to_numpy(cells.GetArray(i)) for i in range(cells.GetNumberOfArrays())}
    expected = {"rho": level.rho, "p": level.p, "e": level.e, "volume": level.volume, **level.coords}
    assert set(got) == {*expected, "u", "owned"}
    for name, values in expected.items():
        np.testing.assert_array_equal(got[name], np.ravel(values), err_msg=name)
    np.testing.assert_array_equal(got["owned"], np.ravel(level.owned).astype(np.uint8))
    dim = level.u.shape[-1]
    u = got["u"].reshape(-1, 1 if dim == 1 else 3)  # the reader pads vectors to 3 components with zeros
    np.testing.assert_array_equal(u[:, :dim], level.u.reshape(-1, dim))
    np.testing.assert_array_equal(u[:, dim:], 0.0)
    points = vtk_to_numpy(ds.GetPoints().GetData())
    nodes = level.nodes.reshape(-1, dim)
    np.testing.assert_array_equal(points[:, :dim], nodes)
    np.testing.assert_array_equal(points[:, dim:], 0.0)
    assert ds.GetNumberOfCells() == level.rho.size


@pytest.mark.parametrize("which", ["polar_run", "cartesian_run", "line_run"])
def test_final_companion_reads_back(which, request):
    """final.xdmf, read by VTK, holds every level of the run's final state on its geometry's corner mesh."""
    result, out = request.getfixturevalue(which)
    blocks, reader = _read(out / "final.xdmf")
    levels = result.level_data()
    assert list(blocks) == [f"level{k}" for k in range(len(levels))]
    assert len(levels) == (2 if which == "polar_run" else 1)
    for k, level in enumerate(levels):
        np.testing.assert_array_equal(level.nodes, result.problem.levels[k].geometry.output_nodes())
        _assert_level(blocks[f"level{k}"], level)
    assert _times(reader) == pytest.approx((result.time,), abs=0.0)


def test_polar_mesh_is_a_closed_disc(polar_run):
    """The polar corners close the seam bit for bit and their first row is the origin, so a viewer shows a full
    disc; each cell's corners surround its centre (x, y) at radii i dr and (i + 1) dr."""
    result, _ = polar_run
    for k, level in enumerate(result.level_data()):
        geo = result.problem.levels[k].geometry
        nodes = level.nodes
        assert nodes.shape == (geo.n_r + 1, geo.n_theta + 1, 2)
        np.testing.assert_array_equal(nodes[:, -1], nodes[:, 0])
        np.testing.assert_array_equal(nodes[0], 0.0)
        radius = np.hypot(nodes[..., 0], nodes[..., 1])
        np.testing.assert_allclose(radius, np.arange(geo.n_r + 1)[:, None] * geo.dr * np.ones((1, geo.n_theta + 1)))
        inner, outer = radius[:-1, :-1], radius[1:, 1:]
        assert np.all((inner < level.coords["r"]) & (level.coords["r"] < outer))
        assert nodes[-1, :, 0].max() == pytest.approx(geo.r_max, rel=1e-15)
    assert not result.level_data()[0].owned.all()  # the covered coarse cells are written, owned = False


def test_snapshot_series_has_the_snapshot_times(polar_run, cartesian_run):
    """snapshots.xdmf is a time series of every snap_*.h5 at its time, and each step reads that file's arrays."""
    for _, out in (polar_run, cartesian_run):
        snaps = sorted((out / "snapshots").glob("snap_*.h5"))
        assert len(snaps) == 2
        times = [snapio.read_snapshot(p).time for p in snaps]
        np.testing.assert_allclose(times, [EVERY, 2 * EVERY], rtol=1e-12)
        for p in snaps:
            assert p.with_suffix(".xdmf").is_file()
        _, reader = _read(out / "snapshots" / xdmf.SERIES_NAME)
        assert _times(reader) == tuple(times)
        for path, t in zip(snaps, times, strict=True):
            blocks, _ = _read(out / "snapshots" / xdmf.SERIES_NAME, t)
            snap = snapio.read_snapshot(path)
            assert len(blocks) == len(snap.levels)
            # the reader names the later steps' blocks level0[1], ...: grid names repeat along the series
            for k, (name, level) in enumerate(zip(blocks, snap.levels, strict=True)):
                assert name.startswith(f"level{k}")
                _assert_level(blocks[name], level)


def test_compressed_datasets_read_back(cartesian_run, tmp_path, monkeypatch):
    """Large arrays are gzip-compressed in the HDF5 file; the reader decompresses them (all compressed here)."""
    result, _ = cartesian_run
    monkeypatch.setattr(snapio, "GZIP_MIN_SIZE", 0)
    path = tmp_path / "final.h5"
    snapio.write_snapshot(path, result.snapshot())
    blocks, _ = _read(path.with_suffix(".xdmf"))
    _assert_level(blocks["level0"], result.level_data()[0])
    np.testing.assert_array_equal(snapio.read_snapshot(path).levels[0].nodes, result.level_data()[0].nodes)


def test_no_companion_without_nodes(tmp_path):
    """A snapshot whose levels carry no node coordinates is written as before, without a companion."""
    x = (np.arange(4) + 0.5) / 4
    level = snapio.LevelData("cartesian1d", x, x, x, x[:, None], x, x > 0.5, {"x": x})
    snapio.write_snapshot(tmp_path / "snap_000001.h5", snapio.Snapshot(0.1, 1, "sod", 1.4, "", (level,)))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["snap_000001.h5"]


@pytest.mark.parametrize(
    "geo, shape",
    [
        (Cartesian((3,), (0.0,), (1.5,)), (4, 1)),
        (Cartesian((3, 2), (0.0, -1.0), (1.5, 1.0)), (4, 3, 2)),
        (Radial(5, 2.0, 3), (6, 1)),
        (Polar(4, 6, 1.0), (5, 7, 2)),
    ],
    ids=["cartesian1d", "cartesian2d", "radial1d", "polar2d"],
)
def test_output_nodes_bound_the_cells(geo, shape):
    """Each geometry's corners: one more per axis than cells, the box / line / disc bounds at the ends, and the
    mean of each cell's corners (Cartesian) or of its corner radii (polar, radial) at the cell centre."""
    nodes = geo.output_nodes()
    assert nodes.shape == shape
    centres = np.moveaxis(np.asarray(geo.centres(0)), 0, -1)
    if isinstance(geo, Cartesian):
        np.testing.assert_array_equal(nodes[(0,) * geo.ndim], geo.lo)
        np.testing.assert_allclose(nodes[(-1,) * geo.ndim], geo.hi, rtol=1e-15)
        corners = [
            nodes[tuple(slice(o, o + n) for o, n in zip(off, geo.n, strict=True))]
            for off in np.ndindex((2,) * geo.ndim)
        ]
        np.testing.assert_allclose(np.mean(corners, axis=0), centres, rtol=1e-14)
    elif isinstance(geo, Polar):
        radius = np.linalg.norm(nodes, axis=-1)
        np.testing.assert_allclose(0.5 * (radius[1:, :-1] + radius[:-1, :-1]), np.linalg.norm(centres, axis=-1))
        np.testing.assert_array_equal(nodes[:, -1], nodes[:, 0])
    else:
        np.testing.assert_allclose(0.5 * (nodes[1:] + nodes[:-1]), centres, rtol=1e-14)
        assert nodes[-1, 0] == geo.r_max


@pytest.mark.parametrize("which", ["polar_run", "cartesian_run", "line_run"])
def test_yt_dataset_holds_the_levels(which, request):
    """`pgamr_jax.yt.load` gives yt one grid per level with the solver's fields, at the run's time, on the
    geometry's domain; yt's own cell volumes (r dr dtheta on the polar geometry) are the solver's."""
    from pgamr_jax import yt as pgamr_yt

    result, out = request.getfixturevalue(which)
    ds = pgamr_yt.load(out / "final.h5")
    levels = result.level_data()
    assert ds.geometry == ("polar" if which == "polar_run" else "cartesian")
    assert float(ds.current_time) == result.time
    grids = sorted(ds.index.grids, key=lambda g: int(g.Level))
    assert len(grids) == len(levels)
    for grid, level in zip(grids, levels, strict=True):
        shape = level.rho.shape + (1,) * (3 - level.rho.ndim)
        np.testing.assert_array_equal(grid["stream", "density"].d, level.rho.reshape(shape))
        np.testing.assert_array_equal(grid["stream", "velocity_x"].d, level.u[..., 0].reshape(shape))
        np.testing.assert_array_equal(grid["stream", "owned"].d, level.owned.reshape(shape))
        np.testing.assert_allclose(grid["index", "cell_volume"].d, level.volume.reshape(shape), rtol=1e-13)
    geo = result.problem.levels[0].geometry
    hi = [geo.r_max, 2 * np.pi] if which == "polar_run" else list(geo.hi)
    np.testing.assert_allclose(ds.domain_right_edge.d[: len(hi)], hi, rtol=1e-15)
    assert isinstance(ds, yt.data_objects.static_output.Dataset)


@pytest.mark.parametrize("k, geometry", [(2, "polar"), (3, "spherical")])
def test_yt_radial_is_its_curvilinear_geometry(k, geometry, tmp_path):
    """A radial1d snapshot is yt's polar (k = 2, the cylinder) or spherical (k = 3) geometry with one cell in the
    other axes, so yt's cell volumes are the solver's shells (pi (r2^2 - r1^2), 4 pi (r2^3 - r1^3) / 3)."""
    from pgamr_jax import yt as pgamr_yt

    geo = Radial(6, 1.5, k)
    r = np.asarray(geo.centres(0))[0]
    level = snapio.LevelData(
        "radial1d",
        1 + r,
        2 + r,
        3 + r,
        -r[:, None],
        np.asarray(geo.volumes(0)),
        r < 1,
        {"r": r},
        None,
        geo.output_nodes(),
    )
    path = tmp_path / "final.h5"
    snapio.write_snapshot(
        path, snapio.Snapshot(0.25, 3, "noh", 1.4, f"[grid]\ngeometry = 'radial1d'\nk = {k}\n", (level,))
    )
    ds = pgamr_yt.load(path)
    assert ds.geometry == geometry
    (grid,) = ds.index.grids
    np.testing.assert_array_equal(grid["stream", "density"].d[:, 0, 0], 1 + r)
    np.testing.assert_array_equal(grid["stream", "velocity_r"].d[:, 0, 0], -r)
    np.testing.assert_allclose(grid["index", "cell_volume"].d[:, 0, 0], level.volume, rtol=1e-13)
