"""The firmware on an emulated Raspberry Pi Pico: the real MicroPython v1.28.0 RPI_PICO image under
rp2040js (controller/pico/harness.mjs), 32-bit floats, littlefs on an emulated SPI NOR flash, USB CDC.

Two boards serve the module: one deployed as a user does it (blank flash, ``mpremote`` copies over
the serial link) that runs the motion tests, one started from a littlefs image made on the host.
The emulator runs at about a fifth of real time, so timings in the test configuration are short.
These tests fail (never skip) in CI when node, rp2040js or the image is missing; outside CI they
skip, saying why.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from vinedesign.controller import config as C
from vinedesign.controller import push as P
from vinedesign.controller.link import PROTOCOL_VERSION, DeviceError, Link, LinkError, crc32
from vinedesign.controller.pico import PicoBoard, fs_files, node_command, pico_dir
from vinedesign.controller.sim import SimError
from vinedesign.device import derive, load_design

#: Real-time boards, emulators, external tools: outside the fast loop (python -m pytest -m "not slow").
pytestmark = pytest.mark.slow

try:
    node_command()
    pico_dir()
    import littlefs  # noqa: F401
    MISSING = None
except (SimError, ImportError) as e:
    MISSING = str(e)

if MISSING and not os.environ.get("CI"):
    pytest.skip(f"emulated Pico unavailable: {MISSING}", allow_module_level=True)

COUNTS_PER_S = 13906


def test_emulator_is_installed():
    assert MISSING is None, MISSING


@pytest.fixture(scope="module")
def design():
    return load_design("parts/two-tape-prototype.toml")


@pytest.fixture(scope="module")
def real_config(design):
    return C.build_config(design)


@pytest.fixture(scope="module")
def fast_config(real_config):
    """The reference configuration with short timings, a short advance and spacing (emulated time is slow)."""
    cfg = copy.deepcopy(real_config)
    for st in cfg["wrinkle_cycle"][:4]:
        st["duration_ms"] = 30.0
    cfg["wrinkle_cycle"][4]["advance_mm"] = 8.0
    cfg["turn"]["min_wrinkle_spacing_mm"] = 15.0
    cfg["motion"]["growth_speed_mm_per_s"] = 60.0
    cfg["motion"]["feedforward_duty_pct"] = 60.0 / (COUNTS_PER_S * cfg["roller"]["mm_per_count"]) * 100
    cfg["limits"]["stall_timeout_ms"] = 150
    cfg["limits"]["link_timeout_ms"] = 2000
    return cfg


def hello(board: PicoBoard, timeout_s: float = 300.0) -> dict:
    """Greet the board once its firmware answers (it compiles the firmware at every boot).

    One connection, hello repeated: reconnecting would drop a reply on its way. The limit is
    generous: the emulator's speed depends on the machine's load (a boot is ~1.3 s emulated).
    """
    deadline = time.monotonic() + timeout_s
    lk = None
    try:
        while True:
            try:
                if lk is None:
                    lk = Link(board.address, timeout_s=2.0, retries=0, client=CLIENT)
                return lk.hello()
            except (LinkError, OSError) as e:
                if time.monotonic() > deadline:
                    raise
                if lk is not None and ("failed" in str(e) or isinstance(e, OSError)):
                    lk.close()  # the harness closed the port (a reboot): connect again
                    lk = None
                time.sleep(0.1)
    finally:
        if lk is not None:
            lk.close()


#: One client id for every link of these tests: a reconnect after a cut is the same writer, so the
#: board's writer lease (300 ms, emulated) does not make it wait (the lease has its own unix-port test).
CLIENT = "pico-tests"


def active_pair(files: dict) -> dict:
    """The active pair's documents in a board's filesystem (``pair.json`` names them; firmware 0.1's
    ``controller.json`` / ``program.json`` without a pointer)."""
    if "pair.json" not in files:
        return {"config": files.get("controller.json"), "program": files.get("program.json")}
    pair = json.loads(files["pair.json"])["active"] or {}
    return {doc: (files.get(entry[0]) if entry else None) for doc, entry in pair.items()}


def link(board: PicoBoard, **kw) -> Link:
    """A link with its session opened."""
    kw.setdefault("client", CLIENT)
    lk = Link(board.address, timeout_s=kw.pop("timeout_s", 3.0), **kw)
    lk.hello()
    return lk


def program_200(cfg):
    steps = []
    for i in range(100):
        steps += [{"op": "grow", "length_mm": 120.0 + (i % 7) * 1.37}, {"op": "wrinkle", "side": "left" if i % 2 else "right"}]
    return C.build_program({"steps": steps}, cfg)


@pytest.fixture(scope="module")
def user_board(tmp_path_factory):
    """A blank Pico, the firmware deployed with mpremote as controller/README.md says."""
    trace = tmp_path_factory.mktemp("pico") / "trace.jsonl"
    b = PicoBoard(deploy="mpremote", trace=trace, counts_per_s=COUNTS_PER_S)
    b.start()
    yield b
    b.stop()


@pytest.fixture(scope="module")
def image_board():
    b = PicoBoard(deploy="image")
    b.start()
    yield b
    b.stop()


# -- deployment, greeting ----------------------------------------------------------------
def test_mpremote_deployment_puts_the_firmware_files_on_the_board(user_board):
    info = hello(user_board)
    assert info["state"] == "unconfigured" and info["fw"] == "0.1.0" and info["proto"] == PROTOCOL_VERSION
    files = user_board.filesystem()
    fw = Path("controller")
    for name in ("main.py", "vine_proto.py", "vine_config.py", "vine_store.py", "vine_robot.py"):
        assert files[name] == (fw / name).read_bytes(), name
    # The unique id is the one the emulated flash chip answers to command 0x4B.
    assert info["board"] == "e6614104035a5a5a"
    print(f"mpremote deployment took {user_board.deploy_seconds:.1f} s wall")


def test_hello_and_status_from_an_image_board(image_board):
    info = hello(image_board)
    assert info["state"] == "unconfigured" and info["config_crc"] is None and info["program_crc"] is None
    assert info["max_bytes"] == {"config": 16384, "program": 32768} and info["max_chunk"] == 384
    with link(image_board) as lk:
        st = lk.request("status")
    assert st["schema"] == {"config": 1, "program": 1}
    assert 100_000 < st["mem_free"] < 264 * 1024  # within the RP2040's 264 kB of RAM


# -- push, readback, reboot, float32 ---------------------------------------------------------
def f32(x):
    return np.float32(x)


def ulps(a, b):
    """Distance in float32 units in the last place."""
    ia, ib = (int(np.array([f32(v)]).view(np.int32)[0]) for v in (a, b))
    return abs(ia - ib)


def board_us_to_ns(us):
    """vine_config.us_to_ns on the board: int(us * 1000.0 + 0.5) in single precision."""
    return int(f32(f32(us) * f32(1000.0)) + f32(0.5))


def board_counts(mm, mpc):
    """vine_config.mm_to_counts on the board: int(mm / mpc + 0.5) in single precision."""
    return int(f32(f32(mm) / f32(mpc)) + f32(0.5))


def test_push_of_config_and_200_step_program_survives_a_reboot_and_applies_float32_values(image_board, real_config):
    cfg = real_config
    prog = program_200(cfg)
    cfg_b, prog_b = C.dump(cfg), C.dump(prog)
    with link(image_board, timeout_s=5.0) as lk:
        res = P.push(lk, {"config": cfg_b, "program": prog_b})  # ends with a readback of each
        assert res.crcs == {"config": crc32(cfg_b), "program": crc32(prog_b)}
    files = image_board.filesystem()
    active = active_pair(files)
    assert active["config"] == cfg_b and active["program"] == prog_b
    image_board.reset()
    image_board.wait_event("boot")
    info = hello(image_board)
    assert info["config_crc"] == crc32(cfg_b) and info["config_source"] == "active"
    assert info["program_crc"] == crc32(prog_b) and info["program_problem"] is None
    with link(image_board, timeout_s=5.0) as lk:
        applied = lk.request("values", {"doc": "config"})["apply"]
        steps = lk.request("values", {"doc": "program"})["apply"]["steps"]
    assert len(steps) == 200
    # Float32: what the board applies, against the host's computation in single precision.
    for name, sv in cfg["servos"].items():
        assert applied["servo_duty_ns"][name]["safe"] == board_us_to_ns(sv["safe_us"]) == round(sv["safe_us"] * 1000)
        for side in ("left", "right"):
            for k, us in sv[side].items():
                got = applied["servo_duty_ns"][name][side][k[:-3]]
                assert got == board_us_to_ns(us) == round(us * 1000), (name, side, k)
    mpc = cfg["roller"]["mm_per_count"]
    # MicroPython's float parser is not correctly rounded: it may land one unit in the last place
    # from the nearest float32 (mm_per_count 0.014043792662859452 -> 0x3c6617ef, nearest 0x3c6617f0).
    for got, want in ((applied["mm_per_count"], mpc), (applied["planar_turn_angle_deg"], cfg["turn"]["planar_turn_angle_deg"]),
                      (applied["min_wrinkle_spacing_mm"], cfg["turn"]["min_wrinkle_spacing_mm"])):
        assert ulps(got, want) <= 1, (got, want)
    board_mpc = applied["mm_per_count"]
    adv = cfg["wrinkle_cycle"][4]["advance_mm"]
    assert applied["cycle"][4][2] == board_counts(adv, board_mpc) == round(adv / mpc)
    changed = []
    for st, got in zip(prog["steps"], steps):
        if st["op"] == "grow":
            assert abs(got[1] - board_counts(st["length_mm"], board_mpc)) <= 0, st
            if got[1] != round(st["length_mm"] / mpc):
                changed.append((st["length_mm"], got[1], round(st["length_mm"] / mpc)))
        else:
            assert got == ["wrinkle", st["side"]]
    # No count of this program differs from the host's double-precision rounding.
    assert changed == []


# -- memory ------------------------------------------------------------------------------
def test_heap_after_the_200_step_program_is_loaded(image_board):
    # The largest program (32 kB, 660 steps) takes minutes here: benchmarks/bench_push_pico.py
    # pushes it and measures the heap its check needs. This is the test suite's smaller variant.
    info = hello(image_board)
    assert info["program_crc"] is not None
    with link(image_board) as lk:
        st = lk.request("status")
    print(f"free heap with the 200-step program loaded: {info['mem_free']} B collected; "
          f"lowest after a command {st['mem_free_low']} B (garbage not collected)")
    assert info["mem_free"] > 100_000


# -- running ----------------------------------------------------------------------------
def rows_since(board, mark):
    return [json.loads(x) for x in board.trace.read_text().splitlines()[mark:]]


def follow(lk, events, limit_s=600.0):
    # wall seconds: generous, the emulator's speed depends on the machine's load
    deadline = time.monotonic() + limit_s
    while time.monotonic() < deadline:
        lk.poll_events(0.1)
        if events and events[-1]["ev"] in ("done", "fault"):
            return events[-1]
        lk.request("ping")
    raise AssertionError(f"no end: {events[-3:]}")


def test_whole_program_run_matches_program_and_configuration(user_board, fast_config):
    cfg = fast_config
    steps = [{"op": "grow", "length_mm": 12.0}, {"op": "wrinkle", "side": "left"}, {"op": "grow", "length_mm": 9.0},
             {"op": "wrinkle", "side": "right"}, {"op": "grow", "length_mm": 5.0}]
    data = C.dump(C.build_program({"steps": steps}, cfg))
    hello(user_board)
    mark = len(user_board.trace.read_text().splitlines())
    c0 = user_board.info()["count"]
    events = []
    with link(user_board, on_event=events.append) as lk:
        P.push(lk, {"config": C.dump(cfg), "program": data})
        lk.request("run", {"crc": crc32(data)})
        done = follow(lk, events)
    assert done["ev"] == "done", done
    mpc = cfg["roller"]["mm_per_count"]
    adv = cfg["wrinkle_cycle"][4]["advance_mm"]
    true_mm = (user_board.info()["count"] - c0) * mpc
    planned = 12.0 + 9.0 + 5.0 + 2 * adv
    # The encoder the harness turned is what the board counted, and it is the program's length.
    # The harness reads the duty once per emulated millisecond, so the edges of the last
    # millisecond (60 mm/s: 0.06 mm) may still come after the board's done event. The board's
    # figure is float32 printed to 5 decimals: 42.13138 for a true 42.131378 is not a shortfall.
    assert -1e-5 <= true_mm - done["grown_mm"] <= 0.06 + 2 * mpc
    assert true_mm == pytest.approx(planned, abs=0.3)
    assert done["wrinkles"] == 2
    # The servo pulse widths, as the PWM hardware made them, step through the configured cycle.
    seq, motor_in = servo_episodes(rows_since(user_board, mark), cfg, ["left", "right"])
    assert "other" not in seq, seq
    assert seq[0] == "safe" and seq.count("safe") >= 3, seq
    assert [s for s in seq if s.startswith("compensate")] == ["compensate-left", "compensate-right"], seq
    assert motor_in <= {"safe", "retract-left", "retract-right"}, motor_in


def test_pulse_widths_are_the_configured_ones_to_the_pwm_resolution(user_board, fast_config):
    # The harness reads CC and DIV of each PWM slice: the pulse the servo sees.
    hello(user_board)
    rows = [json.loads(x) for x in user_board.trace.read_text().splitlines()]
    pins = fast_config["pins"]
    seen = {r["v"] for r in rows if r["what"] == "duty_ns" and r["pin"] == pins["servo_inducer"] and r["v"]}
    want = {round(fast_config["servos"]["inducer"][s][k] * 1000) for s in ("left", "right")
            for k in ("induce_us", "compensate_us")} | {round(fast_config["servos"]["inducer"]["safe_us"] * 1000)}
    for w in want:
        assert min(abs(w - v) for v in seen) < 1000, (w, sorted(seen))


def test_spacing_and_stall_faults(user_board, fast_config):
    cfg = fast_config
    hello(user_board)
    events = []
    with link(user_board, on_event=events.append) as lk:
        P.push(lk, {"config": C.dump(cfg)})
        lk.request("grow", {"mm": cfg["turn"]["min_wrinkle_spacing_mm"] + 1.0})  # whatever ran before
        assert follow(lk, events)["ev"] == "done"
        events.clear()
        lk.request("wrinkle", {"side": "left"})
        assert follow(lk, events)["ev"] == "done"
        with pytest.raises(DeviceError) as e:
            lk.request("wrinkle", {"side": "right"})  # only the advance was fed since
        assert e.value.code == 29 and "grow at least" in e.value.msg
        user_board.stall(True)
        try:
            events.clear()
            lk.request("grow", {"mm": 20.0})
            fault = follow(lk, events)
        finally:
            user_board.stall(False)
        assert fault["ev"] == "fault" and fault["code"] == 24, fault
        st = lk.request("status")
        assert st["state"] == "idle" and st["last_fault"]["code"] == 24



#: The fast four-tape cycle: the top tapes' advance and the bottom station's stagger, shortened
#: like ``fast_config``'s (the real ones, 118 mm and 143 mm, would take minutes of emulated feed).
FAST_ADVANCE_MM, FAST_FOLD_OFFSET_MM, FAST_DY_MM = 8.0, 4.0, 6.0


@pytest.fixture(scope="module")
def four_tape_fast():
    """The four-tape design's configuration with ``fast_config``'s timings, and the device's wrinkle
    cycle with the same shortened advance, fold offset and stagger (the program is built from it)."""
    design = load_design("vinedesign/designs/four-tape.toml")
    cfg = C.build_config(design)
    for st in cfg["wrinkle_cycle"][:4]:
        st["duration_ms"] = 30.0
    cfg["wrinkle_cycle"][4].update(advance_mm=FAST_ADVANCE_MM, fold_offset_mm=FAST_FOLD_OFFSET_MM)
    cycle = dataclasses.replace(derive(design).cycle, advance_mm=FAST_ADVANCE_MM, fold_offset_mm=FAST_FOLD_OFFSET_MM,
                                durations_ms=(30.0,) * 4,
                                station_offsets_mm=tuple((t, FAST_DY_MM) for t, _ in derive(design).cycle.station_offsets_mm))
    for tape, row in cfg["tapes"].items():
        if "advance_mm" in row:
            row.update(advance_mm=cycle.advance_of(tape), station_offset_mm=cycle.station_offset_of(tape))
    cfg["turn"]["min_wrinkle_spacing_mm"] = cycle.min_spacing_mm  # as vinedesign writes it
    cfg["motion"]["growth_speed_mm_per_s"] = 60.0
    cfg["motion"]["feedforward_duty_pct"] = 60.0 / (COUNTS_PER_S * cfg["roller"]["mm_per_count"]) * 100
    cfg["limits"]["stall_timeout_ms"] = 150
    cfg["limits"]["link_timeout_ms"] = 2000
    return cfg, cycle


def servo_episodes(rows, cfg, tapes):
    """The trace's servo states in time, each one of ``{state}-{tape}`` or ``safe`` (``other`` when
    the six pulse widths match no configured state of a wrinkle on one of ``tapes``), and the states
    the motor ran in. The two tapes of a set share their inducer pulse: induce and bond of a wrinkle
    on either read as the first of ``tapes`` on that set; compensate tells them apart.

    A state of a wrinkle on a tape: the tape's inducer servo and compensation servo (controller.json
    ``tapes``) at their pulse for that state, every other servo of both sets at its safe pulse."""
    pins = cfg["pins"]
    names = tuple(cfg["servos"])
    pin_name = {pins["servo_" + n]: n for n in names}
    safe = tuple(round(cfg["servos"][n]["safe_us"] * 1000) for n in names)
    states = {}
    for tape in tapes:
        moving = (cfg["tapes"][tape]["inducer_servo"], cfg["tapes"][tape]["compensation_servo"])
        for st in ("compensate", "induce", "bond", "retract"):
            key = tuple(round(cfg["servos"][n][tape][st + "_us"] * 1000) if n in moving else s for n, s in zip(names, safe))
            states.setdefault(key, f"{st}-{tape}")
    states[safe] = "safe"
    cur = dict(zip(names, safe))
    timeline, motor_at = [], []  # (t_ms, state) after each emulated millisecond's changes; motor starts
    by_t = {}
    for r in rows:
        by_t.setdefault(r["t_ms"], []).append(r)
    for t in sorted(by_t):
        for r in by_t[t]:
            if r["what"] == "duty_ns" and r["pin"] in pin_name:
                cur[pin_name[r["pin"]]] = r["v"]
            if r["pin"] == pins["motor_pwm"] and r["what"] == "duty_u16" and r["v"] > 0:
                motor_at.append(t)
        # PWM resolution: 8 ns steps at 125 MHz times the divider MicroPython picks at 50 Hz (~38)
        near = [k for k in states if all(abs(a - b) <= 1000 / 125 * 40 for a, b in zip(k, (cur[n] for n in names)))]
        timeline.append((t, states[near[0]] if near else "other"))
    # The firmware sets the six servos one after another (about half a millisecond of emulated
    # time): a mixed pose that lasts no more than the next millisecond's sample is that update
    # straddling a sample, not a state.
    kept = [(t, st) for i, (t, st) in enumerate(timeline)
            if not (st == "other" and i + 1 < len(timeline) and timeline[i + 1][0] - t <= 1)]
    seq, motor_in = ["safe"], set()
    for _, st in kept:
        if st != seq[-1]:
            seq.append(st)
    for tm in motor_at:  # the state the motor started in: the last kept one before its millisecond
        before = [st for t, st in kept if t < tm]
        motor_in.add(before[-1] if before else "safe")
    return seq, motor_in


def test_four_tape_program_drives_each_inducer_set_only_for_its_own_tapes(user_board, four_tape_fast):
    cfg, cycle = four_tape_fast
    tapes = ["lower_left", "left"]
    bounds = cycle.segment_bounds_mm(tapes)
    segments = [b + 4.0 for b in bounds]
    steps = cycle.program_steps_tapes(segments, tapes)
    assert [st["op"] for st in steps] == ["grow", "wrinkle", "grow", "wrinkle", "grow"], steps
    data = C.dump(C.build_program({"steps": steps}, cfg))
    t0 = time.monotonic()
    hello(user_board)
    events = []
    with link(user_board, on_event=events.append) as lk:
        P.push(lk, {"config": C.dump(cfg), "program": data})
        t_push = time.monotonic()
        # from here: the run (applying the configuration re-creates the outputs, through no pulse)
        mark = len(user_board.trace.read_text().splitlines())
        c0 = user_board.info()["count"]
        lk.request("run", {"crc": crc32(data)})
        done = follow(lk, events)
        t_run = time.monotonic()
        st = lk.request("status")
    assert done["ev"] == "done", done
    assert done["wrinkles"] == 2
    # The feed: the grows plus each wrinkle's own advance (the bottom tape's is dy longer).
    mpc = cfg["roller"]["mm_per_count"]
    planned = sum(s["length_mm"] for s in steps if s["op"] == "grow") + sum(cycle.advance_of(t) for t in tapes)
    assert planned == pytest.approx(cycle.fed_mm(steps))
    true_mm = (user_board.info()["count"] - c0) * mpc
    assert -1e-5 <= true_mm - done["grown_mm"] <= 0.06 + 2 * mpc
    assert true_mm == pytest.approx(planned, abs=0.3)
    assert abs(true_mm - (planned - FAST_DY_MM)) > 5.0  # not the top tapes' advance for the bottom wrinkle
    # The servos: each set moves through the cycle only for its own tape's wrinkle, in the
    # program's order, at the configured pulse widths; the rollers turn with every arm retracted.
    seq, motor_in = servo_episodes(rows_since(user_board, mark), cfg, tapes)
    assert "other" not in seq, seq
    moved = [s for s in seq if s != "safe"]
    assert [s.split("-")[0] for s in moved if s.endswith("-lower_left")] == ["compensate", "induce"], seq
    assert [s.split("-")[0] for s in moved if s.endswith("-left")] == ["compensate", "induce"], seq
    order = [s.split("-", 1)[1] for s in moved]
    assert order == sorted(order, key=tapes.index) and set(order) == set(tapes), seq
    assert motor_in <= {"safe"}, motor_in
    # The pins that left their safe pulse: each wrinkle's inducer and compensation servo, the
    # bottom set's on GP3 and GP11 (compensation_lower_right presses during a lower_left wrinkle).
    pins = cfg["pins"]
    safe_ns = {pins["servo_" + n]: round(sv["safe_us"] * 1000) for n, sv in cfg["servos"].items()}
    left_safe = {r["pin"] for r in rows_since(user_board, mark) if r["what"] == "duty_ns" and r["pin"] in safe_ns
                 and abs(r["v"] - safe_ns[r["pin"]]) > 1000 / 125 * 40}
    want = {pins["servo_" + cfg["tapes"][t][k]] for t in tapes for k in ("inducer_servo", "compensation_servo")}
    assert left_safe == want == {3, 11, pins["servo_inducer"], pins["servo_compensation_right"]}, (left_safe, want)
    # Memory: with the six servos and the four-tape tables (the lowest figure is garbage not yet
    # collected, printed only: MicroPython collects when an allocation would fail).
    info = hello(user_board)
    print(f"four-tape run: {true_mm:.2f} mm fed (planned {planned:.2f}), {time.monotonic() - t0:.1f} s wall "
          f"(push {t_push - t0:.1f} s, run {t_run - t_push:.1f} s); "
          f"free heap {info['mem_free']} B collected, lowest {st['mem_free_low']} B")
    assert info["mem_free"] > 100_000


# -- cuts --------------------------------------------------------------------------------
def other(cfg):
    c = copy.deepcopy(cfg)
    c["motion"]["growth_speed_mm_per_s"] = 55.5
    return c


class CutLink(Link):
    """A link whose connection is cut (socket closed) after ``cut_after`` requests."""

    cut_after = 10**9

    def request(self, kind, args=None, timeout_s=None):
        if self.stats.frames >= self.cut_after:
            self.close()
            raise LinkError("cut")
        return super().request(kind, args, timeout_s)


def test_connection_cut_after_each_kind_of_frame_leaves_old_or_new_config(image_board, real_config):
    # A representative set of cut points (each kind of frame up to the commit); the frames after
    # the commit only read back. tests/test_controller_firmware.py cuts after every frame on the
    # unix port.
    a, b = C.dump(real_config), C.dump(other(real_config))
    with link(image_board) as lk:
        P.push(lk, {"config": a}, chunk=384)
        f0 = lk.stats.frames
        P.push(lk, {"config": b}, chunk=384)
        kinds = lk.stats.kinds
    n = 1 + kinds["begin"] // 2 + kinds["data"] // 2 + 3 + 1  # hello begin data.. end verify commit read
    n_data = kinds["data"] // 2
    # hello, begin, a middle data frame, end, verify, commit
    cuts = sorted({1, 2, 2 + n_data // 2, n - 3, n - 2, n - 1})
    current = b
    outcomes = []
    for k in cuts:
        new = a if current == b else b
        lk = CutLink(image_board.address, timeout_s=3.0, client=CLIENT)
        lk.cut_after = k
        try:
            P.push(lk, {"config": new}, chunk=384)
        except LinkError:
            pass
        finally:
            lk.close()
        info = hello(image_board)
        assert info["config_crc"] in (crc32(a), crc32(b)), k
        assert info["config_source"] == "active"
        current = a if info["config_crc"] == crc32(a) else b
        outcomes.append("new" if current == new else "old")
    # Cut before the commit: the old document; after it: the new one.
    assert outcomes == ["old"] * (len(cuts) - 1) + ["new"], (cuts, outcomes)
    with link(image_board) as lk:
        assert P.readback(lk, "config") == current
    assert f0 > 0


FS_BASE = 0xA0000


def _write(buf: np.ndarray, w: dict, size: int) -> None:
    """One flash operation on the filesystem region ``buf``, its first ``size`` bytes only: an erase
    sets bytes to 0xFF, a page program can only clear bits (NOR flash) and wraps inside its 256-byte page."""
    a = w["addr"] - FS_BASE
    if w["kind"] == "erase":
        buf[a:a + size] = 0xFF
    else:
        data = np.frombuffer(bytes.fromhex(w["data"])[:size], dtype=np.uint8)
        buf[(a & ~0xFF) + ((a + np.arange(data.size)) & 0xFF)] &= data


def apply_writes(image: bytes, writes: list[dict], torn: int) -> bytes:
    """The filesystem region after the first ``torn`` - 1 writes and half of write ``torn``."""
    buf = np.frombuffer(image, dtype=np.uint8).copy()
    for w in writes[:torn - 1]:
        _write(buf, w, w["size"])
    if torn >= 1:
        _write(buf, writes[torn - 1], writes[torn - 1]["size"] // 2)
    return buf.tobytes()


def cut_points(image: bytes, writes: list[dict]):
    """Every power cut of a run of writes, incrementally: ``(n, image)`` with write ``n`` torn in half
    for n = 1 .. len(writes), then ``(len(writes) + 1, image)`` with every write whole."""
    buf = np.frombuffer(image, dtype=np.uint8).copy()
    for n, w in enumerate(writes, 1):
        torn = buf.copy()
        _write(torn, w, w["size"] // 2)
        yield n, torn.tobytes()
        _write(buf, w, w["size"])
    yield len(writes) + 1, buf.tobytes()


def test_power_cut_at_every_flash_write_of_a_commit(image_board, real_config, tmp_path):
    a, b = C.dump(real_config), C.dump(other(real_config))
    with link(image_board) as lk:
        P.push(lk, {"config": a})
        P.stage(lk, "config", b)
        image_board.control("save")
        image = image_board.flash.read_bytes()  # the filesystem as the board left it before the commit
        log = tmp_path / "writes.jsonl"
        image_board.record_writes(log)
        lk.request("commit", {"docs": {"config": crc32(b)}})
        image_board.record_writes(None)
    writes = [json.loads(x) for x in log.read_text().splitlines()]
    assert writes and all(w["addr"] >= FS_BASE for w in writes)
    # Every cut point, mounted on the host as the board's littlefs would: active old or new, whole;
    # the last "cut" is none (every write whole), which must be the new pair.
    outcome = []
    for n, cut in cut_points(image, writes):
        active = active_pair(fs_files(cut)).get("config")
        assert active in (a, b), n
        outcome.append("new" if active == b else "old")
    assert outcome[0] == "old" and outcome[-1] == "new", outcome
    flip = outcome.index("new") + 1
    # The real firmware booted from the last cut point before the flip, and a live power cut
    # during the flip's own write (torn), on the running board.
    image_board.load_filesystem(apply_writes(image, writes, flip - 1))
    info = hello(image_board)
    assert info["config_crc"] == crc32(a) and info["config_source"] == "active"
    with link(image_board) as lk:
        P.stage(lk, "config", b)
        image_board.power_cut_after(min(flip, len(writes)))  # the flip's write, or the last when it flips whole
        with pytest.raises(LinkError):
            lk.request("commit", {"docs": {"config": crc32(b)}})
    image_board.wait_event("powercut")
    info = hello(image_board)
    assert info["config_crc"] in (crc32(a), crc32(b)) and info["config_source"] == "active"
    print(f"commit of {len(b)} bytes: {len(writes)} flash writes; active flips to new at write {flip}"
          f"{' (every write whole)' if flip > len(writes) else ''}")


# -- command line ------------------------------------------------------------------------
def test_controller_sim_board_pico_prints_an_address_and_serves_it(tmp_path):
    flash = tmp_path / "fs.img"
    p = subprocess.Popen([sys.executable, "-m", "vinedesign", "controller-sim", "--board", "pico", "--flash", str(flash),
                          "--seconds", "600", "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = p.stdout.readline()
        assert line.startswith("{"), p.stderr.read()
        printed = json.loads(line)  # --json: {address, flash}
        address = printed["address"]
        assert address.startswith("socket://127.0.0.1:") and printed["flash"] == str(flash)

        class Addr:
            pass

        board = Addr()
        board.address = address
        info = hello(board)
        assert info["fw"] == "0.1.0" and info["state"] == "unconfigured"
    finally:
        p.send_signal(signal.SIGINT)  # as Ctrl-C: the command stops the emulator and keeps its flash
        p.wait(timeout=60)
    # The filesystem image is kept, with the firmware files the image deployment wrote.
    assert set(fs_files(flash.read_bytes())) >= {"main.py", "vine_config.py"}
    r = subprocess.run([sys.executable, "-m", "vinedesign", "controller-sim", "--board", "pico", "--pty"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 6 and "--pty is for the unix-port board" in r.stderr and "Traceback" not in r.stderr
