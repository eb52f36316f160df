"""End-to-end latency of live assistance over LSL on loopback.

A source thread publishes raw EMG (8 channels, 2 kHz, 10-ms packets, each sample stamped
with its capture time on the LSL clock, pushed in real time); ``run_lsl`` runs the
pipeline (causal envelopes, 4HNN, dead-zone, watchdog) and publishes τ̂_h / τ_r; a sink
thread records when each output row arrives. Latency of a row = its arrival time at the
sink minus the instant it refers to (its timestamp): the whole chain, LSL both ways
included. The model estimates the torque at t from EMG up to t − 0.1 s, so a row for t
can be ready at t; the latency is what the chain adds to that. Also: the runner's own
compute time per chunk (pull -> published). The watchdog fault counted at the end is the
stale-EMG timeout when the source stops.

    python scripts/bench_lsl.py [--seconds 20]

LSL is restricted to 127.0.0.1 through LSLAPICFG (a file written next to this script's
output in a temporary folder) unless LSLAPICFG is already set.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import threading
from pathlib import Path

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # tests/ (synthetic data)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    args = ap.parse_args()
    from emgdz.live.lsl import write_loopback_config

    if "LSLAPICFG" not in os.environ:
        cfg = Path(tempfile.mkdtemp()) / "lsl_api.cfg"
        os.environ["LSLAPICFG"] = str(write_loopback_config(cfg))
    import pylsl
    import torch

    torch.set_num_threads(1)
    from emgdz.live.lsl import publish_emg, run_lsl
    from emgdz.models import model_config, train_model
    from tests.models.test_train import synthetic_trials

    model = train_model(synthetic_trials()[:2], model=model_config("4hnn", max_epochs=5))
    rng = np.random.default_rng(0)
    n = int(args.seconds * 2000)
    raw = rng.standard_normal((n, 8)) * (1 + np.sin(np.arange(n) / 700))[:, None]
    got: list = []
    stop = threading.Event()

    def sink():
        found = pylsl.resolve_byprop("name", "bench-out", 1, 30.0)
        inlet = pylsl.StreamInlet(found[0], processing_flags=pylsl.proc_clocksync)
        inlet.open_stream(30.0)
        while not stop.is_set():
            _, ts = inlet.pull_chunk(timeout=0.0005)
            now = pylsl.local_clock()
            got.extend((t, now) for t in ts)

    src = threading.Thread(target=publish_emg, args=(raw, 2000.0, "bench-emg"),
                           kwargs={"labels": model.muscles, "packet": 20,
                                   "wait_for_consumer": 30.0})
    th = threading.Thread(target=sink)
    src.start()
    th.start()
    res = run_lsl(model, "bench-emg", "bench-out", mvc=np.full(8, 0.8), idle_timeout=1.0)
    stop.set()
    src.join()
    th.join()
    lat = np.array([(now - t) * 1e3 for t, now in got])
    lat = lat[len(lat) // 10:]                     # skip the first 10 % (connection set-up)
    out = {"rows": int(lat.size), "latency_ms_p50": round(float(np.percentile(lat, 50)), 3),
           "latency_ms_p99": round(float(np.percentile(lat, 99)), 3),
           "latency_ms_max": round(float(lat.max()), 3),
           "compute_ms_p50": round(res.summary()["compute_ms_p50"], 3),
           "compute_ms_p99": round(res.summary()["compute_ms_p99"], 3),
           "stream_faults": res.stream_faults, "watchdog_faults": res.watchdog_faults}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
