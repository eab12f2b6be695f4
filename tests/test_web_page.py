"""Issue 25 on the design page's server, without a browser: a refused value's problems on the
control the user changed (with the rule's other keys), the inverse box's reach inside what the
loader accepts, presets served and partial designs saved."""

from __future__ import annotations

import os

import pytest

try:
    from starlette.testclient import TestClient
except ImportError:  # pragma: no cover - depends on the machine
    if os.environ.get("CI"):
        raise
    pytest.skip("the web extra is not installed (pip install -e '.[dev]')", allow_module_level=True)

from vinedesign.design import PACKAGED_REFERENCE_DESIGN  # noqa: E402
from vinedesign.errors import DesignError  # noqa: E402
from vinedesign.web.app import create_app  # noqa: E402
from vinedesign.web.blame import keys_named  # noqa: E402

ROT = "wrinkle_inducer.rotation_deg"
CORE = "rollers.core_diameter_mm"


@pytest.fixture(scope="module")
def project(tmp_path_factory, reference_path):
    root = tmp_path_factory.mktemp("project")
    (root / "parts").mkdir()
    (root / "parts" / "two-tape-prototype.toml").write_text(reference_path.read_text())
    return root


@pytest.fixture(scope="module")
def client(project):
    app = create_app(project / "parts" / "two-tape-prototype.toml", project)
    # the page's own requests: addressed to the loopback name, carrying the session token
    with TestClient(app, base_url="http://127.0.0.1:8000", headers={"X-Vinedesign-Token": app.state.door.token}) as c:
        yield c
    app.state.server.close()


def test_a_refused_change_is_shown_on_the_changed_control(client, reference):
    # the loader reports the shoulder and nip rules on rubber_thickness_mm; the user changed the core
    with pytest.raises(DesignError) as exc:
        reference.with_values({CORE: 34.0})
    loader_keys = {p.key for p in exc.value.problems}
    assert CORE not in loader_keys  # what made the page show it on the wrong control
    r = client.post("/api/evaluate", json={"values": {CORE: 34}, "changed": CORE, "previous": 30})
    assert r.status_code == 422
    problems = r.json()["problems"]
    assert len(problems) == len(exc.value.problems)
    for p in problems:
        assert p["control"] == CORE
        assert p["key"] in p["keys"] and CORE not in p["keys"]  # the rule's other keys, the loader's first
    shoulders = next(p for p in problems if "shoulders" in p["rule"])
    assert {"rollers.rubber_thickness_mm", "rollers.centre_distance_mm"} <= set(shoulders["keys"])


def test_a_problem_the_change_did_not_cause_stays_on_its_key(client):
    # rotation 200 is out of range on its own; the user then changed the core (a valid value)
    r = client.post("/api/evaluate", json={"values": {ROT: 200, CORE: 31}, "changed": CORE, "previous": 30})
    assert r.status_code == 422
    (p,) = r.json()["problems"]
    assert p["key"] == ROT and p["control"] == ROT
    # without a changed key (an old page, or a reset) each stays on the loader's key
    r = client.post("/api/evaluate", json={"values": {CORE: 34}})
    assert all(p["control"] == p["key"] for p in r.json()["problems"])
    r = client.post("/api/evaluate", json={"values": {CORE: 34}, "changed": ["not", "a", "key"]})
    assert r.status_code == 422 and all(p["control"] == p["key"] for p in r.json()["problems"])


def test_keys_named_reads_dotted_and_bare_keys():
    p = {"key": "rollers.rubber_thickness_mm", "rule": "must be smaller than rollers.centre_distance_mm (37.5 mm)",
         "valid": "core_diameter_mm + rubber_thickness_mm < 37.5; see servo.travel_deg"}
    assert keys_named(p) == ["rollers.rubber_thickness_mm", "rollers.centre_distance_mm", "rollers.core_diameter_mm",
                             "servo.travel_deg"]


def test_the_inverse_reach_is_what_the_loader_accepts(client, reference):
    body = client.post("/api/inverse", json={"values": {}, "target_planar_turn_deg": 25}).json()
    lo_rot, hi_rot = body["reach_rotation_deg"]
    lo, hi = body["reach_planar_turn_deg"]
    m_lo, m_hi = body["model_reach_planar_turn_deg"]
    assert m_lo <= lo < 25 < hi < m_hi  # narrower than the fold model's reach (0.12 to 63.64 deg)
    # both ends are accepted, and a little beyond each is refused (the reach excludes what the rules refuse)
    span = hi_rot - lo_rot
    for end, beyond in ((lo_rot, lo_rot - 0.01 * span), (hi_rot, hi_rot + 0.01 * span)):
        reference.with_values({ROT: end})
        with pytest.raises(DesignError):
            reference.with_values({ROT: beyond})
    # the ends' turns are the prediction's for those rotations
    pred = client.post("/api/evaluate", json={"values": {ROT: hi_rot}}).json()["prediction"]
    assert pred["planar_turn_angle_deg"] == pytest.approx(hi, rel=1e-9)
    # a target past the checked reach is refused, as the box's reach says
    r = client.post("/api/inverse", json={"values": {}, "target_planar_turn_deg": (hi + m_hi) / 2})
    assert r.status_code == 422 and f"{lo:.2f} to {hi:.2f} deg" in r.json()["error"]


def _synthetic_run(path):
    """A run log written by the loop's own RunLog (SYNTHETIC records: a plan, a replan, two tips)."""
    from vinedesign.loop.grow import RunLog

    log = RunLog(path)
    log("start", design_hash="SYNTHETIC", start={"x_mm": 0, "y_mm": 0, "heading_deg": 0},
        goal={"x_mm": 1000, "y_mm": 200, "heading_deg": None, "tolerance_mm": 50})
    log("frame", t=0)  # left in the file, not sent to the page
    log("plan", source="first", centreline=[[0, 0], [500, 0], [1000, 200]])
    log("measure", x_mm=480.0, y_mm=5.0, heading_deg=1.0, source="camera")
    return log


def test_a_live_run_is_read_line_by_line(client, project):
    log = _synthetic_run(project / "run.jsonl")
    first = client.get("/api/live", params={"path": "run.jsonl"}).json()
    assert [r["kind"] for r in first["records"]] == ["start", "plan", "measure"]
    assert first["offset"] == first["size"] == (project / "run.jsonl").stat().st_size
    log("plan", source="replan", centreline=[[480, 5], [1000, 200]])
    with open(project / "run.jsonl", "a") as f:
        f.write('{"kind": "measure", "x_m')  # a line being written: not read yet
    second = client.get("/api/live", params={"path": "run.jsonl", "offset": first["offset"]}).json()
    assert [r["source"] for r in second["records"]] == ["replan"]
    assert second["offset"] < second["size"]
    with open(project / "run.jsonl", "a") as f:
        f.write('m": 700.0, "y_mm": 80.0, "source": "camera"}\n')
    third = client.get("/api/live", params={"path": "run.jsonl", "offset": second["offset"]}).json()
    assert third["records"] == [{"kind": "measure", "x_mm": 700.0, "y_mm": 80.0, "source": "camera"}]
    log.close()
    for params, words in [({"path": "../outside.jsonl"}, "outside the project folder"),
                          ({"path": "run.toml"}, ".jsonl"), ({"path": "none.jsonl"}, "no such file"),
                          ({"path": "run.jsonl", "offset": "x"}, "whole number"),
                          ({"path": "run.jsonl", "offset": 10**9}, "past the end")]:
        r = client.get("/api/live", params=params)
        assert r.status_code in (400, 422) and words in r.json()["error"], (params, r.json())


def test_plan3d_on_the_page_is_the_plan3d_commands(client, capsys, tmp_path):
    import base64
    import json

    import trimesh

    from vinedesign.cli import main

    body = client.post("/api/plan3d", json={"values": {}}).json()  # the page's example
    capsys.readouterr()
    assert main(["plan3d", str(PACKAGED_REFERENCE_DESIGN), "--start=0,0,0,0,0", "--goal=1500,300,300",
                 "--box", "600,100,-50,800,500,250", "--json"]) == 0
    want = json.loads(capsys.readouterr().out)
    assert body["centreline"] == want["centreline"] and body["steps"] == want["steps"]
    assert body["obstacles"] == [{"kind": "box", "lo": [600.0, 100.0, -50.0], "hi": [800.0, 500.0, 250.0]}]
    # an uploaded mesh: the same box as an STL gives the same plan
    stl = tmp_path / "box.stl"
    trimesh.creation.box(bounds=[[600, 100, -50], [800, 500, 250]]).export(stl)
    mesh = {"type": "stl", "base64": base64.b64encode(stl.read_bytes()).decode()}
    r = client.post("/api/plan3d", json={"values": {}, "boxes": [], "mesh": mesh}).json()
    assert r["centreline"] == want["centreline"] and r["obstacles"][0]["kind"] == "mesh"
    for bad, words in [({"boxes": [[1, 2, 3]]}, "boxes[0]"), ({"mesh": {"type": "stl", "base64": "%%"}}, "base64"),
                       ({"mesh": {"type": "stl", "base64": base64.b64encode(b"solid x").decode()}}, "mesh"),
                       ({"goal": [1, 2]}, "goal"), ({"goal": [-1000, 0, 0]}, "infeasible")]:
        r = client.post("/api/plan3d", json={"values": {}, **bad})
        assert r.status_code == 422 and words in r.json()["error"], (bad, r.json())
