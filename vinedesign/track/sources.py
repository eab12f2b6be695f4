"""Where frames come from: a camera index, a video file or stream URL, or a folder of images.

:func:`open_source` checks the source before the first frame (a missing file, an empty folder, a
camera that does not open are :class:`InputError`, exit 2) and returns an iterator of 8-bit BGR
frames. The simulated table (``sim``) is not a source here: ``vinedesign track --camera sim``
renders its own frames (render.py) and the grow loop owns its simulated world.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterator

import numpy as np

from vinedesign.errors import InputError

#: Image files a folder source reads (by suffix, case-insensitive), in name order.
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")
#: Largest camera index accepted (V4L2 numbers devices from 0; a machine has a handful).
MAX_CAMERA_INDEX = 63
VALID = "a camera index (0), a video file, a stream URL (rtsp://, http://), or a folder of images (.png, .jpg)"


def _capture_frames(cap, what: str, max_frames: int | None) -> Iterator[np.ndarray]:
    try:
        n = 0
        while max_frames is None or n < max_frames:
            ok, frame = cap.read()
            if not ok or frame is None:
                return
            n += 1
            yield frame
    finally:
        cap.release()


def _folder_frames(files: list[Path], max_frames: int | None) -> Iterator[np.ndarray]:
    import cv2

    for path in files[:max_frames]:
        frame = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if frame is None:
            raise InputError(f"--camera image {str(path)!r}: is not a readable image; valid: PNG, JPEG, BMP or TIFF files")
        yield frame


def open_source(spec: str, max_frames: int | None = None) -> Iterator[np.ndarray]:
    """Frames of ``spec`` (see the module docstring), at most ``max_frames`` of them."""
    import cv2

    spec = str(spec)
    if not spec or "\x00" in spec:
        raise InputError(f"--camera = {spec!r}: is empty; valid: {VALID}")
    if spec.isascii() and spec.isdigit():
        if int(spec) > MAX_CAMERA_INDEX:
            raise InputError(f"--camera = {spec[:20]!r}: camera index above {MAX_CAMERA_INDEX}; valid: {VALID}")
        cap = cv2.VideoCapture(int(spec))
        if not cap.isOpened():
            raise InputError(f"--camera = {spec!r}: camera {spec} could not be opened (none attached, or in use); valid: {VALID}")
        return _capture_frames(cap, f"camera {spec}", max_frames)
    if "://" in spec:
        cap = cv2.VideoCapture(spec)
        if not cap.isOpened():
            raise InputError(f"--camera = {spec!r}: the stream could not be opened; valid: {VALID}")
        return _capture_frames(cap, spec, max_frames)
    path = Path(spec)
    try:
        os.stat(path)
    except FileNotFoundError:
        raise InputError(f"--camera = {spec!r}: no such file or folder; valid: {VALID}") from None
    except (OSError, ValueError) as exc:  # a name too long, a NUL, no permission
        raise InputError(f"--camera = {spec[:80]!r}: cannot be read ({getattr(exc, 'strerror', None) or exc}); "
                         f"valid: {VALID}") from None
    if path.is_dir():
        files = sorted((p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file()), key=lambda p: p.name)
        if not files:
            raise InputError(f"--camera = {spec!r}: the folder holds no images ({', '.join(IMAGE_SUFFIXES)}); valid: {VALID}")
        return _folder_frames(files, max_frames)
    if not path.is_file() or not os.access(path, os.R_OK):
        raise InputError(f"--camera = {spec!r}: is not a readable regular file; valid: {VALID}")
    if path.suffix.lower() in IMAGE_SUFFIXES:
        return _folder_frames([path], max_frames)
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise InputError(f"--camera = {spec!r}: is not a video OpenCV can read; valid: {VALID}")
    return _capture_frames(cap, spec, max_frames)
