"""The sweep grid: ``--vary KEY=START:STOP:STEP`` and ``--vary KEY=V1,V2,...`` parsed into axes.

Each ``--vary`` gives one :class:`Axis` (a design key and its values); the grid is every
combination of the axes' values, row-major (the last axis varies fastest), so row ``i`` of
``results.csv`` is ``numpy.unravel_index(i, grid.shape)``.

Parsing rules (each broken one is an :class:`~vinedesign.errors.InputError` naming the argument,
the value, the rule and what would be valid):

* the key must be a ``section.key`` of the design schema (a close match is suggested);
* a range ``START:STOP:STEP`` includes STOP when it lands on a step (to 1e-9 of a step), the
  step must not be 0 and must point from START to STOP; values are ``START + i STEP`` (never
  accumulated) written with 12 significant digits, so ``0:0.3:0.1`` gives ``0, 0.1, 0.2, 0.3``;
* a list ``V1,V2,...`` may hold any values; string keys take only lists, and only their
  listed choices (a choice the model cannot evaluate is a typo, not a design);
* integer keys take whole numbers only;
* a key may be varied once, and not also be given with ``--set``.

A numeric value outside the key's schema range is *kept*: the design it makes is recorded as
invalid with the range as its reason (the sweep never drops a combination silently).
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

from vinedesign.design.schema import Field, SECTIONS, all_keys, field
from vinedesign.errors import InputError
from vinedesign.inputs import number
from vinedesign.limits import MAX_SWEEP_DESIGNS

#: Most values one ``--vary`` may give (a step this fine is a typo, and the axis alone would be 80 MB).
MAX_AXIS_VALUES = 10_000_000
#: Most designs one sweep may hold (vinedesign.limits.MAX_SWEEP_DESIGNS: minutes of work and a 5 GB CSV).
MAX_DESIGNS = MAX_SWEEP_DESIGNS


@dataclass(frozen=True)
class Axis:
    """One varied design key.

    ``values`` is a float64, int64 or str array in the order given; ``in_range[i]`` says whether
    ``values[i]`` is inside the key's schema range; ``spec`` is the ``--vary`` text it came from.
    """

    key: str
    field: Field
    values: np.ndarray
    in_range: np.ndarray
    spec: str

    def __len__(self) -> int:
        return len(self.values)

    @property
    def numeric(self) -> bool:
        return self.field.kind != "str"

    def python_value(self, i: int):
        """Value ``i`` as the Python type the design loader would give (float, int or str)."""
        v = self.values[i]
        if self.field.kind == "int":
            return int(v)
        if self.field.kind == "float":
            return float(v)
        return str(v)


@dataclass(frozen=True)
class Grid:
    """Every combination of the axes' values; row ``i`` is ``unravel_index(i, shape)``."""

    axes: tuple[Axis, ...]

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(a) for a in self.axes)

    @property
    def size(self) -> int:
        return math.prod(self.shape)

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(a.key for a in self.axes)

    def axis(self, key: str) -> Axis:
        for a in self.axes:
            if a.key == key:
                return a
        raise KeyError(key)

    def indices(self, start: int, stop: int) -> tuple[np.ndarray, ...]:
        """Per axis, the value index of each row in ``[start, stop)``."""
        return np.unravel_index(np.arange(start, stop, dtype=np.int64), self.shape)

    def row_values(self, row: int) -> dict[str, object]:
        """``{"section.key": value}`` of one row, as Python values."""
        idx = np.unravel_index(row, self.shape)
        return {a.key: a.python_value(int(i)) for a, i in zip(self.axes, idx)}


def _fail(text: str, rule: str, valid: str) -> InputError:
    return InputError(f"--vary {text!r}: {rule}; valid: {valid}")


def _suggest_key(key: str) -> str:
    keys = all_keys()
    section, _, name = key.partition(".")
    pool = [f"{section}.{f.key}" for f in SECTIONS[section]] if section in SECTIONS else keys
    close = difflib.get_close_matches(key, pool, n=1, cutoff=0.5) or difflib.get_close_matches(key, keys, n=1, cutoff=0.5)
    if close:
        return f"did you mean '{close[0]}'? (a section.key of the design file, see docs/design-file.md)"
    return "a section.key of the design file, e.g. wrinkle_inducer.rotation_deg (see docs/design-file.md)"


def _number(text: str, item: str, f: Field, whole: bool) -> float:
    # a whole number is below 2^53: beyond it a float no longer holds every whole number (and 2^63
    # overflows the grid's int64)
    return number(f.key, item, whole=whole, valid=f"{'whole' if whole else 'finite'} numbers ({f.range_text()})",
                  fail=lambda key, value, rule, valid: _fail(text, f"{value!r} {rule}" + (
                      f" ({key} is an integer key)" if rule == "must be a whole number" else ""), valid))


def _tidy(x: float) -> float:
    """A float with 12 significant digits, so 0.1 * 3 is written 0.3."""
    return float(f"{x:.12g}")


def _range_values(text: str, spec: str, f: Field) -> np.ndarray:
    parts = spec.split(":")
    if len(parts) != 3 or not all(p.strip() for p in parts):
        raise _fail(text, "a range must be START:STOP:STEP (three numbers)",
                    "e.g. wrinkle_inducer.rotation_deg=5:30:2.5, or a list V1,V2,...")
    whole = f.kind == "int"
    start, stop, step = (_number(text, p.strip(), f, whole) for p in parts)
    if step == 0.0:
        raise _fail(text, "the step is 0", "a non-zero STEP")
    if stop != start and (stop - start) / step < 0:
        sign = "positive" if stop > start else "negative"
        raise _fail(text, f"the step {step:g} points away from STOP ({start:g} to {stop:g})",
                    f"a {sign} STEP, e.g. {start:g}:{stop:g}:{-step:g}")
    span = (stop - start) / step
    count = int(math.floor(span + 1e-9)) + 1
    if count > MAX_AXIS_VALUES:
        raise _fail(text, f"the range has {count:,} values", f"at most {MAX_AXIS_VALUES:,} values per axis (a coarser STEP)")
    values = start + step * np.arange(count, dtype=float)
    if whole:
        return np.rint(values).astype(np.int64)
    return np.array([_tidy(v) for v in values]) if count <= 100_000 else np.round(values, 12)


def _list_values(text: str, spec: str, f: Field) -> np.ndarray:
    items = [s.strip() for s in spec.split(",")]
    if not all(items):
        raise _fail(text, "an empty value in the list", "a list of values separated by commas, V1,V2,...")
    if f.kind == "str":
        if f.choices:
            for it in items:
                if it not in f.choices:
                    close = difflib.get_close_matches(it, f.choices, n=1)
                    hint = f"did you mean '{close[0]}'? " if close else ""
                    raise _fail(text, f"{it!r} is not a choice of {f.key}", hint + f.range_text())
        return np.array(items, dtype=str)
    whole = f.kind == "int"
    values = [_number(text, it, f, whole) for it in items]
    return np.array(values, dtype=np.int64 if whole else float)


def parse_vary(text: str) -> Axis:
    """One ``--vary KEY=SPEC`` argument as an :class:`Axis` (see the module docstring for the rules)."""
    key, sep, spec = text.partition("=")
    key, spec = key.strip(), spec.strip()
    if not sep or not key or not spec:
        raise _fail(text, "must look like KEY=START:STOP:STEP or KEY=V1,V2,...",
                    "e.g. --vary wrinkle_inducer.rotation_deg=5:30:2.5 or --vary model.planar_projection=paper,exact")
    try:
        f = field(key)
    except KeyError:
        raise _fail(text, f"unknown design key '{key}'", _suggest_key(key)) from None
    if ":" in spec:
        if f.kind == "str":
            raise _fail(text, f"{key} is a string key and has no range", f"a list of values: {f.range_text()}")
        values = _range_values(text, spec, f)
    else:
        values = _list_values(text, spec, f)
    if f.kind == "str":
        in_range = np.ones(len(values), dtype=bool)
    else:
        in_range = np.array([f.in_range(float(v)) for v in values], dtype=bool) if len(values) <= 100_000 else \
            _in_range_array(f, values.astype(float))
    return Axis(key, f, values, in_range, text)


def _in_range_array(f: Field, v: np.ndarray) -> np.ndarray:
    """:meth:`Field.in_range` on an array (same comparisons)."""
    ok = np.isfinite(v)
    if f.lo is not None:
        ok &= (v > f.lo) if f.lo_open else (v >= f.lo)
    if f.hi is not None:
        ok &= (v < f.hi) if f.hi_open else (v <= f.hi)
    return ok


def make_grid(varies: Sequence[str], set_keys: Iterable[str] = ()) -> Grid:
    """The grid of the ``--vary`` arguments; ``set_keys`` are the keys given with ``--set``."""
    if not varies:
        raise InputError("--vary: no key is varied; valid: at least one --vary KEY=START:STOP:STEP or KEY=V1,V2,...")
    axes: list[Axis] = []
    set_keys = {k.partition("=")[0].strip() for k in set_keys}
    for text in varies:
        axis = parse_vary(text)
        if any(a.key == axis.key for a in axes):
            raise _fail(text, f"{axis.key} is varied twice", "each key in one --vary (put every value in one list)")
        if axis.key in set_keys:
            raise _fail(text, f"{axis.key} is also given with --set", "either --set or --vary for one key")
        axes.append(axis)
    grid = Grid(tuple(axes))
    if grid.size > MAX_DESIGNS:
        sizes = " x ".join(str(len(a)) for a in axes)
        raise InputError(f"--vary: the grid has {grid.size:,} designs ({sizes}); valid: at most {MAX_DESIGNS:,} "
                         "designs in one sweep (fewer values or coarser steps)")
    return grid
