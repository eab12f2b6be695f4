"""The one turn model: the planar angle of every wrinkle of a left/right sequence.

Every part of vinedesign that needs the angle of a wrinkle reads it here: the prediction, the
calibration (which fits its parameters), the planner, the simulation, ``config`` (which writes
it into controller.json) and the replay of a board's log. Sides are always the words
``"left"`` and ``"right"`` (:data:`SIDES`); :func:`parse_side` turns what a person writes
(``L``, ``R``, ``left``, ``Right``) into them at the edges of the tool (CSV files, options).

Source: the paper's "Experiments". A single turn measured 21.5 +/- 1.5 deg; ten consecutive
same-side turns started at 20 to 23 deg and decreased systematically, failing beyond about ten
(material shifting); alternating left and right turns held 21 +/- 2 deg over ten turns ("the
alternating helps neutralize the cumulative shifting effects").

vinedesign's model of wrinkle k (0-based) of a sequence, in degrees on the table:

    angle_k = max(0, nominal x factor - streak_decrement x streak_k) + e_k,   e_k ~ N(0, spread^2)

* ``nominal`` is the planar turn angle the geometry predicts (:mod:`vinedesign.model.turn`);
* ``factor`` (dimensionless) absorbs what the geometry misses (fold shape, tape stretch);
* ``streak_k`` counts the wrinkles immediately before wrinkle k on the same side (R R R -> 0, 1,
  2; R L R L -> 0, 0, 0, 0): the shift builds up along a same-side streak and an opposite turn
  undoes it; a plan that continues an earlier program starts from that program's streak;
* ``spread`` is the turn-to-turn standard deviation; the paper's "+/-" is read as one standard
  deviation (it does not say).

The three parameters come from calibration (:mod:`vinedesign.model.calibration`). Without one,
vinedesign uses factor 1, streak decrement 0 (the paper reports the decrease but not its rate)
and spread 1.5 deg (the paper's single-turn figure), and says the model is uncalibrated.

A left wrinkle turns the heading counter-clockwise (seen from above): :data:`SIDE_SIGN`.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, replace
from typing import Iterable, Sequence

import numpy as np

LEFT = "left"
RIGHT = "right"
#: The two wrinkle sides, the only spelling used inside the tool and in every file it writes.
SIDES = (LEFT, RIGHT)
#: Sign of a side's turn on the heading (counter-clockwise positive).
SIDE_SIGN = {LEFT: 1.0, RIGHT: -1.0}
#: Turn-to-turn spread used without a calibration (deg): the paper's single-turn 21.5 +/- 1.5 deg.
UNCALIBRATED_SPREAD_DEG = 1.5
#: Consecutive same-side turns the paper's prototype made before failing ("beyond ten ... failure").
MAX_SAME_SIDE_TURNS = 10

_SIDE_WORDS = {"l": LEFT, "left": LEFT, "r": RIGHT, "right": RIGHT}


def parse_side(text) -> str | None:
    """``"left"`` or ``"right"`` for a side written L, R, left or right (any case); None otherwise."""
    return _SIDE_WORDS.get(str(text).strip().lower())


def same_side_streaks(sides: Iterable[str], initial_streak: tuple[str | None, int] = (None, 0)) -> np.ndarray:
    """For each wrinkle, how many wrinkles immediately before it were on the same side.

    ``["right", "right", "left", "left", "left"]`` gives ``[0, 1, 0, 1, 2]``. ``initial_streak``
    ``(side, n)`` says the tube already ends in ``n`` wrinkles on ``side`` (replanning, or a
    program that continues another). Sides may be written in any spelling :func:`parse_side` takes.
    """
    parsed = []
    for s in sides:
        side = parse_side(s)
        if side is None:
            raise ValueError(f"unknown side {s!r}: use left or right (or L, R)")
        parsed.append(side)
    return np.asarray(streaks(parsed, initial_streak), dtype=float)


def streaks(labels: Iterable, initial: tuple = (None, 0)) -> list[int]:
    """For each item, how many items immediately before it had the same label: a side of the planar
    robot (:func:`same_side_streaks`) or a tape of the 3D one (:func:`vinedesign.model.bend3d.same_tape_streaks`).
    ``initial`` ``(label, n)``: the sequence continues a run of ``n`` items labelled ``label``."""
    prev, run = initial
    out = []
    for label in labels:
        if label == prev:
            out.append(run)
            run += 1
        else:
            out.append(0)
            prev, run = label, 1
    return out


def expected_turn_angle_deg(nominal_deg, factor, streak_decrement_deg, streak):
    """Mean planar angle of a turn (deg): ``max(0, nominal x factor - streak_decrement x streak)``. Broadcasts."""
    return np.maximum(0.0, np.asarray(nominal_deg, float) * np.asarray(factor, float)
                      - np.asarray(streak_decrement_deg, float) * np.asarray(streak, float))


@dataclass(frozen=True)
class TurnModel:
    """The angle of each wrinkle (deg) of a design, calibrated or not.

    ``nominal_deg`` comes from the design's geometry; the other parameters from a calibration
    (``calibrated`` says whether one was used, ``*_std`` are its standard errors).
    ``design_hash`` names the design the nominal angle was computed for.
    """

    nominal_deg: float
    factor: float = 1.0
    streak_decrement_deg: float = 0.0
    spread_deg: float = UNCALIBRATED_SPREAD_DEG
    calibrated: bool = False
    max_same_side_turns: int = MAX_SAME_SIDE_TURNS
    design_hash: str | None = None
    factor_std: float | None = None
    streak_decrement_std_deg: float | None = None
    spread_std_deg: float | None = None

    @property
    def base_deg(self) -> float:
        """Mean angle of a wrinkle with no same-side predecessor (deg)."""
        return self.nominal_deg * self.factor

    def angle_deg(self, streak: int | float = 0) -> float:
        """Mean angle of a wrinkle preceded by ``streak`` same-side wrinkles (deg)."""
        return max(0.0, self.base_deg - self.streak_decrement_deg * streak)

    def angles_deg(self, sides: Sequence[str], initial_streak: tuple[str | None, int] = (None, 0)) -> np.ndarray:
        """Mean (unsigned) angle of each wrinkle of ``sides`` (deg)."""
        streak = same_side_streaks(sides, initial_streak)
        return expected_turn_angle_deg(self.nominal_deg, self.factor, self.streak_decrement_deg, streak)

    def sample_angles_deg(self, sides: Sequence[str], rng: np.random.Generator,
                          initial_streak: tuple[str | None, int] = (None, 0)) -> np.ndarray:
        """One random draw of the (unsigned) angles: the mean angles plus N(0, spread_deg^2)."""
        base = self.angles_deg(sides, initial_streak)
        if self.spread_deg <= 0.0:
            return base
        return base + rng.normal(0.0, self.spread_deg, size=base.shape)

    def with_spread(self, spread_deg: float) -> "TurnModel":
        return replace(self, spread_deg=float(spread_deg))

    def as_dict(self) -> dict:
        """The model as plain JSON values (what plan.json and controller.json carry), with its id."""
        out = {k: v for k, v in asdict(self).items() if v is not None}
        out["id"] = self.id
        return out

    @classmethod
    def from_dict(cls, d: dict) -> "TurnModel":
        """The model written by :meth:`as_dict` (``id`` is recomputed, and must agree if given)."""
        names = {f for f in cls.__dataclass_fields__}
        model = cls(**{k: v for k, v in d.items() if k in names})
        if "id" in d and d["id"] != model.id:
            raise ValueError(f"turn model id {d['id']!r} does not match its parameters (id {model.id!r})")
        return model

    @property
    def id(self) -> str:
        """A 12-hex-digit id of the parameters that set an angle (nominal, factor, streak decrement, spread).

        Two models with the same id give the same angles; plan.json, controller.json and
        program.json carry it so that a plan made for one model is not run with another.
        """
        key = [round(float(x), 9) + 0.0 for x in (self.nominal_deg, self.factor, self.streak_decrement_deg,
                                                    self.spread_deg)]
        return hashlib.sha256(json.dumps(key).encode()).hexdigest()[:12]

    def describe(self) -> str:
        """One line for people: the angle, its spread and where it came from."""
        src = "calibrated" if self.calibrated else "uncalibrated (factor 1, no streak loss)"
        return (f"{self.base_deg:.2f} deg per wrinkle (nominal {self.nominal_deg:.2f} x factor {self.factor:.4g}, "
                f"streak loss {self.streak_decrement_deg:.3g} deg, spread {self.spread_deg:.3g} deg; {src})")


def differences(a: TurnModel, b: TurnModel) -> list[str]:
    """What differs between two turn models, in words (empty when their ids agree)."""
    if a.id == b.id:
        return []
    out = []
    for name in ("nominal_deg", "factor", "streak_decrement_deg", "spread_deg"):
        x, y = getattr(a, name), getattr(b, name)
        if not math.isclose(x, y, rel_tol=1e-9, abs_tol=1e-9):
            out.append(f"{name} {x:.6g} vs {y:.6g}")
    return out


def sequence_turn_angles_deg(sides, turn_model: "TurnModel | dict", rng: np.random.Generator | None = None):
    """Angles (deg) of the turns of one side sequence: the mean angles, or with ``rng`` one random
    draw including the spread. ``turn_model`` is a :class:`TurnModel` or its :meth:`~TurnModel.as_dict`."""
    model = turn_model if isinstance(turn_model, TurnModel) else TurnModel.from_dict(turn_model)
    return model.angles_deg(sides) if rng is None else model.sample_angles_deg(sides, rng)
