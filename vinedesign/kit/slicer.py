"""PrusaSlicer, run headless, for real filament and time figures and for the kit's proofs.

``prusa-slicer`` (Debian's 2.5 package, ``.ci/install-kit.sh``) is run as a command-line tool
on a plate's 3MF file with ``--dont-arrange`` (the plate is sliced as it was laid out) and the
design's printer: bed shape, build height, nozzle, layer height, filament diameter and density,
and the overhang limit as PrusaSlicer's support threshold (its angle is measured from the
horizontal, vinedesign's from the vertical: threshold = 90 - ``max_overhang_deg``). Every other
setting is PrusaSlicer's own default.

From the G-code it reads what PrusaSlicer writes in its closing comments (filament used in mm,
cm^3 and g, and the estimated printing time) and, to check a plate really printed where it was
laid out, the extent of every extruding move and the objects it labelled.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

from vinedesign.errors import InputError
from vinedesign.exchange.printer import Printer

EXECUTABLE = "prusa-slicer"

#: Settings that make a slice fast where only "does it slice, and where" is asked (tests): one
#: perimeter, no infill, no top layers (the skirt and the purge line stay: they must be on the bed).
FAST = ["--fill-density", "0%", "--perimeters", "1", "--top-solid-layers", "0", "--bottom-solid-layers", "1"]


def find() -> str | None:
    """Path of the PrusaSlicer executable, or None."""
    return shutil.which(EXECUTABLE)


def printer_args(p: Printer, layer_height_mm: float | None = None) -> list[str]:
    layer = layer_height_mm or p.layer_height_mm
    bx, by = p.bed_x_mm, p.bed_y_mm
    return ["--bed-shape", f"0x0,{bx:g}x0,{bx:g}x{by:g},0x{by:g}", "--max-print-height", f"{p.build_height_mm:g}",
            "--nozzle-diameter", f"{p.nozzle_diameter_mm:g}", "--layer-height", f"{layer:g}",
            "--first-layer-height", f"{layer:g}", "--filament-diameter", f"{p.filament_diameter_mm:g}",
            "--filament-density", f"{p.density_g_cm3:g}", "--support-material-threshold",
            f"{90.0 - p.max_overhang_deg:g}"]


@dataclass
class SliceResult:
    gcode: Path
    filament_mm: float
    filament_cm3: float
    filament_g: float
    time_s: float
    support_blocks: int
    extent_min: tuple[float, float, float]
    extent_max: tuple[float, float, float]
    objects: list[str] = field(default_factory=list)
    #: ";TYPE:Support material" blocks per labelled object (its 3MF name)
    support_by_object: dict = field(default_factory=dict)


def slice_file(model: Path, printer: Printer | None, out: Path, supports: bool = False, fast: bool = False,
               layer_height_mm: float | None = None, timeout_s: float = 900.0) -> SliceResult:
    """Slice ``model`` (3MF or STL) into ``out`` (G-code); raises InputError on failure.

    With ``printer`` the printer's settings are given on the command line; with None the file is a
    project (:mod:`vinedesign.kit.project`) and is sliced with its own settings (``layer_height_mm``,
    ``supports`` and ``fast`` still override them). ``supports``: on for every object, PrusaSlicer's
    automatic detection."""
    exe = find()
    if exe is None:
        raise InputError("--slice: PrusaSlicer ('prusa-slicer') is not installed; install it "
                         "(Debian: apt-get install prusa-slicer) or build without --slice")
    cmd = [exe, "--export-gcode", "--dont-arrange", "--gcode-label-objects"]
    if printer is not None:
        cmd += printer_args(printer, layer_height_mm)
    elif layer_height_mm:
        cmd += ["--layer-height", f"{layer_height_mm:g}", "--first-layer-height", f"{layer_height_mm:g}"]
    if supports:
        cmd += ["--support-material", "--support-material-auto"]
    if fast:
        cmd += FAST
    cmd += ["-o", str(out), str(model)]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)
    if run.returncode != 0 or not out.exists():
        tail = (run.stderr or run.stdout).strip().splitlines()[-3:]
        raise InputError(f"PrusaSlicer could not slice {model.name}: {' / '.join(tail)}")
    return read_gcode(out)


_TIME = re.compile(r"(?:(\d+)d\s*)?(?:(\d+)h\s*)?(?:(\d+)m\s*)?(?:(\d+)s)?")


def _seconds(text: str) -> float:
    m = _TIME.fullmatch(text.strip())
    if not m:
        return float("nan")
    d, h, mi, s = (int(g) if g else 0 for g in m.groups())
    return float(((d * 24 + h) * 60 + mi) * 60 + s)


def read_gcode(path: Path) -> SliceResult:
    """Filament, time, support count, extruding extent and labelled objects of a PrusaSlicer G-code file."""
    import numpy as np

    text = path.read_text(errors="replace")
    meta = dict(re.findall(r"^; (.+?) = (.+)$", text, flags=re.M))
    relative = meta.get("use_relative_e_distances", "0") == "1"
    x = y = z = e_abs = 0.0
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for line in text.splitlines():
        code = line.split(";")[0]
        if code.startswith("G92"):
            for word in code.split()[1:]:
                if word[0] == "E":
                    e_abs = float(word[1:])
            continue
        if not code.startswith("G1"):
            continue
        e = None
        for word in code.split()[1:]:
            if word[0] == "X":
                x = float(word[1:])
            elif word[0] == "Y":
                y = float(word[1:])
            elif word[0] == "Z":
                z = float(word[1:])
            elif word[0] == "E":
                e = float(word[1:])
        if e is None:
            continue
        extruding = e > 0 if relative else e > e_abs
        if not relative:
            e_abs = e
        if extruding and ("X" in code or "Y" in code):
            p = np.array([x, y, z])
            lo, hi = np.minimum(lo, p), np.maximum(hi, p)
    objects = sorted(set(re.findall(r"^; printing object (\S+)", text, flags=re.M)))
    by_object: dict[str, int] = {}
    current = None
    for m in re.finditer(r"^(; printing object (\S+)|; stop printing object|;TYPE:Support material\n)", text,
                         flags=re.M):
        if m.group(2):
            current = m.group(2)
        elif m.group(0).startswith("; stop"):
            current = None
        else:
            by_object[current] = by_object.get(current, 0) + 1
    return SliceResult(path, float(meta.get("filament used [mm]", "nan")), float(meta.get("filament used [cm3]", "nan")),
                       float(meta.get("total filament used [g]", "nan")),
                       _seconds(meta.get("estimated printing time (normal mode)", "")),
                       text.count(";TYPE:Support material\n"), tuple(lo), tuple(hi), objects, by_object)
