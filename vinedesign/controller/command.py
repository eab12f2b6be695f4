"""Subcommands of the controller: ``config``, ``push``, ``status``, ``run``, ``drive``, ``controller-sim``.

``add_parser(subparsers)`` registers them; each handler takes the parsed arguments and returns
an exit code. User errors are raised as VineDesignError (printed by the CLI without a
traceback): 2 bad input, 4 link failure, 5 refused by the device (numbered error), 6 simulator.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from vinedesign.errors import InputError

PING_S = 0.2  # keep-alive period while the robot moves; well under limits.link_timeout_ms


def _design_args(p: argparse.ArgumentParser) -> None:
    try:
        from vinedesign.cli import add_design_arguments

        add_design_arguments(p)
    except ImportError:
        p.add_argument("design", nargs="?", default=None, metavar="DESIGN")
        p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE")


def _port_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--port", required=True, metavar="PORT",
                   help="serial device (/dev/ttyACM0) or pyserial URL (socket://127.0.0.1:PORT)")
    p.add_argument("--baud", type=int, default=115200, help="baud rate (default 115200; USB CDC ignores it)")
    p.add_argument("--timeout", type=float, default=2.0, metavar="S", help="seconds to wait for each reply (default 2)")


def _link(args, **kw):
    from vinedesign.controller.link import Link

    return Link(args.port, baudrate=args.baud, timeout_s=args.timeout, **kw)


def _pins(items: list[str]) -> dict[str, int]:
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        try:
            if not sep:
                raise ValueError
            out[name.strip()] = int(value)
        except ValueError:
            raise InputError(f"--pin {item!r}: expected NAME=GPIO, e.g. motor_pwm=6") from None
    return out


def cmd_config(args) -> int:
    from vinedesign.controller import config as C
    from vinedesign.design import load_design

    design = load_design(args.design, args.overrides or None)
    cal = C.load_calibration(args.calibration)
    plan = None
    if args.plan:
        try:
            plan = json.loads(Path(args.plan).read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise InputError(f"--plan {args.plan}: the file does not exist") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
            raise InputError(f"--plan {args.plan}: not a readable JSON plan ({e})") from None
    paths = C.export(args.out, design, plan, args.plan, cal, _pins(args.pin))
    for name, p in paths.items():
        data = p.read_bytes()
        print(f"wrote {p} ({len(data)} bytes, crc32 {C.crc32(data):08x})")
    print(f"design hash {design.hash}")
    return 0


def cmd_push(args) -> int:
    from vinedesign.controller import push as P

    docs = P.read_local(args.dir)
    if not docs:
        raise InputError(f"{args.dir}: no controller.json or program.json; write them with vinedesign config --out {args.dir}")
    if args.only:
        docs = {k: v for k, v in docs.items() if k == args.only}
    with _link(args) as lk:
        res = P.push(lk, docs, progress=lambda s: print(s))
    print(f"pushed {res.payload_bytes} bytes in {res.seconds:.2f} s ({res.frames} frames, {res.link_bytes} bytes on the link)")
    return 0


def cmd_status(args) -> int:
    from vinedesign.controller import push as P

    with _link(args) as lk:
        info = P.status(lk, args.dir)
    crc = lambda v: "none" if v is None else f"{v:08x}"  # noqa: E731
    print(f"firmware {info['fw']}, protocol {info['proto']}, schemas config {info['schema']['config']} "
          f"program {info['schema']['program']}, board {info['board']}")
    print(f"state {info['state']}; design {info.get('design_hash') or 'none'}")
    print(f"config  crc {crc(info['config_crc'])} ({info.get('config_source') or 'none'})")
    print(f"program crc {crc(info['program_crc'])}" + (f" (not usable: {info['program_problem']})" if info.get("program_problem") else ""))
    if info.get("last_fault"):
        print(f"last fault: error {info['last_fault']['code']}: {info['last_fault']['msg']}")
    mismatch = False
    for name, same in (info.get("match") or {}).items():
        if same is None:
            continue
        local = info["local_crc"][name]
        print(f"local {name}: crc {local:08x} " + ("matches the device" if same else "DIFFERS from the device"))
        mismatch |= not same
    return 1 if mismatch else 0


def _describe(ev: dict[str, Any]) -> str:
    steps = ev.get("steps")
    # the device counts steps from 0 and reports steps done (= steps) when the program ends
    where = f"step {min(ev.get('step', 0) + 1, steps)}/{steps}" if steps else ""
    body = f"grown {ev.get('grown_mm', 0.0):.1f} mm, wrinkles {ev.get('wrinkles', 0)}"
    if ev["ev"] == "step":
        what = f"grow {ev['arg']} counts" if ev["op"] == "grow" else f"wrinkle {ev['arg']}"
        return f"{where} {what} ({body})"
    if ev["ev"] == "fault":
        return f"FAULT error {ev['code']}: {ev['msg']} ({body})"
    return f"{ev['ev']}: {where} {body}"


def _follow(lk, events: list, limit_s: float, out=print) -> dict[str, Any]:
    """Ping and print events until a done or fault event (or ``limit_s`` seconds)."""
    from vinedesign.controller.link import DeviceError

    shown = 0
    deadline = time.monotonic() + limit_s
    try:
        while time.monotonic() < deadline:
            lk.poll_events(PING_S)
            while shown < len(events):
                out(_describe(events[shown]))
                shown += 1
            last = events[-1] if events else None
            if last and last["ev"] in ("done", "fault"):
                if last["ev"] == "fault":
                    raise DeviceError(last["code"], last["msg"])
                return last
            lk.request("ping")
    except KeyboardInterrupt:
        lk.request("stop")
        raise
    lk.request("stop")
    raise InputError(f"stopped the robot: no end after {limit_s:g} s (--max-seconds)")


def cmd_run(args) -> int:
    from vinedesign.controller import push as P
    from vinedesign.controller.link import DeviceError, crc32

    events: list = []
    with _link(args, on_event=events.append) as lk:
        info = lk.hello()
        crc = info.get("program_crc")
        if args.dir:
            local = P.read_local(args.dir).get("program")
            if local is None:
                raise InputError(f"{args.dir}: no program.json")
            if crc32(local) != crc:
                raise DeviceError(23, f"local program {crc32(local):08x}, device program "
                                      f"{'none' if crc is None else format(crc, '08x')}; push it first")
        if crc is None:
            raise DeviceError(22, info.get("program_problem") or "the device has no program")
        r = lk.request("run", {"crc": crc})
        print(f"running program {crc:08x} ({r['steps']} steps)")
        end = _follow(lk, events, args.max_seconds)
    print(f"done: grown {end['grown_mm']:.1f} mm, {end['wrinkles']} wrinkles")
    return 0


DRIVE_HELP = "keys: a/left wrinkle left, d/right wrinkle right, w/up grow, s/space stop, q quit"


def _keys(stream):
    """Commands from a terminal (single keys, raw mode) or from lines (l, r, g [mm], s, q)."""
    if stream.isatty():
        import termios
        import tty

        fd = stream.fileno()
        old = termios.tcgetattr(fd)
        tty.setcbreak(fd)
        try:
            import select

            while True:
                r, _, _ = select.select([fd], [], [], PING_S)
                if not r:
                    yield None
                    continue
                c = stream.read(1)
                if c == "\x1b":
                    seq = stream.read(2)
                    c = {"[D": "a", "[C": "d", "[A": "w"}.get(seq, "")
                yield {"a": ("wrinkle", "left"), "d": ("wrinkle", "right"), "w": ("grow", None), "s": ("stop", None),
                       " ": ("stop", None), "q": ("quit", None)}.get(c, ("help", None))
        finally:
            termios.tcsetattr(fd, termios.TCSADRAIN, old)
    else:
        for line in stream:
            words = line.split()
            if not words:
                continue
            w = words[0].lower()
            arg = words[1] if len(words) > 1 else None
            yield {"l": ("wrinkle", "left"), "r": ("wrinkle", "right"), "g": ("grow", arg), "s": ("stop", None),
                   "q": ("quit", None), "w": ("wait", arg)}.get(w, ("help", None))


def cmd_drive(args, stream=None) -> int:
    """Steer in real time. Every live command follows the program's safety rules on the device."""
    from vinedesign.controller.link import DeviceError

    stream = stream or sys.stdin
    events: list = []
    with _link(args, on_event=events.append) as lk:
        lk.hello()
        print(DRIVE_HELP)
        try:
            for key in _keys(stream):
                while events:
                    print(_describe(events.pop(0)))
                if key is None:
                    lk.request("ping")
                    continue
                cmd, arg = key
                try:
                    if cmd == "quit":
                        break
                    if cmd == "help":
                        print(DRIVE_HELP)
                    elif cmd == "stop":
                        lk.request("stop")
                        print("stopped")
                    elif cmd == "wrinkle":
                        lk.request("wrinkle", {"side": arg})
                        print(f"wrinkle {arg}")
                    elif cmd == "grow":
                        mm = float(arg) if arg else args.step
                        lk.request("grow", {"mm": mm})
                        print(f"grow {mm:g} mm")
                    elif cmd == "wait":  # scripted input: follow the running command to its end
                        _follow(lk, events, float(arg) if arg else 60.0)
                        events.clear()
                except DeviceError as e:
                    print(str(e))
                except ValueError:
                    print(f"not a length in mm: {arg!r}")
        finally:
            lk.request("stop")
    return 0


def cmd_sim(args) -> int:
    if args.board == "pico":
        from vinedesign.controller.pico import serve

        return serve(args)
    from vinedesign.controller.sim import SimBoard

    board = SimBoard(flash=args.flash, trace=args.trace, transport="pty" if args.pty else "socket", port=args.listen,
                     counts_per_s=args.counts_per_s)
    address = board.start()
    try:
        print(address, flush=True)
        print(f"simulated board running (flash {board.flash}); push with: vinedesign push DIR --port {address}",
              file=sys.stderr, flush=True)
        deadline = time.monotonic() + args.seconds
        while time.monotonic() < deadline and (board.alive() or board.restarts < board.max_restarts):
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        board.stop()
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("config", help="write controller.json and program.json for the controller",
                       description="Export the controller configuration of DESIGN (and the program of a plan) "
                                   "into DIR, checked with the board's own rules.")
    _design_args(p)
    p.add_argument("--calibration", metavar="FILE", help='calibration JSON: {"servo_trim_us": {...}, "mm_per_count": x}')
    p.add_argument("--plan", metavar="PLAN.json", help="plan whose steps become program.json (default: an empty program)")
    p.add_argument("--pin", action="append", default=[], metavar="NAME=GPIO", help="override one pin of the pin map")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.set_defaults(func=cmd_config)

    p = sub.add_parser("push", help="push controller.json / program.json to the device, verified",
                       description="Staged, verified, atomic push of DIR's documents; the device keeps its "
                                   "previous configuration on any failure.")
    p.add_argument("dir", metavar="DIR")
    p.add_argument("--only", choices=["config", "program"], help="push one document only")
    _port_args(p)
    p.set_defaults(func=cmd_push)

    p = sub.add_parser("status", help="what the device runs, and whether it matches local files")
    _port_args(p)
    p.add_argument("--dir", metavar="DIR", default=None, help="compare with DIR's documents (exit 1 if they differ)")
    p.set_defaults(func=cmd_status)

    p = sub.add_parser("run", help="run the pushed program and stream its progress")
    _port_args(p)
    p.add_argument("--dir", metavar="DIR", default=None, help="refuse unless the device's program is DIR/program.json")
    p.add_argument("--max-seconds", type=float, default=3600.0, help="stop the robot after this long (default 3600)")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("drive", help="steer live: keys for left, right, grow and stop", description=DRIVE_HELP)
    _port_args(p)
    p.add_argument("--step", type=float, default=20.0, metavar="MM", help="length of one grow key press (default 20)")
    p.set_defaults(func=cmd_drive)

    p = sub.add_parser("controller-sim", help="run the firmware on a simulated board and print its serial address")
    p.add_argument("--board", choices=["unix", "pico"], default="unix",
                   help="unix: MicroPython unix port with a fake machine module (fast, default); "
                        "pico: emulated RP2040 running the real MicroPython image (docs/pico.md)")
    p.add_argument("--deploy", choices=["image", "mpremote", "none"], default=None,
                   help="pico: how the firmware reaches the board's filesystem (default: image for a new "
                        "--flash file, none for a kept one)")
    p.add_argument("--pty", action="store_true", help="serve on a pseudo-terminal instead of a 127.0.0.1 socket")
    p.add_argument("--listen", type=int, default=0, metavar="PORT", help="TCP port on 127.0.0.1 (default: any free)")
    p.add_argument("--flash", metavar="FILE", help="littlefs image file, kept between runs (default: temporary)")
    p.add_argument("--trace", metavar="FILE", help="record every output change as JSON lines")
    p.add_argument("--counts-per-s", type=int, default=13906, help="simulated encoder counts per second at full duty")
    p.add_argument("--seconds", type=float, default=3600.0, help="stop by itself after this long (default 3600)")
    p.set_defaults(func=cmd_sim)
