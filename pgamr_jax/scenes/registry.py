"""The scenes the config knows: every module of this package that declares a `SceneSchema`.

A scene file exposes ``SCHEMA`` (or ``SCHEMAS``, a tuple, for a file of several scenes); adding a scene is one
new file here, which `pgamr scenes`, the config loader and the configuration reference then list. Discovery is
lazy (on first lookup) so that the scene files may import the config's checkers while the config imports this
registry.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import cache

from ..config.schema import SceneSchema
from ..plugins import LazyRegistry, declarations

_NOT_SCENES = frozenset({"base", "registry"})


@cache
def _discover() -> dict[str, SceneSchema]:
    found: dict[str, SceneSchema] = {}
    for schema, where in declarations(__name__.rpartition(".")[0], "SCHEMA", "SCHEMAS", _NOT_SCENES):
        if not isinstance(schema, SceneSchema):
            raise TypeError(f"{where}: {schema!r} is not a SceneSchema")
        if schema.name in found:
            raise ValueError(f"scene '{schema.name}' is declared twice ({where})")
        found[schema.name] = schema
    return found


SCENES: Mapping[str, SceneSchema] = LazyRegistry(_discover, "SCENES")
"""Registry of scenes by name (what ``pgamr scenes`` lists), in file order."""
