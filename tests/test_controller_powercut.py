"""Power cut at every filesystem write point of a commit (MicroPython unix port, littlefs).

The firmware's own Store (controller/vine_store.py) pushes a new configuration over an old one
on a littlefs image in a RAM block device that fails after N writes (tearing the failing write
in half). After each cut the image is mounted afresh, as at the next boot: the active
configuration must be exactly the old one or the new one, and pass the firmware's checks.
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
import sys, json, vfs
FW = sys.argv[1]
sys.path[:0] = [FW, FW + "/sim"]
import blockdev, vine_store, vine_config
from vine_proto import crc32
OLD = open(sys.argv[2], "rb").read()
NEW = open(sys.argv[3], "rb").read()

def push(st, data):
    st.begin("config", len(data), crc32(data))
    for off in range(0, len(data), 256):
        st.data(off, data[off:off + 256])
    st.end()
    st.commit("config")

bd = blockdev.RAMBlockDev(512, 128)
vfs.VfsLfs2.mkfs(bd)
vfs.mount(vfs.VfsLfs2(bd), "/f")
push(vine_store.Store("/f"), OLD)
vfs.umount("/f")
base = bytes(bd.data)
results = []
for n in range(5000):
    bd = blockdev.RAMBlockDev(512, 128, base)
    vfs.mount(vfs.VfsLfs2(bd), "/f")
    bd.fail_after = n
    st = vine_store.Store("/f")
    try:
        push(st, NEW)
        finished = True
    except Exception:
        finished = False
        try:
            st.abort()  # close the staged file now rather than in a garbage-collector finaliser
        except Exception:
            pass
    try:
        vfs.umount("/f")
    except Exception:
        pass
    # Power back on: mount the image as the cut left it; the Store recovers at boot.
    bd2 = blockdev.RAMBlockDev(512, 128, bd.data)
    vfs.mount(vfs.VfsLfs2(bd2), "/f")
    got = vine_store.Store("/f").load("config", vine_config.check_config)
    results.append([n, finished, bd.writes, got[0] if got else None, got[3] if got else None])
    vfs.umount("/f")
    if finished:
        break
print("RESULTS " + json.dumps(results))
"""


def test_power_cut_at_every_write_point_leaves_old_or_new_config(tmp_path):
    design = load_design("parts/two-tape-prototype.toml")
    old_cfg = C.build_config(design)
    new_cfg = copy.deepcopy(old_cfg)
    new_cfg["motion"]["growth_speed_mm_per_s"] = 12.5
    new_cfg["provenance"]["note"] = "n" * 1500  # a larger file: more blocks, more write points
    old, new = C.dump(old_cfg), C.dump(new_cfg)
    (tmp_path / "old.json").write_bytes(old)
    (tmp_path / "new.json").write_bytes(new)
    (tmp_path / "cut.py").write_text(SCRIPT)
    r = subprocess.run(micropython_command() + [str(tmp_path / "cut.py"), str(firmware_dir()),
                                                str(tmp_path / "old.json"), str(tmp_path / "new.json")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip(), (r.returncode, r.stdout[-500:], r.stderr[-2000:])
    assert "Traceback" not in r.stdout, r.stdout[:1500]
    results = json.loads(r.stdout.split("RESULTS ", 1)[1])
    crc_old, crc_new = zlib.crc32(old), zlib.crc32(new)
    assert results[-1][1] is True, "the commit never completed"
    cuts = results[:-1]
    assert len(cuts) >= 10  # a commit writes the staged file, the last-known-good copy and renames
    for n, finished, writes, crc, source in results:
        assert crc in (crc_old, crc_new), (n, crc)
        assert source == "active", (n, source)  # the active file itself is always whole
    outcomes = [crc for _, _, _, crc, _ in cuts]
    assert outcomes[0] == crc_old and results[-1][3] == crc_new
    # Once the new configuration is active, no later cut brings the old one back.
    first_new = outcomes.index(crc_new) if crc_new in outcomes else len(outcomes)
    assert all(c == crc_new for c in outcomes[first_new:])

