"""Study 2: the design space of the wrinkle inducer, and where the builder's checks fail.

What it shows (all under ``--out``):

* ``turn_vs_rotation_and_arm/``: a sweep (``vinedesign.sweep``) of the planar turn angle over
  support-arm rotation x support-arm length around the reference design: heat maps with
  contours, invalid designs grey, the feasible region outlined; ``results.csv`` holds every row;
* ``turn_vs_tube_width/``: the planar turn against the tube's flat width (the same arm makes a
  smaller turn on a wider tube, theta = D pi / L), line plots;
* ``inverse.csv`` / ``inverse.png``: the inverse problem, which rotation (at the reference 70 mm
  arm) and which arm length (at the reference 15 deg) give 15, 30 and 45 deg turns, or why none
  does (out of reach, with the limit);
* ``checks.csv`` / ``checks.png``: where the seal check (rubber thickness x tube wall) and the
  torque check (pressure x flat width) pass, warn and fail, from the vectorised model on the
  whole grid, including designs the rules refuse.

Run: ``python studies/02_design_space.py --out out/02 [--small]``.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vinedesign.device import load_design, predict_arrays  # noqa: E402
from vinedesign.model import OutOfReachError, inverse_design  # noqa: E402
from vinedesign.model.checks import STATUS_NAMES  # noqa: E402
from vinedesign.sweep import make_grid, run_sweep  # noqa: E402

TARGET_TURNS_DEG = (15.0, 30.0, 45.0)


def inverse_rows(design) -> list[dict]:
    """For each wanted turn and each key solved for: the value, its fold and bend, or why none exists."""
    rows = []
    for turn in TARGET_TURNS_DEG:
        for solve_for in ("rotation_deg", "support_arm_length_mm"):
            row = {"planar_turn_deg": turn, "solve_for": f"wrinkle_inducer.{solve_for}"}
            try:
                r = inverse_design(design, turn, solve_for)
                row.update(value=r["value"], fold_length_mm=r["fold_length_mm"], bend_angle_deg=r["bend_angle_deg"],
                           reach_lo_deg=r["reach"]["planar_turn_deg"][0], reach_hi_deg=r["reach"]["planar_turn_deg"][1],
                           limit=r["reach"]["limit"], reason="")
                try:
                    design.with_values({f"wrinkle_inducer.{solve_for}": r["value"]})
                    row["design_valid"] = True
                except Exception as exc:  # noqa: BLE001 - another rule may refuse the solved value
                    row["design_valid"] = False
                    row["reason"] = str(exc).replace("\n", " ")
            except OutOfReachError as exc:
                row.update(value="", fold_length_mm="", bend_angle_deg="", reach_lo_deg="", reach_hi_deg="",
                           limit="", design_valid=False, reason=str(exc))
            rows.append(row)
    return rows


def check_maps(design, n: int) -> tuple[dict, list[dict]]:
    """Seal status over rubber thickness x wall, torque status over pressure x flat width (vectorised model)."""
    rubber = np.linspace(1.0, 8.0, n)
    wall = np.linspace(0.02, 0.6, n)
    R, W = np.meshgrid(rubber, wall, indexing="ij")
    seal = predict_arrays({"rollers.rubber_thickness_mm": R, "tube.wall_thickness_mm": W}, base=design)["checks"]["seal"]
    pressure = np.linspace(0.5, 20.0, n)
    width = np.linspace(40.0, 300.0, n)
    P, L = np.meshgrid(pressure, width, indexing="ij")
    torque = predict_arrays({"tube.pressure_kpa": P, "tube.flat_width_mm": L}, base=design)["checks"]["torque"]
    maps = {"seal": (rubber, wall, seal["status"], seal["wrinkle_compression_pct"]),
            "torque": (pressure, width, torque["status"], torque["margin"])}
    rows = []
    for i in range(n):
        for j in range(n):
            rows.append({"check": "seal", "rollers.rubber_thickness_mm": R[i, j], "tube.wall_thickness_mm": W[i, j],
                         "tube.pressure_kpa": "", "tube.flat_width_mm": "",
                         "status": STATUS_NAMES[int(seal["status"][i, j])], "number": "wrinkle_compression_pct",
                         "value": float(seal["wrinkle_compression_pct"][i, j])})
    for i in range(n):
        for j in range(n):
            rows.append({"check": "torque", "rollers.rubber_thickness_mm": "", "tube.wall_thickness_mm": "",
                         "tube.pressure_kpa": P[i, j], "tube.flat_width_mm": L[i, j],
                         "status": STATUS_NAMES[int(torque["status"][i, j])], "number": "margin",
                         "value": float(torque["margin"][i, j])})
    return maps, rows


def plot_checks(maps, path: Path, design) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), layout="constrained")
    cmap = ListedColormap(["tab:green", "gold", "tab:red"])
    labels = {"seal": ("rollers.rubber_thickness_mm [mm]", "tube.wall_thickness_mm [mm]",
                       "taped-wrinkle compression [%]", (design.value("rollers.rubber_thickness_mm"),
                                                           design.value("tube.wall_thickness_mm"))),
              "torque": ("tube.pressure_kpa [kPa]", "tube.flat_width_mm [mm]", "torque margin [-]",
                         (design.value("tube.pressure_kpa"), design.value("tube.flat_width_mm")))}
    for ax, (name, (x, y, status, number)) in zip(axes, maps.items()):
        xl, yl, nl, ref = labels[name]
        mesh = ax.pcolormesh(x, y, np.asarray(status).T, cmap=cmap, vmin=-0.5, vmax=2.5, shading="nearest")
        finite = np.where(np.isfinite(number), number, np.nan).T
        cs = ax.contour(x, y, finite, levels=8, colors="k", linewidths=0.6)
        ax.clabel(cs, fontsize="x-small", fmt="%.3g")
        ax.plot(*ref, "w*", ms=14, mec="k", label="reference design")
        bar = fig.colorbar(mesh, ax=ax, ticks=[0, 1, 2])
        bar.ax.set_yticklabels(list(STATUS_NAMES))
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.set_title(f"{name} check (contours: {nl})", fontsize="small")
        ax.legend(fontsize="small", loc="upper right")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_inverse(rows, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), layout="constrained")
    for ax, key, unit in zip(axes, ("wrinkle_inducer.rotation_deg", "wrinkle_inducer.support_arm_length_mm"),
                             ("deg", "mm")):
        sel = [r for r in rows if r["solve_for"] == key]
        for i, r in enumerate(sel):
            if r["value"] != "":
                ax.bar(i, r["value"], color="tab:blue" if r["design_valid"] else "tab:orange")
                ax.text(i, r["value"], f"{r['value']:.1f}", ha="center", va="bottom", fontsize="small")
            else:
                ax.text(i, 0.0, "out of\nreach", ha="center", va="bottom", color="tab:red", fontsize="small")
        ax.set_xticks(range(len(sel)), [f"{r['planar_turn_deg']:g} deg" for r in sel])
        ax.set_ylabel(f"{key} [{unit}]")
        ax.set_title(f"{key.split('.')[1]} for a wanted planar turn\n(orange: another rule refuses it)",
                     fontsize="small")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_csv(path: Path, rows: list[dict]) -> None:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/02_design_space"), help="output folder")
    ap.add_argument("--small", action="store_true", help="coarse grids (for tests)")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    design = load_design(ROOT / "parts" / "two-tape-prototype.toml")
    step_rot, step_arm, n = (5.0, 20.0, 12) if args.small else (0.5, 1.0, 80)
    grid = make_grid([f"wrinkle_inducer.rotation_deg=2.5:60:{step_rot}",
                      f"wrinkle_inducer.support_arm_length_mm=20:160:{step_arm}"])
    a = run_sweep(design, grid, args.out / "turn_vs_rotation_and_arm", progress=False)
    grid = make_grid([f"tube.flat_width_mm=40:200:{20 if args.small else 2}"])
    b = run_sweep(design, grid, args.out / "turn_vs_tube_width", progress=False)
    inv = inverse_rows(design)
    write_csv(args.out / "inverse.csv", inv)
    plot_inverse(inv, args.out / "inverse.png")
    maps, rows = check_maps(design, 12 if args.small else 120)
    write_csv(args.out / "checks.csv", rows)
    plot_checks(maps, args.out / "checks.png", design)
    print(f"wrote {args.out}: rotation x arm {a.n_designs} designs ({a.n_feasible} feasible), tube width "
          f"{b.n_designs} designs, inverse.csv, checks.csv and their plots")
    return 0


if __name__ == "__main__":
    sys.exit(main())
