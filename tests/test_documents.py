"""Documents carry content hashes and are bound to the design keys they read (issue 20).

An edited plan (a wrinkle's side flipped, two grows swapped, a grow and ``length_mm`` both
lengthened, the centreline replaced) is refused by ``config --plan``; an edited program.json by
``push``; ``status --dir`` says which local file was edited. A plan and a calibration stay valid
when only keys they do not read change (the printer, the fit clearance) and are refused naming
the keys that changed otherwise."""

from __future__ import annotations

import contextlib
import copy
import hashlib
import io
import json

import time

import numpy as np
import pytest

from vinedesign.cli import main
from vinedesign.controller.sim import SimBoard
from vinedesign.design.schema import SECTIONS
from vinedesign.device import derive, load_design
from vinedesign.document_hash import HASH_FIELD, content_hash, edited, seal
from vinedesign.model.binding import PLAN_KEYS, TURN_MODEL_KEYS

DESIGN = "parts/two-tape-prototype.toml"


def test_the_content_hash_is_sha256_of_the_sorted_compact_json_without_it():
    doc = {"b": [1, 2.5, "x"], "a": {"z": None, "y": True}, HASH_FIELD: "stale"}
    text = '{"a":{"y":true,"z":null},"b":[1,2.5,"x"]}'  # written out by hand: sorted keys, no spaces
    assert content_hash(doc) == hashlib.sha256(text.encode()).hexdigest()
    sealed = seal(doc)
    assert edited(sealed) is None and edited(json.loads(json.dumps(sealed, indent=3))) is None
    assert "no content_sha256" in edited({"a": 1})
    sealed["b"][1] = 2.6
    assert "edited after it was written" in edited(sealed)


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("plan")
    path = d / "plan.json"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["plan", DESIGN, "--start", "0,0,90", "--goal", "100,400", "--json"])
    assert rc == 0
    path.write_text(buf.getvalue())
    return path


def _edits(doc):
    grows = [i for i, s in enumerate(doc["steps"]) if s["op"] == "grow"]
    wrinkle = next(i for i, s in enumerate(doc["steps"]) if s["op"] == "wrinkle")
    flipped = copy.deepcopy(doc)
    flipped["steps"][wrinkle]["side"] = {"left": "right", "right": "left"}[flipped["steps"][wrinkle]["side"]]
    swapped = copy.deepcopy(doc)
    a, b = grows[0], grows[1]
    swapped["steps"][a]["length_mm"], swapped["steps"][b]["length_mm"] = \
        doc["steps"][b]["length_mm"], doc["steps"][a]["length_mm"]
    longer = copy.deepcopy(doc)
    longer["steps"][grows[0]]["length_mm"] += 1000.0
    longer["length_mm"] += 1000.0
    moved = copy.deepcopy(doc)
    moved["centreline"] = [[0.0, 0.0], [0.0, 500.0]]
    return {"flipped": flipped, "swapped": swapped, "longer": longer, "centreline": moved}


def test_config_refuses_every_edited_plan_and_says_how_to_plan_again(plan_file, tmp_path, capsys):
    doc = json.loads(plan_file.read_text())
    assert edited(doc) is None and doc["design_keys"] == {k: derive(load_design(DESIGN)).design.value(k)
                                                           for k in PLAN_KEYS}
    assert main(["config", DESIGN, "--plan", str(plan_file), "--out", str(tmp_path / "ok")]) == 0
    capsys.readouterr()
    for name, bad in _edits(doc).items():
        p = tmp_path / f"{name}.json"
        p.write_text(json.dumps(bad))
        out = tmp_path / f"out-{name}"
        assert main(["config", DESIGN, "--plan", str(p), "--out", str(out)]) == 2, name
        err = capsys.readouterr().err
        assert "edited after it was written" in err and "vinedesign plan" in err and "Traceback" not in err, err
        assert not out.exists()
    # made by hand on purpose: --allow-mismatch takes it, warning loudly
    p = tmp_path / "flipped.json"
    assert main(["config", DESIGN, "--plan", str(p), "--out", str(tmp_path / "hand"), "--allow-mismatch"]) == 0
    assert "WARNING (--allow-mismatch)" in capsys.readouterr().err


def test_a_plan_survives_a_change_of_printer_or_clearance_and_names_the_keys_that_matter(plan_file, tmp_path,
                                                                                         capsys):
    for extra in (["--printer", "prusa-mini"], ["--set", "print_fit.clearance_mm=0.3"]):
        assert main(["config", DESIGN, *extra, "--plan", str(plan_file), "--out", str(tmp_path / extra[-1])]) == 0
    capsys.readouterr()
    assert main(["config", DESIGN, "--set", "wrinkle_inducer.rotation_deg=20", "--plan", str(plan_file),
                 "--out", str(tmp_path / "rot")]) == 2
    err = capsys.readouterr().err
    assert "wrinkle_inducer.rotation_deg: 15.0 -> 20.0" in err and "print_fit" not in err, err


def test_a_calibration_survives_a_change_of_printer_or_clearance(tmp_path, capsys):
    cal = tmp_path / "cal.json"
    assert main(["calibrate", "--measurements", "studies/data/synthetic-turns.csv", "--out", str(cal)]) == 0
    assert set(json.loads(cal.read_text())["design_keys"]) == set(TURN_MODEL_KEYS)
    for extra in (["--printer", "prusa-mini"], ["--set", "print_fit.clearance_mm=0.3"]):
        assert main(["config", DESIGN, *extra, "--calibration", str(cal), "--out", str(tmp_path / extra[-1])]) == 0
    capsys.readouterr()
    assert main(["config", DESIGN, "--set", "tube.flat_width_mm=110", "--calibration", str(cal),
                 "--out", str(tmp_path / "wide")]) == 2
    assert "tube.flat_width_mm: 105.0 -> 110.0" in capsys.readouterr().err


def test_keys_outside_the_binding_leave_the_turn_model_and_the_wrinkle_cycle_alone():
    """An independent check of PLAN_KEYS: on a grid whose row i moves the i-th other numeric key by 2 %
    (one array derivation; a rule may refuse the row, the model's arithmetic still holds), the nominal
    turn angle, the advance and the fold offset are the reference design's in every row, while moving a
    bound key changes them."""
    from vinedesign.device import derive_arrays

    base = load_design(DESIGN)
    keys = [f"{s}.{f.key}" for s, fields in SECTIONS.items() for f in fields
            if f.kind == "float" and f"{s}.{f.key}" not in PLAN_KEYS]
    n = len(keys)

    def grid(moved):
        arrays = {}
        for i, k in enumerate(moved):
            col = np.full(len(moved), float(base.value(k)))
            col[i] = col[i] * 1.02 if col[i] else 0.01
            arrays[k] = col
        return derive_arrays(arrays, base)

    ref = derive(base)
    dev = grid(keys)
    for name in ("nominal_planar_turn_angle_deg", "advance_mm", "fold_offset_mm"):
        got = np.broadcast_to(np.asarray(dev.prediction[name], dtype=float), (n,))
        assert np.array_equal(got, np.full(n, ref.prediction[name])), [keys[i] for i in np.flatnonzero(got != ref.prediction[name])]
    bound = [k for k in PLAN_KEYS if k in ("wrinkle_inducer.rotation_deg", "bonding_arm.pivot_y_mm",
                                           "tube.flat_width_mm")]
    moved = grid(bound)
    changed = np.zeros(len(bound), dtype=bool)
    for name in ("nominal_planar_turn_angle_deg", "advance_mm", "fold_offset_mm"):
        changed |= np.broadcast_to(np.asarray(moved.prediction[name], dtype=float), (len(bound),)) != ref.prediction[name]
    assert changed.all(), bound
    assert n > 60


def _config_dir(tmp_path, plan_file, capsys):
    out = tmp_path / "ctl"
    assert main(["config", DESIGN, "--plan", str(plan_file), "--out", str(out)]) == 0
    capsys.readouterr()
    return out


def test_push_refuses_an_edited_program_and_status_compares_bytes(plan_file, tmp_path, capsys):
    out = _config_dir(tmp_path, plan_file, capsys)
    prog = json.loads((out / "program.json").read_text())
    assert edited(prog) is None and edited(json.loads((out / "controller.json").read_text())) is None
    with SimBoard() as board:
        assert main(["push", str(out), "--port", board.address]) == 0
        assert main(["status", "--port", board.address, "--dir", str(out)]) == 0
        assert capsys.readouterr().out.count("matches the device") == 2
        first = next(s for s in prog["steps"] if s["op"] == "grow")
        first["length_mm"] = 5000.0
        (out / "program.json").write_text(json.dumps(prog, indent=1) + "\n")
        assert main(["push", str(out), "--port", board.address]) == 2
        err = capsys.readouterr().err
        assert "program.json is not as 'vinedesign config' wrote it" in err and "vinedesign config" in err, err
        assert main(["status", "--port", board.address, "--dir", str(out)]) == 1
        text = capsys.readouterr().out
        assert "local program: crc" in text and "DIFFERS from the device" in text
        assert "not as 'vinedesign config' wrote it" in text


def test_push_given_a_plan_file_names_the_folder_and_the_config_step(plan_file, capsys):
    assert main(["push", str(plan_file), "--port", "socket://127.0.0.1:1"]) == 2
    err = capsys.readouterr().err
    assert f"vinedesign config DESIGN --plan {plan_file} --out {plan_file.parent}" in err
    assert f"--out {plan_file}" not in err


# -- a push whose connection is cut at the commit: the outcome is learnt, not guessed ---------------

from vinedesign.controller import push as P  # noqa: E402
from vinedesign.controller.link import FrameError, Link, LinkError, crc32, decode_frame, encode_frame  # noqa: E402


class CommitCut(Link):
    """A link cut at its ``commit`` frame: sent first (``send``) or not, then the connection closes and the
    read fails as a reset connection does; ``stop`` also switches the board off."""

    send, stop, board = True, False, None

    def request(self, kind, args=None, timeout_s=None):
        if kind == "commit":
            if self.send:
                self.seq += 1
                self.send_raw(encode_frame(self.seq, kind, dict(args or {}, c=self.client)))
                deadline = time.monotonic() + 60.0
                while time.monotonic() < deadline:  # the board's reply arrives: it has committed
                    line = self.read_line(deadline)
                    try:
                        if line is not None and decode_frame(line)[0] == self.seq:
                            break
                    except FrameError:
                        continue
            self.close()
            if self.stop:
                self.board.stop()
            raise LinkError(f"read from {self.port} failed: [Errno 104] Connection reset by peer")
        return super().request(kind, args, timeout_s)


def _docs(out):
    return {"config": (out / "controller.json").read_bytes(), "program": (out / "program.json").read_bytes()}


def test_a_cut_at_the_commit_reconnects_and_reports_what_the_board_holds(plan_file, tmp_path, capsys):
    new = _docs(_config_dir(tmp_path, plan_file, capsys))
    with SimBoard() as board:
        # the commit reached the board: the push learns that and succeeds
        lk = CommitCut(board.address, timeout_s=2.0)
        said = []
        res = P.push(lk, new, progress=said.append)
        assert res.crcs == {n: crc32(b) for n, b in new.items()}
        assert any("reconnected: the board holds the new pair" in s for s in said)
        with Link(board.address) as check:
            st = check.hello()
        assert (st["config_crc"], st["program_crc"]) == (crc32(new["config"]), crc32(new["program"]))
    with SimBoard() as board:
        # the commit never left: the board kept its (empty) pair, and the message says so
        lk = CommitCut(board.address, timeout_s=2.0)
        lk.send = False
        with pytest.raises(LinkError) as e:
            P.push(lk, new)
        assert "Connection reset by peer" in str(e.value) and "the board kept its previous pair" in str(e.value)
        assert "push again" in str(e.value)
    board = SimBoard()
    board.start()
    try:
        # the board is gone after the commit: the outcome is unknown, and the message says what to run
        lk = CommitCut(board.address, timeout_s=2.0)
        lk.stop, lk.board = True, board
        with pytest.raises(LinkError) as e:
            P.push(lk, new)
        assert "is unknown" in str(e.value) and "vinedesign status --port" in str(e.value)
    finally:
        board.stop()
