"""A calibration uploaded to the design page, read by the project's own reader.

The page sends the JSON object of a file written by ``vinedesign calibrate``; it is written to a
temporary file and read by :func:`vinedesign.model.calibration.load_calibration`, so an upload
gets exactly the checks (format, version, finite positive factor, ...) and the messages a
``--calibration FILE`` gets. Readings are kept by the hash of the object.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import threading
from collections import OrderedDict
from dataclasses import replace
from typing import Any

from vinedesign.model.calibration import Calibration, CalibrationFileError, load_calibration

_CACHE: OrderedDict[str, Calibration] = OrderedDict()
_LOCK = threading.Lock()


def calibration_from_upload(data: Any, name: str = "uploaded calibration") -> Calibration:
    """The :class:`Calibration` of an uploaded calibration object (CalibrationFileError if unusable)."""
    try:
        text = json.dumps(data, sort_keys=True, allow_nan=False)
    except (TypeError, ValueError):
        raise CalibrationFileError(f"{name}: not a JSON object; valid: a file written by 'vinedesign calibrate'") from None
    key = hashlib.sha256(text.encode()).hexdigest()
    with _LOCK:
        hit = _CACHE.get(key)
    if hit is not None:
        return hit
    fd, tmp = tempfile.mkstemp(prefix="vinedesign-calibration-", suffix=".json")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        cal = load_calibration(tmp)
    except CalibrationFileError as exc:  # the reader's message, naming the upload rather than the temporary file
        raise CalibrationFileError(str(exc).replace(tmp, name)) from None
    finally:
        os.unlink(tmp)
    cal = replace(cal, source=name)
    with _LOCK:
        _CACHE[key] = cal
        while len(_CACHE) > 8:
            _CACHE.popitem(last=False)
    return cal
