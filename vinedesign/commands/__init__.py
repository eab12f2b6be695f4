"""The ``vinedesign`` commands, apart from the library code they call.

One module per group of subcommands, each with ``add_parser(subparsers)`` that registers its
subcommands and sets ``func`` to a handler ``(args) -> exit code``. :mod:`~vinedesign.commands.common`
holds what every command shares: how a design is given (positional ``DESIGN``, ``--set``,
``--calibration``), ``--json`` output and the exit codes.
"""
