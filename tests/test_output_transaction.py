"""Builds (and config/sweep outputs) are transactions: any failure leaves the old folder whole, no stray files.

The old build is snapshotted byte for byte; after a failure (disk full, a folder in the way, an
injected error after each file, a kill at each step of the swap, a real SIGKILL at random
moments) the folder must hold exactly the old bytes, and the parent nothing else.
"""

from __future__ import annotations

import errno
import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import trimesh

from vinedesign import output
from vinedesign.build import assembly_files, build_parts, write_build
from vinedesign.cli import main
from vinedesign.device import load_design
from vinedesign.errors import GeometryError, InputError

ROOT = Path(__file__).resolve().parents[1]


def snapshot(folder: Path) -> dict[str, bytes | None]:
    """Every path under ``folder`` with its bytes (None for a folder)."""
    out = {}
    for p in sorted(folder.rglob("*")):
        out[str(p.relative_to(folder))] = None if p.is_dir() else p.read_bytes()
    return out


@pytest.fixture(scope="module")
def two_builds():
    """The reference build and one with wider gears (so every file differs), built once."""
    out = []
    for overrides in ([], ["rollers.gear_face_width_mm=5"]):
        design = load_design(ROOT / "parts" / "two-tape-prototype.toml", overrides)
        built = build_parts(design)
        out.append((design, built, assembly_files(design, built)))
    return out


@pytest.fixture
def old_build(tmp_path, two_builds):
    """An output folder holding the reference build and a user's own files beside it."""
    design, built, extra = two_builds[0]
    target = tmp_path / "out"
    write_build(design, built, target, extra)
    (target / "cal.json").write_text('{"mine": 1}')
    (target / "controller").mkdir()
    (target / "controller" / "program.json").write_text("{}")
    return target


def assert_only(parent: Path, *names: str) -> None:
    assert sorted(os.listdir(parent)) == sorted(names), "stray files beside the output folder"


def test_rebuild_replaces_build_files_and_keeps_the_users(old_build, two_builds):
    before = snapshot(old_build)
    design, built, extra = two_builds[1]
    # a file the old build listed but the new one does not write is the old build's, so it goes
    record = json.loads((old_build / "manifest.json").read_text())
    record["files"].append({"file": "retired_part.stl"})
    (old_build / "manifest.json").write_text(json.dumps(record))
    (old_build / "retired_part.stl").write_bytes(b"solid old")
    write_build(design, built, old_build, extra)
    after = snapshot(old_build)
    assert after["cal.json"] == before["cal.json"]
    assert after["controller/program.json"] == before["controller/program.json"]
    assert "retired_part.stl" not in after
    assert after["side_gear.stl"] != before["side_gear.stl"]
    assert json.loads(after["manifest.json"])["design_hash"] == design.hash
    assert_only(old_build.parent, "out")


def test_disk_full_leaves_the_old_build_whole(tmp_path, two_builds, monkeypatch):
    """A real full disk (a 1.2 MB tmpfs: one build fits, two do not) where mounting works, else ENOSPC injected."""
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    mounted = os.geteuid() == 0 and subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=1200k", "tmpfs", str(mnt)], capture_output=True).returncode == 0
    try:
        design, built, extra = two_builds[0]
        target = mnt / "out"
        write_build(design, built, target, extra)
        before = snapshot(target)
        if not mounted:
            real = Path.write_bytes
            count = {"n": 0}

            def full(self, data):
                count["n"] += 1
                if count["n"] == 7:
                    raise OSError(errno.ENOSPC, "No space left on device", str(self))
                return real(self, data)

            monkeypatch.setattr(Path, "write_bytes", full)
        design2, built2, extra2 = two_builds[1]
        with pytest.raises(InputError, match="No space left on device"):
            write_build(design2, built2, target, extra2)
        assert snapshot(target) == before
        assert_only(mnt, "out")
    finally:
        if mounted:
            subprocess.run(["umount", str(mnt)], check=True)


def test_folder_where_a_part_goes_is_refused(old_build, two_builds):
    (old_build / "frame_front.stl").unlink()
    (old_build / "frame_front.stl").mkdir()
    (old_build / "frame_front.stl" / "notes.txt").write_text("keep me")
    before = snapshot(old_build)
    design, built, extra = two_builds[1]
    with pytest.raises(InputError, match=r"frame_front\.stl is a folder where the output writes a file"):
        write_build(design, built, old_build, extra)
    assert snapshot(old_build) == before
    assert_only(old_build.parent, "out")


@pytest.mark.parametrize("fail_at", range(1, 19))
def test_write_error_after_each_file_leaves_the_old_build(old_build, two_builds, monkeypatch, fail_at):
    before = snapshot(old_build)
    real = Path.write_bytes
    count = {"n": 0}

    def failing(self, data):
        count["n"] += 1
        if count["n"] == fail_at:
            raise OSError(errno.EIO, "Input/output error", str(self))
        return real(self, data)

    monkeypatch.setattr(Path, "write_bytes", failing)
    design, built, extra = two_builds[1]
    with pytest.raises(InputError, match="Input/output error"):
        write_build(design, built, old_build, extra)
    assert snapshot(old_build) == before
    assert_only(old_build.parent, "out")


def test_an_stl_that_reads_back_open_is_refused(old_build, two_builds, monkeypatch):
    """The file as written is checked, not the mesh in memory: drop one facet of the written roller."""
    before = snapshot(old_build)
    design, built, extra = two_builds[1]
    roller = next(b for b in built if b.name == "roller_idler")
    real_export = type(roller.mesh).export

    def export(mesh, *a, **k):
        data = real_export(mesh, *a, **k)
        if mesh is roller.mesh:
            count = int.from_bytes(data[80:84], "little")
            data = data[:80] + (count - 1).to_bytes(4, "little") + data[84:-50]
        return data

    monkeypatch.setattr(type(roller.mesh), "export", export)
    with pytest.raises(GeometryError, match=r"roller_idler.*read back.*not closed"):
        write_build(design, built, old_build, extra)
    assert snapshot(old_build) == before
    assert_only(old_build.parent, "out")


class Killed(BaseException):
    """Stands for SIGKILL: nothing after it runs, not even the transaction's own clean-up."""


STEPS = ["staged", "synced", "journal", "carried", "carried", "backed-up", "swapped", "cleaned"]


@pytest.mark.parametrize("exchange", [True, False], ids=["exchange", "rename-dance"])
@pytest.mark.parametrize("kill_at", range(len(STEPS)))
def test_kill_at_every_step_leaves_old_or_new_whole(tmp_path, monkeypatch, exchange, kill_at):
    target = tmp_path / "out"
    target.mkdir()
    for i in range(3):
        (target / f"part{i}.stl").write_text(f"old {i}")
    (target / "mine.txt").write_text("user")
    (target / "keep").mkdir()
    old = snapshot(target)
    new = {"part0.stl": b"new 0", "part1.stl": b"new 1", "extra.stl": b"new x", "mine.txt": b"user",
           "keep": None}
    seen = []

    def step(name):
        seen.append(name)
        if len(seen) == kill_at + 1:
            raise Killed(name)

    monkeypatch.setattr(output, "_step", step)
    monkeypatch.setattr(output, "_undo", lambda target: None)
    if not exchange:
        monkeypatch.setattr(output, "_exchange", lambda a, b: False)
    owned = lambda t: [f"part{i}.stl" for i in range(3)]  # noqa: E731
    try:
        with output.transaction(target, old_owned=owned) as stage:
            for name in ("part0.stl", "part1.stl", "extra.stl"):
                (stage / name).write_text(new[name].decode())
        finished = True
    except Killed:
        finished = False
    # right after the kill: the old folder whole, the new one whole, or the old one whole as the backup
    state = snapshot(target) if target.exists() else None
    if state is None:
        assert not exchange
        assert snapshot(tmp_path / f".out{output.BACKUP_SUFFIX}") == {k: v for k, v in old.items()
                                                                    if k.startswith("part")}
    # the next run recovers: exactly old or exactly new, nothing beside it
    output.recover(target)
    after = snapshot(target)
    assert after in (old, {k: v for k, v in new.items()}), after
    assert finished <= (after == new)
    assert_only(tmp_path, "out")


WRITER = textwrap.dedent("""
    import sys
    from pathlib import Path
    from vinedesign.output import transaction
    target, tag = Path(sys.argv[1]), sys.argv[2]
    with transaction(target, old_owned=lambda t: [f"f{i:03d}" for i in range(300)]) as stage:
        for i in range(300):
            (stage / f"f{i:03d}").write_text(tag * 2000)
    print("done", flush=True)
""")


def test_sigkill_at_random_moments(tmp_path):
    """A real process killed at random moments while writing 300 files: the next run finds old or new, whole."""
    script = tmp_path / "writer.py"
    script.write_text(WRITER)
    work = tmp_path / "work"
    work.mkdir()
    target = work / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    subprocess.run([sys.executable, str(script), str(target), "a"], check=True, env=env, capture_output=True)
    rng = random.Random(16)
    outcomes = set()
    for trial in range(12):
        old_tag = (target / "f000").read_text()[0]
        new_tag = "b" if old_tag == "a" else "a"
        proc = subprocess.Popen([sys.executable, str(script), str(target), new_tag], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        time.sleep(rng.uniform(0.05, 0.6))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        output.recover(target)
        tags = {p.read_text() for p in target.iterdir()}
        assert len(tags) == 1 and len(os.listdir(target)) == 300, "a mix of two writes"
        outcomes.add(tags.pop()[0] == new_tag)
        assert_only(work, "out")
    assert outcomes  # at least one outcome seen; which ones depends on timing


def test_out_paths_that_cannot_be_folders_exit_2(tmp_path, capsys, monkeypatch):
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    design = str(ROOT / "parts" / "two-tape-prototype.toml")
    for argv in (["config", design, "--out", str(a_file)],
                 ["sweep", design, "--vary", "rollers.core_diameter_mm=29,30", "--out", str(a_file), "--no-progress",
                  "--no-plots"]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert f"--out {a_file}: is a file, not a folder" in err
        assert a_file.read_text() == "x"
    monkeypatch.chdir(tmp_path)
    assert main(["config", design, "--out", "."]) == 2
    assert "cannot be the current folder" in capsys.readouterr().err


def test_out_on_a_read_only_filesystem_exits_2(tmp_path, capsys, monkeypatch):
    ro = tmp_path / "ro"
    ro.mkdir()
    mounted = os.geteuid() == 0 and subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=64k,ro", "tmpfs", str(ro)], capture_output=True).returncode == 0
    if not mounted:
        real = os.mkdir

        def ro_mkdir(path, *a, **k):
            if str(path).startswith(str(ro)):
                raise OSError(errno.EROFS, "Read-only file system", str(path))
            return real(path, *a, **k)

        monkeypatch.setattr(os, "mkdir", ro_mkdir)
    try:
        design = str(ROOT / "parts" / "two-tape-prototype.toml")
        for argv in (["config", design, "--out", str(ro / "c")],
                     ["sweep", design, "--vary", "rollers.core_diameter_mm=29,30", "--out", str(ro / "s"),
                      "--no-progress", "--no-plots"]):
            assert main(argv) == 2
            assert "Read-only file system" in capsys.readouterr().err
        assert os.listdir(ro) == []
    finally:
        if mounted:
            subprocess.run(["umount", str(ro)], check=True)


def test_config_rewrite_keeps_other_files(tmp_path, capsys):
    design = str(ROOT / "parts" / "two-tape-prototype.toml")
    out = tmp_path / "ctl"
    assert main(["config", design, "--out", str(out)]) == 0
    (out / "notes.txt").write_text("mine")
    assert main(["config", design, "--out", str(out)]) == 0
    assert sorted(os.listdir(out)) == ["controller.json", "notes.txt", "program.json"]
    assert_only(tmp_path, "ctl")


def test_a_real_build_killed_at_random_moments(tmp_path):
    """`vinedesign build` itself, SIGKILLed at random moments: after recovery the folder is one whole build."""
    work = tmp_path / "work"
    work.mkdir()
    target = work / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    design = str(ROOT / "parts" / "two-tape-prototype.toml")
    cmd = [sys.executable, "-m", "vinedesign", "build", design, "--out", str(target)]
    subprocess.run(cmd, check=True, env=env, capture_output=True)
    (target / "cal.json").write_text("{}")
    t0 = time.monotonic()
    subprocess.run(cmd + ["--set", "rollers.gear_face_width_mm=5"], check=True, env=env, capture_output=True)
    seconds = time.monotonic() - t0
    rng = random.Random(1600)
    for trial in range(2):
        face = 5.5 + trial
        proc = subprocess.Popen(cmd + ["--set", f"rollers.gear_face_width_mm={face}"], env=env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(rng.uniform(0.5, 1.2) * seconds)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        output.recover(target)
        record = json.loads((target / "manifest.json").read_text())
        expected = {f["file"] for f in record["files"]} | set(record["assembly"]) | {"manifest.json", "cal.json"}
        assert set(os.listdir(target)) == expected, "a build with missing or extra files"
        assert (target / "cal.json").read_text() == "{}"
        for f in record["files"]:  # every STL is the one its manifest describes
            mesh = trimesh.load(target / f["file"], file_type="stl")
            assert mesh.is_watertight and mesh.volume == pytest.approx(f["volume_mm3"], rel=1e-4)
        assert record["design"]["rollers"]["gear_face_width_mm"] in (5.0, face, face - 1.0)
        assert_only(work, "out")


def test_a_mount_point_cannot_be_swapped(tmp_path, capsys, monkeypatch):
    """A folder that is a mount point cannot be renamed: refused before anything is written."""
    mp = tmp_path / "mp"
    mp.mkdir()
    (mp / "old.txt").write_text("old")
    mounted = os.geteuid() == 0 and subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mp)], capture_output=True).returncode == 0
    if not mounted:  # stand-in: the staging folder reports another device than the target
        real = os.stat

        def other_device(path, *a, **k):
            st_ = real(path, *a, **k)
            if str(path).endswith(output.STAGING_SUFFIX):
                return os.stat_result((st_.st_mode, st_.st_ino, st_.st_dev + 1, *tuple(st_)[3:]))
            return st_

        monkeypatch.setattr(os, "stat", other_device)
    try:
        (mp / "old.txt").write_text("old")
        design = str(ROOT / "parts" / "two-tape-prototype.toml")
        assert main(["config", design, "--out", str(mp)]) == 2
        assert "is a mount point" in capsys.readouterr().err
        assert os.listdir(mp) == ["old.txt"]
        assert_only(tmp_path, "mp")
    finally:
        if mounted:
            subprocess.run(["umount", str(mp)], check=True)
