"""The design page's server: a Starlette (ASGI) application.

The server is stateless about the design: every request carries the page's current values as
``{"values": {"section.key": value, ...}}`` (the changes from the served file), and the server
validates them with the loader, exactly like ``--set``. What it keeps are caches: the parts by
the hash of their inputs (:class:`~vinedesign.web.engine.PartCache`), check reports and uploaded
maps. The only request that writes to disk is ``/api/save``, and only a valid design, to a
``.toml`` path inside the project folder.

Every request first passes the door of :mod:`vinedesign.web.gate` (Host, Origin, session token,
JSON content type). Errors are JSON ``{"error": message, "problems": [...]}``: 400 for a
malformed request (including JSON nested deeper than :data:`MAX_JSON_DEPTH`, a whole number
beyond 2^53, a string that is not Unicode text), 403 refused by the door, 404, 409 for a file
that exists, 413 for a body over :data:`MAX_BODY_BYTES`, 415 for a POST that is not JSON, 422
for a design (or plan, or map) that breaks a rule -- the message is the loader's or planner's
own -- and 429 when :data:`MAX_PENDING_CHECKS` checks are already waiting for the worker.
"""

from __future__ import annotations

import asyncio
import hashlib
import json
import math
import multiprocessing
import os
import struct
import sys
import threading
import time
import traceback
from collections import OrderedDict
import concurrent.futures.process
from concurrent.futures import Future, ProcessPoolExecutor
from pathlib import Path
from typing import Any

from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.middleware import Middleware
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles

from vinedesign import inputs
from vinedesign.errors import InputError
from vinedesign.lifetime import worker_init
from vinedesign.output import write_file_atomic
from vinedesign.web import engine as E
from vinedesign.web.blame import attribute
from vinedesign.web.calib import calibration_from_upload
from vinedesign.web.live import read_log
from vinedesign.web.plan3d import DEFAULTS as PLAN3D_DEFAULTS
from vinedesign.web.plan3d import plan3d_query
from vinedesign.web.presets import partial_toml, preset_values
from vinedesign.web.controls import controls
from vinedesign.web.gate import Door, Gate

STATIC = Path(__file__).with_name("static")
#: Largest request body accepted (a GeoJSON upload is the biggest legitimate one).
MAX_BODY_BYTES = 2 * 1024 * 1024
#: Most values one request may carry (the schema has about a hundred keys).
MAX_VALUES = 500
#: Deepest nesting of arrays and objects a request may have (a GeoJSON map is about 7 deep).
MAX_JSON_DEPTH = 32
#: Largest whole number a request may carry: 2^53, beyond which a double is no longer exact.
MAX_JSON_INT = 2 ** 53
#: Longest name of one folder or file in a save path (bytes, as UTF-8; the usual file-system limit).
MAX_NAME_BYTES = 255
#: Longest save path (characters).
MAX_PATH_CHARS = 1024
#: Most checks waiting for (or running in) the check worker at once; one more gets 429. The page
#: itself keeps at most one in flight (it asks for the latest values when an answer comes).
MAX_PENDING_CHECKS = 4
MAGIC = b"VDS1"


class BadRequest(Exception):
    """A request the server refuses: HTTP status, message, the loader's problems, and what kind
    of thing was wrong (``request``, ``design``: the values break a rule, ``geometry``: a valid
    design whose parts the kernel cannot build, ``input``: a plan, map or other input)."""

    def __init__(self, status: int, message: str, problems: list | None = None, kind: str = "request"):
        super().__init__(message)
        self.status, self.message, self.problems, self.kind = status, message, problems or [], kind


def _error(status: int, message: str, problems: list | None = None, kind: str = "request") -> JSONResponse:
    message = message.encode("utf-8", "backslashreplace").decode("utf-8")  # an echoed lone surrogate stays printable
    return JSONResponse({"error": message, "kind": kind, "problems": problems or []}, status_code=status)


async def _body(request: Request) -> dict:
    """The JSON object of the request, read with a size limit."""
    length = request.headers.get("content-length")
    if length is not None:
        try:
            n = int(length)
        except ValueError:
            raise BadRequest(400, f"Content-Length = {length!r}: not a number; valid: the body's size in bytes")
        if n > MAX_BODY_BYTES:
            raise BadRequest(413, f"request body of {n} bytes is too large; valid: at most {MAX_BODY_BYTES} bytes")
    chunks, size = [], 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > MAX_BODY_BYTES:
            raise BadRequest(413, f"request body is larger than {MAX_BODY_BYTES} bytes; valid: at most "
                                  f"{MAX_BODY_BYTES} bytes")
        chunks.append(chunk)
    raw = b"".join(chunks)
    if not raw:
        return {}
    try:
        data = json.loads(raw, parse_int=_whole)
    except RecursionError:
        raise BadRequest(400, f"request body: JSON nested too deep to read; valid: at most {MAX_JSON_DEPTH} levels "
                              "of arrays and objects") from None
    except ValueError as exc:  # JSONDecodeError, UnicodeDecodeError, a number of over 4300 digits
        raise BadRequest(400, f"request body is not JSON ({str(exc)[:200]}); valid: a JSON object like "
                              '{"values": {"wrinkle_inducer.rotation_deg": 15}}') from None
    _check_json(data)
    if not isinstance(data, dict):
        raise BadRequest(400, f"request body is a JSON {type(data).__name__}; valid: a JSON object like "
                              '{"values": {...}}')
    return data


class _LongNumber:
    """A whole number written with more digits than any field takes (refused by :func:`_check_json`,
    which knows the field; Python's own limit of 4300 digits would not name it)."""

    def __init__(self, digits: int):
        self.digits = digits


def _whole(text: str) -> int | _LongNumber:
    return int(text) if len(text) <= 20 else _LongNumber(len(text.lstrip("-")))


def _check_json(data: Any) -> None:
    """Refuse what JSON can carry but no field of the API takes: nesting deeper than
    :data:`MAX_JSON_DEPTH`, whole numbers beyond +-:data:`MAX_JSON_INT`, and strings (or keys) that
    are not Unicode text (a lone surrogate such as ``"\\ud800"`` cannot be written as UTF-8). The
    walk is iterative, so the check itself cannot overflow the stack."""
    stack: list[tuple[Any, str, int]] = [(data, "body", 1)]
    while stack:
        v, where, depth = stack.pop()
        if isinstance(v, (dict, list)):
            if depth > MAX_JSON_DEPTH:
                raise BadRequest(400, f"{where}: nested {depth} levels deep; valid: at most {MAX_JSON_DEPTH} levels "
                                      "of arrays and objects")
            items = v.items() if isinstance(v, dict) else enumerate(v)
            for k, x in items:
                if isinstance(k, str):
                    _text(k, f"{where}: a key")
                    name = f"{where}.{k[:60]}" if where != "body" else k[:60]
                else:
                    name = f"{where}[{k}]"
                stack.append((x, name, depth + 1))
        elif isinstance(v, str):
            _text(v, where)
        elif isinstance(v, _LongNumber) or (isinstance(v, int) and not isinstance(v, bool) and abs(v) > MAX_JSON_INT):
            digits = v.digits if isinstance(v, _LongNumber) else len(str(abs(v)))
            raise BadRequest(400, f"{where} = a whole number of {digits} digits: too large; valid: a number between "
                                  f"-{MAX_JSON_INT} and {MAX_JSON_INT} (2^53)")


def _text(s: str, where: str) -> None:
    try:
        s.encode("utf-8")
    except UnicodeEncodeError as exc:
        raise BadRequest(400, f"{where} = {s[:40]!r}: holds {s[exc.start]!r} (a lone surrogate), which is not "
                              "Unicode text; valid: text that can be written as UTF-8") from None


def _values(data: dict) -> dict:
    values = data.get("values", {})
    if not isinstance(values, dict):
        raise BadRequest(400, f"values = {values!r:.80}: must be an object of \"section.key\": value; valid: e.g. "
                              '{"wrinkle_inducer.rotation_deg": 15}')
    if len(values) > MAX_VALUES:
        raise BadRequest(413, f"values: {len(values)} entries is too many; valid: at most {MAX_VALUES}")
    return values


def _numbers(name: str, v: Any, lengths: tuple[int, ...], example: str) -> tuple[float, ...]:
    want = " or ".join(str(n) for n in lengths)

    def refused(*_) -> BadRequest:
        return BadRequest(400, f"{name} = {json.dumps(v)[:80]}: must be a list of {want} finite numbers "
                               f"(mm, heading deg CCW from +x); valid: e.g. {example}")

    if not (isinstance(v, list) and len(v) in lengths):
        raise refused()
    return tuple(inputs.number(name, x, text_ok=False, fail=refused) for x in v)  # the one number validator


class DesignServer:
    """The state the routes share: the served design, its text and the caches."""

    def __init__(self, design_path: str | Path | None, root: str | Path | None = None):
        self.root = Path(root or os.getcwd()).resolve()
        self.base = E.load(design_path)
        path = Path(self.base.source) if self.base.source else None
        self.text = path.read_text(encoding="utf-8") if path and path.exists() else None
        self.parts = E.PartCache()
        self._pool: ProcessPoolExecutor | None = None
        self._closed = False
        self._pending: dict[str, Future] = {}
        self._checks: OrderedDict[str, dict] = OrderedDict()
        self._maps: OrderedDict[str, Any] = OrderedDict()
        self._lock = threading.Lock()
        self._presets: list[dict] | None = None

    # -- helpers ---------------------------------------------------------------------------
    @property
    def presets(self) -> list[dict]:
        """The shipped designs, as changes from the served one (computed once)."""
        if self._presets is None:
            self._presets = preset_values(self.base)
        return self._presets

    def toml(self, design, preset: Any) -> str:
        """The design's TOML: a partial file over ``preset`` (a shipped design's name), or the served
        file with the changed values written in place."""
        if preset is None:
            return E.design_toml(design, self.text)
        if not isinstance(preset, str):
            raise BadRequest(400, f"preset = {json.dumps(preset)[:80]}: valid: a shipped design's name "
                                  f"({', '.join(p['name'] for p in self.presets)}) or null")
        return partial_toml(design, preset)

    def design(self, values: dict):
        try:
            return E.design_with(self.base, values)
        except E.DesignError as exc:
            raise BadRequest(422, str(exc), E.problems(exc), kind="design") from None

    def check(self, design) -> dict:
        """The check report of ``design``, computed in the worker process (cached by hash; a
        request for a design being checked waits for that check rather than starting another)."""
        return self.check_future(design).result()

    def check_future(self, design) -> Future:
        with self._lock:
            hit = self._checks.get(design.hash)
            if hit is not None:
                done: Future = Future()
                done.set_result(hit)
                return done
            pending = self._pending.get(design.hash)
            if pending is not None:
                return pending
            if self._closed:  # stopping: no new worker (a warm start's check may ask after close())
                raise BadRequest(503, "check: the server is stopping; valid: ask again after it restarts")
            if self._pool is None:
                self._pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                                                 initializer=worker_init, initargs=(os.getpid(),))
            if len(self._pending) >= MAX_PENDING_CHECKS:
                raise BadRequest(429, f"check: {len(self._pending)} checks are already waiting for the check worker; "
                                      f"valid: at most {MAX_PENDING_CHECKS} at once -- ask again when one is answered "
                                      "(the page asks for its latest values only)")
            raw = self._pool.submit(E.check_values, design.as_dict())
            out: Future = Future()
            self._pending[design.hash] = out

        def finished(f: Future) -> None:
            try:
                report = f.result()
            except Exception as exc:  # the worker died: say so, do not cache
                report = {"error": f"the check failed ({type(exc).__name__}: {exc})"}
            with self._lock:
                self._pending.pop(design.hash, None)
                if "error" not in report:
                    self._checks[design.hash] = report
                    while len(self._checks) > 32:
                        self._checks.popitem(last=False)
            if "error" in report:
                out.set_exception(BadRequest(422, report["error"], kind="geometry"))
            else:
                out.set_result(report)

        raw.add_done_callback(finished)
        return out

    def close(self) -> None:
        """Stop the worker process now: a check still running is dropped, not waited for (its
        waiters get an error), so a stopped server ends in well under a second."""
        with self._lock:
            pool, self._pool, self._closed = self._pool, None, True
        if pool is None:
            return
        procs = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            p.terminate()
        for p in procs:
            p.join(timeout=10)
        pool.shutdown(wait=True)
        # the executor's manager thread has closed its wake-up pipe; drop it from the interpreter's
        # exit hook's table, which would otherwise write to the closed pipe at exit (a stray
        # "Exception ignored ... Bad file descriptor" after a stop)
        thread = getattr(pool, "_executor_manager_thread", None)
        if thread is not None:
            concurrent.futures.process._threads_wakeups.pop(thread, None)

    def workspace(self, spec: Any):
        """The map of a plan request: a shipped map's name, or an uploaded GeoJSON object."""
        if spec is None or spec == "":
            return None, None
        if isinstance(spec, str):
            return E.shipped_map(spec)
        if isinstance(spec, dict):
            key = hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()
            with self._lock:
                hit = self._maps.get(key)
            if hit is None:
                hit = E.parse_map_geojson(spec)
                with self._lock:
                    self._maps[key] = hit
                    while len(self._maps) > 8:
                        self._maps.popitem(last=False)
            return hit
        raise BadRequest(400, f"map = {json.dumps(spec)[:80]}: valid: a shipped map's name ({', '.join(E.map_names())}) "
                              "or a GeoJSON FeatureCollection object")

    def plan(self, data: dict, design) -> dict:
        start = _numbers("start", data.get("start"), (3,), "[300, 300, 0]")
        goal = _numbers("goal", data.get("goal"), (2, 3), "[3000, 1700]")
        wmap, _ = self.workspace(data.get("map"))
        return E.plan(design, wmap, start, goal)

    def save_path(self, text: Any) -> Path:
        if not isinstance(text, str) or not text.strip():
            raise BadRequest(400, f"path = {text!r:.80}: valid: a file name ending in .toml inside {self.root}")
        if "\x00" in text:
            raise BadRequest(400, f"path = {text!r:.80}: holds a NUL character, which no file name may; valid: e.g. "
                                  "parts/my-design.toml")
        if len(text) > MAX_PATH_CHARS:
            raise BadRequest(400, f"path = {text[:40]!r}... ({len(text)} characters): too long; valid: at most "
                                  f"{MAX_PATH_CHARS} characters")
        for name in Path(text).parts:
            if len(name.encode("utf-8")) > MAX_NAME_BYTES:
                raise BadRequest(400, f"path = {text[:40]!r}...: the name {name[:20]!r}... is "
                                      f"{len(name.encode('utf-8'))} bytes long; valid: at most {MAX_NAME_BYTES} bytes "
                                      "per folder or file name")
        p = Path(text)
        try:
            full = (p if p.is_absolute() else self.root / p).resolve()
        except (OSError, RuntimeError) as exc:  # a symlink loop, a name the file system refuses
            raise BadRequest(400, f"path = {text!r:.80}: cannot be resolved ({exc}); valid: e.g. "
                                  "parts/my-design.toml") from None
        if not full.is_relative_to(self.root):
            raise BadRequest(400, f"path = {text!r}: is outside the project folder {self.root}; valid: a path "
                                  "inside it, e.g. parts/my-design.toml")
        if full.suffix != ".toml":
            raise BadRequest(400, f"path = {text!r}: a design file must end in .toml; valid: e.g. parts/my-design.toml")
        if not full.parent.is_dir():
            raise BadRequest(400, f"path = {text!r}: the folder {full.parent} does not exist; valid: a path in an "
                                  "existing folder of the project")
        return full


def _scene_bytes(scene: dict, have: set[str]) -> bytes:
    """The scene as one binary message: magic, header length, JSON header, then the float32
    vertex and uint32 index buffers of every mesh the page does not have yet."""
    blobs, listing, offset = [], [], 0
    for mesh_id, (verts, faces) in scene["meshes"].items():
        if mesh_id in have:
            continue
        v, f = verts.tobytes(), faces.tobytes()
        listing.append({"id": mesh_id, "offset": offset, "vertices": int(len(verts)), "triangles": int(len(faces))})
        blobs += [v, f]
        offset += len(v) + len(f)
    header = {k: scene[k] for k in ("design_hash", "instances", "built", "states")}
    header["meshes"] = listing
    head = json.dumps(header, separators=(",", ":")).encode()
    head += b" " * (-len(head) % 4)
    return MAGIC + struct.pack("<I", len(head)) + head + b"".join(blobs)


def _warm(srv: DesignServer) -> None:
    """Build the served design's parts into the cache (a part that cannot be built is reported by
    the first /api/scene, which builds it again, with the kernel's message)."""
    try:
        srv.parts.parts(srv.base)
    except E.VineDesignError:
        pass


def create_app(design_path: str | Path | None = None, root: str | Path | None = None, warm: bool = False,
               door: Door | None = None) -> Starlette:
    """The design page application for ``design_path`` (default: the reference design).

    ``door`` is what :class:`vinedesign.web.gate.Gate` lets in (default: a fresh random token,
    loopback host names, any port until ``door.port`` is set); it is ``app.state.door``."""
    door = door or Door()
    srv = DesignServer(design_path, root)
    if warm:  # build the served design's parts, and start its check (and the worker), while the page loads:
        # the server answers at once (the page, its controls and the prediction need no part); the
        # first /api/scene waits on the part cache's lock for this build rather than starting another
        srv.warming = threading.Thread(target=_warm, args=(srv,), name="warm-parts", daemon=True)
        srv.warming.start()
        srv.check_future(srv.base)

    def guarded(handler):
        async def route(request: Request):
            try:
                return await handler(request)
            except BadRequest as exc:
                return _error(exc.status, exc.message, exc.problems, exc.kind)
            except E.GeometryError as exc:
                return _error(422, str(exc), kind="geometry")
            except E.VineDesignError as exc:
                return _error(422, str(exc), kind="input")
            except Exception as exc:  # a bug: a JSON answer, the traceback in the server's log only
                traceback.print_exc(file=sys.stderr)
                return _error(500, f"{request.url.path}: the server failed ({type(exc).__name__}); this is a bug in "
                                   "vinedesign -- please report it with the request", kind="internal")
        return route

    async def index(request: Request):
        return FileResponse(STATIC / "index.html", headers={"Cache-Control": "no-cache"})

    async def schema(request: Request):
        return JSONResponse({
            "design_source": srv.base.source, "design_hash": srv.base.hash,
            "sections": controls(srv.base), "states": E.states(srv.base), "maps": E.map_names(),
            "plan_defaults": {"map": "clutter5", "start": [300, 400, 10], "goal": [3700, 1600]},
            "max_body_bytes": MAX_BODY_BYTES, "root": str(srv.root), "presets": srv.presets, "plan3d_defaults": PLAN3D_DEFAULTS,
        })

    async def evaluate(request: Request):
        data = await _body(request)
        values = _values(data)
        try:
            design = srv.design(values)
        except BadRequest as exc:  # each problem on the control the user changed, if the change caused it
            if exc.kind == "design":
                exc.problems = attribute(srv.base, values, exc.problems, data.get("changed"), data.get("previous"))
            raise
        cal = data.get("calibration")
        cal = calibration_from_upload(cal, str(data.get("calibration_name", "uploaded calibration"))[:80]) if cal else None
        return JSONResponse({"design_hash": design.hash, "prediction": E.predict(design, cal)})

    async def scene(request: Request):
        data = await _body(request)
        design = srv.design(_values(data))
        have = data.get("have", [])
        if not isinstance(have, list) or not all(isinstance(h, str) for h in have):
            raise BadRequest(400, "have: must be a list of mesh ids (strings)")
        t0 = time.perf_counter()
        built = await run_in_threadpool(E.scene, design, srv.parts)
        data = _scene_bytes(built, set(have))
        ms = (time.perf_counter() - t0) * 1e3
        return Response(data, media_type="application/octet-stream", headers={"Server-Timing": f"scene;dur={ms:.1f}"})

    async def check(request: Request):
        design = srv.design(_values(await _body(request)))
        return JSONResponse(await asyncio.wrap_future(srv.check_future(design)))

    async def inverse(request: Request):
        data = await _body(request)
        design = srv.design(_values(data))
        target = data.get("target_planar_turn_deg")
        if isinstance(target, bool) or not isinstance(target, (int, float)) or not math.isfinite(target):
            raise BadRequest(400, f"target_planar_turn_deg = {json.dumps(target)}: must be a finite number of "
                                  "degrees; valid: e.g. 25")
        return JSONResponse(await run_in_threadpool(E.inverse, design, float(target)))

    async def map_get(request: Request):
        _, geojson = E.shipped_map(request.path_params["name"])
        return JSONResponse(geojson)

    async def map_upload(request: Request):
        data = await _body(request)
        _, geojson = srv.workspace(data.get("map", data) if "map" in data else data)
        return JSONResponse(geojson)

    async def plan(request: Request):
        data = await _body(request)
        design = srv.design(_values(data))
        return JSONResponse(await run_in_threadpool(srv.plan, data, design))

    def attachment(data: bytes, name: str, media: str) -> Response:
        return Response(data, media_type=media, headers={"Content-Disposition": f'attachment; filename="{name}"'})

    async def download_toml(request: Request):
        data = await _body(request)
        design = srv.design(_values(data))
        return attachment(srv.toml(design, data.get("preset")).encode(), f"design-{design.hash}.toml",
                          "application/toml")

    async def download_build(request: Request):
        design = srv.design(_values(await _body(request)))
        data = await run_in_threadpool(E.build_zip, design, srv.parts)
        return attachment(data, f"build-{design.hash}.zip", "application/zip")

    async def download_controller(request: Request):
        data = await _body(request)
        design = srv.design(_values(data))
        plan_json = await run_in_threadpool(srv.plan, data, design) if data.get("goal") is not None else None
        return attachment(E.controller_zip(design, plan_json), f"controller-{design.hash}.zip", "application/zip")

    async def save(request: Request):
        data = await _body(request)
        path = srv.save_path(data.get("path"))
        design = srv.design(_values(data))
        if path.exists() and data.get("overwrite") is not True:
            raise BadRequest(409, f"path = {data.get('path')!r}: the file exists; valid: a new name, or "
                                  "overwrite: true to replace it")
        text = srv.toml(design, data.get("preset"))
        try:  # the one atomic writer; the file gets the mode any file the user makes gets (the umask's)
            write_file_atomic(path, text.encode("utf-8"), "path")
        except InputError as exc:  # a full disk, a read-only folder, a name the file system refuses
            raise BadRequest(400, f"{exc}".replace(str(path), repr(data.get("path"))[:80])) from None
        return JSONResponse({"path": str(path.relative_to(srv.root)), "design_hash": design.hash,
                             "bytes": len(text.encode())})

    async def plan3d(request: Request):
        data = await _body(request)
        design = srv.design(_values(data))
        return JSONResponse(await run_in_threadpool(plan3d_query, design, data))

    async def live(request: Request):
        q = request.query_params
        try:
            offset = int(q.get("offset", "0"))
        except ValueError:
            raise BadRequest(400, f"offset = {q.get('offset')!r}: valid: a whole number of bytes >= 0")
        return JSONResponse(await run_in_threadpool(read_log, srv.root, q.get("path"), offset))

    async def not_found(request: Request, exc):
        return _error(404, f"{request.url.path}: no such page or API; valid: / and /api/...")

    async def not_allowed(request: Request, exc):
        return _error(405, f"{request.method} {request.url.path}: this method is not taken here; valid: GET for / and "
                           "/api/schema, /api/maps/NAME; POST (JSON) for the other /api/... routes")

    routes = [
        Route("/", index),
        Route("/api/schema", guarded(schema)),
        Route("/api/evaluate", guarded(evaluate), methods=["POST"]),
        Route("/api/scene", guarded(scene), methods=["POST"]),
        Route("/api/check", guarded(check), methods=["POST"]),
        Route("/api/inverse", guarded(inverse), methods=["POST"]),
        Route("/api/maps/{name}", guarded(map_get)),
        Route("/api/map", guarded(map_upload), methods=["POST"]),
        Route("/api/plan", guarded(plan), methods=["POST"]),
        Route("/api/download/design.toml", guarded(download_toml), methods=["POST"]),
        Route("/api/download/build.zip", guarded(download_build), methods=["POST"]),
        Route("/api/download/controller.zip", guarded(download_controller), methods=["POST"]),
        Route("/api/save", guarded(save), methods=["POST"]),
        Route("/api/live", guarded(live)),
        Route("/api/plan3d", guarded(plan3d), methods=["POST"]),
        Mount("/static", StaticFiles(directory=STATIC), name="static"),
    ]
    app = Starlette(routes=routes, exception_handlers={404: not_found, 405: not_allowed}, middleware=[Middleware(Gate, door=door)])
    app.state.server = srv
    app.state.door = door
    return app
