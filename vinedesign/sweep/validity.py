"""Which designs of a sweep grid are valid, and why the others are not, fast.

A design is valid when every varied value is in its schema range and every cross-field rule of
:mod:`vinedesign.design.rules` passes: exactly what :func:`vinedesign.design.design_from_dict`
accepts (its earlier passes, structure and types, cannot fail in a sweep of a valid base).
Running ``check_rules`` on every row would cost some 50 us a design (20 000 designs/s); the
sweep aims at 1 000 000. So:

1. **Rule dependencies by tracing.** Each rule is run once on the base design with its values
   wrapped so that every key it reads is recorded. A rule is a pure function of the values, so
   its result cannot depend on a key it did not read: a rule that reads no varied key passes on
   every row (the base is valid), and one that reads some varied keys only needs evaluating on
   the combinations of *those* axes (a sub-grid, usually one axis: tens of values, not the whole
   grid). Every sub-grid evaluation is traced too; if one reads a varied key the base did not
   (another branch), that key joins the rule's dependencies and the rule is evaluated again.
2. **Vectorised twins** (:data:`VECTORISED_RULES`) for the rules whose dependencies span the
   axes a sweep usually varies (the fold rules, the nip rules, the simple size rules): numpy
   expressions of the *same* functions of :mod:`vinedesign.model` the rules call, giving the
   same comparisons on whole chunks. tests/test_sweep_validity.py checks each twin against its
   rule on drawn designs, and every chunk checks a sample of its rows against ``check_rules``
   (a mismatch is a bug and raises).
3. **Reasons only for invalid rows**, memoised: the message of a failing rule depends only on
   its dependency axes, so it is computed once per distinct combination of them (again traced,
   again widening the dependencies if a message reads another varied key) and shared by every
   row with that combination. A row with a value out of range gets the range as its reason (the
   rules are not run on it, as the loader does not run them).
"""

from __future__ import annotations

import itertools
import math
from typing import Callable, Mapping

import numpy as np

from vinedesign.design.rules import RULES
from vinedesign.errors import Problem
from vinedesign.model import fold, nip
from vinedesign.sweep.grid import Grid

#: Separator between the problems of one row's reason (Problem text itself contains "; ").
REASON_SEPARATOR = " | "
#: ``full``: each invalid row gets the broken rules' own messages (about 50 us per distinct
#: combination of a rule's dependency axes, for the fold rules); ``rules``: only the names of the
#: broken rules (vectorised, for grids that are mostly invalid).
REASON_MODES = ("full", "rules")
#: Rows of each chunk checked against ``check_rules`` (the guard against a twin drifting from its rule).
SAMPLE_ROWS_PER_CHUNK = 24


class _TracingSection:
    """A read-only view of one section of the design values that records every key read from it."""

    __slots__ = ("_name", "_values", "_seen")

    def __init__(self, name: str, values: Mapping, seen: set):
        self._name, self._values, self._seen = name, values, seen

    def __getitem__(self, key):
        self._seen.add(f"{self._name}.{key}")
        return self._values[key]

    def get(self, key, default=None):
        self._seen.add(f"{self._name}.{key}")
        return self._values.get(key, default)

    def __contains__(self, key):
        self._seen.add(f"{self._name}.{key}")
        return key in self._values


class _TracingValues:
    """A read-only view of the TOML-shaped design values whose sections record the keys read."""

    __slots__ = ("_values", "_seen")

    def __init__(self, values: Mapping, seen: set):
        self._values, self._seen = values, seen

    def __getitem__(self, section):
        return _TracingSection(section, self._values[section], self._seen)

    def __contains__(self, section):
        return section in self._values


def traced_call(rule: Callable, values: Mapping[str, Mapping]) -> tuple[list[Problem], set[str]]:
    """Run one rule on TOML-shaped values; return its problems and the ``section.key`` names it read."""
    seen: set[str] = set()
    return rule(_TracingValues(values, seen)), seen


def with_row(base_values: Mapping[str, Mapping], row: Mapping[str, object]) -> dict[str, dict]:
    """The base values with ``{"section.key": value}`` replaced (only the changed sections are copied)."""
    out = dict(base_values)
    for dotted, value in row.items():
        section, _, key = dotted.partition(".")
        if out[section] is base_values[section]:
            out[section] = dict(base_values[section])
        out[section][key] = value
    return out


# --- vectorised twins -------------------------------------------------------------------------
# Each takes ``g(key) -> numpy array`` (the chunk's values; 0-d arrays of the base values for
# unvaried keys) and returns True where the rule of the same name finds no problem. The
# comparisons are the rule's own, negated with logical_not (``~`` on a Python bool is -2).


def _tip_up_ok(g):
    total = g("wrinkle_inducer.rest_angle_deg") + g("wrinkle_inducer.rotation_deg")
    return (total > 0.0) & (total <= 90.0)


def _fold_fits_ok(g):
    D = fold.fold_length_mm(g("wrinkle_inducer.support_arm_length_mm"), g("wrinkle_inducer.pivot_z_mm"),
                            g("wrinkle_inducer.rest_angle_deg"), g("wrinkle_inducer.rotation_deg"),
                            g("tube.wall_thickness_mm"))
    D_max = fold.max_fold_length_mm(g("tube.flat_width_mm"))
    # the rule returns nothing when the arm is not tipped up (that is the rule above's problem)
    return np.logical_not(_tip_up_ok(g)) | ((D > 0.0) & (D < D_max))


def _tip_upstream_ok(g):
    tip_y = fold.support_arm_max_tip_y_mm(g("wrinkle_inducer.support_arm_length_mm"), g("wrinkle_inducer.pivot_y_mm"),
                                          g("wrinkle_inducer.rest_angle_deg"), g("wrinkle_inducer.rotation_deg"))
    return tip_y < 0.0


def _nip_seals_ok(g):
    s = nip.flat_stack_mm(g("tube.wall_thickness_mm"))
    c = nip.rubber_compression_mm(s, g("rollers.core_diameter_mm"), g("rollers.rubber_thickness_mm"),
                                  g("rollers.centre_distance_mm"))
    return c > 0.0


def _rubber_absorbs_ok(g):
    s = nip.wrinkle_stack_mm(g("tube.wall_thickness_mm"), g("tape.thickness_mm"))
    pct = nip.rubber_compression_pct(s, g("rollers.core_diameter_mm"), g("rollers.rubber_thickness_mm"),
                                     g("rollers.centre_distance_mm"))
    return np.logical_not(pct > g("rollers.rubber_allowed_compression_pct"))


def _rollers_span_ok(g):
    return np.logical_not(g("rollers.length_mm") <= g("tube.flat_width_mm"))


def _gears_mesh_ok(g):
    C = g("rollers.centre_distance_mm")
    pitch = g("rollers.gear_module_mm") * g("rollers.gear_teeth")
    return np.logical_not(np.abs(pitch - C) > 1e-6 * np.maximum(1.0, C))


def _shoulders_ok(g):
    return np.logical_not(g("rollers.core_diameter_mm") + g("rollers.rubber_thickness_mm") >= g("rollers.centre_distance_mm"))


def _tapes_fit_ok(g):
    return np.logical_not(g("tape.width_mm") >= g("tube.flat_width_mm") / 2.0)


#: Rules of :mod:`vinedesign.design.rules` with a vectorised twin, by function name.
VECTORISED_RULES: dict[str, Callable] = {
    "support_arms_tip_up_below_vertical": _tip_up_ok,
    "fold_fits_the_tube": _fold_fits_ok,
    "support_arm_tip_stays_upstream": _tip_upstream_ok,
    "nip_seals_flat_tube": _nip_seals_ok,
    "rubber_absorbs_taped_wrinkle": _rubber_absorbs_ok,
    "rollers_span_tube": _rollers_span_ok,
    "side_gears_mesh": _gears_mesh_ok,
    "shoulders_clear_each_other": _shoulders_ok,
    "tapes_fit_on_their_half": _tapes_fit_ok,
}
# Rules that read one varied key in a typical sweep (the servo travel rule, the gear and hub
# rules, the slow linkage rule) have no twin on purpose: their sub-grid is one axis, and a
# twin is one more copy of a rule that can drift (tests/test_sweep_validity.py catches that).


class RuleMasks:
    """Per rule, where it passes on a grid; and the reasons of invalid rows.

    Built once per sweep (tracing and the sub-grid evaluations of the rules without a twin);
    :meth:`evaluate` then gives a chunk's masks and reasons.
    """

    def __init__(self, grid: Grid, base_values: Mapping[str, Mapping], progress: Callable | None = None,
                 reasons: str = "full"):
        if reasons not in REASON_MODES:
            raise ValueError(f"reasons = {reasons!r}; valid: {', '.join(REASON_MODES)}")
        self.reason_mode = reasons
        self.grid = grid
        self.base_values = base_values
        self._varied = set(grid.keys)
        self._axis_pos = {a.key: i for i, a in enumerate(grid.axes)}
        self.deps: dict[str, tuple[str, ...]] = {}
        self._sub_ok: dict[str, np.ndarray] = {}
        self._messages: dict[str, dict[tuple, str]] = {}
        self.scalar_evaluations = 0
        for r in RULES:
            problems, seen = traced_call(r, base_values)
            self.deps[r.__name__] = self._order(seen & self._varied)
            self._messages[r.__name__] = {}
        for r in RULES:
            name = r.__name__
            if self.deps[name] and name not in VECTORISED_RULES:
                self._sub_ok[name] = self._evaluate_sub_grid(r, progress)

    @property
    def rules(self) -> list[str]:
        return [r.__name__ for r in RULES]

    def _order(self, keys) -> tuple[str, ...]:
        return tuple(sorted(keys, key=self._axis_pos.__getitem__))

    def _evaluate_sub_grid(self, rule: Callable, progress) -> np.ndarray:
        """The rule on every combination of its dependency axes (others at the base values)."""
        name = rule.__name__
        while True:
            deps = self.deps[name]
            axes = [self.grid.axis(k) for k in deps]
            ok = np.ones(tuple(len(a) for a in axes), dtype=bool)
            widened = False
            combos = itertools.product(*(range(len(a)) for a in axes))
            for idx in combos:
                if not all(a.in_range[i] for a, i in zip(axes, idx)):
                    continue  # the row is invalid by its range; the loader would not run the rules
                row = {a.key: a.python_value(i) for a, i in zip(axes, idx)}
                problems, seen = traced_call(rule, with_row(self.base_values, row))
                self.scalar_evaluations += 1
                extra = (seen & self._varied) - set(deps)
                if extra:
                    self.deps[name] = self._order(set(deps) | extra)
                    widened = True
                    break
                ok[idx] = not problems
            if progress:
                progress(name, ok.size)
            if not widened:
                return ok

    def rule_ok(self, name: str, idx: tuple[np.ndarray, ...], g: Callable) -> np.ndarray | bool:
        """Where rule ``name`` passes for a chunk (``idx``: per-axis value indices; ``g``: key -> values)."""
        if not self.deps[name]:
            return True
        if name in VECTORISED_RULES:
            with np.errstate(all="ignore"):
                return np.asarray(VECTORISED_RULES[name](g), dtype=bool)
        sub = tuple(idx[self._axis_pos[k]] for k in self.deps[name])
        return self._sub_ok[name][sub]

    def masks(self, idx: tuple[np.ndarray, ...], g: Callable, n: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """``(in_range, {rule name: passes})`` for a chunk of ``n`` rows."""
        in_range = np.ones(n, dtype=bool)
        for a, i in zip(self.grid.axes, idx):
            in_range &= a.in_range[i]
        rules = {}
        for name in self.rules:
            ok = self.rule_ok(name, idx, g)
            if ok is not True:
                rules[name] = np.broadcast_to(ok, (n,))
        return in_range, rules

    def _range_reason(self, axis_index: int, value_index: int) -> str:
        a = self.grid.axes[axis_index]
        v = a.python_value(value_index)
        rule = "out of range" if math.isfinite(float(v)) else "must be finite"
        return str(Problem(a.key, v, rule, a.field.range_text()))

    def _rule_messages(self, name: str, rule: Callable, idx: tuple[np.ndarray, ...], rows: np.ndarray) -> np.ndarray:
        """The problems of rule ``name`` for ``rows`` (all failing it), computed once per combination of its deps."""
        while True:
            deps = self.deps[name]
            pos = [self._axis_pos[k] for k in deps]
            sub = tuple(idx[p][rows] for p in pos)
            code = np.ravel_multi_index(sub, tuple(len(self.grid.axes[p]) for p in pos)) if deps else np.zeros(len(rows), np.int64)
            uniq, first, inverse = np.unique(code, return_index=True, return_inverse=True)
            cache = self._messages[name]
            texts = np.empty(len(uniq), dtype=object)
            widened = False
            for j, (u, f) in enumerate(zip(uniq.tolist(), first.tolist())):
                text = cache.get(u)
                if text is None:
                    values = {k: self.grid.axes[p].python_value(int(idx[p][rows[f]])) for k, p in zip(deps, pos)}
                    problems, seen = traced_call(rule, with_row(self.base_values, values))
                    self.scalar_evaluations += 1
                    if (seen & self._varied) - set(deps):
                        self.deps[name] = self._order(set(deps) | (seen & self._varied))
                        self._messages[name] = {}
                        widened = True
                        break
                    if not problems:
                        raise RuntimeError(f"sweep validity: rule {name} passes on {values} but its mask says it "
                                           "fails (the vectorised twin has drifted from the rule)")
                    text = cache[u] = REASON_SEPARATOR.join(str(p) for p in problems)
                texts[j] = text
            if not widened:
                return texts[inverse]

    def reasons(self, idx: tuple[np.ndarray, ...], in_range: np.ndarray, rule_ok: dict[str, np.ndarray],
                rows: np.ndarray) -> np.ndarray:
        """The reason (an object array of str) for each of ``rows`` (chunk positions of invalid rows)."""
        out = np.empty(len(rows), dtype=object)
        out[:] = ""
        if not len(rows):
            return out
        by_name = {r.__name__: r for r in RULES}
        out_of_range = ~in_range[rows]
        for ai, a in enumerate(self.grid.axes):
            bad = rows[out_of_range & ~a.in_range[idx[ai][rows]]]
            if not len(bad):
                continue
            uniq, inverse = np.unique(idx[ai][bad], return_inverse=True)
            texts = np.array([self._range_reason(ai, int(u)) for u in uniq], dtype=object)
            pos = np.searchsorted(rows, bad)
            out[pos] = _join(out[pos], texts[inverse])
        ruled = rows[~out_of_range]
        for name in self.rules:
            if name not in rule_ok:
                continue
            failing = ruled[~rule_ok[name][ruled]]
            if not len(failing):
                continue
            pos = np.searchsorted(rows, failing)
            if self.reason_mode == "rules":
                texts = np.full(len(failing), f"breaks rule {name}", dtype=object)
            else:
                texts = self._rule_messages(name, by_name[name], idx, failing)
            out[pos] = _join(out[pos], texts)
        return out

    def sample_check(self, idx: tuple[np.ndarray, ...], rule_ok: Mapping[str, np.ndarray], valid: np.ndarray,
                     rng: np.random.Generator) -> None:
        """Check a sample of a chunk's rows against the rules themselves; raise on any disagreement.

        Per row: its validity against ``check_rules``, and each vectorised twin's mask against
        its rule (a twin that drifted would otherwise only show in the reasons).
        """
        from vinedesign.design.rules import check_rules

        by_name = {r.__name__: r for r in RULES}
        n = len(valid)
        for r in rng.choice(n, size=min(n, SAMPLE_ROWS_PER_CHUNK), replace=False).tolist():
            values = {a.key: a.python_value(int(idx[ai][r])) for ai, a in enumerate(self.grid.axes)}
            if not all(a.in_range[idx[ai][r]] for ai, a in enumerate(self.grid.axes)):
                if valid[r]:
                    raise RuntimeError(f"sweep validity: row {values} has a value out of range but is marked valid")
                continue
            row_values = with_row(self.base_values, values)
            for name, ok in rule_ok.items():
                if name in VECTORISED_RULES and bool(ok[r]) != (not by_name[name](row_values)):
                    raise RuntimeError(f"sweep validity: the vectorised twin of rule {name} disagrees with the rule "
                                       f"on {values}")
            if bool(valid[r]) != (not check_rules(row_values)):
                raise RuntimeError(f"sweep validity: row {values} is {'valid' if valid[r] else 'invalid'} by the "
                                   "sweep's masks but not by check_rules")


def _join(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Element-wise ``a | b`` of two object arrays of str, skipping empty ``a``."""
    empty = a == ""
    out = np.where(empty, b, a + REASON_SEPARATOR + b)
    return out.astype(object)
