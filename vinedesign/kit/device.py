"""The one adapter through which the kit reads the rest of vinedesign.

Issue 10 (one derived ``Device`` per design) moves part builds and positions; the kit only needs
what is named here, so re-pointing it is a change to this module alone.
"""

from __future__ import annotations

from vinedesign.assembly import STATES, assemble, check_assembly, state  # noqa: F401
from vinedesign.assembly.assemble import Assembly, Instance  # noqa: F401
from vinedesign.assembly.export import colour_of  # noqa: F401
from vinedesign.controller.config import DEFAULT_PINS, default_pin_map  # noqa: F401
from vinedesign.design import Design  # noqa: F401
from vinedesign.device import derive, load_design  # noqa: F401
from vinedesign.parts import PARTS, PartSpec, fit_coupon, marker_mount  # noqa: F401
from vinedesign.parts import frame_split
from vinedesign.sizes.frame import servo_pocket_bounds  # noqa: F401
from vinedesign.parts.frame_split import PIECES as FRAME_PIECES  # noqa: F401


def layout(design):
    """The design's layout (its device's)."""
    return derive(design).layout


def frame_joint(design):
    return frame_split.frame_joint(derive(design))


def clamp_nut_traps(design):
    return frame_split.clamp_nut_traps(derive(design))


def joint_hardware(design):
    return frame_split.joint_hardware(derive(design))


def motor_clamp_dims(design):
    return derive(design).motor_clamp


def marker_mount_dims(design):
    return derive(design).marker_mount


def marker_mount_screws(dims):
    return marker_mount.screw_points(dims)


def sleeve_dims(design):
    return derive(design).sleeve


def tape_guide_dims(design):
    return derive(design).tape_guide

#: Parts that are cast rather than printed (they get an STL for reference and the mould is printed).
CAST_PARTS = {"rubber_sleeve"}


def part_specs() -> dict[str, PartSpec]:
    return {p.name: p for p in PARTS}


