"""What every command shares: the design arguments, ``--json``, number parsing and exit codes.

Every command that reads a design takes it the same way: a positional ``DESIGN`` (default the
reference design ``parts/two-tape-prototype.toml``), ``--set section.key=value`` overrides
validated like the file, and ``--calibration FILE`` (a file written by ``vinedesign
calibrate``, optionally with the controller's ``servo_trim_us``/``mm_per_count`` keys).
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from vinedesign.design import Design
from vinedesign.device import load_design
from vinedesign.device import Device, derive
from vinedesign import inputs
from vinedesign.errors import InputError
from vinedesign.exchange.printer import add_printer_argument
from vinedesign.model.calibration import Calibration, load_calibration

#: Exit codes of every command (the README's table is made from this).
EXIT_CODES = {
    0: "success",
    1: "the answer is no: a collision in `check`, no plan to the goal, a board state that differs from DIR in `status`; "
       "`controller-sim` stopped at `--seconds` while a host was still connected",
    2: "bad input: a design, option or file that breaks a rule (the message names the key, the value, the rule and what is valid)",
    3: "a part's geometry failed in the mesh kernel (the message names the part and the step)",
    4: "the link to the board failed (no port, no reply, a broken frame)",
    5: "the board refused a command (a numbered device error)",
    6: "the simulated board could not start (e.g. `controller-sim --listen` on a port in use), or its firmware ended",
    130: "interrupted (Ctrl-C)",
}


def add_design_arguments(parser: argparse.ArgumentParser, calibration: bool = True) -> None:
    """The design file, ``--set`` overrides and (usually) ``--calibration``, shared by every command that reads a design."""
    parser.add_argument("design", nargs="?", default=None, metavar="DESIGN",
                        help="design TOML file (default: parts/two-tape-prototype.toml)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                        help="override one design value (repeatable), validated like the file")
    add_printer_argument(parser)  # --printer NAME = --set printer.* of a named profile
    if calibration:
        parser.add_argument("--calibration", metavar="FILE", default=None,
                            help="calibration file written by 'vinedesign calibrate' (default: uncalibrated)")


def add_json_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of text")


def load_device(args) -> Device:
    """The derived device of the command's design (``DESIGN`` and ``--set``)."""
    return derive(load_design(args.design, args.overrides))


def load_design_of(args) -> Design:
    return load_design(args.design, args.overrides)


def turn_calibration(args) -> Calibration | None:
    """The turn calibration given with ``--calibration`` (None without one)."""
    path = getattr(args, "calibration", None)
    return load_calibration(path) if path else None


def print_json(obj: Any) -> None:
    print(json.dumps(obj, indent=2, allow_nan=False))


def number(option: str, text, *, positive: bool = False, minimum: float | None = None, valid: str = "") -> float:
    """A finite number from an option's text, or an InputError naming the option, the value and the rule
    (:func:`vinedesign.inputs.number`)."""
    return inputs.number(option, text, positive=positive, lo=minimum, valid=valid or None)


def whole_number(option: str, text, lo: int, hi: int) -> int:
    """A whole number in ``lo..hi`` from an option's text, or an InputError naming the option, the value and the range."""
    return int(inputs.number(option, str(text), lo=lo, hi=hi, whole=True, valid=f"a whole number in {lo}..{hi}"))


def comma_numbers(option: str, text, names: tuple[str, ...], counts: tuple[int, ...], example: str,
                  hint: str = "") -> list[float]:
    """The finite numbers of a comma-separated option (a pose, a goal, a box): ``counts`` are the
    accepted lengths, ``names`` name the values in the message; ``hint`` states their units."""
    parts = [p.strip() for p in str(text).split(",")]
    valid = f"valid: e.g. {option}={example}{hint}"
    if len(parts) not in counts:
        want = " or ".join(str(n) for n in counts)
        raise InputError(f"{option} = {text!r}: needs {want} comma-separated numbers "
                         f"({', '.join(names[:max(counts)])}); {valid}")
    out = []
    for name, part in zip(names, parts):
        out.append(inputs.number(f"{option} {name}", part, valid=valid.removeprefix("valid: ")))
    return out

def warn(message: str) -> None:
    print(f"vinedesign: WARNING: {message}", file=sys.stderr)
