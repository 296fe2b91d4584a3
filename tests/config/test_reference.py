"""The committed configuration reference is what the generator prints, and it names every key."""

import dataclasses
from pathlib import Path

from pgamr_jax.config import SCENES, Config
from pgamr_jax.config.reference import reference

DOC = Path(__file__).resolve().parents[2] / "docs" / "configuration.md"


def test_committed_reference_is_up_to_date():
    """Regenerate with `python -m pgamr_jax.config.reference > docs/configuration.md`."""
    assert DOC.read_text(encoding="utf-8") == reference()


def test_reference_lists_every_table_key_and_scene_parameter():
    text = reference()
    for f in dataclasses.fields(Config):
        if f.name in ("scene", "source"):
            continue
        assert f"### [{f.name}]" in text, f.name
    from pgamr_jax.config.reference import _CLASSES

    for table, cls in _CLASSES.items():
        section = text.split(f"### [{table}]", 1)[1].split("### ", 1)[0]
        for f in dataclasses.fields(cls):
            assert f"| `{f.name}` |" in section, (table, f.name)
    for name, schema in SCENES.items():
        section = text.split(f"### scene `{name}`", 1)[1].split("### ", 1)[0]
        for key in schema.params:
            assert f"| `{key}` |" in section, (name, key)
