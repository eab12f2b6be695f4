"""The design file: schema, reading, the first two validation passes and the design hash.

The loader every command uses, with the cross-field rules (which read the derived device), is
:func:`vinedesign.device.load_design`.
"""

from vinedesign.design.load import (
    PACKAGED_REFERENCE_DESIGN,
    REFERENCE_DESIGN,
    Design,
    design_hash,
    parse_design,
    parse_overrides,
    preset_path,
    presets,
    read_design,
    resolve_extends,
)
from vinedesign.design.schema import SECTIONS, all_keys, field

__all__ = [
    "PACKAGED_REFERENCE_DESIGN",
    "REFERENCE_DESIGN",
    "SECTIONS",
    "Design",
    "all_keys",
    "design_hash",
    "field",
    "parse_design",
    "parse_overrides",
    "preset_path",
    "presets",
    "read_design",
    "resolve_extends",
]
