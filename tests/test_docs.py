"""The documentation lists every key of the design file."""

from conftest import ROOT

from vinedesign.design.schema import SECTIONS, keys_markdown


def test_every_key_is_documented():
    text = (ROOT / "docs" / "design-file.md").read_text()
    for section, fields in SECTIONS.items():
        assert f"### `[{section}]`" in text, section
        for f in fields:
            assert f"| `{f.key}` | {f.range_text()} |" in text, f"{section}.{f.key}"


def test_the_key_tables_are_current():
    text = (ROOT / "docs" / "design-file.md").read_text()
    assert keys_markdown() in text, "regenerate with: python -m vinedesign.design.schema"
