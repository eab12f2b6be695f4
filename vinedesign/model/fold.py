"""Fold length D from the wrinkle inducer's geometry.

Pure numpy: every function takes floats or arrays (broadcast together) and never touches the
mesh kernel. Angles are in degrees, lengths in millimetres.

Geometry (the fixed convention of docs/design-file.md and docs/model.md): the flat tube lies
in the nip plane z = 0 and moves along +y; the uninflated side is y < 0. Each support arm is a
bar whose *top face* contains its pivot axis (along x, at ``y = pivot_y``, ``z = pivot_z``);
the arm points from the pivot towards +y (towards the nip), ``support_arm_length_mm`` to its
tip, with its thickness below the top face. In standby it makes ``rest_angle_deg`` with the nip
plane (positive: tip up), induced ``rest_angle_deg + rotation_deg``.

The fold model (vinedesign's; the paper only says "a 15-degree rotation of the wrinkle
inducer arm ... produces a precise 18 mm fold" and "longer support arms or bigger turning
angles create larger wrinkles"):

* The tube rests on the top face, so its taped face (the one facing the tape, under the tube)
  is lifted to the height of the top-face tip corner,
  ``h = pivot_z + L_arm sin(rest + rotation)`` (the support-arm tip lift).
* The tape runs flat under the tube: its adhesive face meets the tube's taped face at the nip,
  which lies one wall thickness ``w`` below the nip plane (the nip plane is the mid-plane of
  the flattened two-wall tube). So the taped face rises ``h + w`` above the tape.
* The bonding arm tapes the foot of the lifted loop (P1 to P2 in the paper's Fig. 8) to the
  tape, leaving a narrow fin whose two legs each rise the loop's height: the fold length is
  ``D = h + w`` and the taped side is shortened by ``2 D`` (the paper's "reduces the linear
  distance between two points by 2D").
* The arm's thickness does not enter D: it lies below the top face, on the far side from the
  tube, and the top-face tip corner is the arm's highest point whenever the arm is tipped up
  (``rest + rotation`` in (0, 90] deg). It enters only the mesh (and the cross-check measures
  exactly that top-face corner).
* The fold is assumed to be drawn freely from upstream while the rollers hold the nip (the
  rollers stand still during induction), and the PVC not to stretch (the paper: "the PVC tube
  material has very little stretch, the length is conserved").

For the reference design (L_arm = 70 mm, rotation 15 deg, rest 0, pivot_z 0, w = 0.1 mm):
h = 18.117 mm, D = 18.217 mm, the paper's "15 degrees gives 18 mm".
"""

from __future__ import annotations

import numpy as np


def _a(x):
    return np.asarray(x, dtype=float)


def support_arm_angle_deg(rest_angle_deg, rotation_deg, induced=True):
    """Angle of the support arm to the nip plane (deg): ``rest + rotation`` induced, ``rest`` in standby."""
    rest = _a(rest_angle_deg)
    return rest + _a(rotation_deg) if induced else rest + 0.0 * _a(rotation_deg)


def support_arm_tip_lift_mm(support_arm_length_mm, pivot_z_mm, rest_angle_deg, rotation_deg, induced=True):
    """Height of the support arm's top-face tip corner above the nip plane (mm).

    ``pivot_z + L_arm sin(rest + rotation)`` in the induced state (``induced=False``: standby,
    ``pivot_z + L_arm sin(rest)``). The pivot axis lies in the top face, so the top-face tip
    corner moves on a circle of radius L_arm about the pivot. This is the number the posed
    end-device mesh is checked against (the same corner, measured on the mesh).
    """
    angle = np.radians(support_arm_angle_deg(rest_angle_deg, rotation_deg, induced))
    return _a(pivot_z_mm) + _a(support_arm_length_mm) * np.sin(angle)


def support_arm_tip_y_mm(support_arm_length_mm, pivot_y_mm, rest_angle_deg, rotation_deg, induced=True):
    """Position of the top-face tip corner along the feed direction, from the nip line (mm).

    ``pivot_y + L_arm cos(rest + rotation)``; negative means upstream of the nip, where it must stay.
    """
    angle = np.radians(support_arm_angle_deg(rest_angle_deg, rotation_deg, induced))
    return _a(pivot_y_mm) + _a(support_arm_length_mm) * np.cos(angle)


def support_arm_max_tip_y_mm(support_arm_length_mm, pivot_y_mm, rest_angle_deg, rotation_deg):
    """Furthest downstream the tip corner gets over the whole stroke from standby to induced (mm).

    ``cos`` is largest at the angle of the stroke closest to 0 deg, so the tip is furthest
    downstream at ``clip(0, rest, rest + rotation)``.
    """
    rest = _a(rest_angle_deg)
    closest = np.clip(0.0, rest, rest + _a(rotation_deg))
    return _a(pivot_y_mm) + _a(support_arm_length_mm) * np.cos(np.radians(closest))


def support_arm_x_mm(flat_width_mm, tape_angle_deg):
    """Distance of each support arm (and its tape) from the tube's centre line across the flat tube (mm).

    A point at angle ``phi`` from the horizontal, measured from the flat tube's edge round the
    inflated circle of radius ``r = L / pi``, lies at arc ``r phi = L phi / pi`` from the edge,
    so at ``|x| = L / 2 - L phi / pi`` from the centre line: ``L / 4`` for the paper's 45 deg.
    The two arms sit at ``x = +/- support_arm_x_mm``.
    """
    L = _a(flat_width_mm)
    return L / 2.0 - L * np.radians(_a(tape_angle_deg)) / np.pi


def fold_length_mm(support_arm_length_mm, pivot_z_mm, rest_angle_deg, rotation_deg, wall_thickness_mm):
    """Fold length D of one wrinkle (mm): ``D = pivot_z + L_arm sin(rest + rotation) + w``.

    The support-arm tip lift (:func:`support_arm_tip_lift_mm`) plus one tube wall thickness
    ``w`` (the taped face lies ``w`` below the nip plane at the nip). See the module docstring
    for the assumptions. Source: vinedesign's geometric model, anchored on the paper's
    "a 15-degree rotation ... produces a precise 18 mm fold".
    """
    return support_arm_tip_lift_mm(support_arm_length_mm, pivot_z_mm, rest_angle_deg, rotation_deg) + _a(
        wall_thickness_mm
    )


def max_fold_length_mm(flat_width_mm):
    """Longest fold the tube can take (mm, exclusive): ``L / 2``, where the bend angle reaches 90 deg.

    At ``D = L / 2`` the bend ``theta = D pi / L`` is 90 deg: the tube would fold back across
    its own diameter, the kink model stops describing a turn and the exact planar projection
    ``atan(tan(theta) cos(phi))`` is undefined. vinedesign's limit; the paper is silent.
    """
    return _a(flat_width_mm) / 2.0
