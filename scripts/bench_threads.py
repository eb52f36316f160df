"""Torch threads of ``emgdz train``: the default against ``--threads 1`` and ``--threads 0``
(torch's own default, one thread per core), on one simulated subject.

Each variant runs ``emgdz train --json`` in a fresh process, interleaved, ``--repeats``
times; the measured time is the training time the run reports (``train_seconds``: stage 1
and the bounded heads), and the ratio is median(default) / median(--threads 1).

    python scripts/bench_threads.py [--repeats 3] [--trials 4] [--duration 15] [--model 4hnn]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from emgdz.sim.cohort import simulate_cohort

VARIANTS = {"default": [], "--threads 1": ["--threads", "1"],
            "--threads 0 (torch default)": ["--threads", "0"]}


def _train(data: Path, out: Path, model: str, extra: list[str]) -> float:
    cmd = [sys.executable, "-m", "emgdz.cli.app", "-q", "train", "--data", str(data),
           "--subject", "S1", "--model", model, "--out", str(out), "--json", *extra]
    res = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return float(json.loads(res.stdout)["train_seconds"])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--trials", type=int, default=4)
    p.add_argument("--duration", type=float, default=15.0)
    p.add_argument("--model", default="4hnn")
    a = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "data"
        simulate_cohort(1, a.trials, seed=0, out=data, duration=a.duration, jobs=1)
        times: dict[str, list[float]] = {k: [] for k in VARIANTS}
        for _ in range(a.repeats):
            for name, extra in VARIANTS.items():
                times[name].append(_train(data, Path(tmp) / "runs", a.model, extra))
    med = {k: statistics.median(v) for k, v in times.items()}
    for k, v in times.items():
        print(f"{k:<28} median {med[k]:7.2f} s   runs {', '.join(f'{x:.2f}' for x in v)}")
    print(f"ratio default / --threads 1: {med['default'] / med['--threads 1']:.3f}")
    print(f"ratio torch default / --threads 1: "
          f"{med['--threads 0 (torch default)'] / med['--threads 1']:.3f}")


if __name__ == "__main__":
    main()
