"""Whole-process start-up of the command line, beside a bare interpreter and ``import numpy``.

Each command is run as a new process ``RUNS`` times (``--runs``), interleaved so that a change
in the machine's load hits every command alike; the median and the best wall time are printed,
with the ratio of each median to ``import numpy``'s median in the same run. The load average is
printed first: on a shared machine every figure scales with it.

Targets of issue 21: ``vinedesign --help`` within 2x of ``import numpy``; ``predict`` under 1 s
on a quiet core. Not a test: ``python benchmarks/bench_startup.py [--runs N]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

PY = sys.executable
COMMANDS = {
    "python -c pass": [PY, "-c", "pass"],
    "python -c 'import numpy'": [PY, "-c", "import numpy"],
    "vinedesign --version": [PY, "-m", "vinedesign", "--version"],
    "vinedesign --help": [PY, "-m", "vinedesign", "--help"],
    "vinedesign predict": [PY, "-m", "vinedesign", "predict"],
    "vinedesign plan (free space)": [PY, "-m", "vinedesign", "plan", "--start", "0,0,0", "--goal", "800,300",
                                     "--json"],
    "vinedesign config": [PY, "-m", "vinedesign", "config", "--out", "cfg"],
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7)
    a = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; {a.runs} runs each")
    times: dict[str, list[float]] = {k: [] for k in COMMANDS}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(a.runs):
            for name, argv in COMMANDS.items():
                t = time.perf_counter()
                subprocess.run(argv, cwd=tmp, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                times[name].append(time.perf_counter() - t)
    base = statistics.median(times["python -c 'import numpy'"])
    print(f"{'command':34s} {'median s':>9s} {'best s':>8s} {'/ numpy':>8s}")
    for name, ts in times.items():
        med = statistics.median(ts)
        print(f"{name:34s} {med:9.3f} {min(ts):8.3f} {med / base:8.2f}")


if __name__ == "__main__":
    main()
