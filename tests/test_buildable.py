"""Accepted means buildable (issue 20): what ``build`` refused after ``check`` passed is a design rule.

The adversary's designs -- a frame too wide for the bed, a roller taller than the build volume, a
bed narrower than a part, a frame piece longer than the bed less the plates' border, cheeks too
thin for the frame joint's nut trap, a growth speed above the motor's no-load feed -- are refused
by ``check --set ...`` (exit 2, the key, its value, the rule and what is valid), and the sweep's
vectorised rules give the same verdict. A property test samples designs across the schema's
ranges (benchmarks/bench_buildable.py) and builds every design the rules accept.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from vinedesign.cli import main
from vinedesign.device import derive_arrays, load_design
from vinedesign.device.rules import rule_failures
from vinedesign.errors import DesignError

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("bench_buildable", ROOT / "benchmarks" / "bench_buildable.py")
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)

#: (--set, the key named, words of the rule, words of what is valid)
ADVERSARY = [
    ("rollers.shoulder_width_mm=40.2", "printer.bed_x_mm", "part 'frame_front' is 221.4 x 82.24", "a bed of at least"),
    ("rollers.length_mm=1356", "printer.build_height_mm", "part 'roller_driven' stands 1368 mm tall",
     "printer.build_height_mm >= 1368"),
    ("printer.bed_x_mm=19.75", "printer.bed_x_mm", "does not fit the bed of printer.bed_x_mm x printer.bed_y_mm = "
     "19.75 x 220 mm", "a bed of at least"),
    ("frame.wall_mm=26.36", "printer.bed_x_mm", "part 'frame_front' is 215.72 x 182.72", "a bed of at least 231.72"),
    ("rollers.gear_face_width_mm=69.57", "printer.bed_x_mm", "210.57 x 141.81", "a bed of at least 226.57"),
    ("servo.tab_height_mm=20", "frame.wall_mm", "too thin for the frame joint's M3 nut trap", "frame.wall_mm >= 6.57"),
    ("operation.growth_speed_mm_per_s=500", "operation.growth_speed_mm_per_s",
     "faster than the roller motor's no-load feed 195.302 mm/s", "growth_speed_mm_per_s < 195.302"),
]


@pytest.mark.parametrize("setting,key,rule,valid", ADVERSARY)
def test_check_refuses_what_build_refused(setting, key, rule, valid, capsys):
    assert main(["check", "--set", setting]) == 2
    err = capsys.readouterr().err
    line = next((ln for ln in err.splitlines() if ln.strip().startswith(f"- {key} = ") and rule in ln), None)
    assert line is not None, err
    assert "; valid: " in line and valid in line.split("; valid: ")[1], line
    assert "Traceback" not in err


def test_the_sweep_gives_the_same_verdict_as_the_loader():
    """The rules evaluated on a grid of the adversary's designs (with the reference design as one row)
    break exactly where the loader refuses each design, naming the same keys."""
    base = load_design("parts/two-tape-prototype.toml")
    rows = [dict()] + [dict([s.split("=")]) for s, *_ in ADVERSARY]
    keys = sorted({k for r in rows for k in r})
    arrays = {k: np.array([float(r.get(k, base.value(k))) for r in rows]) for k in keys}
    dev = derive_arrays(arrays, base)
    named = [set() for _ in rows]
    for _, f in rule_failures(dev):
        bad = np.broadcast_to(np.asarray(f.bad), (len(rows),))
        for i in np.flatnonzero(bad):
            named[i].add(f.key)
    for i, r in enumerate(rows):
        try:
            load_design("parts/two-tape-prototype.toml", [f"{k}={v}" for k, v in r.items()])
            scalar = set()
        except DesignError as exc:
            scalar = {p.key for p in exc.problems}
        assert named[i] == scalar, (r, named[i], scalar)
    assert named[0] == set() and all(named[1:])


def test_the_rules_frame_cut_is_the_kernel_layers():
    from vinedesign.device import derive
    from vinedesign.device.rules import frame_split_y_mm
    from vinedesign.sizes.frame_split import frame_joint

    for sets in ([], ["frame.wall_mm=8"], ["tape.layers=both", "tape.angle_deg=45"], ["servo.body_length_mm=30"]):
        try:
            dev = derive(load_design("parts/two-tape-prototype.toml", sets))
        except DesignError:
            continue
        assert float(frame_split_y_mm(dev)) == pytest.approx(frame_joint(dev).split_y_mm, abs=1e-9), sets


def _run(n, seed, check):
    out = {"refused": 0, "builds": 0, "fails": []}
    for raw, changed in bench.sample_designs(n, seed):
        v, why = bench.verdict(raw, check)
        if v == "fails":
            out["fails"].append((changed, why))
        else:
            out[v] += 1
    return out


def test_sampled_designs_that_the_rules_accept_build():
    """A fast sample: 24 designs across the ranges; every accepted one builds and lays out on its plates."""
    r = _run(24, 7, check=False)
    assert r["fails"] == [], r["fails"]
    assert r["builds"] >= 3  # the sample reaches designs that build, not only refusals


@pytest.mark.slow
@pytest.mark.soak  # about half an hour: run with python -m pytest -m soak (benchmarks/bench_buildable.py prints the shares)
def test_500_sampled_designs_that_the_rules_accept_build_and_pass_check():
    r = _run(500, 20, check=True)
    assert r["fails"] == [], r["fails"]
    assert r["builds"] >= 100
