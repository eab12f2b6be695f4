"""Which control a refused design's problems belong to, and which other keys each rule names.

The loader reports a cross-field rule on the key it checks (``rollers.rubber_thickness_mm`` for
"the sleeve shoulders meet across the nip"), whichever of the rule's keys the user changed. The
page knows which control was changed last; :func:`attribute` validates the design again with that
one value put back to its previous (accepted) value: a problem that goes away with it is caused
by the change, so it is shown on the changed control, with the other keys of the rule (the key
the loader names and every schema key its message names) listed beside it. A problem that stays
is the design's own and stays on its key.
"""

from __future__ import annotations

import re
from typing import Any, Mapping

from vinedesign.web.engine import SECTIONS, Design, DesignError, design_with, problems

_KEYS = {f"{s}.{f.key}" for s, fields in SECTIONS.items() for f in fields}
_BARE: dict[str, dict[str, str]] = {s: {f.key: f"{s}.{f.key}" for f in fields} for s, fields in SECTIONS.items()}
_WORD = re.compile(r"[a-z_][a-z0-9_]*(?:\.[a-z_][a-z0-9_]*)?")


def keys_named(problem: Mapping[str, Any]) -> list[str]:
    """The schema keys a problem names: its own key, every ``section.key`` in its words, and bare
    key names of its own section (``core_diameter_mm + rubber_thickness_mm < 37.5``), in order."""
    out: list[str] = []
    own = problem.get("key") or ""
    section = own.partition(".")[0]
    if own in _KEYS:
        out.append(own)
    for word in _WORD.findall(f"{problem.get('rule', '')} {problem.get('valid', '')}"):
        dotted = word if word in _KEYS else _BARE.get(section, {}).get(word)
        if dotted and dotted not in out:
            out.append(dotted)
    return out


def attribute(base: Design, values: Mapping[str, Any], found: list[dict], changed: str | None,
              previous: Any) -> list[dict]:
    """The problems ``found`` for ``values`` (the loader's, as :func:`engine.problems` gives them),
    each with ``control`` (the key to show it on) and ``keys`` (the other keys of its rule).

    ``changed`` is the key the user changed last and ``previous`` its value before; without
    them (or when putting it back does not make the problem go away) a problem stays on its key.
    """
    caused: set[tuple] = set()
    if not isinstance(changed, str):
        changed = None
    if changed in _KEYS and changed in values:
        reverted = {k: v for k, v in values.items() if k != changed}
        if previous is not None:
            reverted[changed] = previous
        try:
            design_with(base, reverted)
            remaining: list[dict] = []
        except DesignError as exc:
            remaining = problems(exc)
        left = {(p["key"], p["rule"]) for p in remaining}
        caused = {(p["key"], p["rule"]) for p in found if (p["key"], p["rule"]) not in left}
    out = []
    for p in found:
        named = keys_named(p)
        control = changed if (p["key"], p["rule"]) in caused else p["key"]
        out.append({**p, "control": control, "keys": [k for k in named if k != control]})
    return out
