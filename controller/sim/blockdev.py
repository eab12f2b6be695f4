"""Block devices for the simulated board's flash (MicroPython unix port).

``FileBlockDev`` keeps the littlefs image in a file, so the simulated board keeps its
documents across restarts. ``RAMBlockDev`` holds it in memory and can fail after a given
number of writes (``fail_after``): the failing write is torn in half and it and every later
write or erase report EIO (-5), to model a power cut at every write point. Both follow the extended block protocol (``writeblocks(block, buf, off)``,
erase through ``ioctl(6)``), as littlefs uses.
"""


class RAMBlockDev:
    def __init__(self, block_size=512, blocks=128, data=None):
        self.bs = block_size
        self.blocks = blocks
        self.data = bytearray(data) if data is not None else bytearray(b"\xff" * (block_size * blocks))
        self.writes = 0
        self.fail_after = None

    def _write_point(self):
        self.writes += 1
        return self.fail_after is not None and self.writes > self.fail_after

    # Copies are byte loops: littlefs may call in while the heap is locked (a file closed by
    # the garbage collector), where slicing, which allocates, would fail.
    def readblocks(self, block, buf, off=0):
        a = block * self.bs + off
        d = self.data
        for i in range(len(buf)):
            buf[i] = d[a + i]

    def writeblocks(self, block, buf, off=None):
        a = block * self.bs + (off or 0)
        d = self.data
        n = len(buf)
        cut = self._write_point()
        if cut:
            n //= 2
        for i in range(n):
            d[a + i] = buf[i]
        if cut:
            return -5  # EIO: littlefs sees a failed program, like a flash driver's error

    def ioctl(self, op, arg):
        if op == 4:
            return self.blocks
        if op == 5:
            return self.bs
        if op == 6:
            if self._write_point():
                return -5
            a = arg * self.bs
            d = self.data
            for i in range(a, a + self.bs):
                d[i] = 0xFF
            return 0
        return 0


class FileBlockDev:
    def __init__(self, path, block_size=4096, blocks=64):
        self.bs = block_size
        self.blocks = blocks
        try:
            self.f = open(path, "r+b")
        except OSError:
            blank = b"\xff" * block_size
            with open(path, "wb") as f:
                for _ in range(blocks):
                    f.write(blank)
            self.f = open(path, "r+b")

    def readblocks(self, block, buf, off=0):
        self.f.seek(block * self.bs + off)
        self.f.readinto(buf)

    def writeblocks(self, block, buf, off=None):
        self.f.seek(block * self.bs + (off or 0))
        self.f.write(buf)
        self.f.flush()

    def ioctl(self, op, arg):
        if op == 4:
            return self.blocks
        if op == 5:
            return self.bs
        if op == 6:
            self.f.seek(arg * self.bs)
            self.f.write(b"\xff" * self.bs)
            self.f.flush()
            return 0
        return 0
