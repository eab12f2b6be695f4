"""``vinedesign build``: every end-device part as a printable STL, plus a manifest.

The build is all-or-nothing: every part is built and checked in memory first; only when all of
them are closed, consistently oriented, single-body volumes are files written, each to a
temporary name and renamed into place, with ``manifest.json`` last. A failed build leaves the
output folder as it was.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from vinedesign import __version__
from vinedesign.design import Design, load_design
from vinedesign.errors import GeometryError, InputError
from vinedesign.kernel import Solid, to_trimesh
from vinedesign.parts import PARTS, PartSpec

MANIFEST = "manifest.json"


@dataclass
class BuiltPart:
    spec: PartSpec
    solid: Solid
    mesh: object  # trimesh.Trimesh
    seconds: float

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def filename(self) -> str:
        return f"{self.spec.name}.stl"


def check_printable(name: str, mesh) -> None:
    """Refuse a mesh that is not a closed, consistently oriented, single-body, positive volume."""
    if len(mesh.faces) == 0:
        raise GeometryError(name, "export check", "the mesh has no triangles")
    if not mesh.is_watertight:
        raise GeometryError(name, "export check", "the mesh is not closed (some edges have no partner face)")
    if not mesh.is_winding_consistent:
        raise GeometryError(name, "export check", "the triangles are not consistently oriented")
    bodies = int(mesh.body_count)
    if bodies != 1:
        raise GeometryError(name, "export check", f"the mesh has {bodies} separate bodies, a part must be one")
    if not mesh.volume > 0:
        raise GeometryError(name, "export check", f"the mesh encloses volume {mesh.volume:.3g} mm^3 "
                            "(inside out or flat)")


def build_part(spec: PartSpec, design: Design) -> BuiltPart:
    t0 = time.perf_counter()
    solid = spec.build(design)
    mesh = to_trimesh(solid)
    check_printable(spec.name, mesh)
    from vinedesign.kit.files import print_pose  # issue 11: STL files are written in their print pose

    mesh.apply_transform(print_pose(spec.name, mesh.vertices))
    return BuiltPart(spec, solid, mesh, time.perf_counter() - t0)


def build_parts(design: Design, parts: list[PartSpec] | None = None, progress=None) -> list[BuiltPart]:
    """Build and check every part; ``progress(built_part)`` is called after each."""
    out = []
    for spec in parts if parts is not None else PARTS:
        built = build_part(spec, design)
        out.append(built)
        if progress:
            progress(built)
    return out


def package_versions() -> dict[str, str]:
    names = ["vinedesign", "manifold3d", "trimesh", "numpy", "scipy"]
    out = {"python": platform.python_version()}
    for n in names:
        try:
            out[n] = version(n)
        except PackageNotFoundError:
            out[n] = __version__ if n == "vinedesign" else "not installed"
    return out


def manifest(design: Design, built: list[BuiltPart]) -> dict:
    """The build record: per file its part, volume, bounding box and triangles; design hash and versions."""
    files = []
    for b in built:
        lo, hi = b.mesh.bounds
        files.append({
            "file": b.filename,
            "part": b.name,
            "family": b.spec.family,
            "quantity": b.spec.quantity,
            "description": b.spec.description,
            "volume_mm3": round(float(b.mesh.volume), 4),
            "bounding_box_mm": {"min": [round(float(v), 4) for v in lo], "max": [round(float(v), 4) for v in hi]},
            "triangles": int(len(b.mesh.faces)),
            "genus": int(b.solid.genus),
        })
    return {
        "design_hash": design.hash,
        "design_source": design.source,
        "design": design.as_dict(),
        "units": {"length": "mm", "volume": "mm^3"},
        "versions": package_versions(),
        "files": files,
    }


def _write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


ASSEMBLY_3MF = "assembly.3mf"
PREVIEW_PNG = "assembly.png"


def assembly_files(design: Design, built: list[BuiltPart]) -> dict[str, bytes]:
    """The assembly (3MF, every part placed and named) and its preview picture (PNG)."""
    from vinedesign.assembly import assemble
    from vinedesign.assembly.export import assembly_3mf, preview_png

    asm = assemble(design, {b.name: b.solid for b in built})
    return {ASSEMBLY_3MF: assembly_3mf(asm), PREVIEW_PNG: preview_png(asm)}


def write_build(design: Design, built: list[BuiltPart], out_dir: Path, extra: dict[str, bytes] | None = None) -> Path:
    """Write every STL (binary, mm), the ``extra`` files and the manifest; returns the manifest path."""
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out {out_dir}: cannot create the output folder ({exc}); give a writable folder") from None
    blobs = [(out_dir / b.filename, b.mesh.export(file_type="stl")) for b in built]
    blobs += [(out_dir / name, data) for name, data in (extra or {}).items()]
    record = manifest(design, built)
    record["assembly"] = sorted(extra or {})
    record = json.dumps(record, indent=2).encode("utf-8")
    try:
        for path, data in blobs:
            _write_atomic(path, data)
        _write_atomic(out_dir / MANIFEST, record)
    except OSError as exc:
        raise InputError(f"--out {out_dir}: cannot write the build ({exc}); give a writable folder") from None
    return out_dir / MANIFEST


def run(args: argparse.Namespace) -> int:
    design = load_design(args.design, args.overrides)
    out_dir = Path(args.out)
    if args.slice:
        from vinedesign.kit.slicer import find

        if find() is None:
            raise InputError("--slice: PrusaSlicer ('prusa-slicer') is not installed; install it (Debian: "
                             "apt-get install prusa-slicer) or build without --slice")
    print(f"building {len(PARTS)} parts of {design.source} (design {design.hash}, "
          f"chord error {design.print_fit.chord_error_mm:g} mm)")

    def show(b: BuiltPart) -> None:
        print(f"  {b.name:<20} {b.mesh.volume:>12.1f} mm^3 {len(b.mesh.faces):>7d} triangles "
              f"{b.seconds * 1000:>7.1f} ms", flush=True)

    t0 = time.perf_counter()
    built = build_parts(design, progress=show)
    extra = assembly_files(design, built)
    from vinedesign.kit.files import kit_files, slice_plates  # issue 11: plates, BOM, instructions

    extra.update(kit_files(design, built, progress=lambda msg: print(msg, flush=True)))
    path = write_build(design, built, out_dir, extra)
    print(f"wrote {len(built)} STL files, {ASSEMBLY_3MF}, {PREVIEW_PNG}, the kit (plates, bom.md, instructions.md) "
          f"and {path} in {time.perf_counter() - t0:.2f} s")
    if args.slice:
        slice_plates(design, built, out_dir, progress=lambda msg: print(msg, flush=True))
        print(f"rewrote bom.csv, bom.md and kit.json with PrusaSlicer's figures ({time.perf_counter() - t0:.0f} s)")
    return 0


def add_parser(sub) -> None:
    from vinedesign.cli import add_design_arguments

    p = sub.add_parser("build", help="build every end-device part as STL, with a manifest",
                       description="Build every end-device part of DESIGN as a binary STL (mm) and write "
                                   "DIR/manifest.json. Nothing is written unless every part is a valid solid.")
    add_design_arguments(p)
    p.add_argument("--out", default="out", metavar="DIR", help="output folder (default: out)")
    p.add_argument("--slice", action="store_true",
                   help="also slice every plate with PrusaSlicer (slow) and take the BOM's filament and time from it")
    p.set_defaults(func=run)
