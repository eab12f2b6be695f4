"""Following a live run on the design page: the log ``vinedesign grow --log RUN.jsonl`` writes.

The closed loop (:mod:`vinedesign.loop.grow`, :class:`~vinedesign.loop.grow.RunLog`) writes one
JSON record a line and flushes each, so a reader sees whole lines and at most one partial last
line. :func:`read_log` reads from a byte offset up to the last complete line and returns the
records the page draws -- the start and goal, every plan (the first and each replan, with its
centreline), every measurement of the tracked tip, the observed turns and the end -- with the
offset to ask from next time. The log must be a ``.jsonl`` file inside the served project folder.
"""

from __future__ import annotations

import json
from pathlib import Path

from vinedesign.errors import InputError

#: The records the page shows (frames and board events are left in the file).
KINDS = ("start", "plan", "measure", "turn", "end")
#: Most bytes read in one call (a long run is read in several polls).
MAX_CHUNK_BYTES = 1 << 20


def log_path(root: Path, text: object) -> Path:
    """The run log ``text`` names, inside ``root`` (InputError naming the rule otherwise)."""
    if not isinstance(text, str) or not text.strip():
        raise InputError(f"path = {text!r}: valid: a .jsonl run log inside {root}, e.g. run.jsonl "
                         "(vinedesign grow ... --log run.jsonl)")
    p = Path(text)
    full = (p if p.is_absolute() else root / p).resolve()
    if not full.is_relative_to(root):
        raise InputError(f"path = {text!r}: is outside the project folder {root}; valid: a run log inside it")
    if full.suffix != ".jsonl":
        raise InputError(f"path = {text!r}: a run log ends in .jsonl; valid: the file given to grow --log")
    if not full.is_file():
        raise InputError(f"path = {text!r}: no such file (yet); valid: the file given to grow --log, once the run "
                         "has started")
    return full


def read_log(root: Path, text: object, offset: object = 0) -> dict:
    """The records of the run log after byte ``offset``: ``{"records", "offset", "size", "path"}``.

    ``offset`` is where the previous call stopped (0 at first); the new ``offset`` is just past
    the last complete line read. A line that is not a JSON object is an InputError naming it."""
    path = log_path(root, text)
    if isinstance(offset, bool) or not isinstance(offset, int) or offset < 0:
        raise InputError(f"offset = {offset!r}: valid: a whole number of bytes >= 0 (the offset the last answer gave)")
    size = path.stat().st_size
    if offset > size:
        raise InputError(f"offset = {offset}: past the end of {text} ({size} bytes); valid: 0 to {size} "
                         "(the log was rewritten: start again from 0)")
    with open(path, "rb") as f:
        f.seek(offset)
        chunk = f.read(MAX_CHUNK_BYTES)
    end = chunk.rfind(b"\n") + 1  # whole lines only: the writer may be in the middle of one
    records, at = [], offset
    for line in chunk[:end].split(b"\n")[:-1]:
        start, at = at, at + len(line) + 1
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise InputError(f"{text}: the line at byte {start} is not JSON ({exc}); valid: a log written by "
                             "grow --log") from None
        if not isinstance(rec, dict):
            raise InputError(f"{text}: a line is a JSON {type(rec).__name__}; valid: a log written by grow --log")
        if rec.get("kind") in KINDS:
            records.append(rec)
    return {"path": str(path.relative_to(root)), "records": records, "offset": offset + end, "size": size}
