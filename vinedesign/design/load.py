"""Reading a design: TOML in, a :class:`Design` out, or every problem at once.

Validation runs in three passes, and a later pass only runs when the earlier ones passed, so
that a cross-field rule never sees a value of the wrong type:

1. structure: unknown sections and keys (with a "did you mean" suggestion), missing keys;
2. each value: its type and its range (:mod:`vinedesign.design.schema`);
3. cross-field rules, which read the derived device: the ``check`` these functions take.

The design layer knows nothing of the device, so :func:`read_design` and :func:`parse_design`
run the third pass only through that ``check``; the loader every command uses,
:func:`vinedesign.device.load_design` (and :func:`vinedesign.device.design_from_dict`), passes
the device's rules (:mod:`vinedesign.device.rules`).

``--set section.key=value`` overrides are applied to the raw document before validation, so
they get exactly the same checks as the file.
"""

from __future__ import annotations

import copy
import difflib
import hashlib
import json
import math
import tomllib
from pathlib import Path
from types import MappingProxyType
from typing import Any, Callable, Iterable, Mapping

from vinedesign.errors import DesignError, Problem
from vinedesign.inputs import FileReadError, check_toml_text, read_text
from vinedesign.design.schema import SECTIONS, Field
from vinedesign.limits import MAX_DESIGN_STRING_CHARS

#: The cross-field pass: a function of a type- and range-checked design returning its problems.
Check = Callable[["Design"], "list[Problem]"]

#: The reference design, as a user's checkout has it (relative to the current folder).
REFERENCE_DESIGN = Path("parts") / "two-tape-prototype.toml"
#: The same file as package data, so an installed vinedesign works from any folder
#: (parts/two-tape-prototype.toml in the repository is a link to it).
PACKAGED_REFERENCE_DESIGN = Path(__file__).resolve().parent.parent / "designs" / "two-tape-prototype.toml"
#: Longest ``--set`` value (characters): every schema value is a number or a short word.
MAX_OVERRIDE_CHARS = 200
#: Largest magnitude of a number in a design (any key's range is far inside it); beyond it a
#: TOML integer would not even convert to a float.
MAX_MAGNITUDE = 1e15
#: The shipped designs: the presets a design file may name in ``extends``.
PRESETS_DIR = PACKAGED_REFERENCE_DESIGN.parent
#: Most design files in one ``extends`` chain (a preset and a few layers of variants).
MAX_EXTENDS = 16


class Section:
    """Read-only attribute access to one validated section: ``design.rollers.core_diameter_mm``."""

    __slots__ = ("_name", "_values")

    def __init__(self, name: str, values: Mapping[str, Any]):
        object.__setattr__(self, "_name", name)
        object.__setattr__(self, "_values", MappingProxyType(dict(values)))

    def __getattr__(self, key: str) -> Any:
        try:
            return self._values[key]
        except KeyError:
            raise AttributeError(f"design section '{self._name}' has no key '{key}'") from None

    def __setattr__(self, key: str, value: Any) -> None:
        raise AttributeError("a Design is read-only; use Design.with_values() to change it")

    def as_dict(self) -> dict[str, Any]:
        return dict(self._values)


class Design:
    """A validated end-device design. Immutable; ``hash`` identifies its parameter values.

    Build one with :func:`load_design` (from a file) or :func:`design_from_dict`.
    """

    def __init__(self, values: dict[str, dict[str, Any]], source: str | None = None, check: Check | None = None):
        self._values = {s: dict(v) for s, v in values.items()}
        self.source = source
        self._check = check
        self._sections = {s: Section(s, v) for s, v in self._values.items()}
        self.hash = design_hash(self._values)

    def __getattr__(self, name: str) -> Section:
        sections = self.__dict__.get("_sections", {})
        if name in sections:
            return sections[name]
        raise AttributeError(f"a design has no section '{name}'; sections: {', '.join(SECTIONS)}")

    def value(self, dotted: str) -> Any:
        """The value of ``"section.key"``."""
        section, _, key = dotted.partition(".")
        return self._values[section][key]

    def section(self, name: str) -> dict[str, Any]:
        """A copy of one section as a plain dict."""
        return dict(self._values[name])

    def as_dict(self) -> dict[str, dict[str, Any]]:
        """A deep copy of every value, as nested dicts (TOML-shaped)."""
        return copy.deepcopy(self._values)

    def with_values(self, overrides: Mapping[str, Any]) -> "Design":
        """A new validated design with ``{"section.key": value}`` replaced."""
        raw = self.as_dict()
        problems: list[Problem] = []
        apply_overrides(raw, overrides, problems)
        return _validate_with(raw, self.source, problems, self._check)

    def __repr__(self) -> str:
        return f"Design(source={self.source!r}, hash={self.hash})"


def design_hash(values: Mapping[str, Mapping[str, Any]]) -> str:
    """A stable 16-hex-digit hash of the validated parameter values.

    Canonical JSON (sorted keys, floats written with ``repr``, ``-0.0`` written as ``0.0``: the
    same length or angle) hashed with SHA-256, so the same values give the same hash whatever the
    file's key order, comments or formatting.
    """
    # x + 0.0 is 0.0 for x = -0.0 and x for every other float (IEEE 754 round-to-nearest)
    plain = {s: {k: v + 0.0 if isinstance(v, float) else v for k, v in sec.items()} for s, sec in values.items()}
    canonical = json.dumps(plain, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(canonical.encode("utf-8")).hexdigest()[:16]


def read_design(path: str | Path | None = None, overrides: Iterable[str] | Mapping[str, Any] | None = None,
                check: Check | None = None) -> Design:
    """Read, override and validate a design file (the cross-field rules through ``check``).

    ``path`` defaults to the reference design: ``parts/two-tape-prototype.toml`` in the current
    folder if there is one, else the copy shipped in the package; a shipped design's name
    (``four-tape``) that is not a file in the current folder is that preset. A file that says
    ``extends = "<preset or file>"`` lists only what differs from its base
    (:func:`resolve_extends`); the merged document is validated, and hashed, as a whole.
    ``overrides`` are ``"section.key=value"`` strings (as given to ``--set``) or a
    ``{"section.key": value}`` mapping.
    """
    if path is None:
        path = REFERENCE_DESIGN if REFERENCE_DESIGN.exists() else PACKAGED_REFERENCE_DESIGN
    path = Path(path)
    if not path.exists() and str(path) in presets():
        path = presets()[str(path)]
    source = str(path)
    raw = _read_raw(path)
    raw = resolve_extends(raw, path)
    problems: list[Problem] = []
    if overrides:
        mapping = parse_overrides(overrides, problems) if not isinstance(overrides, Mapping) else overrides
        apply_overrides(raw, mapping, problems)
    return _validate_with(raw, source, problems, check)


def _read_raw(path: Path) -> dict:
    """The TOML document of a design file, bounded and parsed (DesignError naming the file)."""
    source = str(path)
    try:
        # bounded, regular, UTF-8 (a byte-order mark is dropped): vinedesign.inputs
        text = read_text(path, "DESIGN", "design", "a readable UTF-8 TOML file")
    except FileReadError as exc:
        rule = "the design file does not exist" if exc.reason == "the file does not exist" else \
            f"the design file {exc.reason}"
        raise DesignError([Problem("DESIGN", source, rule, exc.valid)]) from None
    too_costly = check_toml_text(text)
    try:
        if too_costly:
            raise tomllib.TOMLDecodeError(too_costly)
        return tomllib.loads(text)
    except (tomllib.TOMLDecodeError, RecursionError, ValueError) as exc:
        # tomllib raises ValueError for an integer of more than 4300 digits, RecursionError for deep nesting
        raise DesignError([Problem("DESIGN", source, f"not valid TOML: {exc or 'nested too deeply'}",
                                   "a TOML file with [section] tables of key = value lines")]) from None


def presets() -> dict[str, Path]:
    """The shipped designs (``vinedesign/designs/*.toml``) by name: what ``extends`` may name."""
    return {p.stem: p for p in sorted(PRESETS_DIR.glob("*.toml"))}


def preset_path(name: str) -> Path:
    """The file of a shipped design by name; DesignError naming the presets otherwise."""
    known = presets()
    if name not in known:
        raise DesignError([Problem("preset", name, "not a shipped design", _suggest(name, known))])
    return known[name]


def base_path(spec: str, within: Path | None) -> Path:
    """The file an ``extends`` names: a preset's name, else a path (relative to the folder of the
    file that says it, ``within``)."""
    if spec in presets():
        return presets()[spec]
    p = Path(spec)
    return p if p.is_absolute() or within is None else within.parent / p


def resolve_extends(raw: dict, path: Path | None, _chain: tuple[Path, ...] = ()) -> dict:
    """The document with its ``extends`` chain merged in: the base's document (itself resolved)
    with every ``[section]`` key this one gives replacing the base's; ``extends`` removed.

    A preset's name or a file path; a missing base, a cycle, a chain longer than
    :data:`MAX_EXTENDS` and an ``extends`` that is not a string are DesignErrors naming the file.
    A document without ``extends`` is returned as it is (validation is the caller's)."""
    if "extends" not in raw:
        return raw
    source = str(path) if path is not None else "design"
    spec = raw["extends"]
    valid = f"a shipped design's name ({', '.join(presets())}) or a path to a design file"
    if not isinstance(spec, str) or not spec.strip():
        raise DesignError([Problem("extends", _short(spec), f"must be a non-empty string, not {_type_name(spec)}",
                                   valid)], source)
    chain = _chain + ((path.resolve(),) if path is not None else ())
    if len(chain) > MAX_EXTENDS:
        raise DesignError([Problem("extends", spec, f"the chain of bases is longer than {MAX_EXTENDS} files",
                                   f"at most {MAX_EXTENDS} designs extending one another")], source)
    base = base_path(spec, path)
    if base.resolve() in chain:
        names = " -> ".join(str(p) for p in chain + (base.resolve(),))
        raise DesignError([Problem("extends", spec, f"the designs extend one another in a cycle ({names})",
                                   "a chain of bases that ends in a design without extends")], source)
    if not base.is_file():
        where = f" (relative to {path.parent})" if path is not None and not Path(spec).is_absolute() else ""
        raise DesignError([Problem("extends", spec, f"no such shipped design or file{where}", valid)], source)
    merged = copy.deepcopy(resolve_extends(_read_raw(base), base, chain))
    for section, content in raw.items():
        if section == "extends":
            continue
        if isinstance(content, Mapping) and isinstance(merged.get(section), Mapping):
            merged[section] = {**merged[section], **content}
        else:
            merged[section] = content
    return merged


def _validate_with(raw: dict, source: str | None, problems: list[Problem], check: Check | None) -> Design:
    """Validate ``raw``; report earlier (override) problems together with the design's own."""
    try:
        design = parse_design(raw, source, check)
    except DesignError as exc:
        raise DesignError(problems + exc.problems, source) from None
    if problems:
        raise DesignError(problems, source)
    return design


def parse_overrides(items: Iterable[str], problems: list[Problem]) -> dict[str, Any]:
    """Parse ``--set section.key=value`` strings. Values are TOML values; a bare word is a string."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key, text = key.strip(), text.strip()
        if not sep or "." not in key or not text:
            problems.append(Problem("--set", item, "an override must look like section.key=value",
                                    "e.g. --set rollers.core_diameter_mm=32"))
            continue
        if len(text) > MAX_OVERRIDE_CHARS:
            problems.append(Problem("--set", item[:60] + "...", f"the value is {len(text)} characters long",
                                    f"a number or a short word (at most {MAX_OVERRIDE_CHARS} characters)"))
            continue
        try:
            out[key] = tomllib.loads(f"v = {text}")["v"]
        except (tomllib.TOMLDecodeError, RecursionError):
            out[key] = text
    return out


def apply_overrides(raw: dict, overrides: Mapping[str, Any], problems: list[Problem]) -> None:
    """Write overrides into the raw TOML document; an unknown key is a problem, not a new key."""
    for dotted, value in overrides.items():
        section, _, key = dotted.partition(".")
        if section not in SECTIONS:
            problems.append(Problem(dotted, value, f"unknown section '{section}'", _suggest(section, SECTIONS)))
            continue
        names = [f.key for f in SECTIONS[section]]
        if key not in names:
            problems.append(Problem(dotted, value, f"unknown key in [{section}]", _suggest(key, names)))
            continue
        table = raw.setdefault(section, {})
        if not isinstance(table, dict):
            problems.append(Problem(section, table, "must be a [table] of keys", f"a [{section}] table"))
            continue
        table[key] = value


def parse_design(raw: Mapping[str, Any], source: str | None = None, check: Check | None = None) -> Design:
    """Validate a TOML-shaped dict and return the :class:`Design`, or raise :class:`DesignError`.

    ``check(design) -> problems`` is the cross-field pass, run on a design whose every value has
    the right type and range."""
    problems: list[Problem] = []
    values: dict[str, dict[str, Any]] = {}
    for section, content in raw.items():
        if section not in SECTIONS:
            problems.append(Problem(section, _short(content), "unknown section",
                                    _suggest(section, SECTIONS)))
        elif not isinstance(content, Mapping):
            problems.append(Problem(section, content, "must be a [table] of keys", f"a [{section}] table"))
    for section, fields in SECTIONS.items():
        content = raw.get(section)
        if not isinstance(content, Mapping):
            if section not in raw:
                problems.append(Problem(section, None, "section missing",
                                        f"a [{section}] table with keys " + ", ".join(f.key for f in fields)))
            continue
        names = [f.key for f in fields]
        for key in content:
            if key not in names:
                problems.append(Problem(f"{section}.{key}", content[key], f"unknown key in [{section}]",
                                        _suggest(key, names)))
        out: dict[str, Any] = {}
        for f in fields:
            dotted = f"{section}.{f.key}"
            if f.key not in content:
                problems.append(Problem(dotted, None, f"missing ({f.doc})", f.range_text()))
                continue
            ok, value, rule = _check_value(f, content[f.key])
            if ok:
                out[f.key] = value
            else:
                raw_value = content[f.key]
                shown = value if isinstance(raw_value, int) and isinstance(value, str) else raw_value
                problems.append(Problem(dotted, shown, rule, f.range_text()))
        values[section] = out
    if problems:
        raise DesignError(problems, source)
    design = Design(values, source, check)
    problems = check(design) if check is not None else []
    if problems:
        raise DesignError(problems, source)
    return design


def _check_value(f: Field, value: Any) -> tuple[bool, Any, str]:
    """Type and range check of one value; returns (ok, normalised value, broken rule)."""
    if f.kind == "str":
        if not isinstance(value, str):
            return False, value, f"must be a string, not {_type_name(value)}"
        if not value.strip():
            return False, value, "must not be empty"
        if len(value) > MAX_DESIGN_STRING_CHARS:
            return False, value, f"is {len(value):,} characters long, more than {MAX_DESIGN_STRING_CHARS}"
        if f.choices and value not in f.choices:
            return False, value, "not a known choice"
        return True, value, ""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False, value, f"must be {'an integer' if f.kind == 'int' else 'a number'}, not {_type_name(value)}"
    if isinstance(value, int) and abs(value) > MAX_MAGNITUDE:
        digits = len(str(abs(value))) if abs(value) < 10**4000 else "thousands of"
        return False, f"an integer of {digits} digits", "out of range"
    if f.kind == "int":
        if isinstance(value, float):
            if not (math.isfinite(value) and value.is_integer()):
                return False, value, "must be a whole number"
            value = int(value)
    else:
        value = float(value)
    if not f.in_range(value):
        return False, value, "out of range" if math.isfinite(value) else "must be finite"
    return True, value, ""


def _type_name(value: Any) -> str:
    return {bool: "a boolean", str: "a string", list: "a list", dict: "a table"}.get(type(value), type(value).__name__)


def _suggest(word: str, options: Iterable[str]) -> str:
    options = list(options)
    if len(word) > MAX_DESIGN_STRING_CHARS:  # no name is that long; difflib's time grows with it
        return f"one of {', '.join(options)}"
    close = difflib.get_close_matches(word, options, n=1, cutoff=0.6)
    listing = ", ".join(options)
    return f"did you mean '{close[0]}'? (known: {listing})" if close else f"one of {listing}"


def _short(content: Any) -> Any:
    return "{...}" if isinstance(content, Mapping) else content
