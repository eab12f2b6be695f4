"""Conversations with a board, host side: what ``run``, ``drive`` and ``push`` say to it and how
they follow it. The commands (:mod:`vinedesign.commands.controller`) parse arguments and print;
the link (:mod:`vinedesign.controller.link`) frames and retries.

* :func:`holding`: release the board when a conversation ends (unless the link itself failed).
* :func:`check_sealed`, :func:`check_pair`: refuse documents edited after ``config`` wrote them,
  or a program made for another design than the configuration beside it.
* :func:`follow`: ping and show events until the program or move ends (or a time limit).
* :func:`keys`: the live commands of ``drive``, from a terminal's keys or from scripted lines.
* :func:`board_tapes`, :func:`drive_help`: the tapes the board's configuration has, and the keys for them.
"""

from __future__ import annotations

import contextlib
import json
import sys
import time
from typing import Any

from vinedesign.controller import config as C
from vinedesign.controller import push as P
from vinedesign.controller.link import DeviceError, LinkError
from vinedesign.errors import InputError


PING_S = 0.2  # keep-alive period while the robot moves; well under limits.link_timeout_ms


@contextlib.contextmanager
def holding(lk):
    """Release the board when the command ends, unless the link itself failed (then the
    device frees it after its lease)."""
    try:
        yield
    except LinkError:
        raise
    except BaseException:
        lk.release()
        raise
    lk.release()


def check_sealed(docs: dict[str, bytes], where, allow_mismatch: bool) -> None:
    """Refuse to push a document edited after 'vinedesign config' wrote it (its content hash,
    vinedesign.document_hash), unless ``allow_mismatch`` (then warn loudly)."""
    bad = P.edited_documents(docs)
    if not bad:
        return
    msg = (f"{where}: " + "; ".join(f"{P.DOC_FILES[n]} is not as 'vinedesign config' wrote it: {why}"
                                    for n, why in sorted(bad.items()))
           + f"; valid: write them again with vinedesign config DESIGN [--plan PLAN.json] --out {where}, "
             "or --allow-mismatch to push documents made by hand")
    if not allow_mismatch:
        raise C.MismatchError(msg)
    print(f"vinedesign: WARNING (--allow-mismatch): {msg}", file=sys.stderr)


def check_pair(docs: dict[str, bytes], where, allow_mismatch: bool) -> None:
    """Refuse to push a program made for another design or turn model than the configuration beside it."""
    if "config" not in docs or "program" not in docs:
        return
    try:
        cfg, prog = json.loads(docs["config"]), json.loads(docs["program"])
        theirs, ours = prog.get("provenance", {}), cfg.get("provenance", {})
    except (ValueError, AttributeError):
        return  # the board's own checks name what is wrong with a broken document
    diffs = [f"{k} {theirs.get(k)!r} vs {ours.get(k)!r}" for k in ("design_hash", "turn_model_id")
             if theirs.get(k) != ours.get(k)]
    if not diffs:
        return
    msg = (f"{where}: program.json was made for another design or turn model than controller.json ("
           + "; ".join(diffs) + "); valid: export both with one 'vinedesign config', or --allow-mismatch")
    if not allow_mismatch:
        raise C.MismatchError(msg)
    print(f"vinedesign: WARNING (--allow-mismatch): {msg}", file=sys.stderr)


def describe_event(ev: dict[str, Any]) -> str:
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


def follow(lk, events: list, limit_s: float, out=print, limit_name: str = "--max-seconds") -> dict[str, Any]:
    """Ping and print events until a done or fault event (or ``limit_s`` seconds, set by ``limit_name``)."""
    shown = 0
    deadline = time.monotonic() + limit_s
    try:
        while time.monotonic() < deadline:
            lk.poll_events(PING_S)
            while shown < len(events):
                out(describe_event(events[shown]))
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
    raise InputError(f"stopped the robot: no end after {limit_s:g} s ({limit_name}); valid: a longer {limit_name}")


#: What scripted lines (drive's input when it is not a terminal) may say, besides the keys themselves.
SCRIPT_HELP = ("scripted lines: any key above, or l, r, wrinkle TAPE [ROTATION_DEG] (at a chosen angle's rotation), "
               "g [MM] (grow), wait [S] (until the move ends)")


DRIVE_HELP = ("keys: a/left wrinkle left, d/right wrinkle right, z wrinkle lower_left, c wrinkle lower_right "
              "(four tapes), w/up grow, s/space stop, q quit; " + SCRIPT_HELP)


#: Terminal keys of the wrinkles: the top tapes' on the home row, the bottom set's under them.
WRINKLE_KEYS = {"a": "left", "d": "right", "z": "lower_left", "c": "lower_right"}


#: How the help names each wrinkle key (the top tapes have an arrow key too).
KEY_LABELS = {"a": "a/left", "d": "d/right", "z": "z", "c": "c"}


#: The tapes a board without a configuration is offered (the firmware answers that it needs one).
TOP_TAPES = ("left", "right")


def board_tapes(lk) -> list[str] | None:
    """The tapes of the configuration the board applies (controller.json ``tapes``), top set first,
    or None when it has none."""
    try:
        applied = lk.request("values", {"doc": "config"})["apply"]
    except DeviceError:
        return None
    order = list(C.TAPE_SERVOS)
    return sorted(applied["tapes"], key=lambda t: (order.index(t) if t in order else len(order), t))


def drive_help(tapes: list[str] | None) -> str:
    """DRIVE_HELP narrowed to the board: the wrinkle keys of its tapes and its tapes by name."""
    if tapes is None:
        return DRIVE_HELP + "; the board has no configuration yet: push one"
    keys = ", ".join(f"{KEY_LABELS[k]} wrinkle {t}" for k, t in WRINKLE_KEYS.items() if t in tapes)
    return (f"keys: {keys}, w/up grow, s/space stop, q quit; {SCRIPT_HELP}; "
            f"this board's tapes: {', '.join(tapes)}")


def keys(stream):
    """Commands from a terminal (single keys, raw mode) or from lines: the same keys (a, d, z, c, w, s, q),
    or l, r, wrinkle TAPE, g [mm], wait [s]. A line's key means what the key means (``w`` grows)."""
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
                if c in WRINKLE_KEYS:
                    yield ("wrinkle", WRINKLE_KEYS[c])
                    continue
                yield {"w": ("grow", None), "s": ("stop", None), " ": ("stop", None),
                       "q": ("quit", None)}.get(c, ("help", None))
        finally:
            termios.tcsetattr(fd, termios.TCSADRAIN, old)
    else:
        for line in stream:
            words = line.split()
            if not words:
                continue
            w = words[0].lower()
            arg = words[1] if len(words) > 1 else None
            if w in WRINKLE_KEYS:
                yield ("wrinkle", WRINKLE_KEYS[w])
                continue
            # "wrinkle TAPE [ROTATION_DEG]": a chosen angle's rotation (issue 22) travels with the tape
            yield {"l": ("wrinkle", "left"), "r": ("wrinkle", "right"),
                   "wrinkle": ("wrinkle", " ".join(words[1:3]) if len(words) > 2 else arg), "g": ("grow", arg),
                   "w": ("grow", arg), "s": ("stop", None), "q": ("quit", None), "wait": ("wait", arg)}.get(w, ("help", None))
