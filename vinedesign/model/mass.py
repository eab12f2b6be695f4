"""Mass properties of the end-device and the load it puts on the tube (issue 23): pure math, no mesh kernel.

Printed parts (:func:`plastic_volume_mm3`): the kit's shell-and-infill model (vinedesign/kit/bom.py,
within 6 % of PrusaSlicer's filament estimate of the reference plates, docs/kit.md), with the
number of perimeters and the infill as parameters: the walls, top and bottom are ``n`` lines of
``1.125 x nozzle`` (PrusaSlicer's default extrusion width), so the shell is ``min(V, A t)`` with
``t = 1.125 n d_nozzle`` and ``A`` the surface area; the core is filled at the infill share::

    V_p = min(V, A t) + infill max(0, V - A t)

The mass of a part is ``rho V_p``. Its centre of mass and inertia are those of the uniform solid
scaled to that mass (an approximation: a shell-heavy part carries its plastic nearer its surface,
so its true inertia is somewhat larger; the centre of mass of a symmetric part is unchanged).

A rigid body here is (mass g, centre of mass mm, inertia g mm^2 about its own centre of mass);
:func:`combine` adds bodies by the parallel-axis theorem (Steiner): ``I = sum(I_i + m_i (|d_i|^2 E -
d_i d_i^T))`` with ``d_i`` the offset of body ``i``'s centre from the total centre.

The load (:func:`load_on_tube`), with the tube along +y through the nip at ``y = 0`` and gravity
along -z when the robot grows horizontally off the table:

* the moment of the end-device's weight about the tube's tip (the nip line): ``M_tip = m g (y_c - 0)``
  where ``y_c`` is the centre of mass along the tube (negative: the device hangs back over the tube);
* an inflated thin-walled tube of radius ``r`` at gauge pressure ``p`` carries a bending moment
  without wrinkling up to ``M_w = p pi r^3 / 2`` and collapses (a kink across the whole section)
  at ``M_c = p pi r^3`` (Comer and Levy 1963, "Deflections of an inflated circular-cylindrical
  cantilever beam", AIAA J. 1(7) 1652-1655; the vine-robot literature uses the same limit, e.g.
  Blumenschein et al. 2020 "Design, modeling, control and application of everting vine robots",
  Front. Robot. AI 7:548266). Assumptions: membrane with no bending stiffness of its own, the
  stress from the pressure ``p r / 2`` axially, and the device's weight at the tip of a
  horizontal cantilever of length ``L`` (the tube's own weight ``w = 2 pi r t rho_film g`` per mm
  added);
* the longest horizontal reach before the tube kinks at its base solves
  ``m g (L + |y_c|) + w L^2 / 2 = M_c`` (:func:`max_reach_mm`);
* the least pressure that carries the device over a reach ``L`` is the same equation solved for
  ``p`` (:func:`pressure_for_reach_kpa`); the roller motor's hold torque grows with ``p``
  (:func:`vinedesign.model.checks.torque_check`), so a lighter device needs less torque to be
  carried off the table;
* below wrinkling the tube bends as an Euler-Bernoulli beam of ``EI = E pi r^3 t`` (thin-walled
  circular section), so the tip sag is ``delta = F L^3 / (3 EI) + M_0 L^2 / (2 EI) + w L^4 / (8 EI)``
  with ``F = m g`` and ``M_0 = m g |y_c|`` (:func:`tip_sag_mm`). ``E`` of a plasticised PVC film is
  uncertain (catalogue.toml: an estimate), so the sag is an order of magnitude; the reach does not
  depend on ``E``.

Units: mm, g, N, N mm, kPa (1 kPa = 1e-3 N/mm^2), g mm^2.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from vinedesign.errors import InputError

G_M_S2 = 9.81
CATALOGUE = Path(__file__).with_name("catalogue.toml")
#: The kit's print settings (vinedesign/kit/bom.py SHELL_LINES, INFILL): PrusaSlicer's defaults.
PERIMETERS = 3
INFILL = 0.20
#: PrusaSlicer's default extrusion width as a multiple of the nozzle.
LINE_WIDTH_FACTOR = 1.125


@lru_cache(maxsize=1)
def catalogue() -> dict:
    """The bought parts' and materials' masses, with their sources (vinedesign/model/catalogue.toml)."""
    with CATALOGUE.open("rb") as fh:
        return tomllib.load(fh)


def density_g_cm3(material: str) -> float:
    return float(catalogue()["density"][material]["g_cm3"])


def shell_thickness_mm(nozzle_diameter_mm, perimeters=PERIMETERS):
    """Thickness of the printed shell (mm): ``perimeters`` lines of ``1.125 x nozzle``."""
    return LINE_WIDTH_FACTOR * np.asarray(perimeters, dtype=float) * np.asarray(nozzle_diameter_mm, dtype=float)


def plastic_volume_mm3(volume_mm3, area_mm2, nozzle_diameter_mm, perimeters=PERIMETERS, infill=INFILL):
    """Plastic a printed part holds (mm^3): ``min(V, A t) + infill max(0, V - A t)`` (module docstring)."""
    V = np.asarray(volume_mm3, dtype=float)
    shell = np.minimum(V, np.asarray(area_mm2, dtype=float) * shell_thickness_mm(nozzle_diameter_mm, perimeters))
    out = shell + np.asarray(infill, dtype=float) * np.maximum(0.0, V - shell)
    return float(out) if out.ndim == 0 else out


def validate_print_settings(perimeters, infill) -> None:
    """Refuse print settings the slicer cannot make (InputError naming the value and what is valid)."""
    if not (isinstance(perimeters, (int, np.integer)) and 1 <= perimeters <= 20):
        raise InputError(f"perimeters = {perimeters!r}: a printed part needs a whole number of perimeters; "
                         "valid: an integer in [1, 20]")
    if not (isinstance(infill, (int, float)) and math.isfinite(infill) and 0.0 <= infill <= 1.0):
        raise InputError(f"infill = {infill!r}: the infill is a share of the core; valid: a number in [0, 1]")


@dataclass
class Body:
    """One rigid body of the end-device: mass (g), centre of mass (mm), inertia about it (g mm^2)."""

    name: str
    kind: str  # "printed", "cast", "bought"
    mass_g: float
    com_mm: np.ndarray
    inertia_g_mm2: np.ndarray
    on_robot: bool = True
    source: str = ""
    detail: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {"name": self.name, "kind": self.kind, "mass_g": round(float(self.mass_g), 3),
                "com_mm": [round(float(v), 3) for v in self.com_mm],
                "inertia_g_mm2": [[round(float(v), 1) for v in row] for row in self.inertia_g_mm2],
                "on_robot": self.on_robot, "source": self.source, **self.detail}


def point_body(name: str, kind: str, mass_g: float, com_mm, source: str = "", on_robot: bool = True) -> Body:
    """A body whose own inertia is neglected (small bought parts: screws, nuts, bearings)."""
    return Body(name, kind, float(mass_g), np.asarray(com_mm, dtype=float), np.zeros((3, 3)), on_robot, source)


def combine(bodies: list[Body]) -> tuple[float, np.ndarray, np.ndarray]:
    """(total mass g, centre of mass mm, inertia g mm^2 about it) by the parallel-axis theorem."""
    m = np.array([b.mass_g for b in bodies], dtype=float)
    M = float(m.sum())
    if M <= 0.0:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    c = np.array([b.com_mm for b in bodies], dtype=float)
    com = (m[:, None] * c).sum(axis=0) / M
    inertia = np.zeros((3, 3))
    for b, mi, ci in zip(bodies, m, c):
        d = ci - com
        inertia += b.inertia_g_mm2 + mi * (float(d @ d) * np.eye(3) - np.outer(d, d))
    return M, com, inertia


def screw_mass_g(diameter_mm, length_mm, head_diameter_mm):
    """Steel socket head cap screw (ISO 4762): shank ``pi d^2 / 4 L`` + head ``pi D^2 / 4 d`` (head height = d)."""
    d, L, D = (np.asarray(x, dtype=float) for x in (diameter_mm, length_mm, head_diameter_mm))
    return density_g_cm3("steel") * math.pi / 4 * (d * d * L + D * D * d) / 1000.0


def nut_mass_g(diameter_mm, across_flats_mm, thickness_mm):
    """Steel hex nut (ISO 4032): hexagon ``sqrt(3)/2 s^2`` less the hole ``pi d^2 / 4``, times its thickness."""
    d, s, m = (np.asarray(x, dtype=float) for x in (diameter_mm, across_flats_mm, thickness_mm))
    return density_g_cm3("steel") * (math.sqrt(3) / 2 * s * s - math.pi / 4 * d * d) * m / 1000.0


def bearing_mass_g(bore_mm, outer_mm, width_mm, designation: str | None = None) -> tuple[float, str]:
    """A ball bearing's mass (g) and its source: the catalogue's, else the steel annulus times the fill."""
    cat = catalogue()["bearing"]
    if designation in cat and "mass_g" in cat[designation]:
        return float(cat[designation]["mass_g"]), cat[designation]["source"]
    fill = float(cat["default"]["fill"])
    vol = math.pi / 4 * (outer_mm ** 2 - bore_mm ** 2) * width_mm
    return density_g_cm3("steel") * vol * fill / 1000.0, cat["default"]["source"]


def catalogue_mass_g(family: str, model: str) -> tuple[float | None, str]:
    """(mass g, source) of a servo or motor model in the catalogue, or (None, why) when it is not listed."""
    entry = catalogue().get(family, {}).get(model)
    if entry is None:
        return None, f"not in vinedesign/model/catalogue.toml [{family}]"
    return float(entry["mass_g"]), entry["source"]


# -- the load on the tube ---------------------------------------------------------------------------
def weight_n(mass_g):
    return np.asarray(mass_g, dtype=float) * 1e-3 * G_M_S2


def tip_moment_n_mm(mass_g, lever_mm):
    """Moment of the end-device's weight about the tube's tip (N mm): ``m g |lever|``."""
    return weight_n(mass_g) * np.abs(np.asarray(lever_mm, dtype=float))


def collapse_moment_n_mm(pressure_kpa, radius_mm):
    """Bending moment that collapses an inflated tube (N mm): ``p pi r^3`` (Comer and Levy 1963)."""
    return np.asarray(pressure_kpa, dtype=float) * 1e-3 * math.pi * np.asarray(radius_mm, dtype=float) ** 3


def wrinkle_moment_n_mm(pressure_kpa, radius_mm):
    """Bending moment at which the first wrinkle forms (N mm): ``p pi r^3 / 2`` (Comer and Levy 1963)."""
    return collapse_moment_n_mm(pressure_kpa, radius_mm) / 2.0


def tube_weight_n_per_mm(radius_mm, wall_thickness_mm, film_density_g_cm3):
    """The tube's own weight per mm of length (N/mm): ``2 pi r t rho g``."""
    return 2 * math.pi * np.asarray(radius_mm, dtype=float) * np.asarray(wall_thickness_mm, dtype=float) * \
        np.asarray(film_density_g_cm3, dtype=float) * 1e-6 * G_M_S2


def max_reach_mm(mass_g, lever_mm, pressure_kpa, radius_mm, tube_n_per_mm=0.0):
    """Longest horizontal cantilever (mm) before the base moment ``m g (L + |e|) + w L^2 / 2`` reaches ``p pi r^3``.

    0 where the device alone already collapses the tube at its tip."""
    F = weight_n(mass_g)
    e = np.abs(np.asarray(lever_mm, dtype=float))
    Mc = collapse_moment_n_mm(pressure_kpa, radius_mm)
    w = np.asarray(tube_n_per_mm, dtype=float)
    c = F * e - Mc
    with np.errstate(divide="ignore", invalid="ignore"):
        quad = (-F + np.sqrt(F * F - 2.0 * w * c)) / w
        lin = -c / F
    L = np.where(w > 0, quad, lin)
    out = np.maximum(np.where(c >= 0, 0.0, L), 0.0)
    return float(out) if np.ndim(out) == 0 else out


def pressure_for_reach_kpa(mass_g, lever_mm, reach_mm, radius_mm, tube_n_per_mm=0.0):
    """Least pressure (kPa) at which the tube carries the device horizontally over ``reach_mm`` without
    collapsing: ``(m g (L + |e|) + w L^2 / 2) / (pi r^3)``, the reach equation solved for ``p``."""
    L = np.asarray(reach_mm, dtype=float)
    M = weight_n(mass_g) * (L + np.abs(np.asarray(lever_mm, dtype=float))) + \
        np.asarray(tube_n_per_mm, dtype=float) * L * L / 2.0
    out = M / (math.pi * np.asarray(radius_mm, dtype=float) ** 3) / 1e-3
    return float(out) if np.ndim(out) == 0 else out


def tip_sag_mm(mass_g, lever_mm, length_mm, radius_mm, wall_thickness_mm, youngs_modulus_mpa, tube_n_per_mm=0.0):
    """Tip sag (mm) of a horizontal inflated cantilever of ``length_mm`` carrying the device (module docstring)."""
    F = weight_n(mass_g)
    M0 = F * np.abs(np.asarray(lever_mm, dtype=float))
    L = np.asarray(length_mm, dtype=float)
    EI = np.asarray(youngs_modulus_mpa, dtype=float) * math.pi * np.asarray(radius_mm, dtype=float) ** 3 * \
        np.asarray(wall_thickness_mm, dtype=float)
    w = np.asarray(tube_n_per_mm, dtype=float)
    out = F * L ** 3 / (3 * EI) + M0 * L ** 2 / (2 * EI) + w * L ** 4 / (8 * EI)
    return float(out) if np.ndim(out) == 0 else out


def load_on_tube(mass_g: float, com_y_mm: float, pressure_kpa: float, radius_mm: float, wall_thickness_mm: float,
                 reach_mm: float = 500.0) -> dict:
    """The end-device's load on the tube (module docstring); ``reach_mm`` is the sag's cantilever length."""
    cat = catalogue()
    E = float(cat["film"]["youngs_modulus_mpa"])
    w = float(tube_weight_n_per_mm(radius_mm, wall_thickness_mm, density_g_cm3("pvc_film")))
    return {
        "weight_n": float(weight_n(mass_g)),
        "com_behind_tip_mm": float(-com_y_mm),
        "tip_moment_n_mm": float(tip_moment_n_mm(mass_g, com_y_mm)),
        "wrinkle_moment_n_mm": float(wrinkle_moment_n_mm(pressure_kpa, radius_mm)),
        "collapse_moment_n_mm": float(collapse_moment_n_mm(pressure_kpa, radius_mm)),
        "tube_weight_n_per_m": w * 1000.0,
        "max_horizontal_reach_mm": float(max_reach_mm(mass_g, com_y_mm, pressure_kpa, radius_mm, w)),
        "sag_at_mm": float(reach_mm),
        "tip_sag_mm": float(tip_sag_mm(mass_g, com_y_mm, reach_mm, radius_mm, wall_thickness_mm, E, w)),
        "film_youngs_modulus_mpa": E,
        "model": "Comer & Levy 1963 inflated beam: collapse at p pi r^3, wrinkling at half; sag as an "
                 "Euler-Bernoulli beam EI = E pi r^3 t below wrinkling (E an estimate: docs/mass.md)",
    }
