"""Every process the tool starts ends with it, whatever signal stops it (issue 20).

Each long-running command is started as a user or a service manager starts it, in a process
group of its own; it is signalled (SIGTERM as a service manager stops it, SIGHUP as a closed
terminal does, SIGINT as Ctrl-C, SIGKILL which nothing can catch), and afterwards no process of
that group may be left: not the page's check worker, not multiprocessing's resource tracker,
not the simulated board's firmware or the emulated Pico's node harness. Processes are read from
/proc (no psutil). The waits are for events (a printed line, a process appearing or going), with
generous limits that only a hang reaches."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
LIMIT_S = 180.0  # only a hang reaches it

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads processes from /proc (Linux)")


def group(pgid: int) -> list[tuple[int, str]]:
    """(pid, command line) of every live (not zombie) process in process group ``pgid``."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace").strip()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        state, pgrp = fields[0], int(fields[2])
        if pgrp == pgid and state != "Z":
            out.append((int(d.name), cmd))
    return out


def wait_for(predicate, what: str, limit_s: float = LIMIT_S):
    deadline = time.monotonic() + limit_s
    while time.monotonic() < deadline:
        got = predicate()
        if got:
            return got
        time.sleep(0.1)
    pytest.fail(f"waited {limit_s:g} s for {what}")


class Command:
    """``python -m vinedesign ARGS`` in a new session (its own process group)."""

    def __init__(self, args: list[str], cwd: Path = ROOT):
        self.proc = subprocess.Popen([sys.executable, "-m", "vinedesign", *args], cwd=cwd, env=ENV,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     start_new_session=True)
        self.lines: list[str] = []
        self.err: list[str] = []
        threading.Thread(target=self._read_lines, args=(self.proc.stdout, self.lines), daemon=True).start()
        threading.Thread(target=self._read_chunks, args=(self.proc.stderr, self.err), daemon=True).start()

    @staticmethod
    def _read_lines(stream, into):
        for line in stream:
            into.append(line.decode(errors="replace"))

    @staticmethod
    def _read_chunks(stream, into):  # a prompt ends without a newline
        while chunk := os.read(stream.fileno(), 65536):
            into.append(chunk.decode(errors="replace"))

    def first_line(self) -> str:
        wait_for(lambda: self.lines or self.proc.poll() is not None, "the first line on stdout")
        assert self.lines, f"exited {self.proc.returncode} without printing: {''.join(self.err)}"
        return self.lines[0]

    def members(self) -> list[tuple[int, str]]:
        return group(self.proc.pid)

    def stop(self, sig: int) -> int:
        os.kill(self.proc.pid, sig)
        deadline = time.monotonic() + LIMIT_S
        while self.proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            pytest.fail(f"still running {LIMIT_S:g} s after {signal.Signals(sig).name}")
        time.sleep(0.2)  # the stderr reader thread catches up
        return self.proc.returncode

    def assert_nothing_left(self, after: str) -> None:
        deadline = time.monotonic() + 15.0
        while self.members() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert self.members() == [], f"left running after {after}"

    def cleanup(self) -> None:
        if self.members():
            os.killpg(self.proc.pid, signal.SIGKILL)


@pytest.fixture
def started():
    made: list[Command] = []

    def start(args, **kw) -> Command:
        c = Command(args, **kw)
        made.append(c)
        return c

    yield start
    for c in made:
        c.cleanup()


def stderr_of(c: Command) -> str:
    return "".join(c.err)


# -- vinedesign serve ----------------------------------------------------------------------------

def serve_running(started, tmp_path) -> Command:
    c = started(["serve", "--port", "0", "--root", str(tmp_path)], cwd=tmp_path)
    assert "?token=" in c.first_line()
    # the served design's check is started at once: the worker and the resource tracker exist now
    members = wait_for(lambda: m if len(m := c.members()) >= 3 else None, "the check worker")
    text = " ".join(cmd for _, cmd in members)
    assert "multiprocessing" in text and "resource_tracker" in text, members
    return c


@pytest.mark.parametrize("sig", [signal.SIGTERM, pytest.param(signal.SIGHUP, marks=pytest.mark.slow),
                                 pytest.param(signal.SIGINT, marks=pytest.mark.slow)], ids=lambda s: s.name)
def test_serve_stopped_by_a_signal_leaves_no_worker(started, tmp_path, sig):
    c = serve_running(started, tmp_path)
    assert c.stop(sig) == 0, stderr_of(c)
    assert "vinedesign serve: stopped" in stderr_of(c) and "Traceback" not in stderr_of(c)
    c.assert_nothing_left(sig.name)


@pytest.mark.slow
def test_serve_killed_outright_leaves_no_worker(started, tmp_path):
    """SIGKILL reaches no handler: the worker notices its parent is gone and ends, and then the
    resource tracker (whose pipe nobody holds any more) ends too."""
    c = serve_running(started, tmp_path)
    assert c.stop(signal.SIGKILL) == -signal.SIGKILL
    c.assert_nothing_left("SIGKILL")


@pytest.mark.slow
def test_serve_stopped_while_it_builds_the_design(started, tmp_path):
    """A SIGTERM before the server listens stops it too, and leaves nothing: any moment of the
    start-up will do. Still importing (before the command runs, when nothing is started yet) the
    signal's default action ends it (-SIGTERM); from the command's start on, it unwinds (exit 0)."""
    for delay_s in (0.5, 1.5, 3.0):
        c = started(["serve", "--port", "0", "--root", str(tmp_path)], cwd=tmp_path)
        time.sleep(delay_s)
        rc = c.stop(signal.SIGTERM)
        assert rc in (0, -signal.SIGTERM), stderr_of(c)
        if rc == 0:
            assert "vinedesign serve: stopped" in stderr_of(c)
        assert "Traceback" not in stderr_of(c)
        c.assert_nothing_left(f"SIGTERM {delay_s} s into the start-up")


# -- vinedesign controller-sim (the unix-port board) ----------------------------------------------

@pytest.mark.parametrize("sig", [signal.SIGTERM, pytest.param(signal.SIGHUP, marks=pytest.mark.slow),
                                 pytest.param(signal.SIGINT, marks=pytest.mark.slow)], ids=lambda s: s.name)
def test_controller_sim_stopped_by_a_signal_leaves_no_firmware(started, sig):
    c = started(["controller-sim", "--seconds", "600"])
    assert c.first_line().startswith("socket://127.0.0.1:")
    assert any("micropython" in cmd for _, cmd in c.members()), c.members()
    assert c.stop(sig) == 0, stderr_of(c)
    name = "Ctrl-C" if sig == signal.SIGINT else sig.name
    assert f"stopped by {name}" in stderr_of(c) and "Traceback" not in stderr_of(c)
    c.assert_nothing_left(sig.name)


def firmware_children() -> list[tuple[int, str]]:
    """This test process's children running the firmware (a board left behind)."""
    me = os.getpid()
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
                cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            except OSError:
                continue
            if int(fields[1]) == me and fields[0] != "Z" and "micropython" in cmd:
                out.append((int(d.name), cmd))
    return out


def test_controller_sim_on_a_busy_port_exits_6_with_the_reason(capsys):
    """The README's promise: a board that cannot start is exit 6, with the reason and what to do
    -- and nothing was started for it."""
    from vinedesign.cli import main

    busy = socket.socket()
    busy.bind(("127.0.0.1", 0))
    busy.listen()
    port = busy.getsockname()[1]
    try:
        assert main(["controller-sim", "--listen", str(port), "--seconds", "600"]) == 6
    finally:
        busy.close()
    out, err = capsys.readouterr()
    assert out == ""  # no address was printed
    assert f"--listen {port}: cannot listen on 127.0.0.1:{port}" in err and "in use" in err and "--listen 0" in err
    assert firmware_children() == []


@pytest.mark.parametrize("connected", [True, False])
def test_controller_sim_says_when_its_seconds_end(capsys, connected):
    """--seconds ends the board even with a host connected: stderr says so, exit 1; with nobody
    connected it says so too, exit 0."""
    from vinedesign.controller.sim import SimBoard, serve_board

    board = SimBoard()
    held: list[socket.socket] = []

    def connect():
        while board.address is None:
            time.sleep(0.01)
        host, port = board.address.removeprefix("socket://").split(":")
        held.append(socket.create_connection((host, int(port))))

    if connected:
        threading.Thread(target=connect, daemon=True).start()
    code = serve_board(board, 3.0, False, "simulated board", "flash")
    for sock in held:
        sock.close()
    out, err = capsys.readouterr()
    assert out.startswith("socket://127.0.0.1:")
    assert "stopped after --seconds 3" in err
    if connected:
        assert code == 1 and "1 host(s) were still connected: a run they had going was cut off" in err
    else:
        assert code == 0 and "connected" not in err.split("stopped after")[1]
    assert firmware_children() == []


# -- vinedesign grow ---------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP], ids=lambda s: s.name)
def test_grow_stopped_by_a_signal_unwinds_like_ctrl_c(started, tmp_path, sig):
    """grow waiting for a typed pose (--camera manual) is stopped: it unwinds as Ctrl-C does
    (the board is told to stop; the CLI says "interrupted", exit 130), with nothing left."""
    c = started(["grow", "--start", "300,1000,0", "--goal", "3000,1000", "--port", "model", "--camera", "manual",
                 "--log", str(tmp_path / "run.jsonl")])
    wait_for(lambda: "pose" in stderr_of(c).lower() or c.proc.poll() is not None, "grow's prompt for a pose")
    assert c.proc.poll() is None, stderr_of(c)
    assert c.stop(sig) == 130, stderr_of(c)
    assert "vinedesign grow: interrupted" in stderr_of(c) and "Traceback" not in stderr_of(c)
    c.assert_nothing_left(sig.name)


# -- vinedesign controller-sim --board pico (the emulated RP2040) ---------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP], ids=lambda s: s.name)
def test_pico_sim_stopped_by_a_signal_leaves_no_emulator(started, tmp_path, sig):
    pytest.importorskip("littlefs")
    from vinedesign.controller import pico

    try:
        pico.node_command(), pico.pico_dir()
    except pico.SimError as exc:
        if os.environ.get("CI"):
            raise
        pytest.skip(str(exc))
    c = started(["controller-sim", "--board", "pico", "--seconds", "900"])
    assert c.first_line().startswith("socket://127.0.0.1:"), stderr_of(c)
    assert any("harness.mjs" in cmd for _, cmd in c.members()), c.members()
    assert c.stop(sig) == 0, stderr_of(c)
    assert f"stopped by {sig.name}" in stderr_of(c)
    c.assert_nothing_left(sig.name)


@pytest.mark.slow
def test_push_to_the_emulated_pico_needs_no_extra_flags(started, tmp_path):
    """Issue 20: `push` to `controller-sim --board pico` gave up after 4 hellos of 2 s unless
    --timeout 10 was given. controller-sim now prints the address only once the emulated firmware
    has answered a hello, so the push, with the default --timeout, meets a ready board (no timing
    assumption here beyond the link's own defaults; the wait for the address has no tight limit)."""
    pytest.importorskip("littlefs")
    from vinedesign.controller import pico

    try:
        pico.node_command(), pico.pico_dir()
    except pico.SimError as exc:
        if os.environ.get("CI"):
            raise
        pytest.skip(str(exc))
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "vinedesign", "config", "--out", str(out)], cwd=ROOT, env=ENV,
                       capture_output=True, text=True, timeout=LIMIT_S)
    assert r.returncode == 0, r.stderr
    c = started(["controller-sim", "--board", "pico", "--seconds", "900", "--json"])
    import json

    printed = json.loads(c.first_line())
    assert printed["address"].startswith("socket://127.0.0.1:") and printed["ready_s"] >= printed["hello_s"] > 0
    r = subprocess.run([sys.executable, "-m", "vinedesign", "push", str(out), "--port", printed["address"]],
                       cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=LIMIT_S)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.splitlines()[-1].startswith("pushed ")
    r = subprocess.run([sys.executable, "-m", "vinedesign", "status", "--port", printed["address"], "--dir", str(out)],
                       cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=LIMIT_S)
    assert r.returncode == 0, r.stdout + r.stderr
    assert c.stop(signal.SIGTERM) == 0
    c.assert_nothing_left("SIGTERM")
