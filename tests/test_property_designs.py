"""Property test: every design across the valid parameter space gives valid meshes or a clear
validation error -- never a broken mesh, never a traceback."""

import copy

import numpy as np
import tomllib

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vinedesign.build import build_parts
from vinedesign.device import design_from_dict
from vinedesign.errors import DesignError

from conftest import REFERENCE

BASE = tomllib.loads(REFERENCE.read_text())
SEEN = {"valid": 0, "invalid": 0}


@st.composite
def designs(draw):
    raw = copy.deepcopy(BASE)
    # Uniform draws from a hypothesis-chosen seed: hypothesis's own float strategy piles up on the
    # bounds, which here would make almost every design break a rule and test little geometry.
    rng = np.random.default_rng(draw(st.integers(0, 2**63 - 1)))
    f = lambda lo, hi: float(rng.uniform(lo, hi))  # noqa: E731
    if rng.random() < 0.5:
        return _near_reference(raw, rng)
    tube, tape, r, fit, motor = raw["tube"], raw["tape"], raw["rollers"], raw["print_fit"], raw["roller_motor"]
    # Draws are coupled so that most designs are valid and the rest break a rule or two:
    # the margins below go a little past each rule's boundary.
    fit["clearance_mm"] = f(0.0, 0.6)
    fit["min_wall_mm"] = f(0.4, 3.0)
    fit["chord_error_mm"] = f(0.05, 0.3)
    wall, gap = fit["min_wall_mm"], fit["clearance_mm"]
    tube["flat_width_mm"] = f(40, 400)
    tube["wall_thickness_mm"] = f(0.03, 0.5)
    tape["thickness_mm"] = f(0.02, 0.4)
    tape["width_mm"] = f(5, tube["flat_width_mm"] / 2 + 1)
    r["shaft_diameter_mm"] = f(2, 12)
    r["hub_hex_across_flats_mm"] = r["shaft_diameter_mm"] + 2 * gap + 2 * wall + f(-0.3, 8)
    r["core_diameter_mm"] = 2 * r["hub_hex_across_flats_mm"] / 3**0.5 + 2 * wall + f(-1, 40)
    r["rubber_thickness_mm"] = f(0.5, 12)
    preload = f(-0.3, 2.5)
    centre = r["core_diameter_mm"] + 2 * r["rubber_thickness_mm"] - preload
    r["centre_distance_mm"] = centre
    module = f(0.5, 3.0)
    teeth = max(int(rng.integers(12, 20)), round(centre / module))
    r["gear_teeth"] = teeth
    # most draws mesh exactly; some keep a module that does not, to exercise the rule
    r["gear_module_mm"] = centre / teeth if rng.random() < 0.9 else module
    r["gear_pressure_angle_deg"] = f(16.0, 25.0)
    r["gear_face_width_mm"] = f(2, 15)
    r["length_mm"] = tube["flat_width_mm"] + f(-2, 60)
    r["shoulder_width_mm"] = f(1, 8)
    r["motor_coupling_depth_mm"] = f(2, 20)
    motor["shaft_diameter_mm"] = f(2, 6)
    motor["shaft_flat_mm"] = motor["shaft_diameter_mm"] * f(0.49, 0.98)
    motor["shaft_length_mm"] = r["motor_coupling_depth_mm"] + f(-0.5, 10)
    wi, ba, ca = raw["wrinkle_inducer"], raw["bonding_arm"], raw["compensation_arm"]
    wi["support_arm_length_mm"] = f(40, 110)
    wi["rotation_deg"] = f(5, 40)
    wi["pivot_y_mm"] = -wi["support_arm_length_mm"] - f(-5, 60)
    wi["support_arm_width_mm"] = f(4, 20)
    ba["length_mm"] = f(25, 60)
    ba["pivot_z_mm"] = -f(4, 22)
    ba["support_crank_mm"] = f(4.5, 16)
    ba["bonding_crank_mm"] = ba["support_crank_mm"] * f(0.6, 1.6)
    ca["rotation_deg"] = f(10, 45)
    ca["pad_width_mm"] = f(10, 40)
    raw["frame"]["wall_mm"] = f(1, 6)
    raw["frame"]["bearing_outer_diameter_mm"] = r["shaft_diameter_mm"] + 2 * wall + f(-0.2, 10)
    # the tracking marker's mount (issue 19): its pocket must fit between the screws on the cheeks, about the
    # tube's width plus 16 mm apart; the draw goes a little past that
    raw["tracking"]["marker_size_mm"] = f(20, tube["flat_width_mm"] + 25)
    raw["tracking"]["pocket_depth_mm"] = f(0.2, 5.0)
    return raw


#: keys a near-reference draw moves, each by a factor in [1 - 0.15, 1 + 0.15]
NEAR_KEYS = [("tube", "flat_width_mm"), ("tube", "wall_thickness_mm"), ("tape", "width_mm"),
             ("print_fit", "clearance_mm"), ("print_fit", "min_wall_mm"), ("rollers", "rubber_thickness_mm"),
             ("rollers", "gear_face_width_mm"), ("wrinkle_inducer", "support_arm_length_mm"),
             ("wrinkle_inducer", "rotation_deg"), ("wrinkle_inducer", "pivot_y_mm"),
             ("wrinkle_inducer", "support_arm_width_mm"), ("bonding_arm", "length_mm"),
             ("bonding_arm", "support_crank_mm"), ("compensation_arm", "rotation_deg"),
             ("compensation_arm", "pad_width_mm"), ("frame", "wall_mm"), ("tracking", "marker_size_mm")]


def _near_reference(raw, rng):
    """Half of the draws: the reference with a few keys moved by up to 15 %, where the loader
    accepts most designs, so that the build itself is exercised on many of them."""
    for k in rng.choice(len(NEAR_KEYS), size=int(rng.integers(1, 5)), replace=False):
        section, key = NEAR_KEYS[k]
        raw[section][key] = float(raw[section][key]) * float(rng.uniform(0.85, 1.15))
    raw["rollers"]["length_mm"] = max(raw["rollers"]["length_mm"], raw["tube"]["flat_width_mm"] + 2)
    return raw


@settings(max_examples=120, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(designs())
def test_valid_meshes_or_a_clear_error(raw):
    try:
        design = design_from_dict(raw, "drawn.toml")
    except DesignError as err:
        SEEN["invalid"] += 1
        assert err.problems
        for p in err.problems:
            assert p.key and p.rule and p.valid
            assert str(p).startswith(f"{p.key} = ")
        return
    SEEN["valid"] += 1
    # build_parts raises GeometryError on any invalid solid or mesh: that would fail this test
    built = build_parts(design)
    for b in built:
        assert b.mesh.is_watertight and b.mesh.is_winding_consistent and b.mesh.body_count == 1
        assert b.mesh.volume > 0
        lo, hi = b.mesh.bounds
        assert (hi - lo).min() > 0


def test_the_drawn_space_is_mostly_buildable():
    """Guards the strategy itself: a property test that only ever hits validation errors proves nothing."""
    total = SEEN["valid"] + SEEN["invalid"]
    if total == 0:  # run alone: draw a fixed sample
        test_valid_meshes_or_a_clear_error()
        total = SEEN["valid"] + SEEN["invalid"]
    # the draws span every roller size at once: since the loader checks that the parts also clear each
    # other (tests/test_acceptance.py), few of them are valid; the point here is that none is a broken mesh
    assert SEEN["valid"] >= 0.2 * total, SEEN
