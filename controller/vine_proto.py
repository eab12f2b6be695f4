"""Framing of the vinedesign controller link (runs under MicroPython and CPython).

One frame is one line of printable ASCII (bytes 0x20..0x7e) ended by ``\\n``::

    <seq> <kind> <args-json> *<crc32-hex8>

``seq`` is a decimal sequence number (host frames: 1 .. 2**31-1; a reply echoes the seq of
the frame it answers; events carry the device's own event counter), ``kind`` a lower-case
word (a command, or ``ok`` / ``err`` / ``evt`` from the device), ``args-json`` a JSON object,
and the CRC-32 (IEEE 802.3, as ``binascii.crc32``) is computed over the bytes before ``" *"``.
Printable ASCII keeps 0x03 (Ctrl-C) off the USB serial, so mpremote can still break in.
"""

import binascii
import json

PROTOCOL_VERSION = 2  # 2: per-client sessions (``c``), the writer's lock, one commit of the pair
MAX_LINE = 1024  # bytes per frame, newline excluded

# Numbered errors: code -> (name, meaning). The host ships the same table with advice.
ERRORS = {
    1: ("E_FRAME", "malformed frame"),
    2: ("E_CRC", "frame CRC-32 does not match"),
    3: ("E_LINE_TOO_LONG", "frame longer than the line limit"),
    4: ("E_BAD_BYTES", "frame holds bytes outside printable ASCII"),
    5: ("E_SEQ", "sequence number out of order"),
    6: ("E_UNKNOWN_CMD", "unknown command"),
    7: ("E_ARGS", "missing or invalid command argument"),
    8: ("E_PROTO", "protocol version mismatch"),
    9: ("E_NO_SESSION", "no session: send hello first"),
    10: ("E_BUSY", "device busy: a program or live command is running"),
    11: ("E_TOO_LARGE", "document larger than the device accepts"),
    12: ("E_OFFSET", "data offset does not continue the staged transfer"),
    13: ("E_NO_TRANSFER", "no staged transfer open"),
    14: ("E_SIZE", "staged size differs from the declared size"),
    15: ("E_DOC_CRC", "CRC-32 of the staged bytes differs from the declared CRC"),
    16: ("E_JSON", "staged document is not valid JSON"),
    17: ("E_SCHEMA", "document schema or schema version not supported"),
    18: ("E_INVALID", "document value breaks a rule"),
    19: ("E_NOT_VERIFIED", "nothing verified to commit with this CRC"),
    20: ("E_FS", "filesystem error"),
    21: ("E_NO_CONFIG", "no active configuration"),
    22: ("E_NO_PROGRAM", "no active program"),
    23: ("E_PROGRAM_CRC", "program CRC does not match the active program"),
    24: ("E_STALL", "roller encoder shows no motion while the motor drives"),
    25: ("E_TIMEOUT", "motion took longer than its limit"),
    26: ("E_LINK_LOST", "no frame from the host within the link timeout"),
    27: ("E_STOPPED", "stopped on request"),
    28: ("E_INTERNAL", "internal firmware error"),
    29: ("E_SPACING", "wrinkle closer to the previous one than the minimum spacing"),
    30: ("E_RANGE", "live command outside the configured limits"),
    31: ("E_LOCKED", "another client holds the board"),
}


class ProtoError(Exception):
    """A numbered protocol error: ``code`` from ERRORS, ``msg`` the specific detail."""

    def __init__(self, code, msg=""):
        super().__init__(code, msg)
        self.code = code
        self.msg = msg


def crc32(data):
    """CRC-32 of bytes, as an unsigned int."""
    return binascii.crc32(data) & 0xFFFFFFFF


def encode(seq, kind, args):
    """One frame as bytes, newline included. ``args`` is a dict (JSON-serialisable)."""
    body = ("%d %s %s" % (seq, kind, json.dumps(args))).encode()
    return body + (" *%08x\n" % crc32(body)).encode()


def decode(line):
    """Parse one frame (bytes, newline stripped) into ``(seq, kind, args)``.

    Raises ProtoError with E_LINE_TOO_LONG, E_BAD_BYTES, E_FRAME or E_CRC.
    """
    if len(line) > MAX_LINE:
        raise ProtoError(3, "%d bytes, limit %d" % (len(line), MAX_LINE))
    for b in line:
        if b < 32 or b > 126:
            raise ProtoError(4, "byte 0x%02x" % b)
    text = line.decode()
    i = text.rfind(" *")
    if i < 0 or len(text) - i != 10:
        raise ProtoError(1, "expected '<seq> <kind> <json> *<crc8>'")
    body = text[:i]
    crc_hex = text[i + 2:]
    for c in crc_hex:
        if c not in "0123456789abcdefABCDEF":
            raise ProtoError(1, "CRC field is not 8 hex digits")
    if int(crc_hex, 16) != crc32(body.encode()):
        raise ProtoError(2, "got %s, computed %08x" % (crc_hex, crc32(body.encode())))
    parts = body.split(" ", 2)
    if len(parts) < 2 or not parts[0] or not parts[1]:
        raise ProtoError(1, "expected '<seq> <kind> <json>'")
    for c in parts[0]:
        if c not in "0123456789":
            raise ProtoError(1, "sequence number is not a decimal integer")
    if len(parts[0]) > 10:
        raise ProtoError(1, "sequence number too long")
    seq = int(parts[0])
    kind = parts[1]
    for c in kind:
        if not ("a" <= c <= "z" or c == "_"):
            raise ProtoError(1, "kind must be lower-case letters")
    args = {}
    if len(parts) == 3 and parts[2]:
        try:
            args = json.loads(parts[2])
        except Exception:
            raise ProtoError(1, "arguments are not valid JSON")
        if not isinstance(args, dict):
            raise ProtoError(1, "arguments must be a JSON object")
    return seq, kind, args
