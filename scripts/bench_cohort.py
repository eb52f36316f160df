"""Benchmark: `emgdz simulate cohort --subjects 17 --trials 10` (issue target: <= 3 min on
2 cores). Reports the median of N runs (default 3) and every run's time.

    python scripts/bench_cohort.py [--repeats 3] [--subjects 17] [--trials 10]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--subjects", type=int, default=17)
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--keep", type=Path, default=None, help="keep the last cohort here")
    args = ap.parse_args()
    times = []
    for i in range(args.repeats):
        with tempfile.TemporaryDirectory() as tmp:
            out = args.keep if (args.keep and i == args.repeats - 1) else Path(tmp) / "c"
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "emgdz.cli.app", "-q", "simulate", "cohort",
                            "--subjects", str(args.subjects), "--trials", str(args.trials),
                            "--seed", "0", "--out", str(out)], check=True)
            times.append(time.perf_counter() - t0)
            print(f"run {i + 1}: {times[-1]:.1f} s", flush=True)
    print(json.dumps({"benchmark": "simulate cohort", "subjects": args.subjects,
                      "trials": args.trials, "runs_s": [round(t, 1) for t in times],
                      "median_s": round(statistics.median(times), 1)}))


if __name__ == "__main__":
    main()
