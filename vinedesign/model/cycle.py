"""The one wrinkle cycle: what each step feeds, and where along the body each wrinkle lands.

The planner plans with it, ``config`` writes it into controller.json, the firmware runs it and
:func:`replay` turns a board's log back into the body it grew. Pure math, lengths in mm.

The cycle (paper, section III-B; one wrinkle):

1. ``compensate``: the compensation arm on the side opposite the wrinkle presses its tape;
2. ``induce``: the support arms lift the fold (and, through the linkage, the bonding arm rises);
3. ``bond``: the arms hold while the bonding arm tapes the fold's foot;
4. ``retract``: every arm back to standby;
5. ``advance``: the rollers feed ``advance_mm`` of tube.

The rollers stand still in steps 1-4, so a wrinkle is made at one fed length ``F`` (the tube fed
through the nip since the start). vinedesign's model of where it lands and how far to advance
(the paper gives neither number):

* **Where the wrinkle lands.** The bonding arm tapes the fold's foot where its pad meets the nip
  plane, ``fold_offset_mm`` upstream of the nip (the pressed bonding arm's tip:
  ``-(bonding pivot y - bonding length x cos(psi_pressed))``). That material reaches the nip, and
  the bend appears in the inflated body, after ``fold_offset_mm`` more feed: a wrinkle made at
  fed length ``F`` bends the body at arc length ``s = F + fold_offset_mm`` from the start.
* **The advance.** Before the next wrinkle can be made on flat material, the whole lifted span
  (from the support-arm pivot, ``-pivot_y`` upstream, to the nip) and the bonded fold (which,
  flattened, reaches up to its length D beyond its foot) must have passed the nip. The advance
  feeds exactly that, ``advance_mm = max(-pivot_y, fold_offset_mm) + D``, so the minimum growth
  between two wrinkles *is* the advance: ``min_spacing_mm = advance_mm``, and a completed cycle
  always leaves the tube ready for the next one.

A plan is a body of straight segments ``L_0, ..., L_n`` between ``n`` bends. To make bend ``k``
land at ``s_k = L_0 + ... + L_{k-1}``, wrinkle ``k`` is made at ``F_k = s_k - fold_offset_mm``;
the program (:func:`program_steps`) is therefore

    grow L_0 - offset, wrinkle, grow L_1 - advance, wrinkle, ..., grow L_n + offset - advance

and feeds exactly ``L_0 + ... + L_n``, the plan's length: the segments need ``L_0 >= offset``
(:attr:`WrinkleCycle.first_mm`), ``L_k >= advance`` between bends (:attr:`min_spacing_mm`) and
``L_n >= advance - offset`` after the last (:attr:`last_mm`). A body with no wrinkle is one grow.

**Stations upstream** (the four-tape end-device's bottom set, ``docs/four-tape-end-device.md``):
a tape whose inducer station stands ``dy`` further upstream runs the same cycle moved ``dy``
upstream: its fold is bonded ``fold_offset + dy`` before the nip and its lifted span and fold
need ``advance + dy`` of feed to pass it (:meth:`WrinkleCycle.fold_offset_of`,
:meth:`WrinkleCycle.advance_of`). With ``off_k`` and ``adv_k`` those of wrinkle ``k``'s tape the
program is ``grow L_0 - off_0, wrinkle, grow L_k - adv_{k-1} - off_k + off_{k-1}, ..., grow
L_n + off_{n-1} - adv_{n-1}``, still feeding exactly the plan's length, and the segments need
``L_0 >= first + dy_0``, ``L_k >= advance + dy_k`` and ``L_n >= advance - offset``
(:meth:`WrinkleCycle.segment_bounds_mm`): a wrinkle on a station upstream costs ``dy`` of tube
before it, none after it. Each completed cycle still leaves the tube ready for any next wrinkle.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Iterable, Sequence

import numpy as np

from vinedesign.contract import board_config
from vinedesign.model import bend3d
from vinedesign.model.turns import SIDE_SIGN, TurnModel, parse_side

#: The cycle's steps, in the order of the paper; the last one feeds tube.
CYCLE_STATES = board_config.CYCLE_STATES  # the firmware's own (vinedesign.contract)
#: Steps shorter than this are not written into a program (a grow of zero after rounding).
MIN_GROW_MM = 1e-6


def advance_mm(support_pivot_y_mm, fold_offset_mm_, fold_length_mm_):
    """Feed of the cycle's advance step (mm): ``max(-pivot_y, fold_offset) + D``. Broadcasts."""
    return np.maximum(-np.asarray(support_pivot_y_mm, float), np.asarray(fold_offset_mm_, float)) + \
        np.asarray(fold_length_mm_, float)


def fold_offset_mm(bonding_pivot_y_mm, bonding_length_mm, bonding_pressed_psi_deg):
    """How far upstream of the nip the fold is bonded (mm): minus the pressed bonding tip's y. Broadcasts."""
    return -(np.asarray(bonding_pivot_y_mm, float)
             - np.asarray(bonding_length_mm, float) * np.cos(np.radians(bonding_pressed_psi_deg)))


@dataclass(frozen=True)
class WrinkleCycle:
    """The wrinkle cycle of one design (mm, ms)."""

    advance_mm: float
    fold_offset_mm: float
    durations_ms: tuple[float, float, float, float]  # compensate, induce, bond, retract
    #: ``(tape, dy_mm)`` for tapes whose inducer station stands ``dy_mm`` further upstream than
    #: the top one (the four-tape end-device's bottom set); a tape not listed has 0.
    station_offsets_mm: tuple[tuple[str, float], ...] = ()

    # -- per tape (a station dy upstream: the top station's cycle moved dy upstream) ----------
    def station_offset_of(self, tape: str | None) -> float:
        """How far upstream of the top station the tape's station stands (mm; 0 for the top tapes)."""
        return float(dict(self.station_offsets_mm).get(tape, 0.0))

    def fold_offset_of(self, tape: str | None) -> float:
        """``fold_offset_mm + dy``: a wrinkle on ``tape`` made at fed length F bends the body at F + this."""
        return self.fold_offset_mm + self.station_offset_of(tape)

    def advance_of(self, tape: str | None) -> float:
        """``advance_mm + dy``: the feed after a wrinkle on ``tape`` that carries its lifted span and
        its fold past the nip (both lie dy further upstream than the top station's)."""
        return self.advance_mm + self.station_offset_of(tape)

    def segment_bounds_mm(self, tapes: Sequence[str | None]) -> list[float]:
        """Least length of each of the ``n + 1`` segments of a body with wrinkles on ``tapes``:
        ``first_mm + dy_0`` before the first bend, ``min_spacing_mm + dy_k`` before bend ``k``
        (the advance of wrinkle ``k - 1`` plus the difference of the two fold offsets) and
        ``last_mm`` after the last (its advance and fold offset grow by the same dy)."""
        if not tapes:
            return [0.0]
        dy = [self.station_offset_of(t) for t in tapes]
        return [self.first_mm + dy[0]] + [self.min_spacing_mm + d for d in dy[1:]] + [self.last_mm]

    @property
    def min_spacing_mm(self) -> float:
        """Least straight growth between two bends (mm): the advance itself."""
        return self.advance_mm

    @property
    def first_mm(self) -> float:
        """Least growth before the first bend (mm): the fold lands ``fold_offset_mm`` ahead of the feed."""
        return self.fold_offset_mm

    @property
    def last_mm(self) -> float:
        """Least growth after the last bend (mm): the advance must not feed past the plan's end."""
        return max(0.0, self.advance_mm - self.fold_offset_mm)

    @property
    def stopped_ms(self) -> float:
        """Time the rollers stand still during one cycle (ms)."""
        return float(sum(self.durations_ms))

    def as_dict(self) -> dict:
        out = asdict(self)
        out["durations_ms"] = dict(zip(CYCLE_STATES[:4], self.durations_ms))
        out["station_offsets_mm"] = {t: float(d) for t, d in self.station_offsets_mm}
        out.update(min_spacing_mm=self.min_spacing_mm, first_mm=self.first_mm, last_mm=self.last_mm)
        return out

    # -- plans to programs ---------------------------------------------------------------------
    def check_segments(self, lengths_mm: Sequence[float], tol_mm: float = 1e-6,
                       tapes: Sequence[str | None] | None = None) -> list[str]:
        """What stops a body of these segments (wrinkles on ``tapes``, top tapes when None) from
        being grown with this cycle (empty when nothing)."""
        L = [float(x) for x in lengths_mm]
        n = len(L) - 1
        if n == 0:
            return []
        b = self.segment_bounds_mm(list(tapes) if tapes is not None else [None] * n)
        out = []
        if L[0] < b[0] - tol_mm:
            out.append(f"segment 0 is {L[0]:.3f} mm; the first wrinkle lands {b[0]:.3f} mm "
                       "(the fold offset) ahead of the feed, so it needs at least that")
        for k in range(1, n):
            if L[k] < b[k] - tol_mm:
                out.append(f"segment {k} is {L[k]:.3f} mm; wrinkles need {b[k]:.3f} mm between them")
        if L[n] < b[n] - tol_mm:
            out.append(f"the last segment is {L[n]:.3f} mm; the advance after the last wrinkle feeds "
                       f"{b[n]:.3f} mm past it")
        return out

    def program_steps(self, lengths_mm: Sequence[float], sides: Sequence[str]) -> list[dict]:
        """The board program that grows this body: grow and wrinkle steps (see the module docstring).

        ``lengths_mm`` has one more entry than ``sides``. Raises ValueError if a segment is too
        short for the cycle (:meth:`check_segments`).
        """
        if len(lengths_mm) != len(sides) + 1:
            raise ValueError("a body of n wrinkles has n + 1 segments")
        problems = self.check_segments(lengths_mm)
        if problems:
            raise ValueError("; ".join(problems))
        return self._steps(lengths_mm, [{"op": "wrinkle", "side": parse_side(s)} for s in sides])

    def program_steps_tapes(self, lengths_mm: Sequence[float], tapes: Sequence[str]) -> list[dict]:
        """:meth:`program_steps` for wrinkles named by tape (3D plans): each wrinkle step carries
        ``tape``, and the top tapes (``left``, ``right``) also ``side``, so a two-tape program
        reads like a planar one. Same grows, same total feed."""
        if len(lengths_mm) != len(tapes) + 1:
            raise ValueError("a body of n wrinkles has n + 1 segments")
        problems = self.check_segments(lengths_mm, tapes=tapes)
        if problems:
            raise ValueError("; ".join(problems))
        wrinkles = []
        for t in tapes:
            step = {"op": "wrinkle", "tape": str(t)}
            if t in SIDE_SIGN:
                step["side"] = str(t)
            wrinkles.append(step)
        return self._steps(lengths_mm, wrinkles)

    def _steps(self, lengths_mm: Sequence[float], wrinkles: list[dict]) -> list[dict]:
        L = [float(x) for x in lengths_mm]
        n = len(wrinkles)
        if n == 0:
            return [{"op": "grow", "length_mm": L[0]}] if L[0] > MIN_GROW_MM else []
        tapes = [w.get("tape", w.get("side")) for w in wrinkles]
        off = [self.fold_offset_of(t) for t in tapes]
        # wrinkle k is made at F_k = s_k - off_k; between two wrinkles the board feeds the first's advance
        grows = [L[0] - off[0]] + [L[k] - self.advance_of(tapes[k - 1]) - off[k] + off[k - 1] for k in range(1, n)] + \
            [L[n] + off[n - 1] - self.advance_of(tapes[n - 1])]
        steps: list[dict] = []
        for k in range(n + 1):
            g = max(0.0, grows[k])
            if g > MIN_GROW_MM:
                steps.append({"op": "grow", "length_mm": round(g, 6)})
            if k < n:
                steps.append(dict(wrinkles[k]))
        return steps

    def fed_mm(self, steps: Iterable[dict]) -> float:
        """Tube a program feeds in total (mm): its grows plus one advance per wrinkle."""
        total = 0.0
        for st in steps:
            total += st["length_mm"] if st["op"] == "grow" else self.advance_of(st.get("tape", st.get("side")))
        return total


@dataclass(frozen=True)
class Replay:
    """The body a board grew, from its log (mm, deg counter-clockwise from +x)."""

    bends_mm: tuple[float, ...]  # arc length of each bend from the start
    sides: tuple[str, ...]
    angles_deg: tuple[float, ...]  # unsigned angle of each bend
    fed_mm: float
    centreline: np.ndarray  # (n + 2, 2): start, each bend, tip

    @property
    def tip_xy(self) -> np.ndarray:
        return self.centreline[-1]

    @property
    def tip_heading_deg(self) -> float:
        return self.start_heading_deg + float(sum(SIDE_SIGN[s] * a for s, a in zip(self.sides, self.angles_deg)))

    start_heading_deg: float = 0.0


def replay(wrinkles_at_fed_mm: Sequence[float], sides: Sequence[str], fed_mm: float, cycle: WrinkleCycle,
           turn_model: TurnModel, start_xy=(0.0, 0.0), start_heading_deg: float = 0.0,
           initial_streak: tuple[str | None, int] = (None, 0)) -> Replay:
    """Rebuild the body from what a board did: the fed length at each wrinkle, and the total fed.

    Each bend lands at ``F_k + fold_offset_mm`` (the module docstring) with the turn model's mean
    angle; bends the feed has not yet carried past the nip (``F_k + offset > fed``) are not in
    the body yet and are left out.
    """
    bends, used_sides = [], []
    for F, side in zip(wrinkles_at_fed_mm, sides):
        s = float(F) + cycle.fold_offset_mm
        if s <= fed_mm + 1e-9:
            bends.append(s)
            used_sides.append(parse_side(side))
    angles = turn_model.angles_deg(used_sides, initial_streak) if used_sides else np.zeros(0)
    heading = start_heading_deg
    pts = [np.asarray(start_xy, float)]
    last = 0.0
    for s, side, a in list(zip(bends, used_sides, angles)) + [(fed_mm, None, 0.0)]:
        h = math.radians(heading)
        pts.append(pts[-1] + (s - last) * np.array([math.cos(h), math.sin(h)]))
        last = s
        if side is not None:
            heading += SIDE_SIGN[side] * float(a)
    return Replay(tuple(bends), tuple(used_sides), tuple(float(a) for a in angles), float(fed_mm), np.vstack(pts),
                  float(start_heading_deg))


@dataclass(frozen=True)
class Replay3D:
    """The body a board grew in 3D, from its log (mm, deg; bend3d's frames)."""

    bends_mm: tuple[float, ...]  # arc length of each bend from the start
    tapes: tuple[str, ...]
    bends_deg: tuple[float, ...]  # bend angle of each wrinkle
    fed_mm: float
    centreline: np.ndarray  # (n + 2, 3): start, each bend, tip
    frames: np.ndarray  # (n + 1, 3, 3): body frame [t, l, u] of each segment

    @property
    def tip_xyz(self) -> np.ndarray:
        return self.centreline[-1]

    @property
    def tip_heading(self) -> np.ndarray:
        return self.frames[-1][:, 0]

    @property
    def tip_yaw_pitch_deg(self) -> tuple[float, float]:
        return bend3d.yaw_pitch_deg(self.tip_heading)


def replay3d(wrinkles_at_fed_mm: Sequence[float], tapes: Sequence[str], fed_mm: float, cycle: WrinkleCycle,
             tape_positions_deg: dict, bend_by_streak_deg: Sequence[float], start_xyz=(0.0, 0.0, 0.0),
             start_yaw_deg: float = 0.0, start_pitch_deg: float = 0.0, start_roll_deg: float = 0.0,
             initial_streak: tuple[str | None, int] = (None, 0)) -> Replay3D:
    """Rebuild the 3D body from what a board did: the fed length at each wrinkle, its tape, the total fed.

    As :func:`replay`, in 3D: each bend lands at ``F_k + fold_offset_of(tape)``; wrinkle ``k`` on tape
    ``T`` (at ``psi = tape_positions_deg[T]`` round the tube) bends the body by
    ``bend_by_streak_deg[s]`` (``s`` the wrinkles just before it on the same tape, the last entry
    for longer streaks) and turns the frame by :func:`vinedesign.model.bend3d.wrinkle_rotation_body`.
    Bends the feed has not yet carried past the nip are left out. Raises ValueError for a tape
    with no position.
    """
    bends, used = [], []
    for F, tape in zip(wrinkles_at_fed_mm, tapes):
        if tape not in tape_positions_deg:
            raise ValueError(f"tape {tape!r} has no position; valid: {', '.join(tape_positions_deg)}")
        s = float(F) + cycle.fold_offset_of(tape)
        if s <= fed_mm + 1e-9:
            bends.append(s)
            used.append(str(tape))
    table = [float(b) for b in bend_by_streak_deg]
    streaks = bend3d.same_tape_streaks(used, initial_streak)
    angles = [table[min(k, len(table) - 1)] for k in streaks]
    psi = [float(tape_positions_deg[t]) for t in used]
    frames = bend3d.frames_along(bend3d.frame_from_pose(start_yaw_deg, start_pitch_deg, start_roll_deg), psi, angles)
    edges = [0.0, *bends, float(fed_mm)]
    lengths = np.diff(np.asarray(edges, float))
    pts = bend3d.centreline_mm(start_xyz, frames, lengths)
    return Replay3D(tuple(bends), tuple(used), tuple(angles), float(fed_mm), pts, frames)
