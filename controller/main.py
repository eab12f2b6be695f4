"""vinedesign controller firmware for a Raspberry Pi Pico (RP2040), MicroPython.

On the board this file runs at boot and serves the host over the USB serial (stdin/stdout).
Under the MicroPython unix port, ``sim/boot_sim.py`` mounts a littlefs image and calls
``run("/flash")`` with the fake ``machine`` module of ``sim/`` on the path: the same code.

Protocol: see vine_proto.py (frames) and README.md (commands). Safety: any motion fault,
``stop``, internal error or a link silent for ``limits.link_timeout_ms`` during motion puts
the robot in the safe state (motor off, arms retracted). A hardware watchdog resets the
board if this loop stalls.
"""

import binascii
import gc
import json
import select
import sys
import time

import machine

import vine_config as C
import vine_proto as P
import vine_robot as R
import vine_store as S

FIRMWARE_VERSION = "0.1.0"
WDT_MS = 4000  # RP2040 watchdog limit is 8388 ms; cannot be changed once started
READ_CHUNK = 384  # largest raw chunk the host may send in one data frame


def _board_id():
    try:
        return binascii.hexlify(machine.unique_id()).decode()
    except Exception:
        return "unknown"


class Device:
    """The device side of the link: session, sequence numbers, documents, robot."""

    def __init__(self, root, out):
        self.out = out
        self.wdt = machine.WDT(timeout=WDT_MS)
        self.store = S.Store(root, self.wdt.feed)
        self.robot = R.Robot(self.event)
        self.session = False
        self.last_seq = 0
        self.last_line = None
        self.last_reply = None
        self.evt_seq = 0
        self.last_rx = time.ticks_ms()
        self.staged = {}
        self.config = None  # (crc, parsed, applied, source)
        self.program = None  # (crc, parsed, steps, source)
        self.program_problem = None
        self.boot_note = None
        self.mem_low = gc.mem_free()  # lowest free heap seen after a command (the Pico has ~190 kB)
        try:
            self.config = self.store.load("config", C.check_config)
        except Exception as e:
            self.boot_note = "config not loaded: %s" % e
        if self.config is not None:
            self.robot.configure(self.config[2])
        self._load_program()

    def _load_program(self):
        self.program = None
        self.program_problem = None
        applied = self.config[2] if self.config else None
        holder = []

        def check(doc):
            try:
                return C.check_program(doc, applied)
            except P.ProtoError as e:
                holder.append(e.msg)
                raise

        self.program = self.store.load("program", check)
        if self.program is not None:
            self.program = (self.program[0], None, self.program[2], self.program[3])
        if self.program is None and holder:
            self.program_problem = holder[0]

    # -- output ------------------------------------------------------------------------
    def send(self, data):
        self.out.write(data)

    def event(self, args):
        self.evt_seq += 1
        self.send(P.encode(self.evt_seq, "evt", args))

    def state(self):
        if self.robot.busy():
            return "running" if self.robot.job["source"] == "program" else "live"
        return "idle" if self.config else "unconfigured"

    # -- frames ------------------------------------------------------------------------
    def handle_line(self, line):
        """Answer one received line (bytes, no newline) with one reply frame (bytes)."""
        if not line:
            return b""
        try:
            seq, kind, args = P.decode(line)
        except P.ProtoError as e:
            return self._err(0, e)
        self.last_rx = time.ticks_ms()
        if kind == "hello":
            self.session = False
        elif not self.session:
            return self._err(seq, P.ProtoError(9, "frame %d (%s) before hello" % (seq, kind)))
        elif seq == self.last_seq:
            if line == self.last_line:
                return self.last_reply  # a retried frame: answer again, do not run it twice
            return self._err(seq, P.ProtoError(5, "seq %d already answered a different frame" % seq))
        elif seq != self.last_seq + 1:
            return self._err(seq, P.ProtoError(5, "got seq %d, expected %d" % (seq, self.last_seq + 1)))
        if kind in HEAVY:
            gc.collect()  # large documents and replies: start from a compacted heap
        try:
            fn = getattr(self, "cmd_" + kind, None)
            if fn is None:
                raise P.ProtoError(6, "%r; valid: %s" % (kind, ", ".join(COMMANDS)))
            reply = P.encode(seq, "ok", fn(args))
        except P.ProtoError as e:
            reply = self._err(seq, e)
        except Exception as e:
            self.robot.fault(28, "%s: %s" % (type(e).__name__, e))
            reply = self._err(seq, P.ProtoError(28, "%s: %s" % (type(e).__name__, e)))
        if kind == "hello" and reply.split(b" ", 2)[1] == b"ok":
            self.session = True
        self.last_seq = seq
        self.last_line = line
        self.last_reply = reply
        self.mem_low = min(self.mem_low, gc.mem_free())
        return reply

    def _err(self, seq, e):
        name, meaning = P.ERRORS.get(e.code, ("E_INTERNAL", "internal firmware error"))
        return P.encode(seq, "err", {"code": e.code, "name": name, "meaning": meaning, "msg": e.msg})

    # -- helpers -----------------------------------------------------------------------
    def _arg(self, args, key, kinds, what):
        v = args.get(key)
        if isinstance(v, bool) or not isinstance(v, kinds):
            raise P.ProtoError(7, "%s = %r: must be %s" % (key, v, what))
        return v

    def _doc(self, args):
        d = args.get("doc")
        if d not in S.DOCS:
            raise P.ProtoError(7, "doc = %r: valid: 'config' or 'program'" % (d,))
        return d

    def _idle(self, what):
        if self.robot.busy():
            raise P.ProtoError(10, "%s refused while a %s job runs; stop it or wait until idle"
                               % (what, self.robot.job["source"]))

    def _report(self, doc, entry):
        crc, parsed, checked = entry[0], entry[1], entry[2]
        if doc == "config":
            return {"doc": doc, "crc": crc, "values": parsed, "apply": checked}
        return {"doc": doc, "crc": crc, "apply": {"steps": [list(s) for s in checked]}}

    # -- commands ----------------------------------------------------------------------
    def cmd_hello(self, args):
        proto = args.get("proto")
        if proto != P.PROTOCOL_VERSION:
            raise P.ProtoError(8, "host protocol %r, device protocol %d" % (proto, P.PROTOCOL_VERSION))
        self.store.abort()
        self.staged = {}
        return self.cmd_status(args)

    def cmd_status(self, args):
        return {
            "proto": P.PROTOCOL_VERSION, "fw": FIRMWARE_VERSION,
            "schema": {"config": C.CONFIG_SCHEMA_VERSION, "program": C.PROGRAM_SCHEMA_VERSION},
            "board": _board_id(), "state": self.state(),
            "config_crc": self.config[0] if self.config else None,
            "config_source": self.config[3] if self.config else None,
            "program_crc": self.program[0] if self.program else None,
            "program_problem": self.program_problem,
            "design_hash": self.config[2]["design_hash"] if self.config else None,
            "max_bytes": S.MAX_BYTES, "max_chunk": READ_CHUNK,
            "progress": self.robot.progress(), "last_fault": self.robot.last_fault,
            "since_wrinkle_mm": self.robot.since_wrinkle_mm, "note": self.boot_note,
            "mem_free": gc.mem_free(), "mem_free_low": self.mem_low,
        }

    def cmd_ping(self, args):
        return {"state": self.state(), "progress": self.robot.progress()}

    def cmd_begin(self, args):
        doc = self._doc(args)
        size = self._arg(args, "size", int, "an integer byte count")
        crc = self._arg(args, "crc", int, "the CRC-32 of the document as an integer")
        self._idle("push")
        self.staged.pop(doc, None)
        if size < 1:
            raise P.ProtoError(7, "size = %d: must be at least 1" % size)
        self.store.begin(doc, size, crc)
        return {"doc": doc, "off": 0}

    def cmd_data(self, args):
        off = self._arg(args, "off", int, "an integer byte offset")
        b64 = self._arg(args, "b64", str, "base64 text")
        try:
            chunk = binascii.a2b_base64(b64)
        except Exception:
            raise P.ProtoError(7, "b64: not valid base64")
        if len(chunk) > READ_CHUNK:
            raise P.ProtoError(7, "b64: %d bytes, at most %d per frame" % (len(chunk), READ_CHUNK))
        return {"off": self.store.data(off, chunk)}

    def cmd_end(self, args):
        x = self.store.xfer
        self._idle("push")
        data = self.store.end()
        doc, crc = x["doc"], x["crc"]
        try:
            parsed = json.loads(data)
        except Exception:
            self.store.abort()
            raise P.ProtoError(16, "%s is not valid JSON" % doc)
        try:
            if doc == "config":
                checked = C.check_config(parsed)
            else:
                checked = C.check_program(parsed, self.config[2] if self.config else None)
                parsed = None  # the steps are all a program needs in RAM
        except P.ProtoError:
            self.store.abort()
            raise
        self.staged[doc] = (crc, parsed, checked)
        return {"doc": doc, "crc": crc, "size": len(data)}

    def cmd_verify(self, args):
        doc = self._doc(args)
        if doc not in self.staged:
            raise P.ProtoError(19, "no verified %s staged" % doc)
        return self._report(doc, self.staged[doc])

    def cmd_commit(self, args):
        doc = self._doc(args)
        crc = self._arg(args, "crc", int, "the CRC-32 of the staged document")
        self._idle("commit")
        entry = self.staged.get(doc)
        if entry is None or entry[0] != crc:
            raise P.ProtoError(19, "commit %s crc %08x: staged %s" % (doc, crc, "%08x" % entry[0] if entry else "nothing"))
        del self.staged[doc]
        self.store.commit(doc)
        if doc == "config":
            self.config = (entry[0], entry[1], entry[2], "active")
            self.robot.configure(entry[2])
            self._load_program()
        else:
            self.program = (entry[0], entry[1], entry[2], "active")
            self.program_problem = None
        return {"doc": doc, "crc": crc}

    def cmd_read(self, args):
        doc = self._doc(args)
        off = self._arg(args, "off", int, "an integer byte offset")
        n = self._arg(args, "len", int, "an integer byte count")
        if n < 1 or n > READ_CHUNK or off < 0:
            raise P.ProtoError(7, "len = %d, off = %d: valid len 1..%d, off >= 0" % (n, off, READ_CHUNK))
        entry = self.config if doc == "config" else self.program
        if entry is None:
            raise P.ProtoError(21 if doc == "config" else 22, "no active %s" % doc)
        chunk, size = self.store.read_part(doc, "" if entry[3] == "active" else ".lkg", off, n)
        return {"doc": doc, "off": off, "size": size, "crc": entry[0],
                "b64": binascii.b2a_base64(chunk).decode().strip()}

    def cmd_values(self, args):
        doc = self._doc(args) if "doc" in args else "config"
        entry = self.config if doc == "config" else self.program
        if entry is None:
            raise P.ProtoError(21 if doc == "config" else 22, "no active %s" % doc)
        return self._report(doc, entry)

    def cmd_run(self, args):
        crc = self._arg(args, "crc", int, "the CRC-32 of the program to run")
        if self.config is None:
            raise P.ProtoError(21, "push a configuration first")
        if self.program is None:
            raise P.ProtoError(22, self.program_problem or "push a program first")
        if crc != self.program[0]:
            raise P.ProtoError(23, "asked %08x, active program %08x" % (crc, self.program[0]))
        self._idle("run")
        self.robot.start("program", self.program[2], crc)
        return {"state": self.state(), "steps": len(self.program[2])}

    def cmd_grow(self, args):
        mm = self._arg(args, "mm", (int, float), "a length in mm")
        if self.config is None:
            raise P.ProtoError(21, "push a configuration first")
        lim = self.config[2]["max_grow_step_mm"]
        if not (0 < mm <= lim):
            raise P.ProtoError(30, "mm = %r: valid 0 < mm <= limits.max_grow_step_mm = %g" % (mm, lim))
        self._idle("grow")
        self.robot.start("live", [("grow", C.mm_to_counts(mm, self.config[2]["mm_per_count"]))])
        return {"state": self.state()}

    def cmd_wrinkle(self, args):
        side = args.get("side")
        if side not in C.SIDES:
            raise P.ProtoError(7, "side = %r: valid 'left' or 'right'" % (side,))
        if self.config is None:
            raise P.ProtoError(21, "push a configuration first")
        self._idle("wrinkle")
        since, spacing = self.robot.since_wrinkle_mm, self.config[2]["min_wrinkle_spacing_mm"]
        if since is not None and since < spacing - self.config[2]["mm_per_count"]:
            raise P.ProtoError(29, "%.1f mm fed since the last wrinkle; grow at least %.1f mm more"
                               % (since, spacing - since))
        self.robot.start("live", [("wrinkle", side)])
        return {"state": self.state()}

    def cmd_stop(self, args):
        was = self.robot.busy()
        if was:
            self.robot.fault(27, "stop requested by the host")
        else:
            self.robot.safe()
        return {"stopped": was, "state": self.state()}

    # -- main loop ---------------------------------------------------------------------
    def tick(self):
        """Watchdog, link supervision and motion; called every loop."""
        self.wdt.feed()
        if self.robot.busy():
            lim = self.config[2]["link_timeout_ms"]
            if time.ticks_diff(time.ticks_ms(), self.last_rx) > lim:
                self.robot.fault(26, "no frame from the host for %d ms" % lim)
        self.robot.tick()


COMMANDS = [n[4:] for n in dir(Device) if n.startswith("cmd_")]
HEAVY = ("hello", "end", "verify", "commit", "values")


def run(root="", inp=None, out=None):
    """Serve the link until the input closes (never, on the board)."""
    inp = inp or sys.stdin.buffer
    out = out or sys.stdout.buffer
    dev = Device(root, out)
    poll = select.poll()
    poll.register(sys.stdin, select.POLLIN)
    buf = bytearray(P.MAX_LINE + 1)
    n = 0
    overflow = False
    one = bytearray(1)
    while True:
        got = 0
        while got < 512 and poll.poll(0):
            if inp.readinto(one) != 1:
                dev.robot.safe()
                return  # input closed: only under the simulator
            got += 1
            c = one[0]
            if c == 10:
                if overflow:
                    dev.send(dev._err(0, P.ProtoError(3, "line longer than %d bytes" % P.MAX_LINE)))
                else:
                    line = bytes(buf[:n])
                    if line.endswith(b"\r"):
                        line = line[:-1]
                    dev.send(dev.handle_line(line))
                n = 0
                overflow = False
            elif n <= P.MAX_LINE:
                buf[n] = c
                n += 1
            else:
                overflow = True
        try:
            dev.tick()
        except Exception as e:
            dev.robot.fault(28, "%s: %s" % (type(e).__name__, e))
        machine.idle()


if __name__ == "__main__":
    run()
