"""Executing programs under the turn model: one run, Monte Carlo, closed-loop replanning, paper sequences.

The robot grows exactly the commanded lengths (growth is measured by the rollers) and each
wrinkle turns it by the turn model's deterministic angle plus Gaussian spread
(:class:`~vinedesign.plan.geometry.TurnModel`). The tip error of a program is the distance
between the simulated tip and the goal. Closed loop: after each wrinkle the tip pose is
"measured" (the simulated pose plus optional measurement noise) and the rest of the program is
replanned from it (docs/planning.md, "Simulation and replanning").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely

from vinedesign.plan.geometry import (
    LEFT,
    RIGHT,
    SIDE_SIGN,
    GrowthPath,
    Pose,
    TurnModel,
    final_streak,
    headings_from_turns,
    polyline,
)
from vinedesign.plan.planner import plan
from vinedesign.plan.replan import Replanner, reclose_rest  # noqa: F401 (reclose_rest: part of this module's API)

#: The paper's experiment sequences (section EXPERIMENTS): single turn, three right, mixed,
#: ten consecutive same-side turns and ten alternating turns.
PAPER_SEQUENCES = {
    "R": "R",
    "RRR": "RRR",
    "RLRLL": "RLRLL",
    "10 same-side": "R" * 10,
    "10 alternating": "LR" * 5,
}


def sides_of(word: str) -> tuple[str, ...]:
    """``"RLR"`` -> ``("right", "left", "right")``."""
    table = {"L": LEFT, "R": RIGHT}
    try:
        return tuple(table[ch] for ch in word.upper())
    except KeyError:
        raise ValueError(f"sequence {word!r}: letters must be L or R") from None


def program_of(steps: list[dict]) -> tuple[tuple[str, ...], tuple[float, ...]]:
    """(sides, segment lengths) of a ``grow`` / ``wrinkle`` program; consecutive grows add up."""
    sides: list[str] = []
    lengths = [0.0]
    for step in steps:
        if step["op"] == "grow":
            lengths[-1] += float(step["length_mm"])
        elif step["op"] == "wrinkle":
            sides.append(step["side"])
            lengths.append(0.0)
        else:
            raise ValueError(f"step op {step['op']!r}: valid: grow, wrinkle")
    return tuple(sides), tuple(lengths)


def execute(start: Pose, sides, lengths_mm, turn_model: TurnModel, rng: np.random.Generator | None = None,
            initial_streak=(None, 0)) -> np.ndarray:
    """Centreline (mm) of one run: angles from the model, with spread when ``rng`` is given."""
    if rng is None:
        angles = turn_model.angles_deg(sides, initial_streak)
    else:
        angles = turn_model.sample_angles_deg(sides, rng, initial_streak)
    return polyline(start.xy, headings_from_turns(start.heading_deg, sides, angles), lengths_mm)


@dataclass
class MonteCarlo:
    """Tip errors (mm) of ``runs`` simulated executions, and the final tips."""

    errors_mm: np.ndarray
    tips: np.ndarray

    @property
    def summary(self) -> dict:
        e = self.errors_mm
        return {"runs": int(e.size), "mean_mm": float(e.mean()), "median_mm": float(np.median(e)),
                "p95_mm": float(np.percentile(e, 95)), "max_mm": float(e.max())}

    def success_rate(self, tolerance_mm: float) -> float:
        return float(np.mean(self.errors_mm <= tolerance_mm))


def monte_carlo(path: GrowthPath, turn_model: TurnModel, goal_xy, runs: int = 1000, seed: int = 0,
                initial_streak=(None, 0)) -> MonteCarlo:
    """Open-loop execution of ``path``'s program ``runs`` times (vectorised over runs)."""
    rng = np.random.default_rng(seed)
    sides = path.sides
    base = turn_model.angles_deg(sides, initial_streak)
    noise = rng.normal(0.0, turn_model.spread_deg, size=(runs, len(sides))) if turn_model.spread_deg > 0 else 0.0
    signed = (base + noise) * np.array([SIDE_SIGN[s] for s in sides], dtype=float)
    heads = path.start.heading_deg + np.concatenate([np.zeros((runs, 1)), np.cumsum(np.broadcast_to(signed, (runs, len(sides))), axis=1)], axis=1)
    hr = np.radians(heads)
    L = np.asarray(path.lengths_mm)
    tips = path.start.xy + np.column_stack([(L * np.cos(hr)).sum(axis=1), (L * np.sin(hr)).sum(axis=1)])
    errors = np.linalg.norm(tips - np.asarray(goal_xy, dtype=float), axis=1)
    return MonteCarlo(errors, tips)


@dataclass
class ClosedLoopRun:
    """One closed-loop run: the grown centreline (mm), the final tip error (mm), and per replan
    (one after each wrinkle) its time in ms, its search expansions (0 in free space, -1 when no
    search body was found), whether the rest of the previous plan, re-closed from the measured
    pose, was a valid warm start, and where the body came from (:class:`~vinedesign.plan.replan.ReplanResult`
    ``source``)."""

    points: np.ndarray
    tip_error_mm: float
    replan_ms: list[float]
    replan_expansions: list[int]
    warm_start: list[bool]
    sources: list[str] = field(default_factory=list)
    planned_clear_probability: float = 1.0


def closed_loop_run(problem, turn_model: TurnModel, *, seed: int = 0, measurement_std_mm: float = 0.0,
                    measurement_std_deg: float = 0.0, wmap=None, reuse: bool = True,
                    replan_ms: float | None = None, max_wrinkles: int = 60, first_plan=None,
                    relax: bool = True) -> ClosedLoopRun:
    """One closed-loop run: grow to the next wrinkle, wrinkle, measure the tip, replan the rest
    (:class:`~vinedesign.plan.replan.Replanner`), until the plan has no wrinkle left; then grow
    its last run.

    ``problem`` is planned with its own (deterministic) turn model; the robot turns by
    ``turn_model`` with spread. The tip is measured with Gaussian errors of
    ``measurement_std_mm`` / ``measurement_std_deg``. When a replan finds nothing, the re-closed
    rest of the previous plan is run if it keeps the chance constraint, else the previous plan's
    rest unchanged. ``reuse=False`` replans from scratch (no incumbent, the goal's Dijkstra
    recomputed). ``replan_ms`` is the replanning budget (default: the problem's ``max_ms``, so
    that a test's result does not depend on the machine's load unless it asks for a budget).
    ``first_plan`` (a :class:`~vinedesign.plan.planner.PlanResult` of ``problem``) saves planning
    the same first plan again for every run of a Monte Carlo. ``relax`` (default on): when no
    body keeps the chance constraint from a measured pose, run the Replanner's relaxed body
    (constraint off, risk charged by the clearance term), else the over-budget re-closed rest.
    """
    rng = np.random.default_rng(seed)
    budget = replan_ms if replan_ms is not None else (problem.max_ms if problem.max_ms is not None else 1e9)
    planner = Replanner(problem, wmap, replan_ms=budget, warm=reuse, relax=relax)
    if first_plan is not None:
        first = first_plan
        planner.current = first.path
    else:
        first = planner.first()
    pose = problem.start
    streak = problem.initial_streak
    points = [pose.xy]
    times: list[float] = []
    expansions: list[int] = []
    warm: list[bool] = []
    sources: list[str] = []
    done = 0
    while planner.current.turns and done < max_wrinkles:
        current = planner.current
        # grow the run before the next wrinkle, then wrinkle with a random angle
        run, side = current.lengths_mm[0], current.sides[0]
        hr = math.radians(pose.heading_deg)
        xy = pose.xy + run * np.array([math.cos(hr), math.sin(hr)])
        angle = turn_model.sample_angles_deg((side,), rng, streak)[0]
        pose = Pose(float(xy[0]), float(xy[1]), pose.heading_deg + SIDE_SIGN[side] * angle)
        streak = final_streak((side,), streak)
        points.append(xy)
        done += 1
        measured = Pose(pose.x_mm + rng.normal(0, measurement_std_mm) if measurement_std_mm else pose.x_mm,
                        pose.y_mm + rng.normal(0, measurement_std_mm) if measurement_std_mm else pose.y_mm,
                        pose.heading_deg + rng.normal(0, measurement_std_deg) if measurement_std_deg else pose.heading_deg)
        re = planner.after_wrinkle(measured, streak=streak, turn_model=problem.turn_model, wrinkles_done=done)
        times.append(re.ms)
        expansions.append(re.expansions)
        warm.append(re.warm_start)
        sources.append(re.source)
        if re.in_goal:
            break
        if re.source == "previous":
            # no body keeps the risk budget from here: the least costly one with its risk charged,
            # else the re-closed rest (it still reaches the goal; the unchanged rest does not)
            if re.relaxed is not None:
                planner.current = re.relaxed.path
            elif re.over_budget_rest is not None:
                planner.current = re.over_budget_rest
    rest = planner.current
    # the last run from the true pose, with the length planned from the measured one
    hr = math.radians(pose.heading_deg)
    tip = pose.xy + (rest.lengths_mm[0] if rest.lengths_mm else 0.0) * np.array([math.cos(hr), math.sin(hr)])
    points.append(tip)
    return ClosedLoopRun(np.array(points), float(np.hypot(*(tip - np.asarray(problem.goal_xy, dtype=float)))),
                         times, expansions, warm, sources, first.clear_probability)


def closed_loop(problem, turn_model: TurnModel, *, seed: int = 0, measurement_std_mm: float = 0.0,
                measurement_std_deg: float = 0.0, wmap=None) -> tuple[np.ndarray, float]:
    """:func:`closed_loop_run` as ``(centreline, tip error mm)``."""
    run = closed_loop_run(problem, turn_model, seed=seed, measurement_std_mm=measurement_std_mm,
                          measurement_std_deg=measurement_std_deg, wmap=wmap)
    return run.points, run.tip_error_mm


def compare_open_closed(problem, turn_model: TurnModel, runs: int = 100, seed: int = 0, wmap=None) -> dict:
    """Tip error statistics of ``runs`` open-loop and closed-loop executions (same seeds)."""
    path = plan(problem, wmap).path
    open_err = monte_carlo(path, turn_model, problem.goal_xy, runs=runs, seed=seed, initial_streak=problem.initial_streak)
    closed = np.array([closed_loop(problem, turn_model, seed=seed + 1 + k, wmap=wmap)[1] for k in range(runs)])
    return {"open_loop": open_err.summary, "closed_loop": MonteCarlo(closed, np.zeros((runs, 2))).summary,
            "reduction_median": float(1.0 - np.median(closed) / max(np.median(open_err.errors_mm), 1e-12))}


def paper_sequence_runs(word: str, turn_model: TurnModel, *, spacing_mm: float = 150.0, runs: int = 20,
                        seed: int = 0, start: Pose = Pose(0.0, 0.0, 90.0)) -> list[np.ndarray]:
    """Centrelines of ``runs`` executions of one of the paper's sequences, grown ``spacing_mm``
    before, between and after the wrinkles (the paper does not state its run lengths)."""
    sides = sides_of(word)
    lengths = [spacing_mm] * (len(sides) + 1)
    rng = np.random.default_rng(seed)
    return [execute(start, sides, lengths, turn_model, rng) for _ in range(runs)]


def plot_paper_sequences(turn_model: TurnModel, filename: str, *, runs: int = 20, seed: int = 0,
                         spacing_mm: float = 150.0) -> None:
    """One panel per paper sequence with ``runs`` simulated bodies and the nominal one."""
    import matplotlib  # noqa: PLC0415
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    fig, axes = plt.subplots(1, len(PAPER_SEQUENCES), figsize=(3.2 * len(PAPER_SEQUENCES), 3.6))
    for ax, (title, word) in zip(axes, PAPER_SEQUENCES.items()):
        for pts in paper_sequence_runs(word, turn_model, spacing_mm=spacing_mm, runs=runs, seed=seed):
            ax.plot(pts[:, 0], pts[:, 1], "-", color="tab:blue", alpha=0.25, lw=0.8)
        nominal = execute(Pose(0.0, 0.0, 90.0), sides_of(word), [spacing_mm] * (len(word) + 1), turn_model)
        ax.plot(nominal[:, 0], nominal[:, 1], "k-o", ms=2.5, lw=1.2)
        ax.set_title(title, fontsize=9)
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
    fig.suptitle(f"paper sequences, {turn_model.base_deg:.2f} deg, spread {turn_model.spread_deg:g} deg, "
                 f"streak decrement {turn_model.streak_decrement_deg:g} deg", fontsize=9)
    fig.tight_layout()
    fig.savefig(filename, dpi=110)
    plt.close(fig)


def body_clear_of_map(points: np.ndarray, wmap, radius_mm: float) -> bool:
    """Whether a grown centreline keeps ``radius_mm`` (the body radius) from every obstacle of
    ``wmap`` and stays inside its bounds with that radius: shapely distances to the raw polygons,
    not the planner's inflated ones (the success test of a simulated run)."""
    if wmap is None:
        return True
    pts = np.asarray(points, dtype=float)
    keep = np.concatenate([[True], np.hypot(*(pts[1:] - pts[:-1]).T) > 1e-9])
    pts = pts[keep]
    line = shapely.linestrings(pts) if pts.shape[0] > 1 else shapely.points(pts[0])
    for poly in wmap.obstacles:
        if shapely.distance(line, poly) < radius_mm:
            return False
    if wmap.bounds is not None:
        if not shapely.within(line, wmap.bounds) or shapely.distance(line, wmap.bounds.exterior) < radius_mm:
            return False
    return True


def closed_loop_success(problem, turn_model: TurnModel, runs: int, *, wmap=None, seed: int = 0,
                        goal_radius_mm: float = 30.0, measurement_std_mm: float = 0.0,
                        measurement_std_deg: float = 0.0, replan_ms: float | None = None,
                        open_loop: bool = False) -> dict:
    """Share of ``runs`` simulated runs (turns with ``turn_model``'s spread and streak decrement)
    whose tip ends within ``goal_radius_mm`` of the goal and whose body never comes within the
    body radius of an obstacle or the wall (:func:`body_clear_of_map`), closed loop (replanning
    after every wrinkle, :func:`closed_loop_run`) or, with ``open_loop``, the first plan run blind
    with the same seeds. Also the replanning times (ms) of all closed-loop replans."""
    r = problem.body_radius_mm
    goal = np.asarray(problem.goal_xy, dtype=float)
    ok_goal = ok_clear = ok_both = 0
    times: list[float] = []
    first = plan(problem, wmap)
    path = first.path
    for k in range(runs):
        if open_loop:
            rng = np.random.default_rng(seed + k)
            pts = execute(path.start, path.sides, path.lengths_mm, turn_model, rng, problem.initial_streak)
        else:
            run = closed_loop_run(problem, turn_model, seed=seed + k, measurement_std_mm=measurement_std_mm,
                                  measurement_std_deg=measurement_std_deg, wmap=wmap, replan_ms=replan_ms,
                                  first_plan=first)
            pts = run.points
            times += run.replan_ms
        in_goal = float(np.hypot(*(pts[-1] - goal))) <= goal_radius_mm
        clear = body_clear_of_map(pts, wmap, r)
        ok_goal += in_goal
        ok_clear += clear
        ok_both += in_goal and clear
    return {"runs": runs, "success": ok_both / runs, "in_goal": ok_goal / runs, "clear": ok_clear / runs,
            "replan_ms": times, "first_plan": first}
