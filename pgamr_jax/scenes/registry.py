"""The scenes the config knows: every module of this package that declares a `SceneSchema`.

A scene file exposes ``SCHEMA`` (or ``SCHEMAS``, a tuple, for a file of several scenes); adding a scene is one
new file here, which `pgamr scenes`, the config loader and the configuration reference then list. Discovery is
lazy (on first lookup) so that the scene files may import the config's checkers while the config imports this
registry.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Iterator, Mapping
from functools import cache

from ..config.schema import SceneSchema

_NOT_SCENES = frozenset({"base", "registry"})


@cache
def _discover() -> dict[str, SceneSchema]:
    package = __name__.rpartition(".")[0]
    found: dict[str, SceneSchema] = {}
    for info in sorted(pkgutil.iter_modules(importlib.import_module(package).__path__), key=lambda m: m.name):
        if info.name in _NOT_SCENES or info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{package}.{info.name}")
        schemas = getattr(module, "SCHEMAS", ()) + ((module.SCHEMA,) if hasattr(module, "SCHEMA") else ())
        for schema in schemas:
            if not isinstance(schema, SceneSchema):
                raise TypeError(f"{module.__name__}: {schema!r} is not a SceneSchema")
            if schema.name in found:
                raise ValueError(f"scene '{schema.name}' is declared twice ({module.__name__})")
            found[schema.name] = schema
    return found


class _Scenes(Mapping[str, SceneSchema]):
    """Read-only mapping name -> schema, filled on first use."""

    def __getitem__(self, name: str) -> SceneSchema:
        return _discover()[name]

    def __iter__(self) -> Iterator[str]:
        return iter(_discover())

    def __len__(self) -> int:
        return len(_discover())

    def __repr__(self) -> str:
        return f"SCENES({', '.join(self)})"


SCENES: Mapping[str, SceneSchema] = _Scenes()
"""Registry of scenes by name (what ``pgamr scenes`` lists), in file order."""
