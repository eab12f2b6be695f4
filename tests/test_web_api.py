"""The design page's HTTP API (vinedesign/web/app.py), without a browser: bad requests get a
clear error and change nothing on disk; the answers are the project's own (prediction, check,
plan, TOML, controller files); the part cache rebuilds only what a change touches."""

from __future__ import annotations

import io
import json
import os
import struct
import zipfile

import numpy as np
import pytest

try:
    from starlette.testclient import TestClient
except ImportError:  # pragma: no cover - depends on the machine
    if os.environ.get("CI"):
        raise  # CI installs the dev extra: a missing web dependency is a failure there
    pytest.skip("the web extra is not installed (pip install -e '.[dev]')", allow_module_level=True)

from vinedesign.design import all_keys  # noqa: E402
from vinedesign.device import load_design, predict_design  # noqa: E402
from vinedesign.web import engine  # noqa: E402
from vinedesign.web.app import MAX_BODY_BYTES, create_app  # noqa: E402

ROT = "wrinkle_inducer.rotation_deg"


@pytest.fixture(scope="module")
def project(tmp_path_factory, reference_path):
    """A project folder holding a copy of the reference design (the page may save into it)."""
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


def tree(root):
    return sorted((p.relative_to(root).as_posix(), p.stat().st_mtime_ns) for p in root.rglob("*"))


def test_schema_has_a_control_for_every_key(client, reference):
    body = client.get("/api/schema").json()
    controls = {c["key"]: c for s in body["sections"] for c in s["controls"]}
    assert list(controls) == all_keys()
    rot = controls[ROT]
    assert (rot["unit"], rot["min"], rot["max"], rot["min_open"], rot["range"]) == ("deg", 0.0, 90.0, True,
                                                                                     "a number in (0, 90]")
    assert rot["value"] == reference.wrinkle_inducer.rotation_deg and rot["step"] == pytest.approx(0.1)
    assert controls["rollers.gear_teeth"]["step"] == 1 and controls["tube.material"]["choices"] == ["PVC", "LDPE",
                                                                                                    "TPU", "nylon"]
    assert controls["roller_motor.stall_torque_n_mm"]["unit"] == "N·mm"
    assert controls["operation.growth_speed_mm_per_s"]["unit"] == "mm/s"


def test_evaluate_is_the_prediction_of_the_overridden_design(client, reference):
    r = client.post("/api/evaluate", json={"values": {ROT: 18.5}})
    assert r.status_code == 200
    want = predict_design(reference.with_values({ROT: 18.5}))
    assert r.json()["design_hash"] == want["design_hash"]
    assert r.json()["prediction"]["planar_turn_angle_deg"] == pytest.approx(want["planar_turn_angle_deg"], abs=1e-12)


@pytest.mark.parametrize("body, status, words", [
    (b"{not json", 400, ["not JSON"]),
    (b"[1, 2]", 400, ["JSON list", "valid: a JSON object"]),
    (json.dumps({"values": [1, 2]}).encode(), 400, ["values", "must be an object"]),
    (json.dumps({"values": {ROT: "fifteen"}}).encode(), 422, [ROT, "'fifteen'", "must be a number, not a string",
                                                              "valid: a number in (0, 90]"]),
    (json.dumps({"values": {ROT: 200}}).encode(), 422, [ROT, "200", "out of range", "(0, 90]"]),
    (json.dumps({"values": {"wrinkle_inducer.rotation": 15}}).encode(), 422,
     ["unknown key in [wrinkle_inducer]", "did you mean 'rotation_deg'"]),
    (json.dumps({"values": {"gears.teeth": 20}}).encode(), 422, ["unknown section 'gears'"]),
    (json.dumps({"values": {ROT: [15]}}).encode(), 422, ["must be a number, not a list"]),
    (b'{"values": {"wrinkle_inducer.rotation_deg": 1e999}}', 422, ["must be finite"]),
])
def test_bad_values_get_the_loaders_message(client, project, body, status, words):
    before = tree(project)
    r = client.post("/api/evaluate", content=body, headers={"Content-Type": "application/json"})
    assert r.status_code == status
    err = r.json()["error"]
    for w in words:
        assert w in err
    assert tree(project) == before


def test_huge_payloads_are_refused_before_reading(client, project):
    before = tree(project)
    big = b'{"values": {"a.b": "' + b"x" * (MAX_BODY_BYTES + 10) + b'"}}'
    r = client.post("/api/evaluate", content=big, headers={"Content-Type": "application/json"})
    assert r.status_code == 413 and f"at most {MAX_BODY_BYTES} bytes" in r.json()["error"]

    def chunks():  # no Content-Length: the limit is counted while reading
        for _ in range(MAX_BODY_BYTES // 65536 + 2):
            yield b" " * 65536

    r = client.post("/api/evaluate", content=chunks(), headers={"Content-Type": "application/json"})
    assert r.status_code == 413
    r = client.post("/api/evaluate", json={"values": {f"tube.k{i}": 1 for i in range(600)}})
    assert r.status_code == 413 and "at most 500" in r.json()["error"]
    assert tree(project) == before


@pytest.mark.parametrize("path, status, words", [
    ("../outside.toml", 400, ["outside the project folder"]),
    ("/tmp/outside.toml", 400, ["outside the project folder"]),
    ("parts/../../outside.toml", 400, ["outside the project folder"]),
    ("parts/design.txt", 400, ["must end in .toml"]),
    ("nofolder/design.toml", 400, ["does not exist"]),
    ("parts/two-tape-prototype.toml", 409, ["the file exists", "overwrite"]),
    ("", 400, ["valid: a file name ending in .toml"]),
])
def test_save_refuses_paths_outside_the_project(client, project, path, status, words):
    before = tree(project)
    r = client.post("/api/save", json={"values": {ROT: 16.0}, "path": path})
    assert r.status_code == status, r.text
    for w in words:
        assert w in r.json()["error"]
    assert tree(project) == before
    assert not (project.parent / "outside.toml").exists()


def test_save_writes_only_a_valid_design(client, project):
    before = tree(project)
    r = client.post("/api/save", json={"values": {ROT: 300}, "path": "parts/mine.toml"})
    assert r.status_code == 422 and "out of range" in r.json()["error"]
    assert tree(project) == before
    r = client.post("/api/save", json={"values": {ROT: 16.5}, "path": "parts/mine.toml"})
    assert r.status_code == 200
    saved = load_design(project / "parts" / "mine.toml")
    assert saved.hash == r.json()["design_hash"] and saved.wrinkle_inducer.rotation_deg == 16.5
    assert "# [paper]" in (project / "parts" / "mine.toml").read_text()  # the file's comments are kept
    (project / "parts" / "mine.toml").unlink()


def test_toml_download_keeps_comments_and_loads_back(client, reference, reference_path, tmp_path):
    values = {ROT: 17.25, "tube.pressure_kpa": 3, "tube.material": "LDPE"}
    r = client.post("/api/download/design.toml", json={"values": values})
    assert r.status_code == 200 and "attachment" in r.headers["content-disposition"]
    (tmp_path / "d.toml").write_bytes(r.content)
    assert load_design(tmp_path / "d.toml").hash == reference.with_values(values).hash
    text = r.text
    original = reference_path.read_text()
    comment_lines = [line for line in original.splitlines() if line.startswith("#")]
    assert all(line in text for line in comment_lines)
    assert 'rotation_deg = 17.25            # [paper] "a 15-degree rotation' in text
    # an unchanged design gives back the file byte for byte
    assert client.post("/api/download/design.toml", json={}).text == original


def read_scene(data: bytes):
    assert data[:4] == b"VDS1"
    (n,) = struct.unpack("<I", data[4:8])
    header = json.loads(data[8:8 + n])
    blob = data[8 + n:]
    meshes = {}
    for m in header["meshes"]:
        v = np.frombuffer(blob, np.float32, m["vertices"] * 3, m["offset"]).reshape(-1, 3)
        f = np.frombuffer(blob, np.uint32, m["triangles"] * 3, m["offset"] + v.nbytes).reshape(-1, 3)
        meshes[m["id"]] = (v, f)
    return header, meshes


def test_scene_is_the_assembly_with_its_placements(client, reference):
    from vinedesign.assembly import STATES, assemble

    header, meshes = read_scene(client.post("/api/scene", json={}).content)
    asm = assemble(reference)
    assert [i["name"] for i in header["instances"]] == [i.name for i in asm.instances]
    by_name = {i["name"]: i for i in header["instances"]}
    for inst in asm.instances:
        got = by_name[inst.name]
        v, f = meshes[got["mesh"]]
        assert f.max() < len(v) and len(f) == inst.solid.triangles
        assert got["volume_mm3"] == pytest.approx(inst.solid.volume, abs=1e-3)
        for st in STATES:
            m = np.array(got["placements"][st.name]).reshape(4, 4).T  # column-major, as three.js reads it
            assert np.allclose(m, inst.placement(st), atol=1e-6)
    # meshes the page already has are not sent again
    again, sent = read_scene(client.post("/api/scene", json={"have": list(meshes)}).content)
    assert sent == {} and again["instances"] == header["instances"]


def test_part_cache_rebuilds_only_the_parts_a_change_reads(reference):
    from vinedesign.build import build_part
    from vinedesign.parts import PARTS

    cache = engine.PartCache()
    first, built = cache.build(reference)
    assert built == [p.name for p in PARTS]
    assert cache.build(reference.with_values({ROT: 20.0}))[1] == []  # the rotation only poses the arms
    changed = reference.with_values({"wrinkle_inducer.support_arm_length_mm": 72.0})
    got, built = cache.build(changed)
    assert built == ["support_arm"]
    spec = next(p for p in PARTS if p.name == "support_arm")
    fresh = build_part(spec, changed)
    assert got["support_arm"].mesh.volume == pytest.approx(fresh.mesh.volume, rel=1e-12)
    assert got["support_arm"].mesh.volume != pytest.approx(first["support_arm"].mesh.volume, rel=1e-6)
    # every part taken from the cache is the part a fresh build of the changed design gives
    for name in ("frame_front", "frame_rear", "roller_driven", "bonding_arm"):
        s = next(p for p in PARTS if p.name == name)
        assert got[name].mesh.volume == pytest.approx(build_part(s, changed).mesh.volume, rel=1e-12)
    assert cache.build(reference)[1] == []  # back to the reference: all from the cache


def test_part_cache_rebuilds_both_frame_pieces_after_a_frame_change(reference):
    """The two frame pieces come from one split of the frame (vinedesign.parts.frame_split): the
    rear piece must record what it reads too, or the cache keeps its first size (it did: a
    four-tape page's check found the stale rear piece 204 cm^3 into the front one)."""
    from vinedesign.build import build_part
    from vinedesign.parts import PARTS

    cache = engine.PartCache()
    cache.build(reference)
    four = reference.with_values({"tape.layers": "both"})
    got, built = cache.build(four)
    assert {"frame_front", "frame_rear"} <= set(built)
    assert got["frame_rear"].inputs == got["frame_front"].inputs != ()
    spec = next(p for p in PARTS if p.name == "frame_rear")
    assert got["frame_rear"].mesh.volume == pytest.approx(build_part(spec, four).mesh.volume, rel=1e-12)


def test_check_is_the_check_commands(client, reference):
    from vinedesign.assembly import check_assembly

    got = client.post("/api/check", json={}).json()
    want = check_assembly(reference).as_dict()
    assert got["ok"] == want["ok"] and got["min_gap_mm"] == pytest.approx(want["min_gap_mm"])
    assert [s["smallest_gaps"] for s in got["states"]] == [s["smallest_gaps"] for s in want["states"]]


def test_four_tapes_offer_both_cycles_with_their_check(client, reference):
    """With tape.layers = "both" the scene is posed in every state ``check`` poses (the bottom
    station's cycle after the top one's), its quantities are the four-tape device's, and the
    check answers collisions and gaps for each of those states; two tapes keep the seven."""
    from vinedesign.assembly import STATES, assemble, check_assembly
    from vinedesign.device.layout import LOWER_STATES

    four = reference.with_values({"tape.layers": "both"})
    header, _ = read_scene(client.post("/api/scene", json={"values": {"tape.layers": "both"}}).content)
    names = [s.name for s in STATES + LOWER_STATES]
    assert [s["name"] for s in header["states"]] == names
    assert {s["station"] for s in header["states"][len(STATES):]} == {"bottom"}
    asm = assemble(four)
    by_name = {i["name"]: i for i in header["instances"]}
    assert sorted(by_name) == sorted(i.name for i in asm.instances)
    for inst in asm.instances:
        assert list(by_name[inst.name]["placements"]) == names
        for st in (LOWER_STATES[0], LOWER_STATES[-2]):  # a lower compensation arm pressed; the lower arms raised
            m = np.array(by_name[inst.name]["placements"][st.name]).reshape(4, 4).T
            assert np.allclose(m, inst.placement(st), atol=1e-6), (inst.name, st.name)
    assert by_name["support_arm_lower_left"]["quantity"] == by_name["support_arm_left"]["quantity"] == 4
    assert by_name["frame_front"]["quantity"] == 1
    got = client.post("/api/check", json={"values": {"tape.layers": "both"}}).json()
    want = check_assembly(four, asm).as_dict()
    assert got["design_hash"] == header["design_hash"] == four.hash
    assert [s["state"] for s in got["states"]] == names
    assert [(s["collisions"], s["smallest_gaps"]) for s in got["states"]] == \
        [(s["collisions"], s["smallest_gaps"]) for s in want["states"]]
    # two tapes: the seven states, in the scene, the schema and the check
    two, _ = read_scene(client.post("/api/scene", json={}).content)
    assert [s["name"] for s in two["states"]] == [s["name"] for s in client.get("/api/schema").json()["states"]] \
        == [s.name for s in STATES]
    assert {i["name"]: i["quantity"] for i in two["instances"]}["support_arm_left"] == 2


def test_inverse_proposes_the_rotation(client, reference):
    from vinedesign.model import inverse_design

    r = client.post("/api/inverse", json={"values": {}, "target_planar_turn_deg": 25})
    assert r.json()["value"] == pytest.approx(inverse_design(reference, 25.0)["value"])
    r = client.post("/api/inverse", json={"target_planar_turn_deg": 80})
    assert r.status_code == 422 and "out of reach" in r.json()["error"]
    r = client.post("/api/inverse", json={"target_planar_turn_deg": "x"})
    assert r.status_code == 400 and "finite number" in r.json()["error"]


@pytest.mark.parametrize("body, status, words", [
    ({"map": "../../../etc/passwd", "start": [300, 300, 0], "goal": [3000, 1700]}, 422, ["not a shipped map", "clutter5"]),
    ({"map": "clutter5", "start": [300, 300], "goal": [3000, 1700]}, 400, ["start", "3 finite numbers"]),
    ({"map": "clutter5", "start": [300, 300, 0], "goal": ["a", 1]}, 400, ["goal", "2 or 3 finite numbers"]),
    ({"map": {"type": "Polygon"}, "start": [300, 300, 0], "goal": [3000, 1700]}, 422, ["FeatureCollection"]),
    ({"map": "clutter5", "start": [-50, 300, 0], "goal": [3000, 1700]}, 422, ["start", "inside the workspace bounds"]),
])
def test_bad_plan_requests(client, body, status, words):
    r = client.post("/api/plan", json=body)
    assert r.status_code == status, r.text
    for w in words:
        assert w in r.json()["error"]


def test_controller_files_carry_the_plan(client, reference):
    req = {"map": "clutter5", "start": [300, 400, 10], "goal": [3700, 1600]}
    plan = client.post("/api/plan", json=req).json()
    z = zipfile.ZipFile(io.BytesIO(client.post("/api/download/controller.zip", json=req).content))
    assert sorted(z.namelist()) == ["controller.json", "program.json"]
    program = json.loads(z.read("program.json"))
    assert program["steps"] == plan["steps"] and program["turns"] == plan["turns"]
    assert json.loads(z.read("controller.json"))["provenance"]["design_hash"] == reference.hash


def test_unknown_routes_and_methods(client):
    r = client.get("/api/nothing")
    assert r.status_code == 404 and "no such page" in r.json()["error"]
    assert client.get("/api/evaluate").status_code == 405
    assert client.get("/static/../../pyproject.toml").status_code == 404


def test_uploaded_map_is_validated_and_planned_on(client):
    square = [[[1000, 400], [1400, 400], [1400, 800], [1000, 800], [1000, 400]]]
    geo = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"role": "bounds"},
         "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [3000, 0], [3000, 1500], [0, 1500], [0, 0]]]}},
        {"type": "Feature", "properties": {}, "geometry": {"type": "Polygon", "coordinates": square}}]}
    r = client.post("/api/map", json={"map": geo})
    assert r.status_code == 200 and len(r.json()["features"]) == 2
    plan = client.post("/api/plan", json={"map": geo, "start": [200, 600, 0], "goal": [2600, 600]}).json()
    assert plan["turns"] >= 2 and plan["min_clearance_mm"] >= 0  # it goes round the square
    bad = {"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {"role": "wall"},
                                                       "geometry": {"type": "Polygon", "coordinates": square}}]}
    r = client.post("/api/map", json={"map": bad})
    assert r.status_code == 422 and "unknown role" in r.json()["error"] and "obstacle" in r.json()["error"]


@pytest.mark.parametrize("argv, words", [
    (["serve", "no-such-design.toml"], ["the design file does not exist"]),
    (["serve", "--port", "70000"], ["--port = 70000", "0 (any free port) to 65535"]),
    (["serve", "--set", "tube.pressure_kpa=3"], ["--set"]),
])
def test_serve_refuses_bad_arguments(argv, words, capsys):
    from vinedesign.cli import main

    assert main(argv) == 2
    err = capsys.readouterr().err
    for w in words:
        assert w in err
    assert "Traceback" not in err


def test_the_check_worker_sends_errors_back_as_words(reference):
    # the project's errors do not all pickle (GeometryError needs its part, step and reason), so
    # the worker process returns the message rather than the exception
    values = reference.as_dict()
    values["wrinkle_inducer"]["rotation_deg"] = -1.0
    out = engine.check_values(values)
    assert list(out) == ["error"] and "wrinkle_inducer.rotation_deg = -1.0: out of range" in out["error"]
