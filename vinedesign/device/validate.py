"""The loader every command uses: read a design and validate it, the cross-field rules included.

The third pass of validation (:mod:`vinedesign.design.load`) is the device's rules
(:mod:`vinedesign.device.rules`): the design is derived (:func:`vinedesign.device.derive`, cached,
so a command that goes on to use the device does not derive it again) and every rule is checked on
that device. A design that breaks a rule is dropped from the cache.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable, Mapping

from vinedesign.design import Design, parse_design, read_design
from vinedesign.device.derive import derive, forget
from vinedesign.device.rules import check_rules
from vinedesign.errors import Problem


def check_design(design: Design) -> list[Problem]:
    """The cross-field problems of a type- and range-checked design."""
    problems = check_rules(derive(design))
    if problems:
        forget(design.hash)
    return problems


def load_design(path: str | Path | None = None, overrides: Iterable[str] | Mapping[str, Any] | None = None) -> Design:
    """Read, override and validate a design file; raise :class:`~vinedesign.errors.DesignError` with every problem.

    ``path`` defaults to the reference design (``parts/two-tape-prototype.toml`` in the current
    folder, else the copy in the package); ``overrides`` are ``"section.key=value"`` strings (as
    given to ``--set``) or a ``{"section.key": value}`` mapping.
    """
    return read_design(path, overrides, check_design)


def design_from_dict(raw: Mapping[str, Any], source: str | None = None) -> Design:
    """Validate a TOML-shaped dict (every pass) and return the :class:`Design`."""
    return parse_design(raw, source, check_design)
