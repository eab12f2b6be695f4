"""Study 1: the paper's numbers beside vinedesign's model.

What it shows (``reproduction.csv``, ``reproduction.png``):

* the fold: the paper's "a 15-degree rotation ... produces a precise 18 mm fold" against the
  fold length the model computes from the reference design's support arm (70 mm arm, 15 deg);
* the bend theta = D pi / L (paper, Eq. 1) for the paper's D = 19 mm and for its 18 mm, and the
  planar turn theta' = theta cos(45 deg), recomputed from the paper's own inputs, against the
  numbers it prints (theta = 30.3 deg, theta' = 21.44 deg);
* **the paper's arithmetic discrepancy**: 19 pi / 105 rad is 32.57 deg, not 30.3 deg (30.3 deg is
  what D = 17.68 mm gives); the printed 21.44 deg is 30.3 deg x cos 45 deg, so it inherits the
  slip. vinedesign computes from the geometry and does not reproduce the printed numbers;
* the model's planar turn with both projections ("paper": theta cos phi; "exact":
  atan(tan theta cos phi)), uncalibrated and calibrated on ``studies/data/synthetic-turns.csv``
  (SYNTHETIC data drawn from the paper's statistics, not measurements), beside the measured
  results the paper reports: single turns 21.5 +/- 1.5 deg, alternating 21 +/- 2 deg, same-side
  first turns 20 to 23 deg.

Run: ``python studies/01_reproduction.py --out out/01`` (``--small`` is the same here: it is
all closed-form).
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vinedesign.device import derive, load_design, predict_design  # noqa: E402
from vinedesign.model import bend_angle_deg, planar_turn_angle_deg  # noqa: E402
from vinedesign.model.calibration import calibrate, read_measurements  # noqa: E402
from vinedesign.model.turn import fold_for_bend_mm  # noqa: E402

#: What the paper prints (Liu et al., "Mathematical modeling" and "Experiments").
PAPER = {
    "rotation_deg": 15.0,
    "fold_quoted_mm": 18.0,
    "fold_in_equation_mm": 19.0,
    "flat_width_mm": 105.0,
    "tape_angle_deg": 45.0,
    "theta_printed_deg": 30.3,
    "theta_prime_printed_deg": 21.44,
    "single_mean_deg": 21.5, "single_sd_deg": 1.5,
    "alternating_mean_deg": 21.0, "alternating_sd_deg": 2.0,
    "same_side_first_lo_deg": 20.0, "same_side_first_hi_deg": 23.0,
}
SYNTHETIC = ROOT / "studies" / "data" / "synthetic-turns.csv"


def rows_of_the_study(design, calibration) -> list[dict]:
    """Every quantity: the paper's printed value, the paper's inputs recomputed, and the model's."""
    L, phi = PAPER["flat_width_mm"], PAPER["tape_angle_deg"]
    theta19 = float(bend_angle_deg(PAPER["fold_in_equation_mm"], L))
    theta18 = float(bend_angle_deg(PAPER["fold_quoted_mm"], L))
    fold_for_printed = float(fold_for_bend_mm(PAPER["theta_printed_deg"], L))
    pred = predict_design(design)
    exact = predict_design(design.with_values({"model.planar_projection": "exact"}))
    cal = predict_design(design, calibration)
    rows = [
        {"quantity": "fold length D for a 15 deg rotation [mm]", "paper_printed": PAPER["fold_quoted_mm"],
         "paper_recomputed": "", "model": pred["fold_length_mm"],
         "note": "model: support-arm tip lift L_arm sin(15 deg) + one wall, 70 mm arm"},
        {"quantity": "bend angle theta for D = 19 mm [deg]", "paper_printed": PAPER["theta_printed_deg"],
         "paper_recomputed": theta19, "model": "",
         "note": f"DISCREPANCY: 19 pi / 105 rad = {theta19:.2f} deg, not 30.3 deg; 30.3 deg is D = "
                 f"{fold_for_printed:.2f} mm"},
        {"quantity": "bend angle theta for D = 18 mm [deg]", "paper_printed": "", "paper_recomputed": theta18,
         "model": pred["bend_angle_deg"], "note": "model: D pi / L with the model's fold"},
        {"quantity": "planar turn theta' = theta cos 45 [deg]", "paper_printed": PAPER["theta_prime_printed_deg"],
         "paper_recomputed": float(planar_turn_angle_deg(theta19, phi, "paper")),
         "model": pred["planar_turn_angle_deg"],
         "note": f"21.44 = 30.3 x cos 45 (inherits the slip); from 18 mm: "
                 f"{float(planar_turn_angle_deg(theta18, phi, 'paper')):.2f} deg"},
        {"quantity": "planar turn, exact projection atan(tan theta cos phi) [deg]", "paper_printed": "",
         "paper_recomputed": float(planar_turn_angle_deg(theta19, phi, "exact")),
         "model": exact["planar_turn_angle_deg"], "note": "vinedesign's exact projection of the same bend"},
        {"quantity": "planar turn, calibrated on SYNTHETIC turns [deg]", "paper_printed": "", "paper_recomputed": "",
         "model": cal["planar_turn_angle_deg"],
         "note": f"factor {calibration.factor:.4f} +/- {calibration.factor_std:.4f} fitted on {calibration.n_turns} "
                 "synthetic turns"},
        {"quantity": "single turn, measured mean [deg]", "paper_printed": PAPER["single_mean_deg"],
         "paper_recomputed": "", "model": cal["planar_turn_angle_deg"], "note": "paper: 21.5 +/- 1.5 deg"},
        {"quantity": "single turn, spread (1 sd) [deg]", "paper_printed": PAPER["single_sd_deg"],
         "paper_recomputed": "", "model": cal["planar_turn_spread_deg"],
         "note": "model: calibrated residual sd; the paper does not say what +/- means"},
        {"quantity": "alternating turns, measured mean [deg]", "paper_printed": PAPER["alternating_mean_deg"],
         "paper_recomputed": "", "model": cal["planar_turn_angle_deg"],
         "note": "no same-side streak: every turn is a first turn in the model"},
        {"quantity": "same-side first turns, measured range [deg]",
         "paper_printed": f"{PAPER['same_side_first_lo_deg']:g} to {PAPER['same_side_first_hi_deg']:g}",
         "paper_recomputed": "", "model": cal["planar_turn_angle_deg"],
         "note": f"then -{calibration.streak_decrement_deg:.3f} deg per previous same-side turn (calibrated)"},
    ]
    return rows


def plot(rows, path: Path, pred_angles: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2), layout="constrained")
    labels = ["paper printed", "paper recomputed\n(19 mm)", "paper recomputed\n(18 mm)", "model\n(paper proj.)",
              "model\n(exact proj.)", "model\n(calibrated)"]
    theta = [PAPER["theta_printed_deg"], float(bend_angle_deg(19.0, 105.0)), float(bend_angle_deg(18.0, 105.0)),
             pred_angles["bend"], pred_angles["bend"], pred_angles["bend"]]
    planar = [PAPER["theta_prime_printed_deg"], float(planar_turn_angle_deg(theta[1], 45.0)),
              float(planar_turn_angle_deg(theta[2], 45.0)), pred_angles["paper"], pred_angles["exact"],
              pred_angles["calibrated"]]
    x = range(len(labels))
    a.bar([i - 0.2 for i in x], theta, 0.4, label="bend theta")
    a.bar([i + 0.2 for i in x], planar, 0.4, label="planar turn theta'")
    for i, (t, p) in enumerate(zip(theta, planar)):
        a.text(i - 0.2, t + 0.3, f"{t:.2f}", ha="center", fontsize="x-small")
        a.text(i + 0.2, p + 0.3, f"{p:.2f}", ha="center", fontsize="x-small")
    a.set_xticks(list(x), labels, fontsize="small")
    a.set_ylabel("angle [deg]")
    a.set_title("the paper's arithmetic and the model", fontsize="small")
    a.legend(fontsize="small")
    groups = ["single turns", "alternating", "same-side\n(first turns)"]
    means = [PAPER["single_mean_deg"], PAPER["alternating_mean_deg"],
             (PAPER["same_side_first_lo_deg"] + PAPER["same_side_first_hi_deg"]) / 2]
    errs = [PAPER["single_sd_deg"], PAPER["alternating_sd_deg"],
            (PAPER["same_side_first_hi_deg"] - PAPER["same_side_first_lo_deg"]) / 2]
    b.errorbar(range(3), means, yerr=errs, fmt="o", capsize=5, label="paper, measured")
    b.axhline(pred_angles["paper"], color="tab:orange", ls="--", label="model, uncalibrated")
    b.axhline(pred_angles["calibrated"], color="tab:green", label="model, calibrated (SYNTHETIC data)")
    b.axhspan(pred_angles["calibrated"] - pred_angles["spread"], pred_angles["calibrated"] + pred_angles["spread"],
              color="tab:green", alpha=0.15)
    b.set_xticks(range(3), groups, fontsize="small")
    b.set_ylabel("planar turn [deg]")
    b.set_title("measured turns (paper) and the model (band: 1 sd)", fontsize="small")
    b.legend(fontsize="small")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/01_reproduction"), help="output folder")
    ap.add_argument("--small", action="store_true", help="small run for tests (this study is closed-form anyway)")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    design = load_design(ROOT / "parts" / "two-tape-prototype.toml")
    calibration = calibrate(read_measurements(SYNTHETIC), design, derive(design).nominal_planar_turn_deg)
    rows = rows_of_the_study(design, calibration)
    with open(args.out / "reproduction.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=["quantity", "paper_printed", "paper_recomputed", "model", "note"])
        w.writeheader()
        w.writerows(rows)
    pred = predict_design(design)
    cal = predict_design(design, calibration)
    exact = predict_design(design.with_values({"model.planar_projection": "exact"}))
    plot(rows, args.out / "reproduction.png", {"bend": pred["bend_angle_deg"], "paper": pred["planar_turn_angle_deg"],
                                               "exact": exact["planar_turn_angle_deg"],
                                               "calibrated": cal["planar_turn_angle_deg"],
                                               "spread": cal["planar_turn_spread_deg"]})
    theta19 = float(bend_angle_deg(PAPER["fold_in_equation_mm"], PAPER["flat_width_mm"]))
    print(f"wrote {args.out / 'reproduction.csv'} and reproduction.png: paper theta 30.3 deg vs D pi / L = "
          f"{theta19:.2f} deg; model fold {pred['fold_length_mm']:.2f} mm, planar turn {pred['planar_turn_angle_deg']:.2f} "
          f"deg (calibrated {cal['planar_turn_angle_deg']:.2f} deg)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
