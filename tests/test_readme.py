"""Every command block of the README runs, as a user would run it, in a temporary folder.

The folder gets copies of what the blocks name from the repository (``parts/``, ``studies/data/``);
the commands run in bash with ``set -e`` through the installed ``vinedesign`` script. In the
set-up block, the ``pip install`` (CI has just done it) and the test command itself (this test is
part of it) are the two commands not run here.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import socket
import subprocess
import tempfile
from pathlib import Path

import pytest

from vinedesign.commands.common import EXIT_CODES

#: Real-time boards, emulators, external tools: outside the fast loop (python -m pytest -m "not slow").
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
BLOCKS = re.findall(r"```sh\n(.*?)```", README, flags=re.S)


def _runnable(block: str) -> str:
    lines = []
    for line in block.splitlines():
        parts = [p.strip() for p in line.split("&&")]
        parts = [p for p in parts if p and not p.startswith("pip install") and p != "python -m pytest"]
        if parts:
            lines.append(" && ".join(parts))
    return "\n".join(lines)


def _workspace(tmp_path: Path) -> Path:
    shutil.copytree(ROOT / "parts", tmp_path / "parts", symlinks=False)
    shutil.copytree(ROOT / "studies" / "data", tmp_path / "studies" / "data")
    shutil.copytree(ROOT / "vinedesign" / "plan" / "maps", tmp_path / "vinedesign" / "plan" / "maps")
    return tmp_path


def _run(script: str, cwd: Path, timeout_s: float) -> subprocess.CompletedProcess:
    """Run a block with bash -e; when it ends, stop what it left running in the background (the
    simulated board). Output goes to files, not pipes: a background job holds a pipe open for as
    long as it runs (300 s for the session's board), and reading to its end would wait for it."""
    if shutil.which("vinedesign") is None:
        pytest.fail("the vinedesign command is not on PATH: install the package (pip install -e '.[dev]')")
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        proc = subprocess.Popen(["bash", "-e", "-c", script], cwd=cwd, stdout=out, stderr=err, text=True,
                                start_new_session=True, env=dict(os.environ, PYTHONUNBUFFERED="1"))
        try:
            rc = proc.wait(timeout=timeout_s)
        finally:
            try:
                os.killpg(proc.pid, signal.SIGTERM)  # the background simulator, if the block started one
            except ProcessLookupError:
                pass
        out.seek(0)
        err.seek(0)
        return subprocess.CompletedProcess(proc.args, rc, out.read(), err.read())


def test_the_readme_has_the_two_setup_commands_and_the_session():
    assert len(BLOCKS) >= 2
    setup = BLOCKS[0].strip().splitlines()
    assert setup[0].startswith('pip install -e ".[dev]" && vinedesign build')
    assert setup[1] == "python -m pytest"
    ci = (ROOT / ".ci" / "run").read_text()
    assert ci.strip().splitlines()[-1] == "python -m pytest", "CI runs exactly the README's test command"


def test_the_setup_block_builds_the_reference_design(tmp_path):
    ws = _workspace(tmp_path)
    r = _run(_runnable(BLOCKS[0]), ws, 120)
    assert r.returncode == 0, r.stderr
    manifest = json.loads((ws / "out" / "manifest.json").read_text())
    assert len(manifest["files"]) == 18 and all((ws / "out" / f["file"]).stat().st_size > 84 for f in manifest["files"])


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_the_whole_session_runs_verbatim(tmp_path):
    session = next(b for b in BLOCKS if "controller-sim" in b and "vinedesign grow" not in b)
    assert session.count("8765") == 5
    # verbatim but for the port: a free one, so that two suites on one machine do not meet on 8765
    session = session.replace("8765", str(_free_port()))
    ws = _workspace(tmp_path)
    r = _run(session, ws, 400)
    assert r.returncode == 0, f"stdout:\n{r.stdout}\nstderr:\n{r.stderr}"
    plan = json.loads((ws / "out" / "plan.json").read_text())
    cal = json.loads((ws / "out" / "cal.json").read_text())
    config = json.loads((ws / "out" / "controller" / "controller.json").read_text())
    assert plan["design_hash"] == cal["design_hash"] == config["provenance"]["design_hash"]
    assert plan["turn_model"]["calibrated"] and plan["turn_model"]["id"] == config["turn"]["model"]["id"]
    grown = float(re.search(r"done: grown ([0-9.]+) mm", r.stdout).group(1))
    assert grown == pytest.approx(plan["length_mm"], abs=0.5)  # the run prints one decimal
    assert "matches the device" in r.stdout


def test_the_four_tape_block_plans_what_the_readme_says(tmp_path):
    block = next(b for b in BLOCKS if "four-tape.toml" in b and "plan3d" in b)
    ws = _workspace(tmp_path)
    r = _run(_runnable(block), ws, 300)
    assert r.returncode == 0, r.stderr
    plan = json.loads((ws / "out" / "four" / "plan3d.json").read_text())
    config = json.loads((ws / "out" / "four" / "controller" / "controller.json").read_text())
    text = README[README.index("Off the table, with tapes on both layers"):]
    said = re.search(r"\(`(\w+)`, `(\w+)`\), (\d+) mm of tube", text)
    assert plan["tapes"] == [said.group(1), said.group(2)]
    assert round(plan["length_mm"]) == int(said.group(3))
    assert sorted(config["tapes"]) == ["left", "lower_left", "lower_right", "right"]
    dy = float(re.search(r"station stands ([0-9.]+) mm upstream", text).group(1))
    assert config["tapes"]["lower_left"]["station_offset_mm"] == pytest.approx(dy, abs=0.05)
    assert (ws / "out" / "four" / "plan3d.png").read_bytes().startswith(b"\x89PNG")


def test_every_other_block_runs(tmp_path):
    rest = [b for b in BLOCKS[1:] if "controller-sim" not in b and "four-tape.toml" not in b]
    assert len(rest) + 3 <= len(BLOCKS)
    for k, block in enumerate(rest):
        ws = _workspace(tmp_path / f"block{k}")
        r = _run(_runnable(block), ws, 300)
        assert r.returncode == 0, f"block {k}:\n{block}\n{r.stderr}"


def test_the_exit_code_table_is_the_tools():
    rows = dict(re.findall(r"^\| (\d+) \| (.+?) \|$", README, flags=re.M))
    assert {int(k): v for k, v in rows.items()} == EXIT_CODES


def test_the_closed_loop_block_runs_and_says_what_the_text_says(tmp_path):
    block = next(b for b in BLOCKS if "vinedesign grow" in b)
    assert block.count("8766") == 3
    block = block.replace("8766", str(_free_port()))
    ws = _workspace(tmp_path)
    r = _run(block, ws, 420)
    assert r.returncode == 0, f"stdout:\n{r.stdout}\nstderr:\n{r.stderr}"
    assert "reached: the measured tip is in the goal region" in r.stdout
    assert "simulated truth:" in r.stdout and ": success" in r.stdout
    wrinkles = int(re.search(r"; (\d+) wrinkles,", r.stdout).group(1))
    assert 4 <= wrinkles <= 12, r.stdout     # "a handful of wrinkles"
    records = [json.loads(line) for line in (ws / "out" / "grow.jsonl").read_text().splitlines()]
    assert records[0]["kind"] == "start" and records[-1]["kind"] == "end" and records[-1]["reached"]
    assert (ws / "out" / "grow.png").read_bytes()[:4] == b"\x89PNG"
