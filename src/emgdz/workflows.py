"""Run-level workflows behind the CLI (train a subject, predict), usable from notebooks."""

from __future__ import annotations

import logging
from pathlib import Path

import pandas as pd

from emgdz.data import load_quesada
from emgdz.runs import RunDir, atomic_write_text

log = logging.getLogger("emgdz")


def train_run(data, subject: str, *, model: str = "4hnn", n_train: int = 3,
              protocol: str = "MJ", seed: int = 0, threads: int | None = 1,
              out="runs", progress: bool = False,
              model_overrides: dict | None = None) -> tuple[Path, dict]:
    """Train ``model`` on the first ``n_train`` trials of ``subject``; evaluate on the rest;
    write a run directory. Returns (run path, metrics summary).

    ``threads`` is the torch intra-op thread count of the training (default 1, measured
    faster than torch's default for these small models; None keeps torch's setting)."""
    from emgdz.experiments.offline import joint_rows
    from emgdz.models import model_config, train_model
    from emgdz.plots.bound import plot_lb_trace

    ds = load_quesada(data, subjects=[subject], protocol=protocol)
    trials = ds.subject(subject).trials
    if len(trials) <= n_train:
        raise ValueError(f"subject {subject} has {len(trials)} trial(s); --train-trials "
                         f"{n_train} leaves none to test (need at least {n_train + 1})")
    cfg = model_config(model, **(model_overrides or {}))
    config = {"data": str(data), "subject": subject, "protocol": protocol,
              "train_trials": [t.name for t in trials[:n_train]],
              "test_trials": [t.name for t in trials[n_train:]], "seed": seed,
              "threads": threads, "model": cfg}
    run = RunDir.create(out, "train", config=config, seed=seed)
    try:
        tm = train_model(trials[:n_train], model=cfg, random_state=seed, n_threads=threads,
                         progress=progress)
        tm.save(run.path)
        log.info("trained %s on %s in %.1f s (%d epochs): L_B* = %s N·m", cfg.family,
                 ",".join(config["train_trials"]), tm.info["train_seconds"],
                 tm.info["epochs"], [round(float(v), 3) for v in tm.l_b_star])
        rows, _ = joint_rows(tm, trials[n_train:], split="test")
        summary = {"subject": subject, "model": cfg.family, "joints": rows,
                   "train_seconds": tm.info["train_seconds"], "epochs": tm.info["epochs"]}
        run.write_json("metrics.json", summary)
        for j, b in zip(tm.joints, tm.bounds, strict=True):
            atomic_write_text(run.file(f"lb_trace_{j}.csv"), b.trace.to_frame()
                              .to_csv(index=False))
        fig = plot_lb_trace(tm)
        run.save_figure(fig, "lb_trace")
        import matplotlib.pyplot as plt

        plt.close(fig)
        log.info("run written to %s", run.path)
    finally:
        run.close()
    return run.path, summary


def predict_run(run, data, out, *, subject: str | None = None, protocol: str = "MJ") -> int:
    """Apply the model of a train run to trials; write τ̂_h, τ_r (dead-zone) and τ_h."""
    import json

    from emgdz.control import DeadZone
    from emgdz.models import TrainedModel

    run = Path(run)
    model = TrainedModel.load(run)
    cfg = json.loads((run / "model.json").read_text())
    subject = subject or cfg.get("info", {}).get("subject")
    if not subject:
        raise ValueError("--subject is required: the run does not record its subject")
    ds = load_quesada(data, subjects=[subject], muscles=model.muscles, protocol=protocol)
    dz = DeadZone(model.t_dz)
    frames = []
    for tr in ds.subject(subject).trials:
        pred, _ = model.predict(tr, pad=True)
        tau_r = dz(pred)
        cols = {"subject": tr.subject, "task": tr.task, "trial": tr.name, "time": tr.time}
        for j, name in enumerate(model.joints):
            cols[f"tau_hat_{name}"] = pred[:, j]
            cols[f"tau_r_{name}"] = tau_r[:, j]
            cols[f"tau_{name}"] = tr.tau[:, j]
        frames.append(pd.DataFrame(cols))
    df = pd.concat(frames, ignore_index=True)
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out, df.to_csv(index=False, float_format="%.6g"))
    return int(len(df))


__all__ = ["predict_run", "train_run"]
