"""Push time on the emulated Pico (real MicroPython RP2040 image under rp2040js), per kB of payload.

Prints, for a configuration plus a 200-step program: the push time in emulated seconds (the
board's own clock: what a real Pico at 125 MHz would take, flash timings aside, since the
emulated flash programs and erases at once) and in wall seconds (what the emulator costs on this
machine), beside the same push on the unix-port simulator and the USB full-speed floor (every
byte the push puts on the link at 12 Mbit/s). Then the largest program the device accepts
(32 kB): its push, and the heap its check needs on the board (measured in the REPL with the
collector held off, so the figure is the peak of one ``end``'s allocations).

    python benchmarks/bench_push_pico.py [--repeat 2] [--no-largest]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmark this checkout, not an installed copy

from vinedesign.controller import config as C  # noqa: E402
from vinedesign.controller import push as P  # noqa: E402
from vinedesign.controller.link import Link, LinkError  # noqa: E402
from vinedesign.controller.pico import PicoBoard, firmware_files, fs_image  # noqa: E402
from vinedesign.controller.sim import SimBoard  # noqa: E402
from vinedesign.design import load_design  # noqa: E402

USB_FS_BITS_PER_S = 12e6

HEAP_PROBE = """
import gc, json, vine_config as C, vine_proto as P
gc.collect()
total = gc.mem_free() + gc.mem_alloc()
cfg = C.check_config(json.loads(open('controller.json').read()))
gc.collect()
f1 = gc.mem_free()
gc.disable()
data = open('program.json', 'rb').read()
crc = P.crc32(data)
steps = C.check_program(json.loads(data), cfg)
f2 = gc.mem_free()
gc.enable()
del data
gc.collect()
f3 = gc.mem_free()
print(json.dumps({'heap': total, 'free_before': f1, 'peak_use': f1 - f2, 'kept': f1 - f3, 'free_after': f3, 'steps': len(steps)}))
"""


def hello(board, timeout_s=120.0):
    deadline = time.monotonic() + timeout_s
    with Link(board.address, timeout_s=3.0, retries=0) as lk:
        while True:
            try:
                return lk.hello()
            except LinkError:
                if time.monotonic() > deadline:
                    raise


def program(cfg, n_pairs, grow=lambda i: 120.0 + (i % 7) * 1.37):
    steps = []
    for i in range(n_pairs):
        steps += [{"op": "grow", "length_mm": grow(i)}, {"op": "wrinkle", "side": "left" if i % 2 else "right"}]
    return C.build_program({"steps": steps}, cfg)


def timed_push(board, docs, chunk=P.CHUNK):
    hello(board)
    with Link(board.address, timeout_s=10.0) as lk:
        e0, t0 = board.info()["t_ms"], time.perf_counter()
        res = P.push(lk, docs, chunk=chunk)
        wall = time.perf_counter() - t0
        emu = (board.info()["t_ms"] - e0) / 1000.0
    return emu, wall, res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--no-largest", action="store_true", help="skip the 32 kB program")
    a = ap.parse_args()
    cfg = C.build_config(load_design("parts/two-tape-prototype.toml"))
    docs = {"config": C.dump(cfg), "program": C.dump(program(cfg, 100))}
    kb = sum(len(d) for d in docs.values()) / 1000.0
    print(f"documents: controller.json {len(docs['config'])} B, program.json {len(docs['program'])} B (200 steps)")

    with SimBoard() as sim:
        times = []
        for _ in range(3):
            with Link(sim.address, timeout_s=5.0) as lk:
                times.append(P.push(lk, docs).seconds)
    unix = statistics.median(times)

    with PicoBoard() as board:
        runs = [timed_push(board, docs) for _ in range(a.repeat)]
        emu = statistics.median(r[0] for r in runs)
        wall = statistics.median(r[1] for r in runs)
        res = runs[-1][2]
        floor = res.link_bytes * 8 / USB_FS_BITS_PER_S
        print(f"emulated Pico: {emu:.2f} s emulated ({emu / kb * 1000:.0f} ms/kB), {wall:.1f} s wall "
              f"({wall / kb:.2f} s/kB, emulator at {emu / wall:.2f}x real time); {res.frames} frames, {res.link_bytes} B on the link")
        print(f"unix-port simulator: {unix:.3f} s ({unix / kb * 1000:.0f} ms/kB)")
        print(f"USB full-speed floor (12 Mbit/s, all link bytes): {floor * 1000:.1f} ms ({floor / kb * 1000:.2f} ms/kB)")

    if a.no_largest:
        return
    big = program(cfg, 500, grow=lambda i: 120.0 + (i % 97) * 0.0123)
    data = C.dump(big)
    n = 500
    while len(data) > 32768:
        n -= 1
        big = program(cfg, n, grow=lambda i: 120.0 + (i % 97) * 0.0123)
        data = C.dump(big)
    with PicoBoard() as board:
        emu, wall, res = timed_push(board, {"config": docs["config"], "program": data}, chunk=384)
        print(f"largest program: {2 * n} steps, {len(data)} B; push with its configuration {emu:.2f} s emulated, "
              f"{wall:.1f} s wall")
        board.reset()
        board.wait_event("boot")
        t0 = time.perf_counter()
        info = hello(board)
        print(f"boot with it: first reply after {time.perf_counter() - t0:.1f} s wall; free heap (collected) {info['mem_free']} B")
    with tempfile.TemporaryDirectory() as tmp:
        files = {k: v for k, v in firmware_files().items() if k != "main.py"}  # the REPL stays free
        files.update({"controller.json": docs["config"], "program.json": data})
        flash = Path(tmp) / "fs.img"
        flash.write_bytes(fs_image(files))
        with PicoBoard(flash=flash, deploy=None) as board:
            r = subprocess.run([sys.executable, "-m", "mpremote", "connect", board.address, "exec", HEAP_PROBE],
                               capture_output=True, text=True, timeout=600)
            line = [x for x in r.stdout.splitlines() if x.startswith("{")]
            if not line:
                print(f"heap probe failed: {r.stdout} {r.stderr}")
                return
            h = json.loads(line[-1])
            print(f"heap on the board: {h['heap']} B; checking the largest program allocates {h['peak_use']} B at its peak "
                  f"with {h['free_before']} B free before it; keeps {h['kept']} B (the steps); {h['free_after']} B free after")


if __name__ == "__main__":
    main()
