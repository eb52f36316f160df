"""Benchmark: stage 1 + stage 2 training per subject on 2 CPU cores (torch threads = 2),
for each model family, median of 3 runs (targets: 4HNN <= 20 s; LSTM, CNN-LSTM <= 3 min).

Each run trains twice, alternating: with stage 1's optimiser
(:class:`emgdz.models.adam.Adam`, "new") and with ``torch.optim.Adam(foreach=True)``
("reference", built once before timing so that its ``torch._dynamo`` import is not
counted); it reports both medians, their ratio and whether the trained weights are
identical (they must be).

    python scripts/bench_train.py [--data DIR] [--models 4hnn,lstm,cnn_lstm] [--repeats 3]

Without --data, one subject (3 trials of 30 s) is simulated first.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time

import torch

import emgdz.models.train as train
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
        torch.optim.Adam(torch.nn.Linear(2, 1).parameters())   # its imports, not timed
        variants = {"new": train.OPTIMIZER,
                    "reference": lambda p, **kw: torch.optim.Adam(p, foreach=True, **kw)}
        for name in args.models.split(","):
            times = {v: [] for v in variants}
            epochs, same = [], True
            for r in range(args.repeats):
                weights = {}
                for v, opt in variants.items():
                    train.OPTIMIZER = opt
                    t0 = time.perf_counter()
                    m = train_model(trials, model=model_config(name), random_state=r,
                                    n_threads=args.threads)
                    times[v].append(time.perf_counter() - t0)
                    weights[v] = (m.net.state_dict(), m.coef)
                train.OPTIMIZER = variants["new"]
                epochs.append(m.info["epochs"])
                (sa, ca), (sb, cb) = weights["new"], weights["reference"]
                same &= all(torch.equal(sa[k], sb[k]) for k in sa) and (ca == cb).all()
            med = {v: statistics.median(t) for v, t in times.items()}
            out[name] = {"runs_s": [round(t, 2) for t in times["new"]],
                         "median_s": round(med["new"], 2),
                         "reference_median_s": round(med["reference"], 2),
                         "ratio": round(med["reference"] / med["new"], 2),
                         "identical_weights": bool(same), "epochs": epochs}
            print(name, out[name], flush=True)
    print(json.dumps({"benchmark": "train stage 1 + 2 per subject", "threads": args.threads,
                      "n_train_samples": sum(t.n_samples for t in trials), "models": out}))


if __name__ == "__main__":
    main()
