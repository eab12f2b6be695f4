"""The fit-test coupon: print it first, find the clearance your printer needs, set ``print_fit.clearance_mm``.

Two small parts, printed together on their own plate (``fit_test.3mf``):

* ``fit_coupon``: a strip with two rows of bores at the graded clearances
  :data:`CLEARANCES_MM`, smallest first from the notched end: round bores for the pins
  (``frame.fastener_diameter_mm`` + 2 x clearance, circumscribed like every bore of the device)
  and hexagon bores for the roller hubs (``rollers.hub_hex_across_flats_mm`` + 2 x clearance
  across flats, like the side gears' bores);
* ``fit_coupon_key``: a bar carrying a printed round pin of the nominal pin diameter and a
  printed hexagon hub of the nominal across-flats size, standing up.

Try the steel pin and the key's round pin in each round bore, and the key's hexagon in each
hexagon bore: the smallest clearance that slides in and turns freely (round) or slides without
forcing (hexagon) is the one to set. Both parts print flat, no overhangs.
"""

from __future__ import annotations

import math

from vinedesign.design import Design
from vinedesign.kernel import Kernel, Solid
from vinedesign.sizes.fit_coupon import CLEARANCES_MM, coupon_dims
from vinedesign.sizes.gear import hexagon

PART = "fit_coupon"
KEY = "fit_coupon_key"
THICKNESS_MM = 5.0


def build(design: Design) -> Solid:
    """The bore strip: z = 0 on the bed, x along the row."""
    d = coupon_dims(design)
    k = Kernel(PART, design.print_fit.chord_error_mm)
    strip = k.box((d.length_mm, d.width_mm, THICKNESS_MM), step="strip")
    cuts = []
    for i, c in enumerate(CLEARANCES_MM):
        x = d.centre_x_mm(i)
        cuts.append(k.hole(d.pin_diameter_mm / 2 + c, THICKNESS_MM + 2, step="round bore").translate(
            (x, d.pin_row_y_mm, -1.0)))
        cuts.append(k.extrude([hexagon(d.hex_across_flats_mm + 2 * c)], THICKNESS_MM + 2, step="hexagon bore")
                    .translate((x, d.hex_row_y_mm, -1.0)))
    # the notch marks the smallest clearance's end
    cuts.append(k.box((2.0, 2.0, THICKNESS_MM + 2), step="notch").rotate((0, 0, 45)).translate((0, d.width_mm / 2 - 1.4,
                                                                                               -1.0)))
    return strip.difference(*cuts, step="cut bores")


def build_key(design: Design) -> Solid:
    """The key: a bar with the nominal round pin and hexagon hub standing on it."""
    d = coupon_dims(design)
    k = Kernel(KEY, design.print_fit.chord_error_mm)
    corner = d.hex_across_flats_mm / math.sqrt(3.0)
    length = 2 * corner + d.pin_diameter_mm + 3 * d.wall_mm + 4.0
    width = 2 * corner + 2 * d.wall_mm
    bar = k.box((length, width, 3.0), step="bar").translate((0, -width / 2, 0))
    hexa = k.extrude([hexagon(d.hex_across_flats_mm)], THICKNESS_MM + 0.1, step="hexagon hub").translate(
        (d.wall_mm + corner, 0, 2.9))
    pin = k.cylinder(d.pin_diameter_mm / 2, THICKNESS_MM + 1.1, step="round pin").translate(
        (length - d.wall_mm - d.pin_diameter_mm / 2 - 2.0, 0, 2.9))
    return k.union_all([bar, hexa, pin], step="key")
