"""The design page is not a door (issue 20): the attacks a web page in the user's browser can
make on ``vinedesign serve`` are refused with a JSON 403/415, the page's own requests still
work, odd JSON gets a 400 naming the field, the check queue has a limit, and an HTTP fuzz over
every route finds no 500."""

from __future__ import annotations

import asyncio
import json
import os
import random
import stat

import pytest

try:
    from starlette.routing import Mount, Route
    from starlette.testclient import TestClient
except ImportError:  # pragma: no cover - depends on the machine
    if os.environ.get("CI"):
        raise
    pytest.skip("the web extra is not installed (pip install -e '.[dev]')", allow_module_level=True)

from vinedesign.design import all_keys  # noqa: E402
from vinedesign.web import app as webapp  # noqa: E402
from vinedesign.web.app import MAX_JSON_DEPTH, MAX_PENDING_CHECKS, create_app  # noqa: E402
from vinedesign.web.gate import Door, cookie_name, split_host  # noqa: E402

PORT = 8123
BASE = f"http://127.0.0.1:{PORT}"
ROT = "wrinkle_inducer.rotation_deg"


@pytest.fixture(scope="module")
def project(tmp_path_factory, reference_path):
    root = tmp_path_factory.mktemp("project")
    (root / "parts").mkdir()
    (root / "parts" / "d.toml").write_text(reference_path.read_text())
    return root


@pytest.fixture(scope="module")
def app(project):
    door = Door(port=PORT)  # as `vinedesign serve` sets it once it listens
    application = create_app(project / "parts" / "d.toml", project, door=door)
    yield application
    application.state.server.close()


@pytest.fixture(scope="module")
def anon(app):
    """A client that is not the page: no token, no cookie (headers are given per request)."""
    with TestClient(app, base_url=BASE) as c:
        yield c


@pytest.fixture(scope="module")
def page(app):
    """The page's own requests: the address printed, the token in the header."""
    with TestClient(app, base_url=BASE, headers={"X-Vinedesign-Token": app.state.door.token}) as c:
        yield c


def snapshot(root):
    return sorted((p.relative_to(root).as_posix(), p.stat().st_mtime_ns, p.stat().st_size) for p in root.rglob("*"))


def save_body(path="parts/d.toml"):
    return json.dumps({"path": path, "overwrite": True, "values": {ROT: 17.0}})


def refused(r, status, *words):
    assert r.status_code == status, r.text
    assert r.headers["content-type"].startswith("application/json")
    body = r.json()
    assert body["kind"] == "request" and "valid:" in body["error"], body
    for w in words:
        assert w in body["error"], (w, body["error"])
    return body


# -- the attacks of the issue ------------------------------------------------------------------

def test_cross_origin_text_plain_save_is_refused_and_writes_nothing(anon, app, project):
    """A "simple" cross-origin POST (no CORS preflight): text/plain, Origin of another site --
    even with the token (which such a page cannot know) it is refused, and the design is kept."""
    before = snapshot(project)
    r = anon.post("/api/save", content=save_body(), headers={
        "Content-Type": "text/plain", "Origin": "http://evil.example", "X-Vinedesign-Token": app.state.door.token})
    refused(r, 403, "Origin = 'http://evil.example'", f"http://127.0.0.1:{PORT}")
    r = anon.post("/api/save", content=save_body(), headers={"Content-Type": "text/plain",
                                                             "Origin": "http://evil.example"})
    refused(r, 403, "Origin")
    assert snapshot(project) == before


def test_null_origin_form_post_is_refused(anon, app, project):
    """A sandboxed iframe or a data: page sends Origin: null with a form content type."""
    before = snapshot(project)
    for ctype in ("application/x-www-form-urlencoded", "multipart/form-data; boundary=x"):
        r = anon.post("/api/save", content=save_body("parts/new.toml"),
                      headers={"Content-Type": ctype, "Origin": "null", "X-Vinedesign-Token": app.state.door.token})
        refused(r, 403, "Origin = 'null'")
    assert snapshot(project) == before and not (project / "parts" / "new.toml").exists()


@pytest.mark.parametrize("host", ["attacker.example", f"attacker.example:{PORT}", "127.0.0.1:9999",
                                  "127.0.0.1.nip.io", "", "127.0.0.1:80:80", "[::1"])
def test_dns_rebinding_host_is_refused_even_for_reads(anon, app, host):
    """A DNS-rebinding page reaches 127.0.0.1 under its own name: every route is refused, reads
    too, whatever else the request carries."""
    for method, url in (("GET", "/api/schema"), ("GET", "/"), ("GET", "/static/app.js"), ("POST", "/api/evaluate")):
        r = anon.request(method, url, content="{}", headers={
            "Host": host, "Content-Type": "application/json", "X-Vinedesign-Token": app.state.door.token})
        refused(r, 403, "Host =", "DNS-rebinding")


def test_form_content_type_from_the_page_itself_is_415(page):
    """Same origin, right token, but not JSON: every POST route answers 415."""
    for route in post_routes():
        for ctype in ("text/plain", "application/x-www-form-urlencoded", None, "application/jsonp"):
            headers = {"Origin": BASE} | ({"Content-Type": ctype} if ctype else {})
            r = page.post(route, content="{}", headers=headers)
            refused(r, 415, "Content-Type", "application/json")


def test_the_api_needs_the_token(anon, app):
    for headers in ({}, {"X-Vinedesign-Token": "x" * 32}, {"X-Vinedesign-Token": app.state.door.token[:-1]},
                    {"Cookie": f"{cookie_name(PORT)}=wrong"}, {"Cookie": f"{cookie_name(PORT + 1)}={app.state.door.token}"}):
        r = anon.get("/api/schema", headers=headers)
        refused(r, 403, "session token")
        r = anon.post("/api/evaluate", json={}, headers=headers)
        refused(r, 403, "session token")
    refused(anon.get("/"), 403, "token is missing", "?token=")
    refused(anon.get("/?token=nope"), 403, "token is wrong")


def test_tokens_differ_at_each_start():
    tokens = {Door().token for _ in range(20)}
    assert len(tokens) == 20 and all(len(t) >= 32 for t in tokens)


# -- what the page does still works -------------------------------------------------------------

def test_the_printed_address_sets_the_cookie_and_the_page_works_with_it(app, project):
    door = app.state.door
    assert door.url("127.0.0.1", PORT) == f"{BASE}/?token={door.token}"
    with TestClient(app, base_url=BASE) as browser:  # a browser: keeps cookies, sends its own Origin
        r = browser.get(f"/?token={door.token}")
        assert r.status_code == 200 and "<script" in r.text
        cookie = r.headers["set-cookie"]
        assert cookie.startswith(f"{cookie_name(PORT)}={door.token}") and "HttpOnly" in cookie
        assert "SameSite=Strict" in cookie
        assert browser.get("/").status_code == 200  # a reload without the query: the cookie
        assert browser.get("/static/app.js").status_code == 200
        schema = browser.get("/api/schema", headers={"Origin": BASE})
        assert schema.status_code == 200 and schema.json()["design_hash"]
        r = browser.post("/api/evaluate", json={"values": {ROT: 18.0}}, headers={"Origin": BASE})
        assert r.status_code == 200 and r.json()["prediction"]["planar_turn_angle_deg"] > 0
        r = browser.post("/api/save", json={"path": "parts/saved.toml", "values": {ROT: 18.0}},
                         headers={"Origin": BASE, "Content-Type": "application/json; charset=utf-8"})
        assert r.status_code == 200, r.text
    mode = stat.S_IMODE((project / "parts" / "saved.toml").stat().st_mode)
    umask = os.umask(0o022)  # the process's umask, read and put back
    os.umask(umask)
    assert mode == 0o666 & ~umask and mode != 0o600


def test_the_page_sends_the_token_with_every_request():
    """app.js wraps fetch once for the whole module; every request goes through it."""
    js = (webapp.STATIC / "app.js").read_text()
    assert 'const fetch = (url, init = {}) => window.fetch(' in js and '"X-Vinedesign-Token": TOKEN' in js
    assert js.count("window.fetch(") == 1  # no request bypasses the wrapper


def test_other_loopback_names_and_the_served_host_are_taken(app):
    door = Door(port=PORT, hosts=("192.168.1.5",))
    for host in (f"localhost:{PORT}", f"[::1]:{PORT}", f"LOCALHOST:{PORT}", f"192.168.1.5:{PORT}"):
        assert door.refusal("GET", "/api/schema", {"host": host, "x-vinedesign-token": door.token}, "") is None
    assert door.refusal("GET", "/api/schema", {"host": "localhost", "x-vinedesign-token": door.token}, "")[0] == 403
    assert split_host("[::1]:8000") == ("[::1]", 8000) and split_host("a:b") is None


# -- odd JSON: 400 naming the field, never a 500 -------------------------------------------------

def post_routes() -> list[str]:
    return [r.path for r in APP_ROUTES if isinstance(r, Route) and "POST" in (r.methods or ())]


APP_ROUTES: list = []


@pytest.fixture(scope="module", autouse=True)
def _routes(app):
    APP_ROUTES[:] = app.routes


def deep(n: int) -> str:
    return "[" * n + "]" * n


@pytest.mark.parametrize("route", ["/api/evaluate", "/api/scene", "/api/check", "/api/inverse", "/api/map",
                                   "/api/plan", "/api/download/design.toml", "/api/download/build.zip",
                                   "/api/download/controller.zip", "/api/save"])
@pytest.mark.parametrize("depth", [MAX_JSON_DEPTH + 1, 5000, 200_000])
def test_deeply_nested_bodies_on_every_post_route(page, route, depth):
    assert route in post_routes()
    body = '{"values": {"a": ' + deep(depth - 2) + "}}" if depth < 10_000 else deep(depth)
    r = page.post(route, content=body, headers={"Content-Type": "application/json"})
    b = refused(r, 400, "nested", f"at most {MAX_JSON_DEPTH} levels")
    if depth < 100:  # read, then refused by the walk, which names where (deeper: the reader's own limit)
        assert "values.a" in b["error"]


@pytest.mark.parametrize("body, words", [
    ('{"values": {"%s": %s}}' % (ROT, "9" * 5000), [f"values.{ROT}", "5000 digits", "2^53"]),
    ('{"values": {"%s": %s}}' % (ROT, "1" + "0" * 17), [f"values.{ROT}", "18 digits", "2^53"]),
    ('{"values": {"servo.model": "\\ud800"}}', ["values.servo.model", "lone surrogate", "UTF-8"]),
    ('{"values": {"\\udfff": 1}}', ["a key", "lone surrogate"]),
    ('{"path": "parts/\\ud800.toml", "values": {}}', ["path", "lone surrogate"]),
    ('{"path": "parts/a\\u0000b.toml", "values": {}}', ["path", "NUL"]),
    ('{"path": "parts/%s.toml", "values": {}}' % ("n" * 300), ["path", "305 bytes", "at most 255 bytes"]),
    ('{"path": "%s.toml", "values": {}}' % ("d/" * 600), ["path", "too long", "at most 1024"]),
])
def test_odd_values_in_save_get_a_400_naming_the_field(page, project, body, words):
    before = snapshot(project)
    r = page.post("/api/save", content=body, headers={"Content-Type": "application/json"})
    refused(r, 400, *words)
    assert snapshot(project) == before


def test_a_huge_number_on_other_routes_names_the_field(page):
    r = page.post("/api/inverse", content='{"target_planar_turn_deg": %s}' % ("7" * 5000),
                  headers={"Content-Type": "application/json"})
    refused(r, 400, "target_planar_turn_deg", "5000 digits")
    r = page.post("/api/plan", content='{"start": [1, 2, %s], "goal": [1, 2]}' % ("7" * 30),
                  headers={"Content-Type": "application/json"})
    refused(r, 400, "start[2]", "30 digits")


# -- the check queue -----------------------------------------------------------------------------

async def asgi_post(application, path: str, body: dict, token: str) -> tuple[int, dict]:
    """One POST straight through the ASGI interface (several can be in flight at once)."""
    raw = json.dumps(body).encode()
    scope = {"type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1", "method": "POST", "scheme": "http",
             "path": path, "raw_path": path.encode(), "query_string": b"", "root_path": "",
             "server": ("127.0.0.1", PORT), "client": ("127.0.0.1", 50000),
             "headers": [(b"host", f"127.0.0.1:{PORT}".encode()), (b"content-type", b"application/json"),
                         (b"content-length", str(len(raw)).encode()), (b"x-vinedesign-token", token.encode())]}
    sent = False
    out: dict = {"body": b""}

    async def receive():
        nonlocal sent
        if not sent:
            sent = True
            return {"type": "http.request", "body": raw, "more_body": False}
        await asyncio.sleep(3600)

    async def send(message):
        if message["type"] == "http.response.start":
            out["status"] = message["status"]
        else:
            out["body"] += message.get("body", b"")

    await application(scope, receive, send)
    return out["status"], json.loads(out["body"])


def test_the_check_queue_has_a_limit(project):
    """MAX_PENDING_CHECKS distinct checks wait for the one worker; one more is told 429 at once
    (the others are then cancelled by closing the server)."""
    application = create_app(project / "parts" / "d.toml", project, door=Door(port=PORT))
    token = application.state.door.token
    srv = application.state.server

    async def go():
        waiting = [asyncio.ensure_future(asgi_post(application, "/api/check", {"values": {ROT: 10.0 + i}}, token))
                   for i in range(MAX_PENDING_CHECKS)]
        while len(srv._pending) < MAX_PENDING_CHECKS:
            await asyncio.sleep(0.01)
        extra = await asgi_post(application, "/api/check", {"values": {ROT: 30.0}}, token)
        for proc in list(srv._pool._processes.values()):  # end the running check now (the test's time)
            proc.terminate()
        await asyncio.to_thread(srv.close)  # cancels what has not started
        return extra, await asyncio.gather(*waiting)

    (status, body), answers = asyncio.run(go())
    assert status == 429 and f"at most {MAX_PENDING_CHECKS} at once" in body["error"], body
    assert all(a[0] in (200, 422) for a in answers), answers  # answered, or cancelled with words


# -- the HTTP fuzz -------------------------------------------------------------------------------

class Raw(str):
    """JSON text put in a body as it is (numbers Python's json would not write)."""


def enc(v) -> str:
    if isinstance(v, Raw):
        return str(v)
    if isinstance(v, dict):
        return "{" + ",".join(f"{json.dumps(k)}:{enc(x)}" for k, x in v.items()) + "}"
    if isinstance(v, list):
        return "[" + ",".join(enc(x) for x in v) + "]"
    return json.dumps(v)


ODD = [None, True, False, 0, -1, 1e308, Raw("1e999"), Raw("-1e999"), Raw("NaN"), Raw("Infinity"),
       Raw("9" * 25), Raw("-" + "9" * 5000), 2 ** 53 + 1, "", "x" * 300, "\ud800", "a\x00b", "../../etc/passwd.toml",
       "/tmp/x.toml", "parts/", "parts/fuzz.toml", "clutter5", "nosuchmap", [], {}, [1, 2], [300, 400, 10],
       [3700, 1600], ["a", "b"], {"type": "FeatureCollection", "features": []},
       {"type": "FeatureCollection", "features": [{"type": "Feature", "geometry": {"type": "Polygon",
                                                   "coordinates": [[[0, 0], [1, 0], [1, 1]]]}}]}]
FIELDS = ["values", "path", "overwrite", "have", "target_planar_turn_deg", "start", "goal", "map", "type", "features"]


def fuzz_value(rng: random.Random, depth: int = 0):
    roll = rng.random()
    if roll < 0.55 or depth > 3:
        v = rng.choice(ODD)
        if isinstance(v, str) and not isinstance(v, Raw) and rng.random() < 0.3:
            v = v * rng.randint(1, 50)
        return v
    if roll < 0.7:
        return Raw(deep(rng.choice([3, MAX_JSON_DEPTH, MAX_JSON_DEPTH + 5, 3000])))
    if roll < 0.85:
        return [fuzz_value(rng, depth + 1) for _ in range(rng.randint(0, 4))]
    return {rng.choice(FIELDS + all_keys()[:20]): fuzz_value(rng, depth + 1) for _ in range(rng.randint(0, 4))}


def fuzz_body(rng: random.Random, route: str) -> str:
    roll = rng.random()
    if roll < 0.08:
        return rng.choice(["", "{", "[]", "null", '"x"', "{}{}", "\xff\xfe", deep(100_000)])
    body = {f: fuzz_value(rng) for f in rng.sample(FIELDS, rng.randint(0, 4))}
    values = {}
    for _ in range(rng.randint(0, 3)):
        values[rng.choice(all_keys() + ["no.such_key", ""])] = fuzz_value(rng)
    if route == "/api/download/build.zip" or rng.random() < 0.9:
        values.setdefault(ROT, rng.choice([0, -5, 91, "15", None, [15], Raw("1e999")]))  # invalid: no build
    body["values"] = values if rng.random() < 0.9 else fuzz_value(rng)
    return enc(body)


def test_http_fuzz_no_500_and_json_errors(page, app, project):
    """SYNTHETIC: 300 seeded random requests over every route of the app (the methods each takes,
    and the wrong one), with odd bodies, headers and content types: never a 500, every error is
    JSON {error, kind, problems}, and nothing is written outside the project's folder."""
    rng = random.Random(20)
    routes = []
    for r in app.routes:
        if isinstance(r, Mount):
            routes += [("GET", "/static/app.js"), ("GET", "/static/nosuch.js"), ("GET", "/static/../app.py")]
        elif isinstance(r, Route):
            path = r.path.replace("{name}", "clutter5")
            routes += [(m, path) for m in sorted(r.methods or ()) if m != "HEAD"]
            routes.append(("PUT", path))
    routes += [("GET", "/api/maps/nosuch"), ("GET", "/api/maps/%2e%2e"), ("GET", "/api/nosuch"), ("POST", "/api/nosuch")]
    assert {p for _, p in routes} >= set(post_routes()) | {"/", "/api/schema", "/api/maps/clutter5"}
    outside = snapshot(project.parent)
    statuses: dict[int, int] = {}
    for i in range(300):
        method, path = routes[i % len(routes)] if i < len(routes) else rng.choice(routes)
        headers = {"Content-Type": rng.choice(["application/json"] * 6 + ["text/plain", "application/json; x=1"])}
        if rng.random() < 0.1:
            headers["Origin"] = rng.choice([BASE, "null", "http://evil.example", BASE + "/"])
        if rng.random() < 0.05:
            headers["Host"] = rng.choice(["evil.example", f"127.0.0.1:{PORT}", "localhost"])
        content = fuzz_body(rng, path) if method != "GET" else None
        r = page.request(method, path, content=content, headers=headers)
        statuses[r.status_code] = statuses.get(r.status_code, 0) + 1
        assert r.status_code < 500, (method, path, content and content[:300], r.text[:500])
        if r.status_code >= 400:
            assert r.headers["content-type"].startswith("application/json"), (method, path, r.text[:200])
            b = r.json()
            assert set(b) == {"error", "kind", "problems"} and b["error"], b
    assert statuses.get(200, 0) > 0 and {400, 403, 415, 422} <= set(statuses), statuses
    after = [x for x in snapshot(project.parent) if not x[0].startswith(project.name + "/")]
    assert after == [x for x in outside if not x[0].startswith(project.name + "/")]
