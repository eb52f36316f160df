"""Benchmark: resuming a finished ``emgdz evaluate guarantee`` run, new vs reference, in
the same run (medians of repeats).

Every job is loaded from its folder either way; the difference is the figures:

* reference: every figure redrawn (its record ``.figures/<name>.json`` removed before
  each resume: the behaviour before issue 13);
* new: figures whose inputs and files are unchanged are not redrawn
  (:meth:`emgdz.runs.RunDir.figure`).

The run is small (a simulated cohort of 2 subjects x 4 trials of 6 s,
both envelope kinds, MVLR, one worker); the figures are the ones of the full-size run.

    python scripts/bench_resume.py [--repeats 2]
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import tempfile
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    import logging

    import matplotlib

    matplotlib.use("Agg")
    from emgdz.evaluate import EvalConfig, evaluate
    from emgdz.sim.cohort import simulate_cohort
    from emgdz.sim.tasks import TEST_TASKS

    logging.getLogger("emgdz").setLevel(logging.WARNING)
    with tempfile.TemporaryDirectory(prefix="emgdz-bench-resume-") as tmp:
        data = Path(tmp) / "c"
        simulate_cohort(2, 4, seed=4, tasks=TEST_TASKS[:1], out=data, duration=6.0, jobs=1)
        cfg = EvalConfig(quick=True, data=str(data), subjects=2, models=("mvlr",),
                         jobs=1)
        t0 = time.perf_counter()
        run = evaluate("guarantee", cfg, Path(tmp) / "out")
        first = time.perf_counter() - t0
        n_figs = len(list((run / "figures").glob("*.png")))
        ref, new = [], []
        for _ in range(args.repeats):
            shutil.rmtree(run / ".figures")
            t0 = time.perf_counter()
            evaluate("guarantee", cfg, Path(tmp) / "out")
            ref.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            evaluate("guarantee", cfg, Path(tmp) / "out")
            new.append(time.perf_counter() - t0)
    med_r, med_n = statistics.median(ref), statistics.median(new)
    print(json.dumps({"benchmark": "resume of a finished evaluate guarantee run",
                      "figures": n_figs, "first_run_s": round(first, 2),
                      "resume_redraw_all_s (reference)": round(med_r, 3),
                      "resume_skip_unchanged_s (new)": round(med_n, 3),
                      "speedup": round(med_r / med_n, 2)}, indent=1))


if __name__ == "__main__":
    main()
