"""The device's documents on flash: staged transfer, one atomic commit of the pair, last known good.

The board holds a *pair*: a configuration and the program pushed with it. On flash:

* ``controller.<g>.json``, ``program.<g>.json``: documents, each written once under a fresh
  generation number ``g`` and never changed afterwards; the bytes are stored as received.
* ``pair.json``: the pointer, ``{"gen": g, "active": PAIR, "lkg": PAIR or null}`` with
  ``PAIR = {"config": [file, crc, size] or null, "program": [file, crc, size] or null}``.
* ``pair.tmp``: the next pointer while it is being written.

A push stages each document into a file of the next generation (nothing names it yet), checks
them together, then commits by writing the new pointer to ``pair.tmp`` and renaming it over
``pair.json``. On littlefs a rename over an existing file is atomic even on power loss, so at
every instant the board holds the old pair or the new pair, whole: a cut or a refusal before
the rename leaves the old pair, with its CRCs, exactly as it was. The pair that was active
becomes the last known good (``lkg``), a pair too, so a program is never paired with a
configuration it was not pushed with. Files the pointer does not name (a staging cut short,
the pair before the last known good) are removed at boot and after each commit.

A board written by firmware 0.1 (``controller.json`` / ``program.json`` and no pointer) boots
with those two files as its active pair; its first commit writes a pointer.
"""

import json
import os

from vine_proto import ProtoError, crc32

DOCS = {"config": "controller", "program": "program"}
LEGACY = {"config": "controller.json", "program": "program.json"}
MAX_BYTES = {"config": 16384, "program": 32768}
POINTER = "pair.json"
POINTER_TMP = "pair.tmp"


def _remove(path):
    try:
        os.remove(path)
    except OSError:
        pass


def _is_ours(name):
    """A document file of some generation, or a staging left by firmware 0.1."""
    for base in DOCS.values():
        if name.startswith(base + ".") and name.endswith(".json") and name[len(base) + 1:-5].isdigit():
            return True
    for legacy in LEGACY.values():
        if name in (legacy + ".new", legacy + ".tmp"):
            return True
    return False


class Store:
    """The pair of documents under directory ``root`` ("" for the board's filesystem root)."""

    def __init__(self, root, feed=None):
        self.root = root
        self.feed = feed or (lambda: None)  # called during long writes (watchdog)
        self.xfer = None  # open transfer: dict(doc, size, crc, got, f, name)
        self.staged = {}  # doc -> [file, crc, size]: transfers closed and checked, not committed
        self.pointer = None
        self.recover()

    def path(self, name):
        return self.root + "/" + name

    # -- boot --------------------------------------------------------------------------
    def recover(self):
        """At boot: read the pointer and drop every file it does not name."""
        _remove(self.path(POINTER_TMP))
        self.pointer = self._read_pointer()
        self.gc()

    def _read_pointer(self):
        data = self.read(POINTER)
        if data is not None:
            try:
                p = json.loads(data)
                if isinstance(p, dict) and isinstance(p.get("gen"), int) and isinstance(p.get("active"), dict):
                    return p
            except ValueError:
                pass
        # No pointer (a blank board, or one written by firmware 0.1): the legacy files, if any.
        pair = {}
        for doc, name in LEGACY.items():
            pair[doc] = [name, None, None] if self.read(name) is not None else None
        return {"gen": 0, "active": pair, "lkg": None}

    def named(self):
        """Files the pointer or a staged transfer names."""
        out = set()
        for which in ("active", "lkg"):
            pair = self.pointer.get(which) or {}
            for e in pair.values():
                if e:
                    out.add(e[0])
        for e in self.staged.values():
            out.add(e[0])
        if self.xfer is not None:
            out.add(self.xfer["name"])
        return out

    def gc(self):
        """Remove document files no pointer names (failures are harmless: retried at boot)."""
        keep = self.named()
        try:
            names = [e[0] for e in os.ilistdir(self.root or "/")]
        except OSError:
            return
        for name in names:
            if name not in keep and name not in (POINTER,) and _is_ours(name):
                _remove(self.path(name))

    # -- reading -----------------------------------------------------------------------
    def read(self, name):
        """Bytes of a stored file, or None."""
        try:
            with open(self.path(name), "rb") as f:
                return f.read()
        except OSError:
            return None

    def entry(self, doc, which="active"):
        """``[file, crc, size]`` of a document of the active (or last known good) pair, or None."""
        pair = self.pointer.get(which) or {}
        return pair.get(doc)

    def read_part(self, doc, off, n, which="active"):
        """``(bytes, size)``: up to ``n`` bytes from ``off`` of a document of a pair."""
        e = self.entry(doc, which)
        if e is None:
            raise ProtoError(20, "no %s on flash" % doc)
        try:
            size = os.stat(self.path(e[0]))[6]
            with open(self.path(e[0]), "rb") as f:
                f.seek(off)
                return f.read(n), size
        except OSError as ex:
            raise ProtoError(20, "cannot read %s: %s" % (doc, ex))

    def load_doc(self, e):
        """``(crc, bytes)`` of a stored document entry, checked against the pointer's CRC and size."""
        data = self.read(e[0])
        if data is None:
            raise ProtoError(20, "%s is missing" % e[0])
        crc = crc32(data)
        if (e[1] is not None and crc != e[1]) or (e[2] is not None and len(data) != e[2]):
            raise ProtoError(15, "%s: crc %08x, %d bytes; the pointer says %08x, %s bytes"
                             % (e[0], crc, len(data), e[1], e[2]))
        return crc, data

    # -- staged transfer -------------------------------------------------------------
    def begin(self, doc, size, crc):
        """Open a staged transfer of ``doc`` into a file of the next generation."""
        if doc not in DOCS:
            raise ProtoError(7, "doc = %r: unknown document; valid: 'config' or 'program'" % (doc,))
        if size > MAX_BYTES[doc]:
            raise ProtoError(11, "%s of %d bytes; the device accepts at most %d" % (doc, size, MAX_BYTES[doc]))
        self.close_xfer()
        self.drop(doc)
        name = "%s.%d.json" % (DOCS[doc], self.pointer["gen"] + 1)
        try:
            f = open(self.path(name), "wb")
        except OSError as e:
            raise ProtoError(20, "cannot open staging file: %s" % e)
        self.xfer = {"doc": doc, "size": size, "crc": crc, "got": 0, "f": f, "name": name}

    def data(self, off, chunk):
        x = self.xfer
        if x is None:
            raise ProtoError(13, "send begin first")
        if off != x["got"]:
            raise ProtoError(12, "offset %d, expected %d" % (off, x["got"]))
        if x["got"] + len(chunk) > x["size"]:
            raise ProtoError(14, "%d bytes would exceed the declared %d" % (x["got"] + len(chunk), x["size"]))
        try:
            x["f"].write(chunk)
        except OSError as e:
            self.close_xfer()
            raise ProtoError(20, "write failed: %s" % e)
        x["got"] += len(chunk)
        return x["got"]

    def end(self):
        """Close the staged file; return ``(doc, crc, bytes)`` after checking size and CRC.

        The document stays open for ``stage`` (after the caller has checked its rules) or ``close_xfer``."""
        x = self.xfer
        if x is None:
            raise ProtoError(13, "send begin first")
        f = x["f"]
        x["f"] = None
        try:
            f.close()
        except OSError as e:
            self.close_xfer()
            raise ProtoError(20, "close failed: %s" % e)
        data = self.read(x["name"]) or b""
        if len(data) != x["size"]:
            self.close_xfer()
            raise ProtoError(14, "staged %d bytes, declared %d" % (len(data), x["size"]))
        if crc32(data) != x["crc"]:
            self.close_xfer()
            raise ProtoError(15, "staged %08x, declared %08x" % (crc32(data), x["crc"]))
        return x["doc"], x["crc"], data

    def stage(self):
        """Keep the closed transfer as a staged document (its rules were checked)."""
        x = self.xfer
        self.xfer = None
        self.staged[x["doc"]] = [x["name"], x["crc"], x["size"]]

    def close_xfer(self):
        """Forget an open transfer and remove its file."""
        x = self.xfer
        self.xfer = None
        if x is not None:
            if x["f"] is not None:
                try:
                    x["f"].close()
                except OSError:
                    pass
            _remove(self.path(x["name"]))

    def drop(self, doc=None):
        """Forget staged documents (one, or all) and remove their files."""
        for d in ([doc] if doc else list(self.staged)):
            e = self.staged.pop(d, None)
            if e is not None:
                _remove(self.path(e[0]))

    def abort(self):
        """Forget every staged document and any open transfer; the pair on flash is untouched."""
        self.close_xfer()
        self.drop()

    # -- commit ------------------------------------------------------------------------
    def commit(self, pair, used="active"):
        """Make ``pair`` (``{"config": entry, "program": entry or None}``) active in one rename.

        The pair the board was using (``used``: "active", or "lkg" when the active one did not
        load) becomes the last known good. On an error the pointer on flash is re-read, so
        what the device reports is what it holds."""
        old = self.pointer
        new = {"gen": old["gen"] + 1, "active": pair, "lkg": old.get(used)}
        tmp = self.path(POINTER_TMP)
        try:
            with open(tmp, "wb") as f:
                f.write(json.dumps(new))
            self.feed()
            os.rename(tmp, self.path(POINTER))
        except OSError as e:
            _remove(tmp)
            self.staged = {}
            self.pointer = self._read_pointer()
            raise ProtoError(20, "commit failed; the board keeps the pair it had: %s" % e)
        self.pointer = new
        self.staged = {}
        self.gc()
