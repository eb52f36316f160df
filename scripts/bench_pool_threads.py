"""Benchmark: a local process pool's workers with their BLAS / OpenMP threads limited to
their share of the cores (new, :func:`emgdz._core.workers.limit_threads`) against unlimited
(reference: numpy's OpenBLAS starts one thread per core in every worker), in the same run.

Two workers run, side by side, what experiment 1 runs: one subject's five models (causal
envelopes) per task, on a small simulated cohort; and experiment 2's closed-loop jobs
(4HNN, 2 test tasks). Each variant runs in its own pool, interleaved, ``--repeats`` times;
the figure is the wall time of the whole sweep (medians), and the ratio is
median(reference) / median(new). The sweeps' results are compared: equal to 1e-12.

    python scripts/bench_pool_threads.py [--repeats 3] [--subjects 4]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

MODELS = ("mvlr", "nlmap", "4hnn", "lstm", "cnn_lstm")


def _guarantee_task(subject: str, data: str) -> list:
    from emgdz.experiments.guarantee import guarantee_data, guarantee_job
    from emgdz.experiments.sweep import Job

    ctx = {"data": data}
    jobs = [Job("guarantee-causal", subject, m, 0) for m in MODELS]
    shared = guarantee_data(jobs, ctx)
    return [guarantee_job(j, ctx, shared=shared)["t_dz"] for j in jobs]


def _assistance_task(subject: str) -> list:
    from emgdz.experiments.assistance import assistance_job
    from emgdz.experiments.sweep import Job

    res = assistance_job(Job("assistance", subject, "4hnn", 0),
                         {"cohort_seed": 0, "tasks": ["ptt", "ltt"], "duration": 20.0})
    return [[r["isj"], r["p_ma_shoulder"]] for r in res["rows"]]


def _sweep(limit: bool, tasks) -> tuple[float, list]:
    from concurrent.futures import ProcessPoolExecutor

    from emgdz._core.workers import worker_pool

    t0 = time.perf_counter()           # the platform's start method, either way
    with (worker_pool(2) if limit else ProcessPoolExecutor(2)) as ex:
        out = [f.result() for f in [ex.submit(fn, *args) for fn, *args in tasks]]
    return time.perf_counter() - t0, out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--subjects", type=int, default=4, help="tasks per sweep (even)")
    args = ap.parse_args(argv)
    import torch  # noqa: F401  (imported before a forking pool starts, as PRELOAD is)

    import emgdz.experiments.assistance  # noqa: F401
    import emgdz.experiments.guarantee  # noqa: F401
    from emgdz.sim.cohort import simulate_cohort

    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "cohort"
        simulate_cohort(args.subjects, 5, seed=0, out=data, duration=30.0)
        sids = [f"S{i + 1}" for i in range(args.subjects)]
        sweeps = {"experiment 1 (5 models per task)":
                  [(_guarantee_task, s, str(data)) for s in sids],
                  "experiment 2 (closed loop)": [(_assistance_task, s) for s in sids]}
        for name, tasks in sweeps.items():
            _sweep(True, tasks[:2])                          # warm caches (numba, files)
            times: dict[str, list[float]] = {"new": [], "reference": []}
            results = {}
            for _ in range(args.repeats):
                for variant in ("reference", "new"):
                    t, out = _sweep(variant == "new", tasks)
                    times[variant].append(t)
                    results[variant] = out
            same = np.allclose(np.array(results["new"], float),
                               np.array(results["reference"], float), rtol=1e-12, atol=0)
            new, ref = (statistics.median(times[k]) for k in ("new", "reference"))
            print(f"{name}: limited {new:.2f} s, unlimited {ref:.2f} s "
                  f"(medians of {args.repeats}; {ref / new:.2f}x); results equal: {same}",
                  flush=True)
            if not same:
                sys.exit("the limited and unlimited sweeps gave different results")


if __name__ == "__main__":
    main()
