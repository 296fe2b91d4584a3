"""A whole run config: the :class:`Config` of validated tables, and loading it from files, presets and ``--set``.

Presets are the files ``configs/<name>.toml``; a source is a bare preset name or a path. Overrides are
``"dotted.key=VALUE"`` with VALUE a TOML value or a bare string, applied to the raw TOML before validation, so that
an overridden config is checked exactly as a written one.
"""

from __future__ import annotations

import dataclasses
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

from .calibrate import CalibrateConfig
from .checks import ConfigError, as_table, clean, err, join, no_unknown, plain
from .tables import (
    WINDOW_KEYS,
    GridConfig,
    NumericsConfig,
    OutputConfig,
    ParallelConfig,
    PhysicsConfig,
    PrecisionConfig,
    RefinementConfig,
    SceneConfig,
    TimeConfig,
    ViscosityConfig,
    check_block,
    scene_schema,
)
from .writing import TABLES, config_to_toml, toml_value

__all__ = [
    "DEFAULT_PRESET",
    "Config",
    "config_from_dict",
    "list_presets",
    "load_config",
    "load_config_text",
    "overrides_from_file",
]

DEFAULT_PRESET = "noh_paper"
"""Preset used when no config source is given."""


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
    calibrate: CalibrateConfig | None = None
    parallel: ParallelConfig | None = None
    source: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        schema = scene_schema(self.scene.name)
        if not {self.grid.geometry, self.grid.spec.like} & set(schema.geometries):
            need = " or ".join(schema.geometries)
            raise err("grid.geometry", f"scene '{schema.name}' needs {need}, got {self.grid.geometry}")
        if schema.check_grid is not None:
            schema.check_grid(self.scene.params, self.grid)
        if self.refinement is not None:
            check_block(self.refinement, self.grid)
        if self.parallel is not None and self.parallel.devices > 1 and self.refinement is None:
            if self.grid.n[0] % self.parallel.devices:
                raise err("parallel.devices", f"{self.parallel.devices} does not divide grid.n[0] = {self.grid.n[0]}")

    def with_overrides(self, *specs: str) -> Config:
        """This config with ``--set``-style overrides ("dotted.key=VALUE") applied, validated anew."""
        return load_config_text(config_to_toml(self), specs, source=self.source)

    @property
    def devices(self) -> int:
        """Devices the run is spread over ([parallel] devices; 1 without the table)."""
        return 1 if self.parallel is None else self.parallel.devices


def _build(cls: type, table: dict[str, Any], path: str) -> Any:
    """Construct table dataclass ``cls`` from ``table``, refusing unknown and missing keys."""
    fs = dataclasses.fields(cls)
    no_unknown(table, path, [f.name for f in fs])
    for f in fs:
        no_default = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        if no_default and f.name not in table:
            raise err(f"{path}.{f.name}", "missing")
    return cls(**table)


def config_from_dict(raw: Mapping[str, Any], source: str = "<dict>") -> Config:
    """Validate a raw TOML-shaped dict into a :class:`Config`."""
    top = as_table("config", raw)
    no_unknown(top, "", TABLES)
    tables = {name: as_table(name, top[name]) for name in TABLES if name in top}

    scene_t = dict(tables.get("scene", {}))
    if "name" not in scene_t:
        raise err("scene.name", "missing")
    name = scene_t.pop("name")
    scene = SceneConfig(name=name, params=scene_t)

    grid_t = dict(tables.get("grid", {}))
    defaults = scene.schema.default_grid
    if grid_t.get("geometry", defaults.get("geometry")) == defaults.get("geometry"):
        for key, value in defaults.items():
            grid_t.setdefault(key, plain(value))

    refinement = tables.get("refinement")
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
        calibrate=CalibrateConfig.parse(tables["calibrate"]) if "calibrate" in tables else None,
        parallel=None if parallel is None else _build(ParallelConfig, parallel, "parallel"),
        source=source,
    )


def _presets_dir(presets_dir: str | os.PathLike[str] | None) -> Path:
    if presets_dir is not None:
        return Path(presets_dir)
    env = os.environ.get("PGAMR_CONFIGS")
    if env:
        return Path(env).expanduser()
    return Path(__file__).resolve().parent.parent.parent / "configs"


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
    raise ConfigError(f"config '{clean(s)}': no such file or preset (presets: {names})")


_TOML_WHERE = re.compile(r"^(?P<msg>.*?)\s*\((?P<where>at line \d+, column \d+|at end of document)\)\s*$")


def _read_toml(path: Path) -> dict[str, Any]:
    shown = clean(str(path))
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
        raise ConfigError(f"{shown}: TOML syntax error {clean(detail)}") from None


def _parse_value(text: str) -> Any:
    """A ``--set`` value: a TOML value if it parses as one, else the bare string."""
    text = text.strip()
    if "\n" in text or "\r" in text:
        return text
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


_EXCLUSIVE_PAIRS = (("time", "cfl", "dt"), ("refinement", "extent", "window"))
"""Keys of which a config holds one (table, key, key): overriding one removes the other, unless both are
overridden (then the overrides are refused)."""

_EXCLUSIVE = {(t, a): b for t, x, y in _EXCLUSIVE_PAIRS for a, b in ((x, y), (y, x))}
"""Each exclusive key's partner, by (table, key)."""

_COMPANIONS = {("refinement", "window"): WINDOW_KEYS}
"""Keys that only go with one key of an exclusive pair: removed with it (a resolved config writes them all, so
`Config.with_overrides` of an adaptive config to a static block would otherwise refuse its window's keys)."""


def _apply_override(raw: dict[str, Any], spec: str) -> None:
    key, sep, value = spec.partition("=")
    parts = [p.strip() for p in key.split(".")]
    if not sep or not all(parts):
        raise ConfigError(f"--set '{clean(spec)}': expected KEY=VALUE")
    table = raw
    for i, part in enumerate(parts[:-1]):
        table = table.setdefault(part, {})
        if not isinstance(table, dict):
            prefix = ".".join(parts[: i + 1])
            raise ConfigError(f"--set '{clean(spec)}': '{clean(prefix)}' is not a table")
    table[parts[-1]] = _parse_value(value)
    partner = _EXCLUSIVE.get(tuple(parts))
    if partner is not None:  # --set time.dt=... switches a cfl-run to fixed dt; refinement.extent=... to a static block
        table.pop(partner, None)
        for companion in _COMPANIONS.get((parts[0], partner), ()):
            table.pop(companion, None)


def _check_exclusive(overrides: Sequence[str]) -> None:
    """Refuse overrides that set both keys of an exclusive pair (each would remove the other)."""
    keys = {tuple(p.strip() for p in o.partition("=")[0].split(".")) for o in overrides}
    for table, a, b in _EXCLUSIVE_PAIRS:
        if (table, a) in keys and (table, b) in keys:
            raise ConfigError(f"{table}: give exactly one of '{a}' and '{b}' (both were set with --set)")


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
    _check_exclusive(overrides)
    return config_from_dict(raw, source=os.fspath(name))


def overrides_from_file(path: str | os.PathLike[str]) -> list[str]:
    """The keys of a TOML snippet (e.g. the best.toml of `pgamr calibrate`) as ``--set`` overrides."""
    raw = _read_toml(Path(path))

    def walk(prefix: str, table: Mapping[str, Any]) -> list[str]:
        out = []
        for key, value in table.items():
            dotted = join(prefix, str(key))
            out.extend(walk(dotted, value) if isinstance(value, Mapping) else [f"{dotted}={toml_value(value)}"])
        return out

    return walk("", raw)


def load_config_text(text: str, overrides: Sequence[str] = (), source: str = "<text>") -> Config:
    """Validate a config given as TOML text (e.g. the one a snapshot carries), with ``overrides``."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: TOML syntax error {clean(' '.join(str(exc).split()))}") from None
    for spec in overrides:
        _apply_override(raw, spec)
    _check_exclusive(overrides)
    return config_from_dict(raw, source=source)
