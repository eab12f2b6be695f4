"""The bonding arms (two, one under each tape): they press the tape onto the fold.

The paper: "The bonding arm is placed beneath the outer face to control the adhesion between
the tube and the tape ... the bonding arm compresses inward to secure the wrinkle in place."
Each arm points upstream from its pivot (downstream of the fold, just before the lower roller);
its pad face (the face line, on top when placed) rises to the nip plane when pressed. It turns
opposite to the support arms, driven from the same servo by the coupler linkage
(:mod:`vinedesign.model.linkage`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from vinedesign.kernel import Kernel, Solid
from vinedesign.parts.pivot_bar import build_pivot_bar

if TYPE_CHECKING:
    from vinedesign.device import Device

PART = "bonding_arm"


def build(device: "Device") -> Solid:
    return build_pivot_bar(Kernel(PART, device.chord_error_mm), device.bonding_arm)
