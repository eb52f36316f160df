"""Beyond the paper: dead-zone threshold rules compared at equal promised level.

Per subject and model: train on the first 3 random-tracking trials (as experiment 1), hold
out the next :data:`N_CALIBRATION` random-tracking trials for the rules that calibrate, and
test every rule of :data:`emgdz.bound.THRESHOLDS` at every level of :data:`LEVELS` on the
same test sets: the remaining random-tracking trials ("seen" task) and each test task
recorded in transparent mode ("unseen", calibrated on random tracking only). The model,
its heads and L_B* are the same for every rule; only T_dz changes.

A *case* is (subject, model, joint, split). Per case and rule: the empirical P(M_a), its
shortfall below the promised level (a coverage failure), the fraction of test trials whose
own matched fraction is below the level (what the trial-level rule bounds by beta), T_dz,
the mean PCI and the fraction of samples with τ_r = 0.

The rules that promise something else are judged on their own promise (the rule's
``promise_kind``): the risk-control rules, run at each epsilon of :data:`EPSILONS` (their
``level`` column is the unused P_B*), on the mean wrong torque (``covered``: mean wrong
torque <= epsilon; ``trials_below``: trials whose mean wrong torque exceeds it); the
selective rule on the precision of assistance P(M_a | τ_r != 0). A rule that cannot certify
its promise with the calibration trials (e.g. ``risk-control-trials`` with 4 trials) gives
no assistance, as its theorem says (T_dz = inf, ``detail_uncertified``). The
weighted-conformal rule is calibrated once per split, its unlabelled recording being that
split's EMG without its torque.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pandas as pd

from emgdz.bound import P_B_STAR, THRESHOLDS, choose_threshold
from emgdz.bound.risk import UncertifiableError, wrong_torque
from emgdz.bound.thresholds import Threshold
from emgdz.experiments.sweep import Job, Shared, run_jobs

log = logging.getLogger("emgdz")

#: Promised levels compared; the paper's P_B* = 0.8895 stands for "0.89" (T_dz = 2 L_B*).
LEVELS = (0.80, P_B_STAR, 0.95, 0.99)
#: Rules compared: every rule of :data:`emgdz.bound.THRESHOLDS`, in its order (the studies
#: read the registry when they run; this is its list at import).
RULES = tuple(THRESHOLDS)
#: Held-out calibration trials (after the 3 training ones); trial-pac at beta = 0.2 needs 4.
N_CALIBRATION = 4
#: Closed loop (experiment 2 machinery): the paper's DZA against DZC, the dead-zone with
#: this rule, chosen on theory before any closed-loop run with it: trial-pac-matched is the
#: distribution-free rule whose premise (exchangeable trials) survives dependent samples,
#: with the exact score for M_a (T* <= |e|).
CLOSED_LOOP_RULE = {"rule": "trial-pac-matched", "level": None, "beta": 0.2,
                    "n_calibration": N_CALIBRATION}
CLOSED_LOOP_CONDITIONS = ("tr", "dza", "dzc")
#: Bounds on the expected wrong torque (N·m) the risk-control rules are run at.
EPSILONS = (0.5,)


def _case_metrics(t: float, preds: list, taus: list, j: int, level: float,
                  promise: tuple[str, float | None] = ("matched", None)) -> dict:
    """One case's metrics at T_dz ``t`` (``inf``: no assistance); ``promise`` = (the rule's
    ``promise_kind``, its epsilon) decides ``covered`` and ``trials_below``."""
    from emgdz.control import DeadZone
    from emgdz.metrics import assistance_events, pci

    dz = DeadZone(t if np.isfinite(t) else np.finfo(float).max)
    matched, zero, contrib, wrong, fracs, kept = 0, 0, 0.0, 0.0, [], []
    n, assisted, right = 0, 0, 0
    kind, eps = promise
    lim = np.inf if eps is None else float(eps)          # only the wrong-torque promise
    for p, y in zip(preds, taus, strict=True):
        r = dz(p[:, j])
        m = assistance_events(r, y[:, j]) == 0
        a = r != 0
        w = float(wrong_torque(p[:, j], y[:, j], t).sum()) if np.isfinite(t) else 0.0
        matched += int(m.sum())
        zero += int((~a).sum())
        contrib += float(pci(r, y[:, j]).sum())
        wrong += w
        assisted, right = assisted + int(a.sum()), right + int((m & a).sum())
        fracs.append(float(m.mean()))
        prec = float((m & a).sum() / a.sum()) if a.any() else 1.0
        kept.append(w / r.size <= lim if kind == "wrong_torque" else
                    prec >= level if kind == "precision" else fracs[-1] >= level)
        n += r.size
    p_ma = matched / n
    precision = right / assisted if assisted else 1.0
    covered = (wrong / n <= lim if kind == "wrong_torque" else
               precision >= level if kind == "precision" else p_ma >= level)
    fr = np.asarray(fracs)
    return {"t_dz": float(t), "p_ma": p_ma, "covered": bool(covered),
            "pci": contrib / n, "frac_zero": zero / n, "n_test": n, "n_trials": fr.size,
            "trials_below": int(len(kept) - sum(kept)), "min_trial_p_ma": float(fr.min()),
            "wrong_torque": wrong / n, "epsilon": np.nan if eps is None else float(eps)}


def _choose(rule: str, level: float | None, epsilon: float | None, model, cal: tuple,
            shift: np.ndarray | None) -> Threshold:
    """The rule's threshold on the calibration trials ``cal`` = (errors, estimates, names,
    features); a rule that cannot certify its promise gives no assistance (T_dz = inf)."""
    err, hat, names, feats = cal
    try:
        return choose_threshold(rule, level, model.bounds, calibration_errors=err,
                                calibration_tau_hat=hat, calibration_names=names,
                                epsilon=epsilon, calibration_features=feats,
                                shift_features=shift)
    except UncertifiableError as exc:
        log.info("threshold study: %s gives no assistance here (%s)", rule, exc)
        r = THRESHOLDS[rule]
        k = len(model.bounds)
        return Threshold(rule=rule, level=P_B_STAR if level is None else level,
                         t_dz=[float("inf")] * k, beta=0.2 if r.uses_beta else None,
                         promise=r.promise, epsilon=epsilon,
                         details=[{"uncertified": str(exc)}] * k)


def _settings(rule: str, context: dict) -> list[tuple[float | None, float | None]]:
    """(level, epsilon) pairs a rule runs at: the levels, or for the risk-control rules the
    epsilons (their level unused)."""
    if THRESHOLDS[rule].uses_epsilon:
        return [(None, float(e)) for e in context.get("epsilons", EPSILONS)]
    return [(None if lv == P_B_STAR else float(lv), None)
            for lv in context.get("levels", LEVELS)]


def thresholds_data(jobs, context: dict):
    """The subject the given threshold jobs (one subject) read, read once, read-only (what
    each reads alone: every protocol it uses, raw EMG and MVC recordings)."""
    from emgdz.experiments.guarantee import _one_subject, read_only, read_subject

    return read_only(read_subject(context["data"], _one_subject(jobs), raw=True))


def thresholds_job(job: Job, context: dict, shared=None) -> dict:
    """One (subject, model, seed): train once, then every rule x level on the same tests.

    ``shared``: the subject as :func:`thresholds_data` read it (None: read it here)."""
    import torch

    from emgdz.experiments.guarantee import read_subject
    from emgdz.models import model_config, train_model

    torch.set_num_threads(int(context.get("threads", 1)))
    root = Path(context["data"])
    n_train = int(context.get("n_train", 3))
    n_cal = int(context.get("n_calibration", N_CALIBRATION))
    subj = shared if shared is not None else read_subject(root, job.subject, raw=True)
    if subj.id != job.subject:
        raise ValueError(f"job {job.key} was given subject {subj.id}'s data")
    mj = subj.select(tasks="random_tracking")
    if len(mj) <= n_train + n_cal:
        raise ValueError(f"subject {job.subject} has {len(mj)} random-tracking trials; the "
                         f"threshold study needs more than {n_train} training + {n_cal} "
                         "calibration trials")
    overrides = context.get("model_overrides", {}).get(job.model, {})
    model = train_model(mj[:n_train], model=model_config(job.model, **overrides),
                        random_state=job.seed)
    cal = mj[n_train:n_train + n_cal]
    cal_pairs = [model.predict(tr, pad=False) for tr in cal]
    cal_data = ([tr.tau[f:] - p for tr, (p, f) in zip(cal, cal_pairs, strict=True)],
                [p for p, _ in cal_pairs], [t.name for t in cal],
                [model.shift_features(tr)[f:] for tr, (_, f) in zip(cal, cal_pairs,
                                                                   strict=True)])
    splits = {"test": mj[n_train + n_cal:]}
    for task in [t for t in subj.tasks if t != "random_tracking"]:
        splits[task] = subj.select(tasks=task)
    data, shift = {}, {}
    for split, trials in splits.items():
        pairs = [model.predict(tr, pad=False) for tr in trials]
        data[split] = ([p for p, _ in pairs], [tr.tau[f:] for tr, (_, f) in
                                               zip(trials, pairs, strict=True)])
        shift[split] = np.vstack([model.shift_features(tr) for tr in trials])  # no torque
    rows = []
    for rule in context.get("rules", list(THRESHOLDS)):
        r = THRESHOLDS[rule]
        for lvl, eps in _settings(rule, context):
            th = None if r.needs_shift else _choose(rule, lvl, eps, model, cal_data, None)
            for split, (preds, taus) in data.items():
                ths = th or _choose(rule, lvl, eps, model, cal_data, shift[split])
                for j, joint in enumerate(model.joints):
                    rows.append({"subject": job.subject, "model": job.model, "seed": job.seed,
                                 "rule": rule, "level": ths.level, "beta": ths.beta,
                                 "split": split, "joint": joint,
                                 "l_b_star": model.bounds[j].l_b_star,
                                 **{f"detail_{k}": v for k, v in ths.details[j].items()},
                                 **_case_metrics(ths.t_dz[j], preds, taus, j, ths.level,
                                                 (r.promise_kind, ths.epsilon))})
    return {"rows": rows, "train_seconds": model.info["train_seconds"]}


def run_thresholds(data: str | Path, out: str | Path, *, models, subjects=None, seed: int = 0,
                   executor: str = "process", n_jobs: int = 2, address: str | None = None,
                   progress: bool = False, model_overrides: dict | None = None
                   ) -> pd.DataFrame:
    """Run the threshold study as a resumable sweep; return one row per case, rule and
    level."""
    from emgdz.data.quesada import _subject_dirs

    data = Path(data)
    sids = subjects or [p.name for p in _subject_dirs(data)]
    jobs = [Job("thresholds", s, m, seed) for s in sids for m in models]
    ctx = {"data": str(data), "n_train": 3, "n_calibration": N_CALIBRATION, "threads": 1,
           "rules": list(THRESHOLDS), "levels": list(LEVELS), "epsilons": list(EPSILONS),
           "model_overrides": model_overrides or {}}
    from emgdz.experiments.guarantee import by_subject, guarantee_inputs

    # keyed on the subject's files, like experiment 1: data edited in place is recomputed
    results = run_jobs(thresholds_job, jobs, study_root(out, ctx), context=ctx,
                       executor=executor, n_jobs=n_jobs, address=address, progress=progress,
                       inputs=guarantee_inputs, location_keys=("data",),
                       shared=Shared(by_subject, thresholds_data))
    df = pd.DataFrame([r for res in results for r in res["rows"]])
    # a rule that cannot certify gives T_dz = inf, which the job's JSON stores as "inf"
    return df.assign(t_dz=df.t_dz.astype(float)) if "t_dz" in df else df


def study_root(out: str | Path, ctx: dict) -> Path:
    """Sweep folder keyed by the study's settings (rules, levels, calibration), so a rerun
    after they change does not resume stale jobs."""
    import hashlib
    import json

    key = {k: v for k, v in ctx.items() if k not in ("threads",)}
    h = hashlib.sha256(json.dumps(key, sort_keys=True, default=str).encode()).hexdigest()
    return Path(out) / f"study-{h[:8]}"


def summarise(df: pd.DataFrame) -> pd.DataFrame:
    """Per group (seen = held-out random tracking, unseen = the test tasks), rule and level:
    cases, coverage failures, P(M_a), PCI, T_dz, fraction of τ_r = 0, and the fraction of
    test trials whose matched fraction is below the level."""
    d = df.assign(group=np.where(df.split == "test", "seen", "unseen"))
    g = d.groupby(["group", "rule", "level"], sort=False)
    out = g.agg(cases=("p_ma", "size"), failures=("covered", lambda s: int((~s).sum())),
                mean_p_ma=("p_ma", "mean"), min_p_ma=("p_ma", "min"),
                q10_p_ma=("p_ma", lambda s: float(np.quantile(s, 0.1))),
                mean_pci=("pci", "mean"), mean_t_dz=("t_dz", "mean"),
                frac_zero=("frac_zero", "mean"), trials=("n_trials", "sum"),
                trials_below=("trials_below", "sum"), beta=("beta", "first")).reset_index()
    out["failure_rate"] = out.failures / out.cases
    out["frac_trials_below"] = out.trials_below / out.trials
    return out


def closed_loop_summary(df: pd.DataFrame) -> pd.DataFrame:
    """Averages over subjects and tasks per closed-loop condition (TR, DZA, DZC)."""
    m = df.groupby("condition").agg(
        isj=("isj", "mean"), ldlj=("ldlj", "mean"), activation=("activation", "mean"),
        p_ma_shoulder=("p_ma_shoulder", "mean"), p_ma_elbow=("p_ma_elbow", "mean"),
        min_p_ma_shoulder=("p_ma_shoulder", "min"), min_p_ma_elbow=("p_ma_elbow", "min"),
        pci_shoulder=("pci_shoulder", "mean"), pci_elbow=("pci_elbow", "mean"),
        n=("isj", "size"))
    return m.reindex([c for c in CLOSED_LOOP_CONDITIONS if c in m.index]).reset_index()


def run_thresholds_experiment(run, data: Path, cfg, res: dict, progress: bool) -> None:
    """The ``emgdz evaluate thresholds`` driver: tables, figures, results for the report;
    then the closed-loop comparison DZA (paper) vs DZC (:data:`CLOSED_LOOP_RULE`) with the
    simulated human on ``cfg.assist_subjects`` subjects and ``cfg.assist_tasks``."""
    from emgdz.data.quesada import _subject_dirs
    from emgdz.plots.thresholds import coverage_vs_level, pci_vs_level

    sids = [p.name for p in _subject_dirs(data)][: cfg.subjects]
    df = run_thresholds(data, run.path, models=list(cfg.models), subjects=sids, seed=cfg.seed,
                        executor=cfg.executor, n_jobs=cfg.jobs, address=cfg.address,
                        progress=progress)
    summary = summarise(df)
    res["thresholds_rows"] = df
    res["thresholds_summary"] = summary
    at = summary[summary.level == P_B_STAR]
    res["thresholds_at_p_b_star"] = at[["group", "rule", "cases", "failures", "mean_p_ma",
                                        "mean_pci", "mean_t_dz", "frac_zero",
                                        "frac_trials_below"]].to_dict("records")
    run.write_table(df, "tables/thresholds_rows")
    run.write_table(summary, "tables/thresholds_summary")
    for name, fn in (("thresholds_coverage", coverage_vs_level),
                     ("thresholds_pci", pci_vs_level)):
        run.figure(name, fn, summary)           # not redrawn when summary is unchanged
    if cfg.assist_subjects and cfg.assist_tasks:
        from emgdz.experiments.assistance import run_assistance

        root = study_root(run.path, {"closed_loop": CLOSED_LOOP_RULE,
                                     "conditions": CLOSED_LOOP_CONDITIONS})
        cl, th = run_assistance(root, n_subjects=cfg.assist_subjects, seed=cfg.seed,
                                cohort_seed=cfg.seed, duration=cfg.duration,
                                tasks=cfg.assist_tasks, conditions=CLOSED_LOOP_CONDITIONS,
                                executor=cfg.executor, n_jobs=cfg.jobs, address=cfg.address,
                                progress=progress, threshold=CLOSED_LOOP_RULE)
        flat = cl.drop(columns=["emg_mean", "emg_max", "tau_h_abs_mean"])
        res["thresholds_closed_loop"] = closed_loop_summary(flat)
        res["thresholds_closed_loop_rows"] = flat
        res["thresholds_closed_loop_t_dz"] = th
        run.write_table(flat, "tables/thresholds_closed_loop_rows")
        run.write_table(res["thresholds_closed_loop"], "tables/thresholds_closed_loop")


__all__ = ["CLOSED_LOOP_RULE", "EPSILONS", "LEVELS", "N_CALIBRATION", "RULES",
           "closed_loop_summary", "run_thresholds", "run_thresholds_experiment", "summarise",
           "thresholds_job"]
