"""docs/code-map.md stays the map of the code: every module is on it, and every path it names exists."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAP = ROOT / "docs" / "code-map.md"
STUDIES = "pgamr_jax/bench/studies/"


def _modules() -> list[str]:
    """Every module of the package but the `__init__.py` files and the single studies (listed as one folder)."""
    paths = (p.relative_to(ROOT).as_posix() for p in (ROOT / "pgamr_jax").rglob("*.py"))
    return sorted(p for p in paths if not p.endswith("__init__.py") and not p.startswith(STUDIES))


def test_every_module_is_on_the_map():
    text = MAP.read_text()
    missing = [m for m in _modules() + [STUDIES] if f"`{m}`" not in text]
    assert not missing, f"docs/code-map.md does not name {missing}"


def test_every_path_on_the_map_exists():
    named = set(re.findall(r"`((?:pgamr_jax|tests|configs|notebooks|benchmarks|docs)/[\w/.-]*)`", MAP.read_text()))
    assert named, "the map names no paths"
    gone = sorted(p for p in named if not (ROOT / p.rstrip("/")).exists())
    assert not gone, f"docs/code-map.md names paths that do not exist: {gone}"
