"""The design file: schema, loading, validation and the design hash."""

from vinedesign.design.load import (
    REFERENCE_DESIGN,
    Design,
    design_from_dict,
    design_hash,
    load_design,
    parse_overrides,
)
from vinedesign.design.schema import SECTIONS, all_keys, field

__all__ = [
    "REFERENCE_DESIGN",
    "SECTIONS",
    "Design",
    "all_keys",
    "design_from_dict",
    "design_hash",
    "field",
    "load_design",
    "parse_overrides",
]
