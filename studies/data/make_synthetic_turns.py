"""Write studies/data/synthetic-turns.csv: SYNTHETIC turn measurements drawn from the paper's statistics.

Not measured data. Seeded, so the file is the same on every run:

    python studies/data/make_synthetic_turns.py [--seed 20250101] [--out studies/data/synthetic-turns.csv]

Groups follow the paper's "Experiments" (Liu, Smith, Yang, Yim, "Real-time Two-tape Control
System in Vine robots"):

1. single turns, reset between each: 21.5 +/- 1.5 deg (read as mean +/- 1 sd). These rows also
   carry a fold length drawn around the paper's "precise 18 mm fold" (sd 0.3 mm: our choice).
2. ten consecutive same-side turns: "the first few turns had angles ranging from 20 to 23 deg"
   and then "a systematic reduction". The paper gives no rate; we take 0.3 deg per previous
   same-side turn (so turn 10 averages 18.8 deg) with the single-turn mean and spread.
3. ten alternating left-right turns: 21 +/- 2 deg.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

SINGLE_MEAN_DEG, SINGLE_SD_DEG = 21.5, 1.5
FOLD_MEAN_MM, FOLD_SD_MM = 18.0, 0.3
STREAK_DECREMENT_DEG = 0.3
ALTERNATING_MEAN_DEG, ALTERNATING_SD_DEG = 21.0, 2.0
N_SINGLE, N_STREAK_RUNS, N_ALTERNATING_RUNS, RUN_LENGTH = 20, 4, 4, 10

HEADER_COMMENT = [
    "# SYNTHETIC DATA - NOT MEASURED. Drawn from the statistics the paper reports (Liu et al.,",
    "# 'Real-time Two-tape Control System in Vine robots', Experiments) by",
    "# studies/data/make_synthetic_turns.py (seed {seed}). Groups: single-<n> = single turns",
    "# 21.5 +/- 1.5 deg with a fold near 18 mm; streak-<n> = ten same-side turns losing 0.3 deg per",
    "# previous same-side turn (rate assumed, the paper gives none); alternating-<n> = ten",
    "# alternating turns 21 +/- 2 deg. Replace with your own measurements.",
]


def synthetic_rows(seed: int) -> list[dict]:
    """The rows of the synthetic file: sequence_id, turn_index, side, planar_angle_deg, fold_length_mm."""
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(N_SINGLE):
        rows.append({"sequence_id": f"single-{i + 1:02d}", "turn_index": 1, "side": "RL"[i % 2],
                     "planar_angle_deg": rng.normal(SINGLE_MEAN_DEG, SINGLE_SD_DEG),
                     "fold_length_mm": rng.normal(FOLD_MEAN_MM, FOLD_SD_MM)})
    for i in range(N_STREAK_RUNS):
        side = "RL"[i % 2]
        for k in range(RUN_LENGTH):
            rows.append({"sequence_id": f"streak-{i + 1:02d}", "turn_index": k + 1, "side": side,
                         "planar_angle_deg": rng.normal(SINGLE_MEAN_DEG - STREAK_DECREMENT_DEG * k, SINGLE_SD_DEG),
                         "fold_length_mm": None})
    for i in range(N_ALTERNATING_RUNS):
        for k in range(RUN_LENGTH):
            rows.append({"sequence_id": f"alternating-{i + 1:02d}", "turn_index": k + 1,
                         "side": "RL"[(k + i) % 2],
                         "planar_angle_deg": rng.normal(ALTERNATING_MEAN_DEG, ALTERNATING_SD_DEG),
                         "fold_length_mm": None})
    return rows


def write_csv(path: Path, seed: int) -> int:
    """Write the synthetic measurement file; returns the number of turns written."""
    rows = synthetic_rows(seed)
    with path.open("w", newline="", encoding="utf-8") as f:
        for line in HEADER_COMMENT:
            f.write(line.format(seed=seed) + "\n")
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["sequence_id", "turn_index", "side", "planar_angle_deg", "fold_length_mm"])
        for r in rows:
            fold = "" if r["fold_length_mm"] is None else f"{r['fold_length_mm']:.2f}"
            w.writerow([r["sequence_id"], r["turn_index"], r["side"], f"{r['planar_angle_deg']:.2f}", fold])
    return len(rows)


def main(argv: list[str] | None = None) -> int:
    here = Path(__file__).resolve().parent
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=20250101)
    ap.add_argument("--out", type=Path, default=here / "synthetic-turns.csv")
    args = ap.parse_args(argv)
    n = write_csv(args.out, args.seed)
    print(f"wrote {n} synthetic turns to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
