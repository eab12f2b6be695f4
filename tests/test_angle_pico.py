"""Issue 22 on the emulated Pico: wrinkles at chosen angles, each one's inducer pulse in the PWM trace.

The emulator (rp2040js) reads each PWM slice's CC and DIV, so the trace holds the pulse the servo
sees; each wrinkle's must be the one its rotation needs, to the PWM's resolution.
"""

from __future__ import annotations

import copy

import pytest

from test_controller_pico import COUNTS_PER_S, MISSING, follow, hello, link, rows_since

from vinedesign.controller import config as C
from vinedesign.controller import push as P
from vinedesign.controller.link import crc32
from vinedesign.controller.pico import PicoBoard
from vinedesign.device import load_design
from vinedesign.model.angle import inducer_pulse_us

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def board(tmp_path_factory):
    if MISSING:
        pytest.skip(MISSING)
    trace = tmp_path_factory.mktemp("pico-angle") / "trace.jsonl"
    b = PicoBoard(deploy="image", trace=trace, counts_per_s=COUNTS_PER_S)
    b.start()
    yield b
    b.stop()


def test_each_wrinkle_pulse_in_the_trace_is_its_rotation_s(board):
    design = load_design(overrides=["wrinkle_inducer.rotation_min_deg=5"])
    cfg = copy.deepcopy(C.build_config(design))
    for st in cfg["wrinkle_cycle"][:4]:
        st["duration_ms"] = 30.0
    cfg["wrinkle_cycle"][4]["advance_mm"] = 8.0
    cfg["turn"]["min_wrinkle_spacing_mm"] = 15.0
    cfg["motion"]["growth_speed_mm_per_s"] = 60.0
    cfg["motion"]["feedforward_duty_pct"] = 60.0 / (COUNTS_PER_S * cfg["roller"]["mm_per_count"]) * 100
    cfg["limits"]["stall_timeout_ms"] = 150
    cfg["limits"]["link_timeout_ms"] = 2000
    rotations = [6.0, 14.0, 9.5]
    steps = [{"op": "grow", "length_mm": 12.0}]
    for i, r in enumerate(rotations):
        steps += [{"op": "wrinkle", "side": "left" if i % 2 else "right", "rotation_deg": r},
                  {"op": "grow", "length_mm": 9.0}]
    program = C.build_program({"steps": steps}, cfg)
    data = C.dump(program)
    hello(board, timeout_s=1200.0)
    mark = len(board.trace.read_text().splitlines())
    events = []
    with link(board, on_event=events.append) as lk:
        P.push(lk, {"config": C.dump(cfg), "program": data})
        lk.request("run", {"crc": crc32(data)})
        done = follow(lk, events)
    assert done["ev"] == "done", done
    pin = cfg["pins"]["servo_inducer"]
    seen = [r["v"] for r in rows_since(board, mark) if r["what"] == "duty_ns" and r["pin"] == pin and r["v"]]
    safe = round(cfg["servos"]["inducer"]["safe_us"] * 1000)
    lifted = []
    for v in seen:   # the inducer's lifted pulses in order, each episode once
        if abs(v - safe) > 1000 and (not lifted or abs(lifted[-1] - v) > 1000):
            lifted.append(v)
    want = [round(float(inducer_pulse_us(design, r)) * 1000) for r in rotations]
    assert len(lifted) == len(want), (lifted, want)
    for got, w in zip(lifted, want):
        assert abs(got - w) < 1000, (lifted, want)   # the PWM's resolution at 50 Hz (the existing pulse test's)
    logged = [e.get("inducer_ns") for e in events if e.get("ev") == "step" and e.get("op") == "wrinkle"]
    assert logged == want
