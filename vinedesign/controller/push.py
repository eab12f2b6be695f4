"""Push controller.json / program.json to the device, and ask what it runs.

A push: greeting (protocol, firmware and schema versions, active CRCs, state); refusal of
mismatched versions, oversize documents or a busy robot; for each document a staged
transfer (``begin`` / ``data`` with offsets / ``end``, after which the device has checked the
size, the CRC-32 and every rule); a ``verify`` in which the device reports the values it will
apply, compared here against what was sent (floats within single precision, nanosecond
pulse widths exactly); an atomic ``commit`` on the device; a final readback of the stored
bytes. Both documents are committed together: nothing on the device changes before the
commit, and the commit is one rename of the board's pair pointer (controller/vine_store.py).
"""

from __future__ import annotations

import base64
import json
import math
import struct
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from vinedesign.controller.link import DeviceError, Link, LinkError, crc32
from vinedesign.document_hash import edited

CHUNK = 288  # raw bytes per data frame: 384 base64 characters
DOC_FILES = {"config": "controller.json", "program": "program.json"}
LOCAL_SCHEMA = {"config": ("vinedesign.controller", 1), "program": ("vinedesign.program", 1)}


@dataclass
class PushResult:
    """What a push did: the committed CRCs, bytes of payload, frames and seconds."""

    crcs: dict[str, int] = field(default_factory=dict)
    payload_bytes: int = 0
    seconds: float = 0.0
    frames: int = 0
    link_bytes: int = 0


def f32(x: float) -> float:
    """``x`` rounded to single precision (the RP2040's float)."""
    return struct.unpack("<f", struct.pack("<f", x))[0]


def same_value(sent: Any, got: Any, path: str = "") -> str | None:
    """Where ``got`` (the device's reading) differs from ``sent``: a path, or None.

    Numbers are equal when they agree after rounding both to single precision.
    """
    if isinstance(sent, dict):
        if not isinstance(got, dict) or set(sent) != set(got):
            return path or "/"
        for k in sent:
            d = same_value(sent[k], got[k], f"{path}.{k}" if path else k)
            if d:
                return d
        return None
    if isinstance(sent, list):
        if not isinstance(got, list) or len(sent) != len(got):
            return path
        for i, (a, b) in enumerate(zip(sent, got)):
            d = same_value(a, b, f"{path}[{i}]")
            if d:
                return d
        return None
    if isinstance(sent, bool) or sent is None or isinstance(sent, str):
        return None if sent == got else path
    if isinstance(sent, (int, float)) and isinstance(got, (int, float)) and not isinstance(got, bool):
        if isinstance(sent, int) and isinstance(got, int):
            return None if sent == got else path
        a, b = f32(float(sent)), f32(float(got))
        return None if a == b or math.isclose(a, b, rel_tol=2.0 ** -23, abs_tol=0.0) else path
    return path


#: Without a ``tapes`` table a configuration has the top set's two tapes (the firmware's default).
DEFAULT_TAPES = {"left": {"set": "top", "compensation_servo": "compensation_right"},
                 "right": {"set": "top", "compensation_servo": "compensation_left"}}
SET_INDUCER = {"top": "inducer", "bottom": "inducer_bottom"}


def expected_apply(doc_name: str, doc: dict[str, Any], config: dict[str, Any] | None) -> dict[str, Any]:
    """What the device must report it applies, computed here independently of the firmware."""
    if doc_name == "config":
        ns = {}
        for name, sv in doc["servos"].items():
            ns[name] = {"safe": round(sv["safe_us"] * 1000)}
            for tape, tab in sv.items():  # one table per tape of the servo's inducer set
                if tape == "induce_range_us":   # variable angle: the range as sent, with the safe pulse (us)
                    ns[name]["induce_range"] = [float(x) for x in tab]
                    ns[name]["safe_us"] = float(sv["safe_us"])
                elif tape != "safe_us":
                    ns[name][tape] = {k[:-3]: round(v * 1000) for k, v in tab.items()}
        tapes = doc.get("tapes") or DEFAULT_TAPES
        applied_tapes = {t: [e.get("inducer_servo") or SET_INDUCER[e["set"]], e["compensation_servo"]]
                         for t, e in tapes.items()}
        return {"servo_duty_ns": ns, "gpio": dict(doc["pins"]), "design_hash": doc["provenance"]["design_hash"],
                "tapes": applied_tapes}
    mpc = config["roller"]["mm_per_count"]
    steps = []
    for st in doc["steps"]:
        steps.append(["grow", round(st["length_mm"] / mpc)] if st["op"] == "grow" else
                     ["wrinkle", st.get("tape", st.get("side"))]
                     + ([round(st["inducer_us"] * 1000)] if "inducer_us" in st else []))
    return {"steps": steps}


def check_applied(doc_name: str, doc: dict[str, Any], report: dict[str, Any], config: dict[str, Any] | None) -> None:
    """Raise DeviceError(18) when the device's verify report differs from the document sent."""
    if doc_name == "config":
        where = same_value(doc, report.get("values"))
        if where:
            raise DeviceError(18, f"verify: the device read {where} differently from the file sent")
    want = expected_apply(doc_name, doc, config)
    got = report.get("apply", {})
    for key, val in want.items():
        if key == "steps":
            g = got.get("steps", [])
            ok = len(g) == len(val) and all(
                a[0] == b[0] and (a[1] == b[1] if a[0] == "wrinkle" else abs(a[1] - b[1]) <= 1)
                and list(a[2:]) == list(b[2:]) for a, b in zip(val, g))
            if not ok:
                raise DeviceError(18, "verify: the device's program steps differ from the file sent")
        elif got.get(key) != val:
            raise DeviceError(18, f"verify: the device would apply {key} = {got.get(key)!r}, expected {val!r}")


def read_local(directory: str | Path) -> dict[str, bytes]:
    """The document files present in a config directory, as bytes."""
    d = Path(directory)
    out = {}
    for doc, name in DOC_FILES.items():
        p = d / name
        if p.is_file():
            out[doc] = p.read_bytes()
    return out


def edited_documents(docs: dict[str, bytes]) -> dict[str, str]:
    """``{document: why}`` for each local document that is not as ``vinedesign config`` wrote it: its
    content hash (:mod:`vinedesign.document_hash`) missing or not matching its content. A document
    that is not JSON is left to :func:`check_local`."""
    out = {}
    for name, data in docs.items():
        try:
            doc = json.loads(data)
        except (UnicodeDecodeError, json.JSONDecodeError):
            continue
        why = edited(doc)
        if why is not None:
            out[name] = why
    return out


def check_local(doc_name: str, data: bytes, hello: dict[str, Any]) -> dict[str, Any]:
    """Parse a local document and refuse it before sending when the device cannot take it."""
    try:
        doc = json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise DeviceError(16, f"{DOC_FILES[doc_name]} is not valid JSON: {e}") from None
    name, version = LOCAL_SCHEMA[doc_name]
    dev_version = (hello.get("schema") or {}).get(doc_name)
    file_version = doc.get("schema_version") if isinstance(doc, dict) else None
    if not isinstance(doc, dict) or doc.get("schema") != name:
        raise DeviceError(17, f"{DOC_FILES[doc_name]} schema {doc.get('schema') if isinstance(doc, dict) else None!r} is not {name!r}")
    if file_version != dev_version:
        raise DeviceError(17, f"{DOC_FILES[doc_name]} has schema_version {file_version!r}, the device's firmware "
                              f"{hello.get('fw')} supports schema_version {dev_version!r}")
    limit = (hello.get("max_bytes") or {}).get(doc_name)
    if limit is not None and len(data) > limit:
        raise DeviceError(11, f"{DOC_FILES[doc_name]} is {len(data)} bytes, the device accepts at most {limit}")
    return doc


def stage(link: Link, doc_name: str, data: bytes, chunk: int = CHUNK) -> dict[str, Any]:
    """Staged transfer and device-side validation of one document; returns the verify report."""
    crc = crc32(data)
    link.request("begin", {"doc": doc_name, "size": len(data), "crc": crc})
    off = 0
    while off < len(data):
        part = data[off:off + chunk]
        r = link.request("data", {"off": off, "b64": base64.b64encode(part).decode("ascii")})
        off = r["off"]
    link.request("end", {}, timeout_s=max(link.timeout_s, 5.0))
    return link.request("verify", {"doc": doc_name})


def readback(link: Link, doc_name: str, chunk: int = 384) -> bytes:
    """The bytes of the device's active document."""
    out = bytearray()
    size = None
    while size is None or len(out) < size:
        r = link.request("read", {"doc": doc_name, "off": len(out), "len": chunk})
        size = r["size"]
        part = base64.b64decode(r["b64"])
        if not part and len(out) < size:
            raise DeviceError(14, f"readback of {doc_name} stopped at {len(out)} of {size} bytes")
        out += part
    return bytes(out)


def push(link: Link, docs: dict[str, bytes], chunk: int = CHUNK,
         progress: Callable[[str], None] | None = None) -> PushResult:
    """Push documents (``{"config": bytes, "program": bytes}``, either may be missing) as one
    transaction.

    Each is staged and verified (the device checks a program against the configuration staged
    with it, or its active one), then one ``commit`` makes them the board's pair in a single
    atomic step and both are read back. A refusal or a cut anywhere before the commit leaves
    the board's pair, and its CRCs, as they were. The board is held for this client from the
    first ``begin`` until the push releases it; another client's push is refused meanwhile.
    """
    try:
        return _push(link, docs, chunk, progress or (lambda s: None))
    except DeviceError:
        link.release()  # refused: nothing was committed; let other clients have the board now
        raise


def _push(link: Link, docs: dict[str, bytes], chunk: int, say: Callable[[str], None]) -> PushResult:
    t0 = time.perf_counter()
    frames0, bytes0 = link.stats.frames, link.stats.bytes_sent + link.stats.bytes_received
    hello = link.hello()
    if hello.get("state") in ("running", "live"):
        raise DeviceError(10, f"the robot is {hello['state']}; push refused until it is idle")
    parsed = {name: check_local(name, data, hello) for name, data in docs.items()}
    config_doc = parsed.get("config")
    res = PushResult()
    order = [d for d in ("config", "program") if d in docs]
    for name in order:
        say(f"staging {DOC_FILES[name]} ({len(docs[name])} bytes)")
        report = stage(link, name, docs[name], chunk)
        if name == "program" and config_doc is None:
            values = link.request("values", {"doc": "config"})["values"]
            check_applied(name, parsed[name], report, values)
        else:
            check_applied(name, parsed[name], report, config_doc)
        say(f"verified {DOC_FILES[name]}: the device applies the values sent")
    crcs = {name: crc32(docs[name]) for name in order}
    try:
        link.request("commit", {"docs": crcs}, timeout_s=max(link.timeout_s, 5.0))
        checked = link
    except LinkError as exc:
        # the commit may or may not have reached the board: reconnect and ask (as MAVLink's mission
        # upload does), so that the outcome is known, not guessed
        checked = learn_outcome(link, crcs, exc)
        say(f"the connection was cut during the commit ({exc}); reconnected: the board holds the new pair")
    try:
        for name in order:
            back = readback(checked, name)
            if back != docs[name]:
                raise DeviceError(15, f"readback of {DOC_FILES[name]} differs from the file sent "
                                      f"(device {crc32(back):08x}, local {crcs[name]:08x})")
            res.crcs[name] = crcs[name]
    except LinkError as exc:
        checked = learn_outcome(checked, crcs, exc)
        res.crcs.update(crcs)
        say(f"the connection was cut during the readback ({exc}); reconnected: the board holds the new pair")
    say("committed " + " and ".join(f"{DOC_FILES[n]} crc {crcs[n]:08x}" for n in order)
        + " in one step, read back identical")
    checked.release()
    if checked is not link:
        checked.close()
    res.payload_bytes = sum(len(b) for b in docs.values())
    res.seconds = time.perf_counter() - t0
    res.frames = link.stats.frames - frames0
    res.link_bytes = link.stats.bytes_sent + link.stats.bytes_received - bytes0
    return res


def learn_outcome(link: Link, crcs: dict[str, int], cut: LinkError) -> Link:
    """After a cut at or after the commit: reconnect (a new link to the same port, the same client id,
    so the board's lease is still ours) and read the CRCs of the pair the board holds. Returns the new
    link when the board holds the new pair (the push succeeded); raises :class:`LinkError` saying the
    board kept its previous pair (nothing changed: push again) or, when the board does not answer,
    that the outcome is unknown and what to run to learn it."""
    link.close()
    want = {name: f"{c:08x}" for name, c in crcs.items()}
    try:
        again = Link(link.port, baudrate=getattr(link.ser, "baudrate", 115200) or 115200,
                     timeout_s=link.timeout_s, retries=link.retries, client=link.client)
    except LinkError:
        again = None
    info = None
    if again is not None:
        try:
            info = again.hello()
        except (LinkError, DeviceError):
            again.close()
    if info is None:
        raise LinkError(f"{cut}; the connection was cut after the commit was sent and the board does not answer, so "
                        f"whether it holds the new pair ({', '.join(f'{DOC_FILES[n]} crc {c}' for n, c in want.items())})"
                        f" is unknown; valid: reconnect the board and run 'vinedesign status --port {link.port} --dir "
                        "DIR', which compares its CRCs with DIR's files, then push again if they differ") from None
    held = {name: info.get(f"{name}_crc") for name in crcs}
    if all(held[n] == crcs[n] for n in crcs):
        return again
    again.release()
    again.close()
    raise LinkError(f"{cut}; the connection was cut before the commit took effect: reconnected, the board kept its "
                    "previous pair (" + ", ".join(f"{DOC_FILES[n]} crc " + ("none" if held[n] is None else
                                                                           f"{held[n]:08x}") for n in crcs)
                    + "), nothing changed; valid: push again") from None


def status(link: Link, directory: str | Path | None = None) -> dict[str, Any]:
    """The device's greeting plus, for each local document, whether the device runs it: ``match``
    compares the CRC-32 of the file's bytes with the CRC the board keeps of the document it holds
    (byte for byte), ``local_edited`` names the local documents edited after they were written."""
    info = link.hello()
    if directory is not None:
        local = read_local(directory)
        info["match"] = {name: (crc32(local[name]) == info.get(f"{name}_crc")) if name in local else None
                         for name in DOC_FILES}
        info["local_crc"] = {name: crc32(data) for name, data in local.items()}
        info["local_edited"] = edited_documents(local)
    return info
