"""Print plates: every printed part, as many as the device needs, arranged on beds of the printer.

Each part stands in its print pose (:mod:`vinedesign.kit.orient`: on z = 0, footprint centred on
the origin). Footprints grown by ``SPACING_MM`` are packed onto the bed less a ``MARGIN_MM`` border
with trimesh's rectangle packer (a binary space partition, largest footprints first, turned a
quarter turn about z where that packs better); what does not fit goes on the next plate. A plate
is written as a 3MF file whose build items are already where they print, in the slicer's bed
coordinates (origin at the bed's front-left corner), so a slicer slices it as it is. Cast parts
(the rubber sleeves) and bought parts are never on a plate.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vinedesign.device.rules import BED_MARGIN_MM
from vinedesign.errors import InputError
from vinedesign.kit.threemf import Item, write_3mf

SPACING_MM = 6.0
MARGIN_MM = BED_MARGIN_MM


@dataclass
class Placed:
    part: str
    copy: int
    transform: np.ndarray  # print pose -> bed
    footprint_mm: tuple[float, float]


@dataclass
class Plate:
    number: int
    items: list[Placed] = field(default_factory=list)

    @property
    def filename(self) -> str:
        return f"plate_{self.number}.3mf"


def arrange(bed_xy: tuple[float, float], parts: list[tuple[str, int, np.ndarray]]) -> list[Plate]:
    """Plates for ``parts`` = [(name, quantity, print-pose vertices)] on a bed of ``bed_xy`` (mm)."""
    from trimesh.path.packing import rectangles_single

    todo = []
    for name, qty, verts in parts:
        ext = verts[:, :2].max(0) - verts[:, :2].min(0)
        todo += [(name, i + 1, ext) for i in range(qty)]
    todo.sort(key=lambda t: (-t[2][0] * t[2][1], t[0], t[1]))
    sheet = np.array(bed_xy, dtype=float) - 2 * MARGIN_MM + SPACING_MM
    origin = np.full(2, MARGIN_MM - SPACING_MM / 2)
    plates = []
    while todo:
        ext = np.array([t[2] + SPACING_MM for t in todo])
        bounds, consumed = rectangles_single(ext, size=sheet, shuffle=False, rotate=True)
        if not consumed.any():
            name, _, e = todo[0]
            # the design rule printed_parts_fit_the_printer refuses such a design at load; this is the last guard
            raise InputError(f"printer.bed_x_mm = {bed_xy[0]:g}: part '{name}' ({e[0]:.1f} x {e[1]:.1f} mm in its "
                             f"print pose) does not fit on the {bed_xy[0]:g} x {bed_xy[1]:g} mm bed less the plates' "
                             f"{MARGIN_MM:g} mm border; valid: a bed of at least {e.max() + 2 * MARGIN_MM:.1f} x "
                             f"{e.min() + 2 * MARGIN_MM:.1f} mm (--printer NAME)")
        plate = Plate(len(plates) + 1)
        for (name, copy, e), b in zip([t for t, c in zip(todo, consumed) if c], bounds):
            lo, hi = np.asarray(b)[0, :2], np.asarray(b)[1, :2]
            turned = not np.allclose(hi - lo, e + SPACING_MM, atol=1e-6)
            m = np.eye(4)
            if turned:
                m[:2, :2] = [[0.0, -1.0], [1.0, 0.0]]
            m[:2, 3] = origin + (lo + hi) / 2
            plate.items.append(Placed(name, copy, m, (float(e[1]), float(e[0])) if turned else (float(e[0]),
                                                                                                    float(e[1]))))
        plates.append(plate)
        todo = [t for t, c in zip(todo, consumed) if not c]
    return plates


def plate_3mf(plate: Plate, meshes: dict[str, tuple[np.ndarray, np.ndarray]], title: str) -> bytes:
    """The plate as 3MF: each copy its own object (print-pose mesh) and build item (its place on the bed)."""
    items = [Item(f"{p.part}_{p.copy}", *meshes[p.part], p.transform) for p in plate.items]
    return write_3mf(items, title)
