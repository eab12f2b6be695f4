"""The host side of the controller link: frames, CRC-32, sequence numbers, retries.

A frame is one printable-ASCII line ``<seq> <kind> <args-json> *<crc32-hex8>`` (see
``controller/vine_proto.py``, the firmware's half). Every request gets exactly one reply that
echoes its sequence number; the device caches its last reply, so a frame retried after a lost
or corrupted reply is answered again without being executed twice. The port is anything
pyserial opens: a device path (``/dev/ttyACM0``) or a URL (``socket://127.0.0.1:PORT``).
"""

from __future__ import annotations

import json
import random
import select
import time
from dataclasses import dataclass, field
from typing import Any, Callable

from vinedesign.contract import proto
from vinedesign.errors import VineDesignError

#: The protocol's version, from the firmware (:mod:`vinedesign.contract`).
PROTOCOL_VERSION = proto.PROTOCOL_VERSION
MAX_REPLY_BYTES = 1 << 20

#: The host's advice for each of the firmware's numbered errors, by name: what it means for the
#: user and what to do. The codes and names are the firmware's own (``vine_proto.ERRORS``).
ADVICE: dict[str, str] = {
    "E_FRAME": "the device could not parse a frame; the link is noisy or another program shares the port",
    "E_CRC": "a frame arrived corrupted; the host retries, persistent errors mean a bad cable or baud rate",
    "E_LINE_TOO_LONG": "a frame exceeded the device's line limit; use a smaller chunk size",
    "E_BAD_BYTES": "non-ASCII bytes reached the device; check the baud rate and that no REPL is attached",
    "E_SEQ": "frames arrived out of order; another host may be talking to the device; retry",
    "E_UNKNOWN_CMD": "the firmware does not know this command; update the firmware",
    "E_ARGS": "a command argument was missing or invalid",
    "E_PROTO": "host and firmware speak different protocol versions; update the one that is older",
    "E_NO_SESSION": "the device was reset or a session was never opened; run the command again",
    "E_BUSY": "the robot is moving; stop it (vinedesign drive, key s) or wait until it is idle",
    "E_TOO_LARGE": "the document is larger than the device accepts; shorten the program",
    "E_OFFSET": "a data frame was lost or repeated; push again",
    "E_NO_TRANSFER": "the staged transfer was dropped (reconnect or reset); push again",
    "E_SIZE": "the staged document has the wrong size; bytes were lost on the link; push again",
    "E_DOC_CRC": "the staged document's CRC is wrong; bytes were corrupted on the link; push again",
    "E_JSON": "the document is not valid JSON; export it again with vinedesign config",
    "E_SCHEMA": "the document's schema version is not the firmware's; export with a matching vinedesign or update the firmware",
    "E_INVALID": "a value breaks a rule the board needs; fix the design or the configuration and export again",
    "E_NOT_VERIFIED": "commit without a verified staged document; push again",
    "E_FS": "the device filesystem failed; the active document is kept; check free space",
    "E_NO_CONFIG": "the device has no configuration; push one first",
    "E_NO_PROGRAM": "the device has no valid program; push one",
    "E_PROGRAM_CRC": "the device runs another program than the local one; push it first",
    "E_STALL": "the roller did not turn: check the motor, its power, the encoder wiring and the pin map",
    "E_TIMEOUT": "a move took too long: the roller is slowed or slipping",
    "E_LINK_LOST": "the device heard nothing from the host in time and stopped the robot",
    "E_STOPPED": "the robot was stopped on request",
    "E_INTERNAL": "a firmware bug; the robot was put in the safe state; please report it",
    "E_SPACING": "a wrinkle would be closer to the previous one than the minimum spacing; grow first",
    "E_RANGE": "the live command is outside the configured limits",
    "E_LOCKED": "another vinedesign is pushing to or driving this board; wait until it is done and try again",
}
#: code -> (name, advice): the firmware's codes and names with the host's advice (the firmware's
#: own meaning where the host has none).
ERRORS: dict[int, tuple[str, str]] = {code: (name, ADVICE.get(name, meaning))
                                      for code, (name, meaning) in proto.ERRORS.items()}


class LinkError(VineDesignError):
    """The link failed: the port does not open, or the device does not answer."""

    exit_code = 4


class DeviceError(VineDesignError):
    """The device (or the host, on the device's behalf) refused a request with a numbered error."""

    exit_code = 5

    def __init__(self, code: int, msg: str, name: str | None = None):
        self.code = code
        self.name = name or ERRORS.get(code, ("E_UNKNOWN", ""))[0]
        self.msg = msg
        advice = ERRORS.get(code, ("", "unknown error code"))[1]
        super().__init__(f"device error {code} {self.name}: {msg} ({advice})")


#: CRC-32 (IEEE 802.3) of bytes: the firmware's own function.
crc32 = proto.crc32


def encode_frame(seq: int, kind: str, args: dict[str, Any]) -> bytes:
    """One frame, newline included."""
    body = f"{seq} {kind} {json.dumps(args, separators=(',', ':'))}".encode("ascii")
    return body + f" *{crc32(body):08x}\n".encode("ascii")


class FrameError(ValueError):
    """A received line is not a valid frame."""


def decode_frame(line: bytes) -> tuple[int, str, dict[str, Any]]:
    """Parse one received line (without newline) into ``(seq, kind, args)``."""
    i = line.rfind(b" *")
    if i < 0 or len(line) - i != 10:
        raise FrameError("no CRC field")
    body, crc_hex = line[:i], line[i + 2:]
    try:
        if int(crc_hex, 16) != crc32(body):
            raise FrameError("CRC mismatch")
        seq_s, kind, args_s = body.decode("ascii").split(" ", 2)
        args = json.loads(args_s)
        seq = int(seq_s)
    except (ValueError, UnicodeDecodeError) as e:
        raise FrameError(str(e)) from None
    if not isinstance(args, dict):
        raise FrameError("arguments are not an object")
    return seq, kind, args


@dataclass
class LinkStats:
    """Counters of one link: bytes each way, frames, retries, seconds spent waiting."""

    bytes_sent: int = 0
    bytes_received: int = 0
    frames: int = 0
    retries: int = 0
    kinds: dict[str, int] = field(default_factory=dict)


class Link:
    """A session with the firmware over one pyserial port.

    ``timeout_s`` is how long to wait for each reply before retrying the same frame;
    ``retries`` how many times to retry. Events (``evt`` frames) go to ``on_event``.
    """

    def __init__(self, port: str, baudrate: int = 115200, timeout_s: float = 2.0, retries: int = 3,
                 on_event: Callable[[dict[str, Any]], None] | None = None, serial_obj: Any = None,
                 client: str | None = None):
        import serial  # pyserial; imported here so the rest of the package loads without it

        self.port = port
        self.timeout_s = timeout_s
        self.retries = retries
        self.on_event = on_event
        self.stats = LinkStats()
        self._buf = bytearray()
        try:
            # Non-blocking reads return whatever has arrived; read_line waits with select.
            self.ser = serial_obj or serial.serial_for_url(port, baudrate=baudrate, timeout=0, write_timeout=5)
        except (serial.SerialException, OSError, ValueError) as e:
            raise LinkError(f"cannot open port {port!r}: {e}; give a device path (e.g. /dev/ttyACM0) "
                            f"or a URL such as socket://127.0.0.1:PORT") from None
        self.seq = random.randint(1, 1 << 20)
        #: This host's client id, sent in every frame (``c``): the device keeps one session per
        #: client, so several hosts can talk to one board without disturbing each other.
        self.client = client if client is not None else f"{random.getrandbits(32):08x}"
        self._write(b"\n")  # ends any partial line a previous, interrupted session left

    def close(self) -> None:
        """Close the port. pyserial's socket:// close sleeps 0.3 s; a socket is closed directly."""
        sock = getattr(self.ser, "_socket", None)
        try:
            if sock is not None:
                sock.close()
                self.ser._socket = None
                self.ser.is_open = False
            else:
                self.ser.close()
        except Exception:
            pass

    def __enter__(self) -> "Link":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _write(self, data: bytes) -> None:
        try:
            self.ser.write(data)
            self.ser.flush()
        except Exception as e:
            raise LinkError(f"write to {self.port} failed: {e}") from None
        self.stats.bytes_sent += len(data)

    def read_line(self, deadline: float) -> bytes | None:
        """The next received line (without newline), or None at ``deadline`` (time.monotonic)."""
        while True:
            i = self._buf.find(b"\n")
            if i >= 0:
                line = bytes(self._buf[:i]).rstrip(b"\r")
                del self._buf[:i + 1]
                self.stats.bytes_received += i + 1
                return line
            if len(self._buf) > MAX_REPLY_BYTES:
                self._buf.clear()
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            try:
                chunk = self.ser.read(65536)
            except Exception as e:
                raise LinkError(f"read from {self.port} failed: {e}") from None
            if chunk:
                self._buf += chunk
            else:
                self._wait_readable(min(left, 0.05))

    def _wait_readable(self, seconds: float) -> None:
        sock = getattr(self.ser, "_socket", None)
        try:
            fd = sock.fileno() if sock is not None else self.ser.fileno()
        except Exception:
            time.sleep(min(seconds, 0.002))
            return
        select.select([fd], [], [], seconds)

    def send_raw(self, data: bytes) -> None:
        """Write bytes as they are (tests use it to send damaged frames)."""
        self._write(data)

    def poll_events(self, wait_s: float = 0.0) -> list[dict[str, Any]]:
        """Read and dispatch events that arrive within ``wait_s`` seconds."""
        out = []
        deadline = time.monotonic() + wait_s
        while True:
            line = self.read_line(deadline)
            if line is None:
                return out
            try:
                _, kind, args = decode_frame(line)
            except FrameError:
                continue
            if kind == "evt":
                out.append(args)
                if self.on_event:
                    self.on_event(args)

    def request(self, kind: str, args: dict[str, Any] | None = None, timeout_s: float | None = None) -> dict[str, Any]:
        """Send one command and return the ``ok`` reply's arguments.

        Raises DeviceError for an ``err`` reply and LinkError when no valid reply comes after
        the retries. A retry re-sends the identical frame (same sequence number).
        """
        self.seq = self.seq + 1 if self.seq < (1 << 31) - 1 else 1
        seq = self.seq
        frame = encode_frame(seq, kind, dict(args or {}, c=self.client))
        self.stats.frames += 1
        self.stats.kinds[kind] = self.stats.kinds.get(kind, 0) + 1
        wait = timeout_s or self.timeout_s
        for attempt in range(self.retries + 1):
            if attempt:
                self.stats.retries += 1
            self._write(frame)
            deadline = time.monotonic() + wait
            while True:
                line = self.read_line(deadline)
                if line is None:
                    break  # timeout: retry the same frame
                try:
                    rseq, rkind, rargs = decode_frame(line)
                except FrameError:
                    continue  # a corrupted reply: wait, then retry; the device replays its cache
                if rkind == "evt":
                    if self.on_event:
                        self.on_event(rargs)
                    continue
                if rseq == 0 and rkind == "err" and rargs.get("code") in (1, 2, 3, 4):
                    break  # the device could not read our frame: send it again
                if rseq != seq or rargs.pop("c", None) != self.client:
                    continue  # a stale reply from before, or a reply to another client
                if rkind == "ok":
                    return rargs
                raise DeviceError(int(rargs.get("code", 0)), str(rargs.get("msg", "")), rargs.get("name"))
        raise LinkError(f"no valid reply from {self.port} to '{kind}' after {self.retries + 1} attempts "
                        f"of {wait:g} s; is the firmware running and the port right?")

    def release(self) -> None:
        """Give the board up for other clients (best effort: the device also frees it after
        ``lease_ms`` of silence)."""
        try:
            self.request("release", timeout_s=min(self.timeout_s, 1.0))
        except (DeviceError, LinkError):
            pass

    def hello(self) -> dict[str, Any]:
        """Open a session; returns the device's greeting (versions, CRCs, state)."""
        try:
            info = self.request("hello", {"proto": PROTOCOL_VERSION, "host": "vinedesign"})
        except DeviceError as e:
            if e.code == 8:
                raise DeviceError(8, f"{e.msg} (host vinedesign speaks protocol {PROTOCOL_VERSION})") from None
            raise
        if info.get("proto") != PROTOCOL_VERSION:
            raise DeviceError(8, f"device protocol {info.get('proto')!r}, host protocol {PROTOCOL_VERSION}")
        return info
