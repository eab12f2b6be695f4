"""``--geometry``: build every valid design's parts and check its assembly, in worker processes.

Each worker gets batches of ``(row, {"section.key": value})``, rebuilds the design from the base
values (validated again by :meth:`Design.with_values`), runs :func:`vinedesign.build.build_parts`
and, when :mod:`vinedesign.assembly` is importable, ``check_assembly``. A failure of any of
them is recorded as that row's ``geometry.reason``; it never stops the sweep.

Executors: local processes (:class:`concurrent.futures.ProcessPoolExecutor`, one per core by
default) or a Dask cluster (:func:`dask_executor`, ``--scheduler``; dask.distributed is an
optional extra, imported only then). Both give ``concurrent.futures`` futures, so the same code
submits and collects.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import multiprocessing
import os
import sys
import time
from contextlib import contextmanager
from typing import Callable, Iterator, Mapping, Sequence

from vinedesign.assembly import check_assembly
from vinedesign.build import build_parts
from vinedesign.design import design_hash
from vinedesign.device import design_from_dict
from vinedesign.errors import InputError, VineDesignError

#: Seconds to wait for a Dask scheduler before giving up (--scheduler).
CONNECT_TIMEOUT_S = 10.0
#: The base design each worker process last rebuilt, by hash (so a batch does not revalidate it).
_BASE_CACHE: dict[str, object] = {}


def _base_design(base_values: Mapping, source: str | None):
    h = design_hash(base_values)
    if h not in _BASE_CACHE:
        _BASE_CACHE.clear()
        _BASE_CACHE[h] = design_from_dict(base_values, source)
    return _BASE_CACHE[h]


def collision_text(collisions) -> str:
    """Collisions in short words: ``a x b (N mm^3 at most, in states s1, s2)``, one per pair of parts."""
    pairs: dict[tuple[str, str], tuple[float, list[str]]] = {}
    other = []
    for c in collisions:
        a, b = getattr(c, "a", None), getattr(c, "b", None)
        if a is None or b is None:
            other.append(str(c))
            continue
        vol, states = pairs.get((a, b), (0.0, []))
        state = getattr(c, "state", None)
        pairs[(a, b)] = (max(vol, float(getattr(c, "volume_mm3", 0.0) or 0.0)), states + ([str(state)] if state else []))
    words = [f"{a} x {b} ({vol:.3g} mm^3 at most" + (f", in states {', '.join(st)})" if st else ")")
             for (a, b), (vol, st) in pairs.items()]
    return "; ".join(words + other)


def build_one(design, model_tip_lift_mm: float | None = None) -> dict:
    """Build one design's parts and check its assembly; every failure becomes ``geometry.reason``.

    Returns the geometry columns of :data:`vinedesign.sweep.evaluate.GEOMETRY_COLUMNS` (times in
    s, gaps and lifts in mm; ``assembly.*`` empty when :mod:`vinedesign.assembly` is missing).
    """
    row = {"geometry.ok": False, "geometry.parts": 0, "geometry.build_s": math.nan, "assembly.ok": None,
           "assembly.collisions": "", "assembly.min_gap_mm": math.nan, "assembly.tip_lift_mm": math.nan,
           "assembly.tip_lift_error_mm": math.nan, "geometry.reason": ""}
    t0 = time.perf_counter()
    try:
        built = build_parts(design)
    except VineDesignError as exc:
        row["geometry.reason"] = str(exc)
        return row
    except Exception as exc:  # noqa: BLE001 - a kernel crash on one design must not stop the sweep
        row["geometry.reason"] = f"build raised {type(exc).__name__}: {exc}"
        return row
    row["geometry.parts"] = len(built)
    check = check_assembly
    if check is None:
        row["geometry.ok"] = True
        row["geometry.reason"] = ""
        row["geometry.build_s"] = time.perf_counter() - t0
        return row
    try:
        report = check(design)
    except VineDesignError as exc:
        row["geometry.reason"] = f"assembly check: {exc}"
        row["geometry.build_s"] = time.perf_counter() - t0
        return row
    except Exception as exc:  # noqa: BLE001
        row["geometry.reason"] = f"assembly check raised {type(exc).__name__}: {exc}"
        row["geometry.build_s"] = time.perf_counter() - t0
        return row
    row["geometry.build_s"] = time.perf_counter() - t0
    collisions = list(getattr(report, "collisions", []) or [])
    row["assembly.ok"] = bool(report.ok)
    row["assembly.collisions"] = collision_text(collisions)
    row["assembly.min_gap_mm"] = float(report.min_gap_mm)
    row["assembly.tip_lift_mm"] = float(report.tip_lift_mm)
    if model_tip_lift_mm is not None:
        row["assembly.tip_lift_error_mm"] = float(report.tip_lift_mm) - float(model_tip_lift_mm)
    row["geometry.ok"] = bool(report.ok)
    if not report.ok:
        row["geometry.reason"] = "assembly check failed" + (f": collisions {row['assembly.collisions']}" if collisions else "")
    return row


def build_batch(base_values: Mapping, source: str | None, batch: Sequence[tuple[int, dict, float]]) -> list[tuple[int, dict]]:
    """Worker entry point: ``[(row, overrides, model tip lift mm)]`` -> ``[(row, geometry columns)]``."""
    base = _base_design(base_values, source)
    out = []
    for row, overrides, tip_lift in batch:
        try:
            design = base.with_values(overrides)
        except VineDesignError as exc:
            out.append((row, {"geometry.ok": False, "geometry.reason": f"design: {exc}"}))
            continue
        out.append((row, build_one(design, tip_lift)))
    return out


def batches(items: Sequence, workers: int, largest: int = 8) -> list[list]:
    """Split work items into batches: about four per worker for balance, at most ``largest`` each."""
    if not items:
        return []
    size = max(1, min(largest, len(items) // (4 * max(1, workers))))
    return [list(items[i:i + size]) for i in range(0, len(items), size)]


def _mp_context():
    # fork starts a worker in milliseconds with vinedesign already imported; spawn (macOS,
    # Windows) re-imports the kernel in each worker.
    if sys.platform.startswith("linux"):
        return multiprocessing.get_context("fork")
    return None


@contextmanager
def local_executor(workers: int | None) -> Iterator[tuple[cf.Executor, int]]:
    """A process pool of ``workers`` processes (default: one per core)."""
    n = workers or os.cpu_count() or 1
    with cf.ProcessPoolExecutor(max_workers=n, mp_context=_mp_context()) as ex:
        yield ex, n


@contextmanager
def dask_executor(address: str) -> Iterator[tuple[cf.Executor, int]]:
    """A ``concurrent.futures`` executor on the Dask cluster at ``address`` (``tcp://HOST:PORT``)."""
    try:
        from distributed import Client
    except ImportError:
        raise InputError(f"--scheduler {address}: dask.distributed is not installed; valid: install the sweep "
                         "extra (pip install 'vinedesign[sweep]') or sweep without --scheduler") from None
    if "://" not in address:
        raise InputError(f"--scheduler {address!r}: not a scheduler address; valid: tcp://HOST:PORT")
    try:
        client = Client(address, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise InputError(f"--scheduler {address}: cannot connect to the Dask scheduler ({exc}); valid: the address "
                         "of a running scheduler (dask scheduler prints it), e.g. tcp://10.0.0.5:8786") from None
    try:
        n = max(1, sum(client.nthreads().values()))
        yield client.get_executor(pure=False), n
    finally:
        client.close()


def run_geometry(executor: cf.Executor, workers: int, base_values: Mapping, source: str | None,
                 items: Sequence[tuple[int, dict, float]], progress: Callable[[int], None] | None = None) -> dict[int, dict]:
    """Build every item on ``executor``; returns ``{row: geometry columns}``; ``progress(n)`` per finished batch."""
    futures = {executor.submit(build_batch, base_values, source, b): b for b in batches(items, workers)}
    results: dict[int, dict] = {}
    for fut in cf.as_completed(futures):
        try:
            part = fut.result()
        except Exception as exc:  # noqa: BLE001 - a dead worker loses its batch, not the sweep
            reason = f"worker failed: {type(exc).__name__}: {exc}"
            part = [(row, {"geometry.ok": False, "geometry.reason": reason}) for row, _, _ in futures[fut]]
        for row, cols in part:
            results[row] = cols
        if progress:
            progress(len(part))
    return results
