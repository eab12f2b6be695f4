"""The printer a design is printed on: named profiles, ``--printer NAME``, and the bed-fit check.

The design's ``[printer]`` section (:mod:`vinedesign.design.schema`) says the bed (x, y), the
build height, the nozzle, the layer height, the filament and the steepest overhang the printer
makes without supports. ``vinedesign/exchange/printers.toml`` holds named profiles of widely used
printers; ``--printer NAME`` on any command that reads a design expands to one ``--set
printer.KEY=VALUE`` per key of the profile, in the place it stands on the command line (so a
later ``--set printer.*`` still wins).

The bed-fit check (:func:`check_fits_printer`) runs on the built parts in their print pose
(:mod:`vinedesign.exchange.orient`): it needs the meshes, so it runs where parts are built
(``vinedesign build``, ``vinedesign check``), not in the pure-math loader that sweeps call
thousands of times. A part that does not fit is a design error (exit 2) naming the part, its
size and the bed.
"""

from __future__ import annotations

import argparse
import tomllib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from vinedesign.errors import DesignError, Problem

PROFILES_FILE = Path(__file__).with_name("printers.toml")

#: Filament densities (g/cm^3), manufacturers' typical values, for the BOM's mass estimate.
FILAMENT_DENSITY_G_CM3 = {"PLA": 1.24, "PETG": 1.27, "ABS": 1.04, "ASA": 1.07}

#: Keys of a profile that are also keys of the design's [printer] section (all but name, description).
PROFILE_KEYS = ("bed_x_mm", "bed_y_mm", "build_height_mm", "nozzle_diameter_mm", "layer_height_mm", "filament",
                "filament_diameter_mm", "max_overhang_deg")


@lru_cache(maxsize=1)
def profiles() -> dict[str, dict]:
    """Every named profile: ``{name: {key: value}}`` (the keys of :data:`PROFILE_KEYS` plus description)."""
    with PROFILES_FILE.open("rb") as f:
        return tomllib.load(f)


def profile_overrides(name: str) -> list[str]:
    """The ``section.key=value`` overrides that set the design's printer to profile ``name``."""
    table = profiles().get(name)
    if table is None:
        raise KeyError(name)
    out = [f'printer.name="{name}"']
    for key in PROFILE_KEYS:
        v = table[key]
        out.append(f'printer.{key}="{v}"' if isinstance(v, str) else f"printer.{key}={v!r}")
    return out


class PrinterAction(argparse.Action):
    """``--printer NAME``: append the profile's overrides to ``--set``'s list, in command-line order."""

    def __call__(self, parser, namespace, value, option_string=None):
        try:
            extra = profile_overrides(value)
        except KeyError:
            parser.error(f"--printer {value!r}: unknown printer profile; valid: {', '.join(profiles())} "
                         f"(or --set printer.KEY=VALUE)")
        items = list(getattr(namespace, "overrides", None) or [])
        setattr(namespace, "overrides", items + extra)


def add_printer_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--printer", action=PrinterAction, metavar="NAME",
                        help=f"print on a named printer profile ({', '.join(profiles())}); "
                             "same as --set printer.KEY=VALUE for each key of the profile")


@dataclass(frozen=True)
class Printer:
    """The design's printer (mm, deg)."""

    name: str
    bed_x_mm: float
    bed_y_mm: float
    build_height_mm: float
    nozzle_diameter_mm: float
    layer_height_mm: float
    filament: str
    filament_diameter_mm: float
    max_overhang_deg: float

    @classmethod
    def of(cls, design) -> "Printer":
        p = design.printer
        return cls(p.name, p.bed_x_mm, p.bed_y_mm, p.build_height_mm, p.nozzle_diameter_mm, p.layer_height_mm,
                   p.filament, p.filament_diameter_mm, p.max_overhang_deg)

    @property
    def density_g_cm3(self) -> float:
        return FILAMENT_DENSITY_G_CM3[self.filament]

    def fits(self, size_xyz) -> bool:
        """Whether a box of ``size_xyz`` (mm) fits the build volume, turned 90 deg about z if need be."""
        x, y, z = (float(v) for v in size_xyz)
        if z > self.build_height_mm:
            return False
        return (x <= self.bed_x_mm and y <= self.bed_y_mm) or (y <= self.bed_x_mm and x <= self.bed_y_mm)


def fit_problems(printer: Printer, sizes: dict[str, tuple[float, float, float]]) -> list[Problem]:
    """One problem per part (``{name: print-pose size}``) that does not fit the printer."""
    out = []
    bed = f"{printer.bed_x_mm:g} x {printer.bed_y_mm:g} x {printer.build_height_mm:g} mm"
    for name, (x, y, z) in sizes.items():
        if printer.fits((x, y, z)):
            continue
        # the part may turn 90 deg on the bed: its long side against the bed's long axis, its short
        # side against the short one; name the bed axis that is too small
        long_axis, short_axis = (("printer.bed_x_mm", "printer.bed_y_mm") if printer.bed_x_mm >= printer.bed_y_mm
                                 else ("printer.bed_y_mm", "printer.bed_x_mm"))
        key = "printer.build_height_mm" if z > printer.build_height_mm else (
            long_axis if max(x, y) > max(printer.bed_x_mm, printer.bed_y_mm) else short_axis)
        value = {"printer.build_height_mm": printer.build_height_mm, "printer.bed_x_mm": printer.bed_x_mm,
                 "printer.bed_y_mm": printer.bed_y_mm}[key]
        out.append(Problem(key, value,
                           f"part '{name}' is {x:.1f} x {y:.1f} x {z:.1f} mm in its print pose and does not fit "
                           f"the printer '{printer.name}' ({bed})",
                           f"a build volume of at least {max(x, y):.1f} x {min(x, y):.1f} x {z:.1f} mm "
                           f"(e.g. --printer NAME with NAME in {', '.join(profiles())})"))
    return out


def check_fits_printer(design, sizes: dict[str, tuple[float, float, float]]) -> None:
    """Raise :class:`DesignError` (exit 2) if any part does not fit the design's printer."""
    problems = fit_problems(Printer.of(design), sizes)
    if problems:
        raise DesignError(problems, design.source)
