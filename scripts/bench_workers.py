"""Benchmark: the workers of a local process pool, new vs reference, in the same run.

Three sweeps of 4 jobs on 2 workers, as ``emgdz evaluate all`` runs experiment 1 and the
two experiment-2 sweeps. Each job does what a model job does before its own work: import
torch and the emgdz training modules and build stage 1's first optimizer
(:data:`emgdz.models.train.OPTIMIZER`), and reports how long that took in the worker.

* reference: one pool per sweep, nothing imported before the fork (``PRELOAD = ()``, no
  outer pool: the code before issue 13);
* new: one :func:`~emgdz.experiments.sweep.process_pool` for the three sweeps, with
  :data:`~emgdz.experiments.sweep.PRELOAD` imported in the parent before it forks;
* preload_only (between, to separate the two): PRELOAD imported, one pool per sweep.

Each variant runs in a fresh interpreter (nothing imported yet), ``--repeats`` times;
medians. Wall time includes the parent's preload.

    python scripts/bench_workers.py [--repeats 2]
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


def first_job_overhead(job, context) -> dict:
    t0 = time.perf_counter()
    import torch

    import emgdz.experiments.offline  # noqa: F401
    from emgdz.models import model_config, train_model  # noqa: F401
    from emgdz.models.train import OPTIMIZER

    OPTIMIZER(torch.nn.Linear(4, 2).parameters(), lr=1e-3)
    return {"overhead_s": time.perf_counter() - t0}


def _variant(name: str, root: Path) -> dict:
    from emgdz.experiments import sweep
    from emgdz.experiments.sweep import Job, process_pool, run_jobs

    t0 = time.perf_counter()
    res = []
    if name in ("reference", "preload_only"):
        if name == "reference":
            sweep.PRELOAD = ()
        for k in range(3):
            jobs = [Job("w", f"S{i}", "m", k) for i in range(4)]
            res += run_jobs(first_job_overhead, jobs, root / f"s{k}", n_jobs=2)
    else:
        with process_pool(2):
            for k in range(3):
                jobs = [Job("w", f"S{i}", "m", k) for i in range(4)]
                res += run_jobs(first_job_overhead, jobs, root / f"s{k}", n_jobs=2)
    return {"wall_s": time.perf_counter() - t0,
            "worker_overhead_s": sum(r["overhead_s"] for r in res)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--variant", choices=["reference", "preload_only", "new"],
                    help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.variant:                      # one measurement, in this fresh interpreter
        with tempfile.TemporaryDirectory(prefix="emgdz-bench-w-") as tmp:
            print(json.dumps(_variant(args.variant, Path(tmp))))
        return
    out: dict = {"reference": [], "preload_only": [], "new": []}
    for _ in range(args.repeats):
        for name in out:
            p = subprocess.run([sys.executable, __file__, "--variant", name], check=True,
                               capture_output=True, text=True)
            out[name].append(json.loads(p.stdout.strip().splitlines()[-1]))
    med = {n: {k: round(statistics.median(r[k] for r in rs), 3) for k in rs[0]}
           for n, rs in out.items()}
    print(json.dumps({"benchmark": "process-pool workers: 3 sweeps x 4 jobs, 2 workers",
                      "repeats": args.repeats, "reference": med["reference"],
                      "preload_only": med["preload_only"], "new": med["new"],
                      "wall_speedup": round(med["reference"]["wall_s"]
                                            / med["new"]["wall_s"], 2),
                      "worker_overhead_ratio": round(
                          med["reference"]["worker_overhead_s"]
                          / max(med["new"]["worker_overhead_s"], 1e-6), 1)}, indent=1))


if __name__ == "__main__":
    main()
