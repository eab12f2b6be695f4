"""The kit's files in the build folder: plates, fit test, BOM, instructions and the print report.

:func:`kit_files` makes them all in memory from the built parts (so ``vinedesign build`` stays
all-or-nothing); :func:`slice_plates` (``--slice``) slices the written plates with PrusaSlicer and
rewrites the BOM with the slicer's figures.

Files: ``plate_N.3mf`` (printed parts, quantities honoured), ``fit_test.3mf`` with
``fit_coupon.stl`` and ``fit_coupon_key.stl``, ``bom.csv``, ``bom.md``, ``instructions.md`` with
``instructions_step_N.png``, and ``kit.json`` (per part: print pose size, bed contact, overhang,
bridges, supports; per plate: its parts and figures, and where the figures come from).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from vinedesign.errors import InputError
from vinedesign.exchange import orient
from vinedesign.kit import bom, device, instructions, plates, slicer
from vinedesign.exchange.render import render, view_matrix
from vinedesign.exchange.orient import print_pose
from vinedesign.exchange.printer import Printer, check_fits_printer

KIT_JSON = "kit.json"
FIT_TEST = "fit_test.3mf"
WIRING_PNG = "instructions_wiring.png"


def _posed(solid, name: str) -> tuple[np.ndarray, np.ndarray]:
    v, f = solid.arrays()
    m = print_pose(name, v)
    return v @ m[:3, :3].T + m[:3, 3], f


def fit_text(design) -> str:
    cs = ", ".join(f"{c:g}" for c in device.fit_coupon.CLEARANCES_MM)
    return (f"Print `fit_test.3mf` (the coupon and its key) before the kit. From the notched end the bores have "
            f"radial clearances of {cs} mm. Try the steel {design.frame.fastener_diameter_mm:g} mm pin and the key's "
            "round pin in the round bores, and the key's hexagon in the hexagon bores; the smallest clearance that "
            "slides in and turns freely is your printer's. Set it with `--set print_fit.clearance_mm=VALUE` (or in the "
            f"design file; now {design.print_fit.clearance_mm:g} mm) and build again before printing the plates.")


def _plate_rows(design, plate_list, meshes, sliced: dict | None) -> list[dict]:
    p = Printer.of(design)
    rows = []
    for pl in plate_list:
        if sliced and pl.filename in sliced:
            s = sliced[pl.filename]
            rows.append({"file": pl.filename, "parts": len(pl.items), "filament_g": s["filament_g"],
                         "filament_m": s["filament_mm"] / 1000, "time_s": s["time_s"],
                         "source": "PrusaSlicer slice (`--slice`)"})
            continue
        plastic = time_s = 0.0
        for it in pl.items:
            mesh = meshes[it.part]
            pv, _, ts = bom.estimate(float(mesh.volume), float(mesh.area), p)
            plastic += pv
            time_s += ts
        area = np.pi * (p.filament_diameter_mm / 2) ** 2
        rows.append({"file": pl.filename, "parts": len(pl.items), "filament_g": plastic * p.density_g_cm3 / 1000,
                     "filament_m": plastic / area / 1000, "time_s": time_s, "source": "estimate from volume"})
    return rows


def posed_solids(design, solids: dict) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Every solid's mesh in its print pose, with the fit coupon and its key added."""
    fit_coupon = device.fit_coupon
    solids = dict(solids)
    solids.setdefault(fit_coupon.PART, fit_coupon.build(design))
    solids.setdefault(fit_coupon.KEY, fit_coupon.build_key(design))
    return {n: _posed(s, n) for n, s in solids.items()}


def _volume_area(v: np.ndarray, f: np.ndarray) -> tuple[float, float]:
    import trimesh

    m = trimesh.Trimesh(v, f, process=False)
    return float(m.volume), float(m.area)


def plate_files(design, posed: dict, max_plate_hours: float | None = None) -> tuple[list, dict[str, bytes]]:
    """The plates (printed parts, quantities honoured, balanced by estimated time, none over
    ``max_plate_hours`` unless one part alone is) and the fit-test plate, as 3MF bytes."""
    fit_coupon = device.fit_coupon
    printer = Printer.of(design)
    specs = device.part_specs()
    dev = device.derive(design)
    printed = [(n, specs[n].count(dev), posed[n][0]) for n in specs if n not in device.CAST_PARTS]
    times = {n: bom.estimate(*_volume_area(*posed[n]), printer)[2] for n, _, _ in printed}
    limit = None if max_plate_hours is None else max_plate_hours * 3600.0
    plate_list = plates.arrange((printer.bed_x_mm, printer.bed_y_mm), printed, times, limit)
    max_deg, layer = printer.max_overhang_deg, printer.layer_height_mm
    need = {n for n, _, _ in printed if orient.analyse(*posed[n], max_deg, layer).needs_supports}
    out = {pl.filename: plates.plate_3mf(pl, posed, f"{design.source} plate {pl.number}", printer, need)
           for pl in plate_list}
    for pl in plate_list:
        out[pl.filename.replace(".3mf", ".png")] = plate_picture(design, pl, posed)
    fit_plate = plates.arrange((printer.bed_x_mm, printer.bed_y_mm),
                               [(fit_coupon.PART, 1, posed[fit_coupon.PART][0]), (fit_coupon.KEY, 1,
                                                                                  posed[fit_coupon.KEY][0])])[0]
    out[FIT_TEST] = plates.plate_3mf(fit_plate, posed, "fit test", printer)
    return plate_list, out


def plate_picture(design, plate, posed) -> bytes:
    """A picture of a plate on the printer's bed (the bed's outline drawn as a thin slab)."""

    p = Printer.of(design)
    layers = [(np.array([[0, 0, -1.0], [p.bed_x_mm, 0, -1.0], [p.bed_x_mm, p.bed_y_mm, -1.0], [0, p.bed_y_mm, -1.0]]),
               np.array([[0, 1, 2], [0, 2, 3]]), (225, 225, 235), 255)]
    for it in plate.items:
        v, f = posed[it.part]
        layers.append((v @ it.transform[:3, :3].T + it.transform[:3, 3], f, (79, 129, 189), 255))
    bounds = (np.array([0, 0, -1.0]), np.array([p.bed_x_mm, p.bed_y_mm, max(v[:, 2].max() for v, _, _, _ in layers)]))
    return render(layers, view=view_matrix(55, -60), bounds=bounds, floor=1,
                  title=f"{plate.filename}: {len(plate.items)} parts on the {p.name} bed "
                        f"({p.bed_x_mm:g} x {p.bed_y_mm:g} mm)")


def kit_files(design, built, progress=None, sliced: dict | None = None,
              max_plate_hours: float | None = None) -> dict[str, bytes]:
    """Every kit file as bytes. ``built``: the build's parts (``.name``, ``.solid``, ``.spec``);
    ``max_plate_hours``: the longest print a plate may take (estimated), or None."""
    import trimesh

    fit_coupon = device.fit_coupon
    t0 = time.perf_counter()
    say = progress or (lambda msg: None)
    printer = Printer.of(design)
    posed = posed_solids(design, {b.name: b.solid for b in built})
    solids = {b.name: b.solid for b in built}
    meshes = {n: trimesh.Trimesh(v, f, process=False) for n, (v, f) in posed.items()}
    analyses = {n: orient.analyse(v, f, printer.max_overhang_deg, printer.layer_height_mm) for n, (v, f) in
                posed.items()}
    check_fits_printer(design, {n: a.size_mm for n, a in analyses.items() if n not in device.CAST_PARTS})
    need = [f"{n} ({a.support_mm2:.0f} mm^2)" for n, a in analyses.items() if a.needs_supports]
    say(f"  print poses: every part fits the {printer.name} printer; supports needed by {', '.join(need) or 'none'} "
        f"(contact and overhang per part in {KIT_JSON})")
    out: dict[str, bytes] = {}
    for n in (fit_coupon.PART, fit_coupon.KEY):
        out[f"{n}.stl"] = meshes[n].export(file_type="stl")
    specs = device.part_specs()
    plate_list, plate_bytes = plate_files(design, posed, max_plate_hours)
    out.update(plate_bytes)
    say(f"  {len(plate_list)} print plates for the {printer.name} printer ({printer.bed_x_mm:g} x "
        f"{printer.bed_y_mm:g} mm), fit test plate {time.perf_counter() - t0:.2f} s")
    asm = device.assemble(design, solids)
    bought = bom.bought_parts(design, asm)
    printed_lines = bom.printed_parts(design, {n: meshes[n] for n in specs}, analyses)
    rows = _plate_rows(design, plate_list, meshes, sliced)
    source = ("filament and time from PrusaSlicer slices of each plate (`--slice`); per-part figures are estimates "
              "from volume" if sliced else "estimated from each part's volume and surface (no slicer was run; "
              "`vinedesign build --slice` takes them from PrusaSlicer)")
    out["bom.csv"] = bom.bom_csv(printed_lines, bought).encode()
    out["bom.md"] = bom.bom_md(design, printed_lines, bought, rows, source).encode()
    say(f"  bill of materials: {len(printed_lines)} printed, {len(bought)} bought lines "
        f"{time.perf_counter() - t0:.2f} s")
    step_list = instructions.steps(asm)
    pics = instructions.step_pictures(asm, step_list, bought)
    names = [f"instructions_step_{k}.png" for k in range(1, len(pics) + 1)]
    out.update(dict(zip(names, pics)))
    out[WIRING_PNG] = instructions.wiring_picture(design.tape.layers)
    out["instructions.md"] = instructions.instructions_md(asm, step_list, bought, names, fit_text(design),
                                                          WIRING_PNG).encode()
    say(f"  assembly instructions: {len(step_list)} steps with pictures, wiring table {time.perf_counter() - t0:.2f} s")
    report = {
        "design_hash": design.hash,
        "printer": {k: getattr(printer, k) for k in printer.__dataclass_fields__},
        "figures_source": source,
        "parts": {n: {"size_mm": [round(x, 3) for x in a.size_mm], "bed_contact_mm2": round(a.contact_mm2, 1),
                      "overhang_mm2": round(a.overhang_mm2, 1), "bridge_mm2": round(a.bridge_mm2, 1),
                      "support_mm2": round(a.support_mm2, 1), "needs_supports": a.needs_supports,
                      "print_down_build_axis": list(orient.PRINT_DOWN.get(n, (0, 0, -1))),
                      "cast": n in device.CAST_PARTS}
                  for n, a in analyses.items()},
        "plates": [{"file": pl.filename, "items": [f"{i.part}_{i.copy}" for i in pl.items], **r}
                   for pl, r in zip(plate_list, rows)],
        "fit_test": {"file": FIT_TEST, "clearances_mm": list(fit_coupon.CLEARANCES_MM)},
    }
    out[KIT_JSON] = json.dumps(report, indent=2).encode()
    return out


def _within_bed(r, p: Printer) -> bool:
    lo, hi = r.extent_min, r.extent_max
    return lo[0] >= 0 and lo[1] >= 0 and hi[0] <= p.bed_x_mm and hi[1] <= p.bed_y_mm and hi[2] <= p.build_height_mm


def slice_plates(design, built, out_dir: Path, progress=None, max_plate_hours: float | None = None) -> dict:
    """Slice every written plate with PrusaSlicer (supports on), then rewrite the BOM and kit.json."""
    from concurrent.futures import ThreadPoolExecutor


    say = progress or (lambda msg: None)
    record = json.loads((out_dir / KIT_JSON).read_text())
    files = [p["file"] for p in record["plates"]]
    printer = Printer.of(design)
    needs = {n for n, a in record["parts"].items() if a["needs_supports"]}

    def one(name):
        items = next(p["items"] for p in record["plates"] if p["file"] == name)
        supports = any(i.rsplit("_", 1)[0] in needs for i in items)
        t = time.perf_counter()
        # the plate is a project: its own settings (supports on only for the parts that need them)
        r = slicer.slice_file(out_dir / name, None, out_dir / name.replace(".3mf", ".gcode"))
        if not _within_bed(r, printer):
            raise InputError(f"--slice: PrusaSlicer's G-code for {name} leaves the bed ({printer.bed_x_mm:g} x "
                             f"{printer.bed_y_mm:g} mm): extruding moves from {r.extent_min[:2]} to {r.extent_max[:2]}")
        say(f"  sliced {name} with PrusaSlicer, its own project settings{' (supports)' if supports else ''}: "
            f"{r.filament_g:.0f} g, {r.time_s / 3600:.1f} h, {time.perf_counter() - t:.0f} s")
        return name, {"filament_g": r.filament_g, "filament_mm": r.filament_mm, "time_s": r.time_s}

    with ThreadPoolExecutor(max_workers=2) as pool:
        sliced = dict(pool.map(one, files))
    again = kit_files(design, built, None, sliced, max_plate_hours)
    for name in ("bom.csv", "bom.md", KIT_JSON):
        (out_dir / name).write_bytes(again[name])
    manifest_path = out_dir / "manifest.json"  # the G-code files join the list of every file written
    record = json.loads(manifest_path.read_text())
    record["written"] = sorted(set(record.get("written", [])) | {f.replace(".3mf", ".gcode") for f in files})
    manifest_path.write_text(json.dumps(record, indent=2))
    return sliced
