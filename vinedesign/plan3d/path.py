"""3D poses, the planning query and the planned body.

Positions in mm; yaw in degrees counter-clockwise from +x in the table plane (as the planar
planner's heading), pitch up positive, roll about the heading (right-hand rule, 0: the device's
left horizontal). A body with n wrinkles has n + 1 straight segments; segment k runs along the
frame after wrinkle k (:func:`vinedesign.model.bend3d.frames_along`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vinedesign.errors import InputError
from vinedesign.inputs import number
from vinedesign.model import bend3d
from vinedesign.plan3d.device import Device3D

#: Zero-length growth is left out of programs below this (mm), as in the planar planner.
EPS_MM = 1e-6
#: Default wrinkle limit of the 3D planners (4 tapes: 5461 tape sequences).
DEFAULT_MAX_TURNS_3D = 6
#: Largest wrinkle limit accepted: the enumeration grows as (number of tapes)^n.
MAX_SEQUENCES = 200_000


def _finite(name: str, v) -> float:
    return number(name, v)


@dataclass(frozen=True)
class Pose3D:
    """Tip pose in 3D: position (mm) and heading as yaw/pitch, with the device's roll (deg)."""

    x_mm: float
    y_mm: float
    z_mm: float
    yaw_deg: float
    pitch_deg: float = 0.0
    roll_deg: float = 0.0

    @property
    def xyz(self) -> np.ndarray:
        return np.array([self.x_mm, self.y_mm, self.z_mm], dtype=float)

    def frame(self) -> np.ndarray:
        return bend3d.frame_from_pose(self.yaw_deg, self.pitch_deg, self.roll_deg)

    def as_json(self) -> dict:
        return {"x_mm": self.x_mm, "y_mm": self.y_mm, "z_mm": self.z_mm, "yaw_deg": self.yaw_deg,
                "pitch_deg": self.pitch_deg, "roll_deg": self.roll_deg}


def heading_of(yaw_deg: float, pitch_deg: float) -> np.ndarray:
    return bend3d.frame_from_pose(yaw_deg, pitch_deg)[:, 0]


@dataclass(frozen=True)
class Problem3D:
    """One 3D query. ``goal_heading`` is ``(yaw_deg, pitch_deg)`` or None; the final heading must be
    within ``heading_tolerance_deg`` (angle between the two directions; default the bend angle).
    ``first_mm``/``last_mm`` bound the growth before the first and after the last wrinkle;
    ``initial_streak = (tape, count)`` the wrinkles just made before (replanning)."""

    start: Pose3D
    goal_xyz: tuple[float, float, float]
    device: Device3D
    goal_heading: tuple[float, float] | None = None
    heading_tolerance_deg: float | None = None
    goal_tolerance_mm: float = 1.0
    max_turns: int = DEFAULT_MAX_TURNS_3D
    first_mm: float = 0.0
    last_mm: float = 0.0
    margin_mm: float = 0.0
    turn_weight_mm: float = 0.0
    initial_streak: tuple[str | None, int] = (None, 0)

    @property
    def heading_tol_deg(self) -> float:
        return self.device.bend_deg(0) if self.heading_tolerance_deg is None else float(self.heading_tolerance_deg)

    def validate(self) -> "Problem3D":
        for name, v in zip(("start.x_mm", "start.y_mm", "start.z_mm", "start.yaw_deg", "start.pitch_deg",
                            "start.roll_deg"), (self.start.x_mm, self.start.y_mm, self.start.z_mm,
                                                self.start.yaw_deg, self.start.pitch_deg, self.start.roll_deg)):
            _finite(name, v)
        if abs(self.start.pitch_deg) >= 90.0:
            raise InputError(f"start.pitch_deg = {self.start.pitch_deg!r}: yaw is undefined at a vertical heading; "
                             f"valid: -90 < pitch < 90")
        for name, v in zip(("goal.x_mm", "goal.y_mm", "goal.z_mm"), self.goal_xyz):
            _finite(name, v)
        if self.goal_heading is not None:
            _finite("goal.yaw_deg", self.goal_heading[0])
            if not -90.0 <= _finite("goal.pitch_deg", self.goal_heading[1]) <= 90.0:
                raise InputError(f"goal.pitch_deg = {self.goal_heading[1]!r}: out of range; valid: -90..90 deg")
        if not 0.0 <= self.heading_tol_deg <= 180.0:
            raise InputError(f"heading_tolerance_deg = {self.heading_tolerance_deg!r}: out of range; valid: 0..180 deg")
        if _finite("goal_tolerance_mm", self.goal_tolerance_mm) <= 0:
            raise InputError(f"goal_tolerance_mm = {self.goal_tolerance_mm!r}: must be positive; valid: > 0 mm")
        for name, v in (("first_mm", self.first_mm), ("last_mm", self.last_mm), ("margin_mm", self.margin_mm),
                        ("turn_weight_mm", self.turn_weight_mm)):
            if _finite(name, v) < 0:
                raise InputError(f"{name} = {v!r}: must not be negative; valid: >= 0 mm")
        k = len(self.device.tapes)
        if not isinstance(self.max_turns, int) or isinstance(self.max_turns, bool) or self.max_turns < 0:
            raise InputError(f"max_turns = {self.max_turns!r}: must be a whole number of wrinkles; valid: an integer >= 0")
        # the largest count the exact planner enumerates, found before any count is formed: k**n
        # for a huge n (--max-turns 100000) is a number of 30,000 digits and takes a minute
        most = max(n for n in range(64) if sum(k ** j for j in range(n + 1)) <= MAX_SEQUENCES)
        if self.max_turns > most:
            count = sum(k ** n for n in range(self.max_turns + 1)) if self.max_turns <= 64 else None
            size = f"{count:,} tape sequences" if count is not None else f"more than {k}^{self.max_turns} tape sequences"
            raise InputError(f"max_turns = {self.max_turns:,}: {size} for {k} tapes, more than the "
                             f"{MAX_SEQUENCES:,} the exact planner enumerates; valid: 0..{most} for {k} tapes")
        side, count0 = self.initial_streak
        if side not in (None, *self.device.names) or not isinstance(count0, int) or count0 < 0:
            raise InputError(f"initial_streak = {self.initial_streak!r}: must be (tape, count); valid: (None, 0) or "
                             f"(one of {', '.join(self.device.names)}, n >= 0)")
        self.device.validate()
        return self


@dataclass(frozen=True)
class Path3D:
    """A planned 3D body: the start, the tape of each wrinkle, the bends used (deg) and the n + 1 lengths (mm)."""

    start: Pose3D
    tapes: tuple[str, ...]
    bends_deg: tuple[float, ...]
    lengths_mm: tuple[float, ...]
    psi_deg: tuple[float, ...]
    planner: str = "optimal3d"
    stats: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        if not (len(self.lengths_mm) == len(self.tapes) + 1 == len(self.bends_deg) + 1 == len(self.psi_deg) + 1):
            raise ValueError("a body with n wrinkles needs n tapes, n bends, n tape angles and n + 1 lengths")

    @property
    def turns(self) -> int:
        return len(self.tapes)

    @property
    def length_mm(self) -> float:
        return float(sum(self.lengths_mm))

    def frames(self) -> np.ndarray:
        return bend3d.frames_along(self.start.frame(), self.psi_deg, self.bends_deg)

    def points(self) -> np.ndarray:
        """Centreline vertices (mm): start, each wrinkle, tip; ``(n + 2, 3)``."""
        return bend3d.centreline_mm(self.start.xyz, self.frames(), self.lengths_mm)

    def tip_heading(self) -> np.ndarray:
        return self.frames()[-1][:, 0]

    def steps(self, decimals: int = 3) -> list[dict]:
        """The program: ``grow`` (mm) and ``wrinkle`` (``tape``; the top tapes also as ``side``, so a
        two-tape program reads like a planar one) steps; zero-length growth is left out."""
        out: list[dict] = []
        for i, length in enumerate(self.lengths_mm):
            if length > EPS_MM:
                out.append({"op": "grow", "length_mm": round(float(length), decimals)})
            if i < len(self.tapes):
                step = {"op": "wrinkle", "tape": self.tapes[i]}
                if self.tapes[i] in ("left", "right"):
                    step["side"] = self.tapes[i]
                out.append(step)
        return out
