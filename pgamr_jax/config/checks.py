"""Value checkers of the config edge: (dotted path, raw value) -> normalised value, or a one-line ConfigError.

Every table dataclass and every scene schema validates its values with these, so that a bad value is reported the
same way wherever it sits (``scene.left.rho: must be > 0, got -1.0``). Plain Python: no JAX, no numerics.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

__all__ = [
    "Check",
    "ConfigError",
    "as_bool",
    "as_float",
    "as_int",
    "as_str",
    "as_table",
    "choice",
    "clean",
    "err",
    "freeze",
    "integer",
    "is_int",
    "is_num",
    "join",
    "no_unknown",
    "plain",
    "real",
    "record",
    "show",
    "vector",
]


class ConfigError(ValueError):
    """Invalid configuration; the message is one line naming the offending dotted key."""

    def __init__(self, message: object) -> None:
        super().__init__(" ".join(str(message).splitlines()))


Check = Callable[[str, Any], Any]


def clean(text: str) -> str:
    """Escape non-printable characters so that a message stays on one line."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def show(value: Any) -> str:
    """Short one-line repr of a user value."""
    text = clean(repr(plain(value)))
    return text if len(text) <= 60 else text[:57] + "..."


def err(path: str, message: str) -> ConfigError:
    """The error of the value at ``path``."""
    return ConfigError(f"{clean(path)}: {message}")


def join(path: str, key: str) -> str:
    """``path.key`` (or ``key`` at the top)."""
    return f"{path}.{key}" if path else key


def is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def is_num(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def as_float(path: str, value: Any) -> float:
    if not is_num(value):
        raise err(path, f"expected a number, got {show(value)}")
    try:
        out = float(value)
    except OverflowError:
        out = math.inf
    if not math.isfinite(out):
        raise err(path, f"must be finite, got {show(value)}")
    return out


def as_int(path: str, value: Any) -> int:
    if not is_int(value):
        raise err(path, f"expected an integer, got {show(value)}")
    return int(value)


def as_str(path: str, value: Any) -> str:
    if not isinstance(value, str):
        raise err(path, f"expected a string, got {show(value)}")
    return value


def as_bool(path: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise err(path, f"expected a boolean, got {show(value)}")
    return value


def as_table(path: str, value: Any) -> dict[str, Any]:
    if not isinstance(value, Mapping):
        raise err(path, f"expected a table, got {show(value)}")
    return {str(k): v for k, v in value.items()}


def _bounds_text(gt: float | None, ge: float | None, lt: float | None) -> str:
    parts = [f"{op} {b}" for op, b in ((">", gt), (">=", ge), ("<", lt)) if b is not None]
    return " and ".join(parts)


def real(gt: float | None = None, ge: float | None = None, lt: float | None = None) -> Check:
    """Checker for a float (ints accepted) with optional bounds."""

    def check(path: str, value: Any) -> float:
        x = as_float(path, value)
        bad = (gt is not None and not x > gt) or (ge is not None and not x >= ge)
        if bad or (lt is not None and not x < lt):
            raise err(path, f"must be {_bounds_text(gt, ge, lt)}, got {show(x)}")
        return x

    check.doc = "float" + (f" ({_bounds_text(gt, ge, lt)})" if (gt, ge, lt) != (None, None, None) else "")
    return check


def integer(ge: int | None = None) -> Check:
    """Checker for an int (floats and bools refused) with an optional lower bound."""

    def check(path: str, value: Any) -> int:
        i = as_int(path, value)
        if ge is not None and i < ge:
            raise err(path, f"must be an integer >= {ge}, got {i}")
        return i

    check.doc = "int" + (f" (>= {ge})" if ge is not None else "")
    return check


def choice(allowed: Sequence[str]) -> Check:
    """Checker for a string from ``allowed``."""

    def check(path: str, value: Any) -> str:
        s = as_str(path, value)
        if s not in allowed:
            raise err(path, f"must be one of {', '.join(allowed)}, got {show(s)}")
        return s

    check.doc = "one of " + ", ".join(f'"{a}"' for a in allowed)
    return check


def vector(length: int | None = None) -> Check:
    """Checker for a list of floats (of a fixed length if given), returned as a tuple."""
    what = f"a list of {length} numbers" if length is not None else "a list of numbers"

    def check(path: str, value: Any) -> tuple[float, ...]:
        if not isinstance(value, (list, tuple)) or not all(is_num(v) for v in value):
            raise err(path, f"expected {what}, got {show(value)}")
        if length is not None and len(value) != length:
            raise err(path, f"expected {what}, got {show(value)}")
        return tuple(as_float(path, v) for v in value)

    check.doc = what
    return check


def no_unknown(table: Mapping[str, Any], path: str, known: Sequence[str]) -> None:
    """Refuse keys of ``table`` that are not in ``known``."""
    for key in table:
        if key not in known:
            raise ConfigError(f"unknown key '{clean(join(path, key))}' (known: {', '.join(known)})")


def record(fields_: Mapping[str, Check]) -> Check:
    """Checker for a table with exactly the keys of ``fields_``, returned as a plain dict."""

    def check(path: str, value: Any) -> dict[str, Any]:
        table = as_table(path, value)
        no_unknown(table, path, list(fields_))
        out = {}
        for key, sub in fields_.items():
            if key not in table:
                raise err(join(path, key), "missing")
            out[key] = sub(join(path, key), table[key])
        return out

    check.doc = "table {" + ", ".join(fields_) + "}"
    return check


def plain(value: Any) -> Any:
    """Mappings (and dataclasses) to dicts and tuples to lists, recursively (TOML-shaped data)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value


def freeze(value: Any) -> Any:
    """Hashable form of nested mappings / sequences."""
    if isinstance(value, Mapping):
        return tuple((k, freeze(v)) for k, v in value.items())
    if isinstance(value, (list, tuple)):
        return tuple(freeze(v) for v in value)
    return value
