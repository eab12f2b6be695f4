"""How long each user-sized input takes at its limit, and how fast an input over it is refused.

Run: ``python benchmarks/bench_limits.py [--quick]``. Each case runs ``python -m vinedesign`` in a
fresh process (the figures include the start-up, about 1-2 s of CPU) and prints its wall and CPU
time and exit code; on a shared machine the CPU time is the figure to compare. Inputs are SYNTHETIC: grids of small boxes away from the path, repeated measurement rows, a
long label. The limits are :mod:`vinedesign.limits`; docs/limits.md quotes these figures.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vinedesign import limits  # noqa: E402


def run(label: str, argv: list[str], cwd: Path) -> None:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    t0, c0 = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
    p = subprocess.run([sys.executable, "-m", "vinedesign", *argv], cwd=cwd, env=env, capture_output=True, text=True)
    dt, c1 = time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (c1.ru_utime - c0.ru_utime) + (c1.ru_stime - c0.ru_stime)
    said = (p.stderr.strip().splitlines() or [""])[-1][:100]
    print(f"{label:<46} {dt:7.2f} s wall {cpu:6.2f} s CPU  exit {p.returncode}  {said}", flush=True)


def planar_map(n: int) -> dict:
    """``n`` 10 mm squares in rows at y >= 2000 mm, away from a plan along y = 0."""
    feats = []
    for i in range(n):
        x, y = (i % 100) * 40.0 - 2000.0, (i // 100) * 40.0 + 2000.0
        ring = [[x, y], [x + 10, y], [x + 10, y + 10], [x, y + 10], [x, y]]
        feats.append({"type": "Feature", "properties": {"role": "obstacle"},
                      "geometry": {"type": "Polygon", "coordinates": [ring]}})
    return {"type": "FeatureCollection", "features": feats}


def scene(n: int) -> dict:
    return {"boxes": [{"min_mm": [(i % 50) * 40.0 - 1000, (i // 50) * 40.0 + 2000, 0],
                       "max_mm": [(i % 50) * 40.0 - 990, (i // 50) * 40.0 + 2010, 10]} for i in range(n)]}


def measurements(rows: int) -> str:
    lines = ["sequence_id,turn_index,side,planar_angle_deg"]
    for k in range(rows):
        lines.append(f"s{k // 4},{k % 4 + 1},{'L' if k % 2 else 'R'},{21.0 + (k * 7919 % 100) / 50 - 1:.3f}")
    return "\n".join(lines) + "\n"


def main() -> None:
    quick = "--quick" in sys.argv
    with tempfile.TemporaryDirectory() as tmp:
        ws = Path(tmp)
        (ws / "map_at.json").write_text(json.dumps(planar_map(limits.MAX_MAP_OBSTACLES)))
        (ws / "map_over.json").write_text(json.dumps(planar_map(10_000)))
        (ws / "scene_at.json").write_text(json.dumps(scene(limits.MAX_SCENE_OBSTACLES)))
        (ws / "scene_over.json").write_text(json.dumps(scene(10_000)))
        (ws / "deep.json").write_text('{"boxes": ' + "[" * 50_000 + "]" * 50_000 + "}")
        (ws / "rows_at.csv").write_text(measurements(limits.MAX_MEASUREMENT_ROWS))
        (ws / "rows_over.csv").write_text(measurements(300_000))
        print(f"limits: {limits.MAX_MAP_OBSTACLES} map obstacles, {limits.MAX_SCENE_OBSTACLES} scene obstacles, "
              f"{limits.MAX_MEASUREMENT_ROWS} measurement rows, {limits.MAX_DESIGN_STRING_CHARS}-character strings, "
              f"chord error >= {limits.MIN_CHORD_ERROR_MM} mm")
        design, section = [], None
        for ln in (ROOT / "parts" / "two-tape-prototype.toml").read_text().splitlines():
            if ln.strip().startswith("["):
                section = ln.strip()
            if section == "[servo]" and ln.split("=")[0].strip() == "model":
                ln = 'model = "' + "x" * 1_000_000 + '"'
            design.append(ln)
        (ws / "big.toml").write_text("\n".join(design) + "\n")
        run("predict, servo.model of 1 MB (refused)", ["predict", "big.toml"], ws)
        run(f"plan, {limits.MAX_MAP_OBSTACLES} obstacles (at the limit)",
            ["plan", "--start", "0,0,0", "--goal", "1500,300", "--map", "map_at.json"], ws)
        run("plan, 10,000 obstacles (refused)", ["plan", "--start", "0,0,0", "--goal", "1500,300", "--map", "map_over.json"], ws)
        run(f"plan3d, {limits.MAX_SCENE_OBSTACLES} boxes (at the limit)",
            ["plan3d", "--start", "0,0,0,0", "--goal", "1000,0,300", "--scene", "scene_at.json"], ws)
        run("plan3d, 10,000 boxes (refused)", ["plan3d", "--start", "0,0,0,0", "--goal", "1000,0,300", "--scene", "scene_over.json"], ws)
        run("plan3d, scene nested 50,000 deep (refused)", ["plan3d", "--start", "0,0,0,0", "--goal", "1000,0,300", "--scene", "deep.json"], ws)
        run("plan3d --max-turns 100000 (refused)", ["plan3d", "--start", "0,0,0,0", "--goal", "1000,0,300", "--max-turns", "100000"], ws)
        run(f"calibrate, {limits.MAX_MEASUREMENT_ROWS:,} rows (at the limit)",
            ["calibrate", "--measurements", "rows_at.csv", "--out", "c.json"], ws)
        run("calibrate, 300,000 rows (refused)", ["calibrate", "--measurements", "rows_over.csv", "--out", "c.json"], ws)
        run("build --out with a 300-character name (refused)", ["build", "--out", "a" * 300], ws)
        if not quick:
            for chord in (0.05, limits.MIN_CHORD_ERROR_MM):
                run(f"check at print_fit.chord_error_mm={chord}", ["check", "--set", f"print_fit.chord_error_mm={chord}"], ws)


if __name__ == "__main__":
    main()
