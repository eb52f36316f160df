"""Difficulty check of a simulated cohort: linear regression from the 8 envelopes to each
joint torque, trained on 3 trials and tested on the other 7 of the same subject.

R^2 above 0.98 would mean the simulation is too clean, below 0.5 that something is broken.
Reported at lag 0 and with the envelopes leading the torque by the 0.1 s electromechanical
delay (facts §2).

    python scripts/difficulty_check.py DIR
"""

from __future__ import annotations

import sys

import numpy as np

from emgdz.data import load_quesada


def r2_split(trials, lag: int, n_train: int = 3) -> np.ndarray:
    X = [np.column_stack([t.emg[: t.n_samples - lag], np.ones(t.n_samples - lag)])
         for t in trials]
    Y = [t.tau[lag:] for t in trials]
    coef = np.linalg.lstsq(np.vstack(X[:n_train]), np.vstack(Y[:n_train]), rcond=None)[0]
    Xte, Yte = np.vstack(X[n_train:]), np.vstack(Y[n_train:])
    res = Yte - Xte @ coef
    return 1 - (res ** 2).sum(0) / ((Yte - Yte.mean(0)) ** 2).sum(0)


def main(root: str) -> None:
    ds = load_quesada(root)
    rows = []
    print(f"{'subject':<8} {'R2 sh lag0':>10} {'R2 el lag0':>10} {'R2 sh 0.1s':>10} "
          f"{'R2 el 0.1s':>10}")
    for s in ds:
        r0, r1 = r2_split(s.trials, 0), r2_split(s.trials, 10)
        rows.append(np.r_[r0, r1])
        print(f"{s.id:<8} {r0[0]:>10.3f} {r0[1]:>10.3f} {r1[0]:>10.3f} {r1[1]:>10.3f}")
    a = np.array(rows)
    print(f"{'median':<8} " + " ".join(f"{v:>10.3f}" for v in np.median(a, 0)))
    print(f"{'min':<8} " + " ".join(f"{v:>10.3f}" for v in a.min(0)))
    print(f"{'max':<8} " + " ".join(f"{v:>10.3f}" for v in a.max(0)))


if __name__ == "__main__":
    main(sys.argv[1])
