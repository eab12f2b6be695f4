"""The sweep's fast validity: vectorised twins agree with their rules, tracing finds the dependencies."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from vinedesign.design.rules import RULES, check_rules
from vinedesign.sweep import make_grid
from vinedesign.sweep.validity import VECTORISED_RULES, RuleMasks, traced_call, with_row

BY_NAME = {r.__name__: r for r in RULES}

#: Keys the twins read, drawn over (and a little past) the ranges where their rules flip.
DRAWN = {
    "wrinkle_inducer.support_arm_length_mm": st.floats(1.0, 400.0),
    "wrinkle_inducer.rotation_deg": st.floats(0.5, 90.0),
    "wrinkle_inducer.rest_angle_deg": st.floats(-45.0, 45.0),
    "wrinkle_inducer.pivot_y_mm": st.floats(-400.0, 50.0),
    "wrinkle_inducer.pivot_z_mm": st.floats(-60.0, 20.0),
    "tube.flat_width_mm": st.floats(20.0, 400.0),
    "tube.wall_thickness_mm": st.floats(0.02, 1.0),
    "tape.thickness_mm": st.floats(0.02, 1.0),
    "tape.width_mm": st.floats(1.0, 150.0),
    "rollers.core_diameter_mm": st.floats(10.0, 60.0),
    "rollers.rubber_thickness_mm": st.floats(0.5, 10.0),
    "rollers.centre_distance_mm": st.sampled_from([30.0, 36.0, 37.5, 40.0, 45.0]),
    "rollers.rubber_allowed_compression_pct": st.floats(5.0, 60.0),
    "rollers.length_mm": st.floats(50.0, 300.0),
    "rollers.gear_module_mm": st.sampled_from([1.0, 1.25, 1.5, 2.0]),
    "rollers.gear_teeth": st.integers(15, 40),
    "servo.travel_deg": st.floats(10.0, 180.0),
}


@settings(max_examples=300, deadline=None)
@given(st.fixed_dictionaries(DRAWN))
def test_every_twin_agrees_with_its_rule(reference, drawn):
    values = with_row(reference.as_dict(), drawn)
    arrays = {k: np.asarray([v]) for k, v in drawn.items()}

    def g(key):
        return arrays[key] if key in arrays else np.asarray(reference.value(key))

    for name, twin in VECTORISED_RULES.items():
        with np.errstate(all="ignore"):
            ok = bool(np.asarray(twin(g), dtype=bool).reshape(-1)[0])
        assert ok == (not BY_NAME[name](values)), (name, drawn)


def test_every_twin_names_a_rule():
    assert set(VECTORISED_RULES) <= set(BY_NAME)


def test_tracing_records_the_keys_a_rule_reads(reference):
    problems, seen = traced_call(BY_NAME["rollers_span_tube"], reference.as_dict())
    assert problems == [] and seen == {"tube.flat_width_mm", "rollers.length_mm"}


def test_rule_dependencies_are_the_varied_keys_each_rule_reads(reference):
    grid = make_grid(["tube.flat_width_mm=100,105,110", "rollers.gear_teeth=24,25"])
    masks = RuleMasks(grid, reference.as_dict())
    assert masks.deps["rollers_span_tube"] == ("tube.flat_width_mm",)
    assert masks.deps["side_gears_not_undercut"] == ("rollers.gear_teeth",)
    assert masks.deps["servo_is_consistent"] == ()
    # gear_ring_around_hub has no twin: it is evaluated once per gear_teeth value, not per row
    assert masks.scalar_evaluations <= 2 * sum(1 for r in RULES if "rollers.gear_teeth" in masks.deps[r.__name__])


def test_a_branch_reading_another_varied_key_widens_the_dependencies(reference, monkeypatch):
    import vinedesign.sweep.validity as validity

    def branchy(v):
        # reads the tape width only when the tube is wide: the base (105 mm) never reads it
        if v["tube"]["flat_width_mm"] > 110.0 and v["tape"]["width_mm"] > 20.0:
            return ["too wide with a wide tape"]
        return []

    monkeypatch.setattr(validity, "RULES", [branchy])
    grid = make_grid(["tube.flat_width_mm=105,120", "tape.width_mm=19,25"])
    masks = validity.RuleMasks(grid, reference.as_dict())
    assert masks.deps["branchy"] == ("tube.flat_width_mm", "tape.width_mm")
    idx = grid.indices(0, grid.size)
    ok = masks.rule_ok("branchy", idx, lambda k: None)
    assert ok.tolist() == [True, True, True, False]


def test_masks_agree_with_check_rules_on_a_dense_grid(reference):
    from vinedesign.sweep.evaluate import evaluate_chunk

    grid = make_grid(["wrinkle_inducer.rotation_deg=2:88:6", "wrinkle_inducer.support_arm_length_mm=20:300:20",
                      "tube.flat_width_mm=60,105,140"])
    masks = RuleMasks(grid, reference.as_dict())
    out = evaluate_chunk(grid, reference, masks, 0, grid.size)
    for i in range(grid.size):
        expected = not check_rules(with_row(reference.as_dict(), grid.row_values(i)))
        assert bool(out["valid"][i]) == expected, grid.row_values(i)
    assert 0 < out["valid"].sum() < grid.size


def test_a_drifted_twin_is_caught_by_the_chunk_sample(reference, monkeypatch):
    import vinedesign.sweep.validity as validity
    from vinedesign.sweep.evaluate import evaluate_chunk

    monkeypatch.setitem(validity.VECTORISED_RULES, "rollers_span_tube", lambda g: np.asarray(True))
    grid = make_grid(["tube.flat_width_mm=100:140:1"])
    masks = validity.RuleMasks(grid, reference.as_dict())
    with pytest.raises(RuntimeError, match="rollers_span_tube"):
        evaluate_chunk(grid, reference, masks, 0, grid.size, rng=np.random.default_rng(0))
