"""A small 3MF writer (3MF Core Specification 1.3): named mesh objects, build items, printable flags.

trimesh's 3MF export has no way to mark an item not printable, which the assembly file needs
(bought parts shown, not printed) and which PrusaSlicer honours; a 3MF is a zip of three XML
files, so vinedesign writes it directly. Units are millimetres. Each object is one mesh; each
build item places one object with a 3x4 affine transform (3MF's row-vector order: the transpose
of the column-vector matrix's upper 3x4, flattened).
"""

from __future__ import annotations

import io
import zipfile
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import numpy as np

CONTENT_TYPES = """<?xml version="1.0" encoding="UTF-8"?>
<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types">
 <Default Extension="rels" ContentType="application/vnd.openxmlformats-package.relationships+xml"/>
 <Default Extension="model" ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/>
</Types>
"""
RELS = """<?xml version="1.0" encoding="UTF-8"?>
<Relationships xmlns="http://schemas.openxmlformats.org/package/2006/relationships">
 <Relationship Target="/3D/3dmodel.model" Id="rel0" Type="http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"/>
</Relationships>
"""


@dataclass
class Item:
    """One object of a 3MF file: a mesh (vertices (n, 3), triangles (m, 3)) placed by ``transform``."""

    name: str
    vertices: np.ndarray
    triangles: np.ndarray
    transform: np.ndarray
    printable: bool = True
    #: per-object slicer settings (PrusaSlicer keys), written to Metadata/Slic3r_PE_model.config
    settings: dict | None = None


def _transform_attr(m: np.ndarray) -> str:
    m = np.asarray(m, dtype=float)
    return " ".join(f"{v:.9g}" for v in m[:3, :4].T.reshape(-1))


def _mesh_xml(verts: np.ndarray, tris: np.ndarray) -> str:
    v = "\n".join(f'     <vertex x="{x:.6f}" y="{y:.6f}" z="{z:.6f}"/>' for x, y, z in np.asarray(verts, float))
    t = "\n".join(f'     <triangle v1="{a}" v2="{b}" v3="{c}"/>' for a, b, c in np.asarray(tris, np.int64))
    return f"   <mesh>\n    <vertices>\n{v}\n    </vertices>\n    <triangles>\n{t}\n    </triangles>\n   </mesh>\n"


def _model_config(items: list[Item]) -> str:
    """PrusaSlicer's per-object settings: each object's name and settings, its one volume's triangles."""
    out = ['<?xml version="1.0" encoding="UTF-8"?>', "<config>"]
    for i, it in enumerate(items, start=1):
        out.append(f' <object id="{i}" instances_count="1">')
        out.append(f'  <metadata type="object" key="name" value={quoteattr(it.name)}/>')
        for k, v in sorted((it.settings or {}).items()):
            out.append(f'  <metadata type="object" key={quoteattr(k)} value={quoteattr(str(v))}/>')
        out.append(f'  <volume firstid="0" lastid="{len(it.triangles) - 1}">')
        out.append(f'   <metadata type="volume" key="name" value={quoteattr(it.name)}/>')
        out.append("  </volume>")
        out.append(" </object>")
    out.append("</config>")
    return "\n".join(out) + "\n"


def write_3mf(items: list[Item], title: str = "", slicer_config: str | None = None) -> bytes:
    """The 3MF file (bytes) holding ``items``, each its own object and build item.

    With ``slicer_config`` (the text of PrusaSlicer's ``Slic3r_PE.config``) the file is a PrusaSlicer
    project: that config and the per-object settings (:func:`_model_config`) go in ``Metadata/``."""
    objects, build = [], []
    for i, it in enumerate(items, start=1):
        objects.append(f'  <object id="{i}" name={quoteattr(it.name)} type="model">\n'
                       f"{_mesh_xml(it.vertices, it.triangles)}  </object>\n")
        build.append(f'  <item objectid="{i}" transform="{_transform_attr(it.transform)}" '
                     f'printable="{1 if it.printable else 0}"/>\n')
    model = ('<?xml version="1.0" encoding="UTF-8"?>\n'
             '<model unit="millimeter" xml:lang="en-US" '
             'xmlns="http://schemas.microsoft.com/3dmanufacturing/core/2015/02">\n'
             f' <metadata name="Title">{title}</metadata>\n'
             ' <metadata name="Application">vinedesign</metadata>\n'
             f" <resources>\n{''.join(objects)} </resources>\n <build>\n{''.join(build)} </build>\n</model>\n")
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as z:
        z.writestr("[Content_Types].xml", CONTENT_TYPES)
        z.writestr("_rels/.rels", RELS)
        z.writestr("3D/3dmodel.model", model)
        if slicer_config is not None:
            z.writestr("Metadata/Slic3r_PE.config", slicer_config)
            z.writestr("Metadata/Slic3r_PE_model.config", _model_config(items))
    return buf.getvalue()


def read_items(data: bytes) -> list[dict]:
    """The build items of a 3MF file: name, printable flag, transform and mesh (for tests and the BOM check)."""
    from lxml import etree

    ns = {"m": "http://schemas.microsoft.com/3dmanufacturing/core/2015/02"}
    with zipfile.ZipFile(io.BytesIO(data)) as z:
        root = etree.fromstring(z.read("3D/3dmodel.model"))
    objects = {}
    for o in root.iterfind("m:resources/m:object", ns):
        v = np.array([[float(e.get(k)) for k in "xyz"] for e in o.iterfind("m:mesh/m:vertices/m:vertex", ns)])
        t = np.array([[int(e.get(k)) for k in ("v1", "v2", "v3")]
                      for e in o.iterfind("m:mesh/m:triangles/m:triangle", ns)])
        objects[o.get("id")] = (o.get("name"), v, t)
    out = []
    for it in root.iterfind("m:build/m:item", ns):
        name, v, t = objects[it.get("objectid")]
        vals = [float(x) for x in it.get("transform", "1 0 0 0 1 0 0 0 1 0 0 0").split()]
        m = np.eye(4)
        m[:3, :4] = np.array(vals).reshape(4, 3).T
        out.append({"name": name, "printable": it.get("printable", "1") in ("1", "true"), "transform": m,
                    "vertices": v, "triangles": t})
    return out
