"""docs/configuration.md's key tables are the schema's: generated from its descriptions and the
group files' values (``python -m agrl.conf.reference`` writes them anew)."""

import dataclasses

from agrl.conf import schema
from agrl.conf.reference import DOC, MARKER, TABLES, render


def test_the_configuration_tables_are_generated_from_the_schema():
    text = DOC.read_text()
    assert sorted(match.group(2) for match in MARKER.finditer(text)) == sorted(TABLES)
    assert render(text) == text, "the schema changed: python -m agrl.conf.reference"


def test_every_key_of_the_schema_says_what_it_does():
    for name, kind in vars(schema).items():
        if isinstance(kind, type) and dataclasses.is_dataclass(kind):
            for field in dataclasses.fields(kind):
                description = field.metadata.get("help", "")
                assert description and "|" not in description, f"{name}.{field.name}"


def test_a_changed_description_shows_in_the_generated_table(monkeypatch):
    field = schema.HERConfig.__dataclass_fields__["ratio"]
    monkeypatch.setattr(field, "metadata", {**field.metadata, "help": "another text"})
    text = DOC.read_text()
    assert "| `her.ratio` | a number in [0, 1] | 0.8 | another text |" in render(text)
