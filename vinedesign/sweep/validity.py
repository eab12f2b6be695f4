"""Which designs of a sweep grid are valid, and why the others are not.

A design is valid when every varied value is in its schema range and every cross-field rule
passes: exactly what the loader (:func:`vinedesign.device.design_from_dict`) accepts, because it
is the same rules on the same derivation. A chunk of the grid is derived at once on arrays
(:func:`vinedesign.device.derive_arrays`) and every rule of :mod:`vinedesign.device.rules`
evaluates on it, giving a mask per rule; an invalid row's reason is the rule's own message,
formatted at that row (or the range it breaks: the loader does not run the rules on a value out
of range, and neither does the sweep). There is no second, vectorised copy of a rule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vinedesign.device import derive_arrays
from vinedesign.device.rules import RULES, Failure, rule_failures
from vinedesign.errors import Problem
from vinedesign.sweep.grid import Grid

#: Separator between the problems of one row's reason (Problem text itself contains "; ").
REASON_SEPARATOR = " | "
#: ``full``: each invalid row gets the broken rules' own messages; ``rules``: only the names of
#: the broken rules (for grids that are mostly invalid).
REASON_MODES = ("full", "rules")


@dataclass
class ChunkValidity:
    """The validity of one chunk of rows."""

    in_range: np.ndarray
    rule_ok: dict[str, np.ndarray]
    failures: list[tuple[str, Failure, np.ndarray]]  # (rule, failure, rows where it breaks)

    @property
    def valid(self) -> np.ndarray:
        v = self.in_range.copy()
        for ok in self.rule_ok.values():
            v &= ok
        return v


class RuleMasks:
    """The rules of a sweep: :meth:`evaluate` gives a chunk's masks, :meth:`reasons` its reasons."""

    def __init__(self, grid: Grid, base, reasons: str = "full"):
        if reasons not in REASON_MODES:
            raise ValueError(f"reasons = {reasons!r}; valid: {', '.join(REASON_MODES)}")
        self.reason_mode = reasons
        self.grid = grid
        self.base = base

    @property
    def rules(self) -> list[str]:
        return [r.__name__ for r in RULES]

    def evaluate(self, idx: tuple[np.ndarray, ...], n: int) -> ChunkValidity:
        """Masks of a chunk of ``n`` rows (``idx``: per-axis value indices)."""
        in_range = np.ones(n, dtype=bool)
        arrays = {}
        for a, i in zip(self.grid.axes, idx):
            in_range &= a.in_range[i]
            arrays[a.key] = a.values[i]
        dev = derive_arrays(arrays, self.base)
        ok = {name: np.ones(n, dtype=bool) for name in self.rules}
        failures = []
        for name, f in rule_failures(dev):
            bad = np.broadcast_to(np.asarray(f.bad, dtype=bool), (n,)) & in_range
            if bad.any():
                ok[name] &= ~bad
                failures.append((name, f, bad))
        return ChunkValidity(in_range, ok, failures)

    def _range_reason(self, axis_index: int, value_index: int) -> str:
        a = self.grid.axes[axis_index]
        v = a.python_value(value_index)
        rule = "out of range" if math.isfinite(float(v)) else "must be finite"
        return str(Problem(a.key, v, rule, a.field.range_text()))

    def reasons(self, idx: tuple[np.ndarray, ...], chunk: ChunkValidity, rows: np.ndarray) -> np.ndarray:
        """The reason (an object array of str) for each of ``rows`` (chunk positions of invalid rows)."""
        out = np.empty(len(rows), dtype=object)
        out[:] = ""
        if not len(rows):
            return out
        in_range = chunk.in_range
        for ai, a in enumerate(self.grid.axes):
            bad = rows[~in_range[rows] & ~a.in_range[idx[ai][rows]]]
            if not len(bad):
                continue
            uniq, inverse = np.unique(idx[ai][bad], return_inverse=True)
            texts = np.array([self._range_reason(ai, int(u)) for u in uniq], dtype=object)
            pos = np.searchsorted(rows, bad)
            out[pos] = _join(out[pos], texts[inverse])
        for name, f, bad in chunk.failures:
            failing = np.flatnonzero(bad)
            failing = failing[np.isin(failing, rows)]
            if not len(failing):
                continue
            pos = np.searchsorted(rows, failing)
            if self.reason_mode == "rules":
                texts = np.full(len(failing), f"breaks rule {name}", dtype=object)
            else:
                texts = np.array([str(f.problem(int(r))) for r in failing], dtype=object)
            out[pos] = _join(out[pos], texts)
        return out


def _join(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Element-wise ``a | b`` of two object arrays of str, skipping empty ``a``."""
    empty = a == ""
    out = np.where(empty, b, a + REASON_SEPARATOR + b)
    return out.astype(object)


__all__ = ["REASON_MODES", "REASON_SEPARATOR", "ChunkValidity", "RuleMasks"]
