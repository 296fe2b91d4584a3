"""The tables of a run config as frozen dataclasses that check themselves when built.

Each table normalises its values (ints to floats, lists to tuples) and raises a one-line `ConfigError` naming the
key. The names a table accepts come from the modules that own them: remeshing kernels and limiters from
`pgamr_jax.remeshing`, scenes from `pgamr_jax.scenes`, geometries and the ``[grid]`` keys each takes from
`pgamr_jax.geometry`, the hyperviscosity default from `physics`.
"""

from __future__ import annotations

import dataclasses
import types
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from ..geometry.radial import RADIAL_K as _RADIAL_K
from ..geometry.registry import GEOMETRY_SPECS, GeometrySpec, GridKey
from ..hierarchy import block_axes, block_cells
from ..physics import HYPERVISCOSITY
from ..remeshing import KERNELS as _KERNEL_REGISTRY
from ..remeshing import LEGACY_KERNELS
from ..remeshing import LIMITERS as _LIMITER_REGISTRY
from ..scenes.registry import SCENES
from .checks import (
    Check,
    ConfigError,
    as_bool,
    as_int,
    as_str,
    choice,
    err,
    freeze,
    integer,
    is_int,
    real,
    show,
    vector,
)
from .schema import SceneSchema

__all__ = [
    "GEOMETRIES",
    "KERNELS",
    "LIMITERS",
    "MAPPED_GEOMETRIES",
    "RADIAL_K",
    "RK_METHODS",
    "GridConfig",
    "NumericsConfig",
    "OutputConfig",
    "ParallelConfig",
    "PhysicsConfig",
    "PrecisionConfig",
    "RefinementConfig",
    "SceneConfig",
    "TimeConfig",
    "ViscosityConfig",
    "check_block",
    "scene_schema",
]

RK_METHODS: tuple[str, ...] = ("rk2", "rk4")
KERNELS: tuple[str, ...] = tuple(_KERNEL_REGISTRY)
"""`numerics.kernel`: the names of `pgamr_jax.remeshing.KERNELS`."""
LIMITERS: tuple[str, ...] = tuple(_LIMITER_REGISTRY)
"""`numerics.limiter`: the names of `pgamr_jax.remeshing.LIMITERS`."""


class _GeometryNames(Sequence[str]):
    """The names of the registered geometries that `pick` accepts, read from the registry on every use."""

    def __init__(self, pick: Callable[[GeometrySpec], bool]) -> None:
        self._pick = pick

    def _names(self) -> tuple[str, ...]:
        return tuple(name for name, spec in GEOMETRY_SPECS.items() if self._pick(spec))

    def __getitem__(self, index):  # type: ignore[override]
        return self._names()[index]

    def __len__(self) -> int:
        return len(self._names())

    def __repr__(self) -> str:
        return repr(self._names())


GEOMETRIES: Sequence[str] = _GeometryNames(lambda spec: True)
"""`grid.geometry`: the names of `pgamr_jax.geometry.GEOMETRY_SPECS`."""
MAPPED_GEOMETRIES: Sequence[str] = _GeometryNames(lambda spec: spec.mapped)
"""Geometries with a radial axis from r = 0, mapped to a uniform logical grid (a block is a disc; the bounded
limiter for them is `bounded_mapped`)."""
RADIAL_K: tuple[int, ...] = _RADIAL_K
"""Radial symmetry index: 1 planar, 2 cylindrical, 3 spherical (`geometry.radial`)."""


def _set(obj: Any, name: str, value: Any) -> None:
    object.__setattr__(obj, name, value)


def scene_schema(name: Any) -> SceneSchema:
    """The schema of scene ``name``, or a ConfigError listing the known scenes."""
    name = as_str("scene.name", name)
    if name not in SCENES:
        raise err("scene.name", f"unknown scene {show(name)} (known: {', '.join(SCENES)})")
    return SCENES[name]


@dataclass(frozen=True)
class SceneConfig:
    """``[scene]``: the scene name and its validated parameters (defaults filled in)."""

    name: str
    params: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        schema = scene_schema(self.name)
        _set(self, "params", types.MappingProxyType(schema.validate(self.params or {})))

    def __hash__(self) -> int:
        return hash((self.name, freeze(self.params)))

    @property
    def schema(self) -> SceneSchema:
        """The scene's schema (its parameters, checks and ``build``)."""
        return SCENES[self.name]


@dataclass(frozen=True)
class PhysicsConfig:
    """``[physics]``: ideal-gas ratio of specific heats."""

    gamma: float = 1.4
    """ratio of specific heats, > 1"""

    def __post_init__(self) -> None:
        _set(self, "gamma", real(gt=1)("physics.gamma", self.gamma))


def _int_words(key: GridKey) -> str:
    """What an int `GridKey` must be: "an even integer >= 8" (n_theta)."""
    m = key.multiple_of
    what = "an integer" if m in (None, 1) else "an even integer" if m == 2 else f"a multiple of {m}"
    return what + ("" if key.ge is None else f" >= {int(key.ge)}")


def _grid_check(key: GridKey, spec: GeometrySpec) -> Check:
    """The checker of a `GridKey` that geometry `spec` declares (floats: one per axis unless a length is given)."""
    if key.kind == "floats":
        base = vector(spec.dim if key.length is None else key.length)
    elif key.kind == "float":
        base = real(gt=key.gt, ge=key.ge)
    else:

        def base(path: str, value: Any) -> int:
            i = as_int(path, value)
            if (key.ge is not None and i < key.ge) or (key.multiple_of and i % key.multiple_of):
                raise err(path, f"must be {_int_words(key)}, got {i}")
            return i

    if key.choices is None:
        return base

    def check(path: str, value: Any) -> Any:
        v = base(path, value)
        if v not in key.choices:
            raise err(path, f"must be one of {', '.join(map(str, key.choices))}, got {show(v)}")
        return v

    return check


@dataclass(frozen=True)
class GridConfig:
    """``[grid]``: geometry and resolution of the particle-grid.

    ``n`` has one entry per axis for cartesian grids and the radial count only for polar2d
    (the angular count is ``n_theta``). ``lo``/``hi`` are for cartesian grids, ``r_max`` for
    polar2d / radial1d, ``k`` (1 planar, 2 cylindrical, 3 spherical) for radial1d only.
    Which keys a geometry takes, their checks and defaults are its `GeometrySpec`'s (`pgamr_jax/geometry/`).
    """

    geometry: str
    """the mapping of the logical grid (default: the scene's)"""
    n: tuple[int, ...]
    """cells per axis, each >= 8 (polar2d: the radial count only)"""
    lo: tuple[float, ...] | None = None
    """lower corner of a cartesian box, one number per axis"""
    hi: tuple[float, ...] | None = None
    """upper corner of a cartesian box, each > lo"""
    r_max: float | None = None
    """outer radius of polar2d / radial1d, > 0"""
    n_theta: int | None = None
    """polar2d: angular cells, even, >= 8"""
    k: int | None = None
    """radial1d: 1 planar, 2 cylindrical (default), 3 spherical"""

    def __post_init__(self) -> None:
        geo = choice(tuple(GEOMETRY_SPECS))("grid.geometry", self.geometry)
        _set(self, "geometry", geo)
        spec = GEOMETRY_SPECS[geo]

        n = self.n
        if not isinstance(n, (list, tuple)) or not all(is_int(v) for v in n):
            raise err("grid.n", f"expected a list of integers, got {show(n)}")
        if len(n) != spec.n_axes:
            count = "1 entry" if spec.n_axes == 1 else f"{spec.n_axes} entries"
            raise err("grid.n", f"{geo} needs {count}, got {show(n)}")
        for v in n:
            if v < 8:
                raise err("grid.n", f"each entry must be an integer >= 8, got {v}")
        _set(self, "n", tuple(int(v) for v in n))

        options = [f.name for f in dataclasses.fields(self) if f.name not in ("geometry", "n")]
        unknown = [key for key in spec.keys if key not in options]
        if unknown:
            raise err(f"grid.{unknown[0]}", f"geometry {geo} declares a key that [grid] does not have")
        takes = ", ".join(["n", *spec.keys])
        for name in options:
            if name not in spec.keys and getattr(self, name) is not None:
                raise err(f"grid.{name}", f"not allowed for geometry {geo} (it takes {takes})")
        for name, key in spec.keys.items():
            value = getattr(self, name)
            if value is None:
                if key.default is None:
                    raise err(f"grid.{name}", f"missing (required for geometry {geo})")
                value = key.default
            _set(self, name, _grid_check(key, spec)(f"grid.{name}", value))
        if spec.check is not None:
            try:
                spec.check(self)
            except ValueError as exc:
                raise ConfigError(exc) from None

    @property
    def spec(self) -> GeometrySpec:
        """The geometry's declaration: its keys, dimension, coordinates and ``build``."""
        return GEOMETRY_SPECS[self.geometry]

    @property
    def ndim(self) -> int:
        """Spatial dimension of the grid (1 or 2)."""
        return self.spec.dim


@dataclass(frozen=True)
class TimeConfig:
    """``[time]``: final time and either a CFL number or a fixed time step."""

    t_end: float
    """final time, > 0"""
    cfl: float | None = None
    """CFL number, 0 < cfl < 1 (exactly one of cfl and dt)"""
    dt: float | None = None
    """fixed time step, > 0 (exactly one of cfl and dt)"""

    def __post_init__(self) -> None:
        _set(self, "t_end", real(gt=0)("time.t_end", self.t_end))
        if (self.cfl is None) == (self.dt is None):
            raise ConfigError("time: give exactly one of 'cfl' and 'dt'")
        if self.cfl is not None:
            _set(self, "cfl", real(gt=0, lt=1)("time.cfl", self.cfl))
        if self.dt is not None:
            _set(self, "dt", real(gt=0)("time.dt", self.dt))


def _kernel(path: str, value: Any) -> str:
    """`numerics.kernel`, refusing an old combined kernel-and-limiter name with its new spelling."""
    if isinstance(value, str) and value in LEGACY_KERNELS:
        kernel, limiter = LEGACY_KERNELS[value]
        raise err(path, f'"{value}" is now numerics.kernel = "{kernel}" with numerics.limiter = "{limiter}"')
    return choice(KERNELS)(path, value)


@dataclass(frozen=True)
class NumericsConfig:
    """``[numerics]``: Runge-Kutta scheme, remeshing kernel and the limiter of the remeshed state."""

    rk: str = "rk2"
    """Runge-Kutta scheme"""
    kernel: str = "mp4"
    """remeshing kernel: mp4 (M'4, third order) or bspline4 (cubic B-spline, positive)"""
    limiter: str = "none"
    """what keeps the remeshed state admissible at strong shocks (`pgamr_jax/remeshing/registry.py`); none: the
    kernel alone"""

    def __post_init__(self) -> None:
        _set(self, "rk", choice(RK_METHODS)("numerics.rk", self.rk))
        _set(self, "kernel", _kernel("numerics.kernel", self.kernel))
        _set(self, "limiter", choice(LIMITERS)("numerics.limiter", self.limiter))


@dataclass(frozen=True)
class ViscosityConfig:
    """``[viscosity]``: artificial viscosity coefficients (quadratic, linear, g1, g2, the acoustic hyperviscosity
    c_4), all >= 0."""

    c_q: float = 1.0
    """quadratic artificial viscosity"""
    c_l: float = 0.5
    """linear artificial viscosity"""
    g1: float = 0.0
    """Noh's heat flux, sound-speed term"""
    g2: float = 0.0
    """Noh's heat flux, compression term"""
    c_4: float = HYPERVISCOSITY
    """acoustic hyperviscosity (`physics.HYPERVISCOSITY`)"""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            _set(self, f.name, real(ge=0)(f"viscosity.{f.name}", getattr(self, f.name)))


@dataclass(frozen=True)
class OutputConfig:
    """``[output]``: snapshot directory and interval in simulated time (both optional)."""

    dir: str | None = None
    """output directory (`pgamr run --out` wins)"""
    every: float | None = None
    """snapshot interval in simulated time, > 0"""

    def __post_init__(self) -> None:
        if self.dir is not None:
            as_str("output.dir", self.dir)
        if self.every is not None:
            _set(self, "every", real(gt=0)("output.every", self.every))


@dataclass(frozen=True)
class PrecisionConfig:
    """``[precision]``: run in float64 (``x64 = true``) or float32."""

    x64: bool = True
    """float64 (true) or float32 (false)"""

    def __post_init__(self) -> None:
        as_bool("precision.x64", self.x64)


WINDOW_KEYS = ("across", "threshold", "every", "buffer")
"""The ``[refinement]`` keys that only an adaptive window takes."""


@dataclass(frozen=True)
class RefinementConfig:
    """``[refinement]``: a fine level refined ``ratio`` times in space and time (the paper: 8), either a static
    block (``extent``) or a window that the flow places (``window``, `pgamr_jax/adaptive.py`).

    ``extent``: on cartesian grids lo, hi per axis (edges on coarse cell faces); on polar2d and radial1d the block
    radius R_f (the fine level is r < R_f, on polar2d the whole circle, refined in r only).
    ``window``: the width along axis 0 (x, or r) of a fine window over the whole of the other axes (or over the
    static span ``across`` of them, on cartesian grids), on coarse cell faces, moved every ``every`` coarse steps
    to cover the most cells whose scaled density or pressure jump exceeds ``threshold``, widened by ``buffer``
    coarse cells.
    A ``--set`` of ``extent`` removes the config's ``window`` and the other way round (as ``time.dt`` and
    ``time.cfl``), so an adaptive preset takes a static block from the command line."""

    ratio: int = 2
    """refinement ratio in space and time, >= 2"""
    extent: tuple[float, ...] = ()
    """static block: cartesian: lo, hi per axis on coarse faces; polar2d / radial1d: the block radius R_f"""
    window: float | None = None
    """adaptive window: its width along axis 0, > 0, on coarse cell faces (instead of extent)"""
    threshold: float | None = None
    """window: the scaled jump abs(f_j+1 - f_j-1) / (f_j+1 + f_j-1) of rho or p above which a coarse cell is marked
    (default 0.1; < 0 marks every cell, >= 1 none)"""
    every: int | None = None
    """window: coarse steps between regriddings, >= 1 (default 1)"""
    buffer: int | None = None
    """window: coarse cells by which the marked cells are widened, >= 0 (default 2)"""
    across: tuple[float, ...] = ()
    """window on a cartesian grid: lo, hi per axis after axis 0, on coarse faces, the window's static span there
    (default: the whole of those axes)"""

    def __post_init__(self) -> None:
        _set(self, "ratio", integer(ge=2)("refinement.ratio", self.ratio))
        _set(self, "extent", vector()("refinement.extent", self.extent))
        _set(self, "across", vector()("refinement.across", self.across))
        if self.window is None:
            for key in WINDOW_KEYS:
                if getattr(self, key) not in (None, ()):
                    raise ConfigError(f"refinement.{key}: only with refinement.window (an adaptive window)")
            return
        if self.extent:
            raise ConfigError("refinement: give either 'extent' (a static block) or 'window' (an adaptive one)")
        _set(self, "window", real(gt=0)("refinement.window", self.window))
        defaults = {"threshold": 0.1, "every": 1, "buffer": 2}
        for key, value in defaults.items():
            if getattr(self, key) is None:
                _set(self, key, value)
        _set(self, "threshold", real()("refinement.threshold", self.threshold))
        _set(self, "every", integer(ge=1)("refinement.every", self.every))
        _set(self, "buffer", integer(ge=0)("refinement.buffer", self.buffer))

    def window_cells(self, grid: GridConfig) -> int:
        """The window's width in coarse cells of axis 0 (ConfigError naming `refinement.window` off a face)."""
        lo, hi, n = grid.spec.build(grid).logical_axes[0]
        cells = self.window * n / (hi - lo)
        whole = round(cells)
        if abs(cells - whole) > 1e-9:
            raise ConfigError(
                f"refinement.window: {show(self.window)} is not a whole number of coarse cells ({cells:.6g} of "
                f"width {show((hi - lo) / n)})"
            )
        if whole < 1:
            raise ConfigError(
                f"refinement.window: {show(self.window)} is narrower than one coarse cell (width {show((hi - lo) / n)})"
            )
        if whole > n:
            raise ConfigError(
                f"refinement.window: {show(self.window)} is wider than axis 0 ({whole} coarse cells, the grid has {n})"
            )
        return whole

    def across_cells(self, grid: GridConfig) -> tuple[tuple[int, int], ...] | None:
        """The window's (start, stop) coarse cells on the axes after axis 0, None for the whole of them
        (ConfigError naming `refinement.across` off a face, outside the domain or on a grid that is not
        cartesian)."""
        if not self.across:
            return None
        geo = grid.spec.build(grid)
        if geo.block_is_disc or geo.ndim < 2:
            raise ConfigError("refinement.across: only on cartesian grids of 2 or 3 dimensions")
        box = geo.block_box
        try:
            cells = block_cells((box[0][0], box[0][1], *self.across), box, disc=False, key="refinement.across")
        except ValueError as exc:
            raise ConfigError(exc) from None
        return cells[1:]


@dataclass(frozen=True)
class ParallelConfig:
    """``[parallel]``: cut logical axis 0 (x, or r) into ``devices`` slabs, one per device: of the level, or of the
    fine level of a two-level run (`pgamr_jax/sharding.py`); 1 runs on one device."""

    devices: int = 1
    """devices (slabs along axis 0), >= 1"""

    def __post_init__(self) -> None:
        _set(self, "devices", integer(ge=1)("parallel.devices", self.devices))


def check_block(ref: RefinementConfig, grid: GridConfig) -> None:
    """The fine block lies inside the domain, on coarse cell faces (`hierarchy.block_axes`, the solver's rule, on the
    geometry that the grid builds)."""
    if ref.window is not None:
        ref.window_cells(grid)
        ref.across_cells(grid)
        return
    try:
        block_axes(grid.spec.build(grid), tuple(ref.extent), ref.ratio)
    except ValueError as exc:
        raise ConfigError(exc) from None
