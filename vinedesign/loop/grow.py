"""The closed loop: plan, grow the next run and wrinkle, measure the tip, learn, replan.

One step of the loop (docs/closed-loop.md):

1. The current plan's first segment ``l_0`` and first wrinkle (tape ``T``): the board grows
   ``l_0 - fold_offset(T)`` and makes the wrinkle (the fold lands ``fold_offset`` ahead of the
   feed, :mod:`vinedesign.model.cycle`), whose cycle ends with the advance: the tip then stands
   ``advance(T) - fold_offset(T)`` past the new bend, on the new heading.
2. The tip is measured (camera and tracker, or typed by the user); where nothing can be seen
   the pose is predicted from the last one and the turn model, and logged as predicted.
3. The turn is observed as the change of measured heading, ``(h_after - h_before) x sign(T)``,
   and updates the online turn model (:mod:`vinedesign.model.online`).
4. The rest is replanned from the measured pose with the updated model, warm-started from the
   previous plan, under the closed-loop chance constraint (:mod:`vinedesign.plan.replan`). The
   new body's first run must be at least ``fold_offset`` (the next fold lands that far ahead of
   the tip), which keeps the wrinkle spacing from the last bend.
5. A plan without wrinkles is the last run: the board grows it and the tip is measured; the
   loop ends when the measured tip lies in the goal region (or when no plan reaches it).

The board is idle in its safe state between jobs (:mod:`vinedesign.loop.board`), so the time a
replan takes never leaves it mid-cycle. Every frame, plan, board event and estimate goes to the
run log (:class:`RunLog`).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np

from vinedesign.model.cycle import MIN_GROW_MM, WrinkleCycle
from vinedesign.model.online import OnlineTurnModel
from vinedesign.model.turns import SIDE_SIGN
from vinedesign.loop.measure import Measurement, MeasureFailed, dead_reckoned
from vinedesign.plan.geometry import PlanInfeasible, Pose, final_streak, wrap_deg
from vinedesign.plan.planner import PlanResult
from vinedesign.plan.replan import Replanner


#: The loop plans to a disc of this share of the goal region's radius, and counts the tip as
#: arrived anywhere in the whole region: planned to the region's edge, a 0.3 deg heading error over
#: a 1 m last run (5 mm) would put the true tip outside half the time.
PLAN_REGION_SHARE = 0.5


class RunLog:
    """The run log: JSON lines, one record per frame, plan, board event, measurement and turn.

    Every record has ``t_s`` (seconds since the run began) and ``kind``. Kept in memory too
    (``records``) for the plot and the summary; written line by line (flushed) when ``path`` is given.
    """

    def __init__(self, path: str | Path | None = None):
        self.t0 = time.monotonic()
        self.records: list[dict] = []
        self._f = open(path, "w", encoding="utf-8") if path else None

    def __call__(self, kind: str, **data) -> None:
        rec = {"t_s": round(time.monotonic() - self.t0, 4), "kind": kind, **data}
        self.records.append(rec)
        if self._f:
            self._f.write(json.dumps(rec, allow_nan=False, default=_jsonable) + "\n")
            self._f.flush()

    def close(self) -> None:
        if self._f:
            self._f.close()
            self._f = None


def _jsonable(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    raise TypeError(f"not JSON: {type(v).__name__}")


@dataclass
class GrowResult:
    """How a closed-loop run ended (mm, deg, ms)."""

    reached: bool
    reason: str
    tip: Measurement
    wrinkles: int
    fed_mm: float
    replan_ms: list[float] = field(default_factory=list)
    replan_sources: list[str] = field(default_factory=list)
    hold_ms: list[float] = field(default_factory=list)
    estimate: dict = field(default_factory=dict)
    tracked: list[list[float]] = field(default_factory=list)

    def as_dict(self) -> dict:
        ms = np.asarray(self.replan_ms, float)
        return {"reached": self.reached, "reason": self.reason, "tip": self.tip.as_dict(),
                "wrinkles": self.wrinkles, "fed_mm": round(self.fed_mm, 3),
                "replan_ms": {"count": int(ms.size),
                              "median": round(float(np.median(ms)), 3) if ms.size else None,
                              "p95": round(float(np.percentile(ms, 95)), 3) if ms.size else None,
                              "max": round(float(ms.max()), 3) if ms.size else None},
                "replan_sources": self.replan_sources,
                "holds": {"count": len(self.hold_ms), "ms": [round(v, 1) for v in self.hold_ms]},
                "turn_model_estimate": self.estimate,
                "tracked": self.tracked}


def in_region(pose: Pose, problem) -> bool:
    """Whether ``pose`` lies in the goal region (position tolerance, and the goal heading's when given)."""
    if math.dist(pose.xy, problem.goal_xy) > problem.goal_tolerance_mm:
        return False
    if problem.goal_heading_deg is None:
        return True
    return abs(float(wrap_deg(pose.heading_deg - problem.goal_heading_deg))) <= problem.heading_tolerance_deg + 1e-9


def _grow(board, mm: float) -> float:
    """Feed ``mm`` in jobs no longer than the board's limit; returns the tube fed (encoder)."""
    fed, left = 0.0, float(mm)
    while left > MIN_GROW_MM:
        step = min(left, board.max_grow_mm)
        done = board.grow(step)
        fed += float(done.get("grown_mm", step))
        left -= step
    return fed


def plan_record(result, source: str, ms: float) -> dict:
    path = result.path
    return {"source": source, "ms": round(ms, 3), "steps": path.steps(), "sides": list(path.sides),
            "segments_mm": [round(v, 3) for v in path.lengths_mm],
            "centreline": [[round(float(x), 3), round(float(y), 3)] for x, y in path.points()],
            "clear_probability": round(result.clear_probability, 6), "turn_model": path_turn_model(result)}


def path_turn_model(result) -> dict:
    tm = result.problem.turn_model
    return {"base_deg": round(tm.base_deg, 4), "streak_decrement_deg": round(tm.streak_decrement_deg, 4),
            "spread_deg": round(tm.spread_deg, 4)}


def grow_loop(problem, wmap, cycle: WrinkleCycle, board, measure: Callable[[], Measurement], *,
              log: RunLog | None = None, replan_ms: float = 150.0, first_plan_ms: float | None = 10000.0,
              max_wrinkles: int = 40,
              measurement_std_mm: float = 2.0, measurement_std_deg: float = 0.5,
              say: Callable[[str], None] = lambda s: None,
              abort: Callable[[], str | None] | None = None) -> GrowResult:
    """Run the closed loop from ``problem.start`` to its goal region on ``board``.

    ``problem`` is the planning query (its turn model is the prior of the online model);
    ``measure`` gives the tip pose after each wrinkle and after the last run. Returns how the run
    ended; board and link errors propagate (the board stays in its safe state). The first plan,
    made before the board moves, has ``first_plan_ms`` (None: the query's own budget); each replan
    ``replan_ms``, then (while the board holds) the multiples :data:`HOLD_FACTORS` of it. ``abort`` is
    asked after every job whether the run must stop (on the simulated table: the body touched an
    obstacle, as a real collision would end a run); it informs no decision of the loop.
    """
    log = log or RunLog()
    board.listeners.append(lambda ev: log("board", event=ev))
    online = OnlineTurnModel(problem.turn_model, measurement_std_deg=measurement_std_deg)
    # plan to the inner part of the goal region, judge arrival by the whole of it: the last run's
    # end carries the measured heading's error times its length and the position's error
    planned = replace(problem, goal_tolerance_mm=problem.goal_tolerance_mm * PLAN_REGION_SHARE,
                      max_ms=problem.max_ms if first_plan_ms is None else first_plan_ms)
    replanner = Replanner(planned, wmap, replan_ms=replan_ms, relax=True)
    t = time.perf_counter()
    try:
        current = replanner.first()
    except PlanInfeasible as e:
        log("end", reached=False, reason=str(e))
        raise
    log("plan", **plan_record(current, "first", (time.perf_counter() - t) * 1e3))
    say(f"plan: {current.path.turns} wrinkles, {current.path.length_mm:.0f} mm of tube, "
        f"clear probability {current.clear_probability:.3f} ({problem.risk_model.replace('_', ' ')})")
    last = Measurement(problem.start, 0.0, 0.0, "start")
    tracked = [[problem.start.x_mm, problem.start.y_mm]]
    streak = problem.initial_streak
    fed = 0.0
    since = math.inf            # tube grown past the last bend (none yet)
    wrinkles = 0
    result = GrowResult(False, "", last, 0, 0.0)
    while True:
        path = current.path
        if path.turns == 0:
            run = float(path.lengths_mm[0])
            if run > MIN_GROW_MM:
                say(f"grow {run:.1f} mm (the last run)")
                fed += _grow(board, run)
                since += run
            stop = abort() if abort else None
            if stop:
                return _end(result, log, False, stop, last, wrinkles, fed, online, tracked)
            m = _measure(measure, log, last, run, 0.0, 0.0, online)
            tracked.append([m.pose.x_mm, m.pose.y_mm])
            if in_region(m.pose, problem):
                return _end(result, log, True, "the measured tip is in the goal region", m, wrinkles, fed, online, tracked)
            # not in the region as measured: replan from here, if anything reaches it
            chosen, why = _replan(replanner, log, result, m, streak, online, wrinkles, since, say)
            if chosen is None or chosen.path.length_mm <= MIN_GROW_MM:
                miss = math.dist(m.pose.xy, problem.goal_xy)
                return _end(result, log, False, f"the measured tip ended {miss:.1f} mm from the goal and no plan "
                                                f"from there reaches the region ({why})", m, wrinkles, fed,
                            online, tracked)
            current, last = chosen, m
            continue
        if wrinkles >= max_wrinkles:
            return _end(result, log, False, f"stopped after {max_wrinkles} wrinkles (--max-wrinkles)", last,
                        wrinkles, fed, online, tracked)
        tape = path.sides[0]
        run = float(path.lengths_mm[0]) - cycle.fold_offset_of(tape)
        if run > MIN_GROW_MM:
            say(f"grow {run:.1f} mm")
            fed += _grow(board, run)
        say(f"wrinkle {tape}")
        done = board.wrinkle(tape)
        fed += float(done.get("grown_mm", 0.0))
        wrinkles += 1
        stop = abort() if abort else None
        if stop:
            return _end(result, log, False, stop, last, wrinkles, fed, online, tracked)
        after = cycle.advance_of(tape) - cycle.fold_offset_of(tape)
        since = after
        n_before = streak[1] if streak[0] == tape else 0
        expected = SIDE_SIGN[tape] * online.turn_model().angle_deg(n_before)
        m = _measure(measure, log, last, float(path.lengths_mm[0]), expected, after, online)
        tracked.append([m.pose.x_mm, m.pose.y_mm])
        if m.source != "predicted" and last.source != "predicted":
            observed = float(wrap_deg(m.pose.heading_deg - last.pose.heading_deg)) * SIDE_SIGN[tape]
            online.update(tape, n_before, observed)
            est = online.estimate
            log("turn", tape=tape, streak=n_before, observed_deg=round(observed, 4), estimate=est)
            say(f"  turned {observed:.2f} deg (model now {est['base_deg']:.2f} - {est['streak_decrement_deg']:.2f} x "
                f"streak, spread {est['spread_deg']:.2f} deg)")
        streak = final_streak((tape,), streak)
        last = m
        if in_region(m.pose, problem):
            return _end(result, log, True, "the measured tip is in the goal region", m, wrinkles, fed, online, tracked)
        chosen, why = _replan(replanner, log, result, m, streak, online, wrinkles, since, say)
        if chosen is None:
            return _end(result, log, False, f"no plan from the measured pose after wrinkle {wrinkles} ({why}); "
                                            f"the board holds in its safe state", m, wrinkles, fed, online, tracked)
        current = chosen


#: When a replan finds nothing in its budget, the board holds (idle, safe) and the loop tries again
#: with these multiples of the budget, one after the other, before it gives up.
HOLD_FACTORS = (10.0, 60.0)


def _replan(replanner: Replanner, log: RunLog, result: GrowResult, m: Measurement, streak, online: OnlineTurnModel,
            wrinkles: int, since: float, say):
    """Replan from the measured pose: the search's body, else the re-closed rest (the Replanner's
    choices), else the body with the chance constraint charged but not capped (``relaxed``), else
    slower replans while the board holds (:data:`HOLD_FACTORS`); returns ``(PlanResult or None, reason)``."""
    kw = dict(streak=streak, turn_model=online.turn_model(), wrinkles_done=wrinkles,
              grown_since_wrinkle_mm=since if math.isfinite(since) else 0.0,
              measurement_std_mm=m.std_xy_mm, measurement_std_deg=m.std_heading_deg)
    before = replanner.current
    rp = replanner.after_wrinkle(m.pose, **kw)
    first_ms = rp.ms
    chosen, source = rp.result, rp.source
    if chosen is None and rp.relaxed is not None:
        chosen, source = rp.relaxed, "relaxed"
    if chosen is None and rp.over_budget_rest is not None:
        # the previous plan re-closed from here: clear of the map nominally, its risk over the budget
        chosen, source = _as_result(replanner, m, kw, rp.over_budget_rest, rp.ms), "reclosed over budget"
    budget = replanner.replan_ms
    for factor in HOLD_FACTORS:
        if chosen is not None or rp.source == "in_goal" or "time_budget" not in (rp.reason or ""):
            break   # found, arrived, or searched to the end: more time would not help
        say(f"  no plan yet; the board holds while a replan of {budget * factor:g} ms runs")
        replanner.current, replanner.replan_ms = before, budget * factor
        try:
            rp = replanner.after_wrinkle(m.pose, **kw)
        finally:
            replanner.replan_ms = budget
        result.hold_ms.append(float(rp.ms))
        chosen, source = rp.result, f"held {rp.source}"
        if chosen is None and rp.relaxed is not None:
            chosen, source = rp.relaxed, "held relaxed"
        if chosen is None and rp.over_budget_rest is not None:
            chosen, source = _as_result(replanner, m, kw, rp.over_budget_rest, rp.ms), "held reclosed over budget"
    if chosen is not None:
        replanner.current = chosen.path
    result.replan_ms.append(float(first_ms))
    result.replan_sources.append(source)
    held = source.startswith("held")
    if chosen is not None:
        log("plan", **plan_record(chosen, source, first_ms), hold_ms=round(result.hold_ms[-1], 3) if held else 0.0)
    else:
        log("plan", source=source, ms=round(first_ms, 3), infeasible=rp.reason)
    return chosen, (rp.reason or source)


def _as_result(replanner: Replanner, m: Measurement, kw: dict, path, ms: float) -> PlanResult:
    """A re-closed rest as a plan of the subproblem from the measured pose (its risk measured)."""
    sub = replanner.subproblem(m.pose, **kw)
    imap = None
    if replanner.wmap is not None and (replanner.wmap.obstacles or replanner.wmap.bounds is not None):
        imap = replanner.wmap.inflate(sub.body_radius_mm, sub.margin_mm)
    path.stats.pop("risk", None)
    return PlanResult(sub, path, ms, imap)


def _measure(measure, log: RunLog, last: Measurement, run_mm: float, turn_deg: float, after_mm: float,
             online: OnlineTurnModel) -> Measurement:
    try:
        m = measure()
    except MeasureFailed as e:
        spread = online.turn_model().spread_deg
        m = dead_reckoned(last, run_mm, turn_deg, after_mm, spread)
        m.refused.append(str(e))
    log("measure", **m.as_dict())
    return m


def _end(result: GrowResult, log: RunLog, reached: bool, reason: str, tip: Measurement, wrinkles: int, fed: float,
         online: OnlineTurnModel, tracked) -> GrowResult:
    result.reached, result.reason, result.tip = reached, reason, tip
    result.wrinkles, result.fed_mm, result.estimate = wrinkles, fed, online.estimate
    result.tracked = [[round(float(x), 3), round(float(y), 3)] for x, y in tracked]
    log("end", **result.as_dict())
    return result
