"""Push time of a configuration plus a 200-step program, against the link's byte floor.

Runs the real firmware on the simulated board (MicroPython unix port, socket link) and prints
the measured push time next to two floors at a given baud rate (10 bits per byte, 8N1): the
payload alone (the documents' bytes) and every byte the push puts on the link both ways
(base64, framing, verify report, readback). The simulated link itself is not rate limited;
the floors are what a real UART at that baud rate would add.

    python benchmarks/bench_push.py [--baud 115200] [--repeat 5]
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmark this checkout, not an installed copy

from vinedesign.controller import config as C  # noqa: E402
from vinedesign.controller import push as P  # noqa: E402
from vinedesign.controller.link import Link  # noqa: E402
from vinedesign.controller.sim import SimBoard  # noqa: E402
from vinedesign.device import load_design  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baud", type=int, default=115200)
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    design = load_design("parts/two-tape-prototype.toml")
    cfg = C.build_config(design)
    steps = []
    for i in range(100):
        steps += [{"op": "grow", "length_mm": 40.0 + i % 7}, {"op": "wrinkle", "side": "left" if i % 2 else "right"}]
    prog = C.build_program({"steps": steps}, cfg)
    docs = {"config": C.dump(cfg), "program": C.dump(prog)}
    times, res = [], None
    with SimBoard() as board:
        for _ in range(a.repeat):
            with Link(board.address, timeout_s=5.0) as lk:
                res = P.push(lk, docs)
                times.append(res.seconds)
    payload = sum(len(d) for d in docs.values())
    floor_payload = payload * 10 / a.baud
    floor_link = res.link_bytes * 10 / a.baud
    med = statistics.median(times)
    print(f"documents: controller.json {len(docs['config'])} B, program.json {len(docs['program'])} B ({len(steps)} steps)")
    print(f"push on the simulated board: median {med * 1000:.0f} ms, min {min(times) * 1000:.0f} ms over {a.repeat} runs; "
          f"{res.frames} frames, {res.link_bytes} B on the link ({res.link_bytes / payload:.2f}x the payload)")
    print(f"floor at {a.baud} baud: payload {floor_payload * 1000:.0f} ms, all link bytes {floor_link * 1000:.0f} ms")
    print(f"estimated push over a {a.baud} baud UART: {(med + floor_link) * 1000:.0f} ms "
          f"= {(med + floor_link) / floor_payload:.1f}x the payload floor")


if __name__ == "__main__":
    main()
