"""docs/reproduction.md is what `strongarm reproduce` writes today."""

from pathlib import Path

from strongarm.report.reproduce import render

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_reproduction_markdown_is_current(tmp_path):
    text, _ = render(tmp_path, make_figures=False)
    committed = (DOCS / "reproduction.md").read_text()
    assert text == committed, "docs/reproduction.md is stale: run `strongarm reproduce -o docs --force`"


def test_reproduction_figures_exist():
    text = (DOCS / "reproduction.md").read_text()
    for line in text.splitlines():
        if line.startswith("![") and "](" in line:
            rel = line.split("](")[1].rstrip(")")
            assert (DOCS / rel).is_file(), rel


def test_config_reference_is_current():
    from strongarm.config_doc import REGENERATE, config_markdown

    committed = (DOCS / "config.md").read_text()
    assert config_markdown() == committed, f"docs/config.md is stale: {REGENERATE}"


def test_config_reference_has_every_key_of_every_table():
    """Each key of each schema table appears as a row of docs/config.md, with a unit where the
    schema gives one (a new key without a description would show up here)."""
    from pydantic import BaseModel

    from strongarm import config_schema as S

    text = (DOCS / "config.md").read_text()
    tables = [getattr(S, n) for n in S.__all__ if isinstance(getattr(S, n), type)
              and issubclass(getattr(S, n), BaseModel)]
    assert len(tables) > 25
    for t in tables:
        for name, info in t.model_fields.items():
            assert info.description, f"{t.__name__}.{name} has no description"
            unit = (info.json_schema_extra or {}).get("unit", "")
            assert any(line.startswith(f"| `{name}` |") and f"| {unit} |" in line for line in text.splitlines()), \
                f"{t.__name__}.{name}"
    assert "G_v / s" in text and "S_eh" in text and "human.S_h.num[2]" in text
