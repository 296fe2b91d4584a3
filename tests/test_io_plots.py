"""Tests of the HDF5 snapshot contract (pgamr_jax.io) and the PNG figures (pgamr_jax.plots).

Why: output files are the interface to every post-processing script, so the round trip, the
atomic-write guarantee and the error messages must not regress; figures must at least be written.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
from matplotlib.image import imread

from pgamr_jax import io as snapio
from pgamr_jax import plots
from pgamr_jax.io import LevelData, Snapshot, SnapshotError, read_snapshot, write_snapshot

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
CONFIG = '[scene]\nname = "sod"\nlabel = "tube à chocs ρ"\n\n[solver]\ncfl = 0.4\n'


def _level(geometry: str, coords: dict[str, np.ndarray], dim: int, seed: int) -> LevelData:
    """A level with random fields on the cell shape of ``coords``."""
    rng = np.random.default_rng(seed)
    shape = next(iter(coords.values())).shape
    return LevelData(
        geometry=geometry,
        rho=rng.uniform(0.1, 1.0, shape),
        p=rng.uniform(0.1, 1.0, shape),
        e=rng.uniform(1.0, 2.0, shape),
        u=rng.normal(size=shape + (dim,)),
        volume=rng.uniform(1e-3, 2e-3, shape),
        owned=rng.random(shape) > 0.3,
        coords=coords,
    )


def _polar_coords(nr: int, nt: int, r0: float, r1: float) -> dict[str, np.ndarray]:
    """Cell-centre coordinates of an (nr, nt) polar grid on the annulus r0 < r < r1."""
    r_edges = np.linspace(r0, r1, nr + 1)
    rc = 0.5 * (r_edges[1:] + r_edges[:-1])
    tc = (np.arange(nt) + 0.5) * 2 * np.pi / nt
    r, theta = np.meshgrid(rc, tc, indexing="ij")
    return {"x": r * np.cos(theta), "y": r * np.sin(theta), "r": r, "theta": theta}


def _snap_1d() -> Snapshot:
    x = (np.arange(40) + 0.5) / 40
    return Snapshot(
        time=0.2,
        step=17,
        scene="sod",
        gamma=1.4,
        config=CONFIG,
        levels=(_level("cartesian1d", {"x": x}, 1, 0),),
    )


def _snap_polar() -> Snapshot:
    levels = (
        _level("polar2d", _polar_coords(8, 16, 0.1, 1.0), 2, 1),
        _level("polar2d", _polar_coords(6, 32, 0.3, 0.6), 2, 2),
    )
    return Snapshot(time=1.25, step=300, scene="noh", gamma=5.0 / 3.0, config=CONFIG, levels=levels)


def _assert_snapshots_equal(got: Snapshot, want: Snapshot) -> None:
    assert (got.time, got.step, got.scene, got.gamma, got.config) == (
        want.time,
        want.step,
        want.scene,
        want.gamma,
        want.config,
    )
    assert isinstance(got.time, float) and isinstance(got.step, int) and isinstance(got.gamma, float)
    assert len(got.levels) == len(want.levels)
    for g, w in zip(got.levels, want.levels, strict=True):
        assert g.geometry == w.geometry
        for name in snapio.FIELD_NAMES:
            a, b = getattr(g, name), getattr(w, name)
            assert a.dtype == b.dtype and a.shape == b.shape, name
            np.testing.assert_array_equal(a, b)
        assert g.owned.dtype == np.bool_
        assert set(g.coords) == set(w.coords)
        for name in w.coords:
            np.testing.assert_array_equal(g.coords[name], w.coords[name])


def _leftover_temps(directory: Path) -> list[Path]:
    return [p for p in directory.iterdir() if ".tmp-" in p.name]


@pytest.mark.parametrize("make", [_snap_1d, _snap_polar], ids=["1d", "polar-2-levels"])
def test_round_trip(tmp_path: Path, make) -> None:
    snap = make()
    path = tmp_path / "out" / "snap.h5"  # parent directory does not exist yet
    write_snapshot(path, snap)
    _assert_snapshots_equal(read_snapshot(path), snap)
    assert _leftover_temps(path.parent) == []
    with h5py.File(path, "r") as f:
        assert sorted(f.attrs) == ["config", "gamma", "scene", "step", "time"]
        assert [k for k in f] == [f"level{i}" for i in range(len(snap.levels))]
        assert f["level0"].attrs["geometry"] == snap.levels[0].geometry


def test_large_arrays_are_gzipped_small_ones_not(tmp_path: Path) -> None:
    x = np.linspace(0.0, 1.0, snapio.GZIP_MIN_SIZE + 10)
    small = _level("cartesian1d", {"x": x[:10]}, 1, 3)
    big = _level("cartesian1d", {"x": x}, 1, 4)
    snap = Snapshot(time=0.0, step=0, scene="s", gamma=1.4, config="", levels=(small, big))
    path = tmp_path / "big.h5"
    write_snapshot(path, snap)
    with h5py.File(path, "r") as f:
        assert f["level0/rho"].compression is None
        assert f["level1/rho"].compression == "gzip"
    _assert_snapshots_equal(read_snapshot(path), snap)


def test_write_rejects_inconsistent_shapes(tmp_path: Path) -> None:
    level = _level("cartesian2d", {"x": np.zeros((3, 4)), "y": np.zeros((3, 4))}, 2, 5)
    bad = LevelData(**{**level.__dict__, "u": np.zeros((3, 4, 2, 1))})
    with pytest.raises(ValueError, match="u has shape"):
        write_snapshot(tmp_path / "a.h5", Snapshot(0.0, 0, "s", 1.4, "", (bad,)))
    no_y = LevelData(**{**level.__dict__, "coords": {"x": np.zeros((3, 4))}})
    with pytest.raises(ValueError, match="needs coordinates"):
        write_snapshot(tmp_path / "a.h5", Snapshot(0.0, 0, "s", 1.4, "", (no_y,)))
    assert list(tmp_path.iterdir()) == []


def _fail_on_second_dataset(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make the second dataset write raise, i.e. fail half-way through the file."""
    original = h5py.Group.create_dataset
    calls = {"n": 0}

    def create_dataset(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:
            raise RuntimeError("simulated crash while writing a dataset")
        return original(self, *args, **kwargs)

    monkeypatch.setattr(h5py.Group, "create_dataset", create_dataset)


def _fail_in_file_creation(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make file creation leave a truncated file behind and raise."""

    def broken_file(name, *args, **kwargs):
        Path(name).write_bytes(b"\x89HDF\r\n\x1a\ntruncated")
        raise OSError("simulated crash while creating the file")

    monkeypatch.setattr(snapio.h5py, "File", broken_file)


def _fail_in_replace(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make the final rename fail after the temporary file is complete."""

    def broken_replace(src, dst):
        raise OSError("simulated crash before the rename")

    monkeypatch.setattr(snapio.os, "replace", broken_replace)


@pytest.mark.parametrize(
    "sabotage", [_fail_on_second_dataset, _fail_in_file_creation, _fail_in_replace], ids=lambda f: f.__name__
)
def test_failed_write_keeps_old_file_and_leaves_no_temp(tmp_path: Path, monkeypatch, sabotage) -> None:
    path = tmp_path / "snap.h5"
    old = _snap_1d()
    write_snapshot(path, old)
    old_bytes = path.read_bytes()
    with monkeypatch.context() as m:
        sabotage(m)
        with pytest.raises((RuntimeError, OSError), match="simulated crash"):
            write_snapshot(path, _snap_polar())
    assert path.read_bytes() == old_bytes
    _assert_snapshots_equal(read_snapshot(path), old)
    assert _leftover_temps(tmp_path) == []


def test_missing_file_raises_snapshot_error(tmp_path: Path) -> None:
    path = tmp_path / "nope.h5"
    with pytest.raises(SnapshotError) as info:
        read_snapshot(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)
    assert isinstance(info.value, ValueError)


def test_non_hdf5_file_raises_snapshot_error(tmp_path: Path) -> None:
    path = tmp_path / "notes.h5"
    path.write_text("not hdf5 at all\n")
    with pytest.raises(SnapshotError, match="not an HDF5 file") as info:
        read_snapshot(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("remove", "expected"),
    [
        (lambda f: f.attrs.__delitem__("gamma"), "'gamma'"),
        (lambda f: f["level1"].__delitem__("owned"), "'owned'"),
        (lambda f: f["level0"].__delitem__("theta"), "theta"),
        (lambda f: f["level0"].attrs.__delitem__("geometry"), "'geometry'"),
        (lambda f: [f.__delitem__(k) for k in list(f)], "'level0'"),
    ],
    ids=["attr", "dataset", "coordinate", "geometry", "no-levels"],
)
def test_incomplete_file_raises_snapshot_error(tmp_path: Path, remove, expected: str) -> None:
    path = tmp_path / "snap.h5"
    write_snapshot(path, _snap_polar())
    with h5py.File(path, "a") as f:
        remove(f)
    with pytest.raises(SnapshotError) as info:
        read_snapshot(path)
    message = str(info.value)
    assert str(path) in message and expected in message and "\n" not in message


# ----------------------------------------------------------------------------------------- plots


def _assert_png(path: Path, figsize: tuple[float, float]) -> None:
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    image = imread(path)
    assert image.shape[:2] == (round(figsize[1] * plots.DPI), round(figsize[0] * plots.DPI))


def _sod_like(n: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    x = (np.arange(n) + 0.5) / n
    rho = np.where(x < 0.5, 1.0, 0.125)
    return x, {"rho": rho, "u": 0.5 * np.exp(-((x - 0.5) ** 2) / 0.01), "p": rho, "e": 2.5 * np.ones(n)}


def test_plot_profiles(tmp_path: Path) -> None:
    x, fields = _sod_like(64)
    x_exact = np.linspace(0.0, 1.0, 500)
    _, exact = _sod_like(500)
    path = tmp_path / "figs" / "profiles.png"
    plots.plot_profiles(path, x, fields, exact=exact, x_exact=x_exact, title="Sod t=0.2")
    _assert_png(path, plots.PANEL_FIGSIZE)
    # two levels, unsorted points, one missing panel, exact on the numerical points
    order = np.random.default_rng(0).permutation(x.size)
    fine = x[order] > 0.5
    fields_no_e = {k: v[order] for k, v in fields.items() if k != "e"}
    path2 = tmp_path / "levels.png"
    plots.plot_profiles(path2, x[order], fields_no_e, exact=fields_no_e, markers_by_level=[~fine, fine], xlabel="r")
    _assert_png(path2, plots.PANEL_FIGSIZE)


def test_plot_scatter_radial(tmp_path: Path) -> None:
    c = _polar_coords(12, 24, 0.0, 1.0)
    r = c["r"]
    fields = {"rho": 1 + r**2, "u": -r, "p": 2 - r, "e": np.cos(c["theta"]) * 0.01 + 1}
    r_exact = np.linspace(0.0, 1.0, 200)
    exact = {"rho": 1 + r_exact**2, "u": -r_exact, "p": 2 - r_exact}
    path = tmp_path / "radial.png"
    inner = r < 0.5
    plots.plot_scatter_radial(
        path,
        r,
        fields,
        exact=exact,
        r_exact=r_exact,
        title="Noh",
        level_masks=[~inner, inner],
        interfaces=[0.2, 0.5],
    )
    _assert_png(path, plots.PANEL_FIGSIZE)
    fig = plots.scatter_radial_figure(r, fields, level_masks=[~inner, inner], interfaces=[0.2, 0.5])
    for ax in fig.axes:  # a window's two edges on every panel
        edges = [ln.get_xdata()[0] for ln in ax.get_lines() if ln.get_linestyle() == "--"]
        assert edges == [0.2, 0.5]
    # Cartesian cells: radii are all distinct, so the average uses histogram bins
    xc = (np.arange(30) + 0.5) / 30
    X, Y = np.meshgrid(xc, xc, indexing="ij")
    rr = np.hypot(X, Y)
    path2 = tmp_path / "radial_cart.png"
    plots.plot_scatter_radial(path2, rr, {"rho": 1 + rr, "p": rr})
    _assert_png(path2, plots.PANEL_FIGSIZE)


def test_radial_average_groups_equal_radii() -> None:
    c = _polar_coords(5, 8, 0.0, 1.0)
    values = c["r"] * 3 + np.cos(c["theta"])  # cos averages to 0 over a full ring
    r_mean, v_mean = plots._radial_average(c["r"].ravel(), values.ravel())
    np.testing.assert_allclose(r_mean, c["r"][:, 0])
    np.testing.assert_allclose(v_mean, 3 * c["r"][:, 0], atol=1e-12)


def test_plot_map_cartesian_polar_and_scattered(tmp_path: Path) -> None:
    xc = (np.arange(20) + 0.5) / 20
    X, Y = np.meshgrid(xc, xc[:15], indexing="ij")
    path = tmp_path / "map_cart.png"
    plots.plot_map(path, X, Y, X + Y, title="cartesian")
    _assert_png(path, plots.MAP_FIGSIZE)

    c = _polar_coords(10, 32, 0.2, 1.0)
    rho = 1 + c["r"]
    s = c["r"][:, 0]
    path2 = tmp_path / "map_polar.png"
    plots.plot_map(path2, c["x"], c["y"], rho, title="polar", cut=(s, rho[:, 0], 1 + s), cut_label="r")
    _assert_png(path2, plots.MAP_CUT_FIGSIZE)
    assert plots._polar_corners(c["x"], c["y"]) is not None
    assert not plots._is_rectilinear(c["x"], c["y"])

    pts = np.random.default_rng(1).uniform(-1, 1, (2, 200))
    path3 = tmp_path / "map_points.png"
    plots.plot_map(path3, pts[0], pts[1], np.hypot(*pts), cut=(np.arange(3.0), np.ones(3), None))
    _assert_png(path3, plots.MAP_CUT_FIGSIZE)
