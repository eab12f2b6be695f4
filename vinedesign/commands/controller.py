"""Subcommands of the controller: ``config``, ``push``, ``status``, ``run``, ``drive``, ``controller-sim``.

``add_parser(subparsers)`` registers them; each handler takes the parsed arguments and returns
an exit code. User errors are raised as VineDesignError (printed by the CLI without a
traceback): 2 bad input, 4 link failure, 5 refused by the device (numbered error), 6 simulator.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import stat
import sys
from pathlib import Path
from typing import Any

from vinedesign.commands.common import add_design_arguments, load_device, print_json
from vinedesign.controller import config as C
from vinedesign import inputs
from vinedesign.errors import InputError
from vinedesign.inputs import read_json
from vinedesign.limits import quoted as inputs_quoted
from vinedesign.output import transaction
from vinedesign.controller import push as P
from vinedesign.controller.link import DeviceError, crc32
from vinedesign.controller.link import Link
from vinedesign.controller.pico import serve as serve_pico
from vinedesign.controller.session import (
    DRIVE_HELP,
    TOP_TAPES,
    board_tapes,
    check_pair,
    check_sealed,
    describe_event,
    drive_help,
    follow,
    holding,
    keys,
)
from vinedesign.controller.sim import SimBoard, serve_board


def _number(kind: type, lo: float, hi: float, what: str, lo_open: bool = False):
    """An argparse type: a finite number in [lo, hi] (or (lo, hi]); anything else is a usage
    error (exit 2) naming the value, the rule and the valid range."""

    valid = f"valid: {what} in {'(' if lo_open else '['}{lo}, {hi}]"

    def parse(text: str):
        v = inputs.number(what, text, lo=lo, hi=hi, lo_open=lo_open, whole=kind is int, valid=valid,
                          fail=lambda _name, value, rule, _valid: argparse.ArgumentTypeError(f"{value!r} {rule}; {valid}"))
        return int(v) if kind is int else v

    parse.__name__ = what  # argparse names the type in its messages
    return parse


def _port_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--port", required=True, metavar="PORT",
                   help="serial device (/dev/ttyACM0) or pyserial URL (socket://127.0.0.1:PORT)")
    p.add_argument("--baud", type=_number(int, 50, 12_000_000, "a baud rate"), default=115200,
                   help="baud rate (default 115200; USB CDC ignores it)")
    p.add_argument("--timeout", type=_number(float, 0, 600, "seconds", lo_open=True), default=2.0, metavar="S",
                   help="seconds to wait for each reply (default 2)")


def _link(args, **kw):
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
    device = load_device(args)
    cal = C.load_calibration(args.calibration)
    plan = None
    if args.plan:
        plan = read_json(args.plan, "--plan", "plan", "a JSON plan written by 'vinedesign plan --json' or 'vinedesign plan3d --json'")
    # controller.json and program.json are replaced together or not at all (vinedesign.output)
    with transaction(args.out, "--out", old_owned=lambda _: ("controller.json", "program.json")) as stage:
        staged = C.export(stage, device, plan, args.plan, cal, _pins(args.pin), allow_mismatch=args.allow_mismatch)
        written = {name: {"path": str(Path(args.out) / p.name), "bytes": len(p.read_bytes()),
                          "crc32": C.crc32(p.read_bytes())} for name, p in staged.items()}
    blind = blind_run_note(plan)
    if args.json:
        print_json({"design_hash": device.hash, "files": written, **({"note": blind} if blind else {})})
        return 0
    for name, w in written.items():
        print(f"wrote {w['path']} ({w['bytes']} bytes, crc32 {w['crc32']:08x})")
    print(f"design hash {device.hash}")
    if blind:
        print(f"note: {blind}", file=sys.stderr)
    return 0


def blind_run_note(plan) -> str | None:
    """What a user should know before running a closed-loop plan blind: its clear probability
    assumes replanning after every wrinkle (vinedesign grow); ``run`` feeds it open loop."""
    if not isinstance(plan, dict) or plan.get("risk_model") != "closed_loop":
        return None
    closed, blind = plan.get("clear_probability"), plan.get("open_loop_clear_probability")
    if not isinstance(closed, (int, float)) or not isinstance(blind, (int, float)) or blind >= 0.95:
        return None
    return (f"the plan's clear probability {closed:.4f} assumes the tip is measured and the rest replanned after "
            f"every wrinkle (vinedesign grow); run blind by 'vinedesign run' it is {blind:.4f}. Plan with --open-loop "
            f"for a program meant to run blind")


def _folder(option: str, path: str) -> None:
    """Refuse a DIR that cannot be read as a folder (a name too long, a file, no permission), saying why."""
    try:
        st = os.stat(path)
    except (OSError, ValueError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc)
        raise InputError(f"{option} {inputs_quoted(path)}: cannot be read ({reason}); valid: the folder "
                         "'vinedesign config --out' wrote") from None
    if not stat.S_ISDIR(st.st_mode):
        raise InputError(f"{option} {inputs_quoted(path)}: is not a folder; valid: the folder 'vinedesign config --out' wrote")


def cmd_push(args) -> int:
    where = Path(args.dir)
    try:
        a_file = where.is_file()
    except (OSError, ValueError):
        a_file = False  # _folder says why it cannot be read
    if a_file:
        folder = where.parent if str(where.parent) else Path(".")
        hint = (f"vinedesign config DESIGN --plan {where} --out {folder}, then vinedesign push {folder}"
                if where.name not in P.DOC_FILES.values() else f"vinedesign push {folder}")
        raise InputError(f"DIR = {args.dir}: a file, but push takes the folder that 'vinedesign config --out' wrote "
                         f"(controller.json and program.json); valid: {hint}")
    _folder("DIR", args.dir)
    docs = P.read_local(args.dir)
    if not docs:
        raise InputError(f"{args.dir}: no controller.json or program.json; write them with vinedesign config --out {args.dir}")
    if args.only:
        docs = {k: v for k, v in docs.items() if k == args.only}
    check_sealed(docs, args.dir, args.allow_mismatch)
    check_pair(docs, args.dir, args.allow_mismatch)
    with _link(args) as lk:
        res = P.push(lk, docs, progress=(lambda s: None) if args.json else (lambda s: print(s)))
    if args.json:
        print_json({"payload_bytes": res.payload_bytes, "seconds": round(res.seconds, 3), "frames": res.frames,
                    "link_bytes": res.link_bytes, "documents": sorted(docs)})
        return 0
    print(f"pushed {res.payload_bytes} bytes in {res.seconds:.2f} s ({res.frames} frames, {res.link_bytes} bytes on the link)")
    return 0


def status_lines(info: dict[str, Any]) -> list[str]:
    """The device's status as text: versions, state, the pair it holds (design, plan, CRCs)."""
    crc = lambda v: "none" if v is None else f"{v:08x}"  # noqa: E731
    lines = [f"firmware {info['fw']}, protocol {info['proto']}, schemas config {info['schema']['config']} "
             f"program {info['schema']['program']}, board {info['board']}",
             f"state {info['state']}; design {info.get('design_hash') or 'none'}",
             f"config  crc {crc(info['config_crc'])} ({info.get('config_source') or 'none'})"]
    line = f"program crc {crc(info['program_crc'])}"
    if info.get("program_problem"):
        line += f" (not usable: {info['program_problem']})"
    lines.append(line)
    prog = info.get("program")
    if prog:
        made = f"plan {prog.get('plan_hash') or 'unknown'}"
        if prog.get("plan_source"):
            made += f" ({prog['plan_source']})"
        if prog.get("design_hash") and prog["design_hash"] != info.get("design_hash"):
            made += f", made for design {prog['design_hash']}"
        plan_len = prog.get("length_mm")
        lines.append(f"program {made}: {prog['steps']} steps, {prog['wrinkles']} wrinkles, "
                     f"feeds {prog['feed_mm']:.1f} mm"
                     + (f"; the plan says {plan_len:.1f} mm" if isinstance(plan_len, (int, float)) else "")
                     + (f", {prog['turns']} turns" if prog.get("turns") is not None else ""))
    since = info.get("since_wrinkle_mm")
    lines.append("tube fed since the last wrinkle: " + ("none since boot" if since is None else f"{since:.1f} mm"))
    if info.get("writer") and not info["writer"].get("you"):
        lines.append(f"held by another client (heard {info['writer']['quiet_ms']} ms ago)")
    if info.get("last_fault"):
        lines.append(f"last fault: error {info['last_fault']['code']}: {info['last_fault']['msg']}")
    if info.get("note"):
        lines.append(f"note: {info['note']}")
    for name, same in (info.get("match") or {}).items():
        if same is None:
            continue
        local = info["local_crc"][name]
        line = f"local {name}: crc {local:08x} " + ("matches the device" if same else "DIFFERS from the device")
        why = (info.get("local_edited") or {}).get(name)
        if why:
            line += f"; the file is not as 'vinedesign config' wrote it ({why})"
        lines.append(line)
    return lines


def cmd_status(args) -> int:
    with _link(args) as lk:
        info = P.status(lk, args.dir)
    if getattr(args, "json", False):
        print(json.dumps(info, sort_keys=True))
    else:
        for line in status_lines(info):
            print(line)
    mismatch = any(same is False for same in (info.get("match") or {}).values())
    return 1 if mismatch else 0


def cmd_run(args) -> int:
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
        with holding(lk):
            r = lk.request("run", {"crc": crc})
            if not args.json:
                print(f"running program {crc:08x} ({r['steps']} steps)")
            end = follow(lk, events, args.max_seconds, out=(lambda *a, **k: None) if args.json else print)
    if args.json:
        # the board's own log: every event it sent (steps with the feed when each began, progress, done)
        print_json({"program_crc": crc, "done": end, "events": events})
        return 0
    print(f"done: grown {end['grown_mm']:.1f} mm, {end['wrinkles']} wrinkles")
    return 0


def cmd_drive(args, stream=None) -> int:
    """Steer in real time. Every live command follows the program's safety rules on the device."""
    stream = stream or sys.stdin
    events: list = []
    log: list = []  # with --json: every command and its answer, and every event, printed at the end
    say = log.append if getattr(args, "json", False) else print
    with _link(args, on_event=events.append) as lk:
        lk.hello()
        tapes = board_tapes(lk)
        help_text = drive_help(tapes)
        if not getattr(args, "json", False):
            print(help_text)
        try:
            for key in keys(stream):
                while events:
                    ev = events.pop(0)
                    say(ev if getattr(args, "json", False) else describe_event(ev))
                if key is None:
                    lk.request("ping")
                    continue
                cmd, arg = key
                try:
                    if cmd == "quit":
                        break
                    if cmd == "help":
                        say(help_text)
                    elif cmd == "stop":
                        lk.request("stop")
                        say("stopped")
                    elif cmd == "wrinkle":
                        valid = ", ".join(tapes or TOP_TAPES)
                        arg, _, rot = (arg or "").partition(" ")
                        arg = arg or None
                        if arg is None:
                            say(f"wrinkle needs a tape: wrinkle TAPE, TAPE one of {valid}")
                        elif tapes is not None and arg not in tapes:
                            say(f"unknown tape {arg!r}: this board's configuration has the tapes {valid}")
                        else:
                            # the top tapes by side, as planar programs name them; the others by tape
                            req = {"side" if arg in TOP_TAPES else "tape": arg}
                            if rot:
                                # the pulse from the board's own configuration, on the host (config.angle_step)
                                config = lk.request("values", {"doc": "config"})["values"]
                                try:
                                    req.update(C.angle_step(config, arg, float(rot), "wrinkle ROTATION_DEG"))
                                except (InputError, ValueError) as exc:
                                    say(f"not a rotation for this board: {rot!r} ({exc})")
                                    continue
                            lk.request("wrinkle", req)
                            say(f"wrinkle {arg}" + (f" at rotation {req['rotation_deg']:g} deg "
                                                    f"({req['inducer_us']:g} us)" if rot else ""))
                    elif cmd == "grow":
                        mm = float(arg) if arg else args.step
                        if not math.isfinite(mm):
                            raise ValueError(arg)
                        lk.request("grow", {"mm": mm})
                        say(f"grow {mm:g} mm")
                    elif cmd == "wait":  # scripted input: follow the running command to its end
                        limit = float(arg) if arg else 60.0
                        if not (math.isfinite(limit) and 0 < limit <= 1e6):
                            raise ValueError(arg)
                        follow(lk, events, limit, limit_name=f"the script's 'wait {arg or 60}'")
                        events.clear()
                except DeviceError as e:
                    say(str(e))
                except ValueError:
                    say(f"not a number of seconds in (0, 1e6]: {arg!r}" if cmd == "wait" else
                        f"not a length in mm: {arg!r}")
        finally:
            with holding(lk):
                lk.request("stop")
    if getattr(args, "json", False):
        print_json({"log": log})
    return 0


def cmd_sim(args) -> int:
    if args.board == "pico":
        return serve_pico(args)
    board = SimBoard(flash=args.flash, trace=args.trace, transport="pty" if args.pty else "socket", port=args.listen,
                     counts_per_s=args.counts_per_s)
    return serve_board(board, args.seconds, args.json, "simulated board", "flash")


def add_parser(sub) -> None:
    p = sub.add_parser("config",
                       description="Export the controller configuration of DESIGN (and the program of a plan) "
                                   "into DIR, checked with the board's own rules.")
    add_design_arguments(p, calibration=False)
    p.add_argument("--calibration", metavar="FILE",
                   help="the file 'vinedesign calibrate' writes (turn model), optionally with the controller keys "
                        '{"servo_trim_us": {...}, "mm_per_count": x}, or a file of those keys only')
    p.add_argument("--plan", metavar="PLAN.json", help="plan whose steps become program.json (default: an empty program)")
    p.add_argument("--allow-mismatch", action="store_true",
                   help="use a plan or calibration made for another design or turn model (warns loudly)")
    p.add_argument("--json", action="store_true", help="print what was written as one JSON object")
    p.add_argument("--pin", action="append", default=[], metavar="NAME=GPIO", help="override one pin of the pin map")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.set_defaults(func=cmd_config)

    p = sub.add_parser("push",
                       description="Staged, verified, atomic push of DIR's documents; the device keeps its "
                                   "previous configuration on any failure.")
    p.add_argument("dir", metavar="DIR")
    p.add_argument("--only", choices=["config", "program"], help="push one document only")
    _port_args(p)
    p.add_argument("--allow-mismatch", action="store_true",
                   help="push a program made for another design or turn model than the configuration, or "
                        "documents edited after 'vinedesign config' wrote them (warns loudly)")
    p.add_argument("--json", action="store_true", help="print what was pushed as one JSON object")
    p.set_defaults(func=cmd_push)

    p = sub.add_parser("status")
    _port_args(p)
    p.add_argument("--json", action="store_true", help="print the device's status as one JSON object")
    p.add_argument("--dir", metavar="DIR", default=None, help="compare with DIR's documents (exit 1 if they differ)")
    p.set_defaults(func=cmd_status)

    p = sub.add_parser("run")
    _port_args(p)
    p.add_argument("--dir", metavar="DIR", default=None, help="refuse unless the device's program is DIR/program.json")
    p.add_argument("--max-seconds", type=_number(float, 0, 1_000_000, "seconds", lo_open=True), default=3600.0,
                   help="stop the robot after this long (default 3600)")
    p.add_argument("--json", action="store_true", help="print the board's log (every event) and the end as one JSON object")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("drive", description=DRIVE_HELP)
    _port_args(p)
    p.add_argument("--step", type=_number(float, 0, 100_000, "a length in mm", lo_open=True), default=20.0, metavar="MM",
                   help="length of one grow key press (default 20)")
    p.add_argument("--json", action="store_true", help="print the session (commands, answers, events) as one JSON object at the end")
    p.set_defaults(func=cmd_drive)

    p = sub.add_parser("controller-sim")
    p.add_argument("--board", choices=["unix", "pico"], default="unix",
                   help="unix: MicroPython unix port with a fake machine module (fast, default); "
                        "pico: emulated RP2040 running the real MicroPython image (docs/pico.md)")
    p.add_argument("--deploy", choices=["image", "mpremote", "none"], default=None,
                   help="pico: how the firmware reaches the board's filesystem (default: image for a new "
                        "--flash file, none for a kept one)")
    p.add_argument("--pty", action="store_true", help="serve on a pseudo-terminal instead of a 127.0.0.1 socket")
    p.add_argument("--listen", type=_number(int, 0, 65535, "a TCP port"), default=0, metavar="PORT",
                   help="TCP port on 127.0.0.1 (default: any free)")
    p.add_argument("--flash", metavar="FILE", help="littlefs image file, kept between runs (default: temporary)")
    p.add_argument("--trace", metavar="FILE", help="record every output change as JSON lines")
    p.add_argument("--counts-per-s", type=_number(int, 1, 10_000_000, "counts per second"), default=13906,
                   help="simulated encoder counts per second at full duty")
    p.add_argument("--seconds", type=_number(float, 0, 10_000_000, "seconds", lo_open=True), default=3600.0,
                   help="stop by itself after this long (default 3600)")
    p.add_argument("--json", action="store_true", help="print the address as one JSON object {address, flash}")
    p.set_defaults(func=cmd_sim)
