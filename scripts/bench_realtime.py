"""Benchmarks of the 1 kHz loop.

1. Per-tick cost of the controller side (pipeline tick + PI + limiter; at every 10th tick
   also a 10-ms EMG packet: causal envelope, 4HNN numpy inference, dead-zone), on one core:
   p50 / p99 / max over 30,000 ticks (target p99 <= 100 µs; the budget is 1 ms).
2. Full closed-loop trials against real time, the compiled loop (numba, ``emgdz._core.jit``)
   and the pure-Python reference in the same run: µs per simulated tick and the ratio
   simulated seconds / wall seconds, medians of ``--repeats``, for viscous-mode random
   tracking and DZA assistance with a 4HNN on PTT (target of issue 13: DZA >= 150x real
   time on one core). For DZA the compiled run's time is split into the compiled ticks,
   the EMG generation (load sharing, excitation, EMG synthesis), the pipeline's packet work
   (causal envelope, model, modulation) and its 1 kHz ticks (per tick, or compiled a block
   of ticks per call: ``AssistPipeline.tick_block``).
3. Four DZA trials one at a time and in lockstep (load sharing batched across them).
4. The compiled loop's one-time cost: a fresh process with an empty numba cache (compile)
   and a second one with the cache filled (load).

    python scripts/bench_realtime.py [--repeats 3] [--quick]

``--quick`` trains the model on shorter trials with fewer epochs (the loop timings are
unaffected by the model's quality; the DZA trial runs the same 4HNN architecture).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")

_COLD = """
import time, numpy as np
t0 = time.perf_counter()
from emgdz._core import jit as _jit
from emgdz.sim.subject import SimSettings, SimulatedSubject, sample_subject
from emgdz.sim.tasks import TaskSettings
t1 = time.perf_counter()
sim = SimulatedSubject(sample_subject("S1", np.random.default_rng(0)),
                       settings=SimSettings(tasks=TaskSettings(duration=1.0)))
t2 = time.perf_counter()
sim.run("random_tracking", "viscous", np.random.default_rng(1))
sim.run("random_tracking", "transparent", np.random.default_rng(1))
t3 = time.perf_counter()
sim.run("random_tracking", "viscous", np.random.default_rng(1))
sim.run("random_tracking", "transparent", np.random.default_rng(1))
t4 = time.perf_counter()
print(t1 - t0, (t3 - t2) - (t4 - t3), _jit.ENABLED)
"""


def _compile_cost() -> dict:
    """Import time and first-trial overhead (first minus second identical trials) in a
    fresh process, with an empty numba cache and then with the cache it filled."""
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "NUMBA_CACHE_DIR": tmp}
        for label in ("cold_cache", "warm_cache"):
            r = subprocess.run([sys.executable, "-c", _COLD], env=env, capture_output=True,
                               text=True, check=True)
            imp, first, enabled = r.stdout.split()
            out[label] = {"import_s": round(float(imp), 2),
                          "first_call_overhead_s": round(float(first), 2),
                          "jit_enabled": enabled == "True"}
    return out


class _Timer:
    """Accumulated wall time of a few methods (wrapped on the instances)."""

    def __init__(self):
        self.t: dict[str, float] = {}
        self._undo: list = []

    def restore(self) -> None:
        for obj, name, fn in reversed(self._undo):
            setattr(obj, name, fn)

    def wrap(self, obj, name: str, label: str) -> None:
        fn = getattr(obj, name)
        self._undo.append((obj, name, obj.__dict__[name]))
        clock = time.perf_counter

        def timed(*a, **k):
            t0 = clock()
            try:
                return fn(*a, **k)
            finally:
                self.t[label] = self.t.get(label, 0.0) + clock() - t0

        setattr(obj, name, timed)


def _per_tick(sim, model, res) -> dict:
    from emgdz.control import DeadZone
    from emgdz.control.lowlevel import LowLevelController
    from emgdz.control.realtime import AssistPipeline
    from emgdz.control.safety import CommandLimiter

    pipe = AssistPipeline(model, DeadZone(model.t_dz), mvc=sim.mvc)
    plant = sim.plant()
    ctl = LowLevelController(plant.gravity_exo)
    lim = CommandLimiter()
    n = min(30000, (res.n // 10) * 10)
    raw = sim.emg_generator(np.random.default_rng(9))(
        res.tau_cmd[:n], res.q[:n], res.c[:n])[0]
    costs = np.empty(n)
    clock = time.perf_counter_ns
    for k in range(n):
        t0 = clock()
        if k % 10 == 0:
            pipe.push_raw(raw[2 * k: 2 * k + 20], 2 * k)
        tr1, tr2 = pipe.tick(k)
        u = ctl.tick(tr1, tr2, 0.1, 0.1, 0.8, 1.0)
        lim(*u)
        costs[k] = (clock() - t0) / 1e3
    heavy = costs[::10]
    return {"p50_us": round(float(np.percentile(costs, 50)), 1),
            "p99_us": round(float(np.percentile(costs, 99)), 1),
            "max_us": round(float(costs.max()), 1),
            "p99_packet_ticks_us": round(float(np.percentile(heavy, 99)), 1)}


def _closed_loop(run, repeats: int) -> dict:
    """Median µs per tick and ratio to real time of ``run(r)`` (returns a LoopResult)."""
    us, x, cpu = [], [], []
    for r in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        res = run(r)
        wall, c = time.perf_counter() - t0, time.process_time() - c0
        us.append(wall / res.n * 1e6)
        cpu.append(c / res.n * 1e6)
        x.append(res.n / res.fs / wall)
    return {"us_per_tick": round(statistics.median(us), 2),
            "x_real_time": round(statistics.median(x), 1),
            "x_real_time_all": [round(v, 1) for v in x],
            # process CPU time: less sensitive to other load on a shared machine
            "cpu_us_per_tick": round(statistics.median(cpu), 2),
            "x_real_time_cpu": round(1e3 / statistics.median(cpu), 1)}


def _lockstep(sim, model, repeats: int, n_trials: int = 4) -> dict:
    """µs per trial-tick of ``n_trials`` compiled DZA trials (PTT, different seeds) one at a
    time and in lockstep (:func:`emgdz.sim.loop.run_closed_loop_lockstep`)."""
    from emgdz.control import DeadZone
    from emgdz.control.realtime import AssistPipeline
    from emgdz.sim.assist import SimulatedAssistSource
    from emgdz.sim.loop import SensorParams, run_closed_loop, run_closed_loop_lockstep
    from emgdz.sim.tasks import make_task

    def build():
        out = []
        for seed in range(n_trials):
            plant = sim.plant()
            ref = make_task("ptt", sim.geometry, np.random.default_rng(seed),
                            sim.settings.tasks)
            pipe = AssistPipeline(model, DeadZone(model.t_dz), mvc=sim.mvc,
                                  fs_raw=sim.settings.emg.fs)
            src = SimulatedAssistSource(pipe, sim.emg_generator(np.random.default_rng(seed)))
            sensor = SensorParams(sim.able.torque_sensor_noise, sim.able.torque_sensor_cutoff)
            out.append(dict(plant=plant, internal=sim.internal, internal_load=sim.internal_load,
                            robot=sim.robot(plant, "assist", src), ref=ref,
                            muscles=sim.muscles, human=sim.human_params, sensor=sensor,
                            rng=np.random.default_rng(seed)))
        return out

    res = {}
    for name, fn in (("one_at_a_time", lambda kws: [run_closed_loop(**kw) for kw in kws]),
                     ("lockstep", run_closed_loop_lockstep)):
        us, cpu = [], []
        for _ in range(repeats):
            kws = build()
            t0, c0 = time.perf_counter(), time.process_time()
            out = fn(kws)
            n = sum(r.n for r in out)
            us.append((time.perf_counter() - t0) / n * 1e6)
            cpu.append((time.process_time() - c0) / n * 1e6)
        res[name] = {"us_per_trial_tick": round(statistics.median(us), 2),
                     "x_real_time_per_trial": round(1e3 / statistics.median(us), 1),
                     "cpu_us_per_trial_tick": round(statistics.median(cpu), 2)}
    res["n_trials"] = n_trials
    res["speedup"] = round(res["one_at_a_time"]["us_per_trial_tick"]
                           / res["lockstep"]["us_per_trial_tick"], 2)
    res["speedup_cpu"] = round(res["one_at_a_time"]["cpu_us_per_trial_tick"]
                               / res["lockstep"]["cpu_us_per_trial_tick"], 2)
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    import torch

    torch.set_num_threads(1)
    from emgdz._core import jit as _jit
    from emgdz.control import DeadZone
    from emgdz.models import model_config, train_model
    from emgdz.sim.subject import SimSettings, SimulatedSubject, sample_subject
    from emgdz.sim.tasks import TaskSettings

    compile_cost = _compile_cost() if _jit.ENABLED else None
    settings = SimSettings(tasks=TaskSettings(duration=10.0)) if args.quick else None
    sim = SimulatedSubject(sample_subject("S1", np.random.default_rng(0)), settings=settings)
    trials = []
    for k in range(2 if args.quick else 3):
        rng = np.random.default_rng(k)
        res = sim.run("random_tracking", "viscous", rng, session="train")
        trials.append(sim.to_trial(res, f"T{k}", rng).trial)
    cfg = model_config("4hnn", max_epochs=20) if args.quick else model_config("4hnn")
    model = train_model(trials, model=cfg, n_threads=1)
    tick = _per_tick(sim, model, res)

    def viscous(r):
        return sim.run("random_tracking", "viscous", np.random.default_rng(r), session="v")

    def dza(r):
        return sim.run_assist("ptt", model, DeadZone(model.t_dz), np.random.default_rng(r),
                              np.random.default_rng(100 + r), session="dza")

    loops = {}
    for name, run in (("viscous_random_tracking", viscous), ("dza_4hnn_ptt", dza)):
        run(0)                                   # warm-up (compile or cache load)
        fast = _closed_loop(run, args.repeats) if _jit.ENABLED else None
        with _jit.reference_path():
            ref = _closed_loop(run, args.repeats)
        loops[name] = {"compiled": fast, "python": ref,
                       "speedup": None if fast is None else
                       round(ref["us_per_tick"] / fast["us_per_tick"], 1),
                       "speedup_cpu": None if fast is None else
                       round(ref["cpu_us_per_tick"] / fast["cpu_us_per_tick"], 1)}
    lockstep = _lockstep(sim, model, args.repeats) if _jit.ENABLED else None
    # where a compiled DZA trial spends its time
    from emgdz.control import realtime
    from emgdz.sim import assist, loop

    timer = _Timer()
    timer.wrap(loop, "_ticks", "compiled_ticks")
    timer.wrap(assist.EMGGenerator, "__call__", "emg_generation")
    timer.wrap(realtime.AssistPipeline, "push_raw", "pipeline_packets")
    timer.wrap(realtime.AssistPipeline, "tick", "pipeline_ticks")
    timer.wrap(realtime.AssistPipeline, "tick_block", "pipeline_tick_blocks")
    try:
        t0 = time.perf_counter()
        res = dza(7)
        wall = time.perf_counter() - t0
    finally:
        timer.restore()
    split = {k: round(v / res.n * 1e6, 2) for k, v in timer.t.items()}
    split["total"] = round(wall / res.n * 1e6, 2)
    split["other"] = round(split["total"] - sum(v for k, v in split.items()
                                                  if k != "total"), 2)
    print(json.dumps({"benchmark": "real-time loop", "jit_enabled": _jit.ENABLED,
                      "per_tick_controller": tick, "closed_loop": loops,
                      "dza_compiled_us_per_tick_split": split if _jit.ENABLED else None,
                      "dza_lockstep": lockstep,
                      "compile": compile_cost}, indent=1))


if __name__ == "__main__":
    main()
