"""The planning query: start pose, goal, turn model, spacing, body width, limits and cost weights.

Validation follows the project rule: a bad value raises :class:`~vinedesign.errors.InputError`
naming the field, the value, the rule and what would be valid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from vinedesign.inputs import number, refusal
from vinedesign.plan.geometry import (
    DEFAULT_BODY_WIDTH_MM,
    DEFAULT_MAX_TURNS,
    DEFAULT_SPACING_MM,
    LEFT,
    PAPER_PLANAR_ANGLE_DEG,
    RIGHT,
    Pose,
    TurnModel,
)


#: Cost of one wrinkle in mm of tube (docs/planning.md, "Cost"): a wrinkle has to save this much
#: growth to be worth its tape, its cycle and, above all, its heading error.
DEFAULT_TURN_WEIGHT_MM = 500.0
#: Cost of a collision in mm of tube, charged on the collision probability bound (the clearance
#: term): a collision ends the run, and the tube grown so far (up to a table's length) is lost.
DEFAULT_CLEARANCE_WEIGHT_MM = 4000.0
#: Probability with which the body must keep its radius from every obstacle under the turn spread.
DEFAULT_CLEAR_PROBABILITY = 0.95
#: Search time budget (ms) after which the best body found so far is returned with its gap. A
#: wall-clock budget depends on the machine's load: at 30 ms (the first choice, which met the
#: 50 ms p95 aim on clutter50) a loaded 2-core machine made 3 expansions and returned no plan for
#: most cluttered queries; 2 s still bounds every query and solves them (benchmarks/bench_plan.py
#: reports both budgets).
DEFAULT_MAX_MS = 2000.0
#: How the chance constraint reads the turn spread (docs/planning.md, "Closed-loop chance
#: constraint"): ``closed_loop`` (the tip is measured after every wrinkle and the rest replanned:
#: a segment carries the error of the wrinkle at its start and the measurement's) or
#: ``open_loop`` (the whole body executed blind: every segment carries all wrinkles before it).
RISK_MODELS = ("closed_loop", "open_loop")
#: Default tip-measurement error of the closed loop: position std (mm, isotropic) and heading std
#: (deg). Assumed figures for a camera tracking a marker on the tip (issue 19 aims at <= 2 mm and
#: <= 0.5 deg median tracking error); a tracker's own figures should replace them.
DEFAULT_MEASUREMENT_STD_MM = 2.0
DEFAULT_MEASUREMENT_STD_DEG = 0.5
#: At most this many distinct nominal angles (the word table grows with their cube).
MAX_ANGLE_OPTIONS = 4
#: At most this many free-space words per table (about 300 bytes each at 24 wrinkles).
MAX_WORDS = 300_000


def word_count(max_turns: int, n_options: int) -> int:
    """Number of free-space words ``sigma^a (-sigma)^b sigma^c`` with ``a + b + c <= N`` and one of
    ``k`` nominal angles per chain (closed form of :func:`vinedesign.plan.freespace._words`)."""
    n, k = int(max_turns), int(n_options)
    one = n                                   # a >= 1, b = c = 0
    two = n * (n - 1) // 2                    # a, b >= 1, a + b <= n
    three = n * (n - 1) * (n - 2) // 6        # a, b, c >= 1, a + b + c <= n
    return 1 + 2 * (one * k + two * k * k + three * k ** 3)


_bad = refusal  # the one grammar of a refused value (vinedesign.inputs)


def _finite(field_name: str, value, valid: str = "a finite number") -> float:
    return number(field_name, value, valid=valid)


@dataclass(frozen=True)
class PlanProblem:
    """One planning query. Lengths in mm, angles in degrees (CCW from +x).

    * ``turn_model`` gives each wrinkle's deterministic angle; ``angle_options_deg`` lists
      alternative nominal angles for designs that can vary their fold (each scaled by the model's
      factor and streak decrement), empty for a single fixed angle.
    * ``spacing_mm`` is the minimum straight growth between consecutive wrinkles; ``first_mm``
      and ``last_mm`` bound the growth before the first and after the last wrinkle.
    * ``goal_heading_tolerance_deg`` defaults to half the base angle, so every goal heading is
      reachable with enough turns.
    * The cost of a body (docs/planning.md, "Cost") is its length, plus ``turn_weight_mm`` per
      wrinkle and ``streak_weight_mm`` per preceding same-side wrinkle, plus the clearance term
      ``clearance_weight_mm`` times the bound on its collision probability under the turn spread.
    * ``clear_probability``: the body must miss every obstacle with at least this probability
      under the turn model's ``spread_deg`` (:mod:`vinedesign.plan.robust`); 0 turns it off.
      ``margin_mm`` is extra clearance beyond the body radius.
    * The goal is a region: the tip must end within ``goal_tolerance_mm`` of ``goal_xy`` (a disc)
      and, with a goal heading, within the heading tolerance; the planners return the cheapest
      body ending inside it (docs/planning.md, "Goal region").
    * ``single_mm`` bounds the only segment of a body without wrinkles (0 from a fresh start: a
      straight grow needs no wrinkle cycle; when replanning right after a wrinkle, the cycle's
      last advance net of what was grown since).
    * ``risk_model``: ``closed_loop`` (default) or ``open_loop``, the reading of the chance
      constraint (:mod:`vinedesign.plan.robust`); ``measurement_std_mm`` / ``measurement_std_deg``
      are the tip measurement's errors the closed loop replans from.
    * ``max_ms``: search time budget (ms) after which the best body so far is returned with its
      optimality gap; ``None`` for no budget (the search still stops at its hard limits).
    """

    start: Pose
    goal_xy: tuple[float, float]
    goal_heading_deg: float | None = None
    goal_tolerance_mm: float = 1.0
    goal_heading_tolerance_deg: float | None = None
    # the library default: the paper's angle, no spread (the commands give the design's turn model)
    turn_model: TurnModel = field(default_factory=lambda: TurnModel(PAPER_PLANAR_ANGLE_DEG, spread_deg=0.0))
    angle_options_deg: tuple[float, ...] = ()
    spacing_mm: float = DEFAULT_SPACING_MM
    body_width_mm: float = DEFAULT_BODY_WIDTH_MM
    max_turns: int | None = None
    first_mm: float = 0.0
    last_mm: float = 0.0
    single_mm: float = 0.0
    initial_streak: tuple[str | None, int] = (None, 0)
    turn_weight_mm: float = DEFAULT_TURN_WEIGHT_MM
    streak_weight_mm: float = 0.0
    margin_mm: float = 0.0
    clearance_weight_mm: float = DEFAULT_CLEARANCE_WEIGHT_MM
    clear_probability: float = DEFAULT_CLEAR_PROBABILITY
    max_ms: float | None = DEFAULT_MAX_MS
    risk_model: str = "closed_loop"
    measurement_std_mm: float = DEFAULT_MEASUREMENT_STD_MM
    measurement_std_deg: float = DEFAULT_MEASUREMENT_STD_DEG

    @property
    def closed_loop(self) -> bool:
        return self.risk_model == "closed_loop"

    def risk_options(self, risk_model: str | None = None) -> dict:
        """Keyword arguments of :func:`vinedesign.plan.robust.path_segment_risks` for this query's
        risk model (or the one named)."""
        model = self.risk_model if risk_model is None else risk_model
        return {"closed_loop": model == "closed_loop", "measurement_std_mm": float(self.measurement_std_mm),
                "measurement_std_rad": math.radians(self.measurement_std_deg)}

    @property
    def body_radius_mm(self) -> float:
        return 0.5 * self.body_width_mm

    @property
    def nominal_angles_deg(self) -> tuple[float, ...]:
        """Distinct nominal angles available at each wrinkle (the model's nominal first; options
        equal to within 1e-9 deg are merged)."""
        opts = [float(self.turn_model.nominal_deg)]
        for a in self.angle_options_deg:
            if all(abs(float(a) - b) > 1e-9 for b in opts):
                opts.append(float(a))
        return tuple(opts)

    @property
    def spread_rad(self) -> float:
        """Turn-to-turn standard deviation of the wrinkle angle, in radians."""
        return math.radians(self.turn_model.spread_deg)

    @property
    def risk_budget(self) -> float:
        """Largest allowed bound on the collision probability (1 - ``clear_probability``)."""
        return 1.0 - self.clear_probability

    @property
    def heading_tolerance_deg(self) -> float:
        if self.goal_heading_tolerance_deg is not None:
            return self.goal_heading_tolerance_deg
        return 0.5 * self.turn_model.base_deg + 1e-9

    @property
    def turn_cap(self) -> int:
        return DEFAULT_MAX_TURNS if self.max_turns is None else self.max_turns

    def with_start(self, start: Pose, *, first_mm: float | None = None, initial_streak=None,
                   max_turns: int | None = None, single_mm: float | None = None) -> "PlanProblem":
        """The same query from another start (used for replanning after a wrinkle)."""
        return replace(self, start=start,
                       first_mm=self.first_mm if first_mm is None else first_mm,
                       single_mm=self.single_mm if single_mm is None else single_mm,
                       initial_streak=self.initial_streak if initial_streak is None else initial_streak,
                       max_turns=self.max_turns if max_turns is None else max_turns)

    def validate(self) -> "PlanProblem":
        """Raise :class:`InputError` for the first rule this query breaks; return self."""
        for name, v in (("start.x_mm", self.start.x_mm), ("start.y_mm", self.start.y_mm),
                        ("start.heading_deg", self.start.heading_deg),
                        ("goal.x_mm", self.goal_xy[0]), ("goal.y_mm", self.goal_xy[1])):
            _finite(name, v)
        if self.goal_heading_deg is not None:
            _finite("goal.heading_deg", self.goal_heading_deg)
        tm = self.turn_model
        base = _finite("turn_model.nominal_deg * factor", tm.base_deg)
        if not 0.0 < base < 90.0:
            raise _bad("alpha_deg", base, "the planar turn angle must be positive and below 90 deg",
                       "0 < alpha < 90 (the paper's is 21.44)")
        for a in self.angle_options_deg:
            av = _finite("angle_options_deg", a)
            if not 0.0 < av * tm.factor < 90.0:
                raise _bad("angle_options_deg", a, "each available angle must be in (0, 90) deg", "e.g. 15,21.44,28")
        if _finite("turn_model.streak_decrement_deg", tm.streak_decrement_deg) < 0:
            raise _bad("streak_decrement_deg", tm.streak_decrement_deg, "must not be negative", ">= 0")
        if _finite("turn_model.spread_deg", tm.spread_deg) < 0:
            raise _bad("spread_deg", tm.spread_deg, "must not be negative", ">= 0")
        if _finite("spacing_mm", self.spacing_mm) <= 0:
            raise _bad("spacing_mm", self.spacing_mm, "wrinkles need positive straight growth between them", "> 0 mm")
        if _finite("body_width_mm", self.body_width_mm) <= 0:
            raise _bad("body_width_mm", self.body_width_mm, "must be positive", "> 0 mm (paper: 66.8)")
        if self.risk_model not in RISK_MODELS:
            raise _bad("risk_model", self.risk_model, "unknown risk model", ", ".join(RISK_MODELS))
        for name, v in (("first_mm", self.first_mm), ("last_mm", self.last_mm), ("margin_mm", self.margin_mm),
                        ("single_mm", self.single_mm), ("measurement_std_mm", self.measurement_std_mm),
                        ("measurement_std_deg", self.measurement_std_deg),
                        ("turn_weight_mm", self.turn_weight_mm), ("streak_weight_mm", self.streak_weight_mm),
                        ("clearance_weight_mm", self.clearance_weight_mm)):
            if _finite(name, v) < 0:
                raise _bad(name, v, "must not be negative", ">= 0")
        if not 0.0 <= _finite("clear_probability", self.clear_probability) < 1.0:
            raise _bad("clear_probability", self.clear_probability, "must be a probability below 1",
                       "0 <= p < 1 (default 0.95; 0 turns the chance constraint off)")
        if self.max_ms is not None and not _finite("max_ms", self.max_ms) > 0.0:
            raise _bad("max_ms", self.max_ms, "the search budget must be positive", "> 0 ms, or None for no budget")
        n_opts = len(self.nominal_angles_deg)
        if n_opts > MAX_ANGLE_OPTIONS:
            raise _bad("angle_options_deg", self.angle_options_deg,
                       f"{n_opts} distinct angles (with the nominal {self.turn_model.nominal_deg:g}); the planner's "
                       f"word table grows with the cube of their number",
                       f"at most {MAX_ANGLE_OPTIONS} distinct angles including the nominal")
        if _finite("goal_tolerance_mm", self.goal_tolerance_mm) <= 0:
            raise _bad("goal_tolerance_mm", self.goal_tolerance_mm, "must be positive", "> 0 mm")
        if self.goal_heading_tolerance_deg is not None:
            t = _finite("goal_heading_tolerance_deg", self.goal_heading_tolerance_deg)
            if not 0.0 <= t <= 180.0:
                raise _bad("goal_heading_tolerance_deg", t, "must be an angle between 0 and 180", "0..180 deg")
        if self.max_turns is not None:
            if not isinstance(self.max_turns, int) or isinstance(self.max_turns, bool) or self.max_turns < 0:
                raise _bad("max_turns", self.max_turns, "must be a whole number of wrinkles", "an integer >= 0")
            if self.max_turns > 60:
                raise _bad("max_turns", self.max_turns, "planning is limited to 60 wrinkles", "0..60")
        words = word_count(self.turn_cap, len(self.nominal_angles_deg))
        if words > MAX_WORDS:
            raise _bad("max_turns", self.turn_cap,
                       f"{self.turn_cap} wrinkles with {len(self.nominal_angles_deg)} angles make {words} words, "
                       f"more than the planner's limit of {MAX_WORDS} (memory and time)",
                       "fewer wrinkles (--max-turns) or fewer angles (--angles)")
        side, count = self.initial_streak
        if side not in (None, LEFT, RIGHT) or not isinstance(count, int) or count < 0:
            raise _bad("initial_streak", self.initial_streak, "must be (side, count)", "(None, 0), ('left', n) or ('right', n)")
        return self
