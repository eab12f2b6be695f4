"""Search among 3D obstacles: best-first over runs and wrinkles, with exact free-space closures.

A node is the tip just after a wrinkle (or the start): position, body frame, tape streak, the
body so far and its length g. Expanding a node

1. tries **closures**: every tape sequence of up to ``closure_turns`` more wrinkles from the
   node, with every corner (basic solution) of its free-space LP
   (:func:`~vinedesign.plan3d.freespace.basis_table`), cheapest first; the first whose new
   segments are clear of every obstacle (python-fcl capsules, :mod:`~vinedesign.plan3d.scene`)
   and of the body is a complete plan, and the cheapest such plan so far is kept;
2. adds **children**: a straight run of one of a few lengths (multiples of the spacing, up to the
   distance to the goal) checked clear, then a wrinkle on each tape.

``g + |goal - tip|`` is a lower bound of any completion (the rest of the body is at least the
straight distance). Nodes are expanded in order of the weighted key ``g + (1 + w) |goal - tip|``
(``w = order_weight``, default 0.05; ties: the longer body first), and the search stops when the
smallest open key reaches the best plan's length: then every completion through an open node
costs at least ``best / (1 + w)``, so the plan is within ``1 + w`` of the shortest over every body
the expansion can make (runs from the discrete set, closures exact). After ``max_expansions`` the
best plan so far is returned, with the smallest open bound in its stats. It is not optimal over
all continuous run lengths.
"""

from __future__ import annotations

import heapq
import itertools
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from vinedesign.model import bend3d
from vinedesign.plan.geometry import PlanInfeasible
from vinedesign.plan3d.freespace import basis_table, make_path, sequence_tables
from vinedesign.plan3d.path import Path3D, Problem3D
from vinedesign.plan3d.scene import Scene, self_clearance_mm

#: Run lengths tried at each node, in units of the minimum spacing.
RUN_FACTORS = (1.0, 2.0, 3.5, 6.0)
DEFAULT_MAX_EXPANSIONS = 300
#: Weight w of the expansion order g + (1 + w) h: plans within 1 + w of the best the search can make.
DEFAULT_ORDER_WEIGHT = 0.05
#: Closures (sequence corners) checked per node, cheapest first.
MAX_CLOSURES_PER_NODE = 16


@dataclass
class _Node:
    xyz: np.ndarray
    frame: np.ndarray
    tapes: tuple[str, ...]
    bends: tuple[float, ...]
    lengths: tuple[float, ...]        # completed segments (one per wrinkle made)
    points: np.ndarray                # centreline so far: start, each wrinkle point
    g: float
    streak: tuple[str | None, int]


def _clear_new(scene: Scene, points: np.ndarray, k_new: int, radius: float, width: float, margin: float,
               caps: dict | None = None) -> bool:
    """Segments ``k_new ..`` of ``points`` clear of the obstacles (gap > margin) and of the body."""
    for i in range(k_new, len(points) - 1):
        if not scene.segment_clear(points[i], points[i + 1], radius, margin):
            return False
    return self_clearance_mm(points, width, new_from=k_new, caps=caps) > 0.0


@lru_cache(maxsize=64)
def _wrinkle_table(device, n_streak: int) -> np.ndarray:
    """Body rotations ``[tape, streak]`` of the device's wrinkles, ``(T, n_streak, 3, 3)``."""
    bends = np.array([device.bend_deg(s) for s in range(n_streak)])
    return bend3d.wrinkle_rotation_body(device.psi_deg[:, None], bends[None, :])


def plan_search3d(problem: Problem3D, scene: Scene, *, max_expansions: int = DEFAULT_MAX_EXPANSIONS,
                  closure_turns: int | None = None, run_factors=RUN_FACTORS,
                  order_weight: float = DEFAULT_ORDER_WEIGHT) -> Path3D:
    """Shortest body found among the obstacles of ``scene`` (module docstring)."""
    dev = problem.device
    radius, width, margin = dev.body_radius_mm, dev.body_width_mm, problem.margin_mm
    goal = np.asarray(problem.goal_xyz, float)
    k_close = min(problem.max_turns, closure_turns if closure_turns is not None else (2 if len(dev.tapes) > 2 else 3))
    root = _Node(problem.start.xyz, problem.start.frame(), (), (), (), problem.start.xyz[None, :], 0.0,
                 problem.initial_streak)
    tie = itertools.count()
    caps: dict = {}
    table = _wrinkle_table(dev, problem.max_turns + problem.initial_streak[1] + 1)
    wk = 1.0 + float(order_weight)
    heap = [(wk * float(np.linalg.norm(goal - root.xyz)), 0.0, next(tie), root, float(np.linalg.norm(goal - root.xyz)))]
    best: tuple[float, Path3D] | None = None
    expansions = closures_tried = 0
    while heap and expansions < max_expansions:
        f, _, _, node, _ = heapq.heappop(heap)
        if best is not None and f >= best[0] - 1e-9:
            break
        expansions += 1
        left = problem.max_turns - len(node.tapes)
        first_lb = problem.first_mm if not node.tapes else dev.spacing_mm
        # closures: every sequence of at most k_close more wrinkles, every corner of its LP, cheapest first
        corners = []
        for tab in sequence_tables(dev, min(k_close, left), node.streak, float(first_lb), float(problem.last_mm)):
            U = tab["heads"] @ node.frame.T
            r = goal - node.xyz - tab["fixed"] @ node.frame.T
            cost, t = basis_table(U, r)
            total = node.g + tab["sum_lb"][:, None] + problem.turn_weight_mm * tab["n"] + cost
            i, k = np.nonzero(np.isfinite(total))
            corners += [(float(total[a, b]), tab, int(a), t[a, b], U[a]) for a, b in zip(i, k)]
        corners.sort(key=lambda c: c[0])
        for total, tab, i, t, U in corners[:MAX_CLOSURES_PER_NODE]:
            if best is not None and total >= best[0] - 1e-9:
                break
            closures_tried += 1
            lengths = tab["lb"][i] + t
            pts = np.vstack([node.points, node.xyz + np.cumsum(lengths[:, None] * U, axis=0)])
            if _clear_new(scene, pts, len(node.tapes), radius, width, margin, caps):
                tail = make_path(problem, tab["digits"][i], lengths, tab["bends"][i])
                best = (total, Path3D(problem.start, node.tapes + tail.tapes, node.bends + tail.bends_deg,
                                      node.lengths + tail.lengths_mm,
                                      tuple(dev.psi_of(n) for n in node.tapes + tail.tapes), "search3d"))
                break
        if left == 0:
            continue
        dist = float(np.linalg.norm(goal - node.xyz))
        t = node.frame[:, 0]
        # the run before a wrinkle on a tape whose station stands dy upstream must be dy longer
        least = {first_lb + dy for dy in dev.station_offsets.tolist()}
        runs = sorted({max(first_lb, f_ * dev.spacing_mm) for f_ in run_factors if f_ * dev.spacing_mm <= dist + dev.spacing_mm}
                      | {r for r in least if r < dev.spacing_mm or r > first_lb})
        for run in runs:
            end = node.xyz + run * t
            pts = np.vstack([node.points, end])
            if run > 1e-9 and not _clear_new(scene, pts, len(node.points) - 1, radius, width, margin, caps):
                continue
            g = node.g + run + problem.turn_weight_mm
            h = float(np.linalg.norm(goal - end))
            if best is not None and g + h >= best[0] - 1e-9:
                continue
            for j, name in enumerate(dev.names):
                if run < first_lb + dev.station_offset_of(name) - 1e-9:
                    continue
                s = node.streak[1] if node.streak[0] == name else 0
                bend = dev.bend_deg(s)
                frame = node.frame @ table[j, min(s, table.shape[1] - 1)]
                child = _Node(end, frame, node.tapes + (name,), node.bends + (bend,), node.lengths + (run,), pts, g,
                              (name, s + 1))
                heapq.heappush(heap, (g + wk * h, -g, next(tie), child, g + h))
    if best is None:
        raise PlanInfeasible("blocked", f"no body of at most {problem.max_turns} wrinkles found clear of the "
                             f"obstacles within {expansions} expansions (raise --max-turns or --max-expansions, or "
                             f"move the goal)")
    bound = min([e[4] for e in heap] + [best[0]])
    path = best[1]
    path.stats.update({"expansions": expansions, "closures_tried": closures_tried, "cost_mm": best[0],
                       "open_bound_mm": bound, "order_weight": float(order_weight),
                       "complete": (not heap) or heap[0][0] >= best[0] - 1e-9})
    return path
