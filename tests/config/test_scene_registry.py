"""The scenes package owns its registry, and the config package has no import circle.

A scene is one file in `pgamr_jax/scenes/` that declares a `SceneSchema`; the loader, `pgamr scenes` and the
configuration reference read them through `scenes.registry.SCENES`. The config modules import one another in one
direction only (checks -> schema -> tables -> calibrate / writing -> loading -> reference), and numerics modules
never import the config.
"""

import ast
import importlib
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

import pgamr_jax.config
import pgamr_jax.scenes
from pgamr_jax.config import SCENES, ConfigError, SceneSchema, load_config
from pgamr_jax.remeshing import KERNELS, LEGACY_KERNELS, LIMITERS
from pgamr_jax.scenes.base import AbstractScene

PACKAGE = Path(pgamr_jax.__file__).resolve().parent


def _scene_modules() -> list[str]:
    return [m.name for m in pkgutil.iter_modules(pgamr_jax.scenes.__path__) if m.name not in ("base", "registry")]


def test_every_scene_file_declares_its_schemas():
    """Each scene file contributes its schemas, each builds an AbstractScene of the same name from its defaults."""
    declared = []
    for name in _scene_modules():
        module = importlib.import_module(f"pgamr_jax.scenes.{name}")
        schemas = getattr(module, "SCHEMAS", ()) + ((module.SCHEMA,) if hasattr(module, "SCHEMA") else ())
        assert schemas, name
        declared += [s.name for s in schemas]
    assert sorted(declared) == sorted(SCENES) and "woodward_colella" in SCENES
    assert all(isinstance(s, SceneSchema) for s in SCENES.values())


@pytest.mark.parametrize("name", ["sod", "lax", "entropy_wave", "isentropic_vortex", "noh_radial", "sedov_planar"])
def test_schema_builds_the_scene(name):
    from pgamr_jax.runner import make_geometry

    cfg = load_config(name)
    scene = cfg.scene.schema.build(cfg.scene.params, cfg, make_geometry(cfg))
    assert isinstance(scene, AbstractScene) and scene.name == cfg.scene.name


def test_scenes_import_before_the_config():
    """The scene files import the config's checkers while the config reads the scene registry. `pgamr_jax`'s
    `__init__` imports the config first; with the package's `__init__` bypassed, the scenes come first and both
    still import (the registry discovers its members lazily)."""
    code = (
        "import sys, types; pkg = types.ModuleType('pgamr_jax'); pkg.__path__ = [sys.argv[1]]; "
        "sys.modules['pgamr_jax'] = pkg; import pgamr_jax.scenes; import pgamr_jax.config as c; print(len(c.SCENES))"
    )
    cmd = [sys.executable, "-c", code, str(PACKAGE)]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=True)
    assert int(out.stdout) == len(SCENES)


def _top_imports(path: Path) -> set[str]:
    """Modules of pgamr_jax that ``path`` imports at module level (not inside functions), as dotted names (and
    each imported name appended, since ``from . import x`` may name a module)."""
    package = list(path.resolve().relative_to(PACKAGE.parent).parent.parts)
    found = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            mod = ".".join(base + ([node.module] if node.module else []))
            found.add(mod)
            found.update(f"{mod}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
    return {m for m in found if m.startswith("pgamr_jax")}


def test_config_modules_import_in_one_direction():
    modules = {p.stem: p for p in (PACKAGE / "config").glob("*.py") if p.stem != "__init__"}
    graph = {
        name: {m.split(".")[2] for m in _top_imports(p) if m.startswith("pgamr_jax.config.")} & set(modules)
        for name, p in modules.items()
    }
    order = ["checks", "schema", "tables", "calibrate", "writing", "loading", "reference"]
    assert sorted(order) == sorted(modules)
    for name, deps in graph.items():
        assert all(order.index(d) < order.index(name) for d in deps), (name, deps)


@pytest.mark.parametrize("module", ["physics", "hierarchy", "step", "driver", "remeshing/registry"])
def test_numerics_do_not_import_the_config(module):
    imports = _top_imports(PACKAGE / f"{module}.py")
    assert not any(m.startswith("pgamr_jax.config") for m in imports), imports


def test_runner_names_no_scene():
    """Errors and figures are the scene's: the runner imports no scene file but the abstract base."""
    imports = set()
    for path in (PACKAGE / "runner").glob("*.py"):
        imports |= _top_imports(path)
    scenes = {m for m in imports if m.startswith("pgamr_jax.scenes")}
    assert scenes == {"pgamr_jax.scenes.base", "pgamr_jax.scenes.base.AbstractScene"}


@pytest.mark.parametrize("old", sorted(LEGACY_KERNELS))
def test_old_combined_kernel_names_say_the_new_spelling(old):
    kernel, limiter = LEGACY_KERNELS[old]
    with pytest.raises(ConfigError) as info:
        load_config("sod", [f"numerics.kernel={old}"])
    new = f'numerics.kernel = "{kernel}" with numerics.limiter = "{limiter}"'
    assert str(info.value) == f'numerics.kernel: "{old}" is now {new}'
    assert load_config("sod", [f"numerics.kernel={kernel}", f"numerics.limiter={limiter}"]).numerics.limiter == limiter


def test_kernel_and_limiter_names_are_the_registry_ones():
    assert pgamr_jax.config.KERNELS == tuple(KERNELS) == ("mp4", "bspline4")
    assert pgamr_jax.config.LIMITERS == tuple(LIMITERS)
    assert load_config("sod").numerics.limiter == "none"
    with pytest.raises(ConfigError, match="^numerics.limiter: must be one of none, "):
        load_config("sod", ["numerics.limiter=mp4_limited"])
