"""The build: every end-device part as a printable STL, the assembly and a manifest (``vinedesign build``).

The build is all-or-nothing: every part is built and checked in memory first; only when all of
them are closed, consistently oriented, single-body volumes are files written, into a staging
folder beside the output folder (:mod:`vinedesign.output`). Each STL is then read back from the
written file and checked again (closed, consistently oriented, the volume of the solid it came
from), and only then is the staging folder swapped in. A failed or killed build leaves the
output folder as it was.
"""

from __future__ import annotations

import json
import platform
import time
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import trimesh

from vinedesign import __version__
from vinedesign.assembly import assemble
from vinedesign.assembly.export import assembly_3mf, preview_png
from vinedesign.design import Design
from vinedesign.device import Device, derive
from vinedesign.errors import GeometryError
from vinedesign.kernel import Solid, check_printable, to_trimesh
from vinedesign.exchange.orient import print_pose
from vinedesign.output import transaction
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
    # STL files are written in their print pose (vinedesign.exchange.orient, issue 11)
    mesh.apply_transform(print_pose(spec.name, mesh.vertices))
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
    dev = derive(design)
    for b in built:
        lo, hi = b.mesh.bounds
        files.append({
            "file": b.filename,
            "part": b.name,
            "family": b.spec.family,
            "quantity": b.spec.count(dev),
            "description": b.spec.description,
            "volume_mm3": round(float(b.mesh.volume), 4),
            "bounding_box_mm": {"min": [round(float(v), 4) for v in lo], "max": [round(float(v), 4) for v in hi]},
            "triangles": int(len(b.mesh.faces)),
            "genus": int(b.solid.genus),
        })
    return {
        "design_hash": design.hash,
        "turn_model": derive(design).turn_model().as_dict(),
        # issue 19: where the tracking marker sits, for the tracker (vinedesign/parts/marker_mount.py)
        "marker_mount": dev.marker_mount.stated(),
        "design_source": design.source,
        "design": design.as_dict(),
        "units": {"length": "mm", "volume": "mm^3"},
        "versions": package_versions(),
        "files": files,
    }


ASSEMBLY_3MF = "assembly.3mf"
PREVIEW_PNG = "assembly.png"


def assembly_files(design: Design | Device, built: list[BuiltPart]) -> dict[str, bytes]:
    """The assembly (3MF, every part placed and named) and its preview picture (PNG)."""
    asm = assemble(derive(design), {b.name: b.solid for b in built})
    return {ASSEMBLY_3MF: assembly_3mf(asm), PREVIEW_PNG: preview_png(asm)}


def read_back_stl(path: Path, built: BuiltPart) -> None:
    """Check an STL as written: read back, it must be closed, consistently oriented and enclose the solid's volume.

    STL stores float32 corners, so the read-back volume may differ from the solid's by rounding
    (relative 1e-4 allowed); a facet that rounding flattens or a seam it opens shows up here as
    a mesh that is not closed.
    """
    mesh = trimesh.load(path, file_type="stl")
    hint = "the written file differs from the solid (float32 rounding of a very thin feature?)"
    if not mesh.is_watertight:
        raise GeometryError(built.name, "read back", f"{path.name} as written is not closed "
                            "(some edges have no partner face)", hint)
    if not mesh.is_winding_consistent:
        raise GeometryError(built.name, "read back", f"{path.name} as written is not consistently oriented", hint)
    want = float(built.mesh.volume)
    if not abs(float(mesh.volume) - want) <= 1e-4 * abs(want) + 1e-6:
        raise GeometryError(built.name, "read back", f"{path.name} as written encloses {mesh.volume:.6g} mm^3, "
                            f"the solid {want:.6g} mm^3", hint)


def _old_build_files(out_dir: Path) -> list[str]:
    """The files an earlier build wrote into ``out_dir`` (from its manifest), so a rebuild replaces them all."""
    try:
        record = json.loads((out_dir / MANIFEST).read_text(encoding="utf-8"))
        names = [f["file"] for f in record["files"]] + list(record.get("assembly", [])) + \
            list(record.get("written", []))
    except (OSError, ValueError, KeyError, TypeError):
        return []
    return [n for n in names if isinstance(n, str)] + [MANIFEST]


def write_build(design: Design, built: list[BuiltPart], out_dir: Path, extra: dict[str, bytes] | None = None,
                mass: dict | None = None) -> Path:
    """Write every STL (binary, mm), the ``extra`` files and the manifest as one transaction; returns the manifest path.

    Files not written by a build (a calibration kept in the folder, say) are kept. ``mass``: the
    end-device's mass summary (issue 23, :mod:`vinedesign.kit.mass`), recorded as the manifest's ``mass``.
    """
    blobs = [(b.filename, b.mesh.export(file_type="stl")) for b in built]
    blobs += list((extra or {}).items())
    record = manifest(design, built)
    if mass is not None:
        record["mass"] = mass
    record["assembly"] = sorted(extra or {})
    # issue 24: every file the build writes, this manifest too (the fit coupon's STLs were only in kit.json)
    record["written"] = sorted([n for n, _ in blobs] + [MANIFEST])
    record = json.dumps(record, indent=2).encode("utf-8")
    with transaction(out_dir, "--out", old_owned=_old_build_files) as stage:
        for name, data in blobs:
            (stage / name).write_bytes(data)
        for b in built:
            read_back_stl(stage / b.filename, b)
        (stage / MANIFEST).write_bytes(record)
    return Path(out_dir) / MANIFEST
