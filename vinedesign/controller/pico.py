"""Run the unchanged firmware on an emulated Raspberry Pi Pico with the real MicroPython port.

``controller/pico/harness.mjs`` (node 20, ``rp2040js`` pinned in ``controller/pico/package.json``;
``npm ci`` there installs it) boots the MicroPython v1.28.0 RPI_PICO image and the RP2040 boot ROM
from the folder named by ``VINE_PICO_DIR`` or ``../shared/pico`` beside the repository. It
emulates the flash chip, bridges USB CDC to ``socket://127.0.0.1:PORT`` (what ``vinedesign
push/status/run/drive --port`` take unchanged), turns the roller's encoder in proportion to the
motor's PWM duty, records the outputs and can cut the power at the N-th flash write.

The firmware reaches the board's filesystem in one of two ways: ``deploy="image"`` writes a
littlefs image of the firmware files on the host (``littlefs-python``, the same layout as the
board's: 352 blocks of 4096 bytes at flash offset 0xA0000) for a quick start, and
``deploy="mpremote"`` boots a blank board and copies the files with ``mpremote`` over the serial
link exactly as controller/README.md tells a user to.
"""

from __future__ import annotations

import hashlib
import json
import os
import queue
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from vinedesign.controller.sim import SimError, check_port_free, firmware_dir, serve_board

FIRMWARE_FILES = ("vine_proto.py", "vine_config.py", "vine_store.py", "vine_robot.py", "main.py")
UF2_IMAGE = "RPI_PICO-v1.28.0.uf2"
UF2_SHA256 = "86b36e695bd2566c99ec8a95ba0efcca871c032517fcc92f9d76e1ed3a0f2c34"
BOOTROM_SHA256 = "90b31e108faedfa6bbcfcc33ba05dac61e645108cfbbdc385f8dafc71fde44ae"
FS_BLOCK_SIZE = 4096
FS_BLOCK_COUNT = 352  # MicroPython RPI_PICO: 1408 kB of the 2 MB flash, from offset 0xA0000
DEFAULT_COUNTS_PER_S = 13906  # the reference N20 298:1 motor's encoder at full duty


def repo_root() -> Path:
    return Path(__file__).resolve().parents[2]  # vinedesign/controller/pico.py -> the repository


def pico_dir() -> Path:
    """The folder with the MicroPython image and the boot ROM (``VINE_PICO_DIR`` or ../shared/pico)."""
    env = os.environ.get("VINE_PICO_DIR")
    d = Path(env) if env else repo_root().parent / "shared" / "pico"
    for name in (UF2_IMAGE, "bootrom.bin"):
        if not (d / name).is_file():
            raise SimError(f"{d / name} not found: set VINE_PICO_DIR to the folder holding {UF2_IMAGE} and "
                           f"bootrom.bin (docs/pico.md says how to build them)")
    return d


def check_images(d: Path) -> None:
    """Refuse a boot ROM other than the RP2040 B1 ROM (one fixed set of words). The MicroPython
    image is not checked: a build of v1.28.0 made elsewhere embeds its own date (the shared one
    has sha256 ``UF2_SHA256``)."""
    got = hashlib.sha256((d / "bootrom.bin").read_bytes()).hexdigest()
    if got != BOOTROM_SHA256:
        raise SimError(f"{d / 'bootrom.bin'}: sha256 {got}, expected {BOOTROM_SHA256} (the RP2040 B1 boot ROM)")


def harness_dir() -> Path:
    return firmware_dir() / "pico"


def node_command() -> list[str]:
    """``node harness.mjs`` (raises SimError when node or the npm packages are missing)."""
    node = shutil.which("node")
    if node is None:
        raise SimError("node is not installed: the emulated Pico needs node 20 and npm (apt-get install nodejs npm)")
    h = harness_dir()
    if not (h / "node_modules" / "rp2040js").is_dir():
        raise SimError(f"rp2040js is not installed: run 'npm ci' in {h}")
    return [node, str(h / "harness.mjs")]


def _lfs(buffer: bytes | None = None):
    from littlefs import LittleFS

    fs = LittleFS(block_size=FS_BLOCK_SIZE, block_count=FS_BLOCK_COUNT, mount=buffer is None)
    if buffer is not None:
        fs.context.buffer = bytearray(buffer)
        fs.mount()
    return fs


def fs_image(files: dict[str, bytes]) -> bytes:
    """A littlefs image of the board's filesystem holding ``files`` (name -> bytes) at its root."""
    fs = _lfs()
    for name, data in files.items():
        with fs.open(name, "wb") as f:
            f.write(data)
    return bytes(fs.context.buffer)


def fs_files(image: bytes) -> dict[str, bytes]:
    """The files at the root of a littlefs image of the board (name -> bytes)."""
    fs = _lfs(image)
    out = {}
    for name in fs.listdir("/"):
        with fs.open(name, "rb") as f:
            out[name] = f.read()
    return out


def firmware_files() -> dict[str, bytes]:
    d = firmware_dir()
    return {name: (d / name).read_bytes() for name in FIRMWARE_FILES}


def mpremote_deploy(address: str, timeout_s: float = 120.0) -> dict[str, str]:
    """Deploy the firmware as controller/README.md says (mpremote copies, hashes checked, reset).

    Returns the board's sha256 of each file; raises SimError when one differs from the file sent.
    """
    fw = firmware_dir()
    mp = [sys.executable, "-m", "mpremote", "connect", address]
    libs = [str(fw / n) for n in FIRMWARE_FILES if n != "main.py"]

    def run(*words: str) -> str:
        r = subprocess.run(mp + list(words), capture_output=True, text=True, timeout=timeout_s)
        if r.returncode != 0:
            raise SimError(f"mpremote {' '.join(words)}: exit {r.returncode}: {r.stderr.strip() or r.stdout.strip()}")
        return r.stdout

    run("fs", "cp", *libs, ":")
    run("fs", "cp", str(fw / "main.py"), ":main.py")
    text = run("fs", "sha256sum", *(":" + n for n in FIRMWARE_FILES))
    hashes, name = {}, None
    for line in text.splitlines():
        line = line.strip()
        if line.startswith("sha256sum :"):
            name = line.split(":", 1)[1]
        elif name and len(line) == 64:
            hashes[name] = line
            name = None
    for n in FIRMWARE_FILES:
        want = hashlib.sha256((fw / n).read_bytes()).hexdigest()
        if hashes.get(n) != want:
            raise SimError(f"board's {n} has sha256 {hashes.get(n)}, the file sent {want}: copy again")
    run("reset")
    return hashes


class PicoBoard:
    """The emulated Pico: the node harness and its control channel.

    ``flash`` is the file holding the filesystem region (a temporary one when None; kept between
    runs when given); ``deploy`` is "image" (firmware files written into a fresh filesystem image
    on the host), "mpremote" (a blank board, then the README's mpremote copies) or None (the
    filesystem as ``flash`` holds it). ``trace`` is the JSON-lines output record; ``counts_per_s``
    the encoder counts per second at full duty; ``wiring`` "motor_pwm=6,..." as the board is wired.
    """

    def __init__(self, flash: str | Path | None = None, trace: str | Path | None = None,
                 counts_per_s: int = DEFAULT_COUNTS_PER_S, port: int = 0, deploy: str | None = "image",
                 wiring: str | None = None, extra_files: dict[str, bytes] | None = None):
        self._tmp = tempfile.TemporaryDirectory(prefix="vine-pico-")
        self.flash = Path(flash) if flash else Path(self._tmp.name) / "fs.img"
        self.trace = Path(trace) if trace else None
        self.counts_per_s = counts_per_s
        self.port = port
        self.deploy = deploy
        self.wiring = wiring
        self.extra_files = extra_files or {}
        self.address: str | None = None
        self.proc: subprocess.Popen | None = None
        self.events: queue.Queue = queue.Queue()
        self.replies: queue.Queue = queue.Queue()
        self.log: list[dict[str, Any]] = []
        self.stderr_path = Path(self._tmp.name) / "stderr.txt"
        self.deploy_seconds: float | None = None

    def start(self) -> str:
        """Start the emulator; starting a running board returns its address."""
        if self.address is not None and self.proc is not None and self.proc.poll() is None:
            return self.address
        d = pico_dir()
        check_images(d)
        check_port_free(self.port)  # a busy --listen port: exit 6 now, not a node error later
        cmd = node_command() + ["--pico-dir", str(d), "--fs", str(self.flash), "--listen", str(self.port),
                                "--counts-per-s", str(self.counts_per_s)]
        if self.deploy == "image" or (self.deploy is None and not self.flash.exists()):
            files = firmware_files() if self.deploy == "image" else {}
            files.update(self.extra_files)
            self.flash.write_bytes(fs_image(files))
        elif self.deploy == "mpremote":
            self.flash.write_bytes(b"\xff" * (FS_BLOCK_SIZE * FS_BLOCK_COUNT))  # erased chip
        if self.trace:
            cmd += ["--trace", str(self.trace)]
        if self.wiring:
            cmd += ["--wiring", self.wiring]
        self._stderr = open(self.stderr_path, "ab")
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self._stderr,
                                     text=True, bufsize=1)
        threading.Thread(target=self._read, daemon=True).start()
        ev = self.wait_event("listening", 30)
        self.address = f"socket://127.0.0.1:{ev['port']}"
        if self.deploy == "mpremote":
            t0 = time.monotonic()
            mpremote_deploy(self.address)
            self.deploy_seconds = time.monotonic() - t0
            self.wait_event("reset", 30)
        return self.address

    def _read(self) -> None:
        for line in self.proc.stdout:
            try:
                msg = json.loads(line)
            except ValueError:
                continue
            self.log.append(msg)
            (self.events if "ev" in msg else self.replies).put(msg)

    def wait_event(self, name: str, timeout_s: float = 60.0) -> dict[str, Any]:
        """The next harness event called ``name`` (boot, reset, powercut, listening)."""
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise SimError(f"the emulated Pico gave no {name!r} event in {timeout_s:g} s; "
                               f"stderr: {self.stderr_text()[-500:]}")
            try:
                ev = self.events.get(timeout=left)
            except queue.Empty:
                continue
            if ev.get("ev") == name:
                return ev

    def drain_events(self) -> None:
        """Forget harness events seen so far, so that wait_event waits for a new one."""
        while True:
            try:
                self.events.get_nowait()
            except queue.Empty:
                return

    def control(self, cmd: str, **kw: Any) -> dict[str, Any]:
        self.proc.stdin.write(json.dumps(dict(cmd=cmd, **kw)) + "\n")
        self.proc.stdin.flush()
        return self.replies.get(timeout=30)

    def stall(self, on: bool = True) -> None:
        """Hold the roller still (the encoder stops) whatever the motor does."""
        self.control("stall", on=on)

    def power_cut_after(self, writes: int) -> None:
        """Cut the power during the ``writes``-th flash write (program or erase) from now."""
        self.drain_events()
        self.control("powercut", after_writes=writes)

    def reset(self) -> None:
        """Reboot the chip (the flash is kept), as the reset button does."""
        self.drain_events()
        self.control("reset")

    def record_writes(self, path: str | Path | None) -> None:
        """Log every flash write (JSON lines: n, kind, addr, size, data hex) to ``path``; None stops."""
        self.control("record", path=str(path) if path else None)

    def load_filesystem(self, image: bytes) -> None:
        """Replace the board's filesystem with ``image`` and boot from it."""
        p = Path(self._tmp.name) / "load.img"
        p.write_bytes(image)
        self.drain_events()
        self.control("load_fs", path=str(p))
        self.wait_event("boot", 30)

    def info(self) -> dict[str, Any]:
        """Emulated time (ms), encoder count, flash writes and boots so far."""
        return self.control("info")

    def filesystem(self) -> dict[str, bytes]:
        """The board's files as its flash holds them now."""
        self.control("save")
        return fs_files(self.flash.read_bytes())

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    running = alive

    def stderr_text(self) -> str:
        return self.stderr_path.read_text(errors="replace") if self.stderr_path.exists() else ""

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            try:
                self.proc.stdin.write('{"cmd":"quit"}\n')
                self.proc.stdin.flush()
                self.proc.wait(timeout=10)
            except (OSError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait()
        if getattr(self, "_stderr", None):
            self._stderr.close()
        self._tmp.cleanup()

    def __enter__(self) -> "PicoBoard":
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def serve(args) -> int:
    """``vinedesign controller-sim --board pico``: run the emulated Pico and print its address."""
    if args.pty:
        raise SimError("--pty is for the unix-port board; the emulated Pico serves socket://127.0.0.1:PORT")
    deploy = args.deploy
    if deploy is None:  # a kept filesystem is booted as it is; a new one gets the firmware files
        deploy = None if args.flash and Path(args.flash).exists() else "image"
    board = PicoBoard(flash=args.flash, trace=args.trace, port=args.listen, counts_per_s=args.counts_per_s,
                      deploy=None if deploy == "none" else deploy)
    return serve_board(board, args.seconds, getattr(args, "json", False), "emulated Pico", "filesystem image")
