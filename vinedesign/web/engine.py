"""The one adapter between the design page and the rest of vinedesign.

Every call the web package makes into the design, prediction, parts, assembly, check, planning
and controller code goes through this module, so that a change of those APIs is met here alone.
Nothing here knows about HTTP: the functions take a validated design and plain values and return
plain values (or raise the project's own :class:`~vinedesign.errors.VineDesignError`).

Incremental rebuilds (:class:`PartCache`): each part is built once through a *tracing* view of
the design that records every ``section.key`` the build reads; the part is cached under the hash
of exactly those values. After a change, a part whose recorded inputs all kept their values is
taken from the cache -- its build is deterministic and took the same branches, so the solid is
the same -- and only the parts that read a changed key are built again.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import tempfile
import threading
import zipfile
from collections import OrderedDict
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, Mapping

import numpy as np

import signal
import time
from dataclasses import fields as dataclass_fields

import tomlkit

from vinedesign.assembly import STATES, assemble, check_assembly
from vinedesign.assembly.export import colour_of
from vinedesign.assembly.inverse import checked_inverse_design, checked_rotation_reach
from vinedesign.build import BuiltPart, assembly_files, write_build
from vinedesign.controller import config as C
from vinedesign.design import REFERENCE_DESIGN, SECTIONS, Design
from vinedesign.device import Device, derive, design_from_dict, load_design, predict_design
from vinedesign.errors import DesignError, GeometryError, InputError, Problem, VineDesignError
from vinedesign.kernel import check_printable, to_trimesh
from vinedesign.kit.files import kit_files
from vinedesign.kit.mass import MASS_JSON, mass_files
from vinedesign.model.inverse import OutOfReachError
from vinedesign.exchange.orient import print_pose
from vinedesign.parts import KINDS, PARTS, kind_of
from vinedesign.plan import Pose
from vinedesign.plan import plan as run_plan
from vinedesign.document_hash import seal
from vinedesign.plan.document import plan_document, problem_from_device
from vinedesign.plan.maps import load_map, map_to_geojson, parse_map, shipped_maps

__all__ = [
    "REFERENCE_DESIGN", "SECTIONS", "Design", "DesignError", "GeometryError", "InputError", "Part", "PartCache",
    "Problem", "VineDesignError", "build_files", "build_zip", "check", "check_values", "controller_files",
    "controller_zip", "design_toml", "design_with", "ignore_sigint", "inverse", "load", "map_names",
    "parse_map_geojson", "plan", "predict", "problems", "reach", "scene", "shipped_map", "states",
]


# -- designs ---------------------------------------------------------------------------------

def load(path: str | Path | None) -> Design:
    """The design file (or the reference design), validated; raises DesignError."""
    return load_design(path)


def design_with(base: Design, values: Mapping[str, Any]) -> Design:
    """``base`` with ``{"section.key": value}`` replaced, validated by the loader (DesignError)."""
    return base.with_values(values) if values else base


def problems(exc: DesignError) -> list[dict]:
    """The loader's problems as plain dicts, with the loader's own one-line message."""
    return [{"key": p.key, "value": _jsonable(p.value), "rule": p.rule, "valid": p.valid, "message": str(p)}
            for p in exc.problems]


def _jsonable(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    try:
        json.dumps(v, allow_nan=False)
        return v
    except (TypeError, ValueError):
        return repr(v)


# -- prediction --------------------------------------------------------------------------------

def predict(design: Design, calibration=None) -> dict:
    """The prediction of ``vinedesign predict --json`` (with ``--calibration`` if one is given)."""
    return predict_design(design, calibration)


def inverse(design: Design, planar_turn_deg: float) -> dict:
    """The support-arm rotation giving a wanted planar turn, checked by the loader and the assembly
    check (OutOfReachError naming the binding limit otherwise). The reach is the turns the loader
    accepts (:func:`reach`), not the fold model's whole range; a turn outside it is refused at
    once, naming the reach and its limit (no assembly check is run for it)."""
    r = reach(design)
    lo, hi = r["reach_planar_turn_deg"]
    if not lo <= planar_turn_deg <= hi:
        raise OutOfReachError(
            f"target_planar_turn_deg = {planar_turn_deg:g}: out of reach by changing wrinkle_inducer.rotation_deg: "
            f"the rotations the design rules accept give {lo:.2f} to {hi:.2f} deg, limited by {r['reach_limit']}; "
            "valid: a turn inside that range, or change another key")
    out = checked_inverse_design(design, planar_turn_deg, "rotation_deg")
    return {"key": out["key"], "value": out["value"], "fold_length_mm": out["fold_length_mm"],
            "bend_angle_deg": out["bend_angle_deg"], "planar_turn_angle_deg": out["planar_turn_angle_deg"],
            **reach(design)}


_REACH: OrderedDict[str, dict] = OrderedDict()
_REACH_LOCK = threading.Lock()


def reach(design: Design) -> dict:
    """The planar turns (and rotations) reachable by changing only the rotation that the loader's
    rules accept (:func:`checked_rotation_reach`), cached by the design without its rotation:
    ``{"reach_planar_turn_deg", "reach_rotation_deg", "reach_limit", "model_reach_planar_turn_deg"}``."""
    values = design.as_dict()
    values["wrinkle_inducer"].pop("rotation_deg")
    key = hashlib.sha256(json.dumps(values, sort_keys=True).encode()).hexdigest()
    with _REACH_LOCK:
        hit = _REACH.get(key)
    if hit is None:
        r = checked_rotation_reach(design)
        hit = {"reach_planar_turn_deg": list(r["planar_turn_deg"]), "reach_rotation_deg": list(r["rotation_deg"]),
               "reach_limit": r["limit"], "model_reach_planar_turn_deg": list(r["model_planar_turn_deg"])}
        with _REACH_LOCK:
            _REACH[key] = hit
            while len(_REACH) > 32:
                _REACH.popitem(last=False)
    return hit


# -- parts and the assembly -------------------------------------------------------------------

class _DesignReads:
    """A design's sections, recording every ``section.key`` read through them into ``seen``."""

    def __init__(self, design: Design, seen: dict):
        self._design, self._seen = design, seen

    def __getattr__(self, section: str):
        return _SectionReads(section, getattr(self._design, section), self._seen)

    def value(self, dotted: str):
        self._seen["design:" + dotted] = None
        return self._design.value(dotted)


class _SectionReads:
    __slots__ = ("_name", "_section", "_seen")

    def __init__(self, name: str, section, seen: dict):
        self._name, self._section, self._seen = name, section, seen

    def __getattr__(self, key: str):
        self._seen[f"design:{self._name}.{key}"] = None
        return getattr(self._section, key)


class _LayoutReads:
    """A device's layout, recording each of its fields (or derived sizes) read into ``seen`` as
    ``layout.<name>``: a part is keyed on the layout values it reads, not on the whole layout
    (the frame reads the stations' y extent only through the frame's length, which with two
    tapes the rotation does not change)."""

    __slots__ = ("_layout", "_seen")

    def __init__(self, layout, seen: dict):
        self._layout, self._seen = layout, seen

    def __getattr__(self, name: str):
        if name == "design":
            return _DesignReads(self._layout.design, self._seen)
        self._seen["layout." + name] = None
        return getattr(self._layout, name)


class _DeviceTrace:
    """A read-only view of a derived device that records which of its fields (and which design keys)
    a part's build reads: the part's inputs are those, so the cache rebuilds a part only when one
    of them changed."""

    def __init__(self, dev: Device):
        self._dev = dev
        self.seen: dict[str, None] = {}

    def __getattr__(self, name: str):
        if name == "design":
            return _DesignReads(self._dev.design, self.seen)
        if name == "layout":
            return _LayoutReads(self._dev.layout, self.seen)
        if name != "hash":  # a part keys its own memo on the hash; its inputs are what it reads besides
            self.seen[name] = None
        return getattr(self._dev, name)


def _field_text(dev: Device, name: str) -> str:
    """A canonical text of one input of a part: a device field (the layout without its design) or a design key."""
    if name.startswith("design:"):
        return repr(dev.design.value(name[7:]))
    if name.startswith("layout."):
        value = getattr(dev.layout, name[7:])
        if not callable(value):
            return repr(value)
        name = "layout"  # a method of the layout: keyed on the whole layout
    value = getattr(dev, name)
    if name == "layout":
        return repr({f.name: getattr(value, f.name) for f in dataclass_fields(value) if f.name != "design"})
    return repr(value)


def _inputs_hash(dev: Device, names) -> str:
    canonical = json.dumps({n: _field_text(dev, n) for n in sorted(names)}, sort_keys=True)
    return hashlib.sha256(canonical.encode()).hexdigest()[:16]


@dataclass
class Part:
    """One built part: the solid (the kernel checked every step of it) and what it read.

    The trimesh mesh and the build's printability check (closed, oriented, one body) are made
    on first use -- by the build download -- not for every live update of the 3D.
    """

    name: str
    quantity: int
    family: str
    description: str
    solid: Any
    inputs: tuple[str, ...]
    inputs_hash: str
    seconds: float

    @cached_property
    def mesh(self):
        """The part's mesh as ``vinedesign build`` writes it: checked, in its print pose."""
        mesh = to_trimesh(self.solid)
        check_printable(self.name, mesh)
        mesh.apply_transform(print_pose(self.name, mesh.vertices))
        return mesh


class PartCache:
    """Parts built once per distinct set of input values (see the module docstring)."""

    def __init__(self, max_entries: int = 256):
        self._entries: OrderedDict[tuple[str, str], Part] = OrderedDict()
        self._inputs: dict[str, tuple[str, ...]] = {}  # the keys each part read on its last build
        self._lock = threading.Lock()
        self.max_entries = max_entries

    def parts(self, design: Design) -> dict[str, Part]:
        """Every part of ``design``, built or from the cache."""
        return self.build(design)[0]

    def build(self, design: Design) -> tuple[dict[str, Part], list[str]]:
        """Every part of ``design``, and the names of those that had to be built (not cached)."""
        dev = derive(design)
        out: dict[str, Part] = {}
        built: list[str] = []
        with self._lock:
            for spec in PARTS:
                keys = self._inputs.get(spec.name)
                hit = None
                if keys is not None:
                    hit = self._entries.get((spec.name, _inputs_hash(dev, keys)))
                if hit is not None:
                    self._entries.move_to_end((spec.name, hit.inputs_hash))
                    out[spec.name] = hit
                    continue
                t0 = time.perf_counter()
                trace = _DeviceTrace(dev)
                solid = spec.build(trace)
                keys = tuple(sorted(trace.seen))
                part = Part(spec.name, spec.quantity, spec.family, spec.description, solid, keys,
                            _inputs_hash(dev, keys), time.perf_counter() - t0)
                self._inputs[spec.name] = keys
                self._entries[(spec.name, part.inputs_hash)] = part
                while len(self._entries) > self.max_entries:
                    self._entries.popitem(last=False)
                built.append(spec.name)
                out[spec.name] = part
        return out, built


def states(design: Design | None = None) -> list[dict]:
    """The states the design's assembly is posed and checked in, in order (``check``'s): the
    wrinkle cycle, and with ``tape.layers = "both"`` the bottom station's cycle after it (each
    state naming its station). Without a design, the two-tape cycle."""
    sts = derive(design).layout.states if design is not None else STATES
    return [{"name": s.name, "description": s.description, "stroke": s.stroke, "station": s.station} for s in sts]


def _kind(name: str, part: str | None) -> str:
    """The legend entry of an instance (the kinds of the parts' specs, as in the build's preview picture)."""
    return KINDS[kind_of(part)][1]


def scene(design: Design, cache: PartCache) -> dict:
    """Every instance of the assembly with its mesh (own frame), colour and size, and its
    placement in every state the check poses (:func:`states`: both stations' cycles with four
    tapes; 4x4, column-major for three.js)."""
    parts, built = cache.build(design)
    dev = derive(design)
    asm = assemble(design, {n: p.solid for n, p in parts.items()})
    meshes: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    instances = []
    posed_in = asm.layout.states  # the states check poses: both cycles with four tapes
    names = [st.name for st in posed_in]
    counts = {spec.name: spec.count(dev) for spec in PARTS}
    for inst in asm.instances:
        verts, faces = inst.solid.arrays()
        verts = np.ascontiguousarray(verts, dtype=np.float32)
        faces = np.ascontiguousarray(faces, dtype=np.uint32)
        mesh_id = hashlib.sha1(verts.tobytes() + faces.tobytes()).hexdigest()[:16]
        meshes[mesh_id] = (verts, faces)
        lo, hi = inst.solid.bounds
        spec = parts.get(inst.part) if inst.part else None
        instances.append({
            "name": inst.name, "part": inst.part, "mesh": mesh_id, "colour": colour_of(inst.name, inst.part),
            "kind": _kind(inst.name, inst.part), "group": inst.group,
            "size_mm": [round(float(v), 3) for v in (np.asarray(hi) - np.asarray(lo))],
            "volume_mm3": round(float(inst.solid.volume), 3),
            "quantity": counts[inst.part] if spec else 1,  # the design's count (a station's part twice with four tapes)
            "description": spec.description if spec else "bought part (not printed)",
            # column-major 4x4 per state, as three.js's Matrix4.fromArray reads it
            "placements": dict(zip(names, np.round(np.stack([inst.placement(st).T.reshape(-1) for st in posed_in]),
                                                   6).tolist())),
        })
    return {"design_hash": design.hash, "instances": instances, "meshes": meshes,
            "built": built, "states": states(design)}


def check(design: Design, cache: PartCache) -> dict:
    """``vinedesign check --json`` of the design, on the cached parts."""
    parts = cache.parts(design)
    asm = assemble(design, {n: p.solid for n, p in parts.items()})
    out = check_assembly(design, asm).as_dict()
    if not math.isfinite(out["min_gap_mm"]):
        out["min_gap_mm"] = None
    return out


_WORKER_CACHE: PartCache | None = None


def check_values(values: dict) -> dict:
    """:func:`check` of a design given as its values: what a worker process runs, with a part
    cache of its own (the check takes about half a second, so the server runs it in another
    process, where it does not hold up the live 3D)."""
    global _WORKER_CACHE
    if _WORKER_CACHE is None:
        _WORKER_CACHE = PartCache(max_entries=64)
    try:
        return check(design_from_dict(values), _WORKER_CACHE)
    except VineDesignError as exc:  # sent back as words: the project's errors do not all pickle
        return {"error": str(exc)}


def ignore_sigint() -> None:
    """Worker initializer: Ctrl-C reaches the whole process group; the server stops its workers."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


# -- outputs -----------------------------------------------------------------------------------

def design_toml(design: Design, text: str | None) -> str:
    """The design as TOML: the original file's text with the changed values written in place
    (comments and layout kept, by tomlkit), or a fresh document when there is no file."""
    doc = tomlkit.parse(text) if text is not None else tomlkit.document()
    for section, fields in design.as_dict().items():
        if section not in doc:
            doc[section] = tomlkit.table()
        table = doc[section]
        for key, value in fields.items():
            if key in table and type(table[key].unwrap()) is type(value) and table[key].unwrap() == value:
                continue  # unchanged: keep the file's own spelling of it
            table[key] = value  # tomlkit keeps the line's comment
    return tomlkit.dumps(doc)


def build_files(design: Design, cache: PartCache) -> dict[str, bytes]:
    """The files ``vinedesign build`` writes, written the same way (into a temporary folder)."""
    parts = cache.parts(design)
    built = [BuiltPart(spec, parts[spec.name].solid, parts[spec.name].mesh, parts[spec.name].seconds)
             for spec in PARTS]
    files = assembly_files(design, built)
    files.update(kit_files(design, built))  # plates, BOM, instructions: as `vinedesign build` writes them
    mass, files[MASS_JSON] = mass_files(design, {b.name: b.solid for b in built})  # and what the device weighs
    with tempfile.TemporaryDirectory(prefix="vinedesign-web-") as tmp:
        write_build(design, built, Path(tmp), files, mass=mass)
        return {p.name: p.read_bytes() for p in sorted(Path(tmp).iterdir())}


def build_zip(design: Design, cache: PartCache) -> bytes:
    return _zip(build_files(design, cache))


def _zip(files: Mapping[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in files.items():
            z.writestr(name, data)
    return buf.getvalue()


def controller_files(design: Design, plan_json: dict | None) -> dict[str, bytes]:
    """``controller.json`` and ``program.json`` as ``vinedesign config --plan`` writes them,
    checked with the board's own rules."""
    dev = derive(design)
    cfg = C.build_config(dev)
    if plan_json is not None:
        C.check_plan(plan_json, dev, dev.turn_model(), "design page plan", False)
    program = C.build_program(plan_json if plan_json is not None else {"steps": []}, cfg, "design page")
    C.validate(cfg, program)
    return {"controller.json": C.dump(cfg), "program.json": C.dump(program)}


def controller_zip(design: Design, plan_json: dict | None) -> bytes:
    return _zip(controller_files(design, plan_json))


# -- planning ----------------------------------------------------------------------------------

def map_names() -> list[str]:
    return list(shipped_maps())


def shipped_map(name: str):
    """A shipped map by name (InputError naming the valid ones), as (WorkspaceMap, GeoJSON dict)."""
    maps = shipped_maps()
    if name not in maps:
        raise InputError(f"map = {name!r}: not a shipped map; valid: one of {', '.join(maps)}, or upload a GeoJSON map")
    if name not in _SHIPPED:  # a map keeps its inflation and visibility graph: load each once
        wmap = load_map(maps[name])
        _SHIPPED[name] = (wmap, map_to_geojson(wmap))
    return _SHIPPED[name]


_SHIPPED: dict[str, tuple] = {}


def parse_map_geojson(data: Any, source: str = "uploaded map"):
    """An uploaded GeoJSON map, validated by the planner's own map loader."""
    wmap = parse_map(data, source=source)
    return wmap, map_to_geojson(wmap)



def plan(design: Design, wmap, start: tuple[float, float, float], goal: tuple[float, ...]) -> dict:
    """The plan ``vinedesign plan DESIGN --start X,Y,H --goal X,Y[,H] [--map M] --json`` gives: the
    device's turn model, wrinkle spacing, first/last growth and body width, the command's other
    defaults, as the same document (bound to the design, its steps the board program)."""
    dev = derive(design)
    problem = problem_from_device(dev, Pose(*(float(v) for v in start)), (float(goal[0]), float(goal[1])),
                                  float(goal[2]) if len(goal) == 3 else None)
    result = run_plan(problem, wmap)
    out = plan_document(result, dev)
    out["body_width_mm"] = problem.body_width_mm
    out["spacing_mm"] = problem.spacing_mm
    return seal(out)  # the hash covers the two fields added here
