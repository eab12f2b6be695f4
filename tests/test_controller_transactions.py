"""Pushes are transactions, clients do not disturb each other, the board's state between programs.

The real firmware under the MicroPython unix port (vinedesign.controller.sim), several pyserial
clients on its socket at once (as several programs can open one serial port).
"""

from __future__ import annotations

import copy
import json
import threading
import time

import pytest

from vinedesign.controller import config as C
from vinedesign.controller import push as P
from vinedesign.controller.link import DeviceError, Link, crc32
from vinedesign.controller.sim import SimBoard
from vinedesign.device import load_design

NO_LOAD_COUNTS_PER_S = 13906


@pytest.fixture(scope="module")
def base_config():
    cfg = C.build_config(load_design("parts/two-tape-prototype.toml"))
    for st in cfg["wrinkle_cycle"][:4]:
        st["duration_ms"] = 40.0
    cfg["motion"]["growth_speed_mm_per_s"] = 80.0
    cfg["motion"]["feedforward_duty_pct"] = 80.0 / 97.6 * 100
    cfg["limits"]["link_timeout_ms"] = 600
    return cfg


@pytest.fixture(scope="module")
def board():
    b = SimBoard(counts_per_s=NO_LOAD_COUNTS_PER_S)
    b.start()
    yield b
    b.stop()
    assert "Traceback" not in b.stderr_text()
    assert b.restarts == 0, b.stderr_text()[-2000:]  # no watchdog reset


@pytest.fixture(autouse=True)
def released(board):
    yield
    with link(board) as lk:
        st = lk.hello()
        if st["writer"] is not None:
            time.sleep(st["lease_ms"] / 1000 + 0.05)
        lk.request("stop")


def link(board, **kw):
    return Link(board.address, timeout_s=kw.pop("timeout_s", 3.0), **kw)


def other_config(cfg):
    c = copy.deepcopy(cfg)
    c["motion"]["growth_speed_mm_per_s"] = 60.0
    c["servos"]["inducer"]["left"]["induce_us"] = 1700.1
    return c


def docs(cfg, steps, plan=None):
    plan = dict(plan or {}, steps=steps)
    return {"config": C.dump(cfg), "program": C.dump(C.build_program(plan, cfg, "plan.json"))}


def pair_of(lk):
    st = lk.hello()
    return st["config_crc"], st["program_crc"]


def crcs(d):
    return crc32(d["config"]), crc32(d["program"])


def follow(lk, limit_s=20.0, between=None):
    """Ping until the job's done or fault event; ``between()`` runs after every ping."""
    events = []
    lk.on_event = events.append
    deadline = time.monotonic() + limit_s
    while not any(e["ev"] in ("done", "fault") for e in events):
        assert time.monotonic() < deadline, events[-3:]
        lk.request("ping")
        if between:
            between()
        lk.poll_events(0.05)
    return events


# -- pushes are transactions -----------------------------------------------------------
def test_a_refused_program_leaves_the_old_pair(board, base_config):
    old = docs(base_config, [{"op": "grow", "length_mm": 10.0}])
    with link(board) as lk:
        P.push(lk, old)
        before = lk.hello()
        # A valid new configuration with a program the board refuses (a grow step beyond
        # limits.max_grow_step_mm; two wrinkles in a row are fine: the cycle's advance is the spacing):
        bad = docs(other_config(base_config), [{"op": "grow", "length_mm": 130.0}, {"op": "wrinkle", "side": "left"},
                                               {"op": "grow", "length_mm": 6000.0}, {"op": "wrinkle", "side": "right"}])
        with pytest.raises(DeviceError) as e:
            P.push(lk, bad)
        assert e.value.code == 18 and "steps[2]" in e.value.msg
        # ... and one made for another design.
        foreign = json.loads(old["program"])
        foreign["provenance"]["design_hash"] = "0123456789abcdef"
        with pytest.raises(DeviceError) as e:
            P.push(lk, {"config": bad["config"], "program": C.dump(foreign)})
        assert e.value.code == 18 and "provenance.design_hash" in e.value.msg
        after = lk.hello()
        for key in ("config_crc", "program_crc", "config_source", "design_hash", "program"):
            assert after[key] == before[key], key
        assert (P.readback(lk, "config"), P.readback(lk, "program")) == (old["config"], old["program"])


def test_a_configuration_pushed_alone_keeps_the_program_only_if_it_still_fits(board, base_config):
    first = docs(base_config, [{"op": "grow", "length_mm": 10.0}])
    with link(board) as lk:
        P.push(lk, first)
        same_design = C.dump(other_config(base_config))
        P.push(lk, {"config": same_design})
        assert pair_of(lk) == (crc32(same_design), crc32(first["program"]))
        other_design = copy.deepcopy(base_config)
        other_design["provenance"]["design_hash"] = "fedcba9876543210"
        with pytest.raises(DeviceError) as e:
            P.push(lk, {"config": C.dump(other_design)})
        assert e.value.code == 18 and "active program breaks the new configuration" in e.value.msg
        assert pair_of(lk) == (crc32(same_design), crc32(first["program"]))


def test_status_tells_which_design_and_plan_the_board_holds(board, base_config):
    steps = [{"op": "grow", "length_mm": 130.0}, {"op": "wrinkle", "side": "left"}, {"op": "grow", "length_mm": 40.0}]
    plan = {"length_mm": 270.0, "turns": 1, "steps": steps}
    d = docs(base_config, steps, plan)
    with link(board) as lk:
        P.push(lk, d)
        st = lk.hello()
    prog = st["program"]
    advance = base_config["wrinkle_cycle"][-1]["advance_mm"]
    mpc = base_config["roller"]["mm_per_count"]
    assert st["design_hash"] == base_config["provenance"]["design_hash"] == prog["design_hash"]
    assert prog["plan_hash"] == C.plan_hash(plan) and prog["plan_source"] == "plan.json"
    assert prog["length_mm"] == 270.0 and prog["turns"] == 1
    assert prog["steps"] == 3 and prog["wrinkles"] == 1
    # The board's own count of what the program feeds: grow steps plus one advance per wrinkle.
    assert prog["feed_mm"] == pytest.approx(130.0 + 40.0 + advance, abs=3 * mpc)


# -- concurrent clients ----------------------------------------------------------------
def test_status_during_a_run_leaves_the_run_going(board, base_config):
    d = docs(base_config, [{"op": "grow", "length_mm": 40.0}, {"op": "wrinkle", "side": "left"},
                           {"op": "grow", "length_mm": 40.0}])
    with link(board) as runner, link(board) as watcher:
        P.push(runner, d)
        runner.hello()
        runner.request("run", {"crc": crc32(d["program"])})
        seen, refused = [], []

        def look():
            # Everything a read-only client does, with its own session and sequence numbers.
            st = watcher.hello() if not seen else watcher.request("status")
            seen.append((st["state"], st["program_crc"]))
            watcher.request("values", {"doc": "config"})
            watcher.request("read", {"doc": "program", "off": 0, "len": 64})
            if len(seen) == 3:
                with pytest.raises(DeviceError) as e:  # a second writer is refused while it runs
                    P.push(watcher, d)
                refused.append(e.value.code)

        events = follow(runner, between=look)
    assert events[-1]["ev"] == "done", events[-1]
    assert events[-1]["wrinkles"] == 1 and not any(e["ev"] == "fault" for e in events)
    assert len(seen) >= 5 and seen[0] == ("running", crc32(d["program"]))
    assert refused == [10]


def test_only_the_client_that_started_a_job_keeps_it_alive(board, base_config):
    with link(board) as driver, link(board) as watcher:
        P.push(driver, {"config": C.dump(base_config)})
        driver.hello()
        driver.request("grow", {"mm": 2000})
        watcher.hello()
        deadline = time.monotonic() + 3.0
        while watcher.request("status")["state"] == "live":  # the watcher pings, the driver is silent
            assert time.monotonic() < deadline
            time.sleep(0.05)
        assert watcher.request("status")["last_fault"]["code"] == 26
        # Any client may stop the robot.
        driver.hello()
        driver.request("grow", {"mm": 2000})
        assert watcher.request("stop")["stopped"] is True
        assert watcher.request("status")["last_fault"]["code"] == 27


def test_another_clients_queries_do_not_disturb_a_push_in_progress(board, base_config):
    d = docs(other_config(base_config), [{"op": "grow", "length_mm": 66.0}])
    with link(board) as pusher, link(board) as watcher:
        P.push(pusher, docs(base_config, [{"op": "grow", "length_mm": 10.0}]))
        before = watcher.hello()
        pusher.hello()
        P.stage(pusher, "config", d["config"])
        P.stage(pusher, "program", d["program"])
        # A new client's hello, status, values and readback while both documents are staged:
        st = watcher.hello()
        assert (st["config_crc"], st["program_crc"]) == (before["config_crc"], before["program_crc"])
        watcher.request("values", {"doc": "program"})
        P.readback(watcher, "config")
        pusher.request("commit", {"docs": dict(zip(("config", "program"), crcs(d)))})
        assert pair_of(watcher) == crcs(d)
        pusher.release()


def test_a_second_writer_is_refused_while_one_holds_the_board(board, base_config):
    a = docs(base_config, [{"op": "grow", "length_mm": 11.0}])
    b = docs(other_config(base_config), [{"op": "grow", "length_mm": 22.0}])
    with link(board) as la, link(board) as lb:
        la.hello()
        la.request("begin", {"doc": "config", "size": len(a["config"]), "crc": crc32(a["config"])})
        assert la.request("status")["writer"]["you"] is True
        assert lb.hello()["writer"]["you"] is False
        with pytest.raises(DeviceError) as e:
            P.push(lb, b)
        assert e.value.code == 31 and "another client holds the board" in e.value.msg
        P.push(la, a)  # the holder finishes; its push is whole
        assert pair_of(lb) == crcs(a)
        P.push(lb, b)  # released: now the other may push
        assert pair_of(la) == crcs(b)


def test_a_silent_writer_loses_the_board_after_its_lease(board, base_config):
    a = docs(base_config, [{"op": "grow", "length_mm": 11.0}])
    b = docs(other_config(base_config), [{"op": "grow", "length_mm": 33.0}])
    with link(board) as la, link(board) as lb:
        P.push(lb, a)
        la.hello()
        la.request("begin", {"doc": "config", "size": len(b["config"]), "crc": crc32(b["config"])})
        la.request("data", {"off": 0, "b64": "e30="})  # then the host goes quiet (a crash, a cable)
        lease = lb.hello()["lease_ms"]
        with pytest.raises(DeviceError) as e:
            lb.request("begin", {"doc": "config", "size": 5, "crc": 0})
        assert e.value.code == 31
        time.sleep(lease / 1000 + 0.05)
        P.push(lb, b)
        with pytest.raises(DeviceError) as e:  # the silent writer's staged transfer is gone
            la.request("data", {"off": 2, "b64": "e30="})
        assert e.value.code == 13
        assert pair_of(la) == crcs(b)


def test_two_concurrent_pushes_do_not_both_report_success(board, base_config):
    pushes = {"a": docs(base_config, [{"op": "grow", "length_mm": 44.0}]),
              "b": docs(other_config(base_config), [{"op": "grow", "length_mm": 55.0}])}
    outcome, times = {}, {}
    go = threading.Barrier(2)

    def run(name):
        with link(board) as lk:
            go.wait()
            t0 = time.monotonic()
            try:
                P.push(lk, pushes[name])
                outcome[name] = "ok"
            except DeviceError as e:
                outcome[name] = e.code
            times[name] = (t0, time.monotonic())

    threads = [threading.Thread(target=run, args=(n,)) for n in pushes]
    for t in threads:
        t.start()
    for t in threads:
        t.join(30)
    winners = [n for n, o in outcome.items() if o == "ok"]
    assert winners, outcome
    if len(winners) == 2:  # only if one push began after the other had ended
        (a0, a1), (b0, b1) = times["a"], times["b"]
        assert b0 > a1 or a0 > b1, (outcome, times)
    else:
        loser = next(n for n in pushes if n not in winners)
        assert outcome[loser] == 31
        with link(board) as lk:
            assert pair_of(lk) == crcs(pushes[winners[0]])


# -- the board's state between programs -------------------------------------------------
def test_a_program_starts_from_the_tube_as_it_is(board, base_config):
    # vinedesign's cycle advances exactly the minimum spacing, so a completed cycle always leaves
    # the tube ready; the board's rule must hold for any configuration, so this one asks 40 mm more.
    base_config = copy.deepcopy(base_config)
    advance = base_config["wrinkle_cycle"][-1]["advance_mm"]
    base_config["turn"]["min_wrinkle_spacing_mm"] = spacing = advance + 40.0
    steps = [{"op": "grow", "length_mm": 12.0}, {"op": "wrinkle", "side": "left"},
             {"op": "grow", "length_mm": spacing - advance + 1.0}, {"op": "wrinkle", "side": "right"},
             {"op": "grow", "length_mm": 10.0}]
    d = docs(base_config, steps)
    with link(board) as lk:
        P.push(lk, d)
        lk.hello()
        # A live wrinkle (vinedesign drive), after enough growth.
        lk.request("grow", {"mm": spacing})
        assert follow(lk)[-1]["ev"] == "done"
        lk.request("wrinkle", {"side": "right"})
        assert follow(lk)[-1]["ev"] == "done"
        st = lk.request("status")
        # The cycle's advance counts (the real-time simulated roller may coast a few counts past).
        assert st["since_wrinkle_mm"] == pytest.approx(advance, abs=0.5)
        fault_before = st["last_fault"]
        # The program's first wrinkle would come only advance + 12 mm after the live one: refused
        # at once, saying how much to grow, and nothing moves.
        with pytest.raises(DeviceError) as e:
            lk.request("run", {"crc": crc32(d["program"])})
        short = spacing - (st["since_wrinkle_mm"] + 12.0)
        assert e.value.code == 29 and "steps[1]" in e.value.msg
        assert f"grow at least {short:.1f} mm" in e.value.msg, e.value.msg
        st = lk.request("status")
        assert st["state"] == "idle" and st["last_fault"] == fault_before
        # Grow what it says (live); the program then runs to its end.
        lk.request("grow", {"mm": round(short + 0.5, 1)})
        assert follow(lk)[-1]["ev"] == "done"
        lk.request("run", {"crc": crc32(d["program"])})
        end = follow(lk)[-1]
        assert end["ev"] == "done" and end["wrinkles"] == 2
        # After the program: its last wrinkle's advance and the 10 mm after it.
        since = lk.request("status")["since_wrinkle_mm"]
        assert since == pytest.approx(advance + 10.0, abs=0.5)
        # The same program again: its first wrinkle comes since + 12 mm after the last one.
        if since + 12.0 < spacing:
            with pytest.raises(DeviceError) as e:
                lk.request("run", {"crc": crc32(d["program"])})
            assert e.value.code == 29
