"""Benchmark: vectorised prediction over 1,000,000 random designs (prints figures; not a test).

    python benchmarks/bench_predict.py [--n 1000000] [--repeat 5]

Varies the arm geometry, tube width, tape angle, pressure and projection around the reference
design and reports the best and median wall time of :func:`vinedesign.model.predict_arrays`.
Aim: under 1 s for a million designs on a 2-core machine.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vinedesign.device import load_design  # noqa: E402
from vinedesign.device import predict_arrays  # noqa: E402


def random_designs(n: int, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {
        "wrinkle_inducer.support_arm_length_mm": rng.uniform(30.0, 90.0, n),
        "wrinkle_inducer.rotation_deg": rng.uniform(5.0, 40.0, n),
        "wrinkle_inducer.pivot_y_mm": rng.uniform(-150.0, -95.0, n),
        "wrinkle_inducer.pivot_z_mm": rng.uniform(-5.0, 5.0, n),
        "wrinkle_inducer.rest_angle_deg": rng.uniform(-5.0, 10.0, n),
        "tube.flat_width_mm": rng.uniform(80.0, 200.0, n),
        "tape.angle_deg": rng.uniform(20.0, 70.0, n),
        "tube.pressure_kpa": rng.uniform(1.0, 5.0, n),
        "model.planar_projection": rng.choice(np.array(["paper", "exact"]), n),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    root = Path(__file__).resolve().parents[1]
    base = load_design(root / "parts" / "two-tape-prototype.toml")
    values = random_designs(args.n)
    times = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        out = predict_arrays(values, base=base)
        times.append(time.perf_counter() - t0)
    print(f"predict_arrays over {args.n:,} designs ({args.repeat} runs): best {min(times):.3f} s, "
          f"median {statistics.median(times):.3f} s, {args.n / min(times) / 1e6:.2f} M designs/s")
    turns = out["planar_turn_angle_deg"][out["valid"]]
    print(f"  valid designs {out['valid'].mean():.1%}; their planar turns {turns.min():.2f} to {turns.max():.2f} deg")
    print(f"  machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cpus, "
          f"python {platform.python_version()}, numpy {np.__version__}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
