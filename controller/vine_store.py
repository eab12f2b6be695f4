"""The device's documents on flash: staged transfer, atomic commit, last known good.

Each document (``config`` -> controller.json, ``program`` -> program.json) lives in one file.
A push writes ``<name>.new``; commit copies the active file to ``<name>.lkg`` (through a
temporary file and a rename) and then renames ``<name>.new`` over the active file. On
littlefs a rename over an existing file is atomic even on power loss, so at every instant
the active file is either the old or the new document, whole. The bytes are stored as
received and their CRC-32 is computed from the file, never from a re-serialisation.
"""

import json
import os

from vine_proto import ProtoError, crc32

DOCS = {"config": "controller.json", "program": "program.json"}
MAX_BYTES = {"config": 16384, "program": 32768}
CHUNK = 512


def _exists(path):
    try:
        os.stat(path)
        return True
    except OSError:
        return False


def _remove(path):
    try:
        os.remove(path)
    except OSError:
        pass


class Store:
    """Documents under directory ``root`` ("" for the filesystem root of the board)."""

    def __init__(self, root, feed=None):
        self.root = root
        self.feed = feed or (lambda: None)  # called during long writes (watchdog)
        self.xfer = None  # open staged transfer: dict(doc, size, crc, got, f, run)
        self.recover()

    def path(self, doc, suffix=""):
        return self.root + "/" + DOCS[doc] + suffix

    def recover(self):
        """At boot: drop temporary files a power cut may have left."""
        for doc in DOCS:
            _remove(self.path(doc, ".new"))
            _remove(self.path(doc, ".tmp"))

    def read(self, doc, suffix=""):
        """Bytes of a stored document, or None."""
        try:
            with open(self.path(doc, suffix), "rb") as f:
                return f.read()
        except OSError:
            return None

    def read_part(self, doc, suffix, off, n):
        """``(bytes, size)``: up to ``n`` bytes from ``off`` of a stored document."""
        try:
            size = os.stat(self.path(doc, suffix))[6]
            with open(self.path(doc, suffix), "rb") as f:
                f.seek(off)
                return f.read(n), size
        except OSError as e:
            raise ProtoError(20, "cannot read %s: %s" % (doc, e))

    def load(self, doc, check):
        """``(crc, parsed, checked, source)`` of the active document, falling back to the
        last known good copy when the active one does not parse or check; None if neither."""
        for suffix in ("", ".lkg"):
            data = self.read(doc, suffix)
            if data is None:
                continue
            try:
                parsed = json.loads(data)
                return crc32(data), parsed, check(parsed), ("active" if suffix == "" else "lkg")
            except Exception:
                continue
        return None

    # -- staged transfer -------------------------------------------------------------
    def begin(self, doc, size, crc):
        if doc not in DOCS:
            raise ProtoError(7, "doc = %r: unknown document; valid: 'config' or 'program'" % (doc,))
        if size > MAX_BYTES[doc]:
            raise ProtoError(11, "%s of %d bytes; the device accepts at most %d" % (doc, size, MAX_BYTES[doc]))
        self.abort()
        try:
            f = open(self.path(doc, ".new"), "wb")
        except OSError as e:
            raise ProtoError(20, "cannot open staging file: %s" % e)
        self.xfer = {"doc": doc, "size": size, "crc": crc, "got": 0, "f": f, "run": 0}

    def data(self, off, chunk):
        x = self.xfer
        if x is None or x["f"] is None:
            raise ProtoError(13, "send begin first")
        if off != x["got"]:
            raise ProtoError(12, "offset %d, expected %d" % (off, x["got"]))
        if x["got"] + len(chunk) > x["size"]:
            raise ProtoError(14, "%d bytes would exceed the declared %d" % (x["got"] + len(chunk), x["size"]))
        try:
            x["f"].write(chunk)
        except OSError as e:
            self.abort()
            raise ProtoError(20, "write failed: %s" % e)
        x["got"] += len(chunk)
        return x["got"]

    def end(self):
        """Close the staged file and return its bytes after checking size and CRC."""
        x = self.xfer
        if x is None or x["f"] is None:
            raise ProtoError(13, "send begin first")
        try:
            x["f"].close()
        except OSError as e:
            self.abort()
            raise ProtoError(20, "close failed: %s" % e)
        x["f"] = None
        data = self.read(x["doc"], ".new") or b""
        if len(data) != x["size"]:
            self.abort()
            raise ProtoError(14, "staged %d bytes, declared %d" % (len(data), x["size"]))
        if crc32(data) != x["crc"]:
            self.abort()
            raise ProtoError(15, "staged %08x, declared %08x" % (crc32(data), x["crc"]))
        return data

    def abort(self):
        """Forget any staged transfer (the active document is untouched)."""
        x = self.xfer
        self.xfer = None
        if x is not None:
            if x["f"] is not None:
                try:
                    x["f"].close()
                except OSError:
                    pass
            _remove(self.path(x["doc"], ".new"))

    def commit(self, doc):
        """Keep the active file as last known good, then rename the staged file over it."""
        self.xfer = None
        active = self.path(doc)
        try:
            if _exists(active):
                tmp = self.path(doc, ".tmp")
                with open(active, "rb") as src, open(tmp, "wb") as dst:
                    while True:
                        b = src.read(CHUNK)
                        if not b:
                            break
                        dst.write(b)
                        self.feed()
                os.rename(tmp, self.path(doc, ".lkg"))
            os.rename(self.path(doc, ".new"), active)
        except OSError as e:
            raise ProtoError(20, "commit failed, the active %s is unchanged or whole: %s" % (doc, e))
