"""Print plates: every printed part, as many as the device needs, arranged on beds of the printer.

Each part stands in its print pose (:mod:`vinedesign.exchange.orient`: on z = 0, footprint centred on
the origin). Footprints grown by ``SPACING_MM`` are packed onto the bed less a ``MARGIN_MM`` border
with trimesh's rectangle packer (a binary space partition, largest footprints first, turned a
quarter turn about z where that packs better); what does not fit goes on the next plate. A plate
is written as a 3MF file whose build items are already where they print, in the slicer's bed
coordinates (origin at the bed's front-left corner), so a slicer slices it as it is. Cast parts
(the rubber sleeves) and bought parts are never on a plate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from vinedesign.device.rules import BED_MARGIN_MM
from vinedesign.errors import InputError
from vinedesign.kit import project
from vinedesign.exchange.threemf import Item, write_3mf

SPACING_MM = 6.0
#: The bed's border left free: the skirt (project.SKIRT_DISTANCE_MM and its line) and the purge
#: line along the front edge (issue 24: with 5 mm the skirt went to x = -5.1 on a 220 mm bed).
#: The design rule printed_parts_fit_the_printer reads the same number (vinedesign.device.rules).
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


def _pack(sheet: np.ndarray, todo: list) -> np.ndarray:
    """Which of ``todo`` = [(name, copy, extent, time)] the packer places on one sheet, and where."""
    from trimesh.path.packing import rectangles_single

    ext = np.array([t[2] + SPACING_MM for t in todo])
    return rectangles_single(ext, size=sheet, shuffle=False, rotate=True)


def _plate(number: int, origin: np.ndarray, todo: list, bounds) -> "Plate":
    plate = Plate(number)
    for (name, copy, e, _), b in zip(todo, bounds):
        lo, hi = np.asarray(b)[0, :2], np.asarray(b)[1, :2]
        turned = not np.allclose(hi - lo, e + SPACING_MM, atol=1e-6)
        m = np.eye(4)
        if turned:
            m[:2, :2] = [[0.0, -1.0], [1.0, 0.0]]
        m[:2, 3] = origin + (lo + hi) / 2
        plate.items.append(Placed(name, copy, m, (float(e[1]), float(e[0])) if turned else (float(e[0]), float(e[1]))))
    return plate


def arrange(bed_xy: tuple[float, float], parts: list[tuple[str, int, np.ndarray]], times_s: dict | None = None,
            max_plate_s: float | None = None) -> list[Plate]:
    """Plates for ``parts`` = [(name, quantity, print-pose vertices)] on a bed of ``bed_xy`` (mm).

    Without ``times_s``: largest footprints first, each plate filled before the next. With
    ``times_s`` (part -> print time of one copy, s) the plates are balanced (issue 24): as few as
    the first way needs (more if a plate would pass ``max_plate_s``), then the copies, longest first,
    each put on the plate with the least time so far where it still fits (and keeps the plate under
    ``max_plate_s``), a new plate where none does -- the longest-processing-time rule of scheduling
    (Graham 1969: within 4/3 of the best balance when nothing else constrains it)."""
    todo = []
    for name, qty, verts in parts:
        ext = verts[:, :2].max(0) - verts[:, :2].min(0)
        t = float((times_s or {}).get(name, 0.0))
        todo += [(name, i + 1, ext, t) for i in range(qty)]
    todo.sort(key=lambda t: (-t[2][0] * t[2][1], t[0], t[1]))
    sheet = np.array(bed_xy, dtype=float) - 2 * MARGIN_MM + SPACING_MM
    origin = np.full(2, MARGIN_MM - SPACING_MM / 2)
    for name, _, e, _ in todo:
        if not _pack(sheet, [(name, 1, e, 0.0)])[1].all():
            # the design rule printed_parts_fit_the_printer refuses such a design at load; this is the last guard
            raise InputError(f"printer.bed_x_mm = {bed_xy[0]:g}: part '{name}' ({e[0]:.1f} x {e[1]:.1f} mm in its "
                             f"print pose) does not fit on the {bed_xy[0]:g} x {bed_xy[1]:g} mm bed less the plates' "
                             f"{MARGIN_MM:g} mm border; valid: a bed of at least {max(e) + 2 * MARGIN_MM:.1f} x "
                             f"{min(e) + 2 * MARGIN_MM:.1f} mm (--printer NAME)")
    groups: list[list] = []
    packed: list = []  # each group's places, from the packing that chose it
    rest = list(todo)
    while rest:  # fill each plate before the next
        bounds, consumed = _pack(sheet, rest)
        groups.append([t for t, c in zip(rest, consumed) if c])
        packed.append(bounds)
        rest = [t for t, c in zip(rest, consumed) if not c]
    if times_s is not None:
        total = sum(t[3] for t in todo)
        n = max(len(groups), math.ceil(total / max_plate_s) if max_plate_s else 1)
        bins: list[list] = [[] for _ in range(n)]
        for item in sorted(todo, key=lambda t: (-t[3], -t[2][0] * t[2][1], t[0], t[1])):
            for b in sorted(bins, key=lambda b: sum(t[3] for t in b)):
                over = max_plate_s is not None and b and sum(t[3] for t in b) + item[3] > max_plate_s
                if not over and _pack(sheet, b + [item])[1].all():
                    b.append(item)
                    break
            else:
                bins.append([item])
        groups = [b for b in bins if b]  # in the order each was checked to fit
        packed = []
        for g in groups:
            bounds, consumed = _pack(sheet, g)  # the same list, in the same order, that was checked to fit
            if not consumed.all():
                raise RuntimeError(f"plate packing: a group checked to fit no longer does ({len(g)} parts)")
            packed.append(bounds)
    # without times the places are those of the packing that filled the plate: a subset packed again
    # may land otherwise (the packer's choices depend on the parts it could not place)
    return [_plate(i + 1, origin, g, bounds) for i, (g, bounds) in enumerate(zip(groups, packed))]


def plate_3mf(plate: Plate, meshes: dict[str, tuple[np.ndarray, np.ndarray]], title: str, printer=None,
              supports: frozenset | set = frozenset()) -> bytes:
    """The plate as 3MF: each copy its own object (print-pose mesh) and build item (its place on the bed).

    With ``printer`` (:class:`~vinedesign.exchange.printer.Printer`) the file is a PrusaSlicer project
    (:mod:`vinedesign.kit.project`) with supports on for the objects of the parts in ``supports``."""
    items = [Item(f"{p.part}_{p.copy}", *meshes[p.part], p.transform,
                  settings={"support_material": "1"} if p.part in supports else None) for p in plate.items]
    config = None if printer is None else project.config_text(project.print_config(printer))
    return write_3mf(items, title, config)
