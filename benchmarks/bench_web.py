"""Benchmark: the design page's latency, measured in the browser (prints figures; not a test).

    python benchmarks/bench_web.py [--changes 60] [--design parts/two-tape-prototype.toml]

Starts ``vinedesign serve`` on a free loopback port, opens the page in Debian's chromium
(headless, WebGL on SwiftShader) with Playwright, and makes a sequence of single-value changes,
one at a time, cycling through keys that touch different numbers of parts:

* ``wrinkle_inducer.rotation_deg``: poses the arms; no part is rebuilt;
* ``wrinkle_inducer.support_arm_length_mm``: rebuilds the support arm;
* ``frame.wall_mm``: rebuilds the frame and the parts placed from it (9 parts);
* ``print_fit.clearance_mm``: read by almost every part (15 parts).

For each change the page records (``performance.now()``, in the page) the moment the control's
``input`` event fired, the moment the new prediction was on screen and the moment the new 3D was
drawn; the figures are the differences, median and 95th percentile, per key and over all.
Aim (issue 12): the prediction at once, the 3D within about 150 ms on the reference design.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import signal
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = "/usr/bin/chromium"

KEYS = {
    "wrinkle_inducer.rotation_deg": (15.0, 0.25),
    "wrinkle_inducer.support_arm_length_mm": (70.0, 0.5),
    "frame.wall_mm": (3.0, 0.05),
    "print_fit.clearance_mm": (0.2, 0.005),
}


def p95(xs: list[float]) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(0.95 * (len(xs) - 1))))]


def start_server(design: str | None) -> tuple[subprocess.Popen, str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    cmd = [sys.executable, "-m", "vinedesign", "serve", "--port", "0"] + ([design] if design else [])
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line: list[str] = []
    t = threading.Thread(target=lambda: line.append(proc.stdout.readline()), daemon=True)
    t.start()
    t.join(60)
    m = re.search(r"http://\S+/", line[0] if line else "")
    if not m:
        proc.kill()
        sys.exit(f"vinedesign serve did not start: {proc.stderr.read()}")
    return proc, m.group(0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--changes", type=int, default=60, help="number of value changes (default 60)")
    ap.add_argument("--design", default=None, help="design file (default: the reference design)")
    ap.add_argument("--inverse", type=int, default=3, help="inverse-box solves to time (default 3)")
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    proc, url = start_server(args.design)
    rows: list[dict] = []
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=["--enable-unsafe-swiftshader",
                                                                         "--use-angle=swiftshader"])
            page = browser.new_page(viewport={"width": 1600, "height": 1000})
            page.set_default_timeout(120000)
            load_start = os.getloadavg()[0]
            t0 = time.perf_counter()
            page.goto(url)
            page.wait_for_function("window.vd && vd.ready && vd.sceneHash && vd.checkHash", timeout=60000)
            load_s = time.perf_counter() - t0
            marks = page.evaluate("vd.marks")
            keys = list(KEYS)
            for i in range(args.changes + len(keys)):  # the first round warms the cache and the GPU up
                key = keys[i % len(keys)]
                start, step = KEYS[key]
                k = i // len(keys)  # every value new (no cache hit): start +1, -1, +2, -2, ... steps
                value = round(start + step * (1 + k // 2) * (1 if k % 2 == 0 else -1), 6)
                n = page.evaluate("vd.timings.length")
                page.evaluate("""([key, value]) => {
                    const input = document.querySelector(`input[data-key="${key}"]`);
                    input.value = String(value);
                    input.dispatchEvent(new Event("input", { bubbles: true }));
                }""", [key, value])
                page.wait_for_function(f"vd.timings.length > {n} && vd.timings[{n}].t_scene !== undefined",
                                       timeout=30000)
                t = page.evaluate(f"vd.timings[{n}]")
                built, phases = page.evaluate("[vd.sceneBuilt.length, vd.sceneTimes]")
                if i >= len(keys):
                    rows.append({"key": key, "prediction_ms": t["t_prediction"] - t["t_input"],
                                 "scene_ms": t["t_scene"] - t["t_input"], "built": built, **phases})
                # the page settles (check, plan) before the next change, as after a person's edit
                page.wait_for_function("vd.checkHash === vd.sceneHash && vd.planHash === vd.sceneHash && "
                                       "!document.querySelector('#plan-info').classList.contains('busy')",
                                       timeout=120000)
            load_changes = os.getloadavg()[0]
            # the inverse box, in the page's own measure: Solve clicked to the answer on screen
            page.evaluate("document.querySelector('#reset-all').click()")
            page.wait_for_function("vd.checkHash === vd.sceneHash", timeout=120000)
            inverse_ms = []
            for k in range(args.inverse):
                inverse_ms.append(page.evaluate("""async (target) => {
                    const t0 = performance.now();
                    document.querySelector('#inv-target').value = String(target);
                    document.querySelector('#inv-solve').click();
                    await new Promise((done) => { const iv = setInterval(() => {
                      if (!document.querySelector('#inv-result').classList.contains('busy')) { clearInterval(iv); done(); } }, 2); });
                    return performance.now() - t0; }""", 20 + 2 * k))
            browser.close()
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(15)

    print(f"design page latency, {len(rows)} changes after a warm-up round; python {platform.python_version()}, "
          f"{os.cpu_count()} cores, load average {load_start:.1f} at the start, {load_changes:.1f} after the changes; "
          f"first page load {load_s:.2f} s "
          f"(in the page: controls at {marks['controls']:.0f} ms, WebGL ready at {marks['init3d']:.0f} ms, first "
          f"prediction at {marks['evaluate']:.0f} ms)")
    print(f"{'key':<40} {'parts':>5} {'prediction ms':>22} {'3D drawn ms':>22}")
    print(f"{'':<40} {'built':>5} {'median':>10} {'p95':>11} {'median':>10} {'p95':>11}")

    def line(name: str, rs: list[dict]) -> None:
        pr = [r["prediction_ms"] for r in rs]
        sc = [r["scene_ms"] for r in rs]
        built = statistics.median(r["built"] for r in rs)
        print(f"{name:<40} {built:>5g} {statistics.median(pr):>10.1f} {p95(pr):>11.1f} "
              f"{statistics.median(sc):>10.1f} {p95(sc):>11.1f}")

    for key in KEYS:
        line(key, [r for r in rows if r["key"] == key])
    line("all", rows)
    print("3D update, median of its phases (request: sent to answered, of which server: validation, rebuild, "
          "assembly, encoding):")
    for key in KEYS:
        rs = [r for r in rows if r["key"] == key]
        med = {k: statistics.median(r[k] for r in rs) for k in ("request_ms", "server_ms", "parse_ms", "apply_ms",
                                                                "render_ms")}
        print(f"  {key:<40} " + ", ".join(f"{k[:-3]} {v:.1f}" for k, v in med.items()) + " ms")
    if inverse_ms:
        print(f"inverse box (in the page: Solve to the answer shown, {len(inverse_ms)} new targets, each with the "
              f"assembly check): median {statistics.median(inverse_ms):.0f} ms, max {max(inverse_ms):.0f} ms")


if __name__ == "__main__":
    main()
