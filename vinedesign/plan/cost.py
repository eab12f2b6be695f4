"""The cost a plan minimises, term by term (docs/planning.md, "Cost"), all in mm of tube:

    cost = length + turn_weight x wrinkles + streak_weight x (preceding same-side wrinkles)
           + clearance_weight x (bound on the collision probability under the turn spread)

The first three are exact for a given body; the last uses the Boole bound of
:mod:`vinedesign.plan.robust`, so it is the expected tube lost to collisions when a collision
costs ``clearance_weight_mm``, counted pessimistically.
"""

from __future__ import annotations

from vinedesign.plan.geometry import streak_counts


def cost_terms(path, problem, risk: float = 0.0) -> dict:
    """Each term's contribution (mm) to the cost of ``path`` and their total."""
    streak = sum(streak_counts(path.sides, problem.initial_streak))
    terms = {
        "length_mm": float(path.length_mm),
        "wrinkles_mm": float(problem.turn_weight_mm * path.turns),
        "streak_mm": float(problem.streak_weight_mm * streak),
        "clearance_mm": float(problem.clearance_weight_mm * risk),
    }
    terms["total_mm"] = sum(terms.values())
    return terms


def total_cost(path, problem, risk: float = 0.0) -> float:
    """Sum of :func:`cost_terms`."""
    return cost_terms(path, problem, risk)["total_mm"]
