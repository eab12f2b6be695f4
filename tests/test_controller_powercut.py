"""A kill at every flash write of a push of a configuration and its program together.

The firmware's own Device (controller/main.py, with vine_store's pair on littlefs) serves a
whole push, frame by frame as the host sends it, on a littlefs image in a RAM block device
that fails after N writes (tearing the failing write in half, every later write failing too).
For every N, two things are checked: what the device reports right after the failed push,
without a reboot (a refused push: the board must be exactly as it was), and what it loads from
the image at the next boot (a power cut). Both must be the old pair or the new pair, whole,
never the new configuration with the old program or the other way round.
"""

from __future__ import annotations

import copy
import json
import subprocess
import zlib

from vinedesign.controller import config as C
from vinedesign.controller.sim import firmware_dir, micropython_command
from vinedesign.device import load_design

SCRIPT = r"""
import sys, json, vfs, binascii, os
FW = sys.argv[1]
sys.path[:0] = [FW, FW + "/sim"]
import blockdev, main
import vine_proto as P
DOCS = [open(a, "rb").read() for a in sys.argv[2:7]]
OLDER = [("config", DOCS[0]), ("program", DOCS[4])]  # becomes the last known good pair
OLD = [("config", DOCS[0]), ("program", DOCS[1])]
NEW = [("config", DOCS[2]), ("program", DOCS[3])]


class Out:
    def write(self, b):
        pass


def lines(docs, first):
    # The host's frames of a push: hello, begin/data/end/verify for each document, one commit.
    seq = [first]

    def f(kind, args):
        seq[0] += 1
        args["c"] = "host"
        return P.encode(seq[0], kind, args)[:-1]
    out = [f("hello", {"proto": P.PROTOCOL_VERSION})]
    for doc, data in docs:
        out.append(f("begin", {"doc": doc, "size": len(data), "crc": P.crc32(data)}))
        for off in range(0, len(data), 288):
            out.append(f("data", {"off": off, "b64": binascii.b2a_base64(data[off:off + 288]).decode().strip()}))
        out.append(f("end", {}))
        out.append(f("verify", {"doc": doc}))
    out.append(f("commit", {"docs": dict((d, P.crc32(data)) for d, data in docs)}))
    return out


def push(dev, frames):
    for ln in frames:
        r = dev.handle_line(ln)
        if r.split(b" ", 2)[1] != b"ok":
            return r.decode()[:200]
    return None


def state(dev):
    return [dev.config[0] if dev.config else None, dev.program[0] if dev.program else None,
            dev.config[3] if dev.config else None]


BLOCKS = 256
bd = blockdev.RAMBlockDev(512, BLOCKS)
vfs.VfsLfs2.mkfs(bd)
vfs.mount(vfs.VfsLfs2(bd), "/f")
assert push(main.Device("/f", Out()), lines(OLDER, 10)) is None
assert push(main.Device("/f", Out()), lines(OLD, 100)) is None
vfs.umount("/f")
base = bytes(bd.data)
new_lines = lines(NEW, 1000)
results = []
for n in range(100000):
    bd = blockdev.RAMBlockDev(512, BLOCKS, base)
    vfs.mount(vfs.VfsLfs2(bd), "/f")
    dev = main.Device("/f", Out())
    bd.fail_after = bd.writes + n
    start = bd.writes
    err = push(dev, new_lines)
    ram = state(dev)
    try:
        vfs.umount("/f")
    except Exception:
        pass
    # Power back on: mount the image as the cut left it; the device boots from it.
    bd2 = blockdev.RAMBlockDev(512, BLOCKS, bd.data)
    vfs.mount(vfs.VfsLfs2(bd2), "/f")
    boot = state(main.Device("/f", Out()))
    left = sorted(e[0] for e in os.ilistdir("/f"))
    results.append([n, err is None, bd.writes - start, ram, boot, err, left])
    vfs.umount("/f")
    if bd.writes - start <= n:
        break  # no write failed: the push ran whole
print("RESULTS " + json.dumps(results))
"""


def test_kill_at_every_flash_write_of_a_pair_push_leaves_the_old_or_the_new_pair(tmp_path):
    design = load_design("parts/two-tape-prototype.toml")
    old_cfg = C.build_config(design)
    new_cfg = copy.deepcopy(old_cfg)
    new_cfg["motion"]["growth_speed_mm_per_s"] = 12.5
    new_cfg["provenance"]["note"] = "n" * 1500  # a larger file: more blocks, more write points
    old_prog = C.build_program({"steps": [{"op": "grow", "length_mm": 30.0}]}, old_cfg)
    new_prog = C.build_program({"steps": [{"op": "grow", "length_mm": 150.0}, {"op": "wrinkle", "side": "left"},
                                          {"op": "grow", "length_mm": 150.0}]}, new_cfg)
    older_prog = C.build_program({"steps": [{"op": "grow", "length_mm": 5.0}]}, old_cfg)
    docs = [C.dump(old_cfg), C.dump(old_prog), C.dump(new_cfg), C.dump(new_prog), C.dump(older_prog)]
    args = []
    for i, d in enumerate(docs):
        (tmp_path / f"d{i}.json").write_bytes(d)
        args.append(str(tmp_path / f"d{i}.json"))
    (tmp_path / "cut.py").write_text(SCRIPT)
    r = subprocess.run(micropython_command() + [str(tmp_path / "cut.py"), str(firmware_dir())] + args,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and "RESULTS " in r.stdout, (r.returncode, r.stdout[-500:], r.stderr[-2000:])
    results = json.loads(r.stdout.split("RESULTS ", 1)[1])
    old = [zlib.crc32(docs[0]), zlib.crc32(docs[1]), "active"]
    new = [zlib.crc32(docs[2]), zlib.crc32(docs[3]), "active"]
    assert results[-1][1] is True and results[-1][4] == new, "the push never completed"
    cuts = results[:-1]
    # A cut after the pointer's rename (while old files are removed) is a push that succeeded.
    assert all(finished == (boot == new) for _, finished, _, _, boot, _, _ in results)
    # A push writes both staged documents and the pointer: dozens of write points.
    assert len(cuts) >= 20, len(cuts)
    for n, finished, writes, ram, boot, err, left in results:
        assert boot in (old, new), (n, boot, err)
        # Refused by the failed write, the device reports what it holds: the same pair.
        assert ram == boot, (n, ram, boot, err)
        if not finished:
            assert "E_FS" in err or "err" in err, (n, err)
    outcomes = [boot for _, _, _, _, boot, _, _ in cuts]
    assert outcomes[0] == old
    # The old pair up to one write (the pointer's rename), the new pair from it on; after the
    # rename the files of the pair before the last known good are removed (more write points).
    first_new = outcomes.index(new) if new in outcomes else len(outcomes)
    assert all(o == old for o in outcomes[:first_new]) and all(o == new for o in outcomes[first_new:])
    assert 0 < first_new < len(outcomes), first_new
    # At the next boot nothing is left of a cut-short staging: only the named pair files.
    for n, finished, writes, ram, boot, err, left in results:
        assert "pair.tmp" not in left and len([f for f in left if f.startswith("controller.")]) <= 2, (n, left)


def _run(tmp_path, body, docs):
    args = []
    for i, d in enumerate(docs):
        (tmp_path / f"f{i}.json").write_bytes(d)
        args.append(str(tmp_path / f"f{i}.json"))
    # The kill script's helpers (frames of a push, state of a device), then the case's body.
    helpers = SCRIPT.split("BLOCKS = 256")[0]
    (tmp_path / "case.py").write_text(helpers + body)
    r = subprocess.run(micropython_command() + [str(tmp_path / "case.py"), str(firmware_dir())] + args,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "OUT " in r.stdout, (r.stdout[-500:], r.stderr[-2000:])
    return json.loads(r.stdout.split("OUT ", 1)[1])


def test_a_damaged_pair_falls_back_to_the_last_known_good_pair_whole(tmp_path):
    design = load_design("parts/two-tape-prototype.toml")
    cfg_a = C.build_config(design)
    cfg_b = copy.deepcopy(cfg_a)
    cfg_b["motion"]["growth_speed_mm_per_s"] = 12.5
    prog_a = C.build_program({"steps": [{"op": "grow", "length_mm": 30.0}]}, cfg_a)
    prog_b = C.build_program({"steps": [{"op": "grow", "length_mm": 60.0}]}, cfg_b)
    docs = [C.dump(cfg_a), C.dump(prog_a), C.dump(cfg_b), C.dump(prog_b), C.dump(prog_a)]
    body = r"""
out = {}
for damaged in ("program", "config"):
    bd = blockdev.RAMBlockDev(512, 256)
    vfs.VfsLfs2.mkfs(bd)
    vfs.mount(vfs.VfsLfs2(bd), "/f")
    dev = main.Device("/f", Out())
    assert push(dev, lines(OLD, 10)) is None
    assert push(dev, lines(NEW, 100)) is None
    name = dev.store.entry(damaged)[0]
    data = bytearray(open("/f/" + name, "rb").read())
    data[40] ^= 1  # one flipped bit in the new pair's document
    with open("/f/" + name, "wb") as f:
        f.write(data)
    boot = main.Device("/f", Out())
    out[damaged] = state(boot) + [boot.boot_note]
    vfs.umount("/f")
# A board that firmware 0.1 left: controller.json and program.json, no pointer.
bd = blockdev.RAMBlockDev(512, 256)
vfs.VfsLfs2.mkfs(bd)
vfs.mount(vfs.VfsLfs2(bd), "/f")
for name, data in (("controller.json", OLD[0][1]), ("program.json", OLD[1][1])):
    with open("/f/" + name, "wb") as f:
        f.write(data)
out["legacy"] = state(main.Device("/f", Out()))
dev = main.Device("/f", Out())
assert push(dev, lines(NEW, 10)) is None
out["legacy_then_push"] = state(main.Device("/f", Out())) + [sorted(e[0] for e in os.ilistdir("/f"))]
print("OUT " + json.dumps(out))
"""
    out = _run(tmp_path, body, docs)
    a = [zlib.crc32(docs[0]), zlib.crc32(docs[1])]
    b = [zlib.crc32(docs[2]), zlib.crc32(docs[3])]
    for damaged in ("program", "config"):
        crc_c, crc_p, source, note = out[damaged]
        # Never the new configuration with the old program: the old pair, both documents.
        assert [crc_c, crc_p] == a and source == "lkg", (damaged, out[damaged])
        assert note.startswith("active pair not loaded") and "the pointer says" in note, note
    assert out["legacy"] == a + ["active"]
    crc_c, crc_p, source, files = out["legacy_then_push"]
    assert [crc_c, crc_p] == b and source == "active"
    assert {"controller.json", "program.json", "pair.json"} <= set(files) and "pair.tmp" not in files
