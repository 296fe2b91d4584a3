"""The geometry registry: every geometry file declares a `GeometrySpec`, and the config, the solver's blocks and
the HDF5 output read it; a geometry registered from outside the package runs through the config loader.

The checks go over `GEOMETRY_SPECS` and each spec's own `example` grid, so a new geometry needs no edit here.
"""

import ast
import importlib
import pkgutil
from pathlib import Path

import numpy as np
import pytest

import pgamr_jax.geometry
from pgamr_jax import io
from pgamr_jax.config import GEOMETRIES, MAPPED_GEOMETRIES, ConfigError, GridConfig, config_from_dict, load_config
from pgamr_jax.geometry import GEOMETRY_SPECS, AbstractGeometry, Cartesian, GeometrySpec, GridKey
from pgamr_jax.geometry.registry import register, unregister
from pgamr_jax.hierarchy import block_axes, refine_geometry
from pgamr_jax.runner import make_geometry, run

SPECS = list(GEOMETRY_SPECS.values())
IDS = [s.name for s in SPECS]


def test_geometry_files_import_no_config():
    """The config reads the geometries, so no geometry file imports the config (the keys are declared as data)."""
    for path in Path(pgamr_jax.geometry.__file__).parent.glob("*.py"):
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.ImportFrom) and node.module:
                assert not node.module.lstrip(".").startswith("config"), (path.name, node.module)
                assert not node.module.startswith("pgamr_jax.config"), (path.name, node.module)


def _grid(spec: GeometrySpec, **over) -> GridConfig:
    return GridConfig(geometry=spec.name, **{**spec.example, **over})


def test_every_geometry_file_declares_its_specs():
    declared = []
    for info in pkgutil.iter_modules(pgamr_jax.geometry.__path__):
        if info.name in ("base", "registry"):
            continue
        module = importlib.import_module(f"pgamr_jax.geometry.{info.name}")
        specs = getattr(module, "SPECS", ()) + ((module.SPEC,) if hasattr(module, "SPEC") else ())
        assert specs, info.name
        declared += [s.name for s in specs]
    assert sorted(declared) == sorted(GEOMETRY_SPECS) == sorted(GEOMETRIES)
    assert {"cartesian1d", "cartesian2d", "polar2d", "radial1d"} <= set(GEOMETRY_SPECS)
    assert list(MAPPED_GEOMETRIES) == [s.name for s in SPECS if s.mapped]


@pytest.mark.parametrize("spec", SPECS, ids=IDS)
def test_spec_builds_its_geometry_with_its_coordinates(spec):
    """The example grid validates and builds; the geometry has the declared dimension, writes exactly the declared
    coordinates at its cell centres, and its cells tile the domain that its output nodes span."""
    grid = _grid(spec)
    geo = spec.build(grid)
    assert isinstance(geo, AbstractGeometry)
    assert grid.ndim == spec.dim == geo.ndim and grid.spec is spec
    assert geo.block_is_disc == spec.mapped
    coords = geo.output_coords()
    assert tuple(coords) == spec.coords
    assert all(np.shape(c) == geo.shape for c in coords.values())
    centres = np.asarray(geo.centres(0))
    first = coords.get("x", coords.get("r"))
    np.testing.assert_array_equal(first, centres[0])
    assert np.shape(geo.output_nodes()) == tuple(n + 1 for n in geo.shape) + (geo.vector_dim,)


@pytest.mark.parametrize("spec", SPECS, ids=IDS)
def test_grid_keys_are_refused_outside_their_geometry(spec):
    """Every [grid] key a geometry does not take is refused, naming the key; a required key it takes is missing."""
    options = [k for k in ("lo", "hi", "r_max", "n_theta", "k") if k not in spec.keys]
    for key in options:
        with pytest.raises(ConfigError, match=f"^grid.{key}: not allowed for geometry {spec.name} "):
            _grid(spec, **{key: 1})
    for key, declared in spec.keys.items():
        if declared.default is None:
            table = {k: v for k, v in spec.example.items() if k != key}
            with pytest.raises(ConfigError, match=f"^grid.{key}: missing \\(required for geometry {spec.name}\\)$"):
                GridConfig(geometry=spec.name, **table)


@pytest.mark.parametrize("spec", SPECS, ids=IDS)
@pytest.mark.parametrize("ratio", [2, 3])
def test_refined_block_covers_its_coarse_cells(spec, ratio):
    """A block over the lower half of every block axis: the fine geometry has `ratio` times the cells along each
    refined axis, and its cells' volumes sum to the volume of the coarse cells it covers (to round-off)."""
    geo = spec.build(_grid(spec))
    if geo.block_is_disc:
        extent = (0.5 * geo.block_box[0][1],)
    else:
        extent = tuple(v for lo, hi, _ in geo.block_box for v in (lo, 0.5 * (lo + hi)))
    axes = block_axes(geo, extent, ratio)
    fine = refine_geometry(geo, axes)
    assert fine.shape == tuple(ax.n_fine for ax in axes)
    assert all(ax.ratio in (1, ratio) for ax in axes) and axes[0].ratio == ratio
    covered = tuple(slice(ax.start, ax.start + ax.count) for ax in axes)
    coarse_volume = float(np.sum(np.asarray(geo.volumes(0))[covered]))
    np.testing.assert_allclose(float(np.sum(np.asarray(fine.volumes(0)))), coarse_volume, rtol=1e-13)


def test_unknown_geometry_is_one_line_naming_the_key_and_the_choices():
    with pytest.raises(ConfigError) as info:
        load_config("sod", ["grid.geometry=hexagonal"])
    choices = ", ".join(GEOMETRY_SPECS)
    assert str(info.value) == f"grid.geometry: must be one of {choices}, got 'hexagonal'"


LINE = GeometrySpec(
    name="line1d",
    description="a Cartesian segment under another name",
    dim=1,
    n_axes=1,
    keys={"lo": GridKey("floats", "left end"), "hi": GridKey("floats", "right end")},
    build=lambda g: Cartesian(tuple(g.n), tuple(g.lo), tuple(g.hi)),
    coords=("x",),
    example={"n": [8], "lo": [0.0], "hi": [1.0]},
    like="cartesian1d",
)
"""A geometry declared outside the package: the Cartesian segment, taken by the scenes for cartesian1d."""


@pytest.fixture
def line():
    register(LINE)
    try:
        yield LINE
    finally:
        unregister(LINE.name)


def _raw(geometry: str) -> dict:
    return {
        "scene": {
            "name": "riemann",
            "left": {"rho": 1.0, "u": 0.0, "p": 1.0},
            "right": {"rho": 0.125, "u": 0.0, "p": 0.1},
        },
        "grid": {"geometry": geometry, "n": [32], "lo": [0.0], "hi": [1.0]},
        "time": {"t_end": 0.02, "dt": 0.005},
    }


def _sod(geometry: str):
    return config_from_dict(_raw(geometry))


def test_registered_geometry_runs_through_the_config_loader(line, tmp_path):
    """Registered in code, a geometry is a `grid.geometry` choice, builds, round-trips through the written config,
    and runs: the segment is the cartesian1d grid, so its run is the cartesian1d run bit for bit."""
    assert "line1d" in GEOMETRIES
    cfg = _sod("line1d")
    assert cfg.grid.spec is line and make_geometry(cfg) == Cartesian((32,), (0.0,), (1.0,))
    assert cfg.with_overrides() == cfg
    with pytest.raises(ConfigError, match="^grid.r_max: not allowed for geometry line1d "):
        cfg.with_overrides("grid.r_max=1.0")
    with pytest.raises(ConfigError, match="^grid.geometry: scene 'riemann2d' needs cartesian2d, got line1d$"):
        config_from_dict({**_raw("line1d"), "scene": {"name": "riemann2d"}})
    result, reference = run(cfg), run(_sod("cartesian1d"))
    assert result.failure is None and result.steps == reference.steps == 4
    for q in ("rho", "mom", "ener"):
        np.testing.assert_array_equal(np.asarray(getattr(result.state, q)), np.asarray(getattr(reference.state, q)))
    path = tmp_path / "line.h5"
    io.write_snapshot(path, result.snapshot())
    back = io.read_snapshot(path)
    np.testing.assert_array_equal(back.levels[0].coords["x"], np.asarray(make_geometry(cfg).centres(0))[0])


def test_registered_geometry_leaves_with_unregister(line):
    unregister(line.name)
    try:
        assert "line1d" not in GEOMETRIES
        with pytest.raises(ConfigError, match="^grid.geometry: must be one of "):
            _sod("line1d")
    finally:
        register(line)
