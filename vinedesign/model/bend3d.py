"""Turns in 3D: each taped wrinkle rotates the tube's heading by the bend angle toward its tape.

Pure numpy; angles in degrees at the interface, lengths in millimetres. Equations, assumptions
and sources: docs/model.md, section "Turns in 3D".

**Body frame.** The tip carries a right-handed orthonormal frame ``F = [t, l, u]`` (columns, in
world coordinates): ``t`` the tube's axis (the heading), ``l`` the device's left, ``u`` its up
(``t x l = u``). In body coordinates ``t = x``, ``l = y``, ``u = z``.

**Tape positions.** A tape sits at the angle ``psi`` round the inflated tube, measured from the
device's left horizontal ``l`` towards its up ``u``; its radial direction is

    rho(psi) = cos(psi) l + sin(psi) u.

The paper's two top tapes at the quarter points, 45 deg above the horizontal, are ``left`` at
``psi = phi`` and ``right`` at ``psi = 180 - phi``; tapes on both layers add ``lower_right`` at
``180 + phi`` and ``lower_left`` at ``360 - phi`` (``phi = tape.angle_deg``).

**One wrinkle.** A wrinkle on the tape at ``psi`` shortens that side (paper, Eq. 1) and bends
the tube by ``theta = D pi / L`` toward the tape: a rotation by ``theta`` about the axis

    a(psi) = t x rho(psi) = cos(psi) u - sin(psi) l          (body: (0, -sin psi, cos psi))

which is perpendicular to the tube's axis and to the tape's radial direction. By Rodrigues'
formula the new heading is ``t' = cos(theta) t + sin(theta) rho``. The whole frame turns with
it: ``F' = F B(psi, theta)`` with ``B`` the body-frame rotation. Since ``a`` is perpendicular to
``t``, ``B`` is the smallest rotation that takes ``t`` to ``t'``: the frame is carried without
twist (discrete parallel transport, the rotation-minimising frame of the centreline). Straight
growth does not turn the frame.

**On a table** the table holds the tube flat (``on_table=True``): after each wrinkle the frame is
laid back on the table: ``t`` projected on the table, ``u`` the world's up again. One wrinkle then turns the heading on the table by

    atan2(sin(theta) cos(psi), cos(theta)) = atan(tan(theta) cos(phi))   (left tape, psi = phi)

exactly vinedesign's ``"exact"`` planar projection (:func:`vinedesign.model.turn.planar_turn_angle_deg`);
the paper's ``theta cos(phi)`` is its first-order form, and is also exactly the vertical
component of the rotation vector ``theta a`` (:func:`rotation_vector_deg`).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from vinedesign.model import turn, turns

#: ``tape.layers`` choices and the tape names each gives, in order.
TAPE_LAYERS = {"top": ("left", "right"), "both": ("left", "right", "lower_right", "lower_left")}
#: The tapes of the bottom layer: the four-tape end-device's bottom inducer set makes their wrinkles.
BOTTOM_TAPES = ("lower_right", "lower_left")

#: World up (z); the table is the plane z = const.
WORLD_UP = np.array([0.0, 0.0, 1.0])


def _a(x):
    return np.asarray(x, dtype=float)


def tape_positions_deg(tape_angle_deg: float, layers: str = "top") -> dict[str, float]:
    """Angle ``psi`` (deg) of each tape round the tube from the device's left horizontal towards its up.

    ``top``: ``left = phi``, ``right = 180 - phi``; ``both`` adds ``lower_right = 180 + phi`` and
    ``lower_left = 360 - phi``. ``phi`` is ``tape.angle_deg`` (the paper's 45 deg).
    """
    if layers not in TAPE_LAYERS:
        raise ValueError(f"tape layers must be one of {tuple(TAPE_LAYERS)}, got {layers!r}")
    phi = float(tape_angle_deg)
    psi = {"left": phi, "right": 180.0 - phi, "lower_right": 180.0 + phi, "lower_left": 360.0 - phi}
    return {name: psi[name] for name in TAPE_LAYERS[layers]}


def tape_radial_body(psi_deg) -> np.ndarray:
    """Radial unit vector of a tape at ``psi`` in body coordinates: ``(0, cos psi, sin psi)``; shape ``(..., 3)``."""
    p = np.radians(_a(psi_deg))
    return np.stack([np.zeros_like(p), np.cos(p), np.sin(p)], axis=-1)


def wrinkle_axis_body(psi_deg) -> np.ndarray:
    """Rotation axis of a wrinkle on the tape at ``psi``, body coordinates: ``x x rho = (0, -sin psi, cos psi)``."""
    p = np.radians(_a(psi_deg))
    return np.stack([np.zeros_like(p), -np.sin(p), np.cos(p)], axis=-1)


def rotation_matrix(axis, angle_deg) -> np.ndarray:
    """Rotation by ``angle_deg`` about the unit ``axis`` (Rodrigues' formula); broadcasts, shape ``(..., 3, 3)``."""
    k = _a(axis)
    k = k / np.linalg.norm(k, axis=-1, keepdims=True)
    ang = np.radians(_a(angle_deg))[..., None, None]
    K = np.zeros(k.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2] = -k[..., 2], k[..., 1]
    K[..., 1, 0], K[..., 1, 2] = k[..., 2], -k[..., 0]
    K[..., 2, 0], K[..., 2, 1] = -k[..., 1], k[..., 0]
    eye = np.broadcast_to(np.eye(3), K.shape)
    return eye + np.sin(ang) * K + (1.0 - np.cos(ang)) * (K @ K)


def wrinkle_rotation_body(psi_deg, bend_deg) -> np.ndarray:
    """Body-frame rotation ``B`` of one wrinkle: ``theta`` about :func:`wrinkle_axis_body`; ``(..., 3, 3)``."""
    return rotation_matrix(wrinkle_axis_body(psi_deg), bend_deg)


def rotation_vector_deg(psi_deg, bend_deg) -> np.ndarray:
    """Rotation vector ``theta a`` of one wrinkle in body coordinates (deg): ``(0, -theta sin psi, theta cos psi)``.

    Its ``u`` (yaw) component ``theta cos(psi)`` is the paper's table turn ``theta cos(phi)``
    for the left tape, exactly; its ``-l`` component ``theta sin(psi)`` is the pitch (nose up).
    """
    return _a(bend_deg)[..., None] * wrinkle_axis_body(psi_deg)


def frame_from_pose(yaw_deg: float, pitch_deg: float, roll_deg: float = 0.0) -> np.ndarray:
    """Body frame ``[t, l, u]`` (columns) of a tip with heading yaw (CCW from +x in the table plane),
    pitch (up positive) and roll (about the heading, right-hand rule; 0: ``l`` horizontal)."""
    y, p = np.radians(yaw_deg), np.radians(pitch_deg)
    t = np.array([np.cos(p) * np.cos(y), np.cos(p) * np.sin(y), np.sin(p)])
    left = np.array([-np.sin(y), np.cos(y), 0.0])
    up = np.cross(t, left)
    F = np.column_stack([t, left, up])
    if roll_deg:
        F = F @ rotation_matrix(np.array([1.0, 0.0, 0.0]), roll_deg)
    return F


def yaw_pitch_deg(heading) -> tuple[float, float]:
    """Yaw (CCW from +x, deg) and pitch (up positive, deg) of a heading vector."""
    h = _a(heading)
    return float(np.degrees(np.arctan2(h[1], h[0]))), float(np.degrees(np.arctan2(h[2], np.hypot(h[0], h[1]))))


def lay_flat(frame: np.ndarray) -> np.ndarray:
    """The frame the table leaves after a wrinkle: the heading projected on the table, the device upright.

    ``t = (t_x, t_y, 0) / |.|``, ``u`` = world up, ``l = u x t``. The table and gravity press the
    tube flat and keep the end-device upright (the paper's experiments); the heading's yaw is kept.
    """
    t = frame[:, 0]
    flat = np.array([t[0], t[1], 0.0])
    n = float(np.linalg.norm(flat))
    if n < 1e-12:
        raise ValueError("the heading is vertical: the table cannot lay it flat")
    flat /= n
    return np.column_stack([flat, np.cross(WORLD_UP, flat), WORLD_UP])


def frames_along(start_frame: np.ndarray, psi_deg: Sequence[float], bend_deg: Sequence[float],
                 on_table: bool = False) -> np.ndarray:
    """Body frame of each of the ``n + 1`` segments of a body with wrinkles on tapes ``psi_deg``
    (deg) bending ``bend_deg`` (deg) each: ``F_k+1 = F_k B(psi_k, theta_k)``; shape ``(n + 1, 3, 3)``.

    ``on_table``: lay the frame flat after every wrinkle (:func:`lay_flat`).
    """
    F = [np.asarray(start_frame, dtype=float)]
    B = wrinkle_rotation_body(np.asarray(psi_deg, float), np.asarray(bend_deg, float))
    for k in range(len(psi_deg)):
        nxt = F[-1] @ B[k]
        F.append(lay_flat(nxt) if on_table else nxt)
    return np.stack(F)


def centreline_mm(start_xyz, frames: np.ndarray, lengths_mm: Sequence[float]) -> np.ndarray:
    """Centreline vertices (start, each wrinkle, tip) of segments along ``frames[:, :, 0]``; ``(n + 2, 3)``."""
    steps = np.asarray(lengths_mm, float)[:, None] * frames[:, :, 0]
    p0 = np.asarray(start_xyz, float)
    return np.vstack([p0, p0 + np.cumsum(steps, axis=0)])


def table_turn_deg(psi_deg, bend_deg) -> np.ndarray:
    """Exact turn on the table (deg, CCW positive) of one wrinkle on the tape at ``psi`` from a flat frame.

    ``atan2(sin(theta) cos(psi), cos(theta))``: the heading ``cos(theta) t + sin(theta) rho``
    projected on the table. Equal to ``planar_turn_angle_deg(theta, phi, "exact")`` for the left
    tape (``psi = phi``) and its negative for the right one (``psi = 180 - phi``).
    """
    th, p = np.radians(_a(bend_deg)), np.radians(_a(psi_deg))
    return np.degrees(np.arctan2(np.sin(th) * np.cos(p), np.cos(th)))


def calibrated_bend_deg(planar_turn_deg, tape_angle_deg, projection: str = "paper"):
    """Bend angle (deg) of a wrinkle whose turn on the table is ``planar_turn_deg``.

    The calibration lives in planar degrees (it is fitted to turns measured on a table); in 3D
    it carries over by inverting the design's planar projection
    (:func:`vinedesign.model.turn.bend_for_planar_turn_deg`): ``theta = theta' / cos(phi)``
    (paper) or ``atan(tan(theta') / cos(phi))`` (exact).
    """
    return turn.bend_for_planar_turn_deg(planar_turn_deg, tape_angle_deg, projection)


def bend_by_streak_deg(nominal_planar_deg: float, factor: float, streak_decrement_deg: float,
                       tape_angle_deg: float, projection: str, max_streak: int) -> np.ndarray:
    """Bend angle (deg) of a wrinkle preceded by ``s = 0 .. max_streak`` wrinkles on the same tape.

    The planar turn model (:func:`vinedesign.model.turns.expected_turn_angle_deg`:
    ``nominal x factor - decrement x s``, clipped at 0) carried to 3D by :func:`calibrated_bend_deg`.
    The streak counts wrinkles on the *same tape* (the material shift builds on the tape being
    used; docs/model.md).
    """
    s = np.arange(int(max_streak) + 1)
    planar = np.maximum(0.0, turns.expected_turn_angle_deg(nominal_planar_deg, factor, streak_decrement_deg, s))
    return np.nan_to_num(calibrated_bend_deg(planar, tape_angle_deg, projection), nan=0.0)


#: For each wrinkle, how many wrinkles immediately before it were on the same tape.
same_tape_streaks = turns.streaks


def bend_directions_body(psi_deg, bend_deg) -> np.ndarray:
    """Unit heading after one wrinkle from ``t = x`` on each tape, body coordinates; ``(..., 3)``."""
    return wrinkle_rotation_body(psi_deg, bend_deg)[..., :, 0]
