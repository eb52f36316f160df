"""Benchmarks of the 1 kHz loop.

1. Per-tick cost of the controller side (pipeline tick + PI + limiter; at every 10th tick
   also a 10-ms EMG packet: causal envelope, 4HNN numpy inference, dead-zone), on one core:
   p50 / p99 / max over 30,000 ticks (target p99 <= 100 µs; the budget is 1 ms).
2. A full closed-loop assistance trial (simulated human, EMG, pipeline, PI, plant) against
   real time: ratio = simulated seconds / wall seconds (target >= 20), median of 3.

    python scripts/bench_realtime.py
"""

from __future__ import annotations

import json
import os
import statistics
import time

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")


def main() -> None:
    import torch

    torch.set_num_threads(1)
    from emgdz.control import DeadZone
    from emgdz.control.lowlevel import LowLevelController
    from emgdz.control.realtime import AssistPipeline
    from emgdz.control.safety import CommandLimiter
    from emgdz.models import train_model
    from emgdz.sim.subject import SimulatedSubject, sample_subject

    sim = SimulatedSubject(sample_subject("S1", np.random.default_rng(0)))
    trials = []
    for k in range(3):
        rng = np.random.default_rng(k)
        res = sim.run("random_tracking", "viscous", rng)
        trials.append(sim.to_trial(res, f"T{k}", rng).trial)
    model = train_model(trials, model="4hnn", n_threads=1)
    # 1. per-tick cost
    pipe = AssistPipeline(model, DeadZone(model.t_dz), mvc=sim.mvc)
    plant = sim.plant()
    ctl = LowLevelController(plant.gravity_exo)
    lim = CommandLimiter()
    raw = sim.emg_generator(np.random.default_rng(9))(
        res.tau_cmd[:30000], res.q[:30000], res.c[:30000])[0]
    costs = np.empty(30000)
    clock = time.perf_counter_ns
    for k in range(30000):
        t0 = clock()
        if k % 10 == 0:
            pipe.push_raw(raw[2 * k: 2 * k + 20], 2 * k)
        tr1, tr2 = pipe.tick(k)
        u = ctl.tick(tr1, tr2, 0.1, 0.1, 0.8, 1.0)
        lim(*u)
        costs[k] = (clock() - t0) / 1e3
    heavy = costs[::10]
    tick = {"p50_us": round(float(np.percentile(costs, 50)), 1),
            "p99_us": round(float(np.percentile(costs, 99)), 1),
            "max_us": round(float(costs.max()), 1),
            "p99_packet_ticks_us": round(float(np.percentile(heavy, 99)), 1)}
    # 2. closed-loop trial speed
    ratios = []
    for r in range(3):
        t0 = time.perf_counter()
        res = sim.run_assist("ptt", model, DeadZone(model.t_dz), np.random.default_rng(r),
                             np.random.default_rng(100 + r), session=f"b{r}")
        ratios.append(res.n / res.fs / (time.perf_counter() - t0))
    print(json.dumps({"benchmark": "real-time loop", "per_tick": tick,
                      "closed_loop_x_real_time": [round(x, 1) for x in ratios],
                      "median_x_real_time": round(statistics.median(ratios), 1)}))


if __name__ == "__main__":
    main()
