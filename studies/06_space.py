"""Study 6: turns in 3D (the paper's future work) - what the two-tape and a four-tape device reach in free space.

With nothing holding it flat, each wrinkle rotates the tube toward its tape
(:mod:`vinedesign.model.bend3d`). The reference design's two top tapes bend it up-and-left or
up-and-right only; tapes on both layers (``tape.layers = "both"``) add down-and-left and
down-and-right. For a grid of goals in a ball of radius ``L`` (the tube length) around a start
at the origin heading +x, level, the exact free-space planner's LP is solved for every tape
sequence of at most ``N`` wrinkles (:func:`vinedesign.plan3d.freespace.sequence_costs`); a goal
is reached with ``k`` wrinkles when some sequence of at most ``k`` has a body no longer than
``L``. Self-contact is not checked (bodies this short with few wrinkles do not loop); no
gravity, no twist (docs/model.md, section 8). The four-tape device is the built one: its bottom
station stands Δy upstream, so the segment before each bottom-tape wrinkle is Δy longer
(``bottom_station_offset_mm`` in ``workspace.csv``). What it shows (under ``--out``):

* ``workspace.csv``: per device and wrinkle limit k, the share of the ball's goals reached and
  the reached volume (m^3, grid cells);
* ``wrinkles_needed.csv``: per goal, the fewest wrinkles and the shortest body of each device
  (empty when out of reach);
* ``space_summary.csv``: over the goals both reach, the wrinkles and lengths each needs; and for
  the goals only the four-tape device reaches, how many the two-tape one reaches with three more
  wrinkles allowed, and with how many;
* ``workspace.png``: the reached goals in the vertical (x-z) and horizontal (x-y) planes through
  the start, and the wrinkles each device needs for the same goals.

Run: ``python studies/06_space.py --out out/06 [--small]``.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vinedesign.device import derive, load_design  # noqa: E402
from vinedesign.plan3d import Pose3D, Problem3D, device_from_design  # noqa: E402
from vinedesign.plan3d.freespace import sequence_costs  # noqa: E402

DESIGN = ROOT / "parts" / "two-tape-prototype.toml"
DEVICES = {"two-tape": "top", "four-tape": "both"}
START = Pose3D(0.0, 0.0, 0.0, 0.0, 0.0)


def goal_grid(length_mm: float, step_mm: float) -> np.ndarray:
    """Grid points (mm) within the ball of radius ``length_mm`` about the start, start excluded."""
    ax = np.arange(-length_mm, length_mm + 1e-9, step_mm)
    g = np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), axis=-1).reshape(-1, 3)
    d = np.linalg.norm(g, axis=1)
    return g[(d <= length_mm + 1e-9) & (d > 1e-9)]


def reach(device, goals: np.ndarray, length_mm: float, max_turns: int) -> tuple[np.ndarray, np.ndarray]:
    """For each goal: the fewest wrinkles with a body <= ``length_mm`` (-1 if none) and the
    shortest such body's length (mm, inf if none) over all sequences of <= ``max_turns``."""
    need = np.full(len(goals), -1)
    best = np.full(len(goals), np.inf)
    for i, g in enumerate(goals):
        cost, n = sequence_costs(Problem3D(START, tuple(g), device, max_turns=max_turns), max_cost_mm=length_mm)
        ok = cost <= length_mm + 1e-9
        if ok.any():
            need[i] = int(n[ok].min())
            best[i] = float(cost[ok].min())
    return need, best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/06")
    ap.add_argument("--small", action="store_true", help="coarse grid, short tube, few wrinkles (for tests)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    length, step, max_turns = (1200.0, 400.0, 3) if args.small else (2000.0, 2000.0 / 6, 5)
    goals = goal_grid(length, step)
    cell_m3 = (step / 1000.0) ** 3
    results = {}
    for name, layers in DEVICES.items():
        dev = device_from_design(derive(load_design(DESIGN, {"tape.layers": layers})))
        results[name] = (dev, *reach(dev, goals, length, max_turns))
    with open(out / "workspace.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["device", "tapes", "bend_deg", "spacing_mm", "bottom_station_offset_mm", "tube_length_mm",
                    "max_wrinkles", "goals_in_ball", "goals_reached", "share_reached", "volume_reached_m3"])
        for name, (dev, need, _) in results.items():
            for k in range(max_turns + 1):
                hit = int(np.count_nonzero((need >= 0) & (need <= k)))
                w.writerow([name, " ".join(dev.names), round(dev.bend_deg(0), 4), round(dev.spacing_mm, 3),
                            round(float(dev.station_offsets.max()), 3), length, k,
                            len(goals), hit, round(hit / len(goals), 4), round(hit * cell_m3, 4)])
    with open(out / "wrinkles_needed.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["x_mm", "y_mm", "z_mm"] + [f"{n}_{q}" for n in DEVICES for q in ("wrinkles", "length_mm")])
        for i, g in enumerate(goals):
            row = [round(float(v), 3) for v in g]
            for name in DEVICES:
                _, need, best = results[name]
                row += ["", ""] if need[i] < 0 else [int(need[i]), round(float(best[i]), 3)]
            w.writerow(row)
    n2, n4 = results["two-tape"][1], results["four-tape"][1]
    both = (n2 >= 0) & (n4 >= 0)
    # the goals only the four-tape device reaches: can the two-tape one, given more wrinkles?
    only4 = np.flatnonzero((n4 >= 0) & (n2 < 0))
    extra_limit = max_turns + 3
    n2x, _ = reach(results["two-tape"][0], goals[only4], length, extra_limit)
    with open(out / "space_summary.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["quantity", "two-tape", "four-tape"])
        w.writerow(["goals reached (of %d)" % len(goals), int((n2 >= 0).sum()), int((n4 >= 0).sum())])
        w.writerow(["goals both reach", int(both.sum()), int(both.sum())])
        for label, fn in (("mean wrinkles on shared goals", np.mean), ("max wrinkles on shared goals", np.max)):
            w.writerow([label] + ([round(float(fn(n2[both])), 3), round(float(fn(n4[both])), 3)] if both.any() else ["", ""]))
        l2, l4 = results["two-tape"][2], results["four-tape"][2]
        w.writerow(["mean length on shared goals [mm]"] +
                   ([round(float(l2[both].mean()), 3), round(float(l4[both].mean()), 3)] if both.any() else ["", ""]))
        w.writerow([f"goals only four-tape reaches (<= {max_turns} wrinkles)", 0, int(only4.size)])
        got = n2x >= 0
        w.writerow([f"  of them two-tape reaches with <= {extra_limit} wrinkles", int(got.sum()), ""])
        w.writerow(["  mean wrinkles there", round(float(n2x[got].mean()), 3) if got.any() else "",
                    round(float(n4[only4][got].mean()), 3) if got.any() else ""])
        w.writerow(["lowest goal reached z [mm]", float(goals[n2 >= 0, 2].min()) if (n2 >= 0).any() else "",
                    float(goals[n4 >= 0, 2].min()) if (n4 >= 0).any() else ""])
    _plot(out / "workspace.png", goals, results, length, max_turns, both)
    return 0


def _plot(path, goals, results, length, max_turns, both):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(13, 8))
    for row, name in enumerate(DEVICES):
        _, need, _ = results[name]
        for col, (a, b, fixed, label) in enumerate(((0, 2, 1, "x-z plane (y = 0)"), (0, 1, 2, "x-y plane (z = 0)"))):
            ax = axes[row, col]
            sel = np.abs(goals[:, fixed]) < 1e-6
            g, k = goals[sel], need[sel]
            ax.scatter(g[k < 0, a], g[k < 0, b], c="0.85", s=25, marker="s", label="out of reach")
            sc = ax.scatter(g[k >= 0, a], g[k >= 0, b], c=k[k >= 0], cmap="viridis", vmin=0, vmax=max_turns, s=35,
                            marker="s")
            ax.scatter([0], [0], c="tab:red", marker=">", s=60, label="start (heading +x)")
            ax.set_aspect("equal")
            ax.set_title(f"{name}: {label}", fontsize=9)
            ax.set_xlabel("xyz"[a] + " (mm)")
            ax.set_ylabel("xyz"[b] + " (mm)")
            if col == 0 and row == 0:
                ax.legend(fontsize=7, loc="lower left")
        fig.colorbar(sc, ax=axes[row, 1], label="fewest wrinkles")
    ax = axes[0, 2]
    for name, (_, need, _) in results.items():
        share = [np.mean((need >= 0) & (need <= k)) for k in range(max_turns + 1)]
        ax.plot(range(max_turns + 1), share, marker="o", label=name)
    ax.set_xlabel("wrinkle limit")
    ax.set_ylabel(f"share of the ball (r = {length:.0f} mm) reached")
    ax.legend(fontsize=8)
    ax = axes[1, 2]
    n2, n4 = results["two-tape"][1], results["four-tape"][1]
    if both.any():
        bins = np.arange(max_turns + 2) - 0.5
        ax.hist([n2[both], n4[both]], bins=bins, label=list(DEVICES))
    ax.set_xlabel("fewest wrinkles, goals both reach")
    ax.set_ylabel("goals")
    ax.legend(fontsize=8)
    fig.suptitle(f"Free 3D space, tube length {length:.0f} mm, at most {max_turns} wrinkles (reference bend and spacing)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
