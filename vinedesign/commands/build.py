"""``vinedesign build``: every end-device part as a printable STL, the assembly and a manifest."""

from __future__ import annotations

import math
import time
from pathlib import Path

from vinedesign.build import ASSEMBLY_3MF, PREVIEW_PNG, BuiltPart, assembly_files, build_parts, write_build
from vinedesign.commands.common import add_design_arguments, add_json_argument, load_design_of, print_json
from vinedesign.device import derive
from vinedesign.errors import InputError
from vinedesign.kit.files import kit_files, slice_plates
from vinedesign.kit.slicer import find as find_slicer
from vinedesign.output import check_target
from vinedesign.parts import PARTS


def run(args) -> int:
    check_target(args.out)  # a file, an overlong name, the current folder: refused before the build
    design = load_design_of(args)
    device = derive(design)
    out_dir = Path(args.out)
    if args.slice and find_slicer() is None:
        raise InputError("--slice: PrusaSlicer ('prusa-slicer') is not installed; install it (Debian: "
                         "apt-get install prusa-slicer) or build without --slice")
    hours = args.max_plate_hours
    if hours is not None and not (math.isfinite(hours) and hours > 0):
        raise InputError(f"--max-plate-hours = {hours!r}: the longest print a plate may take must be a positive, "
                         "finite number of hours (e.g. 12), or leave it out for balanced plates with no limit")
    say = (lambda *a, **k: None) if args.json else print
    say(f"building {len(PARTS)} parts of {design.source} (design {design.hash}, "
        f"chord error {device.chord_error_mm:g} mm)")

    def show(b: BuiltPart) -> None:
        say(f"  {b.name:<20} {b.mesh.volume:>12.1f} mm^3 {len(b.mesh.faces):>7d} triangles "
            f"{b.seconds * 1000:>7.1f} ms", flush=True)

    t0 = time.perf_counter()
    built = build_parts(device, progress=show)
    extra = assembly_files(device, built)
    extra.update(kit_files(design, built, progress=lambda msg: say(msg, flush=True),  # plates, BOM, instructions
                           max_plate_hours=hours))
    path = write_build(design, built, out_dir, extra)
    if args.slice:
        slice_plates(design, built, out_dir, progress=lambda msg: say(msg, flush=True), max_plate_hours=hours)
        say("rewrote bom.csv, bom.md and kit.json with PrusaSlicer's figures")
    seconds = time.perf_counter() - t0
    if args.json:
        print_json({"design_hash": design.hash, "out": str(out_dir), "manifest": str(path),
                    "files": [b.filename for b in built] + sorted(extra), "seconds": round(seconds, 3)})
    else:
        print(f"wrote {len(built)} STL files, {ASSEMBLY_3MF}, {PREVIEW_PNG}, the kit (plates, bom.md, instructions.md) "
              f"and {path} in {seconds:.2f} s")
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("build",
                       description="Build every end-device part of DESIGN as a binary STL (mm) and write "
                                   "DIR/manifest.json. Nothing is written unless every part is a valid solid.")
    add_design_arguments(p, calibration=False)
    p.add_argument("--out", default="out", metavar="DIR", help="output folder (default: out)")
    p.add_argument("--slice", action="store_true",
                   help="also slice every plate with PrusaSlicer (slow) and take the BOM's filament and time from it")
    p.add_argument("--max-plate-hours", type=float, default=None, metavar="H",
                   help="split the printed parts so that no plate takes longer than H hours (estimated); "
                        "default: as few plates as fit, balanced by time")
    add_json_argument(p)
    p.set_defaults(func=run)
