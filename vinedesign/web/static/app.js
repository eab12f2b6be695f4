// The vinedesign design page: controls from the schema, live prediction, 3D of the assembly
// (three.js), the check's collisions and gaps, the inverse box, the plan view and downloads.
//
// The server is stateless about the design: every request carries the changed values
// ({"section.key": value}) and the server's loader validates them. A change updates the
// prediction first (one small JSON request), then the 3D (one binary request carrying only the
// meshes the page does not have), then, in the background, the assembly check and the plan.
// Requests for the 3D are coalesced: while one is in flight, only the newest design waits.

import * as THREE from "three";
import { OrbitControls } from "three/addons/OrbitControls.js";

const $ = (sel, root = document) => root.querySelector(sel);
const el = (tag, attrs = {}, ...children) => {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "class") e.className = v; else if (k === "text") e.textContent = v; else e.setAttribute(k, v);
  }
  for (const c of children) e.append(c);
  return e;
};
const svgEl = (tag, attrs = {}) => {
  const e = document.createElementNS("http://www.w3.org/2000/svg", tag);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  return e;
};
const fmt = (x, d = 2) => (x === null || x === undefined || !Number.isFinite(x)) ? "–" : x.toFixed(d);

// What the tests and the benchmark read: the hashes shown and when each change reached the screen.
const vd = window.vd = {
  ready: false, predictionHash: null, sceneHash: null, checkHash: null, planHash: null,
  state: "standby", timings: [], errors: 0,
};

const S = {
  schema: null, file: {}, values: {}, controls: {}, kinds: {},
  seq: 0, valid: null, // {values, hash, prediction}
  scene: null, plan: null, planReq: null, mapSpec: null, mapGeo: null,
  states: [],  // the states the 3D is posed in (the scene's: both stations' cycles with four tapes)
  calibration: null, calibrationName: null, presets: [],
};

async function post(url, body, signal = undefined) {
  const r = await fetch(url, { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body), signal });
  return r;
}

// Slow actions (inverse, plan, build): each has one request at a time, with an id. A new one
// aborts the one in flight (its answer, if it still comes, is dropped: its id is no longer the
// current one), a busy sign with a Cancel button shows while it runs, and an answer for a design
// that is no longer the current one is shown greyed as "for an earlier design", never as current.
const SLOW = {};
vd.slowIds = {};
function beginSlow(name, busyHost, busyText) {
  const prev = SLOW[name];
  if (prev) prev.ctrl.abort();
  const job = { id: (vd.slowIds[name] = (vd.slowIds[name] || 0) + 1), ctrl: new AbortController(), host: busyHost };
  SLOW[name] = job;
  if (busyHost) {
    const cancel = el("button", { class: "cancel", text: "Cancel" });
    cancel.addEventListener("click", () => { job.ctrl.abort(); endSlow(name, job); busyHost.replaceChildren(el("span", { class: "sum", text: "cancelled" })); });
    busyHost.classList.add("busy");
    busyHost.replaceChildren(el("span", { class: "spinner" }), el("span", { text: ` ${busyText} ` }), cancel);
  }
  return job;
}
const isCurrent = (name, job) => SLOW[name] === job;
function endSlow(name, job) {
  if (SLOW[name] !== job) return false;
  delete SLOW[name];
  if (job.host) job.host.classList.remove("busy");
  return true;
}
vd.busy = () => Object.keys(SLOW);

function changes() {
  const out = {};
  for (const [k, v] of Object.entries(S.values)) if (v !== S.file[k]) out[k] = v;
  return out;
}

function setStatus(text, bad = false) {
  const s = $("#status");
  s.textContent = text;
  s.classList.toggle("bad", bad);
}

// -- controls ------------------------------------------------------------------------------

function parseControl(c, input) {
  if (c.kind === "str") return input.value;
  const t = input.value.trim();
  if (t === "" || !Number.isFinite(Number(t))) return t;  // the loader says what is wrong with it
  return Number(t);
}

function buildControls(sections) {
  const host = $("#sections");
  for (const sec of sections) {
    const det = el("details", { open: "" }, el("summary", { text: sec.name }));
    for (const c of sec.controls) {
      S.file[c.key] = c.value; S.values[c.key] = c.value; S.kinds[c.key] = c.kind;
      let input;
      if (c.choices) {
        input = el("select");
        for (const ch of c.choices) input.append(el("option", { value: ch, text: ch }));
        input.value = c.value;
      } else if (c.kind === "str") {
        input = el("input", { type: "text", value: c.value });
      } else {
        input = el("input", { type: "number", step: String(c.step), value: String(c.value) });
        if (c.min !== null) input.min = c.min;
        if (c.max !== null) input.max = c.max;
      }
      input.dataset.key = c.key;
      input.title = c.doc;
      const slider = sliderFor(c);
      const reset = el("button", { class: "reset", title: `back to the file's value ${c.value}`, text: "↺" });
      const row = el("div", { class: "ctl", "data-key": c.key },
        el("label", { text: c.name, title: `${c.key}: ${c.doc}` }), input, el("span", { class: "unit", text: c.unit }), reset,
        ...(slider ? [slider] : []), el("div", { class: "range", text: c.range }), el("div", { class: "error", "data-key": c.key }));
      input.addEventListener(c.choices ? "change" : "input", () => { onControl(c.key, parseControl(c, input)); syncSlider(c.key); });
      if (slider) slider.addEventListener("input", () => { const v = Number(slider.value); input.value = String(v); onControl(c.key, v); });
      reset.addEventListener("click", () => setControl(c.key, c.value));
      S.controls[c.key] = { row, input, c, slider };
      det.append(row);
    }
    host.append(det);
  }
  $("#filter").addEventListener("input", (e) => {
    const q = e.target.value.trim().toLowerCase();
    for (const { row, c } of Object.values(S.controls)) row.hidden = q && !(`${c.key} ${c.doc}`.toLowerCase().includes(q));
  });
  $("#reset-all").addEventListener("click", () => {
    for (const k of Object.keys(S.values)) { S.values[k] = S.file[k]; showControl(k); }
    const served = S.presets.find((p) => p.hash === S.schema.design_hash);
    $("#preset").value = served ? served.name : "";
    evaluate();
  });
}

// A slider beside each number field: over the schema's range where it is finite, else from the
// range's end (or 0) to twice the file's value; the same step as the arrow keys.
function sliderFor(c) {
  if (c.kind !== "int" && c.kind !== "float") return null;
  const v = Number(c.value);
  let lo = c.min !== null ? c.min : Math.min(0, 2 * v), hi = c.max !== null ? c.max : Math.max(2 * Math.abs(v), lo + 1);
  if (hi - lo > 20 * Math.max(Math.abs(v), 1)) { lo = Math.max(lo, v - 10 * Math.max(Math.abs(v), 1)); hi = Math.min(hi, v + 10 * Math.max(Math.abs(v), 1)); }
  const s = el("input", { type: "range", class: "slider", min: String(lo), max: String(hi), step: String(c.step), value: String(v),
    "aria-label": `${c.key} slider`, title: `${c.key}: ${lo} to ${hi} ${c.unit}` });
  s.dataset.slider = c.key;
  return s;
}

function syncSlider(key) {
  const { slider } = S.controls[key];
  const v = S.values[key];
  if (slider && typeof v === "number" && Number.isFinite(v) && document.activeElement !== slider) slider.value = String(v);
}

function showControl(key) {
  const { row, input, c } = S.controls[key];
  const v = S.values[key];
  if (document.activeElement !== input || String(parseControl(c, input)) !== String(v)) input.value = String(v);
  row.classList.toggle("changed", v !== S.file[key]);
  syncSlider(key);
}

function setControl(key, value) {
  S.values[key] = value;
  showControl(key);
  onControl(key, value);
}

function onControl(key, value) {
  // the value before this change, as the last valid design had it: the server puts it back to
  // find which of the refused design's problems this change caused
  const previous = S.valid && key in S.valid.values ? S.valid.values[key] : S.file[key];
  S.values[key] = value;
  S.controls[key].row.classList.toggle("changed", value !== S.file[key]);
  evaluate({ key, previous, t_input: performance.now() });
}

// -- prediction ------------------------------------------------------------------------------

async function evaluate(change = null) {
  const seq = ++S.seq;
  const values = changes();
  // the 3D is asked for at once, beside the prediction: the server validates both the same way
  // and builds nothing for an invalid design
  requestScene(values);
  let r;
  const req = { values };
  if (change && change.key) { req.changed = change.key; req.previous = change.previous; }
  if (S.calibration) { req.calibration = S.calibration; req.calibration_name = S.calibrationName; }
  try { r = await post("/api/evaluate", req); } catch (e) { setStatus("server unreachable", true); return; }
  const body = await r.json();
  if (seq !== S.seq) return;  // a newer change is on its way
  if (r.ok) {
    S.valid = { values, hash: body.design_hash, prediction: body.prediction };
    showProblems([]);
    showPrediction(body.prediction);
    vd.predictionHash = body.design_hash;
    markStale(body.design_hash);
    writePermalink();
    if (change) {
      change.hash = body.design_hash; change.t_prediction = performance.now();
      const drawn = vd.drawnAt[body.design_hash];
      if (drawn !== undefined && drawn >= change.t_input) change.t_scene = drawn;
      vd.timings.push(change);
    }
    if (vd.sceneHash !== body.design_hash) setStatus("updating the 3D…"); else showUpToDate();
    scheduleCheck();
    schedulePlan();
  } else {
    vd.errors++;
    showProblems(body.problems && body.problems.length ? body.problems : [{ key: null, message: body.error }]);
    setStatus("invalid design: nothing rebuilt", true);
  }
}

function showProblems(problems) {
  for (const { row } of Object.values(S.controls)) { row.classList.remove("invalid"); $(".error", row).textContent = ""; }
  const banner = $("#invalid-banner");
  const stale = document.querySelectorAll("#prediction, #checks, #assembly-check");
  if (!problems.length) { banner.hidden = true; stale.forEach((n) => n.classList.remove("stale")); return; }
  const ul = el("ul");
  for (const p of problems) {
    const where = p.control || p.key;  // the control the user changed, when the change caused it
    const ctl = where && S.controls[where];
    let text = p.message;
    if (p.control && p.control !== p.key) text = `${p.control} = ${JSON.stringify(S.values[p.control])} is refused by the rule: ${p.message}`;
    if (p.keys && p.keys.length) text += ` (the rule's other keys: ${p.keys.join(", ")})`;
    if (ctl) {
      ctl.row.classList.add("invalid");
      const e = $(".error", ctl.row);
      e.textContent = e.textContent ? `${e.textContent}\n${text}` : text;
      if (document.activeElement === ctl.input) ctl.row.scrollIntoView({ block: "nearest" });  // message in view
    }
    ul.append(el("li", { text }));
  }
  banner.replaceChildren(el("b", { text: `The design breaks ${problems.length} rule${problems.length > 1 ? "s" : ""}; ` +
    `showing the last valid design${S.valid ? ` (${S.valid.hash})` : ""}.` }), ul);
  banner.hidden = false;
  stale.forEach((n) => n.classList.add("stale"));
}

function showPrediction(p) {
  const rows = [
    ["fold length D", "fold_length_mm", p.fold_length_mm, "mm"],
    ["support-arm tip lift", "support_arm_tip_lift_mm", p.support_arm_tip_lift_mm, "mm"],
    ["bend angle θ = Dπ/L", "bend_angle_deg", p.bend_angle_deg, "deg"],
    ["planar turn angle", "planar_turn_angle_deg", p.planar_turn_angle_deg, "deg"],
    ["  spread (1 sd per turn)", "planar_turn_spread_deg", p.planar_turn_spread_deg, "deg"],
    ["min wrinkle spacing", "min_wrinkle_spacing_mm", p.min_wrinkle_spacing_mm, "mm"],
  ];
  const t = $("#prediction");
  t.replaceChildren(...rows.map(([label, id, v, unit]) => {
    const td = el("td", { class: "v", id: `num-${id}`, text: fmt(v, id.endsWith("spacing_mm") ? 1 : 2) });
    td.dataset.value = String(v);
    return el("tr", {}, el("td", { text: label }), td, el("td", { class: "u", text: unit }));
  }));
  t.append(el("tr", {}, el("td", { colspan: "3", class: "sum",
    text: `projection '${p.planar_projection}', ${p.calibration ? "calibrated" : "uncalibrated"}; ` +
      `at most ${p.turn_model.max_same_side_turns} same-side turns in a row` })));
  const checks = $("#checks");
  checks.replaceChildren(...Object.entries(p.checks).map(([name, c]) =>
    el("div", { class: "check", id: `check-${name}` }, el("span", { class: `pill ${c.status}`, text: c.status.toUpperCase() }),
      el("b", { text: name.replace("_", " ") }), el("div", { class: "sum", text: c.summary }))));
}

// -- 3D --------------------------------------------------------------------------------------

const V = { renderer: null, scene: null, camera: null, controls: null, meshes: {}, geo: {}, fitted: false,
  picked: null, anim: null, highlights: {} };

function init3d() {
  const canvas = $("#canvas3d");
  V.renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
  V.renderer.setPixelRatio(Math.min(window.devicePixelRatio, 2));
  V.scene = new THREE.Scene();
  V.scene.background = new THREE.Color(0xeef1f5);
  V.camera = new THREE.PerspectiveCamera(35, 1, 1, 5000);
  V.camera.up.set(0, 0, 1);
  V.scene.add(new THREE.HemisphereLight(0xffffff, 0x667080, 1.6));
  const sun = new THREE.DirectionalLight(0xffffff, 1.6);
  sun.position.set(-0.4, -1, 1.3);
  V.camera.add(sun);
  V.scene.add(V.camera);
  V.controls = new OrbitControls(V.camera, canvas);
  V.controls.addEventListener("change", render);
  new ResizeObserver(resize).observe($("#view3d"));
  let down = null;
  canvas.addEventListener("pointerdown", (e) => { down = [e.clientX, e.clientY]; });
  canvas.addEventListener("pointerup", (e) => {
    if (down && Math.hypot(e.clientX - down[0], e.clientY - down[1]) < 4) pick(e);
    down = null;
  });
  resize();
}

function resize() {
  const box = $("#view3d").getBoundingClientRect();
  if (!box.width || !box.height) return;
  V.renderer.setSize(box.width, box.height, false);
  V.camera.aspect = box.width / box.height;
  V.camera.updateProjectionMatrix();
  render();
}

function render() { if (V.renderer) V.renderer.render(V.scene, V.camera); }

// For the tests: an instance's highlight colour, its placement as drawn (column-major 4x4),
// and the point on the canvas (CSS pixels, page coordinates) where a ray hits that instance first, if any.
vd.highlightOf = (name) => (V.meshes[name] ? V.meshes[name].material.emissive.getHex() : null);
vd.matrixOf = (name) => (V.meshes[name] ? Array.from(V.meshes[name].matrix.elements) : null);
vd.screenPointOf = (name) => {
  const m = V.meshes[name];
  if (!m) return null;
  const rect = $("#canvas3d").getBoundingClientRect();
  const ray = new THREE.Raycaster();
  const pos = m.geometry.attributes.position;
  const v = new THREE.Vector3();
  for (let i = 0; i < pos.count; i += Math.max(1, Math.floor(pos.count / 200))) {
    v.fromBufferAttribute(pos, i).applyMatrix4(m.matrix);
    const c = m.geometry.boundingSphere.center.clone().applyMatrix4(m.matrix);
    v.lerp(c, 0.2).project(V.camera);
    ray.setFromCamera(new THREE.Vector2(v.x, v.y), V.camera);
    const hits = ray.intersectObjects(Object.values(V.meshes), false).filter((h) => h.object.name !== "frame");
    if (hits.length && hits[0].object === m && Math.abs(v.x) < 0.95 && Math.abs(v.y) < 0.95)
      return [rect.left + (v.x + 1) / 2 * rect.width, rect.top + (1 - v.y) / 2 * rect.height];
  }
  return null;
};

function parseScene(buf) {
  const dv = new DataView(buf);
  const magic = new TextDecoder().decode(new Uint8Array(buf, 0, 4));
  if (magic !== "VDS1") throw new Error("not a scene message");
  const hlen = dv.getUint32(4, true);
  const header = JSON.parse(new TextDecoder().decode(new Uint8Array(buf, 8, hlen)));
  const base = 8 + hlen;
  for (const m of header.meshes) {
    const pos = new Float32Array(buf, base + m.offset, m.vertices * 3);
    const idx = new Uint32Array(buf, base + m.offset + m.vertices * 12, m.triangles * 3);
    const g = new THREE.BufferGeometry();
    g.setAttribute("position", new THREE.BufferAttribute(pos, 3));
    g.setIndex(new THREE.BufferAttribute(idx, 1));
    g.computeBoundingSphere();
    V.geo[m.id] = g;
  }
  return header;
}

let sceneBusy = false, sceneWanted = null;
vd.drawnAt = {};
function requestScene(values) {
  sceneWanted = { values };
  if (!sceneBusy) pumpScene();
}

async function pumpScene() {
  sceneBusy = true;
  while (sceneWanted) {
    const want = sceneWanted; sceneWanted = null;
    try {
      const t0 = performance.now();
      const r = await post("/api/scene", { values: want.values, have: Object.keys(V.geo) });
      const t1 = performance.now();
      if (!r.ok) {
        const b = await r.json();
        if (b.kind === "design") continue;  // an invalid design: the prediction's answer shows why
        // a valid design whose parts cannot be built (or another failure): say so, keep the last 3D
        setStatus(`3D not updated: ${b.error.split("\n")[0]}`, true);
        continue;
      }
      const header = parseScene(await r.arrayBuffer());
      const t2 = performance.now();
      applyScene(header);
      const t3 = performance.now();
      render();
      const now = performance.now();
      const server = /dur=([\d.]+)/.exec(r.headers.get("Server-Timing") || "");
      vd.sceneTimes = { request_ms: t1 - t0, server_ms: server ? Number(server[1]) : NaN, parse_ms: t2 - t1,
        apply_ms: t3 - t2, render_ms: now - t3 };
      vd.drawnAt[header.design_hash] = now;
      for (const t of vd.timings) if (t.hash === header.design_hash && t.t_scene === undefined) t.t_scene = now;
      vd.sceneHash = header.design_hash;
      vd.sceneBuilt = header.built;
      if (S.valid && S.valid.hash === header.design_hash) showUpToDate();
    } catch (e) { setStatus(`3D update failed: ${e.message}`, true); }
  }
  sceneBusy = false;
}

function showUpToDate() {
  const n = vd.sceneBuilt.length;
  setStatus(`✓ design ${vd.sceneHash} up to date (${n} part${n === 1 ? "" : "s"} rebuilt)`);
}

function applyScene(header) {
  S.scene = header;
  const used = new Set();
  const names = new Set(header.instances.map((i) => i.name));
  for (const [name, m] of Object.entries(V.meshes)) if (!names.has(name)) { V.scene.remove(m); m.material.dispose(); delete V.meshes[name]; }
  for (const inst of header.instances) {
    used.add(inst.mesh);
    let m = V.meshes[inst.name];
    if (!m) {
      const frame = inst.name === "frame";
      const mat = new THREE.MeshStandardMaterial({ color: inst.colour, flatShading: true, metalness: 0.05, roughness: 0.75,
        transparent: frame, opacity: frame ? 0.28 : 1, depthWrite: !frame, side: THREE.DoubleSide });
      m = new THREE.Mesh(V.geo[inst.mesh], mat);
      m.matrixAutoUpdate = false;
      m.name = inst.name;
      V.meshes[inst.name] = m;
      V.scene.add(m);
    }
    m.geometry = V.geo[inst.mesh];
    m.userData = inst;
  }
  for (const id of Object.keys(V.geo)) if (!used.has(id)) { V.geo[id].dispose(); delete V.geo[id]; }
  // the design's states (both stations' cycles with four tapes): a change of tape.layers changes them
  const same = S.states.length === header.states.length && header.states.every((st, i) => st.name === S.states[i].name);
  if (!same) {
    const running = !!V.anim;
    setStates(header.states);
    if (running) { stopAnimation(); startAnimation(); }
  }
  pose(vd.state);
  showLegend(header.instances);
  if (!V.fitted) fitCamera();
  if (V.picked) selectPart(V.meshes[V.picked] ? V.picked : null);  // its mesh may be new
  showCheck();
}

function pose(stateName) {
  for (const m of Object.values(V.meshes)) m.matrix.fromArray(m.userData.placements[stateName]);
}

function fitCamera() {
  const box = new THREE.Box3();
  for (const m of Object.values(V.meshes)) { m.updateMatrixWorld(true); box.expandByObject(m); }
  if (box.isEmpty()) return;
  const c = box.getCenter(new THREE.Vector3()), r = box.getSize(new THREE.Vector3()).length() / 2;
  const dir = new THREE.Vector3(-0.45, -0.8, 0.5).normalize();
  V.camera.position.copy(c).addScaledVector(dir, r / Math.sin(THREE.MathUtils.degToRad(V.camera.fov / 2)) * 0.78);
  V.controls.target.copy(c);
  V.controls.update();
  V.fitted = true;
}

function showLegend(instances) {
  const kinds = new Map();
  for (const i of instances) {
    const k = kinds.get(i.kind) || { colour: i.colour, names: [] };
    k.names.push(i.name); kinds.set(i.kind, k);
  }
  const host = $("#legend");
  host.replaceChildren(el("b", { text: "parts (click one)" }), ...[...kinds].map(([kind, k]) => {
    const row = el("div", { title: k.names.join(", ") }, el("span", { class: "sw" }), el("span", { text: `${kind} ×${k.names.length}` }));
    row.firstChild.style.background = k.colour;
    row.addEventListener("mouseenter", () => { for (const n of k.names) V.highlights[n] = 0x2f6fdb; paintHighlights(); });
    row.addEventListener("mouseleave", () => { V.highlights = {}; paintHighlights(); });
    return row;
  }));
}

function pick(e) {
  const rect = e.target.getBoundingClientRect();
  const ndc = new THREE.Vector2(((e.clientX - rect.left) / rect.width) * 2 - 1, -((e.clientY - rect.top) / rect.height) * 2 + 1);
  const ray = new THREE.Raycaster();
  ray.setFromCamera(ndc, V.camera);
  const hits = ray.intersectObjects(Object.values(V.meshes), false);
  // the see-through frame is picked only when nothing else is under the pointer
  const hit = hits.find((h) => h.object.name !== "frame") || hits[0];
  selectPart(hit ? hit.object.name : null);
}

function selectPart(name) {
  // the picked part gets its edges drawn (a child of its mesh, so it follows every pose)
  if (V.outline) { V.outline.removeFromParent(); V.outline.geometry.dispose(); V.outline = null; }
  const m = name && V.meshes[name];
  if (m) {
    V.outline = new THREE.LineSegments(new THREE.EdgesGeometry(m.geometry, 25),
      new THREE.LineBasicMaterial({ color: 0x0050ff, depthTest: false, transparent: true }));
    V.outline.renderOrder = 10;  // drawn last and through other parts, so it is seen wherever the part is
    m.add(V.outline);
  }
  V.picked = name;
  showPicked(name && V.meshes[name] ? V.meshes[name].userData : null);
  paintHighlights();
}

function showPicked(inst) {
  const box = $("#picked");
  if (!inst) { box.hidden = true; return; }
  const vol = inst.volume_mm3;
  const rows = [["part", inst.part || "bought part"], ["kind", inst.kind],
    ["size", inst.size_mm.map((v) => v.toFixed(1)).join(" × ") + " mm"],
    ["volume", `${vol.toFixed(0)} mm³ (${(vol / 1000).toFixed(2)} cm³)`], ["quantity", String(inst.quantity)],
    ["moves with", inst.group]];
  box.replaceChildren(el("h3", { text: inst.name }), el("div", { class: "sum", text: inst.description }),
    el("table", {}, ...rows.map(([k, v]) => el("tr", {}, el("td", { text: k }), el("td", { text: v })))));
  box.hidden = false;
}

const GAP = 0xd000d0, COLLISION = 0xff0000;  // emissive tints: the smallest gap's pair, colliding parts

function paintHighlights() {
  const marks = {};
  const st = S.check && S.scene && S.check.design_hash === S.scene.design_hash ? S.check.states.find((s) => s.state === vd.state) : null;
  if (st) {
    if (st.smallest_gaps.length) for (const n of [st.smallest_gaps[0].a, st.smallest_gaps[0].b]) marks[n] = GAP;
    for (const c of st.collisions) { marks[c.a] = COLLISION; marks[c.b] = COLLISION; }
  }
  Object.assign(marks, V.highlights);
  if (V.picked) marks[V.picked] = 0x404040;  // a little brighter; its outline says which it is
  for (const [name, m] of Object.entries(V.meshes)) {
    const c = marks[name];
    m.material.emissive.setHex(c || 0x000000);
    m.material.emissiveIntensity = c ? 0.55 : 0;
  }
  render();
}

function setState(name) {
  vd.state = name;
  $("#state").value = name;
  const st = S.states.find((s) => s.name === name);
  $("#state-desc").textContent = st ? st.description : "";
  pose(name);
  showCheck();
}

// The selector lists the states the check poses; with four tapes the bottom station's cycle
// follows the top one's, in a group of its own.
function setStates(states) {
  S.states = states;
  const sel = $("#state");
  const option = (s) => el("option", { value: s.name, text: s.name });
  const top = states.filter((s) => s.station !== "bottom"), bottom = states.filter((s) => s.station === "bottom");
  if (bottom.length) {
    const group = (label, list) => el("optgroup", { label }, ...list.map(option));
    sel.replaceChildren(group("top station", top), group("bottom station", bottom));
  } else sel.replaceChildren(...states.map(option));
  if (!states.some((s) => s.name === vd.state)) vd.state = states[0].name;
  sel.value = vd.state;
  const st = states.find((s) => s.name === vd.state);
  $("#state-desc").textContent = st ? st.description : "";
}

function initStates(states) {
  const sel = $("#state");
  setStates(states);
  sel.addEventListener("change", () => { stopAnimation(); setState(sel.value); });
  $("#animate").addEventListener("click", () => (V.anim ? stopAnimation() : startAnimation()));
  setState(states[0].name);
}

// The animation holds each state, then moves to the next, decomposing both placements and
// interpolating (position linearly, rotation by slerp). It draws at most every 50 ms, and never
// more than half the time: the cost of a frame is measured as the time from drawing it to the
// next animation callback (the frame's real cost, which is long with software WebGL), and the
// next frame waits twice that, so the page keeps answering input.
function startAnimation() {
  const names = S.states.map((s) => s.name);
  const seg = 900;
  let k = Math.max(0, names.indexOf(vd.state)), t0 = performance.now(), drawnAt = -1, wait = 50;
  $("#animate").textContent = "■ Stop";
  const a = new THREE.Matrix4(), b = new THREE.Matrix4();
  const pa = new THREE.Vector3(), pb = new THREE.Vector3(), qa = new THREE.Quaternion(), qb = new THREE.Quaternion();
  const sa = new THREE.Vector3(), sb = new THREE.Vector3();
  const step = (now) => {
    if (!V.anim) return;
    V.anim = requestAnimationFrame(step);
    if (drawnAt >= 0) { wait = Math.max(50, 2 * (now - drawnAt)); drawnAt = -1; V.animLast = now; return; }
    if (V.animLast !== undefined && now - V.animLast < wait) return;
    let u = (now - t0) / seg;
    if (u >= 1) { k = (k + 1) % names.length; t0 = now; u = 0; setState(names[k]); }
    const from = names[k], to = names[(k + 1) % names.length];
    const e = u < 0.4 ? 0 : (u - 0.4) / 0.6;
    const s = e * e * (3 - 2 * e);
    for (const m of Object.values(V.meshes)) {
      a.fromArray(m.userData.placements[from]).decompose(pa, qa, sa);
      b.fromArray(m.userData.placements[to]).decompose(pb, qb, sb);
      m.matrix.compose(pa.lerp(pb, s), qa.slerp(qb, s), sa);
    }
    render();
    drawnAt = now;
  };
  V.animLast = undefined;
  V.anim = requestAnimationFrame(step);
}

function stopAnimation() {
  if (V.anim) cancelAnimationFrame(V.anim);
  V.anim = null;
  $("#animate").textContent = "▶ Animate cycle";
  pose(vd.state); render();
}

// -- the assembly check --------------------------------------------------------------------

let checkTimer = null, checkBusy = false, checkWanted = null;
function scheduleCheck() {
  clearTimeout(checkTimer);
  $("#assembly-check").textContent = "checking every state…";
  checkTimer = setTimeout(() => { checkWanted = S.valid; if (!checkBusy) pumpCheck(); }, 250);
}

async function pumpCheck() {
  checkBusy = true;
  while (checkWanted) {
    const want = checkWanted; checkWanted = null;
    const r = await post("/api/check", { values: want.values });
    const body = await r.json();
    if (!r.ok) { $("#assembly-check").textContent = body.error; continue; }
    if (S.valid && body.design_hash !== S.valid.hash) continue;
    S.check = body;
    vd.checkHash = body.design_hash;
    const n = body.states.reduce((acc, s) => acc + s.collisions.length, 0);
    let gap = null;
    for (const s of body.states) for (const g of s.smallest_gaps) if (!gap || g.gap_mm < gap.gap_mm) gap = { ...g, state: s.state };
    $("#assembly-check").replaceChildren(
      el("div", { class: "check" }, el("span", { class: `pill ${n ? "fail" : "pass"}`, text: n ? "FAIL" : "PASS" }),
        el("b", { text: n ? `${n} collision${n > 1 ? "s" : ""}` : "no collisions in any state" })),
      el("div", { class: "sum", text: (gap ? `smallest gap between moving parts ${gap.gap_mm.toFixed(2)} mm (${gap.a} – ${gap.b}, ${gap.state}); ` : "") +
        `support-arm tip lift measured on the mesh ${fmt(body.support_arm_tip_lift_mm)} mm` }));
    showCheck();
  }
  checkBusy = false;
}

function showCheck() {
  const bar = $("#check-bar");
  const st = S.check && S.scene && S.check.design_hash === S.scene.design_hash ? S.check.states.find((s) => s.state === vd.state) : null;
  if (!st) { bar.textContent = "assembly check: running…"; paintHighlights(); return; }
  const parts = [el("b", { text: `${vd.state}: ` })];
  if (st.collisions.length) for (const c of st.collisions) parts.push(el("span", { class: "coll", text: `collision ${c.a} × ${c.b} (${c.volume_mm3.toFixed(2)} mm³)  ` }));
  else parts.push(el("span", { text: "no collisions; " }));
  parts.push(el("span", { text: "smallest gaps: " }));
  st.smallest_gaps.slice(0, 3).forEach((g, i) => parts.push(el("span", { class: i === 0 ? "gap" : "", text: `${g.a} – ${g.b} ${g.gap_mm.toFixed(2)} mm${i < 2 ? ";  " : ""}` })));
  bar.replaceChildren(...parts);
  paintHighlights();
}

// -- answers for an earlier design ---------------------------------------------------------

// The inverse and the plan answered for a design hash; when the current design's hash differs
// they are greyed and labelled (the plan is re-planned; the inverse waits for Solve).
function markStale(hash) {
  const inv = $("#inv-result");
  if (inv.dataset.hash !== undefined) {
    const stale = inv.dataset.hash !== hash;
    inv.classList.toggle("stale", stale);
    inv.title = stale ? "for an earlier design: Solve again" : "";
    $("#inv-apply").hidden = stale || inv.dataset.value === undefined;
  }
  $("#plan-info").classList.toggle("stale", !!(S.planReq && S.planReq.hash !== hash));
}

// -- inverse ---------------------------------------------------------------------------------

function initInverse() {
  const solve = async () => {
    const target = Number($("#inv-target").value);
    const out = $("#inv-result"), apply = $("#inv-apply");
    const hash = S.valid ? S.valid.hash : null;
    apply.hidden = true;
    delete out.dataset.value;
    const job = beginSlow("inverse", out, `solving for ${target} deg…`);
    let r, body;
    try {
      r = await post("/api/inverse", { values: S.valid ? S.valid.values : {}, target_planar_turn_deg: target }, job.ctrl.signal);
      body = await r.json();
    } catch (e) { if (endSlow("inverse", job)) out.replaceChildren(el("span", { class: "err", text: `inverse failed: ${e.message}` })); return; }
    if (!endSlow("inverse", job)) return;  // superseded or cancelled: this answer is not shown
    out.dataset.hash = hash; out.dataset.target = String(target); out.dataset.id = String(job.id);
    out.classList.toggle("stale", !!(S.valid && S.valid.hash !== hash));
    if (!r.ok) { out.replaceChildren(el("span", { class: "err", text: body.error })); return; }
    const v = Math.round(body.value * 1000) / 1000;
    out.replaceChildren(el("div", {}, el("b", { text: `${body.key} = ${v} deg` })),
      el("div", { class: "sum", text: `fold ${body.fold_length_mm.toFixed(2)} mm, bend ${body.bend_angle_deg.toFixed(2)} deg; ` +
        `reach ${body.reach_planar_turn_deg[0].toFixed(2)} to ${body.reach_planar_turn_deg[1].toFixed(2)} deg ` +
        `(rotation ${body.reach_rotation_deg[0].toFixed(2)} to ${body.reach_rotation_deg[1].toFixed(2)} deg), limited by ${body.reach_limit}` }));
    out.dataset.value = String(v);
    out.dataset.reach = JSON.stringify(body.reach_planar_turn_deg);
    apply.hidden = false;
    apply.onclick = () => setControl(body.key, v);
  };
  $("#inv-solve").addEventListener("click", solve);
  $("#inv-target").addEventListener("keydown", (e) => { if (e.key === "Enter") solve(); });
}

// -- the plan view ---------------------------------------------------------------------------

const P = { start: null, goal: null, view: null };

async function initPlan(defaults, maps) {
  const sel = $("#map");
  for (const m of maps) sel.append(el("option", { value: m, text: m }));
  sel.append(el("option", { value: "", text: "(uploaded)", disabled: "" }));
  sel.value = defaults.map;
  P.start = defaults.start.slice(0, 2); $("#start-heading").value = defaults.start[2];
  P.goal = defaults.goal.slice();
  sel.addEventListener("change", () => loadMap(sel.value));
  $("#map-file").addEventListener("change", async (e) => {
    const f = e.target.files[0];
    if (!f) return;
    let data;
    try { data = JSON.parse(await f.text()); } catch (err) { showPlanError(`${f.name}: not JSON (${err.message})`); return; }
    const r = await post("/api/map", { map: data });
    const body = await r.json();
    if (!r.ok) { showPlanError(body.error); return; }
    sel.value = ""; sel.options[sel.options.length - 1].textContent = `(uploaded: ${f.name})`;
    S.mapSpec = body; S.mapGeo = body; drawMap(); schedulePlan(0);
  });
  $("#start-heading").addEventListener("input", () => schedulePlan(150));
  $("#plan-svg").addEventListener("click", (e) => {
    if (!P.view) return;
    const pt = new DOMPoint(e.clientX, e.clientY).matrixTransform(P.view.getScreenCTM().inverse());
    const xy = [Math.round(pt.x), Math.round(pt.y)];
    if (document.querySelector("input[name=click]:checked").value === "start") {
      P.start = xy; document.querySelector("input[name=click][value=goal]").checked = true;
    } else P.goal = xy;
    drawMarks(); schedulePlan(0);
  });
  await loadMap(defaults.map);
}

async function loadMap(name) {
  const r = await fetch(`/api/maps/${encodeURIComponent(name)}`);
  const body = await r.json();
  if (!r.ok) { showPlanError(body.error); return; }
  S.mapSpec = name; S.mapGeo = body;
  drawMap(); schedulePlan(0);
}

function mapBox(geo) {
  let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
  for (const f of geo.features) for (const poly of polygons(f.geometry)) for (const ring of poly) for (const [x, y] of ring) {
    x0 = Math.min(x0, x); y0 = Math.min(y0, y); x1 = Math.max(x1, x); y1 = Math.max(y1, y);
  }
  if (!Number.isFinite(x0)) return [-500, -500, 4000, 2500];
  return [x0, y0, x1, y1];
}
const polygons = (g) => (g.type === "Polygon" ? [g.coordinates] : g.coordinates);
const ringPath = (ring) => "M" + ring.map(([x, y]) => `${x},${y}`).join("L") + "Z";

function drawMap() {
  const svg = $("#plan-svg");
  const [x0, y0, x1, y1] = mapBox(S.mapGeo);
  const pad = 0.03 * Math.max(x1 - x0, y1 - y0);
  // SVG y grows downwards: the drawing is flipped so +y is up, as on the table
  svg.setAttribute("viewBox", `${x0 - pad} ${-(y1 + pad)} ${x1 - x0 + 2 * pad} ${y1 - y0 + 2 * pad}`);
  svg.setAttribute("preserveAspectRatio", "xMidYMid meet");
  const g = svgEl("g", { transform: "scale(1,-1)", id: "plan-world" });
  const unit = Math.max(x1 - x0, y1 - y0) / 400;
  P.unit = unit;
  for (const f of S.mapGeo.features) {
    const bounds = f.properties && f.properties.role === "bounds";
    for (const poly of polygons(f.geometry)) g.append(svgEl("path", { d: poly.map(ringPath).join(""),
      fill: bounds ? "none" : "#9aa3ad", stroke: bounds ? "#555" : "#6b7480", "stroke-width": unit, "fill-rule": "evenodd" }));
  }
  // a 500 mm grid for scale
  for (let x = Math.ceil(x0 / 500) * 500; x <= x1; x += 500) g.append(svgEl("line", { x1: x, y1: y0, x2: x, y2: y1, stroke: "#e3e5e8", "stroke-width": unit * 0.6 }));
  for (let y = Math.ceil(y0 / 500) * 500; y <= y1; y += 500) g.append(svgEl("line", { x1: x0, y1: y, x2: x1, y2: y, stroke: "#e3e5e8", "stroke-width": unit * 0.6 }));
  g.append(svgEl("g", { id: "plan-body" }), svgEl("g", { id: "plan-live" }), svgEl("g", { id: "plan-marks" }));
  svg.replaceChildren(g);
  P.view = g;
  drawMarks();
  if (S.plan) drawPlan(S.plan);
  drawLive();
}

function drawMarks() {
  const g = $("#plan-marks");
  if (!g) return;
  const u = P.unit, h = THREE.MathUtils.degToRad(Number($("#start-heading").value) || 0);
  const [sx, sy] = P.start, L = 14 * u;
  g.replaceChildren(
    svgEl("path", { d: `M${sx + L * Math.cos(h)},${sy + L * Math.sin(h)}L${sx + 0.5 * L * Math.cos(h + 2.4)},${sy + 0.5 * L * Math.sin(h + 2.4)}` +
      `L${sx + 0.5 * L * Math.cos(h - 2.4)},${sy + 0.5 * L * Math.sin(h - 2.4)}Z`, fill: "#1f8a4c", id: "plan-start" }),
    svgEl("circle", { cx: P.goal[0], cy: P.goal[1], r: 6 * u, fill: "none", stroke: "#c53030", "stroke-width": 2.2 * u, id: "plan-goal" }),
    svgEl("circle", { cx: P.goal[0], cy: P.goal[1], r: 1.6 * u, fill: "#c53030" }));
  $("#plan-points").textContent = `start (${sx}, ${sy}) heading ${$("#start-heading").value}°  ·  goal (${P.goal[0]}, ${P.goal[1]})`;
}

let planTimer = null, planBusy = false, planWanted = null;
function schedulePlan(delay = 200) {
  clearTimeout(planTimer);
  planTimer = setTimeout(() => {
    planWanted = planRequest();
    if (!planBusy) pumpPlan(); else if (SLOW.plan) SLOW.plan.ctrl.abort();  // the newer plan replaces the one in flight
  }, delay);
}

function planRequest() {
  if (!S.valid || !S.mapSpec || !P.goal) return null;
  return { values: S.valid.values, map: S.mapSpec, start: [P.start[0], P.start[1], Number($("#start-heading").value) || 0],
    goal: P.goal.slice(), hash: S.valid.hash };
}

async function pumpPlan() {
  planBusy = true;
  while (planWanted) {
    const want = planWanted; planWanted = null;
    const job = beginSlow("plan", $("#plan-info"), "planning…");
    let r, body;
    try { r = await post("/api/plan", want, job.ctrl.signal); body = await r.json(); } catch (e) { endSlow("plan", job); continue; }
    if (!endSlow("plan", job) || planWanted) continue;  // cancelled, or a newer request is waiting
    $("#plan-info").classList.remove("stale");
    S.planReq = want;
    if (!r.ok) { S.plan = null; $("#plan-body").replaceChildren(); showPlanError(body.error); vd.planHash = want.hash; vd.plan = null; continue; }
    S.plan = body;
    writePermalink();
    vd.plan = body; vd.planRequest = want; vd.planHash = want.hash;
    drawPlan(body);
  }
  planBusy = false;
}

// For the tests: the page point (CSS pixels) of a map point in mm.
vd.planScreenPoint = (x, y) => {
  const p = new DOMPoint(x, y).matrixTransform(P.view.getScreenCTM());
  return [p.x, p.y];
};

function showPlanError(msg) { $("#plan-info").replaceChildren(el("div", { class: "err", text: msg })); }

function drawPlan(p) {
  const g = $("#plan-body");
  if (!g) return;
  const pts = p.centreline.map(([x, y]) => `${x},${y}`).join(" ");
  const u = P.unit;
  const wr = [];
  let k = 1;
  for (const s of p.steps) if (s.op === "wrinkle") {
    const [x, y] = p.centreline[k++];
    wr.push(svgEl("circle", { cx: x, cy: y, r: 4 * u, fill: s.side === "left" ? "#2f6fdb" : "#d97706", stroke: "#fff", "stroke-width": u, class: "wrinkle" }));
  }
  g.replaceChildren(
    svgEl("polyline", { points: pts, fill: "none", stroke: "#4f81bd", "stroke-opacity": 0.35, "stroke-width": p.body_width_mm,
      "stroke-linejoin": "round", "stroke-linecap": "round" }),
    svgEl("polyline", { points: pts, fill: "none", stroke: "#1d3f73", "stroke-width": 1.3 * u, id: "plan-centreline" }), ...wr);
  const info = $("#plan-info");
  info.replaceChildren(
    el("div", {}, el("b", { text: `length ${p.length_mm.toFixed(0)} mm · ${p.turns} turn${p.turns === 1 ? "" : "s"}` })),
    el("div", { class: "sum", text: `body ${p.body_width_mm.toFixed(1)} mm wide, wrinkles ≥ ${p.spacing_mm.toFixed(0)} mm apart; ` +
      `clearance ${p.min_clearance_mm === null ? "∞" : p.min_clearance_mm.toFixed(0) + " mm"}; planned in ${p.planning_time_ms.toFixed(0)} ms` }),
    el("div", { class: "sum", text: "wrinkles: ● left  ● right" }),
    el("ol", {}, ...p.steps.map((s) => el("li", { text: s.op === "grow" ? `grow ${s.length_mm.toFixed(1)} mm` : `wrinkle ${s.side}` }))));
  const legend = info.children[2];
  legend.innerHTML = 'wrinkles: <span style="color:#2f6fdb">●</span> left  <span style="color:#d97706">●</span> right';
}

// -- the 3D plan -------------------------------------------------------------------------------

// "3D plan" in the view selector: `vinedesign plan3d` over boxes (or an uploaded mesh), drawn in
// the same three.js scene as the device (which is hidden meanwhile): the obstacles see-through,
// the body as a tube of its radius round the centreline, start (green) and goal (red); orbit as
// for the device, and a section: everything beyond a plane (x, y or z = the slider's value) is
// cut away, so it shows whether the body passes in front of or behind a box.
const P3 = { group: null, doc: null, mesh: null };

function parseBoxes(text) {
  return text.split(";").map((t) => t.trim()).filter(Boolean).map((t) => t.split(",").map(Number));
}

function initPlan3d(defaults) {
  $("#p3-start").value = defaults.start.join(",");
  $("#p3-goal").value = defaults.goal.join(",");
  $("#p3-boxes").value = defaults.boxes.map((b) => b.join(",")).join("; ");
  $("#view-mode").addEventListener("change", () => setViewMode($("#view-mode").value));
  $("#p3-plan").addEventListener("click", runPlan3d);
  $("#p3-mesh").addEventListener("change", async (e) => {
    const f = e.target.files[0];
    if (!f) { P3.mesh = null; return; }
    const bytes = new Uint8Array(await f.arrayBuffer());
    let bin = "";
    for (let i = 0; i < bytes.length; i += 0x8000) bin += String.fromCharCode(...bytes.subarray(i, i + 0x8000));
    P3.mesh = { type: f.name.split(".").pop().toLowerCase(), base64: btoa(bin) };
  });
  for (const id of ["#p3-section", "#p3-cut"]) $(id).addEventListener("input", applySection);
}

function setViewMode(mode) {
  vd.viewMode = mode;
  const plan = mode === "plan3d";
  $("#plan3d-bar").hidden = !plan;
  for (const m of Object.values(V.meshes)) m.visible = !plan;
  if (P3.group) P3.group.visible = plan;
  $("#legend").hidden = plan; $("#check-bar").hidden = plan;
  if (plan && !P3.doc) runPlan3d();
  else if (plan) fitTo(P3.group);
  else { V.renderer.clippingPlanes = []; V.camera.near = 1; V.camera.far = 5000; V.camera.updateProjectionMatrix(); fitCamera(); }
  if (plan) applySection();
  render();
}

async function runPlan3d() {
  const nums = (t) => t.split(",").map((x) => Number(x.trim()));
  const req = { values: S.valid ? S.valid.values : {}, start: nums($("#p3-start").value), goal: nums($("#p3-goal").value),
    boxes: parseBoxes($("#p3-boxes").value), ...(P3.mesh ? { mesh: P3.mesh } : {}) };
  const info = $("#p3-info");
  const job = beginSlow("plan3d", info, "planning in 3D…");
  let r, body;
  try { r = await post("/api/plan3d", req, job.ctrl.signal); body = await r.json(); } catch (e) { endSlow("plan3d", job); return; }
  if (!endSlow("plan3d", job)) return;
  if (!r.ok) { info.replaceChildren(el("span", { class: "err", text: body.error })); return; }
  P3.doc = body; vd.plan3d = body; vd.plan3dHash = S.valid ? S.valid.hash : null;
  drawPlan3d(body);
  info.textContent = `length ${body.length_mm.toFixed(0)} mm · ${body.turns} wrinkle${body.turns === 1 ? "" : "s"} (${body.tapes.join(", ") || "none"}); ` +
    `clearance ${body.min_clearance_mm === null ? "∞" : body.min_clearance_mm.toFixed(0) + " mm"}`;
}

function drawPlan3d(doc) {
  if (P3.group) { P3.group.traverse((o) => { if (o.geometry) o.geometry.dispose(); if (o.material) o.material.dispose(); }); V.scene.remove(P3.group); }
  const g = new THREE.Group();
  g.name = "plan3d";
  const glass = () => new THREE.MeshStandardMaterial({ color: 0x8a939e, transparent: true, opacity: 0.35, depthWrite: false, side: THREE.DoubleSide });
  for (const ob of doc.obstacles) {
    let m;
    if (ob.kind === "box") {
      const size = ob.hi.map((h, i) => h - ob.lo[i]);
      m = new THREE.Mesh(new THREE.BoxGeometry(...size), glass());
      m.position.set(...ob.lo.map((l, i) => l + size[i] / 2));
    } else {
      const geo = new THREE.BufferGeometry();
      geo.setAttribute("position", new THREE.BufferAttribute(new Float32Array(ob.vertices.flat()), 3));
      geo.setIndex(ob.faces.flat()); geo.computeVertexNormals();
      m = new THREE.Mesh(geo, glass());
    }
    m.name = "obstacle";
    g.add(m);
  }
  const pts = doc.centreline.map((p) => new THREE.Vector3(...p));
  const path = new THREE.CurvePath();
  for (let i = 0; i + 1 < pts.length; i++) if (pts[i].distanceTo(pts[i + 1]) > 1e-6) path.add(new THREE.LineCurve3(pts[i], pts[i + 1]));
  const tube = new THREE.Mesh(new THREE.TubeGeometry(path, Math.max(8, 24 * path.curves.length), doc.body_radius_mm, 16, false),
    new THREE.MeshStandardMaterial({ color: 0x4f81bd, transparent: true, opacity: 0.6, side: THREE.DoubleSide }));
  tube.name = "body";
  g.add(tube, new THREE.Line(new THREE.BufferGeometry().setFromPoints(pts), new THREE.LineBasicMaterial({ color: 0x1d3f73 })));
  const dot = (p, c) => { const s = new THREE.Mesh(new THREE.SphereGeometry(doc.body_radius_mm * 0.6, 16, 12), new THREE.MeshStandardMaterial({ color: c })); s.position.copy(p); return s; };
  g.add(dot(pts[0], 0x1f8a4c), dot(new THREE.Vector3(doc.goal.x_mm, doc.goal.y_mm, doc.goal.z_mm), 0xc53030));
  P3.group = g;
  g.visible = vd.viewMode === "plan3d";
  V.scene.add(g);
  vd.plan3dDrawn = { obstacles: doc.obstacles.length, tube_segments: path.curves.length };
  fitTo(g);
  applySection();
}

function fitTo(obj) {
  const box = new THREE.Box3().setFromObject(obj);
  if (box.isEmpty()) return;
  const c = box.getCenter(new THREE.Vector3()), r = box.getSize(new THREE.Vector3()).length() / 2;
  V.camera.near = Math.max(1, r / 500); V.camera.far = r * 20; V.camera.updateProjectionMatrix();
  V.camera.position.copy(c).addScaledVector(new THREE.Vector3(-0.45, -0.8, 0.5).normalize(), r / Math.sin(THREE.MathUtils.degToRad(V.camera.fov / 2)) * 0.9);
  V.controls.target.copy(c); V.controls.update();
  const axis = $("#p3-section").value;
  if (axis !== "none") { const k = "xyz".indexOf(axis); $("#p3-cut").min = String(box.min.getComponent(k)); $("#p3-cut").max = String(box.max.getComponent(k)); }
  render();
}

// The section: a clipping plane keeping what lies below the slider's value along the chosen axis.
function applySection() {
  const axis = $("#p3-section").value;
  if (vd.viewMode !== "plan3d" || axis === "none" || !P3.group) { V.renderer.clippingPlanes = []; vd.section = null; render(); return; }
  const k = "xyz".indexOf(axis);
  const box = new THREE.Box3().setFromObject(P3.group);
  const cut = $("#p3-cut");
  cut.min = String(box.min.getComponent(k)); cut.max = String(box.max.getComponent(k));
  const at = Number(cut.value);
  const n = new THREE.Vector3(); n.setComponent(k, -1);
  V.renderer.clippingPlanes = [new THREE.Plane(n, at)];
  vd.section = { axis, at };
  render();
}

// -- a live run ------------------------------------------------------------------------------

// Following `vinedesign grow --log RUN.jsonl`: the page polls /api/live from the last offset
// (whole lines only) and draws, on the plan view, every plan (the first bold, each replan thin),
// the tracked tip (red dots; predicted-only positions as crosses) and the goal.
const LIVE = { path: null, offset: 0, plans: [], measures: [], start: null, end: null, timer: null, turns: 0 };
vd.live = LIVE;

function initLive() {
  $("#live-follow").addEventListener("click", () => {
    clearTimeout(LIVE.timer);
    Object.assign(LIVE, { path: $("#live-path").value, offset: 0, plans: [], measures: [], start: null, end: null, turns: 0 });
    pollLive();
  });
  $("#live-stop").addEventListener("click", () => { clearTimeout(LIVE.timer); LIVE.path = null; $("#live-info").textContent = "stopped"; });
}

async function pollLive() {
  const path = LIVE.path;
  if (!path) return;
  let body, r;
  try {
    r = await fetch(`/api/live?path=${encodeURIComponent(path)}&offset=${LIVE.offset}`);
    body = await r.json();
  } catch (e) { body = { error: e.message }; r = { ok: false }; }
  if (LIVE.path !== path) return;  // another log was chosen meanwhile
  if (!r.ok) { $("#live-info").replaceChildren(el("span", { class: "err", text: body.error })); }
  else {
    LIVE.offset = body.offset;
    for (const rec of body.records) {
      if (rec.kind === "start") LIVE.start = rec;
      else if (rec.kind === "plan" && rec.centreline) LIVE.plans.push(rec);
      else if (rec.kind === "measure") LIVE.measures.push(rec);
      else if (rec.kind === "turn") LIVE.turns++;
      else if (rec.kind === "end") LIVE.end = rec;
    }
    drawLive();
  }
  if (!LIVE.end) LIVE.timer = setTimeout(pollLive, 500);
}

function drawLive() {
  const g = $("#plan-live");
  if (!g) return;
  const u = P.unit;
  const line = (pts, attrs) => svgEl("polyline", { points: pts.map(([x, y]) => `${x},${y}`).join(" "), fill: "none", ...attrs });
  const items = LIVE.plans.map((p, i) => line(p.centreline, { stroke: "#7b3fbf", "stroke-width": (i === 0 ? 2.2 : 1) * u,
    "stroke-dasharray": `${6 * u} ${3 * u}`, "stroke-opacity": i === 0 ? 0.9 : 0.45, class: i === 0 ? "live-plan first" : "live-plan replan" }));
  for (const m of LIVE.measures) {
    if (m.source === "predicted") items.push(svgEl("path", { d: `M${m.x_mm - 4 * u},${m.y_mm - 4 * u}l${8 * u},${8 * u}m0,${-8 * u}l${-8 * u},${8 * u}`,
      stroke: "#7b3fbf", "stroke-width": u, class: "live-tip predicted" }));
    else items.push(svgEl("circle", { cx: m.x_mm, cy: m.y_mm, r: 3.5 * u, fill: "#d62728", class: "live-tip" }));
  }
  if (LIVE.start && LIVE.start.goal) items.push(svgEl("circle", { cx: LIVE.start.goal.x_mm, cy: LIVE.start.goal.y_mm,
    r: (LIVE.start.goal.tolerance_mm || 6 * u), fill: "none", stroke: "#d62728", "stroke-width": u, class: "live-goal" }));
  g.replaceChildren(...items);
  const n = LIVE.plans.length;
  $("#live-info").textContent = `${n} plan${n === 1 ? "" : "s"} (${Math.max(0, n - 1)} replan${n === 2 ? "" : "s"}), ` +
    `${LIVE.measures.length} tip measurement${LIVE.measures.length === 1 ? "" : "s"}, ${LIVE.turns} turn${LIVE.turns === 1 ? "" : "s"}` +
    (LIVE.end ? `; ended: ${LIVE.end.reached ? "reached the goal" : (LIVE.end.reason || "not reached")}` : "; running…");
}

// -- downloads and save ----------------------------------------------------------------------

async function download(url, extra = {}, signal = undefined) {
  const partial = $("#partial").checked && $("#preset").value;
  const r = await post(url, { values: S.valid ? S.valid.values : {}, ...(partial ? { preset: $("#preset").value } : {}), ...extra }, signal);
  if (!r.ok) { const b = await r.json(); setStatus(b.error.split("\n")[0], true); return; }
  const name = (r.headers.get("Content-Disposition") || "").match(/filename="([^"]+)"/)?.[1] || "download";
  const a = el("a", { href: URL.createObjectURL(await r.blob()), download: name });
  document.body.append(a); a.click(); a.remove();
}

function initDownloads() {
  $("#dl-toml").addEventListener("click", () => download("/api/download/design.toml"));
  $("#dl-build").addEventListener("click", async () => {
    const job = beginSlow("build", $("#status"), "building…");
    try { await download("/api/download/build.zip", {}, job.ctrl.signal); } catch (e) { endSlow("build", job); return; }
    if (endSlow("build", job)) setStatus("build downloaded");
  });
  $("#dl-controller").addEventListener("click", () => {
    const req = S.planReq && S.plan ? { map: S.planReq.map, start: S.planReq.start, goal: S.planReq.goal } : {};
    download("/api/download/controller.zip", req);
  });
  $("#save").addEventListener("click", async () => {
    const partial = $("#partial").checked && $("#preset").value;
    const r = await post("/api/save", { values: S.valid ? S.valid.values : {}, path: $("#save-path").value,
      ...(partial ? { preset: $("#preset").value } : {}) });
    const b = await r.json();
    if (r.ok) setStatus(`saved ${b.path} (design ${b.design_hash})`); else setStatus(b.error, true);
  });
}

// -- presets, the permalink, a calibration -------------------------------------------------

// A preset is a shipped design, offered as its changes from the served one: choosing it puts every
// control back to the file's value and applies those changes (validated like any other change).
function initPresets(presets) {
  S.presets = presets;
  const sel = $("#preset");
  sel.replaceChildren(...presets.map((p) => el("option", { value: p.name, text: p.name })));
  const served = presets.find((p) => p.hash === S.schema.design_hash);
  sel.value = served ? served.name : "";
  sel.addEventListener("change", () => applyPreset(sel.value));
}

function applyPreset(name) {
  const p = S.presets.find((q) => q.name === name);
  if (!p) return;
  for (const k of Object.keys(S.values)) S.values[k] = k in p.values ? p.values[k] : S.file[k];
  for (const k of Object.keys(S.values)) showControl(k);
  $("#preset").value = name;
  evaluate();
}

// The page's state in the URL's hash: the changed values, the preset, the state shown, the plan's
// start and goal. Written on every valid design (replaceState: no history entry per keystroke);
// opening the link restores it.
function permalinkState() {
  return { v: S.valid ? S.valid.values : changes(), preset: $("#preset").value || undefined, state: vd.state,
    start: P.start ? [...P.start, Number($("#start-heading").value) || 0] : undefined, goal: P.goal || undefined };
}
function writePermalink() {
  const hash = "#" + encodeURIComponent(JSON.stringify(permalinkState()));
  history.replaceState(null, "", hash);
  $("#permalink").href = location.href;
  vd.permalink = location.href;
}
function readPermalink() {
  if (location.hash.length < 2) return null;
  try {
    const st = JSON.parse(decodeURIComponent(location.hash.slice(1)));
    return st && typeof st === "object" ? st : null;
  } catch (e) { setStatus("the link's state is not readable; starting from the file", true); return null; }
}
function applyPermalink(st) {
  if (!st) return;
  if (st.preset && S.presets.some((p) => p.name === st.preset)) $("#preset").value = st.preset;
  if (st.v && typeof st.v === "object") for (const [k, v] of Object.entries(st.v)) if (k in S.values) { S.values[k] = v; showControl(k); }
  if (st.state && S.states.some((s) => s.name === st.state)) setState(st.state);
}

function initCalibration() {
  $("#cal-file").addEventListener("change", async (e) => {
    const f = e.target.files[0];
    if (!f) return;
    let data;
    try { data = JSON.parse(await f.text()); } catch (err) { setStatus(`${f.name}: not JSON (${err.message})`, true); return; }
    const prev = [S.calibration, S.calibrationName];
    S.calibration = data; S.calibrationName = f.name;
    const r = await post("/api/evaluate", { values: S.valid ? S.valid.values : {}, calibration: data, calibration_name: f.name });
    const body = await r.json();
    if (!r.ok) { [S.calibration, S.calibrationName] = prev; setStatus(body.error, true); $("#cal-info").textContent = "calibration refused"; return; }
    $("#cal-info").textContent = `calibrated by ${f.name} (${body.prediction.calibration.n_turns} turns; planar turn ${fmt(body.prediction.planar_turn_angle_deg)} deg)`;
    evaluate();
  });
  $("#cal-clear").addEventListener("click", () => { S.calibration = null; S.calibrationName = null; $("#cal-info").textContent = "uncalibrated"; $("#cal-file").value = ""; evaluate(); });
}

// -- start -----------------------------------------------------------------------------------

async function main() {
  vd.marks = { main: performance.now() };  // start-up phases (ms since navigation), for the benchmark
  const r = await fetch("/api/schema");
  S.schema = await r.json();
  $("#design-info").textContent = `${S.schema.design_source} (file design ${S.schema.design_hash})`;
  vd.marks.schema = performance.now();
  buildControls(S.schema.sections);
  vd.marks.controls = performance.now();
  init3d();
  vd.marks.init3d = performance.now();
  initStates(S.schema.states);
  initInverse();
  initDownloads();
  initPresets(S.schema.presets);
  initCalibration();
  initLive();
  initPlan3d(S.schema.plan3d_defaults);
  const link = readPermalink();
  applyPermalink(link);
  if (link && Array.isArray(link.start) && link.start.length === 3) { S.schema.plan_defaults.start = link.start; }
  if (link && Array.isArray(link.goal) && link.goal.length >= 2) { S.schema.plan_defaults.goal = link.goal; }
  await evaluate();
  vd.marks.evaluate = performance.now();
  await initPlan(S.schema.plan_defaults, S.schema.maps);
  vd.ready = true;
}

main();
