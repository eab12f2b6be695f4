"""vinedesign controller firmware for a Raspberry Pi Pico (RP2040), MicroPython.

On the board this file runs at boot and serves the host over the USB serial (stdin/stdout).
Under the MicroPython unix port, ``sim/boot_sim.py`` mounts a littlefs image and calls
``run("/flash")`` with the fake ``machine`` module of ``sim/`` on the path: the same code.

Protocol: see vine_proto.py (frames) and README.md (commands). Several clients may talk at
once, each in its own session; one of them at a time holds the board (stages, commits, runs,
drives). Safety: any motion fault, ``stop`` from any client, internal error or the job's
client silent for ``limits.link_timeout_ms`` during motion puts the robot in the safe state
(motor off, arms retracted). A hardware watchdog resets the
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
MAX_SESSIONS = 4  # clients with a session at once; the one heard least recently is forgotten
MAX_CLIENT_ID = 16
LEASE_MS = 300  # a writer silent this long (and not running a job) may lose the board to another


def _board_id():
    try:
        return binascii.hexlify(machine.unique_id()).decode()
    except Exception:
        return "unknown"


class Device:
    """The device side of the link: client sessions, the writer's lock, the pair, the robot."""

    def __init__(self, root, out):
        self.out = out
        self.wdt = machine.WDT(timeout=WDT_MS)
        self.store = S.Store(root, self.wdt.feed)
        self.robot = R.Robot(self.event)
        self.sessions = {}  # client id -> [last_seq, last_line, last_reply, heard_ms]
        self.writer = None  # client id holding the board (staging, commit, run, live commands)
        self.writer_heard = time.ticks_ms()
        self.evt_seq = 0
        self.staged = {}  # doc -> (crc, parsed, checked, info)
        self.config = None  # (crc, parsed, applied, source)
        self.program = None  # (crc, None, steps, source, info)
        self.program_problem = None
        self.boot_note = None
        self.mem_low = gc.mem_free()  # lowest free heap seen after a command (the Pico has ~190 kB)
        self._load_pair()

    def _entry(self, doc, which, applied=None):
        crc, data = self.store.load_doc(self.store.entry(doc, which))
        parsed = json.loads(data)
        del data
        if doc == "config":
            return (crc, parsed, C.check_config(parsed), which)
        steps = C.check_program(parsed, applied)
        return (crc, None, steps, which, C.program_info(parsed, steps, applied))

    def _load_pair(self):
        """The active pair if both documents load and check, else the last known good pair;
        a pair's configuration is never combined with another pair's program."""
        self.config = self.program = self.program_problem = self.boot_note = None
        notes = []
        for which in ("active", "lkg"):
            pair = self.store.pointer.get(which)
            if not pair or not pair.get("config"):
                continue
            try:
                cfg = self._entry("config", which)
                prog = self._entry("program", which, cfg[2]) if pair.get("program") else None
            except Exception as e:
                notes.append("%s pair not loaded: %s" % (which, e.msg if isinstance(e, P.ProtoError) else e))
                continue
            self.config, self.program = cfg, prog
            break
        if notes:
            self.boot_note = "; ".join(notes)
        if self.config is not None:
            self.robot.configure(self.config[2])
            if self.program is None:
                self.program_problem = "no program was pushed with this configuration"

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
        """Answer one received line (bytes, no newline) with one reply frame (bytes).

        Each client (``c`` in the frame's arguments, "" when absent) has its own session and
        sequence numbers, so one client's frames never disturb another's."""
        if not line:
            return b""
        try:
            seq, kind, args = P.decode(line)
        except P.ProtoError as e:
            return self._err(0, e)
        c = args.get("c", "")
        if not isinstance(c, str) or len(c) > MAX_CLIENT_ID:
            return self._err(seq, P.ProtoError(7, "c = %r: the client id must be text of at most %d characters"
                                               % (c, MAX_CLIENT_ID)), None)
        sess = self.sessions.get(c)
        if kind == "hello":
            sess = None
        elif sess is None:
            return self._err(seq, P.ProtoError(9, "frame %d (%s) before hello" % (seq, kind)), c)
        elif seq == sess[0]:
            if line == sess[1]:
                self._heard(c, sess)
                return sess[2]  # a retried frame: answer again, do not run it twice
            return self._err(seq, P.ProtoError(5, "seq %d already answered a different frame" % seq), c)
        elif seq != sess[0] + 1:
            return self._err(seq, P.ProtoError(5, "got seq %d, expected %d" % (seq, sess[0] + 1)), c)
        if kind in HEAVY:
            gc.collect()  # large documents and replies: start from a compacted heap
        try:
            fn = getattr(self, "cmd_" + kind, None)
            if fn is None:
                raise P.ProtoError(6, "%r; valid: %s" % (kind, ", ".join(COMMANDS)))
            if kind in WRITE:
                self._claim(c)
            out = fn(args, c) if kind in WRITE or kind in ("hello", "status") else fn(args)
            out["c"] = c
            reply = P.encode(seq, "ok", out)
        except P.ProtoError as e:
            reply = self._err(seq, e, c)
        except Exception as e:
            self.robot.fault(28, "%s: %s" % (type(e).__name__, e))
            reply = self._err(seq, P.ProtoError(28, "%s: %s" % (type(e).__name__, e)), c)
        if kind == "hello":
            if reply.split(b" ", 2)[1] != b"ok":
                return reply
            sess = self._open_session(c)
        sess[0] = seq
        sess[1] = line
        sess[2] = reply
        self._heard(c, sess)
        self.mem_low = min(self.mem_low, gc.mem_free())
        return reply

    def _heard(self, c, sess):
        sess[3] = time.ticks_ms()  # after the reply: a long command does not age the lease
        if c == self.writer:
            self.writer_heard = sess[3]

    def _open_session(self, c):
        if c not in self.sessions and len(self.sessions) >= MAX_SESSIONS:
            # Forget the client heard least recently, never the one holding the board.
            old = None
            for k, v in self.sessions.items():
                if k != self.writer and (old is None or time.ticks_diff(v[3], self.sessions[old][3]) < 0):
                    old = k
            if old is not None:
                del self.sessions[old]
        sess = [0, None, None, time.ticks_ms()]
        self.sessions[c] = sess
        return sess

    def _claim(self, c):
        """Take the board for client ``c``, or refuse while another client holds it."""
        if self.writer is None or self.writer == c:
            self.writer = c
            return
        if self.robot.busy():
            raise P.ProtoError(10, "a %s job started by another client runs; stop it or wait until idle"
                               % self.robot.job["source"])
        quiet = time.ticks_diff(time.ticks_ms(), self.writer_heard)
        if quiet < LEASE_MS:
            raise P.ProtoError(31, "another client holds the board (heard %d ms ago); wait until it is done, "
                               "it is released after %d ms of silence" % (quiet, LEASE_MS))
        self._drop_staged()  # the silent writer's push is abandoned, nothing of it applied
        self.writer = c

    def _err(self, seq, e, c=None):
        name, meaning = P.ERRORS.get(e.code, ("E_INTERNAL", "internal firmware error"))
        out = {"code": e.code, "name": name, "meaning": meaning, "msg": e.msg}
        if c is not None:
            out["c"] = c
        return P.encode(seq, "err", out)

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

    def _drop_staged(self):
        self.store.abort()
        self.staged = {}

    def _report(self, doc, entry):
        crc, parsed, checked = entry[0], entry[1], entry[2]
        if doc == "config":
            return {"doc": doc, "crc": crc, "values": parsed, "apply": checked}
        return {"doc": doc, "crc": crc, "apply": {"steps": [list(s) for s in checked]}, "info": entry[-1]}

    # -- commands: anyone ----------------------------------------------------------------
    def cmd_hello(self, args, c):
        proto = args.get("proto")
        if proto != P.PROTOCOL_VERSION:
            raise P.ProtoError(8, "host protocol %r, device protocol %d" % (proto, P.PROTOCOL_VERSION))
        if c == self.writer:
            self._drop_staged()  # a new session of the writer abandons its unfinished push
        return self.cmd_status(args, c)

    def cmd_status(self, args, c=None):
        if self.writer is None:
            writer = None
        else:
            writer = {"you": self.writer == c,
                      "quiet_ms": time.ticks_diff(time.ticks_ms(), self.writer_heard)}
        return {
            "proto": P.PROTOCOL_VERSION, "fw": FIRMWARE_VERSION,
            "schema": {"config": C.CONFIG_SCHEMA_VERSION, "program": C.PROGRAM_SCHEMA_VERSION},
            "board": _board_id(), "state": self.state(),
            "config_crc": self.config[0] if self.config else None,
            "config_source": self.config[3] if self.config else None,
            "program_crc": self.program[0] if self.program else None,
            "program_problem": self.program_problem,
            "design_hash": self.config[2]["design_hash"] if self.config else None,
            "program": self.program[4] if self.program else None,
            "max_bytes": S.MAX_BYTES, "max_chunk": READ_CHUNK,
            "progress": self.robot.progress(), "last_fault": self.robot.last_fault,
            "since_wrinkle_mm": self.robot.since_wrinkle_mm(), "note": self.boot_note,
            "writer": writer, "lease_ms": LEASE_MS,
            "mem_free": gc.mem_free(), "mem_free_low": self.mem_low,
        }

    def cmd_ping(self, args):
        return {"state": self.state(), "progress": self.robot.progress()}

    def cmd_read(self, args):
        doc = self._doc(args)
        off = self._arg(args, "off", int, "an integer byte offset")
        n = self._arg(args, "len", int, "an integer byte count")
        if n < 1 or n > READ_CHUNK or off < 0:
            raise P.ProtoError(7, "len = %d, off = %d: valid len 1..%d, off >= 0" % (n, off, READ_CHUNK))
        entry = self.config if doc == "config" else self.program
        if entry is None:
            raise P.ProtoError(21 if doc == "config" else 22, "no active %s" % doc)
        chunk, size = self.store.read_part(doc, off, n, entry[3])
        return {"doc": doc, "off": off, "size": size, "crc": entry[0],
                "b64": binascii.b2a_base64(chunk).decode().strip()}

    def cmd_values(self, args):
        doc = self._doc(args) if "doc" in args else "config"
        entry = self.config if doc == "config" else self.program
        if entry is None:
            raise P.ProtoError(21 if doc == "config" else 22, "no active %s" % doc)
        return self._report(doc, entry)

    def cmd_stop(self, args):
        # Any client may stop the robot: safety comes before the writer's lock.
        was = self.robot.busy()
        if was:
            self.robot.fault(27, "stop requested by the host")
        else:
            self.robot.safe()
        return {"stopped": was, "state": self.state()}

    # -- commands: the writer ------------------------------------------------------------
    def cmd_release(self, args, c):
        """Give the board up (the host's push, run or drive is done); drops anything staged."""
        if not self.robot.busy():
            self._drop_staged()
            self.writer = None
        return {"released": self.writer is None}

    def cmd_begin(self, args, c):
        doc = self._doc(args)
        size = self._arg(args, "size", int, "an integer byte count")
        crc = self._arg(args, "crc", int, "the CRC-32 of the document as an integer")
        self._idle("push")
        if size < 1:
            raise P.ProtoError(7, "size = %d: must be at least 1" % size)
        self.staged.pop(doc, None)
        if doc == "config":
            self.staged.pop("program", None)  # it was checked against the configuration replaced here
            self.store.drop("program")
        self.store.begin(doc, size, crc)
        return {"doc": doc, "off": 0}

    def cmd_data(self, args, c):
        off = self._arg(args, "off", int, "an integer byte offset")
        b64 = self._arg(args, "b64", str, "base64 text")
        try:
            chunk = binascii.a2b_base64(b64)
        except Exception:
            raise P.ProtoError(7, "b64: not valid base64")
        if len(chunk) > READ_CHUNK:
            raise P.ProtoError(7, "b64: %d bytes, at most %d per frame" % (len(chunk), READ_CHUNK))
        return {"off": self.store.data(off, chunk)}

    def cmd_end(self, args, c):
        self._idle("push")
        doc, crc, data = self.store.end()
        try:
            try:
                parsed = json.loads(data)
            except Exception:
                raise P.ProtoError(16, "%s is not valid JSON" % doc)
            del data
            if doc == "config":
                entry = (crc, parsed, C.check_config(parsed), None)
            else:
                # A program is checked against the configuration it will be paired with: the one
                # staged with it, or else the active one.
                cfg = self.staged.get("config") or self.config
                steps = C.check_program(parsed, cfg[2] if cfg else None)
                entry = (crc, None, steps, None, C.program_info(parsed, steps, cfg[2]))
        except P.ProtoError:
            self.store.close_xfer()
            raise
        self.store.stage()
        self.staged[doc] = entry
        return {"doc": doc, "crc": crc, "size": self.store.staged[doc][2]}

    def cmd_verify(self, args, c):
        doc = self._doc(args)
        if doc not in self.staged:
            raise P.ProtoError(19, "no verified %s staged" % doc)
        return self._report(doc, self.staged[doc])

    def cmd_commit(self, args, c):
        """Make the staged documents the board's pair in one atomic step (see vine_store)."""
        docs = args.get("docs")
        if not isinstance(docs, dict) or not docs:
            raise P.ProtoError(7, "docs = %r: must name each staged document with its CRC, "
                               "e.g. {\"config\": crc, \"program\": crc}" % (docs,))
        self._idle("commit")
        for doc, crc in docs.items():
            entry = self.staged.get(doc)
            if doc not in S.DOCS or isinstance(crc, bool) or not isinstance(crc, int) or entry is None or entry[0] != crc:
                raise P.ProtoError(19, "commit %s crc %r: staged %s" % (doc, crc, "%08x" % entry[0] if entry else "nothing"))
        for doc in self.staged:
            if doc not in docs:
                raise P.ProtoError(19, "%s is staged but not named in the commit; push again" % doc)
        cfg = self.staged.get("config") or self.config
        if cfg is None:
            raise P.ProtoError(21, "a program needs a configuration; push both together")
        prog = self.staged.get("program")
        prog_file = self.store.staged.get("program")
        if prog is None and self.program is not None and "config" in self.staged:
            # A configuration pushed alone keeps the active program only if it passes its rules.
            try:
                prog = self._entry("program", self.program[3], cfg[2])
            except P.ProtoError as e:
                raise P.ProtoError(18, "the active program breaks the new configuration (%s); "
                                   "push the configuration and its program together" % e.msg)
            prog_file = self.store.entry("program", self.program[3])
        elif prog is None and self.program is not None:
            prog, prog_file = self.program, self.store.entry("program", self.program[3])
        cfg_file = self.store.staged.get("config") or self.store.entry("config", self.config[3])
        new_config = "config" in self.staged
        self.staged = {}
        try:
            self.store.commit({"config": cfg_file, "program": prog_file}, self.config[3] if self.config else "active")
        except P.ProtoError:
            self._load_pair()  # the board reports what its flash holds
            raise
        self.config = (cfg[0], cfg[1], cfg[2], "active")
        self.program = (prog[0], None, prog[2], "active", prog[4]) if prog else None
        self.program_problem = None if prog else "no program was pushed with this configuration"
        if new_config:
            self.robot.configure(cfg[2])
        return {"crcs": {"config": cfg[0], "program": prog[0] if prog else None}}

    def cmd_run(self, args, c):
        crc = self._arg(args, "crc", int, "the CRC-32 of the program to run")
        if self.config is None:
            raise P.ProtoError(21, "push a configuration first")
        if self.program is None:
            raise P.ProtoError(22, self.program_problem or "push a program first")
        if crc != self.program[0]:
            raise P.ProtoError(23, "asked %08x, active program %08x" % (crc, self.program[0]))
        self._idle("run")
        last = self.robot.wrinkle_tape
        short = C.spacing_shortfall(self.program[2], self.robot.since_wrinkle_mm(), self.config[2], last)
        if short is not None:
            i, fed, need = short
            raise P.ProtoError(29, "the program's first wrinkle (steps[%d]) would come %.1f mm after the last "
                               "wrinkle (the tube fed since then counts, whatever fed it); "
                               "%s: grow at least %.1f mm first"
                               % (i, fed, C.spacing_rule(self.config[2], last), need))
        self.robot.start("program", self.program[2], crc)
        return {"state": self.state(), "steps": len(self.program[2])}

    def cmd_grow(self, args, c):
        mm = self._arg(args, "mm", (int, float), "a length in mm")
        if self.config is None:
            raise P.ProtoError(21, "push a configuration first")
        lim = self.config[2]["max_grow_step_mm"]
        if not (0 < mm <= lim):
            raise P.ProtoError(30, "mm = %r: valid 0 < mm <= limits.max_grow_step_mm = %g" % (mm, lim))
        self._idle("grow")
        self.robot.start("live", [("grow", C.mm_to_counts(mm, self.config[2]["mm_per_count"]))])
        return {"state": self.state()}

    def cmd_wrinkle(self, args, c):
        side = args.get("tape", args.get("side"))
        if self.config is None:
            if side not in C.SIDES:
                raise P.ProtoError(7, "side = %r: valid 'left' or 'right'" % (side,))
            raise P.ProtoError(21, "push a configuration first")
        if not isinstance(side, str) or side not in self.config[2]["tapes"]:
            raise P.ProtoError(7, "%s = %r: not a tape of the configuration; valid %s"
                               % ("tape" if "tape" in args else "side", side,
                                  " or ".join("'%s'" % t for t in self.config[2]["tapes"])))
        self._idle("wrinkle")
        since = self.robot.since_wrinkle_mm()
        spacing = C.spacing_after(self.config[2], self.robot.wrinkle_tape)
        if since is not None and since < spacing - self.config[2]["mm_per_count"]:
            raise P.ProtoError(29, "%.1f mm fed since the last wrinkle, %s; grow at least %.1f mm more"
                               % (since, C.spacing_rule(self.config[2], self.robot.wrinkle_tape), spacing - since))
        if "rotation_deg" in args or "inducer_us" in args:
            ns = C.check_angle(self.config[2], side, args, "wrinkle")
            self.robot.start("live", [("wrinkle", side, ns)])
        else:
            self.robot.start("live", [("wrinkle", side)])
        return {"state": self.state()}

    # -- main loop ---------------------------------------------------------------------
    def tick(self):
        """Watchdog, link supervision and motion; called every loop."""
        self.wdt.feed()
        if self.robot.busy():
            # Only the client that started the job keeps it alive: another client's status
            # polls must not keep a robot moving whose driver has gone.
            lim = self.config[2]["link_timeout_ms"]
            if time.ticks_diff(time.ticks_ms(), self.writer_heard) > lim:
                self.robot.fault(26, "no frame from the host for %d ms" % lim)
        self.robot.tick()


COMMANDS = [n[4:] for n in dir(Device) if n.startswith("cmd_")]
HEAVY = ("hello", "end", "verify", "commit", "values")
WRITE = ("begin", "data", "end", "verify", "commit", "run", "grow", "wrinkle", "release")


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
