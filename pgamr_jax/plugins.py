"""What the scene and geometry registries share: finding the declarations in a package's modules, and a read-only
mapping that fills itself on first use (so importing a registry imports no plug-in module)."""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable, Iterator, Mapping
from typing import Any


def declarations(package: str, single: str, many: str, skip: tuple[str, ...]) -> Iterator[tuple[Any, str]]:
    """(declaration, module name) for every module of `package` (by file name, except `skip` and private ones):
    its `single` attribute and the entries of its `many` attribute."""
    for info in sorted(pkgutil.iter_modules(importlib.import_module(package).__path__), key=lambda m: m.name):
        if info.name in skip or info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{package}.{info.name}")
        for item in tuple(getattr(module, many, ())) + ((getattr(module, single),) if hasattr(module, single) else ()):
            yield item, module.__name__


class LazyRegistry(Mapping[str, Any]):
    """Read-only mapping name -> declaration over `discover()` (a cached function), named `label` in its repr."""

    def __init__(self, discover: Callable[[], dict[str, Any]], label: str):
        self._discover = discover
        self._label = label

    def __getitem__(self, name: str) -> Any:
        return self._discover()[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._discover())

    def __len__(self) -> int:
        return len(self._discover())

    def __repr__(self) -> str:
        return f"{self._label}({', '.join(self)})"
