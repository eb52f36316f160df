"""Benchmark: the bounded head's full trace of 1e5 GD steps for n = 1e4, m = 33 (target
<= 2 s), against the plain step-by-step loop measured in the same run (the loop is timed
on 2,000 steps and extrapolated linearly; its per-step cost is constant).

    python scripts/bench_bound.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from emgdz.bound import BoundedLinearHead


def data(n=10_000, m=33, seed=0):
    rng = np.random.default_rng(seed)
    H = np.column_stack([np.tanh(rng.normal(size=(n, m - 1)) @ rng.normal(size=(m - 1, m - 1))
                                 * 0.3), np.ones(n)])
    y = H @ rng.normal(size=m) * 3 + rng.normal(size=n)
    return H, y


def plain_loop(H, y, lr, steps):
    a = np.zeros(H.shape[1])
    out = np.empty((steps + 1, 2))
    for k in range(steps + 1):
        v = H @ a - y
        out[k] = np.abs(v).mean(), np.linalg.norm(a)
        a -= lr * (H.T @ v)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--steps", type=int, default=100_000)
    args = ap.parse_args()
    H, y = data()
    fast, loop = [], []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        head = BoundedLinearHead(max_steps=args.steps, stop="min", trace="full").fit(H, y)
        fast.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        ref = plain_loop(H, y, head.lr_, 2000)
        loop.append((time.perf_counter() - t0) * args.steps / 2000)
        assert np.abs(ref[:, 0] - head.trace_.mae[:2001]).max() < 1e-9
    med_f, med_l = statistics.median(fast), statistics.median(loop)
    print(json.dumps({"benchmark": "bounded head full trace", "n": H.shape[0],
                      "m": H.shape[1], "steps": args.steps,
                      "spectral_s": [round(t, 3) for t in fast],
                      "median_spectral_s": round(med_f, 3),
                      "plain_loop_s_extrapolated": round(med_l, 1),
                      "speedup": round(med_l / med_f, 1), "k_star": head.k_star_}))


if __name__ == "__main__":
    main()
