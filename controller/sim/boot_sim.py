"""Boot the unchanged firmware on the simulated board (MicroPython unix port).

Run as ``micropython controller/sim/boot_sim.py``; this directory (with the fake ``machine``)
is first on ``sys.path``, the firmware directory second. ``VINE_SIM_FLASH`` names the file
that holds the littlefs image (created and formatted when missing), mounted at ``/flash``.
The link is this process's stdin/stdout; ``vinedesign controller-sim`` bridges it to a
socket or pty.
"""

import os
import sys

here = sys.path[0]
sys.path.insert(1, here.rsplit("/", 1)[0] if "/" in here else "..")

import vfs  # noqa: E402

import blockdev  # noqa: E402

bdev = blockdev.FileBlockDev(os.getenv("VINE_SIM_FLASH") or "vine_flash.img")
try:
    fs = vfs.VfsLfs2(bdev)
except OSError:
    vfs.VfsLfs2.mkfs(bdev)
    fs = vfs.VfsLfs2(bdev)
vfs.mount(fs, "/flash")

import main  # noqa: E402

main.run("/flash")
