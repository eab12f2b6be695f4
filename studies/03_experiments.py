"""Study 3: Monte Carlo of the paper's three experiment groups under the calibrated turn model.

What it shows (``experiments.csv``, ``experiments_summary.csv``, ``experiments.png``):

The turn model of :mod:`vinedesign.model.turns` (angle of turn k = nominal x factor -
streak decrement x same-side streak + normal spread), calibrated on
``studies/data/synthetic-turns.csv`` (SYNTHETIC turns drawn from the paper's statistics; not
measurements), is run many times over the paper's three groups:

1. single turns, the device reset between turns;
2. ten consecutive same-side turns (the paper: 20 to 23 deg at first, then a systematic decrease,
   failure beyond ten);
3. ten alternating left/right turns (the paper: 21 +/- 2 deg).

Per group and turn: mean, standard deviation and the 5-95 % band of the simulated angles,
beside the paper's reported figures and the synthetic measurements, drawn like the paper's
performance figure (one panel per group). Run:
``python studies/03_experiments.py --out out/03 [--small] [--runs N] [--seed S]``.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vinedesign.device import derive, load_design, predict_design  # noqa: E402
from vinedesign.model.turns import sequence_turn_angles_deg  # noqa: E402
from vinedesign.model.calibration import calibrate, read_measurements  # noqa: E402

SYNTHETIC = ROOT / "studies" / "data" / "synthetic-turns.csv"
GROUPS = {
    "single": ["right"],
    "same_side": ["right"] * 10,
    "alternating": ["right", "left"] * 5,
}
#: What the paper reports per group (deg): mean and +/- (read as 1 sd); for the same-side group
#: only its first turns, "20 to 23 deg", written as 21.5 +/- 1.5.
PAPER = {"single": (21.5, 1.5), "same_side": (21.5, 1.5), "alternating": (21.0, 2.0)}
PAPER_WORDS = {"single": "paper 21.5 +/- 1.5 deg", "same_side": "paper: first turns 20 to 23 deg",
               "alternating": "paper 21 +/- 2 deg"}


def simulate(turn_model: dict, runs: int, seed: int) -> dict[str, np.ndarray]:
    """``{group: angles [runs x turns]}`` drawn from the turn model (deg)."""
    rng = np.random.default_rng(seed)
    return {g: np.array([sequence_turn_angles_deg(sides, turn_model, rng) for _ in range(runs)])
            for g, sides in GROUPS.items()}


def measured_groups(measurements) -> dict[str, dict[int, list[float]]]:
    """The synthetic measurements by group (from the sequence id prefix) and turn index (1-based)."""
    out: dict[str, dict[int, list[float]]] = {g: {} for g in GROUPS}
    prefix = {"single": "single", "streak": "same_side", "alternating": "alternating"}
    first = {}
    for seq, idx in zip(measurements.sequence_id, measurements.turn_index):
        first[seq] = min(first.get(seq, idx), idx)
    for seq, idx, ang in zip(measurements.sequence_id, measurements.turn_index, measurements.planar_angle_deg):
        g = prefix.get(seq.split("-")[0])
        if g:
            out[g].setdefault(int(idx - first[seq]) + 1, []).append(float(ang))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/03_experiments"), help="output folder")
    ap.add_argument("--small", action="store_true", help="few runs (for tests)")
    ap.add_argument("--runs", type=int, default=None, help="Monte Carlo runs per group (default 5000, --small 200)")
    ap.add_argument("--seed", type=int, default=20250101, help="random seed")
    args = ap.parse_args(argv)
    runs = args.runs or (200 if args.small else 5000)
    args.out.mkdir(parents=True, exist_ok=True)
    design = load_design(ROOT / "parts" / "two-tape-prototype.toml")
    measurements = read_measurements(SYNTHETIC)
    calibration = calibrate(measurements, design, derive(design).nominal_planar_turn_deg)
    turn_model = predict_design(design, calibration)["turn_model"]
    sims = simulate(turn_model, runs, args.seed)
    measured = measured_groups(measurements)

    with open(args.out / "experiments.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["group", "run", "turn", "side", "planar_angle_deg"])
        for g, a in sims.items():
            for run in range(a.shape[0]):
                for k in range(a.shape[1]):
                    w.writerow([g, run, k + 1, GROUPS[g][k], repr(float(a[run, k]))])
    summary = []
    for g, a in sims.items():
        for k in range(a.shape[1]):
            m = measured[g].get(k + 1, [])
            summary.append({
                "group": g, "turn": k + 1, "side": GROUPS[g][k], "runs": a.shape[0],
                "model_expected_deg": float(sequence_turn_angles_deg(GROUPS[g], turn_model)[k]),
                "sim_mean_deg": float(a[:, k].mean()), "sim_sd_deg": float(a[:, k].std(ddof=1)),
                "sim_p5_deg": float(np.percentile(a[:, k], 5)), "sim_p95_deg": float(np.percentile(a[:, k], 95)),
                "paper_mean_deg": PAPER[g][0], "paper_pm_deg": PAPER[g][1],
                "synthetic_measured_mean_deg": float(np.mean(m)) if m else "",
                "synthetic_measured_n": len(m),
            })
    with open(args.out / "experiments_summary.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=list(summary[0]))
        w.writeheader()
        w.writerows(summary)
    plot(sims, measured, turn_model, args.out / "experiments.png")
    alt = sims["alternating"]
    print(f"wrote {args.out}: {runs} runs per group; single {sims['single'].mean():.2f} +/- "
          f"{sims['single'].std(ddof=1):.2f} deg, alternating {alt.mean():.2f} +/- {alt.std(ddof=1):.2f} deg, "
          f"tenth same-side turn {sims['same_side'][:, -1].mean():.2f} deg")
    return 0


def plot(sims, measured, turn_model, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    titles = {"single": "Group 1: single turns", "same_side": "Group 2: ten same-side turns",
              "alternating": "Group 3: ten alternating turns"}
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2), sharey=True, layout="constrained")
    for ax, (g, a) in zip(axes, sims.items()):
        turns = np.arange(1, a.shape[1] + 1)
        if a.shape[1] == 1:
            ax.hist(a[:, 0], bins=30, orientation="horizontal", density=True, color="tab:blue", alpha=0.5,
                    label="simulated")
            ax.set_xlabel("density")
            ms = measured[g].get(1, [])
            ax.plot(np.full(len(ms), 0.02), ms, "k.", label="SYNTHETIC measured")
        else:
            p5, p95 = np.percentile(a, [5, 95], axis=0)
            ax.fill_between(turns, p5, p95, color="tab:blue", alpha=0.2, label="simulated 5-95 %")
            ax.plot(turns, a.mean(axis=0), "o-", color="tab:blue", label="simulated mean")
            for k in turns:
                ms = measured[g].get(int(k), [])
                ax.plot(np.full(len(ms), k) + np.linspace(-0.15, 0.15, len(ms)) if ms else [], ms, "k.", ms=4,
                        label="SYNTHETIC measured" if k == 1 else None)
            ax.set_xlabel("turn")
            ax.set_xticks(turns)
        mean, pm = PAPER[g]
        if g == "same_side":
            ax.axhspan(mean - pm, mean + pm, xmax=0.3, color="tab:orange", alpha=0.2, label=PAPER_WORDS[g])
        else:
            ax.axhspan(mean - pm, mean + pm, color="tab:orange", alpha=0.15, label=PAPER_WORDS[g])
        ax.set_title(titles[g], fontsize="small")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="x-small", loc="lower left")
    axes[0].set_ylabel("planar turn angle [deg]")
    fig.suptitle(f"turn model: nominal {turn_model['nominal_deg']:.2f} deg x factor {turn_model['factor']:.3f}, "
                 f"-{turn_model['streak_decrement_deg']:.2f} deg per same-side turn, spread "
                 f"{turn_model['spread_deg']:.2f} deg (calibrated on SYNTHETIC data)", fontsize="small")
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
