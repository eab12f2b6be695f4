"""The ``vinedesign`` command.

:data:`COMMANDS` is the table of every subcommand: its name, the module of
:mod:`vinedesign.commands` that registers it and its one-line help. A run imports only the module
of the command it runs (``vinedesign --help`` and ``--version`` import none), so a command starts
without paying for the others' imports: loading command modules by name at dispatch is the
intended pattern. Each module has ``add_parser(subparsers)``, which registers its subcommands
(their one-line help comes from the table) and sets ``func`` to a handler ``(args) -> int``.

Every user error is a :class:`~vinedesign.errors.VineDesignError`: it is printed without a
traceback and the command exits with the error's code (:data:`vinedesign.errors` and
:data:`vinedesign.commands.common.EXIT_CODES`).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from vinedesign import __version__
from vinedesign.errors import VineDesignError
from vinedesign.inputs import split_value_message

#: name -> (module under vinedesign.commands, one-line help), in the order of the work:
#: design -> parts / model -> plan -> controller -> closed loop -> page.
COMMANDS: dict[str, tuple[str, str]] = {
    "build": ("build", "build every end-device part as STL, with a manifest"),
    "check": ("check", "collisions and gaps of the assembly in every state of the wrinkle cycle"),
    "predict": ("predict", "predict fold, bend and planar turn angle, and run the builder's checks"),
    "calibrate": ("predict", "fit the turn model to measured turns"),
    "sweep": ("sweep", "evaluate every combination of varied design values (predictions, checks, optional geometry)"),
    "plan": ("plan", "plan a fixed-angle growth path to a goal"),
    "plan3d": ("plan3d", "plan a 3D growth path (tapes round the tube) to a goal among 3D obstacles"),
    "track": ("track", "find the tip pose (table mm) in camera frames; write the marker sheet"),
    "config": ("controller", "write controller.json and program.json for the controller"),
    "push": ("controller", "push controller.json / program.json to the device, verified"),
    "status": ("controller", "what the device runs (design, plan, CRCs), and whether it matches local files"),
    "run": ("controller", "run the pushed program and stream its progress"),
    "drive": ("controller", "steer live: keys for a wrinkle on each tape, grow and stop"),
    "controller-sim": ("controller", "run the firmware on a simulated board and print its serial address"),
    "grow": ("grow", "grow to a goal in a closed loop: plan, grow, measure the tip, replan after every wrinkle"),
    "serve": ("serve", "the live design page: change the device in a browser"),
}
#: Every module that registers commands, in the table's order.
COMMAND_MODULES = list(dict.fromkeys(f"vinedesign.commands.{m}" for m, _ in COMMANDS.values()))
#: Options whose value may start with a minus sign (negative coordinates): ``--start -100,0,90``.
SIGNED_OPTIONS = ("--start", "--goal")
ALL = "*"


class _Commands:
    """The subparsers action as the command modules see it: each command gets its help from :data:`COMMANDS`."""

    def __init__(self, sub):
        self._sub = sub

    def add_parser(self, name: str, **kwargs) -> argparse.ArgumentParser:
        if name not in COMMANDS:
            raise KeyError(f"command {name!r} is not in vinedesign.cli.COMMANDS: add it with its module and help")
        kwargs.setdefault("help", COMMANDS[name][1])
        kwargs.setdefault("description", kwargs["help"])
        return self._sub.add_parser(name, **kwargs)


def make_parser(only: str | None = ALL) -> argparse.ArgumentParser:
    """The command-line parser. ``only``: the command whose module is imported to register it and
    its siblings (:data:`ALL`, the default, imports every module; None imports none). The other
    commands are listed by name and help only, so ``--help`` shows them all."""
    parser = argparse.ArgumentParser(prog="vinedesign", description="Design, predict, plan and control two-tape vine robots.")
    parser.add_argument("--version", action="version", version=f"vinedesign {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    wanted = COMMANDS[only][0] if only in COMMANDS else None
    for module in dict.fromkeys(m for m, _ in COMMANDS.values()):
        if only == ALL or module == wanted:
            importlib.import_module(f"vinedesign.commands.{module}").add_parser(_Commands(sub))
        else:
            for name, (m, help_) in COMMANDS.items():
                if m == module:
                    sub.add_parser(name, help=help_, add_help=False)
    return parser


def join_signed_values(argv: list[str]) -> list[str]:
    """``--start -100,0,90`` -> ``--start=-100,0,90``, so argparse does not take the value for an option.
    A value the shell split at its spaces (``--start 0, 0, 90``) is a usage error saying how to write it."""
    said = split_value_message(argv)
    if said:
        print(f"vinedesign: error: {said}", file=sys.stderr)
        raise SystemExit(2)
    out: list[str] = []
    i = 0
    while i < len(argv):
        a = argv[i]
        nxt = argv[i + 1] if i + 1 < len(argv) else None
        if a in SIGNED_OPTIONS and nxt is not None and len(nxt) > 1 and nxt[0] == "-" and (nxt[1].isdigit() or nxt[1] == "."):
            out.append(f"{a}={nxt}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out


def main(argv: list[str] | None = None) -> int:
    argv = join_signed_values(list(sys.argv[1:] if argv is None else argv))
    chosen = argv[0] if argv and not argv[0].startswith("-") else None
    parser = make_parser(only=chosen)
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)  # no command is a usage error: exit 2, help on stderr
        return 2
    try:
        return int(args.func(args) or 0)
    except VineDesignError as exc:
        print(f"vinedesign {args.command}: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"vinedesign {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader (e.g. `| head`) went away: stop quietly, as command-line tools do
        sys.stderr.close()
        return 141


if __name__ == "__main__":
    sys.exit(main())
