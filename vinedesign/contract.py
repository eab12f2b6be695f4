"""The board's contract, read from the firmware itself: one loader for the firmware's own modules.

The firmware (``vinedesign/firmware``, package data; MicroPython on the board, the unix port in
the simulator) is the one place that defines the protocol's framing, CRC, version and error
codes (``vine_proto``) and the documents' schema names, cycle states, servo sets and rules
(``vine_config``). The host does not restate them: it imports those modules here, by the bare
names the firmware uses for each other (``from vine_proto import ProtoError``), through a finder
that serves exactly :data:`FIRMWARE_MODULES` from the firmware folder. No ``sys.path`` change is
made, so no other file of that folder (``main.py``) can shadow a module of the host.

The host adds only host-side words: advice for each error code (:mod:`vinedesign.controller.link`)
and the exit codes of its commands.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
from pathlib import Path
from types import ModuleType

#: The firmware modules the host may load: pure Python, no ``machine`` (the board's hardware module).
FIRMWARE_MODULES = ("vine_proto", "vine_config", "vine_store")


def firmware_dir() -> Path:
    """The firmware's folder in the package (in the repository a link to ``controller/``)."""
    return Path(__file__).resolve().parent / "firmware"


class _FirmwareFinder(importlib.abc.MetaPathFinder):
    """Finds the :data:`FIRMWARE_MODULES` by bare name in :func:`firmware_dir`, and nothing else."""

    def find_spec(self, fullname, path=None, target=None):
        if fullname not in FIRMWARE_MODULES:
            return None
        file = firmware_dir() / f"{fullname}.py"
        return importlib.util.spec_from_file_location(fullname, file) if file.is_file() else None


_FINDER = _FirmwareFinder()


def firmware_module(name: str) -> ModuleType:
    """The firmware's module ``name`` (one of :data:`FIRMWARE_MODULES`), loaded once per process."""
    if name not in FIRMWARE_MODULES:
        raise ValueError(f"{name!r} is not a firmware module the host loads; valid: {', '.join(FIRMWARE_MODULES)}")
    if _FINDER not in sys.meta_path:
        sys.meta_path.append(_FINDER)
    return importlib.import_module(name)


#: The protocol: framing, CRC-32, version and the numbered errors.
proto = firmware_module("vine_proto")
#: The documents' rules: schema names and versions, cycle states, servo sets, check_config/check_program.
board_config = firmware_module("vine_config")
