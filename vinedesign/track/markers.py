"""The marker layout of the table: ArUco markers at known table positions and one on the tip.

World frame (the table's): millimetres, x along the 4000 mm side, y along the 2000 mm side, z up,
the table plane at z = 0; a heading is in degrees counter-clockwise from +x (as the planner's).

A marker's ``size_mm`` is the side of its black square (the ArUco convention: border bits
included, the white quiet zone around it excluded). Corner order is OpenCV's: top-left,
top-right, bottom-right, bottom-left of the marker image; the marker's +x axis runs from its left
edge to its right edge, its +y axis from its bottom edge to its top edge. A table marker lies with
its +x along the table's +x. The tip marker lies on top of the end-device, at
``tip_marker_height_mm`` above the table, with its +x along the tube's heading, its centre
``tip_marker_offset_mm`` along the heading from the tip point (negative: behind the tip).

Pure numpy: OpenCV is imported only by :func:`write_marker_sheet` (and matplotlib for a PDF).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from vinedesign.errors import InputError
from vinedesign.inputs import number
from vinedesign.inputs import read_json
from vinedesign.limits import check_path_length

#: ArUco dictionaries the layout may name, with how many markers each holds (ids 0 .. n - 1) and
#: the marker's side in cells (data bits plus one border bit on each side).
DICTIONARIES = {
    "DICT_4X4_50": (50, 6), "DICT_4X4_100": (100, 6), "DICT_4X4_250": (250, 6), "DICT_4X4_1000": (1000, 6),
    "DICT_5X5_50": (50, 7), "DICT_5X5_100": (100, 7), "DICT_5X5_250": (250, 7), "DICT_5X5_1000": (1000, 7),
    "DICT_6X6_50": (50, 8), "DICT_6X6_100": (100, 8), "DICT_6X6_250": (250, 8), "DICT_6X6_1000": (1000, 8),
    "DICT_APRILTAG_36h11": (587, 8),
}
#: Width of the white quiet zone printed and rendered round every marker, in marker cells.
QUIET_CELLS = 1.5
#: Bounds of the layout's numbers (mm): far beyond any table this tool plans on.
MAX_SIZE_MM = 1000.0
MAX_COORD_MM = 100000.0


@dataclass(frozen=True)
class TableMarker:
    """One marker lying on the table, its centre at (x_mm, y_mm), +x along the table's +x."""

    id: int
    x_mm: float
    y_mm: float
    size_mm: float = 120.0


def _default_table_markers() -> tuple[TableMarker, ...]:
    # In the 180 mm squares at the corners of the 4000 x 2000 mm work area, where a planned body
    # rarely goes: the 120 mm marker and its 30 mm quiet zone end exactly at the table's edges.
    return (TableMarker(0, 90.0, 90.0), TableMarker(1, 3910.0, 90.0), TableMarker(2, 3910.0, 1910.0),
            TableMarker(3, 90.0, 1910.0))


@dataclass(frozen=True)
class MarkerLayout:
    """The table's markers and the tip's marker (see the module docstring for frames and conventions)."""

    dictionary: str = "DICT_4X4_50"
    table_markers: tuple[TableMarker, ...] = field(default_factory=_default_table_markers)
    tip_marker_id: int = 10
    tip_marker_size_mm: float = 100.0
    tip_marker_height_mm: float = 110.0
    tip_marker_offset_mm: float = -60.0
    min_table_markers: int = 3

    def table_marker(self, marker_id: int) -> TableMarker | None:
        return next((m for m in self.table_markers if m.id == marker_id), None)

    def tip_marker_centre(self, x_mm: float, y_mm: float, heading_deg: float) -> tuple[float, float]:
        """Centre of the tip marker (table mm) for a tip pose: tip + offset * heading unit vector."""
        h = math.radians(heading_deg)
        return x_mm + self.tip_marker_offset_mm * math.cos(h), y_mm + self.tip_marker_offset_mm * math.sin(h)

    def as_dict(self) -> dict:
        d = asdict(self)
        d["table_markers"] = [asdict(m) for m in self.table_markers]
        return d


def marker_corners_mm(x_mm: float, y_mm: float, size_mm: float, heading_deg: float = 0.0) -> np.ndarray:
    """The four corners (4, 2) of a square marker in OpenCV's order (top-left, top-right,
    bottom-right, bottom-left) in the plane it lies in: centre (x, y), +x axis at ``heading_deg``
    CCW from the plane's +x. Closed form: centre + R(heading) @ (+-s/2, +-s/2)."""
    h = s = size_mm / 2.0
    local = np.array([[-s, h], [s, h], [s, -h], [-s, -h]])
    c, si = math.cos(math.radians(heading_deg)), math.sin(math.radians(heading_deg))
    rot = np.array([[c, -si], [si, c]])
    return local @ rot.T + np.array([x_mm, y_mm])


def _bad(key: str, value, rule: str, valid: str) -> InputError:
    return InputError(f"marker layout {key} = {value!r}: {rule}; valid: {valid}")


def _number(d: dict, key: str, where: str, lo: float, hi: float, *, positive=False, integer=False):
    valid = f"a {'positive ' if positive else ''}{'whole ' if integer else ''}number in [{lo:g}, {hi:g}]"
    v = number(f"{where}{key}", d[key], lo=lo, hi=hi, positive=positive, whole=integer, text_ok=False, valid=valid,
               fail=_bad)
    return int(v) if integer else v


def layout_from_dict(data, source: str = "layout") -> MarkerLayout:
    """A validated :class:`MarkerLayout` from a JSON object; :class:`InputError` names the key."""
    if not isinstance(data, dict):
        raise _bad("(whole file)", type(data).__name__, "is not a JSON object", "an object with the keys of default_layout()")
    d = MarkerLayout().as_dict()
    unknown = sorted(set(data) - set(d))
    if unknown:
        raise _bad(unknown[0], data[unknown[0]], "is not a layout key", ", ".join(sorted(d)))
    d.update(data)
    if d["dictionary"] not in DICTIONARIES:
        raise _bad("dictionary", d["dictionary"], "is not a known ArUco dictionary", ", ".join(DICTIONARIES))
    n_ids = DICTIONARIES[d["dictionary"]][0]
    markers = d["table_markers"]
    if not isinstance(markers, list) or len(markers) < 3:
        raise _bad("table_markers", markers if not isinstance(markers, list) else f"{len(markers)} markers",
                   "needs at least 3 markers (the camera pose needs 3)", "a list of {id, x_mm, y_mm, size_mm} objects")
    table = []
    for i, m in enumerate(markers):
        where = f"table_markers[{i}]."
        if not isinstance(m, dict) or not {"id", "x_mm", "y_mm"} <= set(m):
            raise _bad(f"table_markers[{i}]", m, "is not an object with id, x_mm, y_mm", "{id, x_mm, y_mm, size_mm}")
        extra = sorted(set(m) - {"id", "x_mm", "y_mm", "size_mm"})
        if extra:
            raise _bad(where + extra[0], m[extra[0]], "is not a table marker key", "id, x_mm, y_mm, size_mm")
        m = {"size_mm": 120.0, **m}
        table.append(TableMarker(_number(m, "id", where, 0, n_ids - 1, integer=True),
                                 _number(m, "x_mm", where, -MAX_COORD_MM, MAX_COORD_MM),
                                 _number(m, "y_mm", where, -MAX_COORD_MM, MAX_COORD_MM),
                                 _number(m, "size_mm", where, 0, MAX_SIZE_MM, positive=True)))
    ids = [m.id for m in table]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        raise _bad("table_markers", ids, f"id {dup[0]} is used twice", "distinct ids")
    tip_id = _number(d, "tip_marker_id", "", 0, n_ids - 1, integer=True)
    if tip_id in ids:
        raise _bad("tip_marker_id", tip_id, "is also a table marker's id", f"an id of {d['dictionary']} not in {ids}")
    min_table = _number(d, "min_table_markers", "", 3, len(table), integer=True)
    return MarkerLayout(
        dictionary=d["dictionary"], table_markers=tuple(table), tip_marker_id=tip_id,
        tip_marker_size_mm=_number(d, "tip_marker_size_mm", "", 0, MAX_SIZE_MM, positive=True),
        tip_marker_height_mm=_number(d, "tip_marker_height_mm", "", 0, 2000.0),
        tip_marker_offset_mm=_number(d, "tip_marker_offset_mm", "", -MAX_SIZE_MM, MAX_SIZE_MM),
        min_table_markers=min_table)


def default_layout() -> MarkerLayout:
    """Four 120 mm table markers (ids 0..3) on the corners' margin, a 100 mm tip marker (id 10)
    110 mm above the table and 60 mm behind the tip (docs/tracking.md says why these sizes)."""
    return MarkerLayout()


def load_layout(path: str | Path) -> MarkerLayout:
    """Read and validate a layout JSON file (the keys of :meth:`MarkerLayout.as_dict`)."""
    data = read_json(path, "marker layout", "calibration", "a JSON object as written by save_layout")
    return layout_from_dict(data, str(path))


def save_layout(layout: MarkerLayout, path: str | Path) -> None:
    Path(path).write_text(json.dumps(layout.as_dict(), indent=2) + "\n", encoding="utf-8")


# ---------------------------------------------------------------- the printable sheet

#: Page of the PDF sheet (mm): A4 portrait, enlarged when a marker does not fit.
A4_MM = (210.0, 297.0)
SHEET_MARGIN_MM = 15.0
SCALE_BAR_MM = 100.0
#: Finest PNG sheet: five A4 pages side by side at 400 dpi are 77 MB of pixels in memory.
MAX_SHEET_DPI = 400


def marker_image(layout: MarkerLayout, marker_id: int, px_per_cell: int = 10):
    """The marker's black square as a uint8 image (white 255, black 0), ``px_per_cell`` per cell."""
    import cv2  # deferred: only drawing needs OpenCV

    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, layout.dictionary))
    cells = DICTIONARIES[layout.dictionary][1]
    return cv2.aruco.generateImageMarker(dictionary, int(marker_id), cells * px_per_cell, borderBits=1)


def sheet_markers(layout: MarkerLayout) -> list[tuple[int, float, str]]:
    """(id, size_mm, label) of every marker the sheet prints: the table's, then the tip's."""
    rows = [(m.id, m.size_mm, f"table marker id {m.id}: {m.size_mm:g} mm, centre at x {m.x_mm:g}, y {m.y_mm:g} mm")
            for m in layout.table_markers]
    rows.append((layout.tip_marker_id, layout.tip_marker_size_mm,
                 f"tip marker id {layout.tip_marker_id}: {layout.tip_marker_size_mm:g} mm, +x along the heading, "
                 f"{layout.tip_marker_height_mm:g} mm up"))
    return rows


def page_size_mm(size_mm: float) -> tuple[float, float]:
    """The page of one marker: A4, or larger when the marker, its quiet zone and the scale bar do not fit."""
    need_w = size_mm * (1 + 0.5) + 2 * SHEET_MARGIN_MM
    need_h = size_mm * (1 + 0.5) + 2 * SHEET_MARGIN_MM + 45.0
    return max(A4_MM[0], need_w, SCALE_BAR_MM + 2 * SHEET_MARGIN_MM), max(A4_MM[1], need_h)


def write_marker_sheet(layout: MarkerLayout, path: str | Path, *, dpi: int = 300) -> dict:
    """Write the printable markers at true scale.

    ``.pdf``: one page per marker (A4, larger if a marker needs it), the marker with its white
    quiet zone, its id and size, and a 100 mm scale bar to check the print (print at 100 %, no
    "fit to page"). ``.png``: the same pages side by side in one image at ``dpi`` with the DPI in
    its metadata, so that one pixel is 25.4 / dpi mm. Returns {path, pages, page_mm, dpi}.
    """
    check_path_length("--sheet", path)
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".pdf", ".png"):
        raise InputError(f"--sheet = {str(path)!r}: the sheet is written as PDF or PNG; valid: a file name ending .pdf or .png")
    if not isinstance(dpi, int) or isinstance(dpi, bool) or not 50 <= dpi <= MAX_SHEET_DPI:
        raise InputError(f"sheet dpi = {dpi!r}: is outside [50, {MAX_SHEET_DPI}]; valid: a whole number of dots per inch, e.g. 300")
    rows = sheet_markers(layout)
    pages = [page_size_mm(size) for _, size, _ in rows]
    if not path.parent.is_dir():
        raise InputError(f"--sheet = {str(path)!r}: the folder {str(path.parent)!r} does not exist; valid: a file in an existing folder")
    if path.exists() and not path.is_file():
        raise InputError(f"--sheet = {str(path)!r}: exists and is not a regular file; valid: a new file or one to replace")
    # written beside the target and renamed over it: a failed write leaves an old sheet whole
    staging = path.with_name(f".{path.name}.vinedesign-staging{suffix}")
    try:
        if suffix == ".pdf":
            _write_pdf(layout, rows, pages, staging)
        else:
            _write_png(layout, rows, pages, staging, dpi)
        os.replace(staging, path)
    finally:
        staging.unlink(missing_ok=True)
    return {"path": str(path), "pages": len(rows), "page_mm": [list(p) for p in pages], "dpi": dpi if suffix == ".png" else None}


def _write_pdf(layout, rows, pages, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.backends.backend_pdf import PdfPages
    from matplotlib.figure import Figure

    with PdfPages(path) as pdf:
        for (mid, size, label), (w, h) in zip(rows, pages):
            fig = Figure(figsize=(w / 25.4, h / 25.4))
            ax = fig.add_axes((0, 0, 1, 1))
            ax.set_xlim(0, w)
            ax.set_ylim(0, h)
            ax.set_axis_off()
            x0, y_top = (w - size) / 2, h - SHEET_MARGIN_MM - 0.25 * size
            ax.imshow(marker_image(layout, mid), cmap="gray", vmin=0, vmax=255, interpolation="nearest",
                      extent=(x0, x0 + size, y_top - size, y_top))
            ax.text(w / 2, y_top - size - 0.25 * size - 8, label, ha="center", va="top", fontsize=8)
            yb = y_top - size - 0.25 * size - 25
            xb = (w - SCALE_BAR_MM) / 2
            ax.plot([xb, xb + SCALE_BAR_MM], [yb, yb], color="black", linewidth=1.5, solid_capstyle="butt")
            for x in (xb, xb + SCALE_BAR_MM):
                ax.plot([x, x], [yb - 3, yb + 3], color="black", linewidth=1.0)
            ax.text(w / 2, yb - 4, f"{SCALE_BAR_MM:g} mm: measure this bar; print at 100 % (no fit to page)",
                    ha="center", va="top", fontsize=7)
            ax.set_aspect("auto")
            pdf.savefig(fig)


def _write_png(layout, rows, pages, path: Path, dpi: int) -> None:
    import cv2
    from PIL import Image

    px = dpi / 25.4
    heights = [round(h * px) for _, h in pages]
    widths = [round(w * px) for w, _ in pages]
    sheet = np.full((max(heights), sum(widths)), 255, np.uint8)
    x_off = 0
    for (mid, size, label), (w, h), wp in zip(rows, pages, widths):
        side = round(size * px)
        img = cv2.resize(marker_image(layout, mid), (side, side), interpolation=cv2.INTER_NEAREST)
        x0, y0 = x_off + round((w - size) / 2 * px), round((SHEET_MARGIN_MM + 0.25 * size) * px)
        sheet[y0:y0 + side, x0:x0 + side] = img
        scale = max(0.3, dpi / 300 * 0.9)
        cv2.putText(sheet, label[:70], (x_off + round(SHEET_MARGIN_MM * px), y0 + side + round(0.25 * size * px + 10 * px)),
                    cv2.FONT_HERSHEY_SIMPLEX, scale, 0, max(1, round(scale * 2)), cv2.LINE_AA)
        yb = y0 + side + round((0.25 * size + 25) * px)
        xb = x_off + round((w - SCALE_BAR_MM) / 2 * px)
        bar = round(SCALE_BAR_MM * px)
        sheet[yb - max(1, round(0.4 * px)):yb + max(1, round(0.4 * px)), xb:xb + bar] = 0
        for x in (xb, xb + bar - 1):
            sheet[yb - round(3 * px):yb + round(3 * px), x:x + 1] = 0
        cv2.putText(sheet, f"{SCALE_BAR_MM:g} mm", (xb, yb + round(9 * px)), cv2.FONT_HERSHEY_SIMPLEX, scale, 0,
                    max(1, round(scale * 2)), cv2.LINE_AA)
        x_off += wp
    Image.fromarray(sheet).save(path, dpi=(dpi, dpi))


def layout_for_mount(layout: MarkerLayout, mount) -> MarkerLayout:
    """``layout`` with the tip marker a design's mount holds (``device.marker_mount``,
    :mod:`vinedesign.parts.marker_mount`): its id, its height above the table, its offset from the
    nip line, and its black square ``s`` chosen so that the printed square with its quiet zone fills
    the pocket: ``marker_size_mm = s (1 + 2 q / n)``, ``q`` = QUIET_CELLS, ``n`` the marker's cells
    across (the reference's 100 mm pocket holds a 66.7 mm 4x4 marker)."""
    cells = DICTIONARIES[layout.dictionary][1]
    black = float(mount.marker_size_mm) / (1.0 + 2.0 * QUIET_CELLS / cells)
    return replace(layout, tip_marker_id=int(mount.marker_id), tip_marker_size_mm=black,
                   tip_marker_height_mm=float(mount.marker_height_mm), tip_marker_offset_mm=float(mount.marker_offset_mm))
