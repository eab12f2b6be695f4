"""Closed-loop runs on the simulated table, many at a time: the proof of the loop.

One run (:func:`closed_loop_trial`): the simulated table owns the truth (true turns drawn from
``truth``), the board is the in-process :class:`~vinedesign.loop.board.ModelBoard` (the
firmware's feed arithmetic; a real-time board would take minutes per run) or any board given,
the tip is measured from rendered camera frames by the tracker (``camera=True``) or, for a
planner-only figure, read from the truth with Gaussian noise of the tracker's size
(``camera=False``, labelled so). The run succeeds when the *true* tip ends inside the goal
region and the *true* body never came within its radius of an obstacle or the bounds.

The open-loop counterpart (:func:`open_loop_trial`) plans once under the open-loop chance
constraint and runs that program blind on the same kind of table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from vinedesign.controller.config import build_config, validate
from vinedesign.loop.board import ModelBoard
from vinedesign.loop.grow import RunLog, grow_loop
from vinedesign.loop.measure import CameraMeasure, Measurement
from vinedesign.loop.world import SimFrames, SimTable
from vinedesign.model.cycle import MIN_GROW_MM
from vinedesign.model.turns import TurnModel
from vinedesign.plan.geometry import PlanInfeasible, Pose
from vinedesign.plan.planner import plan
from vinedesign.track.camera import default_camera
from vinedesign.track.markers import default_layout, layout_for_mount
from vinedesign.track.tracker import Tracker


@dataclass
class Trial:
    """One simulated run: did it succeed by the truth, and its figures (mm, ms)."""

    success: bool
    reached: bool            # the loop's own verdict (measured tip in the region)
    contact: bool
    tip_error_mm: float
    wrinkles: int
    fed_mm: float
    replan_ms: list[float]
    reason: str
    pose_errors_mm: list[float]
    heading_errors_deg: list[float]
    holds: int = 0


class TruthMeasure:
    """The tip read from the truth plus Gaussian noise (std_mm, std_deg): a stand-in for the
    tracker in planner-only runs (SIMULATED, labelled ``camera=False`` in every figure)."""

    def __init__(self, world: SimTable, std_mm: float, std_deg: float, seed: int):
        self.world, self.std_mm, self.std_deg = world, std_mm, std_deg
        self.rng = np.random.default_rng(seed + 104729)

    def __call__(self) -> Measurement:
        t = self.world.tip()
        e = self.rng.normal(0.0, 1.0, 3)
        return Measurement(Pose(t.x_mm + self.std_mm * e[0], t.y_mm + self.std_mm * e[1],
                                t.heading_deg + self.std_deg * e[2]), self.std_mm, self.std_deg, "camera", frames=1)


class _Scored:
    """Wraps a measurement source and records its error against the truth (for the figures only)."""

    def __init__(self, inner, world: SimTable):
        self.inner, self.world = inner, world
        self.pos, self.head = [], []

    def __call__(self) -> Measurement:
        m = self.inner()
        t = self.world.tip()
        self.pos.append(math.dist(m.pose.xy, t.xy))
        self.head.append(abs((m.pose.heading_deg - t.heading_deg + 180.0) % 360.0 - 180.0))
        return m


def sim_truth(prior: TurnModel, first_turn_deg: float = 21.5, streak_decrement_deg: float = 0.3,
              spread_deg: float = 1.5) -> TurnModel:
    """The simulated table's true turn model: the paper's measured 21.5 +/- 1.5 deg single turn and
    an assumed 0.3 deg loss per preceding same-side wrinkle (docs/closed-loop.md)."""
    return TurnModel(prior.nominal_deg, factor=first_turn_deg / prior.nominal_deg,
                     streak_decrement_deg=streak_decrement_deg, spread_deg=spread_deg)


def closed_loop_trial(problem, wmap, device, truth: TurnModel, seed: int, *, camera: bool = True,
                      replan_ms: float = 150.0, applied: dict | None = None, frames_per: int = 2,
                      measurement_std_mm: float = 2.0, measurement_std_deg: float = 0.5, max_wrinkles: int = 40,
                      log: RunLog | None = None) -> Trial:
    """One closed-loop run on a fresh simulated table (seeded), judged by the truth."""
    applied = applied or validate(build_config(device.design))
    world = SimTable(problem.start, truth, device.cycle, wmap, body_width_mm=problem.body_width_mm, seed=seed)
    board = ModelBoard(applied)
    board.listeners.append(world.on_event)
    if camera:
        cam, layout = default_camera(), layout_for_mount(default_layout(), device.marker_mount)
        source = CameraMeasure(SimFrames(world, cam, layout, seed), Tracker(layout, cam), per_measure=frames_per)
    else:
        source = TruthMeasure(world, measurement_std_mm, measurement_std_deg, seed)
    scored = _Scored(source, world)
    try:
        result = grow_loop(problem, wmap, device.cycle, board, scored, log=log, replan_ms=replan_ms,
                           max_wrinkles=max_wrinkles, measurement_std_mm=measurement_std_mm,
                           measurement_std_deg=measurement_std_deg,
                           abort=lambda: "contact (simulated truth)" if world.in_contact() else None)
        reached, reason, wrinkles, replan = result.reached, result.reason, result.wrinkles, result.replan_ms
        holds = len(result.hold_ms)
    except PlanInfeasible as e:
        reached, reason, wrinkles, replan, holds = False, f"no first plan: {e}", 0, [], 0
    tip_err = math.dist(world.tip().xy, problem.goal_xy)
    contact = world.in_contact()
    success = (not contact) and tip_err <= problem.goal_tolerance_mm
    return Trial(success, reached, contact, tip_err, wrinkles, world.fed_mm, list(replan), reason, scored.pos, scored.head,
                 holds)


def open_loop_trial(open_plan, problem, wmap, device, truth: TurnModel, seed: int, applied: dict | None = None) -> Trial:
    """Run ``open_plan`` (a PlanResult, or None when no open-loop plan exists) blind on a fresh
    simulated table: the same program whatever the turns do."""
    if open_plan is None:
        return Trial(False, False, False, math.inf, 0, 0.0, [], "no open-loop plan", [], [])
    applied = applied or validate(build_config(device.design))
    world = SimTable(problem.start, truth, device.cycle, wmap, body_width_mm=problem.body_width_mm, seed=seed)
    board = ModelBoard(applied)
    board.listeners.append(world.on_event)
    contact = False
    for step in device.cycle.program_steps(open_plan.path.lengths_mm, open_plan.path.sides):
        if step["op"] == "grow":
            left = float(step["length_mm"])
            while left > MIN_GROW_MM:
                board.grow(min(left, board.max_grow_mm))
                left -= min(left, board.max_grow_mm)
        else:
            board.wrinkle(step["side"])
        if world.in_contact():
            contact = True
            break
    tip_err = math.dist(world.tip().xy, problem.goal_xy)
    success = (not contact) and tip_err <= problem.goal_tolerance_mm
    return Trial(success, success, contact, tip_err, open_plan.path.turns, world.fed_mm, [], "open loop", [], [])


def open_loop_plan(problem, wmap):
    """The plan the robot would run blind: the open-loop chance constraint (None if infeasible)."""
    try:
        return plan(replace(problem, risk_model="open_loop"), wmap)
    except PlanInfeasible:
        return None


def rate(trials: list[Trial]) -> float:
    return float(np.mean([t.success for t in trials])) if trials else math.nan

