"""``vinedesign optimise`` (issue 23): its pieces exactly, and (slow) the optimum proved independently."""

from __future__ import annotations

import csv
import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
import trimesh

from tests.conftest import cli_json
from vinedesign.cli import main
from vinedesign.errors import DesignError, InputError
from vinedesign.optimise.evaluate import evaluate, rule_mask
from vinedesign.optimise.search import pareto, parse_bound


def test_parse_bound_refuses_bad_ranges(reference):
    b = parse_bound("frame.wall_mm=1.5:3", reference)
    assert (b.key, b.lo, b.hi, b.integer) == ("frame.wall_mm", 1.5, 3.0, False)
    assert parse_bound("print.perimeters=2:4", reference).integer
    for text, words in [("frame.wall_mm", "KEY=LO:HI"), ("frame.wal_mm=1:2", "not a design key"),
                        ("frame.wall_mm=3:1", "LO < HI"), ("frame.wall_mm=a:2", "numbers"),
                        ("print.infill_pct=0:150", "within"), ("servo.model=1:2", "text key")]:
        with pytest.raises(InputError, match=words):
            parse_bound(text, reference)


def test_pareto_keeps_only_non_dominated_points():
    pts = [(10.0, 1.0), (12.0, 3.0), (11.0, 0.5), (15.0, 3.0), (9.0, 0.2)]
    # least mass, most margin: (15, 3) is dominated by (12, 3); (11, 0.5) by (10, 1)
    assert pareto(pts, maximise_second=True) == [4, 0, 1]
    assert pareto(pts, maximise_second=False) == [4]


def test_rule_mask_agrees_with_the_loader(reference):
    """The vectorised screen and the loader give the same verdict on each design of a small population."""
    cols = {"rollers.core_diameter_mm": np.array([30.0, 24.0, 31.9, 33.0]),
            "rollers.rubber_thickness_mm": np.array([4.0, 4.0, 3.0, 2.0])}
    ok, names = rule_mask(reference, cols)
    for i in range(4):
        try:
            reference.with_values({k: float(v[i]) for k, v in cols.items()})
            loads = True
        except DesignError:
            loads = False
        assert ok[i] == loads, (i, names[i])
    assert not ok[1] and names[1]


def test_evaluate_stops_at_the_first_broken_constraint(reference):
    v = evaluate(reference, {"rollers.core_diameter_mm": 24.0}, 22.0, 0.5)
    assert (v.feasible, v.stage) == (False, "rules") and "rollers" in v.reason
    # a rotation varied by hand gives its own turn: 10 deg is far from 22
    v = evaluate(reference, {"wrinkle_inducer.rotation_deg": 10.0}, 22.0, 0.5)
    assert (v.feasible, v.stage) == (False, "turn")
    # a motor too weak for the nip fails the torque check
    v = evaluate(reference, {"roller_motor.stall_torque_n_mm": 150.0}, 22.0, 0.5)
    assert (v.feasible, v.stage) == (False, "checks") and "torque" in v.reason


def test_optimise_refuses_bad_options():
    for args, words in [(["--target-planar-turn-deg", "x"], "not a number"),
                        (["--target-planar-turn-deg", "22", "--vary", "frame.wall_mm=2:2"], "LO < HI"),
                        (["--target-planar-turn-deg", "22", "--popsize", "1"], "outside"),
                        (["--target-planar-turn-deg", "22", "--vary", "frame.wall_mm=2:3", "--vary",
                          "frame.wall_mm=2:3"], "twice"),
                        (["--target-planar-turn-deg", "80", "--vary", "frame.wall_mm=2:3"], "not feasible")]:
        assert main(["optimise", *args, "--json"]) == 2, (args, words)


# -- the proof: the optimum, measured without the optimiser's code -------------------------------------------
STEEL, SILICONE = 7.85, 1.10
SERVO_G, MOTOR_G, BEARING_G = 9.0, 10.5, 1.9  # catalogue.toml's SG90, N20 with encoder, 685ZZ


def _independent_mass_g(build_dir: Path, perimeters: int, infill: float) -> float:
    """Mass on the robot from the written STLs' volumes and areas and the BOM, with its own arithmetic."""
    manifest = json.loads((build_dir / "manifest.json").read_text())
    design = manifest["design"]
    nozzle = design["printer"]["nozzle_diameter_mm"]
    rho = {"PLA": 1.24, "PETG": 1.27, "ABS": 1.04, "ASA": 1.07}[design["printer"]["filament"]]
    t = perimeters * 1.125 * nozzle
    total = 0.0
    for f in manifest["files"]:
        if f["part"] in ("sleeve_mould_cup", "sleeve_mould_lid"):
            continue  # tooling
        mesh = trimesh.load(build_dir / f["file"], file_type="stl")
        V, A = float(mesh.volume), float(mesh.area)
        if f["part"] == "rubber_sleeve":
            total += f["quantity"] * V * SILICONE / 1000
            continue
        shell = min(V, A * t)
        total += f["quantity"] * (shell + infill * (V - shell)) * rho / 1000
    with open(build_dir / "bom.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    d_f = design["frame"]["fastener_diameter_mm"]
    head = design["frame"]["fastener_head_diameter_mm"]
    for r in rows:
        q, item, spec = int(r["quantity"]), r["item"], r["specification"]
        if item.startswith("servo "):
            total += q * SERVO_G
        elif item.startswith("gear motor"):
            total += q * MOTOR_G
        elif item.startswith("steel shaft") or item.startswith("steel pin"):
            dia = float(item.split()[2])
            length = float(spec.split("cut to ")[1].split(" mm")[0])
            total += q * STEEL * math.pi / 4 * dia ** 2 * length / 1000
        elif "ball bearing" in item:
            total += q * BEARING_G
        elif "socket head screw" in item or "self-tapping" in item:
            if "your mount" in spec:
                continue  # fixes the device to its mount: not on the robot
            d = float(item.split()[0][1:])
            length = float(item.split(" x ")[1].split()[0])
            D = head if d == d_f else 2 * d
            total += q * STEEL * math.pi / 4 * (d * d * length + D * D * d) / 1000
        elif "hex nut" in item:
            s = float(item.split(", ")[1].split(" mm")[0])
            total += q * STEEL * (math.sqrt(3) / 2 * s * s - math.pi / 4 * d_f ** 2) * 0.8 * d_f / 1000
    return total


@pytest.mark.slow
def test_the_optimum_loads_builds_checks_turns_and_is_lighter(tmp_path, reference_path):
    out = tmp_path / "opt"
    rec = cli_json(["optimise", str(reference_path), "--target-planar-turn-deg", "22", "--tolerance-deg", "0.5",
                    "--vary", "print.perimeters=2:3", "--vary", "frame.wall_mm=2.5:3", "--popsize", "2",
                    "--maxiter", "1", "--out", str(out), "--json"])
    assert rec["optimum_mass_g"] < rec["reference_mass_g"]
    best = out / "optimised.toml"
    tomllib.loads(best.read_text())  # a valid TOML file with its comments
    pred = cli_json(["predict", str(best), "--json"])
    assert abs(pred["planar_turn_angle_deg"] - 22.0) <= 0.5
    assert all(c["status"] == "pass" for c in pred["checks"].values())
    assert main(["check", str(best), "--json"]) == 0  # no collision in any state
    ref_dir, opt_dir = tmp_path / "ref", tmp_path / "best"
    cli_json(["build", str(reference_path), "--out", str(ref_dir), "--json"])
    cli_json(["build", str(best), "--out", str(opt_dir), "--json"])
    m_ref = _independent_mass_g(ref_dir, 3, 0.20)
    o = rec["optimum"]
    m_opt = _independent_mass_g(opt_dir, o.get("print.perimeters", 3), o.get("print.infill_pct", 20.0) / 100)
    assert m_ref == pytest.approx(rec["reference_mass_g"], rel=0.02)
    assert m_opt == pytest.approx(rec["optimum_mass_g"], rel=0.02)
    saving = 100 * (1 - m_opt / m_ref)
    assert saving == pytest.approx(rec["saving_pct"], abs=0.5)
    files = sorted(p.name for p in out.iterdir())
    assert files == ["evaluations.csv", "optimise.json", "optimised.toml", "pareto.csv", "pareto.png"]
    assert rec["binding"] and {b["key"] for b in rec["binding"]} == {"print.perimeters", "frame.wall_mm"}
