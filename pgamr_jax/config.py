"""Run configuration: TOML presets and files, ``--set`` overrides, validation, and a TOML writer.

Why: every run is described by plain TOML so that it can be stored next to its results and
replayed. All checking happens here, at the edge, before any array is allocated: a bad value is
reported as one :class:`ConfigError` line naming the offending key by its dotted path
(``scene.left.rho: must be > 0, got -1.0``). This module deals only in strings, numbers and
tuples (no JAX import); turning a :class:`Config` into geometries, states and solvers is done
elsewhere.

Layout of a config file (tables and keys)::

    [scene]      name = "riemann", plus the scene's parameters (see ``SCENES``)
    [physics]    gamma
    [grid]       geometry, n, lo, hi, r_max, n_theta, k
    [time]       t_end, and exactly one of cfl / dt
    [numerics]   rk, kernel
    [viscosity]  c_q, c_l, g1, g2
    [output]     dir, every
    [precision]  x64
    [refinement] ratio, extent   (optional; placeholder)
    [calibrate]  what `pgamr calibrate` minimises (optional; `calibration_config.py`, ignored by `pgamr run`)
    [parallel]   devices         (optional; absent = one device)
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
import types
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

__all__ = [
    "DEFAULT_PRESET",
    "GEOMETRIES",
    "KERNELS",
    "MAPPED_GEOMETRIES",
    "RADIAL_K",
    "REQUIRED",
    "RK_METHODS",
    "SCENES",
    "TABLES",
    "Config",
    "ConfigError",
    "GridConfig",
    "NumericsConfig",
    "OutputConfig",
    "ParallelConfig",
    "ParamSpec",
    "PhysicsConfig",
    "PrecisionConfig",
    "RefinementConfig",
    "SceneConfig",
    "SceneSchema",
    "TimeConfig",
    "ViscosityConfig",
    "config_from_dict",
    "config_to_toml",
    "dumps_toml",
    "list_presets",
    "load_config",
    "load_config_text",
    "overrides_from_file",
]

DEFAULT_PRESET = "noh_paper"
"""Preset used when no config source is given."""

GEOMETRIES: tuple[str, ...] = ("cartesian1d", "cartesian2d", "polar2d", "radial1d")
RK_METHODS: tuple[str, ...] = ("rk2", "rk4")
KERNELS: tuple[str, ...] = (
    "mp4",
    "bspline4",
    "mp4_positive",
    "mp4_limited",
    "mp4_positive_hat",
    "mp4_positive_polar",
    "mp4_limited_mapped",
)
MAPPED_GEOMETRIES: tuple[str, ...] = ("polar2d", "radial1d")
"""Geometries with a radial axis from r = 0, mapped to a uniform logical grid (a block is a disc; the limited
remesher for them is `mp4_limited_mapped`)."""
RADIAL_K: tuple[int, ...] = (1, 2, 3)
"""Radial symmetry index: 1 planar, 2 cylindrical, 3 spherical."""

TABLES: tuple[str, ...] = (
    "scene",
    "physics",
    "grid",
    "time",
    "numerics",
    "viscosity",
    "output",
    "precision",
    "refinement",
    "calibrate",
    "parallel",
)
"""Top-level tables, in the order :func:`config_to_toml` writes them."""

_N_LEN = {"cartesian1d": 1, "cartesian2d": 2, "polar2d": 1, "radial1d": 1}
_BOX_DIM = {"cartesian1d": 1, "cartesian2d": 2}


class ConfigError(ValueError):
    """Invalid configuration; the message is one line naming the offending dotted key."""

    def __init__(self, message: object) -> None:
        super().__init__(" ".join(str(message).splitlines()))


# --------------------------------------------------------------------------------------------
# value checkers: (dotted path, raw value) -> normalised value, or ConfigError
# --------------------------------------------------------------------------------------------

Check = Callable[[str, Any], Any]


def _clean(text: str) -> str:
    """Escape non-printable characters so that a message stays on one line."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def _show(value: Any) -> str:
    """Short one-line repr of a user value."""
    text = _clean(repr(_plain(value)))
    return text if len(text) <= 60 else text[:57] + "..."


def _err(path: str, message: str) -> ConfigError:
    return ConfigError(f"{_clean(path)}: {message}")


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_num(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _as_float(path: str, value: Any) -> float:
    if not _is_num(value):
        raise _err(path, f"expected a number, got {_show(value)}")
    try:
        out = float(value)
    except OverflowError:
        out = math.inf
    if not math.isfinite(out):
        raise _err(path, f"must be finite, got {_show(value)}")
    return out


def _as_int(path: str, value: Any) -> int:
    if not _is_int(value):
        raise _err(path, f"expected an integer, got {_show(value)}")
    return int(value)


def _as_str(path: str, value: Any) -> str:
    if not isinstance(value, str):
        raise _err(path, f"expected a string, got {_show(value)}")
    return value


def _as_bool(path: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise _err(path, f"expected a boolean, got {_show(value)}")
    return value


def _as_table(path: str, value: Any) -> dict[str, Any]:
    if not isinstance(value, Mapping):
        raise _err(path, f"expected a table, got {_show(value)}")
    return {str(k): v for k, v in value.items()}


def _bounds_text(gt: float | None, ge: float | None, lt: float | None) -> str:
    parts = [f"{op} {b}" for op, b in ((">", gt), (">=", ge), ("<", lt)) if b is not None]
    return " and ".join(parts)


def _real(gt: float | None = None, ge: float | None = None, lt: float | None = None) -> Check:
    """Checker for a float (ints accepted) with optional bounds."""

    def check(path: str, value: Any) -> float:
        x = _as_float(path, value)
        bad = (gt is not None and not x > gt) or (ge is not None and not x >= ge)
        if bad or (lt is not None and not x < lt):
            raise _err(path, f"must be {_bounds_text(gt, ge, lt)}, got {_show(x)}")
        return x

    return check


def _integer(ge: int | None = None) -> Check:
    """Checker for an int (floats and bools refused) with an optional lower bound."""

    def check(path: str, value: Any) -> int:
        i = _as_int(path, value)
        if ge is not None and i < ge:
            raise _err(path, f"must be an integer >= {ge}, got {i}")
        return i

    return check


def _choice(allowed: Sequence[str]) -> Check:
    """Checker for a string from ``allowed``."""

    def check(path: str, value: Any) -> str:
        s = _as_str(path, value)
        if s not in allowed:
            raise _err(path, f"must be one of {', '.join(allowed)}, got {_show(s)}")
        return s

    return check


def _vector(length: int | None = None) -> Check:
    """Checker for a list of floats (of a fixed length if given), returned as a tuple."""
    what = f"a list of {length} numbers" if length is not None else "a list of numbers"

    def check(path: str, value: Any) -> tuple[float, ...]:
        if not isinstance(value, (list, tuple)) or not all(_is_num(v) for v in value):
            raise _err(path, f"expected {what}, got {_show(value)}")
        if length is not None and len(value) != length:
            raise _err(path, f"expected {what}, got {_show(value)}")
        return tuple(_as_float(path, v) for v in value)

    return check


def _no_unknown(table: Mapping[str, Any], path: str, known: Sequence[str]) -> None:
    for key in table:
        if key not in known:
            raise ConfigError(f"unknown key '{_clean(_join(path, key))}' (known: {', '.join(known)})")


def _record(fields_: Mapping[str, Check]) -> Check:
    """Checker for a table with exactly the keys of ``fields_``, returned as a plain dict."""

    def check(path: str, value: Any) -> dict[str, Any]:
        table = _as_table(path, value)
        _no_unknown(table, path, list(fields_))
        out = {}
        for key, sub in fields_.items():
            if key not in table:
                raise _err(_join(path, key), "missing")
            out[key] = sub(_join(path, key), table[key])
        return out

    return check


def _set(obj: Any, name: str, value: Any) -> None:
    object.__setattr__(obj, name, value)


def _plain(value: Any) -> Any:
    """Mappings (and dataclasses) to dicts and tuples to lists, recursively (TOML-shaped data)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def _freeze(value: Any) -> Any:
    """Hashable form of nested mappings / sequences."""
    if isinstance(value, Mapping):
        return tuple((k, _freeze(v)) for k, v in value.items())
    if isinstance(value, (list, tuple)):
        return tuple(_freeze(v) for v in value)
    return value


# --------------------------------------------------------------------------------------------
# scene schemas
# --------------------------------------------------------------------------------------------


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


REQUIRED: Any = _Required()
"""Default marker of a scene parameter that must be given."""


@dataclass(frozen=True)
class ParamSpec:
    """One scene parameter: default (or ``REQUIRED``), checker and a one-line doc."""

    default: Any
    check: Check
    doc: str

    @property
    def required(self) -> bool:
        return self.default is REQUIRED


@dataclass(frozen=True)
class SceneSchema:
    """Parameters of one scene, the geometries it runs on and its extra checks.

    ``default_grid`` fills missing ``[grid]`` keys when the grid's geometry is (or defaults to)
    ``default_grid["geometry"]``. ``check`` validates the parameters together; ``check_grid``
    validates them against the grid.
    """

    name: str
    description: str
    params: Mapping[str, ParamSpec]
    geometries: tuple[str, ...]
    default_grid: Mapping[str, Any] = field(default_factory=dict)
    check: Callable[[Mapping[str, Any]], None] | None = None
    check_grid: Callable[[Mapping[str, Any], GridConfig], None] | None = None

    def validate(self, params: Mapping[str, Any]) -> dict[str, Any]:
        """Checked parameters with defaults filled in (path prefix ``scene``)."""
        table = _as_table("scene", params)
        _no_unknown(table, "scene", ["name", *self.params])
        out: dict[str, Any] = {}
        for key, spec in self.params.items():
            path = f"scene.{key}"
            if key in table:
                out[key] = spec.check(path, table[key])
            elif spec.required:
                raise _err(path, "missing")
            else:
                out[key] = spec.check(path, _plain(spec.default))
        if self.check is not None:
            self.check(out)
        return out


_STATE_1D = _record({"rho": _real(gt=0), "u": _real(), "p": _real(ge=0)})
_STATE_2D = _record({"rho": _real(gt=0), "u": _real(), "v": _real(), "p": _real(ge=0)})


def _quadrant(rho: float, u: float, v: float, p: float) -> dict[str, float]:
    return {"rho": rho, "u": u, "v": v, "p": p}


def _inside_axis0(key: str) -> Callable[[Mapping[str, Any], GridConfig], None]:
    """Cross check: ``scene.<key>`` lies strictly inside the grid on axis 0."""

    def check(params: Mapping[str, Any], grid: GridConfig) -> None:
        assert grid.lo is not None and grid.hi is not None
        x, lo, hi = params[key], grid.lo[0], grid.hi[0]
        if not lo < x < hi:
            where = f"strictly inside the grid ({lo!r}, {hi!r}) on axis 0"
            raise _err(f"scene.{key}", f"must lie {where}, got {x!r}")

    return check


def _inside_box(key: str, strict: bool) -> Callable[[Mapping[str, Any], GridConfig], None]:
    """Cross check: the point ``scene.<key>`` lies inside the 2D grid box."""

    def check(params: Mapping[str, Any], grid: GridConfig) -> None:
        assert grid.lo is not None and grid.hi is not None
        pt = params[key]
        ok = all((lo < x < hi) if strict else (lo <= x <= hi) for x, lo, hi in zip(pt, grid.lo, grid.hi, strict=True))
        if not ok:
            how = "strictly inside" if strict else "inside"
            box = f"lo={list(grid.lo)!r}, hi={list(grid.hi)!r}"
            raise _err(f"scene.{key}", f"must lie {how} the grid ({box}), got {list(pt)!r}")

    return check


def _origin_on_grid(params: Mapping[str, Any], grid: GridConfig) -> None:
    """Cross check: a Cartesian box either starts at the origin (a symmetry plane) or contains it."""
    if grid.lo is None or grid.hi is None:
        return
    for a, (lo, hi) in enumerate(zip(grid.lo, grid.hi, strict=True)):
        if not (lo == 0.0 or lo < 0.0 < hi):
            raise _err("grid.lo", f"axis {a} must start at 0 (a symmetry plane) or contain 0, got [{lo!r}, {hi!r}]")


def _check_entropy_wave(params: Mapping[str, Any]) -> None:
    a, rho0 = params["amplitude"], params["rho0"]
    if not 0.0 <= a < rho0:
        raise _err("scene.amplitude", f"must satisfy 0 <= amplitude < rho0 ({rho0!r}), got {a!r}")


SCENES: dict[str, SceneSchema] = {
    s.name: s
    for s in (
        SceneSchema(
            name="riemann",
            description="1D Riemann problem (shock tube): left/right states separated at x0",
            params={
                "left": ParamSpec(REQUIRED, _STATE_1D, "left state {rho > 0, u, p >= 0}"),
                "right": ParamSpec(REQUIRED, _STATE_1D, "right state {rho > 0, u, p >= 0}"),
                "x0": ParamSpec(0.5, _real(), "initial discontinuity position on axis 0, inside the grid"),
            },
            geometries=("cartesian1d", "cartesian2d"),
            default_grid={"geometry": "cartesian1d", "lo": [0.0], "hi": [1.0]},
            check_grid=_inside_axis0("x0"),
        ),
        SceneSchema(
            name="shu_osher",
            description="Shu-Osher shock / entropy-wave interaction (Mach 3 shock into a sine density)",
            params={
                "amplitude": ParamSpec(0.2, _real(ge=0, lt=1), "amplitude of the density sine, 0 <= a < 1"),
                "wavenumber": ParamSpec(5.0, _real(), "wavenumber of the density sine"),
                "x0": ParamSpec(-4.0, _real(), "initial shock position, inside the grid"),
            },
            geometries=("cartesian1d",),
            default_grid={"geometry": "cartesian1d", "lo": [-5.0], "hi": [5.0]},
            check_grid=_inside_axis0("x0"),
        ),
        SceneSchema(
            name="riemann2d",
            description="2D four-quadrant Riemann problem (Lax-Liu); defaults are configuration 3",
            params={
                "split": ParamSpec([0.8, 0.8], _vector(2), "[x, y] where the quadrants meet"),
                "ne": ParamSpec(_quadrant(1.5, 0.0, 0.0, 1.5), _STATE_2D, "x > split.x, y > split.y"),
                "nw": ParamSpec(_quadrant(0.5323, 1.206, 0.0, 0.3), _STATE_2D, "x < split.x, y > split.y"),
                "sw": ParamSpec(_quadrant(0.138, 1.206, 1.206, 0.029), _STATE_2D, "x < split.x, y < split.y"),
                "se": ParamSpec(_quadrant(0.5323, 0.0, 1.206, 0.3), _STATE_2D, "x > split.x, y < split.y"),
            },
            geometries=("cartesian2d",),
            default_grid={"geometry": "cartesian2d", "lo": [0.0, 0.0], "hi": [1.0, 1.0]},
            check_grid=_inside_box("split", strict=True),
        ),
        SceneSchema(
            name="entropy_wave",
            description="smooth density wave advected at constant velocity and pressure (exact: translation)",
            params={
                "rho0": ParamSpec(1.0, _real(gt=0), "mean density, > 0"),
                "amplitude": ParamSpec(0.2, _real(), "density amplitude, 0 <= amplitude < rho0"),
                "u": ParamSpec(1.0, _real(), "advection velocity along x"),
                "v": ParamSpec(0.0, _real(), "advection velocity along y (2D only)"),
                "p": ParamSpec(1.0, _real(gt=0), "uniform pressure, > 0"),
                "periods": ParamSpec(1, _integer(ge=1), "number of wavelengths across the domain, >= 1"),
            },
            geometries=("cartesian1d", "cartesian2d"),
            default_grid={"geometry": "cartesian1d", "lo": [0.0], "hi": [1.0]},
            check=_check_entropy_wave,
        ),
        SceneSchema(
            name="isentropic_vortex",
            description="isentropic vortex advected by a uniform flow (exact: translation)",
            params={
                "beta": ParamSpec(5.0, _real(ge=0), "vortex strength, >= 0"),
                "u_inf": ParamSpec(1.0, _real(), "free-stream velocity along x"),
                "v_inf": ParamSpec(1.0, _real(), "free-stream velocity along y"),
                "centre": ParamSpec([0.0, 0.0], _vector(2), "[x, y] initial vortex centre, inside the grid"),
            },
            geometries=("cartesian2d",),
            default_grid={"geometry": "cartesian2d", "lo": [-5.0, -5.0], "hi": [5.0, 5.0]},
            check_grid=_inside_box("centre", strict=False),
        ),
        SceneSchema(
            name="noh",
            description="Noh implosion: cold gas moving towards the origin at speed u0",
            params={
                "rho0": ParamSpec(1.0, _real(gt=0), "initial density, > 0"),
                "u0": ParamSpec(1.0, _real(gt=0), "inflow speed towards the origin, > 0"),
                "p0": ParamSpec(1e-6, _real(ge=0), "initial pressure, >= 0"),
            },
            geometries=GEOMETRIES,
            default_grid={"geometry": "radial1d", "r_max": 1.0},
        ),
        SceneSchema(
            name="sedov",
            description="Sedov-Taylor blast wave: energy e0 released at the origin in gas at rest",
            params={
                "rho0": ParamSpec(1.0, _real(gt=0), "ambient density, > 0"),
                "e0": ParamSpec(1.0, _real(gt=0), "blast energy of the whole symmetric problem, > 0"),
                "p0": ParamSpec(1e-5, _real(gt=0), "ambient pressure, > 0 (the exact solution is that of p0 = 0)"),
                "cells": ParamSpec(1, _integer(ge=1), "e0 fills the cells within this many cell widths of the origin"),
            },
            geometries=("radial1d", "cartesian2d"),
            default_grid={"geometry": "radial1d", "r_max": 1.2},
            check_grid=_origin_on_grid,
        ),
    )
}
"""Registry of scenes by name (what ``pgamr scenes`` lists)."""


def _schema(name: Any) -> SceneSchema:
    name = _as_str("scene.name", name)
    if name not in SCENES:
        raise _err("scene.name", f"unknown scene {_show(name)} (known: {', '.join(SCENES)})")
    return SCENES[name]


# --------------------------------------------------------------------------------------------
# tables
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SceneConfig:
    """``[scene]``: the scene name and its validated parameters (defaults filled in)."""

    name: str
    params: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        schema = _schema(self.name)
        _set(self, "params", types.MappingProxyType(schema.validate(self.params or {})))

    def __hash__(self) -> int:
        return hash((self.name, _freeze(self.params)))


@dataclass(frozen=True)
class PhysicsConfig:
    """``[physics]``: ideal-gas ratio of specific heats."""

    gamma: float = 1.4

    def __post_init__(self) -> None:
        _set(self, "gamma", _real(gt=1)("physics.gamma", self.gamma))


@dataclass(frozen=True)
class GridConfig:
    """``[grid]``: geometry and resolution of the particle-grid.

    ``n`` has one entry per axis for cartesian grids and the radial count only for polar2d
    (the angular count is ``n_theta``). ``lo``/``hi`` are for cartesian grids, ``r_max`` for
    polar2d / radial1d, ``k`` (1 planar, 2 cylindrical, 3 spherical) for radial1d only.
    """

    geometry: str
    n: tuple[int, ...]
    lo: tuple[float, ...] | None = None
    hi: tuple[float, ...] | None = None
    r_max: float | None = None
    n_theta: int | None = None
    k: int | None = None

    def __post_init__(self) -> None:
        geo = _choice(GEOMETRIES)("grid.geometry", self.geometry)
        _set(self, "geometry", geo)

        n = self.n
        if not isinstance(n, (list, tuple)) or not all(_is_int(v) for v in n):
            raise _err("grid.n", f"expected a list of integers, got {_show(n)}")
        if len(n) != _N_LEN[geo]:
            count = "1 entry" if _N_LEN[geo] == 1 else f"{_N_LEN[geo]} entries"
            raise _err("grid.n", f"{geo} needs {count}, got {_show(n)}")
        for v in n:
            if v < 8:
                raise _err("grid.n", f"each entry must be an integer >= 8, got {v}")
        _set(self, "n", tuple(int(v) for v in n))

        def refuse(name: str, hint: str) -> None:
            if getattr(self, name) is not None:
                raise _err(f"grid.{name}", f"not allowed for geometry {geo} ({hint})")

        def need(name: str) -> Any:
            value = getattr(self, name)
            if value is None:
                raise _err(f"grid.{name}", f"missing (required for geometry {geo})")
            return value

        if geo in _BOX_DIM:
            for name in ("r_max", "n_theta", "k"):
                refuse(name, "use lo/hi")
            lo = _vector(_BOX_DIM[geo])("grid.lo", need("lo"))
            hi = _vector(_BOX_DIM[geo])("grid.hi", need("hi"))
            if not all(h > l for l, h in zip(lo, hi, strict=True)):
                got = f"lo={list(lo)!r}, hi={list(hi)!r}"
                raise _err("grid.hi", f"each entry must be > the grid.lo entry, got {got}")
            _set(self, "lo", lo)
            _set(self, "hi", hi)
            return

        for name in ("lo", "hi"):
            refuse(name, "use r_max")
        _set(self, "r_max", _real(gt=0)("grid.r_max", need("r_max")))
        if geo == "polar2d":
            refuse("k", "k is for radial1d")
            nt = _as_int("grid.n_theta", need("n_theta"))
            if nt < 8 or nt % 2:
                raise _err("grid.n_theta", f"must be an even integer >= 8, got {nt}")
            _set(self, "n_theta", nt)
        else:
            refuse("n_theta", "n_theta is for polar2d")
            k = 2 if self.k is None else _as_int("grid.k", self.k)
            if k not in RADIAL_K:
                raise _err("grid.k", f"must be one of {', '.join(map(str, RADIAL_K))}, got {k}")
            _set(self, "k", k)

    @property
    def ndim(self) -> int:
        """Spatial dimension of the grid (1 or 2)."""
        return 2 if self.geometry in ("cartesian2d", "polar2d") else 1


@dataclass(frozen=True)
class TimeConfig:
    """``[time]``: final time and either a CFL number or a fixed time step."""

    t_end: float
    cfl: float | None = None
    dt: float | None = None

    def __post_init__(self) -> None:
        _set(self, "t_end", _real(gt=0)("time.t_end", self.t_end))
        if (self.cfl is None) == (self.dt is None):
            raise ConfigError("time: give exactly one of 'cfl' and 'dt'")
        if self.cfl is not None:
            _set(self, "cfl", _real(gt=0, lt=1)("time.cfl", self.cfl))
        if self.dt is not None:
            _set(self, "dt", _real(gt=0)("time.dt", self.dt))


@dataclass(frozen=True)
class NumericsConfig:
    """``[numerics]``: Runge-Kutta scheme and remeshing kernel."""

    rk: str = "rk2"
    kernel: str = "mp4"

    def __post_init__(self) -> None:
        _set(self, "rk", _choice(RK_METHODS)("numerics.rk", self.rk))
        _set(self, "kernel", _choice(KERNELS)("numerics.kernel", self.kernel))


HYPERVISCOSITY = 0.1
"""Default c_4. Remeshing at small displacements with centred differences is linearly unstable in slow flow
(0 < U/c < 0.5; `benchmarks/linear_stability.py`); the smallest c_4 that brings the spectral radius of one step
back to 1 is 0.067, 0.058, 0.050, 0.048, 0.073 at sigma = c dt / h = 0.1, 0.2, 0.4, 0.8, 1 (plain M'4, RK2,
n = 64; the damping applied once a step, `LevelSolver.hyperviscous_rates`): 0.1 has a margin of 1.37 over the
largest (1.5 for sigma <= 0.8)."""


@dataclass(frozen=True)
class ViscosityConfig:
    """``[viscosity]``: artificial viscosity coefficients (quadratic, linear, g1, g2, the acoustic hyperviscosity
    c_4), all >= 0."""

    c_q: float = 1.0
    c_l: float = 0.5
    g1: float = 0.0
    g2: float = 0.0
    c_4: float = HYPERVISCOSITY

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            _set(self, f.name, _real(ge=0)(f"viscosity.{f.name}", getattr(self, f.name)))


@dataclass(frozen=True)
class OutputConfig:
    """``[output]``: snapshot directory and interval in simulated time (both optional)."""

    dir: str | None = None
    every: float | None = None

    def __post_init__(self) -> None:
        if self.dir is not None:
            _as_str("output.dir", self.dir)
        if self.every is not None:
            _set(self, "every", _real(gt=0)("output.every", self.every))


@dataclass(frozen=True)
class PrecisionConfig:
    """``[precision]``: run in float64 (``x64 = true``) or float32."""

    x64: bool = True

    def __post_init__(self) -> None:
        _as_bool("precision.x64", self.x64)


@dataclass(frozen=True)
class RefinementConfig:
    """``[refinement]``: a static fine block refined ``ratio`` times in space and time (the paper: 8).

    ``extent``: on cartesian grids lo, hi per axis (edges on coarse cell faces); on polar2d and radial1d the block
    radius R_f (the fine level is r < R_f, on polar2d the whole circle, refined in r only)."""

    ratio: int = 2
    extent: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        _set(self, "ratio", _integer(ge=2)("refinement.ratio", self.ratio))
        _set(self, "extent", _vector()("refinement.extent", self.extent))


@dataclass(frozen=True)
class ParallelConfig:
    """``[parallel]``: cut logical axis 0 (x, or r) into ``devices`` slabs, one per device: of the level, or of the
    fine level of a two-level run (`pgamr_jax/sharding.py`); 1 runs on one device."""

    devices: int = 1

    def __post_init__(self) -> None:
        _set(self, "devices", _integer(ge=1)("parallel.devices", self.devices))


@dataclass(frozen=True)
class Config:
    """A complete, validated run configuration. ``source`` is not part of equality."""

    scene: SceneConfig
    physics: PhysicsConfig
    grid: GridConfig
    time: TimeConfig
    numerics: NumericsConfig
    viscosity: ViscosityConfig
    output: OutputConfig
    precision: PrecisionConfig
    refinement: RefinementConfig | None = None
    calibrate: Any = None
    """`calibration_config.CalibrateConfig` or None (imported lazily: that module builds on this one)."""
    parallel: ParallelConfig | None = None
    source: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        schema = _schema(self.scene.name)
        if self.grid.geometry not in schema.geometries:
            need = " or ".join(schema.geometries)
            raise _err("grid.geometry", f"scene '{schema.name}' needs {need}, got {self.grid.geometry}")
        if schema.check_grid is not None:
            schema.check_grid(self.scene.params, self.grid)
        if self.refinement is not None:
            _check_block(self.refinement, self.grid)
        if self.parallel is not None and self.parallel.devices > 1 and self.refinement is None:
            if self.grid.n[0] % self.parallel.devices:
                raise _err("parallel.devices", f"{self.parallel.devices} does not divide grid.n[0] = {self.grid.n[0]}")

    def with_overrides(self, *specs: str) -> Config:
        """This config with ``--set``-style overrides ("dotted.key=VALUE") applied, validated anew."""
        return load_config_text(config_to_toml(self), specs, source=self.source)

    @property
    def devices(self) -> int:
        """Devices the run is spread over ([parallel] devices; 1 without the table)."""
        return 1 if self.parallel is None else self.parallel.devices


def _check_block(ref: RefinementConfig, grid: GridConfig) -> None:
    """The fine block lies inside the domain, on coarse cell faces."""
    ext = ref.extent
    if grid.geometry in MAPPED_GEOMETRIES:
        if len(ext) != 1:
            raise _err("refinement.extent", f"give the block radius R_f (one number), got {list(ext)}")
        edges = [(0, 0.0, ext[0], 0.0, grid.r_max, grid.n[0])]
    else:
        if len(ext) != 2 * len(grid.n):
            raise _err("refinement.extent", f"give lo, hi per axis ({2 * len(grid.n)} numbers), got {list(ext)}")
        edges = [(a, ext[2 * a], ext[2 * a + 1], grid.lo[a], grid.hi[a], grid.n[a]) for a in range(len(grid.n))]
    for axis, b0, b1, lo, hi, n in edges:
        if not (lo <= b0 < b1 <= hi):
            raise _err("refinement.extent", f"axis {axis}: block [{b0}, {b1}] is not inside the domain [{lo}, {hi}]")
        for b in (b0, b1):
            cells = (b - lo) / (hi - lo) * n
            if abs(cells - round(cells)) > 1e-9:
                raise _err("refinement.extent", f"axis {axis}: edge {b} is not on a coarse cell face")


# --------------------------------------------------------------------------------------------
# loading
# --------------------------------------------------------------------------------------------


def _build(cls: type, table: dict[str, Any], path: str) -> Any:
    """Construct table dataclass ``cls`` from ``table``, refusing unknown and missing keys."""
    fs = dataclasses.fields(cls)
    _no_unknown(table, path, [f.name for f in fs])
    for f in fs:
        no_default = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        if no_default and f.name not in table:
            raise _err(f"{path}.{f.name}", "missing")
    return cls(**table)


def config_from_dict(raw: Mapping[str, Any], source: str = "<dict>") -> Config:
    """Validate a raw TOML-shaped dict into a :class:`Config`."""
    top = _as_table("config", raw)
    _no_unknown(top, "", TABLES)
    tables = {name: _as_table(name, top[name]) for name in TABLES if name in top}

    scene_t = dict(tables.get("scene", {}))
    if "name" not in scene_t:
        raise _err("scene.name", "missing")
    name = scene_t.pop("name")
    scene = SceneConfig(name=name, params=scene_t)

    grid_t = dict(tables.get("grid", {}))
    defaults = SCENES[scene.name].default_grid
    if grid_t.get("geometry", defaults.get("geometry")) == defaults.get("geometry"):
        for key, value in defaults.items():
            grid_t.setdefault(key, _plain(value))

    refinement = tables.get("refinement")
    calibrate = None
    if "calibrate" in tables:
        from .calibration_config import CalibrateConfig

        calibrate = CalibrateConfig.parse(tables["calibrate"])
    parallel = tables.get("parallel")
    return Config(
        scene=scene,
        physics=_build(PhysicsConfig, tables.get("physics", {}), "physics"),
        grid=_build(GridConfig, grid_t, "grid"),
        time=_build(TimeConfig, tables.get("time", {}), "time"),
        numerics=_build(NumericsConfig, tables.get("numerics", {}), "numerics"),
        viscosity=_build(ViscosityConfig, tables.get("viscosity", {}), "viscosity"),
        output=_build(OutputConfig, tables.get("output", {}), "output"),
        precision=_build(PrecisionConfig, tables.get("precision", {}), "precision"),
        refinement=None if refinement is None else _build(RefinementConfig, refinement, "refinement"),
        calibrate=calibrate,
        parallel=None if parallel is None else _build(ParallelConfig, parallel, "parallel"),
        source=source,
    )


def _presets_dir(presets_dir: str | os.PathLike[str] | None) -> Path:
    if presets_dir is not None:
        return Path(presets_dir)
    env = os.environ.get("PGAMR_CONFIGS")
    if env:
        return Path(env).expanduser()
    return Path(__file__).resolve().parent.parent / "configs"


def list_presets(presets_dir: str | os.PathLike[str] | None = None) -> list[str]:
    """Sorted names of the preset files ``<presets_dir>/*.toml``."""
    d = _presets_dir(presets_dir)
    if not d.is_dir():
        return []
    return sorted(p.stem for p in d.glob("*.toml") if p.is_file())


def _is_bare_name(s: str) -> bool:
    return bool(s) and s not in (".", "..") and "/" not in s and os.sep not in s and not s.endswith(".toml")


def _resolve(source: str | os.PathLike[str], presets_dir: Path) -> Path:
    s = os.fspath(source)
    if _is_bare_name(s):
        preset = presets_dir / f"{s}.toml"
        if preset.exists():
            return preset
    if s and Path(s).exists():
        return Path(s)
    names = ", ".join(list_presets(presets_dir)) or "none"
    raise ConfigError(f"config '{_clean(s)}': no such file or preset (presets: {names})")


_TOML_WHERE = re.compile(r"^(?P<msg>.*?)\s*\((?P<where>at line \d+, column \d+|at end of document)\)\s*$")


def _read_toml(path: Path) -> dict[str, Any]:
    shown = _clean(str(path))
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{shown}: cannot read config ({exc.strerror or exc})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{shown}: not valid UTF-8 (byte {exc.start})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = " ".join(str(exc).split())
        m = _TOML_WHERE.match(msg)
        detail = f"{m['where']}: {m['msg']}" if m else msg
        raise ConfigError(f"{shown}: TOML syntax error {_clean(detail)}") from None


def _parse_value(text: str) -> Any:
    """A ``--set`` value: a TOML value if it parses as one, else the bare string."""
    text = text.strip()
    if "\n" in text or "\r" in text:
        return text
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _apply_override(raw: dict[str, Any], spec: str) -> None:
    key, sep, value = spec.partition("=")
    parts = [p.strip() for p in key.split(".")]
    if not sep or not all(parts):
        raise ConfigError(f"--set '{_clean(spec)}': expected KEY=VALUE")
    table = raw
    for i, part in enumerate(parts[:-1]):
        table = table.setdefault(part, {})
        if not isinstance(table, dict):
            prefix = ".".join(parts[: i + 1])
            raise ConfigError(f"--set '{_clean(spec)}': '{_clean(prefix)}' is not a table")
    table[parts[-1]] = _parse_value(value)
    partner = _EXCLUSIVE.get(tuple(parts))
    if partner is not None:  # --set time.dt=... switches a cfl-run to fixed dt (and vice versa)
        table.pop(partner, None)


_EXCLUSIVE = {("time", "dt"): "cfl", ("time", "cfl"): "dt"}
"""Keys of which a config holds one: overriding one removes the other, unless both are overridden."""


def load_config(
    source: str | os.PathLike[str] | None = None,
    overrides: Sequence[str] = (),
    presets_dir: str | os.PathLike[str] | None = None,
) -> Config:
    """Load a TOML file or preset name (default ``DEFAULT_PRESET``), apply ``overrides``, validate.

    Presets live in ``presets_dir``, else ``$PGAMR_CONFIGS``, else ``configs/`` at the repository
    root. Each override is ``"dotted.key=VALUE"`` with VALUE a TOML value or a bare string.
    """
    if isinstance(overrides, str):
        overrides = (overrides,)
    name = DEFAULT_PRESET if source is None else source
    path = _resolve(name, _presets_dir(presets_dir))
    raw = _read_toml(path)
    for spec in overrides:
        _apply_override(raw, spec)
    both = {k for k in ("dt", "cfl") if any(o.partition("=")[0].strip() == f"time.{k}" for o in overrides)}
    if len(both) == 2:
        raise ConfigError("time: give exactly one of 'cfl' and 'dt' (both were set with --set)")
    return config_from_dict(raw, source=os.fspath(name))


def overrides_from_file(path: str | os.PathLike[str]) -> list[str]:
    """The keys of a TOML snippet (e.g. the best.toml of `pgamr calibrate`) as ``--set`` overrides."""
    raw = _read_toml(Path(path))

    def walk(prefix: str, table: Mapping[str, Any]) -> list[str]:
        out = []
        for key, value in table.items():
            dotted = _join(prefix, str(key))
            out.extend(walk(dotted, value) if isinstance(value, Mapping) else [f"{dotted}={_toml_value(value)}"])
        return out

    return walk("", raw)


def load_config_text(text: str, overrides: Sequence[str] = (), source: str = "<text>") -> Config:
    """Validate a config given as TOML text (e.g. the one a snapshot carries), with ``overrides``."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: TOML syntax error {_clean(' '.join(str(exc).split()))}") from None
    for spec in overrides:
        _apply_override(raw, spec)
    return config_from_dict(raw, source=source)


# --------------------------------------------------------------------------------------------
# writing
# --------------------------------------------------------------------------------------------

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+\Z")


def _toml_key(key: str) -> str:
    return key if _BARE_KEY.match(key) else _toml_str(key)


def _toml_str(s: str) -> str:
    out = ['"']
    for ch in s:
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif (ord(ch) < 0x20 and ch != "\t") or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return _toml_str(value)
    if isinstance(value, Mapping):
        if not value:
            return "{}"
        items = ", ".join(f"{_toml_key(str(k))} = {_toml_value(v)}" for k, v in value.items())
        return "{ " + items + " }"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} as TOML")


def dumps_toml(data: Mapping[str, Any]) -> str:
    """TOML text of a nested dict: top-level tables as ``[sections]``, deeper ones inline."""
    lines = [f"{_toml_key(str(k))} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, Mapping)]
    for key, table in data.items():
        if not isinstance(table, Mapping):
            continue
        if lines:
            lines.append("")
        lines.append(f"[{_toml_key(str(key))}]")
        lines.extend(f"{_toml_key(str(k))} = {_toml_value(v)}" for k, v in table.items() if v is not None)
    return "\n".join(lines) + "\n"


def _table_dict(obj: Any) -> dict[str, Any]:
    return {f.name: _plain(getattr(obj, f.name)) for f in dataclasses.fields(obj) if getattr(obj, f.name) is not None}


def config_to_toml(cfg: Config) -> str:
    """Fully resolved TOML text of ``cfg`` (defaults filled, ``None`` omitted); reloads equal."""
    data: dict[str, Any] = {"scene": {"name": cfg.scene.name, **_plain(cfg.scene.params)}}
    for name in TABLES[1:]:
        obj = getattr(cfg, name)
        if obj is not None:
            data[name] = _table_dict(obj)
    header = f"# pgamr-jax configuration, fully resolved (source: {_clean(cfg.source or '?')})\n"
    return header + dumps_toml(data)
