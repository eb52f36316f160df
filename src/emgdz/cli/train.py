"""``emgdz train`` and ``emgdz predict``."""

from __future__ import annotations

from pathlib import Path

import typer

from emgdz.cli.common import echo_json, handle_errors, progress_enabled
from emgdz.cli.config import ConfigFile, Sets


@handle_errors
def train(
    data: Path = typer.Option(..., "--data", help="Dataset folder (public layout)."),
    subject: str = typer.Option(..., "--subject", help="Subject id, e.g. S1."),
    model: str = typer.Option("4hnn", "--model",
                              help="mvlr, nlmap, 4hnn, lstm or cnn_lstm."),
    train_trials: int = typer.Option(3, "--train-trials", min=1,
                                     help="The first N random-tracking trials train; the "
                                          "others test."),
    protocol: str = typer.Option("MJ", "--protocol", help="Protocol folder of the trials."),
    seed: int = typer.Option(0, "--seed", help="Random seed (recorded in env.json)."),
    threads: int = typer.Option(1, "--threads", min=0, metavar="N",
                                help="torch threads for this process. Default 1: one thread "
                                     "per process, measured faster than torch's default for "
                                     "these small models (scripts/bench_threads.py); 0: "
                                     "torch's default (one per core)."),
    out: Path = typer.Option(Path("runs"), "--out", help="Root of run directories."),
    json_out: bool = typer.Option(False, "--json", help="One JSON document on stdout."),
    config: ConfigFile = None,
    sets: Sets = None,
):
    """Train a model on a subject, retrain its heads under the bound, write a run folder.

    Model settings come from configs/models/MODEL.yaml; --config / --set change them (see
    `emgdz config show train`); the effective values are written to the run's config.yaml.
    """
    from emgdz.cli.config import changed, default_sections, resolve
    from emgdz.workflows import train_run

    cfg = resolve("train", config, sets, model)["model"]
    if cfg.family != default_sections("train", model)["model"].family:
        raise ValueError("model.family cannot be overridden: use --model")
    overrides = changed(cfg, default_sections("train", model)["model"])
    run, summary = train_run(data, subject, model=model, n_train=train_trials,
                             protocol=protocol, seed=seed, threads=threads or None, out=out,
                             progress=progress_enabled(json_out), model_overrides=overrides)
    if json_out:
        echo_json({"run": str(run), **summary})
        return
    typer.echo(f"run: {run}")
    for j in summary["joints"]:
        typer.echo(f"  {j['joint']:<14} L_B* {j['l_b_star']:7.3f} N·m  k* {j['k_star']:>6}  "
                   f"T_dz {j['t_dz']:7.3f}  L_test {j['l_test']:7.3f}  P(M_a) DA "
                   f"{j['p_ma_da']:.3f} -> DZA {j['p_ma_dza']:.3f}")


@handle_errors
def predict(
    run: Path = typer.Option(..., "--run", help="A run folder written by 'emgdz train'."),
    data: Path = typer.Option(..., "--data", help="Dataset folder (public layout)."),
    subject: str = typer.Option(None, "--subject", help="Subject (default: the run's)."),
    protocol: str = typer.Option("MJ", "--protocol", help="Protocol folder(s), or 'all'."),
    out: Path = typer.Option(..., "--out", help="CSV file to write."),
):
    """Apply a trained model (with its dead-zone) to trials; write τ̂_h and τ_r per sample."""
    from emgdz.workflows import predict_run

    n = predict_run(run, data, out, subject=subject, protocol=protocol)
    typer.echo(f"wrote {n} samples to {out}")
