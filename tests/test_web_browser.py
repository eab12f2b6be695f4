"""The design page in a real browser: Debian's chromium, headless, driven by Playwright.

One ``vinedesign serve`` process and one page serve the whole module (the page is put back to
the file's values between tests). The screenshots in docs/ (docs/web.md) are taken here.

Without chromium or Playwright these tests skip when ``CI`` is unset and fail in CI
(``.ci/install-web.sh`` installs chromium; Playwright is in the dev extra).
"""

from __future__ import annotations

import io
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import zipfile
from pathlib import Path

import pytest

from vinedesign.cli import main as cli
from vinedesign.design import all_keys
from vinedesign.device import derive, load_design
from vinedesign.design.schema import field

#: Real-time boards, emulators, external tools: outside the fast loop (python -m pytest -m "not slow").
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ROT = "wrinkle_inducer.rotation_deg"
CLUTTER5 = ROOT / "vinedesign" / "plan" / "maps" / "clutter5.json"


def _missing(what: str) -> None:
    if os.environ.get("CI"):
        pytest.fail(f"{what} is missing; .ci/install-web.sh and the dev extra install it")
    pytest.skip(f"{what} is not installed (the browser tests need it: bash .ci/install-web.sh)")


try:
    from playwright.sync_api import sync_playwright
except ImportError:  # pragma: no cover - depends on the machine
    sync_playwright = None


class Served:
    """``vinedesign serve --port 0`` as a user runs it, started at once; :meth:`url` waits for
    the address it prints (so that the browser starts while the server warms up)."""

    def __init__(self, root: Path):
        self.root = root
        env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
        self.proc = subprocess.Popen([sys.executable, "-m", "vinedesign", "serve", "--port", "0", "--root", str(root)],
                                     cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self._line: list[str] = []
        self._reader = threading.Thread(target=lambda: self._line.append(self.proc.stdout.readline()), daemon=True)
        self._reader.start()

    def url(self) -> str:
        self._reader.join(60)
        if not self._line or "http://" not in self._line[0]:
            self.proc.kill()
            pytest.fail(f"vinedesign serve printed no address: {self._line} {self.proc.stderr.read()}")
        url = re.search(r"http://\S+/", self._line[0]).group(0)
        assert url.startswith("http://127.0.0.1:")  # loopback only by default
        return url


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """The server, stopped with Ctrl-C (SIGINT) at the end: it must exit 0 with no traceback."""
    served = Served(tmp_path_factory.mktemp("served"))
    yield served
    served.proc.send_signal(signal.SIGINT)
    out, err = served.proc.communicate(timeout=30)
    assert served.proc.returncode == 0, err
    assert "stopped" in err and "Traceback" not in err


@pytest.fixture(scope="module")
def page(server):
    if not os.path.exists(CHROMIUM):
        _missing("Debian's chromium")
    if sync_playwright is None:
        _missing("Playwright (pip install playwright)")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=["--enable-unsafe-swiftshader", "--use-angle=swiftshader"])
        pg = browser.new_page(viewport={"width": 1600, "height": 1000}, accept_downloads=True)
        pg.set_default_timeout(120000)  # software WebGL on a loaded machine: a frame can take seconds
        errors: list[str] = []
        pg.on("pageerror", lambda e: errors.append(str(e)))
        pg.goto(server.url())
        pg.wait_for_function("window.vd && vd.ready && vd.sceneHash && vd.checkHash && vd.plan", timeout=60000)
        pg.errors = errors
        yield pg
        assert not errors, errors
        browser.close()


@pytest.fixture
def fresh(page, reference):
    """The page back at the file's values, with its 3D, check and plan up to date."""
    if page.evaluate("Object.keys(document.querySelectorAll('.ctl.changed, .ctl.invalid')).length"):
        page.click("#reset-all")
    wait_for(page, reference.hash, scene=True)
    page.select_option("#state", "standby")
    return page


def wait_for(page, design_hash: str, scene: bool = False, check: bool = False, plan: bool = False) -> None:
    cond = [f"vd.predictionHash === '{design_hash}'"]
    if scene:
        cond.append(f"vd.sceneHash === '{design_hash}'")
    if check:
        cond.append(f"vd.checkHash === '{design_hash}'")
    if plan:
        cond.append(f"vd.planHash === '{design_hash}' && !document.querySelector('#plan-info').classList.contains('busy')")
    page.wait_for_function(" && ".join(cond))  # the page default (120 s): a loaded machine builds slowly


def set_value(page, key: str, value) -> None:
    page.fill(f'input[data-key="{key}"]', str(value))


def number(page, name: str) -> float:
    return float(page.get_attribute(f"#num-{name}", "data-value"))


def shot(page, name: str, **kw) -> None:
    """A screenshot of the page, checked to be a PNG; written into docs/ (the pictures docs/web.md
    shows) only with VINE_UPDATE_DOC_PICTURES=1, so that a test run leaves the checkout clean."""
    png = page.screenshot(**kw)
    assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 10_000
    if os.environ.get("VINE_UPDATE_DOC_PICTURES") == "1":
        (DOCS / name).write_bytes(png)


def predict_cli(capsys, *sets: str) -> dict:
    capsys.readouterr()
    argv = ["predict", str(ROOT / "parts" / "two-tape-prototype.toml"), "--json"]
    for s in sets:
        argv += ["--set", s]
    assert cli(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_page_loads_with_every_control(fresh, reference):
    page = fresh
    keys = page.eval_on_selector_all(".ctl", "rows => rows.map(r => r.dataset.key)")
    assert keys == all_keys()
    for key in (ROT, "tube.flat_width_mm", "rollers.gear_teeth", "tube.material", "servo.pulse_min_us"):
        row = page.locator(f'.ctl[data-key="{key}"]')
        assert row.locator(".range").inner_text() == field(key).range_text()
        value = row.locator("input[data-key], select").input_value()
        assert value == str(reference.value(key)) or float(value) == reference.value(key)
    assert page.locator(f'.ctl[data-key="{ROT}"] .unit').inner_text() == "deg"
    assert page.locator('.ctl[data-key="servo.pulse_min_us"] .unit').inner_text() == "µs"
    # the 3D shows every instance of the assembly, with a legend and every state to choose from
    from vinedesign.assembly import STATES, assemble
    assert page.locator("#legend div").count() >= 8
    drawn = page.evaluate("(() => { const s = []; for (const i of %s) if (vd.matrixOf(i)) s.push(i); return s; })()"
                          % json.dumps([i.name for i in assemble(reference).instances]))
    assert len(drawn) == len(assemble(reference).instances)
    assert page.eval_on_selector_all("#state option", "o => o.map(x => x.value)") == [s.name for s in STATES]
    assert "PASS" in page.inner_text("#assembly-check")
    shot(page, "web-page.png")


def test_arm_rotation_changes_the_turn_to_predicts(fresh, reference, capsys):
    page = fresh
    before = number(page, "planar_turn_angle_deg")
    set_value(page, ROT, 18.5)
    want = predict_cli(capsys, f"{ROT}=18.5")
    wait_for(page, want["design_hash"], scene=True)
    got = number(page, "planar_turn_angle_deg")
    assert got == pytest.approx(want["planar_turn_angle_deg"], abs=1e-9) and got != pytest.approx(before)
    assert number(page, "fold_length_mm") == pytest.approx(want["fold_length_mm"], abs=1e-9)
    assert page.inner_text("#num-planar_turn_angle_deg") == f"{want['planar_turn_angle_deg']:.2f}"
    assert page.evaluate("vd.sceneBuilt") == []  # the rotation only poses the arms: no part rebuilt


def test_out_of_range_shows_the_rules_message_and_keeps_the_model(fresh, reference):
    page = fresh
    set_value(page, ROT, 16)
    good = reference.with_values({ROT: 16.0})
    wait_for(page, good.hash, scene=True, check=True)
    turn = number(page, "planar_turn_angle_deg")
    set_value(page, ROT, 200)
    page.wait_for_selector(f'.ctl.invalid[data-key="{ROT}"]')
    with pytest.raises(Exception) as exc:
        reference.with_values({ROT: 200})
    message = str(exc.value.problems[0])
    assert page.inner_text(f'.error[data-key="{ROT}"]') == message
    assert "out of range; valid: a number in (0, 90]" in message
    assert message in page.inner_text("#invalid-banner")
    page.wait_for_timeout(300)  # time for a (wrong) rebuild to show, if one were made
    assert page.evaluate("[vd.predictionHash, vd.sceneHash]") == [good.hash, good.hash]
    assert number(page, "planar_turn_angle_deg") == turn
    shot(page, "web-invalid.png", clip={"x": 0, "y": 0, "width": 1600, "height": 1000})


def test_cycle_selector_moves_the_arms(fresh, reference):
    import numpy as np

    from vinedesign.assembly import assemble, check_assembly, state

    page = fresh
    asm = assemble(reference)
    # the check's smallest gap in the shown state is tinted on its two parts, nothing else is
    wait_for(page, reference.hash, check=True)
    report = check_assembly(reference, asm)
    for st in ("standby", "induced_right"):
        page.select_option("#state", st)
        rep = next(s for s in report.states if s.state.name == st)
        assert not rep.collisions
        pair = {rep.gaps[0].a, rep.gaps[0].b}
        tinted = page.evaluate("(names) => names.filter(n => vd.highlightOf(n) === 0xd000d0)",
                               [i.name for i in asm.instances])
        assert set(tinted) == pair, st
        assert f"{rep.gaps[0].a} – {rep.gaps[0].b} {rep.gaps[0].gap_mm:.2f} mm" in page.inner_text("#check-bar")
    drawn = {}
    for st in ("standby", "induced_right", "compensation_right"):
        page.select_option("#state", st)
        drawn[st] = {n: np.array(page.evaluate(f"vd.matrixOf('{n}')")).reshape(4, 4).T
                     for n in ("support_arm_left", "bonding_arm_left", "compensation_arm_right", "frame_front")}
        for name, m in drawn[st].items():
            assert np.allclose(m, asm.instance(name).placement(state(st)), atol=1e-5), (st, name)
    assert not np.allclose(drawn["standby"]["support_arm_left"], drawn["induced_right"]["support_arm_left"])
    assert not np.allclose(drawn["standby"]["compensation_arm_right"], drawn["compensation_right"]["compensation_arm_right"])
    assert np.allclose(drawn["standby"]["frame_front"], drawn["induced_right"]["frame_front"])
    page.select_option("#state", "induced_right")
    shot(page, "web-induced.png", clip={"x": 370, "y": 40, "width": 860, "height": 610})
    page.click("#animate")  # the animation walks through the states
    page.wait_for_function("vd.state !== 'induced_right'", timeout=5000)
    page.click("#animate")


def test_four_tapes_offer_the_bottom_stations_cycle(fresh, reference):
    """tape.layers = "both" on the page: the selector and the animation offer the bottom station's
    states too (those check poses), the 3D is posed in them and the check bar reports them; back
    to two tapes, the seven states."""
    import numpy as np

    from vinedesign.assembly import STATES, assemble, check_assembly
    from vinedesign.device.layout import LOWER_STATES

    page = fresh
    four = reference.with_values({"tape.layers": "both"})
    page.select_option('select[data-key="tape.layers"]', "both")
    wait_for(page, four.hash, scene=True, check=True)
    names = [s.name for s in STATES + LOWER_STATES]
    assert page.eval_on_selector_all("#state option", "o => o.map(x => x.value)") == names
    assert page.eval_on_selector_all("#state optgroup", "g => g.map(x => x.label)") == ["top station", "bottom station"]
    asm = assemble(four)
    rep = next(s for s in check_assembly(four, asm).states if s.state.name == "lower_induced_right")
    page.select_option("#state", "lower_induced_right")
    for name in ("support_arm_lower_left", "compensation_arm_lower_left", "support_arm_left"):
        m = np.array(page.evaluate(f"vd.matrixOf('{name}')")).reshape(4, 4).T
        assert np.allclose(m, asm.instance(name).placement(LOWER_STATES[-3]), atol=1e-5), name
    assert "bottom station" in page.inner_text("#state-desc")
    assert f"{rep.gaps[0].a} – {rep.gaps[0].b} {rep.gaps[0].gap_mm:.2f} mm" in page.inner_text("#check-bar")
    page.select_option("#state", "retracted")
    page.click("#animate")  # from the top cycle's last state on to the bottom station's
    page.wait_for_function("vd.state === 'lower_compensation_left'", timeout=10000)
    page.click("#reset-all")  # two tapes again, while the animation runs
    wait_for(page, reference.hash, scene=True)
    page.click("#animate")
    assert page.eval_on_selector_all("#state option", "o => o.map(x => x.value)") == [s.name for s in STATES]
    assert page.evaluate("vd.state") in [s.name for s in STATES]
    assert not page.errors


def test_clicking_a_part_shows_its_name_size_volume_and_quantity(fresh, reference):
    page = fresh
    xy = page.evaluate("vd.screenPointOf('support_arm_left')")
    assert xy is not None
    page.mouse.click(*xy)
    page.wait_for_selector("#picked:not([hidden])")
    assert page.inner_text("#picked h3") == "support_arm_left"
    from vinedesign.parts import PARTS
    from vinedesign.parts import support_arm

    solid = support_arm.build(derive(reference))
    text = page.inner_text("#picked")
    assert f"{solid.volume:.0f} mm³" in text
    quantity = next(p.quantity for p in PARTS if p.name == "support_arm")
    assert re.search(rf"quantity\s+{quantity}\b", text)
    lo, hi = solid.bounds
    assert " × ".join(f"{v:.1f}" for v in hi - lo) in text
    shot(page, "web-picked.png", clip={"x": 370, "y": 40, "width": 860, "height": 600})
    page.mouse.click(5, 990)  # off the canvas: nothing changes
    assert page.inner_text("#picked h3") == "support_arm_left"


def test_inverse_box_proposes_and_applies_the_rotation(fresh, reference):
    from vinedesign.model import inverse_design

    page = fresh
    page.fill("#inv-target", "25")
    page.click("#inv-solve")
    page.wait_for_selector("#inv-apply:not([hidden])")
    proposed = float(page.get_attribute("#inv-result", "data-value"))
    assert proposed == pytest.approx(inverse_design(reference, 25.0)["value"], abs=1e-3)
    page.click("#inv-apply")
    applied = reference.with_values({ROT: proposed})
    wait_for(page, applied.hash, scene=True)
    assert page.input_value(f'input[data-key="{ROT}"]') == str(proposed)
    assert number(page, "planar_turn_angle_deg") == pytest.approx(25.0, abs=1e-3)


def test_clicked_goal_gives_the_plan_vinedesign_plan_gives(fresh, reference, capsys):
    page = fresh
    page.select_option("#map", "clutter5")
    x, y = page.evaluate("vd.planScreenPoint(3400, 1200)")
    page.mouse.click(x, y)
    page.wait_for_function("vd.planRequest && vd.planRequest.goal[0] !== 3700", timeout=5000)
    wait_for(page, reference.hash, plan=True)
    req, got = page.evaluate("[vd.planRequest, vd.plan]")
    gx, gy = req["goal"]
    assert abs(gx - 3400) <= 20 and abs(gy - 1200) <= 20  # a pixel is about 8 mm of the 4 m map
    capsys.readouterr()
    assert cli(["plan", str(ROOT / "parts" / "two-tape-prototype.toml"), "--map", str(CLUTTER5),
                "--start", ",".join(str(v) for v in req["start"]), "--goal", f"{gx},{gy}", "--json"]) == 0
    want = json.loads(capsys.readouterr().out)
    assert got["steps"] == want["steps"] and got["turns"] == want["turns"] and got["length_mm"] == want["length_mm"]
    assert got["centreline"] == want["centreline"]
    info = page.inner_text("#plan-info")
    assert f"length {want['length_mm']:.0f} mm · {want['turns']} turn{'s' if want['turns'] != 1 else ''}" in info
    assert page.locator("#plan-body circle.wrinkle").count() == want["turns"]
    # the plan follows the design: a larger turn angle re-plans
    set_value(page, ROT, 17)
    changed = reference.with_values({ROT: 17.0})
    wait_for(page, changed.hash, plan=True)
    assert page.evaluate("vd.plan.turn_angles_deg[0]") != pytest.approx(got["turn_angles_deg"][0])
    shot(page, "web-plan.png", clip={"x": 370, "y": 660, "width": 860, "height": 340})


def test_downloaded_toml_loads_back_to_the_same_design(fresh, reference, tmp_path):
    page = fresh
    set_value(page, ROT, 17.25)
    set_value(page, "tube.pressure_kpa", 3)
    page.select_option('select[data-key="tube.material"]', "LDPE")
    want = reference.with_values({ROT: 17.25, "tube.pressure_kpa": 3, "tube.material": "LDPE"})
    wait_for(page, want.hash)
    with page.expect_download() as dl:
        page.click("#dl-toml")
    path = tmp_path / dl.value.suggested_filename
    dl.value.save_as(path)
    assert path.suffix == ".toml"
    assert load_design(path).hash == want.hash
    assert "# [paper]" in path.read_text()


def test_zip_holds_the_files_build_writes(fresh, reference, tmp_path, capsys):
    page = fresh
    out = tmp_path / "out"
    codes: list[int] = []  # `vinedesign build` runs beside the server's zip (another process: two cores)
    build = threading.Thread(target=lambda: codes.append(
        cli(["build", str(ROOT / "parts" / "two-tape-prototype.toml"), "--out", str(out)])))
    build.start()
    with page.expect_download(timeout=60000) as dl:
        page.click("#dl-build")
    z = zipfile.ZipFile(io.BytesIO(Path(dl.value.path()).read_bytes()))
    build.join(120)
    assert codes == [0]
    capsys.readouterr()
    written = sorted(p.name for p in out.iterdir())
    assert sorted(z.namelist()) == written
    for name in written:
        if name.endswith(".stl"):
            assert z.read(name) == (out / name).read_bytes(), name
    manifest = json.loads(z.read("manifest.json"))
    assert manifest["design_hash"] == reference.hash
    assert manifest["files"] == json.loads((out / "manifest.json").read_text())["files"]


def test_controller_files_hold_the_current_plan(fresh, reference):
    page = fresh
    wait_for(page, reference.hash, plan=True)
    plan = page.evaluate("vd.plan")
    with page.expect_download() as dl:
        page.click("#dl-controller")
    z = zipfile.ZipFile(io.BytesIO(Path(dl.value.path()).read_bytes()))
    program = json.loads(z.read("program.json"))
    assert program["steps"] == plan["steps"] and program["provenance"]["design_hash"] == reference.hash


def test_an_uploaded_map_is_drawn_and_planned_on(fresh, reference, tmp_path):
    page = fresh
    geo = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"role": "bounds"},
         "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [3000, 0], [3000, 1500], [0, 1500], [0, 0]]]}},
        {"type": "Feature", "properties": {},
         "geometry": {"type": "Polygon", "coordinates": [[[1000, 0], [1200, 0], [1200, 900], [1000, 900], [1000, 0]]]}}]}
    path = tmp_path / "wall.geojson"
    path.write_text(json.dumps(geo))
    page.set_input_files("#map-file", str(path))
    page.wait_for_function("document.querySelectorAll('#plan-world > path').length === 2", timeout=15000)
    page.mouse.click(*page.evaluate("vd.planScreenPoint(2600, 600)"))
    page.wait_for_function("vd.planRequest && typeof vd.planRequest.map === 'object' && vd.planRequest.goal[0] < 2700"
                           " && vd.plan && document.querySelector('#plan-info').textContent !== 'planning…'",
                           timeout=15000)
    plan, req = page.evaluate("[vd.plan, vd.planRequest]")
    assert plan["turns"] >= 2  # round the wall: up, over and down again
    ys = [y for _, y in plan["centreline"]]
    assert max(ys) > 900 + plan["body_width_mm"] / 2  # the body passes above the wall's top
    assert req["map"]["features"][1]["geometry"]["coordinates"] == geo["features"][1]["geometry"]["coordinates"]
    page.select_option("#map", "clutter5")


# -- issue 25: errors on the changed control, sliders, slow actions, presets, permalink, calibration

CORE = "rollers.core_diameter_mm"


def test_a_refused_value_marks_the_control_that_was_changed(fresh, reference):
    page = fresh
    set_value(page, CORE, 34)  # the loader reports it on rollers.rubber_thickness_mm
    page.wait_for_selector(f'.ctl.invalid[data-key="{CORE}"]')
    msg = page.inner_text(f'.ctl[data-key="{CORE}"] .error')
    assert "rollers.rubber_thickness_mm" in msg and "rollers.centre_distance_mm" in msg and "refused" in msg
    assert page.inner_text('.ctl[data-key="rollers.rubber_thickness_mm"] .error') == ""
    assert not page.locator('.ctl.invalid[data-key="rollers.rubber_thickness_mm"]').count()
    set_value(page, CORE, 30)
    wait_for(page, reference.hash)


def test_a_slider_moves_its_number_field_and_the_design(fresh, reference, capsys):
    page = fresh
    numeric = page.eval_on_selector_all("input.slider", "s => s.map(x => x.dataset.slider)")
    from vinedesign.design.schema import SECTIONS
    want = [f"{s}.{f.key}" for s, fields in SECTIONS.items() for f in fields if f.kind in ("int", "float")]
    assert numeric == want  # one beside every number field
    slider = page.locator(f'input.slider[data-slider="{ROT}"]')
    assert (float(slider.get_attribute("min")), float(slider.get_attribute("max"))) == (0.0, 90.0)
    slider.evaluate("s => { s.value = '20'; s.dispatchEvent(new Event('input', {bubbles: true})); }")
    changed = reference.with_values({ROT: 20.0})
    wait_for(page, changed.hash)
    assert page.input_value(f'input[data-key="{ROT}"]') == "20"
    assert number(page, "planar_turn_angle_deg") == pytest.approx(
        predict_cli(capsys, f"{ROT}=20")["planar_turn_angle_deg"], abs=5e-3)


def test_a_superseded_inverse_answer_is_never_shown(fresh, reference):
    from vinedesign.model import inverse_design

    page = fresh
    # one task: ask for 25 deg, see the busy sign, then ask for 30 deg before the first can answer
    busy = page.evaluate("""() => {
      const t = document.querySelector('#inv-target'), solve = document.querySelector('#inv-solve');
      t.value = '25'; solve.click();
      const busy = !!document.querySelector('#inv-result.busy .cancel');
      t.value = '30'; solve.click();
      return busy; }""")
    assert busy  # the busy sign, at once
    page.wait_for_selector("#inv-apply:not([hidden])", timeout=60000)
    assert page.get_attribute("#inv-result", "data-target") == "30"
    assert float(page.get_attribute("#inv-result", "data-value")) == pytest.approx(
        inverse_design(reference, 30.0)["value"], abs=1e-3)
    # the reach is what the rules accept: no wider than the fold model's, and its ends pass the loader
    lo, hi = json.loads(page.get_attribute("#inv-result", "data-reach"))
    assert 0.12 < lo < 30 < hi < 63.6
    # a design change greys the answer as for an earlier design and hides Apply
    set_value(page, "frame.wall_mm", reference.frame.wall_mm + 0.5)
    page.wait_for_selector("#inv-result.stale")
    assert page.locator("#inv-apply[hidden]").count() == 1


def test_cancel_stops_the_busy_sign(fresh):
    page = fresh
    page.fill("#inv-target", "26")
    page.evaluate("() => { document.querySelector('#inv-solve').click(); document.querySelector('#inv-result .cancel').click(); }")
    assert page.inner_text("#inv-result") == "cancelled"
    assert "inverse" not in page.evaluate("vd.busy()")


def test_presets_permalink_and_a_partial_toml(fresh, reference, tmp_path):
    page = fresh
    assert page.input_value("#preset") == "two-tape-prototype"
    page.select_option("#preset", "four-tape")
    four = load_design("four-tape")
    wait_for(page, four.hash)
    assert page.input_value('select[data-key="tape.layers"]') == "both"
    set_value(page, "frame.wall_mm", 4.5)
    changed = four.with_values({"frame.wall_mm": 4.5})
    wait_for(page, changed.hash)
    # the permalink reopens the page in the same state
    link = page.evaluate("vd.permalink")
    page.goto("about:blank")
    page.goto(link)  # a fresh load of the page from the link
    page.wait_for_function("window.vd && vd.ready && vd.predictionHash && vd.sceneHash")
    assert page.evaluate("vd.predictionHash") == changed.hash
    assert page.input_value("#preset") == "four-tape"
    assert page.input_value('input[data-key="frame.wall_mm"]') == "4.5"
    # only the differences, over the preset: loads back to the same design
    page.check("#partial")
    with page.expect_download() as dl:
        page.click("#dl-toml")
    text = Path(dl.value.path()).read_text()
    assert text.count("=") == 2 and 'extends = "four-tape"' in text, text
    f = tmp_path / "partial.toml"
    f.write_text(text)
    assert load_design(f).hash == changed.hash
    page.uncheck("#partial")
    page.select_option("#preset", "two-tape-prototype")
    wait_for(page, reference.hash)


def test_a_calibration_upload_calibrates_the_prediction(fresh, reference, tmp_path):
    from vinedesign.device import predict_design
    from vinedesign.model.calibration import Calibration, load_calibration, write_calibration

    page = fresh
    cal = Calibration(factor=1.25, factor_std=0.02, streak_decrement_deg=0.5, streak_decrement_std_deg=0.1,
                      spread_deg=2.0, spread_std_deg=0.2, decrement_identified=True, n_turns=40, n_sequences=4,
                      residual_rms_deg=1.5, nominal_deg=None, design_hash=reference.hash, measurements=None,
                      covariance=None, source="SYNTHETIC")  # SYNTHETIC: a made-up calibration
    path = tmp_path / "cal.json"
    write_calibration(cal, path)
    want = predict_design(reference, load_calibration(path))["planar_turn_angle_deg"]
    page.set_input_files("#cal-file", str(path))
    page.wait_for_function(f"Math.abs(Number(document.querySelector('#num-planar_turn_angle_deg').dataset.value) - {want}) < 1e-6")
    assert "cal.json" in page.inner_text("#cal-info")
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "something else"}))
    page.set_input_files("#cal-file", str(bad))
    page.wait_for_function("document.querySelector('#cal-info').textContent === 'calibration refused'")
    assert "format" in page.inner_text("#status")
    page.click("#cal-clear")
    plain = predict_design(reference)["planar_turn_angle_deg"]
    page.wait_for_function(f"Math.abs(Number(document.querySelector('#num-planar_turn_angle_deg').dataset.value) - {plain}) < 1e-6")


def test_a_live_run_shows_its_plans_and_tracked_tip_as_they_come(fresh, server):
    from vinedesign.loop.grow import RunLog

    page = fresh
    log = RunLog(server.root / "live.jsonl")  # SYNTHETIC records, written by the loop's own log writer
    log("start", design_hash="SYNTHETIC", start={"x_mm": 300, "y_mm": 400, "heading_deg": 10},
        goal={"x_mm": 3700, "y_mm": 1600, "heading_deg": None, "tolerance_mm": 60})
    log("plan", source="first", centreline=[[300, 400], [2000, 700], [3700, 1600]])
    page.fill("#live-path", "live.jsonl")
    page.click("#live-follow")
    page.wait_for_function("document.querySelectorAll('#plan-live .live-plan').length === 1")
    log("measure", x_mm=1200.0, y_mm=560.0, heading_deg=9.0, source="camera")
    log("plan", source="replan", centreline=[[1200, 560], [3700, 1600]])
    page.wait_for_function("document.querySelectorAll('#plan-live .live-plan.replan').length === 1 && "
                           "document.querySelectorAll('#plan-live .live-tip').length === 1")
    tip = page.locator("#plan-live .live-tip")
    assert (float(tip.get_attribute("cx")), float(tip.get_attribute("cy"))) == (1200.0, 560.0)
    log("end", reached=True, reason="goal")
    log.close()
    page.wait_for_function("document.querySelector('#live-info').textContent.includes('reached the goal')")
    assert page.inner_text("#live-info").startswith("2 plans (1 replan)")


def test_the_3d_plan_is_drawn_in_the_scene_with_a_section(fresh, capsys):
    page = fresh
    page.select_option("#view-mode", "plan3d")
    page.wait_for_function("vd.plan3d && vd.plan3dDrawn && !document.querySelector('#p3-info').classList.contains('busy')")
    capsys.readouterr()
    assert cli(["plan3d", str(ROOT / "parts" / "two-tape-prototype.toml"), "--start=0,0,0,0,0", "--goal=1500,300,300",
                "--box", "600,100,-50,800,500,250", "--json"]) == 0
    want = json.loads(capsys.readouterr().out)
    got = page.evaluate("vd.plan3d")
    assert got["centreline"] == want["centreline"]
    drawn = page.evaluate("vd.plan3dDrawn")
    assert drawn == {"obstacles": 1, "tube_segments": len(want["centreline"]) - 1}
    # the device is hidden meanwhile, and a section cuts the scene at the slider's value
    assert page.evaluate("Object.values(document.querySelectorAll('#legend')).every(e => e.hidden)")
    page.select_option("#p3-section", "y")
    page.locator("#p3-cut").evaluate("s => { s.value = '150'; s.dispatchEvent(new Event('input')); }")
    assert page.evaluate("vd.section") == {"axis": "y", "at": 150}
    shot(page, "web-plan3d.png", clip={"x": 370, "y": 40, "width": 860, "height": 600})
    page.select_option("#p3-section", "none")
    page.select_option("#view-mode", "device")
    assert page.evaluate("vd.section") is None
