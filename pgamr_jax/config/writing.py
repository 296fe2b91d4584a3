"""TOML text of configs and snippets, written with `tomli_w`.

A resolved config is stored next to its results (summary, HDF5 ``config`` attribute) and must reload equal, so
the writer drops only what TOML cannot hold (``None``: an absent optional key) and keeps a header comment naming
the config's source.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import tomli_w

from .checks import ConfigError, clean, plain

if TYPE_CHECKING:  # annotation only: the loader builds Config and imports this module
    from .loading import Config

__all__ = ["TABLES", "config_to_toml", "dumps_toml", "toml_value"]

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


def _drop_none(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _drop_none(v) for k, v in value.items() if v is not None}
    if isinstance(value, (list, tuple)):
        return [_drop_none(v) for v in value]
    return value


def dumps_toml(data: Mapping[str, Any]) -> str:
    """TOML text of a nested dict (``None`` values left out)."""
    return tomli_w.dumps(_drop_none(plain(data)))


def _key(key: str) -> str:
    return tomli_w.dumps({key: 0}).rpartition(" = 0")[0]


def toml_value(value: Any) -> str:
    """One TOML value on one line (the VALUE of a ``--set KEY=VALUE``): arrays and tables inline, scalars and keys
    as `tomli_w` writes them."""
    value = plain(value)
    if isinstance(value, Mapping):
        items = ", ".join(f"{_key(k)} = {toml_value(v)}" for k, v in value.items() if v is not None)
        return "{ " + items + " }" if items else "{}"
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if value is None:
        raise ConfigError("cannot write None as a TOML value")
    return tomli_w.dumps({"v": value}).strip().removeprefix("v = ")


def _table_dict(obj: Any) -> dict[str, Any]:
    return {f.name: plain(getattr(obj, f.name)) for f in dataclasses.fields(obj) if getattr(obj, f.name) is not None}


def config_to_toml(cfg: Config) -> str:
    """Fully resolved TOML text of ``cfg`` (defaults filled, ``None`` omitted); reloads equal."""
    data: dict[str, Any] = {"scene": {"name": cfg.scene.name, **plain(cfg.scene.params)}}
    for name in TABLES[1:]:
        obj = getattr(cfg, name)
        if obj is not None:
            data[name] = _table_dict(obj)
    header = f"# pgamr-jax configuration, fully resolved (source: {clean(cfg.source or '?')})\n"
    return header + dumps_toml(data)
