"""The ``vinedesign`` command.

Each subcommand lives in its own module with ``add_parser(subparsers)``, which registers one or
more subcommands and sets ``func`` to a handler ``(args) -> int``. Every user error is a
:class:`~vinedesign.errors.VineDesignError`: it is printed without a traceback and the
command exits with the error's code (2 for bad input, 3 for a geometry failure).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from vinedesign import __version__
from vinedesign.errors import VineDesignError

#: Modules that register subcommands, in the order of the work: design -> parts / model -> plan -> controller.
COMMAND_MODULES = [
    "vinedesign.build",
    "vinedesign.assembly.command",
    "vinedesign.model.command",
    "vinedesign.sweep.command",
    "vinedesign.plan.command",
    "vinedesign.controller.command",
    "vinedesign.web.command",
]


def add_design_arguments(parser: argparse.ArgumentParser) -> None:
    """The design file and ``--set`` overrides, shared by every command that reads a design."""
    parser.add_argument("design", nargs="?", default=None, metavar="DESIGN",
                        help="design TOML file (default: parts/two-tape-prototype.toml)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                        help="override one design value (repeatable), validated like the file")


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="vinedesign", description="Design, predict, plan and control two-tape vine robots.")
    parser.add_argument("--version", action="version", version=f"vinedesign {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = make_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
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
