"""Running a sweep: grid in, ``results.csv``, plots and ``sweep.json`` out.

The analytic part (predictions, checks, validity, reasons) runs in this process, chunk by
chunk, vectorised; it streams to the CSV unless the rows must be kept (``--geometry`` keeps
every column until the builds are back; plots keep their columns). The geometry part runs in
worker processes, or on a Dask cluster with ``scheduler``.
"""

from __future__ import annotations

import math
import os
import platform
import shutil
import sys
import time
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from vinedesign.errors import InputError
from vinedesign.sweep import geometry as geo
from vinedesign.sweep.evaluate import GEOMETRY_COLUMNS, columns, evaluate_chunk
from vinedesign.sweep.grid import Grid
from vinedesign.sweep.output import CsvWriter, write_json
from vinedesign.sweep.plots import GEOMETRY_PLOT_OUTPUTS, PLOT_OUTPUTS, plot_sweep
from vinedesign.sweep.validity import RuleMasks

#: Rows evaluated per vectorised call (about 100 MB of temporaries).
DEFAULT_CHUNK_ROWS = 1 << 18
#: Bytes a kept row takes: every column (geometry sweeps), or the plotted ones.
_ALL_COLUMNS_BYTES_PER_ROW = 600
_CSV_BYTES_PER_ROW_ESTIMATE = 700
RESULTS_CSV = "results.csv"
RECORD_JSON = "sweep.json"


@dataclass
class SweepResult:
    """What a sweep wrote and counted; ``data`` holds the kept columns (all of them for geometry sweeps)."""

    grid: Grid
    out_dir: Path
    csv_path: Path
    plots: list[Path]
    n_designs: int
    n_valid: int
    n_feasible: int
    n_built: int
    seconds: dict[str, float]
    record: dict
    data: dict[str, np.ndarray] = field(default_factory=dict, repr=False)


def _available_memory_bytes() -> int:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return 8 << 30


def _check_fits(grid: Grid, out_dir: Path, keep_bytes_per_row: int) -> None:
    sizes = " x ".join(str(len(a)) for a in grid.axes)
    need = grid.size * keep_bytes_per_row
    have = _available_memory_bytes() // 2
    if need > have:
        raise InputError(f"--vary: the grid has {grid.size:,} designs ({sizes}); keeping their rows for the plots or "
                         f"the geometry needs about {need / 1e9:.1f} GB, more than half the memory available "
                         f"({have / 1e9:.1f} GB); valid: at most {have // max(1, keep_bytes_per_row):,} designs "
                         "(fewer values or coarser steps), or --no-plots for an analytic sweep")
    disk = shutil.disk_usage(out_dir).free
    csv_bytes = grid.size * _CSV_BYTES_PER_ROW_ESTIMATE
    if csv_bytes > disk:
        raise InputError(f"--vary: the grid has {grid.size:,} designs ({sizes}); results.csv would take about "
                         f"{csv_bytes / 1e9:.1f} GB but {out_dir} has {disk / 1e9:.1f} GB free; valid: at most "
                         f"{disk // _CSV_BYTES_PER_ROW_ESTIMATE:,} designs")


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in ("vinedesign", "numpy", "manifold3d", "trimesh", "matplotlib"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    return out


def _progress_bar(total: int, desc: str, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=" designs", file=sys.stderr, disable=not enabled, delay=0.5,
                unit_scale=True, leave=False, dynamic_ncols=True)


def run_sweep(base, grid: Grid, out_dir: str | Path, *, geometry: bool = False, workers: int | None = None,
              scheduler: str | None = None, calibration=None, chunk_rows: int = DEFAULT_CHUNK_ROWS,
              progress: bool = True, plots: bool = True, reasons: str = "full") -> SweepResult:
    """Evaluate every design of ``grid`` around the validated ``base`` design; write results into ``out_dir``.

    ``geometry``: also build each valid design's parts and check its assembly, in ``workers``
    local processes (default one per core) or on the Dask scheduler at ``scheduler``.
    ``reasons``: ``"full"`` (the broken rules' messages) or ``"rules"`` (their names only; see
    :data:`vinedesign.sweep.validity.REASON_MODES`).
    """
    t_start = time.perf_counter()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    do_plots = plots and len(grid.axes) <= 2
    plot_cols = list(PLOT_OUTPUTS) + (list(GEOMETRY_PLOT_OUTPUTS) if geometry else [])
    keep_bytes = _ALL_COLUMNS_BYTES_PER_ROW if geometry else (8 * (len(plot_cols) + 2) if do_plots else 0)
    _check_fits(grid, out_dir, keep_bytes)

    t0 = time.perf_counter()
    masks = RuleMasks(grid, base, reasons=reasons)
    cols = columns(grid, base, geometry)
    csv_path = out_dir / RESULTS_CSV
    kept: dict[str, list[np.ndarray]] = {}
    chunks: list[dict[str, np.ndarray]] = []
    n_valid = n_feasible = 0
    t_eval = t_write = 0.0
    with CsvWriter(csv_path, cols) as writer, _progress_bar(grid.size, "sweep", progress) as bar:
        t_eval += time.perf_counter() - t0
        for start in range(0, grid.size, chunk_rows):
            t0 = time.perf_counter()
            stop = min(grid.size, start + chunk_rows)
            chunk = evaluate_chunk(grid, base, masks, start, stop, calibration)
            n_valid += int(chunk["valid"].sum())
            t_eval += time.perf_counter() - t0
            if geometry:
                chunks.append(chunk)
            else:
                t0 = time.perf_counter()
                writer.write(chunk)
                t_write += time.perf_counter() - t0
                n_feasible += int(chunk["feasible"].sum())
                if do_plots:
                    for c in [*plot_cols, "valid", "feasible"]:
                        if c in chunk:
                            kept.setdefault(c, []).append(np.array(chunk[c]))
            bar.update(stop - start)
        n_built = 0
        t_geo = 0.0
        if geometry:
            t0 = time.perf_counter()
            data = {c: np.concatenate([ch[c] for ch in chunks]) if chunks else np.array([]) for c in chunks[0]} \
                if chunks else {}
            n_built = _add_geometry(grid, base, data, workers, scheduler, progress)
            t_geo = time.perf_counter() - t0
            n_feasible = int(data["feasible"].sum())
            t0 = time.perf_counter()
            writer.write(data)
            t_write += time.perf_counter() - t0
            kept_data = data
        else:
            kept_data = {c: np.concatenate(v) for c, v in kept.items()}
    t0 = time.perf_counter()
    written = plot_sweep(grid, kept_data, out_dir / "plots", geometry) if do_plots else []
    t_plot = time.perf_counter() - t0
    total = time.perf_counter() - t_start
    seconds = {"evaluate": t_eval, "geometry": t_geo, "write_csv": t_write, "plots": t_plot, "total": total}
    record = {
        "design": {"source": base.source, "hash": base.hash},
        "axes": [{"key": a.key, "spec": a.spec, "count": len(a), "out_of_range": int((~a.in_range).sum())}
                 for a in grid.axes],
        "designs": grid.size, "valid": n_valid, "feasible": n_feasible, "built": n_built,
        "geometry": geometry, "workers": workers, "scheduler": scheduler,
        "calibration": None if calibration is None else calibration.source,
        "reasons": reasons, "columns": cols, "seconds": seconds,
        "designs_per_s": {"evaluate": grid.size / t_eval if t_eval > 0 else math.inf,
                          "total": grid.size / total if total > 0 else math.inf},
        "rules": masks.rules,
        "plots": [str(p.relative_to(out_dir)) for p in written],
        "versions": _versions(),
    }
    write_json(out_dir / RECORD_JSON, record)
    return SweepResult(grid, out_dir, csv_path, written, grid.size, n_valid, n_feasible, n_built, seconds, record,
                       kept_data)


def _add_geometry(grid: Grid, base, data: dict[str, np.ndarray], workers, scheduler, progress) -> int:
    """Build the valid rows' designs and fill the geometry columns of ``data``; returns how many were built."""
    n = len(data["index"])
    rows = np.flatnonzero(data["valid"])
    items = []
    for r in rows.tolist():
        overrides = {a.key: a.python_value(int(i)) for a, i in zip(grid.axes, np.unravel_index(int(data["index"][r]), grid.shape))}
        items.append((r, overrides, float(data["support_arm_tip_lift_mm"][r])))
    ctx = geo.dask_executor(scheduler) if scheduler else geo.local_executor(workers)
    with ctx as (executor, n_workers), _progress_bar(len(items), "geometry", progress) as bar:
        results = geo.run_geometry(executor, n_workers, base.as_dict(), base.source, items, bar.update)
    for c in GEOMETRY_COLUMNS:
        if c in ("geometry.ok", "assembly.ok"):
            col = np.empty(n, dtype=object)
            col[:] = None
        elif c in ("geometry.reason", "assembly.collisions"):
            col = np.empty(n, dtype=object)
            col[:] = ""
        elif c == "geometry.parts":
            col = np.zeros(n, dtype=np.int64)
        else:
            col = np.full(n, np.nan)
        for r, res in results.items():
            if c in res:
                col[r] = res[c]
        data[c] = col
    geo_ok = np.array([bool(x) for x in data["geometry.ok"]], dtype=bool)
    newly = data["valid"] & ~geo_ok
    reason = data["reason"].copy()
    for r in np.flatnonzero(newly).tolist():
        text = "geometry: " + (data["geometry.reason"][r] or "failed")
        reason[r] = f"{reason[r]} | {text}" if reason[r] else text
    data["reason"] = reason
    data["feasible"] = data["feasible"] & geo_ok
    return len(results)
