"""The configuration reference, generated from the tables and the scene schemas: every key, type, default, doc.

Run ``python -m pgamr_jax.config.reference > docs/configuration.md``; a test compares the committed file with what
this prints, so the reference cannot fall behind the code. Table keys are documented by the attribute docstrings
of the dataclasses (read from their source), the ``[grid]`` keys of each geometry by its `GeometrySpec`, scene
parameters by their `ParamSpec`.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import textwrap

from ..geometry.registry import GEOMETRY_SPECS, GeometrySpec, GridKey
from ..scenes.registry import SCENES
from . import tables
from .calibrate import FREE_PARAMS, LOSSES, OPTIMIZERS, CalibrateConfig
from .loading import DEFAULT_PRESET
from .schema import SceneSchema
from .writing import TABLES, toml_value

__all__ = ["reference"]

_TYPES = {
    "float": "float",
    "int": "int",
    "str": "string",
    "bool": "boolean",
    "tuple[int, ...]": "array of int",
    "tuple[float, ...]": "array of float",
    "tuple[str, ...]": "array of string",
    "tuple[AlsoRun, ...]": "array of tables",
    "ReferenceRun": "inline table",
}

_CHOICES = {
    ("grid", "geometry"): tables.GEOMETRIES,
    ("numerics", "rk"): tables.RK_METHODS,
    ("numerics", "kernel"): tables.KERNELS,
    ("numerics", "limiter"): tables.LIMITERS,
    ("calibrate", "params"): FREE_PARAMS,
    ("calibrate", "optimizer"): OPTIMIZERS,
    ("calibrate", "loss"): LOSSES,
}
"""Keys whose values are names: the type column lists them (from their owners' registries)."""

_CLASSES = {
    "physics": tables.PhysicsConfig,
    "grid": tables.GridConfig,
    "time": tables.TimeConfig,
    "numerics": tables.NumericsConfig,
    "viscosity": tables.ViscosityConfig,
    "output": tables.OutputConfig,
    "precision": tables.PrecisionConfig,
    "refinement": tables.RefinementConfig,
    "calibrate": CalibrateConfig,
    "parallel": tables.ParallelConfig,
}
_OPTIONAL = ("refinement", "calibrate", "parallel")


def _field_docs(cls: type) -> dict[str, str]:
    """The docstring written under each field of a dataclass, by field name."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body
    docs = {}
    for stmt, nxt in zip(body, body[1:], strict=False):
        is_doc = isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant) and isinstance(nxt.value.value, str)
        if isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name) and is_doc:
            docs[stmt.target.id] = " ".join(nxt.value.value.split())
    return docs


def _type(table: str, key: str, annotation: str) -> str:
    optional = annotation.endswith(" | None")
    base = annotation.removesuffix(" | None")
    kind = _TYPES.get(base, base)
    if (table, key) in _CHOICES:
        names = ", ".join(f"`{n}`" for n in _CHOICES[table, key])
        kind = f"{kind}, from {names}" if kind.startswith("array") else f"one of {names}"
    return kind + (", optional" if optional else "")


def _value(value) -> str:
    return f"`{toml_value(value)}`".replace("|", "\\|")


def _default(f: dataclasses.Field) -> str:
    if f.default is not dataclasses.MISSING:
        value = f.default
    elif f.default_factory is not dataclasses.MISSING:
        value = f.default_factory()
    else:
        return "required"
    return "absent" if value is None else _value(value)


def _summary(cls: type) -> str:
    """The class docstring without its leading ``[table]``: tag."""
    text = " ".join((cls.__doc__ or "").split())
    text = text.split(": ", 1)[1] if text.startswith("``[") else text
    return text[:1].upper() + text[1:]


def _table(name: str, cls: type) -> list[str]:
    title = f"### [{name}]" + (" (optional)" if name in _OPTIONAL else "")
    lines = [title, "", _summary(cls), "", "| key | type | default | meaning |", "|---|---|---|---|"]
    docs = _field_docs(cls)
    for f in dataclasses.fields(cls):
        lines.append(f"| `{f.name}` | {_type(name, f.name, str(f.type))} | {_default(f)} | {docs.get(f.name, '')} |")
    return lines + [""]


def _grid_key(key: GridKey, spec: GeometrySpec) -> str:
    """The type column of a geometry's `GridKey`."""
    if key.kind == "floats":
        kind = f"array of float, length {spec.dim if key.length is None else key.length}"
    else:
        kind = key.kind
    bounds = [f"{op} {b}" for op, b in ((">", key.gt), (">=", key.ge)) if b is not None]
    if key.multiple_of:
        bounds.append(f"multiple of {key.multiple_of}")
    if key.choices is not None:
        bounds.append("one of " + ", ".join(map(str, key.choices)))
    return kind + (f" ({', '.join(bounds)})" if bounds else "")


def _geometry(spec: GeometrySpec) -> list[str]:
    lines = [f"### geometry `{spec.name}`", "", f"{spec.description[:1].upper()}{spec.description[1:]}.", ""]
    count = "1 entry" if spec.n_axes == 1 else f"{spec.n_axes} entries"
    mapped = " Mapped from a radial axis (a fine block is a disc r < R_f)." if spec.mapped else ""
    coords = ", ".join(f"`{c}`" for c in spec.coords)
    lines += [f"Dimension {spec.dim}; `n` has {count}.{mapped} HDF5 coordinates: {coords}.", ""]
    lines += ["| key | type | default | meaning |", "|---|---|---|---|"]
    for name, key in spec.keys.items():
        default = "required" if key.default is None else _value(key.default)
        lines.append(f"| `{name}` | {_grid_key(key, spec)} | {default} | {key.doc} |")
    return lines + [""]


def _scene(schema: SceneSchema) -> list[str]:
    grid = ", ".join(f"`{k} = {toml_value(v)}`" for k, v in schema.default_grid.items())
    lines = [f"### scene `{schema.name}`", "", f"{schema.description[:1].upper()}{schema.description[1:]}.", ""]
    lines += [f"Geometries: {', '.join(schema.geometries)}. Default grid: {grid or 'none'}.", ""]
    lines += ["| key | type | default | meaning |", "|---|---|---|---|"]
    for key, spec in schema.params.items():
        default = "required" if spec.required else _value(spec.default)
        lines.append(f"| `{key}` | {getattr(spec.check, 'doc', '')} | {default} | {spec.doc} |")
    return lines + [""]


def reference() -> str:
    """The configuration reference as Markdown."""
    lines = [
        "# Configuration reference",
        "",
        "<!-- generated by `python -m pgamr_jax.config.reference > docs/configuration.md`; do not edit by hand -->",
        "",
        "A run is one TOML file (a preset `configs/<name>.toml`, or any path); `--set dotted.key=VALUE` overrides",
        f"a key. Without a config, `pgamr run` runs the preset `{DEFAULT_PRESET}`. Every table but `[scene]` may be",
        "left out (its defaults apply); the optional ones are absent unless given. `[scene]` holds `name` (required,",
        "one of the scenes below) and that scene's parameters; a missing `[grid]` key takes the scene's default grid",
        "when the geometry is the scene's default one.",
        "",
        "## Tables",
        "",
    ]
    assert tuple(_CLASSES) == TABLES[1:]
    for name, cls in _CLASSES.items():
        lines += _table(name, cls)
    lines += ["## Geometries", "", "The `[grid]` keys each `geometry` takes (the others are refused).", ""]
    for spec in GEOMETRY_SPECS.values():
        lines += _geometry(spec)
    lines += ["## Scenes", ""]
    for schema in SCENES.values():
        lines += _scene(schema)
    return "\n".join(lines).rstrip("\n") + "\n"


if __name__ == "__main__":
    print(reference(), end="")
