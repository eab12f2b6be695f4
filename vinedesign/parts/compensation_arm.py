"""The compensation arms (one per tape): they press a tape onto the tube before a wrinkle.

The paper: "When creating a directional turn, the compensation mechanism first activates on the
non-wrinkle side ... A dedicated control arm presses down to bond the tape directly to the tube
surface along its natural path before any wrinkle is formed." Either side can be the wrinkle
side, so there is one arm per tape, each on its own servo. Each arm points downstream from its
pivot above the tube; pressing turns it clockwise (seen from +x) so its pad face, the underside,
comes down onto the tube over its tape.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from vinedesign.kernel import Kernel, Solid
from vinedesign.parts.pivot_bar import build_pivot_bar

if TYPE_CHECKING:
    from vinedesign.device import Device

PART = "compensation_arm"


def build(device: "Device") -> Solid:
    """Pad face in z = 0 through the pivot axis, body above."""
    return build_pivot_bar(Kernel(PART, device.chord_error_mm), device.compensation_arm)
