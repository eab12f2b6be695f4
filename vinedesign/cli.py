"""The ``vinedesign`` command.

Each group of subcommands lives in a module of :mod:`vinedesign.commands` with
``add_parser(subparsers)``, which registers its subcommands and sets ``func`` to a handler
``(args) -> int``. Every user error is a :class:`~vinedesign.errors.VineDesignError`: it is
printed without a traceback and the command exits with the error's code
(:data:`vinedesign.commands.common.EXIT_CODES`).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from vinedesign import __version__
from vinedesign.commands.common import add_design_arguments, join_signed_values  # noqa: F401 (re-exported)
from vinedesign.errors import VineDesignError

#: Modules that register subcommands, in the order of the work: design -> parts / model -> plan -> controller.
COMMAND_MODULES = [
    "vinedesign.commands.build",
    "vinedesign.commands.check",
    "vinedesign.commands.predict",
    "vinedesign.commands.sweep",
    "vinedesign.commands.plan",
    "vinedesign.commands.plan3d",
    "vinedesign.commands.track",
    "vinedesign.commands.controller",
    "vinedesign.commands.grow",
    "vinedesign.commands.serve",
    "vinedesign.commands.optimise",
]


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="vinedesign", description="Design, predict, plan and control two-tape vine robots.")
    parser.add_argument("--version", action="version", version=f"vinedesign {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = make_parser()
    args = parser.parse_args(join_signed_values(list(sys.argv[1:] if argv is None else argv)))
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
