"""Content hashes of the documents vinedesign writes for others to read (issue 20).

A plan (``plan --json``, ``plan3d --json``), a program.json and a controller.json carry
``content_sha256``: the SHA-256 (hex) of the document's canonical JSON without that field --
keys sorted, no spaces, ASCII, numbers as Python writes them, so a JSON round trip gives the same
text (``json.loads`` reads back the float ``json.dumps`` wrote). Their readers (``config --plan``,
``push``, ``status --dir``) recompute it: a document edited after it was written -- a wrinkle's
side flipped, two grows swapped, a grow lengthened together with ``length_mm`` so that every
other check agrees, a centreline replaced -- no longer matches its hash and is refused with what
to run to write it again. The hash is a seal against mistakes and silent edits, not a signature:
whoever edits a document on purpose can recompute it (docs/planning.md, "Documents and their
hashes", says how to make a program by hand).
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

#: The field that holds a document's content hash.
HASH_FIELD = "content_sha256"


def canonical_json(doc: dict[str, Any]) -> bytes:
    """The canonical JSON of ``doc`` without :data:`HASH_FIELD`: sorted keys, no spaces, ASCII."""
    body = {k: v for k, v in doc.items() if k != HASH_FIELD}
    return json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=True).encode("ascii")


def content_hash(doc: dict[str, Any]) -> str:
    """SHA-256 (hex) of :func:`canonical_json` of ``doc``."""
    return hashlib.sha256(canonical_json(doc)).hexdigest()


def seal(doc: dict[str, Any]) -> dict[str, Any]:
    """``doc`` with its content hash set (the JSON round trip first, so the hash is of what is written)."""
    body = json.loads(json.dumps({k: v for k, v in doc.items() if k != HASH_FIELD}))
    body[HASH_FIELD] = content_hash(body)
    return body


def edited(doc: Any) -> str | None:
    """Why ``doc`` is not as it was written: None when its content hash matches, else a reason
    ("it has no content hash" or "its content hash ... does not match its content ...")."""
    if not isinstance(doc, dict):
        return "it is not a JSON object"
    own = doc.get(HASH_FIELD)
    if own is None:
        return f"it has no {HASH_FIELD} (written by hand, or by a vinedesign before issue 20)"
    if not isinstance(own, str):
        return f"its {HASH_FIELD} is not a string"
    now = content_hash(doc)
    if own != now:
        return f"its {HASH_FIELD} {own[:16]}... does not match its content ({now[:16]}...): it was edited after it was written"
    return None


__all__ = ["HASH_FIELD", "canonical_json", "content_hash", "edited", "seal"]
