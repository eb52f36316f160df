"""Run-level workflows behind the CLI (train a subject, predict), usable from notebooks."""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from emgdz._core.io import atomic_write_text, check_output, require_complete
from emgdz._core.outputs import PREDICT_SPLITS
from emgdz.bound.thresholds import DEFAULT_CALIBRATION_TRIALS, ThresholdSpec
from emgdz.control import DeadZone
from emgdz.data import RAW_EMG_UNIT, EMGFileError, load, load_quesada
from emgdz.data.load import detect_format
from emgdz.data.quesada import PROTOCOL_TASKS, protocol_folder
from emgdz.emg import mvc_from_recordings
from emgdz.experiments.offline import diagnostic_fields, joint_rows
from emgdz.models import model_config
from emgdz.plots.bound import plot_lb_trace
from emgdz.runs import RunDir

log = logging.getLogger("emgdz")


def split_trials(trials, n_train: int, calibration=None, *, extra=()) -> tuple[list, list,
                                                                              list]:
    """(train, calibration, test) trials.

    ``calibration`` is ``None`` or 0 (none), an int N (the N trials after the training
    ones), or a sequence of trial names: ``"T5"`` for a trial of ``trials``, or
    ``"PTT/T0"`` (protocol folder / name) for one of ``extra`` (the subject's other
    tasks, for pooling). Test trials are the others of ``trials``.

    Parameters
    ----------
    trials : sequence of Trial
        The subject's trials, in order.
    n_train : int
        The first ``n_train`` trials train.
    calibration : None, int or sequence of str
        The calibration trials, as above (default none).
    extra : sequence of Trial
        The subject's trials of other tasks, named ``"<protocol folder>/<name>"``
        (case-insensitive); never tested (default none).

    Returns
    -------
    train, calibration, test : list of Trial

    Raises
    ------
    ValueError
        When an int ``calibration`` is negative or leaves no test trial, a name is given
        twice, names a training trial or no trial, or no trial is left to test.
    """
    trials = list(trials)
    train = trials[:n_train]
    rest = trials[n_train:]
    if calibration is None or (isinstance(calibration, int) and calibration == 0):
        cal = []
    elif isinstance(calibration, int):
        if calibration < 0 or calibration >= len(rest):
            most = max(len(rest) - 1, 0)
            raise ValueError(f"--calibration-trials {calibration} leaves "
                             f"{max(len(rest) - calibration, 0)} test trial(s): the subject "
                             f"has {len(rest)} trial(s) after {n_train} training one(s), and "
                             "at least one must be left to test; the largest valid value is "
                             f"{most}" + (" (none: lower --train-trials to calibrate)"
                                          if most == 0 else ""))
        cal = rest[:calibration]
    else:

        dup = sorted({n for n in calibration if list(calibration).count(n) > 1})
        if dup:
            raise ValueError(f"--calibration-trials: {dup} named more than once; each "
                             "calibration trial counts once")
        by_name = {t.name: t for t in rest}
        by_id = {f"{protocol_folder(t.task)}/{t.name}": t for t in extra}
        cal = []
        for name in calibration:
            if name in by_name:
                cal.append(by_name[name])
            elif name.upper() in {k.upper() for k in by_id}:
                cal.append(next(v for k, v in by_id.items() if k.upper() == name.upper()))
            elif name in {t.name for t in train}:
                raise ValueError(f"--calibration-trials: {name} is a training trial; "
                                 "calibration trials must be held out")
            else:
                raise ValueError(f"--calibration-trials: no trial {name!r}; valid: "
                                 f"{sorted(by_name) + sorted(by_id)}")
    test = [t for t in rest if not any(t is c for c in cal)]
    if not test:
        raise ValueError("the calibration trials leave no trial to test")
    return train, cal, test


@dataclass(frozen=True)
class TrainOptions:
    """How a subject is trained and where its run folder goes (all but the data, the
    subject and the threshold rule).

    Attributes
    ----------
    model : str
        Model family (``configs/models/MODEL.yaml``).
    n_train : int
        The first ``n_train`` trials train; the others calibrate or test.
    protocol : str
        Protocol folder of the trials (``MJ`` -> ``random_tracking`` outside the public
        layout).
    seed : int
        Random seed.
    threads : int or None
        torch intra-op threads of the training (None keeps torch's setting).
    out : str or Path
        Root of run directories.
    progress : bool
        Show training progress.
    envelope : str
        Features: ``causal`` (what runs online) or ``zero-phase``.
    R : str, float or None
        Eq. (LB)'s loss bound rule or value (None: the model config's).
    fmt, mapping :
        Passed to :func:`emgdz.data.load`.
    model_overrides : dict or None
        Fields of the model's :class:`~emgdz.models.config.ModelConfig`.
    """

    model: str = "4hnn"
    n_train: int = 3
    protocol: str = "MJ"
    seed: int = 0
    threads: int | None = 1
    out: str | Path = "runs"
    progress: bool = False
    envelope: str = "causal"
    R: str | float | None = None
    fmt: str = "auto"
    mapping: str | Path | None = None
    model_overrides: dict | None = None


def train_run(data, subject: str, *, model: str = "4hnn", n_train: int = 3,
              protocol: str = "MJ", seed: int = 0, threads: int | None = 1,
              out="runs", progress: bool = False, envelope: str = "causal",
              R: str | float | None = None, threshold: str = "paper",
              level: float | None = None, beta: float | None = None,
              calibration_trials=None, fmt: str = "auto", mapping=None,
              model_overrides: dict | None = None) -> tuple[Path, dict]:
    """Train ``model`` on the first ``n_train`` trials of ``subject``; evaluate on the rest;
    write a run directory. Returns (run path, metrics summary).

    The keyword form of :func:`train_subject`: ``threshold``/``level``/``beta``/
    ``calibration_trials`` make its :class:`~emgdz.bound.ThresholdSpec` (validated there,
    with the CLI's messages), the others its :class:`TrainOptions`.

    ``envelope`` picks the features (causal by default: what the real-time pipeline
    computes); ``R`` the rule for Eq. (LB)'s loss bound (default: the model config's).
    ``threshold``/``level``/``beta`` choose the dead-zone rule
    (:data:`emgdz.bound.THRESHOLDS`; the paper's by default); rules that calibrate use
    ``calibration_trials`` (see :func:`split_trials`; default
    :data:`DEFAULT_CALIBRATION_TRIALS` for them, fewer with a warning when the subject has
    too few trials to leave one to test, none otherwise), which are then not tested. The
    rule changes nothing but T_dz. ``fmt`` and ``mapping`` are passed to
    :func:`emgdz.data.load`; outside the public layout the trials of the task ``protocol``
    names (``MJ`` -> ``random_tracking``) are used. ``threads`` is the torch intra-op thread
    count of the training (default 1, measured faster than torch's default for these small
    models; None keeps torch's setting); ``model_overrides`` are fields of the model's
    :class:`~emgdz.models.config.ModelConfig`.

    Parameters
    ----------
    data : str or Path
        Dataset folder or file.
    subject : str
        Subject id.
    model, n_train, protocol, seed, threads, out, progress, envelope, R :
        The fields of :class:`TrainOptions` (same defaults), as described above.
    fmt, mapping, model_overrides :
        The fields of :class:`TrainOptions` (same defaults), as described above.
    threshold : str
        A key of :data:`emgdz.bound.THRESHOLDS` (default ``"paper"``, T_dz = 2 L_B*).
    level : float, optional
        The promised level ``1 − alpha`` in (0, 1); ``None`` is the paper's P_B* = 0.8895.
    beta : float, optional
        Trial-level miss probability in (0, 1) of the trial-pac rules (``None``:
        :data:`~emgdz.bound.thresholds.DEFAULT_BETA`); refused for the other rules.
    calibration_trials : None, int or sequence of str
        The calibration trials (:func:`split_trials`).

    Returns
    -------
    (Path, dict)
        The run folder and the metrics summary (``metrics.json``).

    Raises
    ------
    ValueError
        On an invalid threshold rule, level, beta or split, or an output root that would
        overwrite the data (one line, the CLI's messages).
    """
    spec = ThresholdSpec(threshold, level, beta, calibration_trials, cli=True)
    options = TrainOptions(model=model, n_train=n_train, protocol=protocol, seed=seed,
                           threads=threads, out=out, progress=progress, envelope=envelope,
                           R=R, fmt=fmt, mapping=mapping, model_overrides=model_overrides)
    return train_subject(data, subject, spec, options)


def train_subject(data, subject: str, spec: ThresholdSpec,
                  options: TrainOptions = TrainOptions()) -> tuple[Path, dict]:
    """Train on the first ``options.n_train`` trials of ``subject``, set the dead-zone
    threshold ``spec`` gives (calibrated on its held-out trials), evaluate on the rest and
    write a run directory.

    Parameters
    ----------
    data : str or Path
        Dataset folder or file.
    subject : str
        Subject id.
    spec : ThresholdSpec
        The dead-zone rule, its level and beta, and the calibration trials asked for (see
        :func:`split_trials`; :attr:`~emgdz.bound.ThresholdSpec.calibration_request`).
    options : TrainOptions
        The model, the split, the features and the output root.

    Returns
    -------
    (Path, dict)
        The run folder and the metrics summary (``metrics.json``).
    """

    _check_seed(options.seed)
    check_output(options.out, expect="dir", inputs=[data, options.mapping])
    train, cal, test, norm = _subject_split(data, subject, spec, options)
    _check_same_fs(train)
    shift = _shift_trials(data, subject, spec, options, train, cal + test)
    over = dict(options.model_overrides or {})
    if options.R is not None:
        over["R"] = options.R
    for t in train:                  # before the run folder exists: nothing half-written
        t.envelopes(options.envelope)
    cfg = model_config(options.model, **over)
    config = {"envelope": options.envelope, "data": str(data), "format": options.fmt,
              "mapping": None if options.mapping is None else str(options.mapping),
              "subject": subject, "protocol": options.protocol,
              "train_trials": [t.name for t in train],
              "calibration_trials": [_tid(t) for t in cal],
              "test_trials": [t.name for t in test], "seed": options.seed,
              "threads": options.threads, "model": cfg, "threshold": spec.to_config()}
    run = RunDir.create(options.out, "train", config=config, seed=options.seed,
                        command="train", subject=subject, model=cfg.family)
    with run:                       # an error marks the folder failed (RunDir.fail)
        summary = _train_into(run, subject, cfg, (train, cal, test), spec, options,
                              shift=shift, norm=norm)
        log.info("run written to %s", run.path)
        run.finish()                                # the done marker, last
    return run.path, summary


#: The seeds every generator the training seeds accepts (numpy's legacy one: < 2**32).
SEED_MAX = 2**32 - 1


def _check_seed(seed) -> None:
    """One-line ``ValueError`` naming ``--seed`` unless ``0 <= seed <= SEED_MAX``."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or not (
            0 <= seed <= SEED_MAX):
        raise ValueError(f"--seed ({seed}) must be an integer in [0, {SEED_MAX}]")


def _check_same_fs(trials: list) -> None:
    """The training trials share one sampling rate (what :func:`train_model` requires),
    checked before the run folder exists."""
    fs = trials[0].fs if trials else None
    for tr in trials:
        if abs(tr.fs - fs) > 1e-9:
            raise ValueError(f"trial {tr.name} has fs {tr.fs} Hz, expected {fs} Hz")


def _subject_split(data, subject: str, spec: ThresholdSpec, options: TrainOptions
                   ) -> tuple[list, list, list, dict | None]:
    """(train, calibration, test) trials of ``subject``, the calibration ones able to
    certify ``spec``'s level (one-line ``ValueError`` otherwise), and the subject's MVC
    normalisation (:func:`_normalisation`)."""
    # causal envelopes come from emgCausal.csv or from emgRaw.csv + the MVC recordings
    need_raw = options.envelope == "causal"
    n_train = options.n_train
    trials, subj = _subject_trials(data, subject, options.protocol, options.fmt,
                                   options.mapping, need_raw)
    if len(trials) <= n_train:
        raise ValueError(f"subject {subject} has {len(trials)} trial(s); --train-trials "
                         f"{n_train} leaves none to test (need at least {n_train + 1})")
    calibration = _fitted_default(spec, len(trials) - n_train, subject, n_train)
    extra = []
    if calibration is not None and not isinstance(calibration, int):
        protos = sorted({n.split("/")[0].upper() for n in calibration if "/" in n})
        if protos:
            extra = load_quesada(data, subjects=[subject], protocol=protos, raw=need_raw,
                                 mvc=need_raw).subject(subject).trials
    train, cal, test = split_trials(trials, n_train, calibration, extra=extra)
    if spec.rule.needs_calibration:
        per = float(np.mean([t.tau.shape[0] for t in cal])) if cal else None
        spec.check_certifiable(len(cal), samples_per_trial=per)
    return train, cal, test, _normalisation(subj, train)


def _normalisation(subj, train: list) -> dict | None:
    """The MVC per muscle (mV) the subject's envelopes are divided by: the peak of the
    offline envelope over its MVC recordings (:func:`emgdz.emg.mvc_from_recordings`, the
    default chain), with the raw rate; None without MVC recordings (or with recordings at
    several rates, or lacking a muscle). Recorded in ``model.json`` (``info``) and in the
    ONNX metadata, so that a deployed model knows what to divide raw envelopes by."""
    recs = list(getattr(subj, "mvc", None) or [])
    muscles = list(train[0].muscles)
    if not recs or len({r.fs for r in recs}) != 1 or any(
            m not in r.muscles for r in recs for m in muscles):
        return None
    cols = [[r.muscles.index(m) for m in muscles] for r in recs]
    mvc = mvc_from_recordings([r.emg_raw[:, c] for r, c in zip(recs, cols, strict=True)],
                              recs[0].fs, channels=muscles)
    fs_raw = {t.fs_raw for t in train if t.fs_raw is not None}
    return {"mvc": [float(v) for v in mvc], "unit": RAW_EMG_UNIT, "muscles": muscles,
            "fs_raw": float(fs_raw.pop()) if len(fs_raw) == 1 else float(recs[0].fs),
            "recordings": [r.name for r in recs],
            "source": "peak of the zero-phase envelope over the subject's MVC recordings "
                      "(emgdz.emg.mvc_from_recordings)"}


def _fitted_default(spec: ThresholdSpec, n_rest: int, subject: str, n_train: int):
    """The calibration trials asked for; the default count (not one the user set) shrunk
    to leave one trial to test when the subject has too few (a 6-trial subject under a
    rule that calibrates: 2 instead of :data:`DEFAULT_CALIBRATION_TRIALS`), with a warning.
    Whether that many can certify the level is checked afterwards, as for any count."""
    calibration = spec.calibration_request
    if (spec.calibration_trials is None and isinstance(calibration, int)
            and calibration >= n_rest):
        fitted = max(n_rest - 1, 0)
        log.warning("subject %s has %d trial(s) after its %d training one(s): calibrating "
                    "on %d instead of the default %d, which would leave none to test "
                    "(--calibration-trials sets the count)", subject, n_rest, n_train,
                    fitted, calibration)
        return fitted
    return calibration


def _shift_trials(data, subject: str, spec: ThresholdSpec, options: TrainOptions,
                  train: list, others: list) -> list:
    """The trials ``spec.shift_trials`` names (``T7`` among the subject's non-training
    trials, ``LTT/T0`` from another protocol folder): the unlabelled recording of the new
    task of the shift-aware rule (their torque is never read). One-line ``ValueError`` for
    a training trial or an unknown name."""
    names = spec.shift_trials or ()
    if not names:
        return []
    need_raw = options.envelope == "causal"
    protos = sorted({n.split("/")[0].upper() for n in names if "/" in n})
    extra = (load_quesada(data, subjects=[subject], protocol=protos, raw=need_raw,
                          mvc=need_raw).subject(subject).trials if protos else [])
    pool = {t.name.upper(): t for t in others}
    pool.update({f"{protocol_folder(t.task)}/{t.name}".upper(): t for t in extra})
    out = []
    for name in names:
        if name in {t.name for t in train}:
            raise ValueError(f"--shift-trials: {name} is a training trial; the shift "
                             "recording must come from the new task")
        if name.upper() not in pool:
            raise ValueError(f"--shift-trials: no trial {name!r}; valid: {sorted(pool)}")
        out.append(pool[name.upper()])
    return out


def _train_into(run: RunDir, subject: str, cfg, split: tuple[list, list, list],
                spec: ThresholdSpec, options: TrainOptions, shift: list | None = None,
                norm: dict | None = None) -> dict:
    """Train ``cfg`` on the training trials, set ``spec``'s threshold (``shift``: the
    unlabelled recording of the shift-aware rule), test, and write the model,
    ``metrics.json``, the L_B traces and their figure into ``run``; returns the metrics
    summary."""
    # lazy: torch, tqdm (importing this module does not load it)
    from emgdz.models import train_model

    train, cal, test = split
    tm = train_model(train, model=cfg, random_state=options.seed, n_threads=options.threads,
                     progress=options.progress, envelope=options.envelope)
    if not spec.is_default:
        tm.set_threshold(spec, calibration_trials=cal, shift_trials=shift or [])
    if norm is not None:
        tm.info["normalisation"] = norm
    tm.save(run.path)
    log.info("trained %s on %s in %.1f s (%d epochs): L_B* = %s N·m", cfg.family,
             ",".join(t.name for t in train), tm.info["train_seconds"],
             tm.info["epochs"], [round(float(v), 3) for v in tm.l_b_star])
    rows, _ = joint_rows(tm, test, split="test")
    for row, b in zip(rows, tm.bounds, strict=True):
        assert b.diagnostics is not None  # internal: train_model computes them
        row.update(diagnostic_fields(b.diagnostics, prefix="train_diag_"))
    summary = {"subject": subject, "model": cfg.family, "joints": rows,
               "envelope": options.envelope, "delay": tm.info["delay"],
               "train_seconds": tm.info["train_seconds"], "epochs": tm.info["epochs"],
               "best_epoch": tm.info["best_epoch"],
               "threshold": tm.threshold_info.to_dict()}
    run.write_json("metrics.json", summary)
    for j, b in zip(tm.joints, tm.bounds, strict=True):
        assert b.trace is not None  # internal: train_model keeps each head's trace
        atomic_write_text(run.file(f"lb_trace_{j}.csv"), b.trace.to_frame()
                          .to_csv(index=False))
    fig = plot_lb_trace(tm)
    run.save_figure(fig, "lb_trace")
    import matplotlib.pyplot as plt  # lazy: matplotlib only once a figure is drawn

    plt.close(fig)
    return summary


def _subject_trials(data, subject: str, protocol: str, fmt: str, mapping,
                    raw: bool = False) -> tuple[list, object]:
    """The trials of ``subject`` for ``protocol`` and the subject; ``raw`` reads raw EMG
    and the MVC recordings of the public layout (the source of causal envelopes without
    emgCausal.csv)."""

    if fmt == "quesada" or (fmt == "auto" and mapping is None
                            and detect_format(data) == "quesada"):
        subj = load_quesada(data, subjects=[subject], protocol=protocol, raw=raw,
                            mvc=raw).subject(subject)
        return subj.trials, subj
    subj = load(data, format=fmt, mapping=mapping, subjects=[subject]).subject(subject)
    task = PROTOCOL_TASKS.get(protocol, protocol.lower())
    trials = subj.select(tasks=task)
    if not trials:
        raise ValueError(f"subject {subject} has no trials of task {task!r} (--protocol "
                         f"{protocol}); its tasks: {subj.tasks}")
    return trials, subj


def predict_run(run, data, out, *, subject: str | None = None, protocol: str = "MJ",
                fmt: str = "auto", mapping=None) -> int:
    """Apply the model of a train run to trials; write τ̂_h, τ_r (dead-zone) and τ_h.

    ``fmt`` and ``mapping`` are passed to :func:`emgdz.data.load` (every trial of the
    subject is used outside the public layout). The run must be complete (its ``done``
    marker); ``out`` must be a file outside the dataset and not one of the run's files.
    Returns the number of rows written.

    Parameters
    ----------
    run : str or Path
        The train run's folder (:func:`train_run`).
    data : str or Path
        Dataset folder or file.
    out : str or Path
        The CSV written: per sample ``subject``, ``task``, ``trial``, ``split`` (the
        trial's part in the run, :data:`PREDICT_SPLITS`), ``time`` (s) and per joint
        ``tau_hat_<joint>``, ``tau_r_<joint>`` and ``tau_<joint>`` (N·m). The first samples
        of a trial, before a full EMG window, have empty (NaN) ``tau_hat`` and ``tau_r``
        (``docs/outputs.md``).
    subject : str, optional
        Subject id (default: the one the run records).
    protocol : str
        Protocol folder(s) of the public layout, comma-separated, or ``"all"`` (default
        ``"MJ"``).
    fmt : str
        The data format (default ``"auto"``).
    mapping : str or Path, optional
        The column mapping of a generic format.

    Returns
    -------
    int
        The number of rows written.

    Raises
    ------
    emgdz.data.EMGFileError
        When the run has no ``model.json`` or no ``done`` marker.
    ValueError
        When ``out`` is a folder or would overwrite the data or a run file, or no subject is
        given or recorded.
    """

    # lazy: torch, tqdm (importing this module does not load it)
    from emgdz.models import TrainedModel

    run = Path(run)
    if run.is_dir() and not (run / "model.json").is_file():
        raise EMGFileError(run, "model.json is missing (not a train run, or one that was "
                           "interrupted before the model was saved)")
    require_complete(run)
    check_output(out, expect="file", inputs=[data, mapping, *sorted(run.iterdir())])
    model = TrainedModel.load(run)
    cfg = json.loads((run / "model.json").read_text())
    subject = subject or cfg.get("info", {}).get("subject")
    if not subject:
        raise ValueError("--subject is required: the run does not record its subject")

    need_raw = model.envelope == "causal"
    if fmt == "quesada" or (fmt == "auto" and mapping is None
                            and detect_format(data) == "quesada"):
        protos = protocol if protocol == "all" else [p for p in protocol.split(",") if p]
        ds = load_quesada(data, subjects=[subject], muscles=model.muscles, protocol=protos,
                          raw=need_raw, mvc=need_raw)
    else:
        ds = load(data, format=fmt, mapping=mapping, subjects=[subject])
    dz = DeadZone(model.t_dz)
    split = _run_split(run)
    # samples before a full EMG window (make_inputs' history): no estimate, NaN
    need = int(model.delay) + (int(model.window) - 1 if model.config.sequence else 0)
    frames = []
    for tr in ds.subject(subject).trials:
        pred, _ = model.predict(tr, pad=True)
        tau_r = dz(pred)
        pred[:need] = np.nan
        tau_r[:need] = np.nan
        cols = {"subject": tr.subject, "task": tr.task, "trial": tr.name,
                "split": split(tr), "time": tr.time}
        for j, name in enumerate(model.joints):
            cols[f"tau_hat_{name}"] = pred[:, j]
            cols[f"tau_r_{name}"] = tau_r[:, j]
            cols[f"tau_{name}"] = tr.tau[:, j]
        frames.append(pd.DataFrame(cols))
    df = pd.concat(frames, ignore_index=True)
    atomic_write_text(out, df.to_csv(index=False, float_format="%.6g"))
    return int(len(df))


def _run_split(run: Path):
    """``split(trial)``: the part a trial played in the train run (its ``config.yaml``):
    ``train``, ``calibration``, ``test``, or ``other`` (not in the run: another task or
    trial, never seen in training or calibration)."""
    cfg = yaml.safe_load((run / "config.yaml").read_text()) or {}
    folders = {p.strip().upper() for p in str(cfg.get("protocol", "MJ")).split(",")}
    train = set(cfg.get("train_trials") or ())
    test = set(cfg.get("test_trials") or ())
    cal = {c.upper() for c in cfg.get("calibration_trials") or ()}

    def split(trial) -> str:
        if _tid(trial).upper() in cal:
            return "calibration"
        ours = "ALL" in folders or protocol_folder(trial.task).upper() in folders
        if ours and trial.name in train:
            return "train"
        if ours and trial.name in test:
            return "test"
        return "other"

    return split


def _tid(t) -> str:
    # lazy: torch, tqdm (importing this module does not load it)
    from emgdz.models.train import _trial_id

    return _trial_id(t)


__all__ = ["DEFAULT_CALIBRATION_TRIALS", "PREDICT_SPLITS", "TrainOptions", "predict_run",
           "split_trials", "train_run", "train_subject"]
