"""The limits on everything a user can make large, in one place, each with its name and reason.

Every input a user sizes (a string in a design, the rows of a measurement file, the obstacles of
a map or a scene, the triangles of a mesh, the wrinkles a planner may use, the facets a chord
error implies, a path name) is checked against one of these before the work it would cause
starts. A value over its limit is refused with :class:`vinedesign.errors.InputError` (or a
design :class:`~vinedesign.errors.Problem`), exit 2, with a message naming the field, the
value, the rule and what is valid; :func:`over_limit` writes that message.

The limits leave a wide margin over every real use (the shipped maps have at most 15
obstacles, the synthetic measurement file 130 rows, the reference build 17,500 triangles), and
they bound the time of a refused or accepted input to seconds on a 2-core machine (figures in
docs/limits.md, measured by ``studies/bench_limits.py``). The file-size limits of each kind of
input file are :data:`vinedesign.inputs.LIMITS` (listed in docs/limits.md too).
"""

from __future__ import annotations

import os

from vinedesign.errors import InputError

#: Longest string value in a design (characters): labels such as ``servo.model``. A 1 MB string
#: kept ``predict`` busy past 150 s (it is echoed, hashed and compared through every derivation).
MAX_DESIGN_STRING_CHARS = 200
#: Longest text of a value or key quoted back in a message (characters; longer ones are cut).
MAX_QUOTED_CHARS = 80
#: Most measured turns (data rows) in a calibration measurement file. The paper measured about
#: 100; a 300,000-row file ran for minutes.
MAX_MEASUREMENT_ROWS = 20_000
#: Most obstacle polygons in a planar map (every plan checks the body against each): a plan among
#: 100 small squares took 4.5 s of CPU, among 500 14 s (docs/limits.md); 10,000 ran for minutes.
MAX_MAP_OBSTACLES = 500
#: Most ring positions (vertices) in all of a planar map's polygons together (100 per obstacle).
MAX_MAP_VERTICES = 50_000
#: Most obstacles (boxes and meshes) in a 3D scene, from the scene file and --box/--mesh together:
#: plan3d among 2,000 boxes off the path took 5 s of CPU; 10,000 ran for minutes.
MAX_SCENE_OBSTACLES = 1_000
#: Most triangles in one mesh obstacle, and in all of a scene's meshes together. A 2.6 M-triangle
#: mesh (1.2 GB as text) took minutes to load and build its collision tree.
MAX_MESH_TRIANGLES = 500_000
#: Largest mesh file read for a 3D scene (bytes): 500,000 triangles as binary STL are 25 MB,
#: as ASCII STL or OBJ a few times that.
MAX_MESH_FILE_BYTES = 128 << 20
#: Smallest ``print_fit.chord_error_mm`` (mm). Facet counts grow as 1/sqrt(chord error) per circle
#: and ``check`` places every part in every state of the cycle: on this machine under load it took
#: 16 s at the default 0.05 mm, 51 s at 0.005 mm and 91 s at 0.001 mm (docs/limits.md). 0.01 mm is
#: a fifth of a fine layer height, far below what a printer resolves.
MIN_CHORD_ERROR_MM = 0.01
#: Most search expansions of ``plan3d --max-expansions`` among obstacles: about 2.5 ms of CPU each
#: (2,000 took 7 s with the start-up), so 20,000 are about a minute.
MAX_PLAN3D_EXPANSIONS = 20_000
#: Most designs in one sweep: the whole analytic sweep with its CSV runs at about 38,000 designs/s
#: (docs/sweeps.md), so 10 million take some 4-5 minutes and a 5 GB CSV. (It was 10^9: 7 hours.)
MAX_SWEEP_DESIGNS = 10_000_000
#: Most designs in a ``sweep --geometry`` (every one built as meshes, about 1.6 designs/s on one
#: local worker: 1,000 take some 10 minutes; use a cluster, --scheduler, for more work per minute).
MAX_GEOMETRY_DESIGNS = 1_000
#: Most local worker processes of ``sweep --geometry --workers`` (each holds a mesh kernel and
#: some 150 MB; more than the cores only queue).
MAX_SWEEP_WORKERS = 64
#: Longest file or folder name a command writes (bytes of UTF-8): the file system's 255 less the
#: prefix and the longest suffix of the names written beside it (vinedesign.output's staging folder,
#: backup and journal: ``.NAME.vinedesign-journal.json``).
MAX_NAME_BYTES = 255 - len(".") - len(".vinedesign-journal.json")
#: Longest output path (bytes of UTF-8), below Linux's PATH_MAX of 4096 with room for the files
#: written inside the folder.
MAX_PATH_BYTES = 3_800


def quoted(value, limit: int = MAX_QUOTED_CHARS) -> str:
    """``repr(value)``, cut to ``limit`` characters with the total length said when longer."""
    text = repr(value)
    if len(text) <= limit:
        return text
    return f"{text[:limit - 3]}... ({len(text):,} characters)"


def over_limit(field: str, value, rule: str, valid: str) -> InputError:
    """The :class:`InputError` (exit 2) for a value over one of these limits: field, value, rule, valid."""
    shown = value if isinstance(value, (int, float)) and not isinstance(value, bool) else quoted(value)
    if isinstance(shown, int):
        shown = f"{shown:,}"
    return InputError(f"{field} = {shown}: {rule}; valid: {valid}")


def check_path_length(option: str, path: str) -> None:
    """Refuse an output path whose name or whole length the file system cannot hold (ENAMETOOLONG)."""
    raw = os.fspath(path)
    absolute = os.path.abspath(raw).encode("utf-8", "surrogateescape")
    if len(absolute) > MAX_PATH_BYTES:
        raise over_limit(option, raw, f"the path is {len(absolute):,} bytes long, more than the {MAX_PATH_BYTES:,} "
                         "a command writes", f"a path of at most {MAX_PATH_BYTES:,} bytes")
    for part in absolute.split(b"/"):
        if len(part) > MAX_NAME_BYTES:
            raise over_limit(option, raw, f"the name {quoted(part.decode('utf-8', 'replace'), 40)} is {len(part)} "
                             f"bytes long, more than the {MAX_NAME_BYTES} a name may be (the file system allows 255, and "
                             "vinedesign writes temporary names beside it)", f"names of at most {MAX_NAME_BYTES} bytes")
