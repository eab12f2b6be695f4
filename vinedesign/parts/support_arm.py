"""The wrinkle inducer's support arms (two, identical, at the tapes' positions).

The paper: "two support arms on the left and right sides ... the support arms lift the
uninflated portion of the tube off the roller surface". Each arm lies between the tube and its
tape; the tube rests on the arm's top face, whose tip corner lifts the fold: its height above
the nip plane in the induced state is the model's ``support_arm_tip_lift_mm``
(:mod:`vinedesign.model.fold`), measured on the posed mesh by ``vinedesign check``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from vinedesign.kernel import Kernel, Solid
from vinedesign.parts.pivot_bar import build_pivot_bar

if TYPE_CHECKING:
    from vinedesign.device import Device

PART = "support_arm"


def build(device: "Device") -> Solid:
    """Top face in z = 0 through the pivot axis, body below, tip at +y."""
    return build_pivot_bar(Kernel(PART, device.chord_error_mm), device.support_arm)
