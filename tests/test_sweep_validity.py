"""The sweep's validity: every rule, written once against the device, gives the same verdicts and
the same words on arrays (the sweep) as on one design (the loader)."""

from __future__ import annotations

import numpy as np
from hypothesis import assume, given, settings, strategies as st

from vinedesign.design import parse_design
from vinedesign.device import derive_arrays, design_from_dict
from vinedesign.device.rules import RULES, rule_failures
from vinedesign.errors import DesignError
from vinedesign.sweep import make_grid
from vinedesign.sweep.validity import RuleMasks

#: Keys the rules read, drawn over (and a little past) the ranges where the rules flip.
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


def with_values(raw: dict, values: dict) -> dict:
    """A TOML-shaped copy of ``raw`` with ``{"section.key": value}`` set."""
    out = {s: dict(v) for s, v in raw.items()}
    for key, v in values.items():
        section, name = key.split(".")
        out[section][name] = v
    return out


def loader_problems(raw: dict) -> list[str]:
    """The loader's problems of a design (empty when it loads)."""
    try:
        design_from_dict(raw)
    except DesignError as exc:
        return [str(p) for p in exc.problems]
    return []


@settings(max_examples=300, deadline=None)
@given(st.fixed_dictionaries(DRAWN))
def test_rules_on_arrays_agree_with_the_loader(reference, drawn):
    """Each rule's verdict and message at a row of an array derivation is the loader's for that design."""
    raw = with_values(reference.as_dict(), drawn)
    try:
        parse_design(raw)  # structure and ranges only: the loader runs the rules on in-range designs
    except DesignError:
        assume(False)
    dev = derive_arrays({k: np.asarray([v]) for k, v in drawn.items()}, reference)
    on_arrays = [str(f.problem(0)) for _, f in rule_failures(dev)
                 if bool(np.asarray(f.bad, dtype=bool).reshape(-1)[0])]
    assert on_arrays == loader_problems(raw), drawn


def test_the_sweep_runs_every_rule_of_the_loader_once(reference):
    masks = RuleMasks(make_grid(["tube.flat_width_mm=100,105"]), reference)
    names = [r.__name__ for r in RULES]
    assert masks.rules == names and len(set(names)) == len(names)


def test_masks_agree_with_the_loader_on_a_dense_grid(reference):
    from vinedesign.sweep.evaluate import evaluate_chunk

    grid = make_grid(["wrinkle_inducer.rotation_deg=2:88:6", "wrinkle_inducer.support_arm_length_mm=20:300:20",
                      "tube.flat_width_mm=60,105,140"])
    masks = RuleMasks(grid, reference)
    out = evaluate_chunk(grid, reference, masks, 0, grid.size)
    for i in range(grid.size):
        expected = not loader_problems(with_values(reference.as_dict(), grid.row_values(i)))
        assert bool(out["valid"][i]) == expected, grid.row_values(i)
    assert 0 < out["valid"].sum() < grid.size
