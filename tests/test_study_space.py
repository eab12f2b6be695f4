"""Study 6 (turns in 3D) runs at its small size and its values agree with the 3D planner."""

from __future__ import annotations

import csv
import importlib.util

import numpy as np
import pytest
from conftest import ROOT

from vinedesign.plan.geometry import PlanInfeasible
from vinedesign.device import derive, load_design
from vinedesign.plan3d import Pose3D, Problem3D, device_from_design
from vinedesign.plan3d.freespace import plan_free_space3d

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _rows(path):
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def study_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("06")
    spec = importlib.util.spec_from_file_location("s06", ROOT / "studies" / "06_space.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.__doc__.startswith("Study ")
    assert module.main(["--out", str(out), "--small"]) == 0
    return out


def test_workspace_grows_with_wrinkles_and_four_tapes_reach_more(study_out):
    rows = _rows(study_out / "workspace.csv")
    share = {(r["device"], int(r["max_wrinkles"])): float(r["share_reached"]) for r in rows}
    for dev in ("two-tape", "four-tape"):
        s = [share[(dev, k)] for k in range(4)]
        assert s == sorted(s) and s[-1] > s[0]
        # one wrinkle reaches only a surface (two headings span a plane): no grid volume beyond straight ahead
        assert share[(dev, 1)] == share[(dev, 0)]
    assert share[("four-tape", 3)] > share[("two-tape", 3)]
    # the built four-tape device: its bottom station stands dy upstream, the two-tape one has none
    dy = {r["device"]: float(r["bottom_station_offset_mm"]) for r in rows}
    assert dy["two-tape"] == 0.0 and dy["four-tape"] == pytest.approx(142.928, abs=1e-3)
    assert (study_out / "workspace.png").read_bytes().startswith(PNG_MAGIC)


def test_goal_rows_agree_with_the_free_space_planner(study_out, reference_path):
    rows = _rows(study_out / "wrinkles_needed.csv")
    devices = {"two-tape": device_from_design(derive(load_design(reference_path, {"tape.layers": "top"}))),
               "four-tape": device_from_design(derive(load_design(reference_path, {"tape.layers": "both"})))}
    checked = 0
    reached = [r for r in rows if r["two-tape_wrinkles"] or r["four-tape_wrinkles"]]
    for r in reached[::2]:
        goal = (float(r["x_mm"]), float(r["y_mm"]), float(r["z_mm"]))
        for name, dev in devices.items():
            if not r[f"{name}_wrinkles"]:
                continue
            k = int(r[f"{name}_wrinkles"])
            path = plan_free_space3d(Problem3D(Pose3D(0, 0, 0, 0, 0), goal, dev, max_turns=k), self_clear=False)
            assert path.length_mm <= 1200.0 + 1e-6 and path.length_mm == pytest.approx(float(r[f"{name}_length_mm"]), abs=1e-3)
            if k > 0:   # one wrinkle fewer cannot do it within the tube length
                try:
                    shorter = plan_free_space3d(Problem3D(Pose3D(0, 0, 0, 0, 0), goal, dev, max_turns=k - 1),
                                                self_clear=False).length_mm
                except PlanInfeasible:
                    shorter = np.inf
                assert shorter > 1200.0
            checked += 1
    assert checked >= 6
    # the two top tapes only bend the tube upward: nothing below the start's level is reached
    two = [r for r in rows if r["two-tape_wrinkles"]]
    assert min(float(r["z_mm"]) for r in two) >= 0.0
    assert min(float(r["z_mm"]) for r in rows if r["four-tape_wrinkles"]) < 0.0
