"""Reading the files a user gives: bounded, regular, UTF-8, and parsed without crashing.

Every input file (a design TOML, a map GeoJSON, a calibration CSV or JSON, a plan JSON) goes
through :func:`read_text`, which refuses what cannot be a file of the kind asked for, before
reading it, with a message that names the file and the reason:

* a path that is not a regular file: a folder, a FIFO (reading one waits for a writer that may
  never come), a character device such as ``/dev/zero`` (it never ends), a socket;
* a file larger than the limit of its kind (:data:`LIMITS`; a design file is a few kB, the
  largest shipped map 23 kB, so the limits leave a thousandfold margin);
* bytes that are not UTF-8; a UTF-8 byte-order mark (as some editors write) is accepted.

:func:`parse_json` refuses what ``json`` accepts but nothing downstream can use: ``NaN`` and
``Infinity``, numbers that overflow a float, integers of more than :data:`MAX_DIGITS` digits,
and nesting deeper than :data:`MAX_DEPTH` (a GeoJSON map of polygons needs 7 levels, of
multipolygons 8; 100,000 levels overflow the parser's recursion). :func:`check_toml_text` refuses
TOML keys with more than :data:`MAX_KEY_PARTS` dotted parts before ``tomllib`` sees them: its
time and memory grow with the square of that count (10,000 parts: 3.6 s and 400 MB; 100,000
parts were killed for memory).
"""

from __future__ import annotations

import json
import math
import os
import re
import stat
from pathlib import Path
from typing import Any, Callable

from vinedesign.errors import InputError

#: Largest file read, by kind (bytes).
LIMITS = {"design": 1 << 20, "map": 16 << 20, "measurements": 16 << 20, "calibration": 1 << 20, "plan": 16 << 20,
          "scene": 16 << 20}
#: Longest integer accepted in a JSON file (digits); 10^30 mm is far beyond any workspace.
MAX_DIGITS = 30
#: Deepest nesting accepted in a JSON file (arrays and objects).
MAX_DEPTH = 32
#: Most dotted parts accepted in one TOML key (a design file uses 1 or 2).
MAX_KEY_PARTS = 16


class FileReadError(InputError):
    """An input file cannot be used; ``reason`` says why and ``valid`` what would do."""

    def __init__(self, what: str, path: str, reason: str, valid: str):
        self.what, self.path, self.reason, self.valid = what, path, reason, valid
        super().__init__(f"{what} {path}: {reason}; valid: {valid}")


def _size(n: int) -> str:
    return f"{n / (1 << 20):.3g} MB" if n >= 1 << 20 else f"{n:,} bytes"


def read_bytes(path: str | Path, what: str, kind: str, valid: str) -> bytes:
    """The bytes of a regular file of at most ``LIMITS[kind]`` bytes, or :class:`FileReadError`."""
    limit = LIMITS[kind]
    source = os.fspath(path)
    if "\x00" in source:
        raise FileReadError(what, repr(source), "a path cannot contain a NUL character", valid)
    try:
        st = os.stat(source)
    except FileNotFoundError:
        raise FileReadError(what, source, "the file does not exist", valid) from None
    except OSError as exc:
        raise FileReadError(what, source, f"cannot be read ({exc.strerror})", valid) from None
    if stat.S_ISDIR(st.st_mode):
        raise FileReadError(what, source, "is a folder, not a file", valid)
    if not stat.S_ISREG(st.st_mode):
        kind_name = ("a FIFO (named pipe)" if stat.S_ISFIFO(st.st_mode) else
                     "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode) else
                     "a socket" if stat.S_ISSOCK(st.st_mode) else "not a regular file")
        raise FileReadError(what, source, f"is {kind_name}, not a regular file", valid)
    if st.st_size > limit:
        raise FileReadError(what, source, f"is {_size(st.st_size)}, more than the {_size(limit)} limit for a "
                            f"{kind} file", valid)
    try:
        fd = os.open(source, os.O_RDONLY | os.O_NONBLOCK)
        try:
            if not stat.S_ISREG(os.fstat(fd).st_mode):  # swapped for something else since the stat
                raise FileReadError(what, source, "is not a regular file", valid)
            with os.fdopen(fd, "rb", closefd=False) as f:
                data = f.read(limit + 1)
        finally:
            os.close(fd)
    except OSError as exc:
        raise FileReadError(what, source, f"cannot be read ({exc.strerror})", valid) from None
    if len(data) > limit:
        raise FileReadError(what, source, f"is more than the {_size(limit)} limit for a {kind} file", valid)
    return data


def read_text(path: str | Path, what: str, kind: str, valid: str) -> str:
    """The text of a UTF-8 file (a leading byte-order mark dropped), checked as :func:`read_bytes` does."""
    data = read_bytes(path, what, kind, valid)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise FileReadError(what, os.fspath(path), f"is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset "
                            f"{exc.start})", valid) from None


class _Refused(ValueError):
    pass


def _parse_int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_DIGITS:
        raise _Refused(f"an integer of {len(text.lstrip('-'))} digits (at most {MAX_DIGITS})")
    return int(text)


def _parse_float(text: str) -> float:
    v = float(text)
    if not math.isfinite(v):
        raise _Refused(f"the number {text[:40]}{'...' if len(text) > 40 else ''}, beyond the range of a float")
    return v


def _parse_constant(text: str):
    raise _Refused(f"{text}, which is not a finite number")


def _depth(doc: Any) -> int:
    deepest, stack = 0, [(doc, 1)]
    while stack:
        node, d = stack.pop()
        if isinstance(node, (list, dict)):
            deepest = max(deepest, d)
            if deepest > MAX_DEPTH:
                return deepest
            stack.extend((v, d + 1) for v in (node.values() if isinstance(node, dict) else node))
    return deepest


def parse_json(text: str, what: str, source: str, valid: str) -> Any:
    """Parse JSON text, refusing non-finite and oversized numbers and deep nesting (:class:`FileReadError`)."""
    if _bracket_depth_exceeds(text, MAX_DEPTH):
        raise FileReadError(what, source, f"is nested more than {MAX_DEPTH} levels deep", valid)
    try:
        doc = json.loads(text, parse_int=_parse_int, parse_float=_parse_float, parse_constant=_parse_constant)
    except _Refused as exc:
        raise FileReadError(what, source, f"holds {exc}", valid) from None
    except json.JSONDecodeError as exc:
        raise FileReadError(what, source, f"is not JSON ({exc.msg} at line {exc.lineno}, column {exc.colno})",
                            valid) from None
    except RecursionError:
        raise FileReadError(what, source, f"is nested more than {MAX_DEPTH} levels deep", valid) from None
    if _depth(doc) > MAX_DEPTH:
        raise FileReadError(what, source, f"is nested more than {MAX_DEPTH} levels deep", valid)
    return doc


def read_json(path: str | Path, what: str, kind: str, valid: str) -> Any:
    """:func:`read_text` then :func:`parse_json`."""
    return parse_json(read_text(path, what, kind, valid), what, os.fspath(path), valid)


_JSON_STRING = re.compile(r'"(?:[^"\\\n]|\\.)*"')
_BRACKET = re.compile(r"[\[\]{}]")
#: A run of MAX_KEY_PARTS dotted parts. Linear time: a match starts only at a word's start and the
#: quantifiers are possessive; the backtracking form took 2.5 s on a 5,000-character string value
#: and 33 s on 20,000 (a 1 MB ``servo.model`` kept ``predict`` busy past 150 s).
_DOTTED = re.compile(r"""(?<![\w-])(?:(?:[\w-]++|"[^"\n]*+"|'[^'\n]*+')[ \t]*+\.[ \t]*+){%d,}""" % MAX_KEY_PARTS)


def _bracket_depth_exceeds(text: str, limit: int) -> bool:
    """Whether ``[``/``{`` nesting outside double-quoted strings goes deeper than ``limit``; linear time."""
    depth = 0
    for m in _BRACKET.finditer(_JSON_STRING.sub('""', text)):
        if m.group() in "[{":
            depth += 1
            if depth > limit:
                return True
        else:
            depth -= 1
    return False


def check_toml_text(text: str) -> str | None:
    """Why TOML text would be too costly to parse (a reason), or None.

    Refuses a dotted key of more than :data:`MAX_KEY_PARTS` parts (anywhere: a dotted run inside a
    string counts too, which can only make the check stricter) and bracket nesting deeper than
    :data:`MAX_DEPTH` (``tomllib`` recurses on it).
    """
    m = _DOTTED.search(text)
    if m:
        line = text.count("\n", 0, m.start()) + 1
        return f"line {line} has a dotted key of more than {MAX_KEY_PARTS} parts"
    if _bracket_depth_exceeds(text, MAX_DEPTH):
        return f"values are nested more than {MAX_DEPTH} levels deep"
    return None


def refusal(name: str, value: Any, rule: str, valid: str) -> InputError:
    """The one grammar of a refused value: ``name = value: rule; valid: what would be``."""
    return InputError(f"{name} = {value!r}: {rule}; valid: {valid}")


def _type_name(value: Any) -> str:
    return {bool: "a boolean", str: "a string", list: "a list", dict: "a table", type(None): "nothing"}.get(
        type(value), type(value).__name__)


def number(name: str, value: Any, *, lo: float | None = None, hi: float | None = None, lo_open: bool = False,
           positive: bool = False, whole: bool = False, text_ok: bool = True, valid: str | None = None,
           fail: Callable[[str, Any, str, str], Exception] = refusal) -> float:
    """A finite number from ``value`` (a number, or its text when ``text_ok``), within the bounds; else
    the exception ``fail(name, value, rule, valid)`` (default :func:`refusal`, an InputError).

    ``lo``/``hi`` are inclusive (``lo_open``: lo excluded); ``positive`` means > 0; ``whole`` a whole
    number below 2**53 in magnitude (beyond it a float no longer holds every whole number). The rules'
    words are the design loader's: "must be a number[, not a string]", "must be finite", "must be a
    whole number", "must be positive", "must be at least X", "out of range". Every number validator of the tool (options,
    plans, sweeps, marker layouts, the page's requests) is this one."""
    if valid is None:
        span = (f"{'(' if lo_open else '['}{lo:g}, {hi:g}]" if lo is not None and hi is not None else
                "> 0" if positive else f">= {lo:g}" if lo is not None else f"<= {hi:g}" if hi is not None else "")
        valid = f"a {'whole' if whole else 'finite'} number" + (f" in {span}" if span[:1] in "[(" else f" {span}" if span else "")
    if isinstance(value, bool) or not (isinstance(value, (int, float)) or (text_ok and isinstance(value, str))):
        raise fail(name, value, f"must be a number, not {_type_name(value)}", valid)
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise fail(name, value, "must be a number", valid) from None
    if not math.isfinite(v):
        raise fail(name, value, "must be finite", valid)
    if whole and not v.is_integer():
        raise fail(name, value, "must be a whole number", valid)
    if whole and abs(v) >= 2.0 ** 53:
        raise fail(name, value, "out of range (a whole number must be below 2^53)", valid)
    if positive and v <= 0:
        raise fail(name, value, "must be positive", valid)
    below = lo is not None and (v < lo or (lo_open and v == lo))
    if below or (hi is not None and v > hi):
        rule = ("out of range" if lo is not None and hi is not None else
                f"must be {'above' if lo_open else 'at least'} {lo:g}" if below else f"must be at most {hi:g}")
        raise fail(name, value, rule, valid)
    return v


def split_value_message(argv: list[str]) -> str | None:
    """What to say when the shell split a comma-separated value at its spaces (``--start 0, 0, 90``
    arrives as ``0,`` ``0,`` ``90``, and argparse would print only the top-level usage), or None."""
    for i, a in enumerate(argv[:-1]):
        nxt = argv[i + 1]
        if a.startswith("-") and not a[1:2].isdigit() and not a[1:2] == ".":
            continue  # an option's name; its value is the next word
        if (a.endswith(",") or nxt.startswith(",")) and not nxt.startswith("--"):
            j = i + 1
            while j + 1 < len(argv) and (argv[j].endswith(",") or argv[j + 1].startswith(",")) \
                    and not argv[j + 1].startswith("--"):
                j += 1
            words = argv[i:j + 1]
            option = argv[i - 1] if i and argv[i - 1].startswith("--") else "the value"
            joined = "".join(words).replace(" ", "")
            return (f"{option} {' '.join(repr(w) for w in words)}: the shell split one comma-separated value at its "
                    f"spaces into {len(words)} words; valid: write it without spaces, "
                    f"{option if option != 'the value' else ''} {joined}, or quote it, "
                    f"{option if option != 'the value' else ''} '{' '.join(words)}'").replace("  ", " ")
    return None
