"""Study: how much of stage 1's early-stopping patience changes the trained model.

Stage 1 (Adam on the MSE, early stopping on the last training trial) is deterministic for
a seed, and its weights up to an epoch do not depend on the patience. So one training with
the largest patience, with its validation loss after every epoch (``info["val_loss"]``),
tells what every smaller patience gives on the same data
(:func:`emgdz.models.train.stopping_epoch`): the epoch it stops at and the best epoch it
keeps. The same best epoch means the same weights, hence the same model, bounds and
metrics; a different one, a model whose validation loss is worse by the ratio printed.

Trains, for each subject of experiment 1's cohort (the default: the one ``emgdz evaluate``
simulates, 17 subjects x 10 trials of 30 s) and each envelope kind, each family on the first
3 random-tracking trials with ``--max-patience`` (default 12, the library's default), then
prints per family and patience: the epochs run (and their share of the max-patience run's),
how many trainings keep the same best epoch, and the worst validation-loss ratio of the
others. The packaged model configs (``src/emgdz/configs/models/*.yaml``) quote it; its
output on the default cohort is ``docs/bench/patience_study.txt`` (and ``.json``: every
training's losses, rounded to 1e-7).

    python scripts/patience_study.py [--subjects 17] [--models lstm cnn_lstm 4hnn nlmap]
                                     [--jobs 2] [--json patience.json]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

FAMILIES = ("lstm", "cnn_lstm", "4hnn", "nlmap")


def _train(data: str, subject: str, envelope: str, models: tuple[str, ...],
           max_patience: int) -> list[dict]:
    import torch

    from emgdz.experiments.guarantee import read_subject
    from emgdz.models import model_config, train_model

    torch.set_num_threads(1)
    subj = read_subject(data, subject, raw=envelope == "causal")
    mj = subj.select(tasks="random_tracking")[:3]
    out = []
    for fam in models:
        # the packaged config with only the patience raised: the run every smaller
        # patience of the same config is a prefix of
        cfg = model_config(fam, patience=max_patience)
        m = train_model(mj, model=cfg, random_state=0, envelope=envelope)
        out.append({"subject": subject, "envelope": envelope, "model": fam,
                    "val_loss": m.info["val_loss"], "best_epoch": m.info["best_epoch"],
                    "train_seconds": m.info["train_seconds"]})
    return out


def summarise(runs: list[dict], patiences, max_patience: int) -> list[dict]:
    """Per family and patience: epochs run, same-model count, worst loss ratio."""
    from emgdz.models.train import stopping_epoch

    rows = []
    for fam in dict.fromkeys(r["model"] for r in runs):
        rs = [r for r in runs if r["model"] == fam]
        ref = [stopping_epoch(r["val_loss"], max_patience) for r in rs]
        total = sum(s for s, _ in ref)
        for p in patiences:
            got = [stopping_epoch(r["val_loss"], p) for r in rs]
            same = sum(b == rb for (_, b), (_, rb) in zip(got, ref, strict=True))
            worse = [r["val_loss"][b - 1] / r["val_loss"][rb - 1]
                     for r, (_, b), (_, rb) in zip(rs, got, ref, strict=True) if b != rb]
            epochs = sum(s for s, _ in got)
            rows.append({"model": fam, "patience": p, "trainings": len(rs),
                         "epochs": epochs, "epochs_share": epochs / total,
                         "same_model": same,
                         "worst_val_loss_ratio": max(worse) if worse else 1.0})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", help="dataset folder (default: the cohort emgdz evaluate "
                    "simulates, 17 x 10 trials of 30 s, cached)")
    ap.add_argument("--subjects", type=int, default=17)
    ap.add_argument("--models", nargs="+", default=list(FAMILIES))
    ap.add_argument("--envelopes", nargs="+", default=["causal", "zero-phase"])
    ap.add_argument("--max-patience", type=int, default=12)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--json", type=Path, help="write the trainings and the summary here")
    args = ap.parse_args(argv)
    if args.data is None:
        from emgdz.evaluate import default_cohort

        data = str(default_cohort(17, 10, 30.0, 0))
    else:
        data = args.data
    sids = [f"S{i}" for i in range(1, args.subjects + 1)]
    work = [(data, s, e, tuple(args.models), args.max_patience)
            for s in sids for e in args.envelopes]
    from emgdz._core.workers import worker_pool  # one BLAS thread per worker

    runs: list[dict] = []
    with worker_pool(args.jobs) as ex:
        for i, res in enumerate(ex.map(_train, *zip(*work, strict=True)), 1):
            runs += res
            print(f"{i}/{len(work)} {res[0]['subject']} {res[0]['envelope']}: " +
                  ", ".join(f"{r['model']} best {r['best_epoch']}/{len(r['val_loss'])}"
                            for r in res), file=sys.stderr, flush=True)
    rows = summarise(runs, range(3, args.max_patience + 1), args.max_patience)
    print(f"{'model':9s} {'patience':>8s} {'epochs':>7s} {'share':>6s} {'same model':>11s} "
          f"{'worst val-loss ratio':>21s}")
    for r in rows:
        print(f"{r['model']:9s} {r['patience']:8d} {r['epochs']:7d} {r['epochs_share']:6.2f} "
              f"{r['same_model']:5d}/{r['trainings']:<5d} {r['worst_val_loss_ratio']:21.3f}")
    if args.json:
        args.json.write_text(json.dumps({"data": data, "max_patience": args.max_patience,
                                         "runs": runs, "summary": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
