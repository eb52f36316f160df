"""Benchmark: stage 1 + stage 2 training per subject on 2 CPU cores (torch threads = 2),
for each model family, median of 3 runs (targets: 4HNN <= 20 s; LSTM, CNN-LSTM <= 3 min).

    python scripts/bench_train.py [--data DIR] [--models 4hnn,lstm,cnn_lstm] [--repeats 3]

Without --data, one subject (3 trials of 30 s) is simulated first.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time

from emgdz.data import load_quesada
from emgdz.models import model_config, train_model
from emgdz.sim.cohort import simulate_cohort


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--data", default=None)
    ap.add_argument("--models", default="mvlr,nlmap,4hnn,lstm,cnn_lstm")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = args.data or simulate_cohort(1, 3, seed=0, out=f"{tmp}/c", jobs=1)
        trials = load_quesada(root, subjects=["S1"]).subject("S1").trials[:3]
        out = {}
        for name in args.models.split(","):
            times, epochs = [], []
            for r in range(args.repeats):
                t0 = time.perf_counter()
                m = train_model(trials, model=model_config(name), random_state=r,
                                n_threads=args.threads)
                times.append(time.perf_counter() - t0)
                epochs.append(m.info["epochs"])
            out[name] = {"runs_s": [round(t, 2) for t in times],
                         "median_s": round(statistics.median(times), 2), "epochs": epochs}
            print(name, out[name], flush=True)
    print(json.dumps({"benchmark": "train stage 1 + 2 per subject", "threads": args.threads,
                      "n_train_samples": sum(t.n_samples for t in trials), "models": out}))


if __name__ == "__main__":
    main()
