"""The controller subcommands end to end against the simulated board."""

from __future__ import annotations

import argparse
import io
import json
import subprocess
import sys
import time

import pytest

from vinedesign.document_hash import seal
from vinedesign.commands import controller as command
from vinedesign.controller.sim import SimBoard
from vinedesign.device import derive, load_design
from vinedesign.errors import VineDesignError

NO_LOAD_COUNTS_PER_S = 13906


def cli(argv, stdin=None):
    """Parse like ``vinedesign`` does and run the handler; returns (code, printed text)."""
    parser = argparse.ArgumentParser(prog="vinedesign")
    command.add_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    out = io.StringIO()
    old = sys.stdout
    sys.stdout = out
    try:
        code = args.func(args, stream=stdin) if stdin is not None else args.func(args)
    except VineDesignError as e:
        code = e.exit_code
        print(str(e))
    finally:
        sys.stdout = old
    return code, out.getvalue()


@pytest.fixture(scope="module")
def board():
    with SimBoard(counts_per_s=NO_LOAD_COUNTS_PER_S) as b:
        yield b


def fast(design_args):
    return design_args + ["--set", "operation.growth_speed_mm_per_s=60", "--set", "operation.compensate_ms=30",
                          "--set", "operation.induce_ms=30", "--set", "operation.bond_ms=30", "--set", "operation.retract_ms=30"]


def device_of(design_args):
    """The derived device of ``[DESIGN, --set k=v, ...]`` as the commands load it."""
    from vinedesign.device import derive, load_design

    path, rest = design_args[0], design_args[1:]
    return derive(load_design(path, [rest[i + 1] for i in range(0, len(rest), 2) if rest[i] == "--set"]))


def plan_doc(device, segments_mm, sides):
    """A plan bound to the device's design and turn model, as `vinedesign plan --json` writes it:
    its steps are the board program of the segments and feed exactly its length."""
    return seal({"steps": device.cycle.program_steps(segments_mm, sides), "length_mm": float(sum(segments_mm)),
                 "turns": len(sides), "segments_mm": list(segments_mm), "design_hash": device.hash,
                 "turn_model": device.turn_model().as_dict(), "wrinkle_cycle": device.cycle.as_dict()})


def test_config_push_status_run(tmp_path, board):
    plan = tmp_path / "plan.json"
    design_args = fast(["parts/two-tape-prototype.toml"])
    dev = device_of(design_args)
    # one left wrinkle, 20 mm of growth before it is made and 20 mm after its advance
    segments = [dev.cycle.first_mm + 20.0, dev.cycle.last_mm + 20.0]
    doc = plan_doc(dev, segments, ["left"])
    assert doc["steps"] == [{"op": "grow", "length_mm": 20.0}, {"op": "wrinkle", "side": "left"},
                            {"op": "grow", "length_mm": 20.0}]
    plan.write_text(json.dumps(doc))
    out = tmp_path / "ctl"
    code, text = cli(["config"] + fast(["parts/two-tape-prototype.toml"]) + ["--plan", str(plan), "--out", str(out)])
    assert code == 0 and "controller.json" in text and "program.json" in text
    code, text = cli(["status", "--port", board.address, "--dir", str(out)])
    assert code == 1 and "DIFFERS" in text
    code, text = cli(["push", str(out), "--port", board.address])
    assert code == 0 and "read back identical" in text
    code, text = cli(["status", "--port", board.address, "--dir", str(out)])
    assert code == 0 and text.count("matches the device") == 2
    code, text = cli(["run", "--port", board.address, "--dir", str(out), "--max-seconds", "30"])
    assert code == 0, text
    assert "wrinkle left" in text and "done: grown" in text and "1 wrinkles" in text


def test_config_refuses_a_plan_for_another_design_unless_allowed(tmp_path, capsys):
    from vinedesign.cli import main

    design_args = fast(["parts/two-tape-prototype.toml"])
    dev = device_of(design_args)
    unbound = {"steps": [{"op": "grow", "length_mm": 20.0}, {"op": "wrinkle", "side": "left"},
                         {"op": "grow", "length_mm": 20.0}], "length_mm": 40.0, "turns": 1}
    other = plan_doc(device_of(design_args + ["--set", "wrinkle_inducer.rotation_deg=14"]), [100.0, 100.0], ["left"])
    for name, doc in (("unbound", unbound), ("other", other)):
        path = tmp_path / f"{name}.json"
        path.write_text(json.dumps(doc))
        out = tmp_path / f"ctl-{name}"
        assert main(["config"] + design_args + ["--plan", str(path), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        # a plan made by hand has no content hash: refused for that first (vinedesign.document_hash)
        why = "not as 'vinedesign plan' or 'plan3d' wrote it" if name == "unbound" else "made for another design"
        assert why in err and "--allow-mismatch" in err, err
        assert "Traceback" not in err and not out.exists()
    # the plan made for this design passes; an unbound one only with --allow-mismatch, loudly
    good = tmp_path / "good.json"
    good.write_text(json.dumps(plan_doc(dev, [100.0, 100.0], ["left"])))
    assert main(["config"] + design_args + ["--plan", str(good), "--out", str(tmp_path / "ctl-good")]) == 0
    capsys.readouterr()
    out = tmp_path / "ctl-allowed"
    assert main(["config"] + design_args + ["--plan", str(tmp_path / "unbound.json"), "--out", str(out),
                 "--allow-mismatch"]) == 0
    assert "WARNING (--allow-mismatch)" in capsys.readouterr().err and (out / "program.json").exists()


def test_drive_with_scripted_keys(tmp_path, board):
    out = tmp_path / "ctl"
    assert cli(["config"] + fast(["parts/two-tape-prototype.toml"]) + ["--out", str(out)])[0] == 0
    # vinedesign's spacing is the cycle's advance, so a completed wrinkle never leaves the next one too
    # soon; ask the board for 50 mm more than the advance so that the live spacing rule binds
    from vinedesign.controller import config as C

    cfg = json.loads((out / "controller.json").read_text())
    assert cfg["turn"]["min_wrinkle_spacing_mm"] == pytest.approx(cfg["wrinkle_cycle"][4]["advance_mm"], abs=1e-6)
    cfg["turn"]["min_wrinkle_spacing_mm"] = cfg["wrinkle_cycle"][4]["advance_mm"] + 50.0
    (out / "controller.json").write_bytes(C.dump(seal(cfg)))  # made by hand on purpose: sealed again
    assert cli(["push", str(out), "--port", board.address])[0] == 0
    keys = io.StringIO("g 100\nwait 20\nr\nwait 20\nl\ns\nwrinkle lower_left\nq\n")
    code, text = cli(["drive", "--port", board.address], stdin=keys)
    assert code == 0
    assert "grow 100 mm" in text and "wrinkle right" in text
    assert "error 29 E_SPACING" in text  # the left wrinkle came too soon after the right one
    assert "this board's tapes: left, right" in text and "z wrinkle" not in text
    assert "unknown tape 'lower_left': this board's configuration has the tapes left, right" in text


def test_bad_input_gives_a_message_and_an_exit_code(tmp_path, board):
    code, text = cli(["config", "parts/two-tape-prototype.toml", "--pin", "motor_pwm=3", "--out", str(tmp_path / "x")])
    assert code == 2 and "slice" in text and not (tmp_path / "x").exists()
    code, text = cli(["push", str(tmp_path), "--port", board.address])
    assert code == 2 and "no controller.json" in text
    code, text = cli(["status", "--port", "socket://127.0.0.1:1", "--timeout", "0.2"])
    assert code == 4 and "cannot open port" in text
    code, text = cli(["config", "parts/two-tape-prototype.toml", "--plan", str(tmp_path / "nope.json"), "--out", str(tmp_path)])
    assert code == 2 and "does not exist" in text


def test_controller_sim_prints_an_address_and_serves_it():
    p = subprocess.Popen([sys.executable, "-c", "import sys; from vinedesign.commands.controller import *; "
                          "import argparse; ap = argparse.ArgumentParser(); add_parser(ap.add_subparsers()); "
                          "a = ap.parse_args(sys.argv[1:]); sys.exit(a.func(a))", "controller-sim", "--seconds", "20"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        address = p.stdout.readline().strip()
        assert address.startswith("socket://127.0.0.1:")
        code, text = cli(["status", "--port", address])
        assert code == 0 and "state unconfigured" in text
    finally:
        p.terminate()
        p.wait(timeout=10)


def bound_plan(steps, overrides=()):
    """A plan document for the reference design (with ``overrides``), bound to it as 'vinedesign plan' binds
    its plans: the design hash, the turn model, and the length its board program feeds."""
    dev = derive(load_design("parts/two-tape-prototype.toml", list(overrides)))
    return seal({"steps": steps, "length_mm": dev.cycle.fed_mm(steps), "turns": sum(st["op"] == "wrinkle" for st in steps),
                 "design_hash": dev.hash, "turn_model": dev.turn_model().as_dict()})


def test_an_unchanged_design_and_plan_export_byte_identical_files(tmp_path):
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps(bound_plan([{"op": "grow", "length_mm": 150.0}, {"op": "wrinkle", "side": "left"},
                                           {"op": "grow", "length_mm": 20.0}])))
    first, second = tmp_path / "a", tmp_path / "b"
    assert cli(["config", "parts/two-tape-prototype.toml", "--plan", str(plan), "--out", str(first)])[0] == 0
    time.sleep(1.1)  # a timestamp with one-second resolution would now differ
    assert cli(["config", "parts/two-tape-prototype.toml", "--plan", str(plan), "--out", str(second)])[0] == 0
    for name in ("controller.json", "program.json"):
        assert (first / name).read_bytes() == (second / name).read_bytes(), name
    # The CRC covers content: a changed design or plan changes it.
    plan.write_text(json.dumps(bound_plan([{"op": "grow", "length_mm": 151.0}], ["operation.growth_speed_mm_per_s=12"])))
    third = tmp_path / "c"
    assert cli(["config", "parts/two-tape-prototype.toml", "--set", "operation.growth_speed_mm_per_s=12",
                "--plan", str(plan), "--out", str(third)])[0] == 0
    for name in ("controller.json", "program.json"):
        assert (first / name).read_bytes() != (third / name).read_bytes(), name


def test_status_prints_the_design_and_plan_the_board_holds(tmp_path, board):
    steps = [{"op": "grow", "length_mm": 150.0}, {"op": "wrinkle", "side": "left"}, {"op": "grow", "length_mm": 20.0}]
    sets = fast([])
    plan_doc = bound_plan(steps, [sets[i + 1] for i in range(0, len(sets), 2)])
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps(plan_doc))
    out = tmp_path / "ctl"
    code, text = cli(["config"] + fast(["parts/two-tape-prototype.toml"]) + ["--plan", str(plan), "--out", str(out)])
    assert code == 0, text
    design_hash = text.split("design hash ")[1].split()[0]
    assert cli(["push", str(out), "--port", board.address])[0] == 0
    code, text = cli(["status", "--port", board.address, "--dir", str(out)])
    assert code == 0 and f"design {design_hash}" in text
    from vinedesign.controller.config import plan_hash

    shown = str(plan) if len(str(plan)) <= 80 else "..." + str(plan)[-77:]  # the board keeps a path's last 80 characters
    assert f"program plan {plan_hash(plan_doc)} ({shown})" in text, text
    assert "3 steps, 1 wrinkles" in text and f"the plan says {plan_doc['length_mm']:.1f} mm, 1 turns" in text
    code, text = cli(["status", "--port", board.address, "--dir", str(out), "--json"])
    info = json.loads(text)
    assert code == 0 and info["design_hash"] == design_hash and info["program"]["plan_hash"] == plan_hash(plan_doc)
    assert info["match"] == {"config": True, "program": True}


@pytest.mark.parametrize("argv", [
    ["status", "--timeout", "nan"], ["status", "--timeout", "inf"], ["status", "--timeout", "-1"],
    ["status", "--baud", "1e400"], ["push", "DIR", "--timeout", "nan"], ["run", "--max-seconds", "nan"],
    ["run", "--max-seconds", "0"], ["drive", "--step", "-5"], ["drive", "--step", "inf"],
    ["controller-sim", "--listen", "70000"], ["controller-sim", "--seconds", "nan"],
])
def test_bad_numeric_options_exit_2_with_a_message(argv, capsys):
    from vinedesign.cli import main

    port = [] if argv[0] == "controller-sim" else ["--port", "socket://127.0.0.1:1"]
    with pytest.raises(SystemExit) as e:
        main(argv + port)
    err = capsys.readouterr().err
    option = next(a for a in argv if a.startswith("--"))
    assert e.value.code == 2 and f"argument {option}: {argv[argv.index(option) + 1]!r} " in err and "valid:" in err, err
    assert any(rule in err for rule in ("must be finite", "must be positive", "out of range", "must be a number")), err


def test_status_timeout_nan_exits_2_without_a_traceback():
    r = subprocess.run([sys.executable, "-m", "vinedesign", "status", "--port", "socket://127.0.0.1:1", "--timeout", "nan"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "argument --timeout: 'nan' must be finite; valid: seconds in (0, 600]" in r.stderr


def test_run_after_a_drive_wrinkle(tmp_path, board):
    """The board remembers the tube, not a stale fault: after live wrinkles a program runs, since each
    wrinkle cycle's advance is the spacing (a completed cycle always leaves the tube ready); the board
    counts every feed since the last wrinkle (the refusal when too little was fed, after an
    interrupted cycle, is tested on the board in tests/test_controller_transactions.py)."""
    sets = fast([])[0:]
    overrides = [sets[i + 1] for i in range(0, len(sets), 2)]

    def export(steps, name):
        plan = tmp_path / f"{name}.json"
        plan.write_text(json.dumps(bound_plan(steps, overrides)))
        out = tmp_path / name
        code, text = cli(["config"] + fast(["parts/two-tape-prototype.toml"]) + ["--plan", str(plan), "--out", str(out)])
        assert code == 0, text
        return out

    long_first = export([{"op": "grow", "length_mm": 130.0}, {"op": "wrinkle", "side": "left"}], "long")
    wrinkle_first = export([{"op": "wrinkle", "side": "right"}, {"op": "grow", "length_mm": 5.0}], "short")
    assert cli(["push", str(long_first), "--port", board.address])[0] == 0
    code, text = cli(["drive", "--port", board.address], stdin=io.StringIO("g 130\nwait 20\nr\nwait 20\nq\n"))
    assert code == 0 and "E_SPACING" not in text
    code, text = cli(["run", "--port", board.address, "--dir", str(long_first), "--max-seconds", "30"])
    assert code == 0 and "1 wrinkles" in text, text
    # The long program ended on its wrinkle: that wrinkle's advance has been fed since, which is the spacing.
    assert cli(["push", str(wrinkle_first), "--port", board.address])[0] == 0
    code, text = cli(["run", "--port", board.address, "--dir", str(wrinkle_first), "--max-seconds", "30"])
    assert code == 0 and "1 wrinkles" in text and "E_SPACING" not in text, text
    code, text = cli(["status", "--port", board.address])
    assert code == 0 and "state idle" in text and "tube fed since the last wrinkle" in text

def test_drive_wrinkles_every_tape_of_a_four_tape_board(tmp_path, board):
    """``drive`` offers the board's own tapes: on a four-tape configuration ``wrinkle lower_left``
    drives the bottom set and feeds that tape's longer advance; a tape the board lacks, or none,
    gets a message naming the valid tapes, and the session goes on."""
    out = tmp_path / "ctl4"
    design = fast(["vinedesign/designs/four-tape.toml"])
    assert cli(["config"] + design + ["--out", str(out)])[0] == 0
    assert cli(["push", str(out), "--port", board.address])[0] == 0
    cycle = device_of(design).cycle
    keys = io.StringIO("g 20\nwait 20\nwrinkle lower_left\nwait 30\nwrinkle up\nwrinkle\nhelp\nq\n")
    code, text = cli(["drive", "--port", board.address], stdin=keys)
    assert code == 0 and "Traceback" not in text, text
    assert text.count("this board's tapes: left, right, lower_right, lower_left") == 2  # at the start and for help
    assert "z wrinkle lower_left, c wrinkle lower_right" in text
    assert "wrinkle lower_left" in text and "done:" in text and "wrinkles 1" in text, text
    valid = "left, right, lower_right, lower_left"
    assert f"unknown tape 'up': this board's configuration has the tapes {valid}" in text
    assert f"wrinkle needs a tape: wrinkle TAPE, TAPE one of {valid}" in text
    # The bottom tape's own advance was fed after its wrinkle (dy longer than the top tapes').
    code, st = cli(["status", "--port", board.address, "--json"])
    since = json.loads(st)["since_wrinkle_mm"]
    assert since == pytest.approx(cycle.advance_of("lower_left"), abs=0.5)
    assert cycle.advance_of("lower_left") - cycle.advance_mm > 100.0
