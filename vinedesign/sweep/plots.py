"""Plots of a sweep (matplotlib, Agg backend): lines for one varied key, heat maps for two.

* One varied key: a line plot per output against it; rows that are invalid (the design would
  not load) are shaded grey and left out of the line, rows whose checks fail are shaded orange.
* Two varied keys: a heat map per output with labelled contours; invalid cells are grey, cells
  whose checks fail are hatched, and the boundary of the feasible region is a thick black line.
  ``feasibility.png`` shows the three regions alone.

More than two varied keys: no plots (a slice would hide which values the others have).
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np

from vinedesign.sweep.grid import Grid

#: Outputs plotted, with their axis labels (units in brackets).
PLOT_OUTPUTS: dict[str, str] = {
    "fold_length_mm": "fold length D [mm]",
    "bend_angle_deg": "bend angle theta [deg]",
    "planar_turn_angle_deg": "planar turn angle theta' [deg]",
    "support_arm_tip_lift_mm": "support-arm tip lift [mm]",
    "min_wrinkle_spacing_mm": "minimum wrinkle spacing [mm]",
    "seal.wrinkle_compression_pct": "rubber compression at a taped wrinkle [%]",
    "seal.flat_compression_mm": "rubber compression on flat tube [mm]",
    "torque.margin": "roller motor torque margin [-]",
    "roller_clearance.min_gap_mm": "support-arm tip to roller gap [mm]",
}
GEOMETRY_PLOT_OUTPUTS: dict[str, str] = {
    "assembly.min_gap_mm": "assembly: smallest gap between parts [mm]",
    "geometry.build_s": "build and assembly check time [s]",
}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _coords(axis) -> tuple[np.ndarray, list[str] | None]:
    if axis.numeric:
        return axis.values.astype(float), None
    return np.arange(len(axis), dtype=float), [str(v) for v in axis.values]


def _runs(mask: np.ndarray):
    """(start, stop) index pairs of the True runs of a 1-D mask."""
    m = np.concatenate([[False], mask, [False]]).astype(int)
    d = np.diff(m)
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def _span(x: np.ndarray, i: int, j: int) -> tuple[float, float]:
    """The x extent of points i..j-1, reaching halfway to the neighbours."""
    lo = x[i] - (x[i + 1] - x[i]) / 2 if i + 1 < len(x) else x[i] - 0.5
    hi = x[j - 1] + (x[j - 1] - x[j - 2]) / 2 if j - 1 > 0 else x[j - 1] + 0.5
    if i > 0:
        lo = (x[i - 1] + x[i]) / 2
    if j < len(x):
        hi = (x[j - 1] + x[j]) / 2
    return lo, hi


def plot_sweep(grid: Grid, data: Mapping[str, np.ndarray], out_dir: Path, geometry: bool = False) -> list[Path]:
    """Write the sweep's plots into ``out_dir``; returns the files written (none for 3+ varied keys)."""
    outputs = dict(PLOT_OUTPUTS)
    if geometry:
        outputs.update(GEOMETRY_PLOT_OUTPUTS)
    outputs = {k: v for k, v in outputs.items() if k in data}
    out_dir.mkdir(parents=True, exist_ok=True)
    if len(grid.axes) == 1:
        return _lines(grid, data, outputs, out_dir)
    if len(grid.axes) == 2:
        return _heat_maps(grid, data, outputs, out_dir)
    return []


def _lines(grid: Grid, data, outputs, out_dir: Path) -> list[Path]:
    plt = _pyplot()
    axis = grid.axes[0]
    x, labels = _coords(axis)
    valid = np.asarray(data["valid"], dtype=bool)
    feasible = np.asarray(data["feasible"], dtype=bool)
    written = []
    for col, label in outputs.items():
        y = np.asarray(data[col], dtype=float)
        fig, ax = plt.subplots(figsize=(6.4, 4.0), layout="constrained")
        for i, j in _runs(~valid):
            ax.axvspan(*_span(x, i, j), color="0.85", lw=0, label="invalid design" if i == _runs(~valid)[0][0] else None)
        failing = valid & ~feasible
        for n, (i, j) in enumerate(_runs(failing)):
            ax.axvspan(*_span(x, i, j), color="tab:orange", alpha=0.25, lw=0, label="a check fails" if n == 0 else None)
        shown = np.where(valid, y, np.nan)
        ax.plot(x, shown, "-o" if len(x) <= 30 else "-", ms=3, color="tab:blue", label=label)
        ax.set_xlabel(axis.key)
        ax.set_ylabel(label)
        if labels:
            ax.set_xticks(x, labels)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small", loc="best")
        path = out_dir / f"{col}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written


def _heat_maps(grid: Grid, data, outputs, out_dir: Path) -> list[Path]:
    plt = _pyplot()
    ax0, ax1 = grid.axes
    x, xl = _coords(ax0)
    y, yl = _coords(ax1)
    shape = grid.shape
    valid = np.asarray(data["valid"], dtype=bool).reshape(shape).T
    feasible = np.asarray(data["feasible"], dtype=bool).reshape(shape).T
    contourable = len(x) >= 2 and len(y) >= 2
    written = []

    def frame(ax):
        ax.set_xlabel(ax0.key)
        ax.set_ylabel(ax1.key)
        if xl:
            ax.set_xticks(x, xl)
        if yl:
            ax.set_yticks(y, yl)

    def mark_regions(ax):
        if not contourable:
            return
        failing = (valid & ~feasible).astype(float)
        if failing.any():
            ax.contourf(x, y, failing, levels=[0.5, 1.5], colors="none", hatches=["///"])
        if feasible.any() and not feasible.all():
            ax.contour(x, y, feasible.astype(float), levels=[0.5], colors="k", linewidths=2.0)

    for col, label in outputs.items():
        z = np.asarray(data[col], dtype=float).reshape(shape).T
        zm = np.ma.masked_where(~valid | ~np.isfinite(z), z)
        fig, ax = plt.subplots(figsize=(6.6, 5.0), layout="constrained")
        cmap = plt.get_cmap("viridis").with_extremes(bad="0.85")
        mesh = ax.pcolormesh(x, y, zm, shading="nearest", cmap=cmap)
        fig.colorbar(mesh, ax=ax, label=label)
        if contourable and zm.count() > 3 and np.ptp(zm.compressed()) > 0:
            cs = ax.contour(x, y, zm, levels=8, colors="w", linewidths=0.7)
            ax.clabel(cs, fontsize="x-small", fmt="%.3g")
        mark_regions(ax)
        frame(ax)
        ax.set_title(f"{label}\ngrey: invalid; hatched: a check fails; black line: feasible boundary", fontsize="small")
        path = out_dir / f"{col}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)

    region = np.where(~valid, 0, np.where(feasible, 2, 1))
    fig, ax = plt.subplots(figsize=(6.6, 5.0), layout="constrained")
    from matplotlib.colors import ListedColormap

    mesh = ax.pcolormesh(x, y, region, shading="nearest", cmap=ListedColormap(["0.75", "tab:orange", "tab:green"]),
                         vmin=-0.5, vmax=2.5)
    bar = fig.colorbar(mesh, ax=ax, ticks=[0, 1, 2])
    bar.ax.set_yticklabels(["invalid", "check fails", "feasible"])
    frame(ax)
    ax.set_title("feasible region", fontsize="small")
    path = out_dir / "feasibility.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path)
    return written
