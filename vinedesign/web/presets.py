"""Presets on the design page: the shipped designs to start from, and partial files to save.

A preset is a shipped design (``vinedesign/designs/*.toml``, :func:`vinedesign.design.presets`).
The page offers each with its values as changes from the served design, so choosing one is a
set of ordinary control changes, validated by the loader like any other; :func:`partial_toml`
writes a design as a partial file (``extends = "<preset>"`` and only the keys whose values differ
from the preset's), which the loader merges back into the same design (the same hash).
"""

from __future__ import annotations

from typing import Any

import tomlkit

from vinedesign.design import preset_path, presets
from vinedesign.web.engine import Design, load


def preset_values(served: Design) -> list[dict[str, Any]]:
    """Every preset as ``{"name", "hash", "values"}``, its values the keys that differ from ``served``."""
    out = []
    base = served.as_dict()
    for name, path in presets().items():
        d = load(path)
        changes = {f"{s}.{k}": v for s, sec in d.as_dict().items() for k, v in sec.items() if base[s][k] != v}
        out.append({"name": name, "hash": d.hash, "values": changes})
    return out


def partial_toml(design: Design, preset: str) -> str:
    """``design`` as a partial file over the preset ``preset`` (a shipped design's name; an
    unknown name is a DesignError naming the presets): ``extends`` and the differing keys."""
    base = load(preset_path(preset)).as_dict()
    doc = tomlkit.document()
    doc.add(tomlkit.comment(f"A partial design: the preset {preset} with the values below (docs/design-file.md)."))
    doc["extends"] = preset
    for section, values in design.as_dict().items():
        diff = {k: v for k, v in values.items() if base[section][k] != v}
        if diff:
            table = tomlkit.table()
            for k, v in diff.items():
                table[k] = v
            doc[section] = table
    return tomlkit.dumps(doc)

