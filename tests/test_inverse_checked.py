"""Inverse design proposes only designs the whole tool accepts, or names the limit that binds."""

from __future__ import annotations

import re

import pytest

from vinedesign.assembly import check_assembly
from vinedesign.assembly.inverse import checked_inverse_design
from vinedesign.device import derive, load_design
from vinedesign.model.inverse import OutOfReachError


def test_a_reachable_turn_is_proposed_with_a_design_that_passes_the_check():
    base = load_design()
    r = checked_inverse_design(base, 25.0)
    proposed = base.with_values({r["key"]: r["value"]})
    assert r["design_hash"] == proposed.hash and "pass" in r["checked"]
    assert derive(proposed).turn_model().base_deg == pytest.approx(25.0, abs=1e-6)
    assert check_assembly(proposed).ok


def test_a_turn_the_mechanism_collides_for_names_the_collision_and_the_furthest_value():
    base = load_design()
    with pytest.raises(OutOfReachError) as exc:
        checked_inverse_design(base, 60.0)
    msg = str(exc.value)
    # the binding limit is the coupler passing the lower side gear: the loader's conservative rule
    # (coupler_clears_the_side_gears) or, beyond what it models, the mesh check's collision
    assert ("side gear" in msg and "coupler" in msg) or "side_gear_lower x coupler_link" in msg
    best = float(re.search(r"the furthest value towards it that passes is wrinkle_inducer.rotation_deg = ([0-9.]+)",
                           msg).group(1))
    # the value it offers does pass, and is past the reference's 15 deg
    offered = base.with_values({"wrinkle_inducer.rotation_deg": best})
    assert 15.0 < best < 44.9 and check_assembly(offered).ok


def test_a_turn_beyond_the_model_reach_says_what_limits_it():
    with pytest.raises(OutOfReachError, match="out of reach"):
        checked_inverse_design(load_design(), 80.0)
