"""The angle of each turn in a sequence of left and right wrinkles: nominal, degradation, spread.

Source: the paper's "Experiments". A single turn measured 21.5 +/- 1.5 deg; ten consecutive
same-side turns started at 20 to 23 deg and decreased systematically, failing beyond about
ten (material shifting: the tape drifts off its line and the nip starts to leak); alternating
left and right turns held 21 +/- 2 deg over ten turns ("the alternating helps neutralize the
cumulative shifting effects").

vinedesign's model of turn k (0-based) of a sequence, in degrees on the table:

    angle_k = nominal x factor - streak_decrement x streak_k + e_k,   e_k ~ N(0, spread^2)

* ``nominal`` is the planar turn angle the geometry predicts (:mod:`vinedesign.model.turn`);
* ``factor`` (dimensionless) absorbs what the geometry misses (fold shape, tape stretch);
* ``streak_k`` counts the turns immediately before turn k on the same side, so it is 0 for the
  first turn and after every change of side (R R R -> 0, 1, 2; R L R L -> 0, 0, 0, 0): the shift
  builds up along a same-side streak and an opposite turn undoes it;
* ``spread`` is the turn-to-turn standard deviation; the paper's "+/-" is read as one standard
  deviation (it does not say).

All three parameters come from calibration (:mod:`vinedesign.model.calibration`). Without one,
vinedesign uses factor 1, streak decrement 0 (the paper reports the decrease but not its rate)
and spread 1.5 deg (the paper's single-turn figure); the turn model says it is uncalibrated.
"""

from __future__ import annotations

from typing import Iterable, Sequence

import numpy as np

#: Turn-to-turn spread used without a calibration (deg): the paper's single-turn 21.5 +/- 1.5 deg.
UNCALIBRATED_SPREAD_DEG = 1.5
#: Consecutive same-side turns the paper's prototype made before failing ("beyond ten ... failure").
MAX_SAME_SIDE_TURNS = 10

_SIDE_WORDS = {"l": "L", "left": "L", "r": "R", "right": "R"}


def parse_side(text: str) -> str | None:
    """``"L"`` or ``"R"`` for a side written L, R, left or right (any case); None if it is neither."""
    return _SIDE_WORDS.get(str(text).strip().lower())


def same_side_streaks(sides: Sequence[str] | Iterable[str]) -> np.ndarray:
    """For each turn of a sequence, how many turns immediately before it were on the same side.

    ``["R", "R", "L", "L", "L"]`` gives ``[0, 1, 0, 1, 2]``. Sides are ``"L"``/``"R"`` (or any
    spelling :func:`parse_side` accepts).
    """
    out = []
    prev, run = None, 0
    for s in sides:
        side = parse_side(s)
        if side is None:
            raise ValueError(f"unknown side {s!r}: use L, R, left or right")
        run = run + 1 if side == prev else 0
        out.append(run)
        prev = side
    return np.asarray(out, dtype=float)


def expected_turn_angle_deg(nominal_deg, factor, streak_decrement_deg, streak):
    """Mean planar angle of a turn (deg): ``nominal x factor - streak_decrement x streak``. Broadcasts."""
    return np.asarray(nominal_deg, float) * np.asarray(factor, float) - np.asarray(
        streak_decrement_deg, float
    ) * np.asarray(streak, float)


def sequence_turn_angles_deg(sides, turn_model: dict, rng: np.random.Generator | None = None):
    """Angles (deg) of the turns of one side sequence under a turn model.

    ``turn_model`` is the dict :func:`vinedesign.model.predict_design` returns under
    ``"turn_model"`` (``nominal_deg``, ``factor``, ``streak_decrement_deg``, ``spread_deg``).
    Without ``rng`` the expected angles; with one, a random draw including the spread.
    """
    streak = same_side_streaks(sides)
    mean = expected_turn_angle_deg(turn_model["nominal_deg"], turn_model["factor"],
                                   turn_model["streak_decrement_deg"], streak)
    if rng is None:
        return mean
    return mean + rng.normal(0.0, turn_model["spread_deg"], size=mean.shape)
