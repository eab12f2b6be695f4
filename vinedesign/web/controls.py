"""The page's controls, one per design key, derived from the schema (vinedesign/design/schema.py).

Each control carries the schema's kind, range (with its open/closed ends and the schema's own
words for it), choices and description, the unit read from the key's suffix, the file's value
and an arrow-key step. The schema has no step, so it is derived here: 1 for integers, else one
hundredth of the value's decade (15 deg -> 0.1, 105 mm -> 1, 0.2 mm -> 0.001), which moves a
value by about 1 % per press.
"""

from __future__ import annotations

import math

from vinedesign.web.engine import SECTIONS, Design

#: Units by key suffix (longest suffix first), as docs/design-file.md spells them.
UNITS = (
    ("_mm_per_s", "mm/s"), ("_n_mm", "N·mm"), ("_mm", "mm"), ("_deg", "deg"), ("_us", "µs"), ("_ms", "ms"),
    ("_pct", "%"), ("_kpa", "kPa"), ("_rpm", "rpm"),
)


def unit_of(key: str) -> str:
    for suffix, unit in UNITS:
        if key.endswith(suffix):
            return unit
    return ""


def step_of(kind: str, value) -> float | None:
    if kind == "int":
        return 1
    if kind != "float":
        return None
    v = abs(float(value))
    if v == 0 or not math.isfinite(v):
        return 0.1
    return 10.0 ** (math.floor(math.log10(v)) - 2)


def controls(design: Design) -> list[dict]:
    """Every section with its controls, in schema order."""
    out = []
    for section, fields in SECTIONS.items():
        items = []
        for f in fields:
            value = design.value(f"{section}.{f.key}")
            items.append({
                "key": f"{section}.{f.key}", "name": f.key, "kind": f.kind, "doc": f.doc, "unit": unit_of(f.key),
                "min": f.lo, "max": f.hi, "min_open": f.lo_open, "max_open": f.hi_open,
                "range": f.range_text(), "choices": list(f.choices) if f.choices else None,
                "step": step_of(f.kind, value), "value": value,
            })
        out.append({"name": section, "controls": items})
    return out
