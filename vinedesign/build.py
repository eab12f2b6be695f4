"""The build: every end-device part as a printable STL, the assembly and a manifest (``vinedesign build``).

The build is all-or-nothing: every part is built and checked in memory first; only when all of
them are closed, consistently oriented, single-body volumes are files written, each to a
temporary name and renamed into place, with ``manifest.json`` last. A failed build leaves the
output folder as it was.
"""

from __future__ import annotations

import json
import os
import platform
import time
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from vinedesign import __version__
from vinedesign.assembly import assemble
from vinedesign.assembly.export import assembly_3mf, preview_png
from vinedesign.design import Design
from vinedesign.device import Device, derive
from vinedesign.errors import GeometryError, InputError
from vinedesign.kernel import Solid, check_printable, to_trimesh
from vinedesign.parts import PART_KEYS, PARTS, PartSpec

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


def build_part(spec: PartSpec, design: Design | Device) -> BuiltPart:
    t0 = time.perf_counter()
    dev = derive(design)
    try:
        solid = spec.build(dev)
        mesh = to_trimesh(solid)
        check_printable(spec.name, mesh)
    except GeometryError as exc:
        raise exc.with_keys(PART_KEYS.get(spec.name, ())) from None
    return BuiltPart(spec, solid, mesh, time.perf_counter() - t0)


def build_parts(design: Design | Device, parts: list[PartSpec] | None = None, progress=None) -> list[BuiltPart]:
    """Build and check every part; ``progress(built_part)`` is called after each."""
    design = derive(design)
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


def assembly_files(design: Design | Device, built: list[BuiltPart]) -> dict[str, bytes]:
    """The assembly (3MF, every part placed and named) and its preview picture (PNG)."""
    asm = assemble(derive(design), {b.name: b.solid for b in built})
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
