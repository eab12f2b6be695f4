"""Bend angle of one wrinkle and the turn it makes on a table.

Pure numpy on floats or arrays; angles in degrees, lengths in millimetres.

Source: the paper's "Mathematical modeling". The tube of flat width L inflates to radius
``r = L / pi`` (circumference ``2 L``). A wrinkle of fold length D shortens the taped side by
``2 D`` over the tube's diameter ``2 r`` (the PVC does not stretch), so the tube bends by

    theta = 2 D / (2 r) = D / r = D pi / L            (paper, Eq. 1)

That bend lies in the plane through the tube's axis and the tape, which sits at angle phi from
the horizontal (the paper's quarter points: phi = 45 deg). On a table only its horizontal part
shows. Two projections:

* ``"paper"``: ``theta' = theta cos(phi)``, the paper's (first order in theta);
* ``"exact"``: ``theta' = atan(tan(theta) cos(phi))``, the angle between the horizontal
  projections of the tube's axis before and after a kink of theta about an axis tilted phi
  from the vertical.

The paper prints theta = 30.3 deg for D = 19 mm, L = 105 mm, but D pi / L is 32.6 deg (30.9 deg
for the 18 mm fold it quotes just before), and its 21.44 deg on the table corresponds to
D = 17.7 mm. vinedesign computes from the geometry and does not reproduce the printed numbers.
"""

from __future__ import annotations

import numpy as np

#: The two planar projections a design can choose (``model.planar_projection``).
PROJECTIONS = ("paper", "exact")


def _a(x):
    return np.asarray(x, dtype=float)


def inflated_radius_mm(flat_width_mm):
    """Radius r of the inflated tube (mm): ``r = L / pi`` (the flat width is half the circumference)."""
    return _a(flat_width_mm) / np.pi


def bend_angle_deg(fold_length_mm, flat_width_mm):
    """Bend angle theta of one wrinkle (deg): ``theta = D pi / L`` (paper, Eq. 1), in degrees."""
    return np.degrees(_a(fold_length_mm) * np.pi / _a(flat_width_mm))


def fold_for_bend_mm(bend_angle_deg_, flat_width_mm):
    """Fold length D (mm) that bends the tube by ``theta`` (deg): ``D = theta L / pi`` (inverse of Eq. 1)."""
    return np.radians(_a(bend_angle_deg_)) * _a(flat_width_mm) / np.pi


def _exact_mask(projection, shape):
    """Boolean array: True where the projection is ``"exact"``. Accepts a string or an array of strings."""
    p = np.asarray(projection)
    if p.dtype.kind in "US":
        bad = ~np.isin(p, PROJECTIONS)
        if np.any(bad):
            raise ValueError(f"planar projection must be one of {PROJECTIONS}, got {np.unique(p[bad]).tolist()}")
        return np.broadcast_to(p == "exact", shape)
    return np.broadcast_to(p.astype(bool), shape)


def planar_turn_angle_deg(bend_angle_deg_, tape_angle_deg, projection="paper"):
    """Turn on the table (deg) of a bend ``theta`` with the tapes at ``phi`` from the horizontal.

    ``projection``: ``"paper"`` gives ``theta cos(phi)`` (the paper's), ``"exact"`` gives
    ``atan(tan(theta) cos(phi))``; a string, or an array of strings (or of booleans, True
    meaning exact) broadcast with the angles.
    """
    theta = np.radians(_a(bend_angle_deg_))
    cphi = np.cos(np.radians(_a(tape_angle_deg)))
    shape = np.broadcast_shapes(theta.shape, cphi.shape, np.shape(projection))
    exact = _exact_mask(projection, shape)
    paper = theta * cphi
    if not np.any(exact):
        return np.degrees(paper)
    return np.degrees(np.where(exact, np.arctan(np.tan(theta) * cphi), paper))


def bend_for_planar_turn_deg(planar_turn_angle_deg_, tape_angle_deg, projection="paper"):
    """Bend angle theta (deg) that shows as ``theta'`` on the table: the inverse of :func:`planar_turn_angle_deg`.

    ``"paper"``: ``theta = theta' / cos(phi)``; ``"exact"``: ``theta = atan(tan(theta') / cos(phi))``.
    NaN where no bend gives that turn (phi = 90 deg, or theta' >= 90 deg).
    """
    tp = np.radians(_a(planar_turn_angle_deg_))
    cphi = np.cos(np.radians(_a(tape_angle_deg)))
    shape = np.broadcast_shapes(tp.shape, cphi.shape, np.shape(projection))
    exact = _exact_mask(projection, shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        paper = np.where(cphi > 1e-12, tp / cphi, np.nan)
        ex = np.where((cphi > 1e-12) & (np.abs(tp) < np.pi / 2), np.arctan(np.tan(tp) / cphi), np.nan)
    return np.degrees(np.where(exact, ex, paper))
