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
the mean PCI and the fraction of samples with τ_r = 0; and the assistance given: the
assisted fraction, the precision of assistance P(M_a | τ_r ≠ 0) over samples and over
trials, the wrong torque (N·m), and whether the case is vacuous (assisted fraction below
:data:`emgdz.metrics.VACUOUS_BELOW`).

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

import hashlib
import json
import logging
from pathlib import Path

import numpy as np
import pandas as pd

from emgdz.bound import P_B_STAR, THRESHOLDS, choose_threshold
from emgdz.bound.risk import UncertifiableError, wrong_torque
from emgdz.bound.thresholds import Threshold
from emgdz.control import DeadZone
from emgdz.data.quesada import _subject_dirs
from emgdz.experiments.assistance import run_assistance
from emgdz.experiments.guarantee import (
    _one_subject,
    by_subject,
    guarantee_inputs,
    read_only,
    read_subject,
)
from emgdz.experiments.sweep import Job, Shared, run_jobs
from emgdz.metrics import assistance_events, assistance_summary, clopper_pearson, pci
from emgdz.plots.thresholds import coverage_vs_level, pci_vs_level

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
    """One case's metrics with the dead-zone at ``t`` (N·m; ``inf``: no assistance) on joint
    ``j``.

    Parameters
    ----------
    t : float
        T_dz (N·m).
    preds, taus : list of ndarray, shape (n_i, n_joints)
        τ̂_h and τ_h per test trial (N·m).
    j : int
        The joint's column.
    level : float
        The rule's promised level.
    promise : (str, float or None)
        The rule's ``promise_kind`` and its epsilon: they decide ``covered`` and
        ``trials_below`` (matched fraction >= level, precision >= level, or mean wrong
        torque <= epsilon).

    Returns
    -------
    dict
        ``p_ma``, ``covered``, ``pci``, ``frac_zero``, the per-trial counts
        (``trials_below``, ``min_trial_p_ma``), ``epsilon`` and the assistance given
        (:func:`emgdz.metrics.assistance_summary`: ``assisted_frac``, ``precision``,
        ``wrong_torque``, ``vacuous``, ``precision_trials``, ``precise_trials``,
        ``precise_trials_ci_lo`` / ``_hi``, ``precision_trial_min`` / ``_median``).
    """
    dz = DeadZone(t if np.isfinite(t) else np.finfo(float).max)
    matched, zero, contrib, wrong, fracs, kept = 0, 0, 0.0, 0.0, [], []
    n, assisted, right = 0, 0, 0
    kind, eps = promise
    lim = np.inf if eps is None else float(eps)          # only the wrong-torque promise
    rs, ys = [], []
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
        rs.append(r)
        ys.append(y[:, j])
    p_ma = matched / n
    precision = right / assisted if assisted else 1.0
    covered = (wrong / n <= lim if kind == "wrong_torque" else
               precision >= level if kind == "precision" else p_ma >= level)
    fr = np.asarray(fracs)
    given = assistance_summary(np.concatenate(rs), np.concatenate(ys), level=level,
                               segments=[r.size for r in rs])
    return {"t_dz": float(t), "p_ma": p_ma, "covered": bool(covered),
            "pci": contrib / n, "frac_zero": zero / n, "n_test": n, "n_trials": fr.size,
            "trials_below": int(len(kept) - sum(kept)), "min_trial_p_ma": float(fr.min()),
            "epsilon": np.nan if eps is None else float(eps), **given}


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

    return read_only(read_subject(context["data"], _one_subject(jobs), raw=True))


def thresholds_job(job: Job, context: dict, shared=None) -> dict:
    """One (subject, model, seed): train once, then every rule x level on the same tests.

    ``shared``: the subject as :func:`thresholds_data` read it (None: read it here).

    Parameters
    ----------
    job : Job
        The subject, the model family and the seed.
    context : dict
        ``data`` (the dataset folder), and optionally ``n_train`` (default 3),
        ``n_calibration`` (default :data:`N_CALIBRATION`), ``threads`` (torch threads,
        default 1), ``rules`` (default every rule of :data:`emgdz.bound.THRESHOLDS`),
        ``levels`` (default :data:`LEVELS`; P_B* is the paper's rule level) and
        ``model_overrides`` (per family, fields of its ``ModelConfig``).
    shared : Subject, optional
        See above.

    Returns
    -------
    dict
        ``rows`` (one per rule, level, split and joint: ``subject``, ``model``, ``seed``,
        ``rule``, ``level``, ``beta``, ``split`` (``test`` or a task), ``joint``,
        ``l_b_star``, the threshold's ``detail_*``, and ``t_dz`` (N·m), ``p_ma``,
        ``covered``, ``pci`` (N·m), ``frac_zero``, ``n_test``, ``n_trials``,
        ``trials_below``, ``min_trial_p_ma``) and ``train_seconds``.

    Raises
    ------
    ValueError
        When ``shared`` is another subject's, or the subject has too few random-tracking
        trials for training, calibration and a test.
    """
    import torch  # lazy: torch, tqdm (importing this module does not load it)

    # lazy: torch, tqdm (importing this module does not load it)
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
    level.

    Parameters
    ----------
    data : path-like
        The dataset folder (public layout).
    out : path-like
        Where the sweep's folder goes (:func:`study_root`).
    models : sequence of str
        Model families.
    subjects : sequence of str, optional
        Subject ids (default: every subject folder of ``data``).
    seed : int
        Every job's seed (default 0).
    executor, n_jobs, address :
        As for :func:`~emgdz.experiments.sweep.run_jobs`.
    progress : bool
        Show a progress bar.
    model_overrides : dict, optional
        Per family, fields of its ``ModelConfig``.

    Returns
    -------
    pandas.DataFrame
        The ``rows`` of every :func:`thresholds_job`.
    """

    data = Path(data)
    sids = subjects or [p.name for p in _subject_dirs(data)]
    jobs = [Job("thresholds", s, m, seed) for s in sids for m in models]
    ctx = {"data": str(data), "n_train": 3, "n_calibration": N_CALIBRATION, "threads": 1,
           "rules": list(THRESHOLDS), "levels": list(LEVELS), "epsilons": list(EPSILONS),
           "model_overrides": model_overrides or {}}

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

    key = {k: v for k, v in ctx.items() if k not in ("threads",)}
    h = hashlib.sha256(json.dumps(key, sort_keys=True, default=str).encode()).hexdigest()
    return Path(out) / f"study-{h[:8]}"


def summarise(df: pd.DataFrame) -> pd.DataFrame:
    """Per group (seen = held-out random tracking, unseen = the test tasks), rule and level:
    cases, coverage failures, P(M_a), PCI, T_dz, fraction of τ_r = 0, the fraction of
    test trials whose matched fraction is below the level, and the assistance given
    (:func:`_assistance_summary`: vacuous cases, failures among the others, assisted
    fraction, precision of assistance with its interval over trials, wrong torque).

    Parameters
    ----------
    df : DataFrame
        The rows of :func:`run_thresholds`.

    Returns
    -------
    pandas.DataFrame
        ``group``, ``rule``, ``level``, ``cases``, ``failures``, ``mean_p_ma``,
        ``min_p_ma``, ``q10_p_ma``, ``mean_pci`` (N·m), ``mean_t_dz`` (N·m),
        ``frac_zero``, ``trials``, ``trials_below``, ``beta``, ``failure_rate``,
        ``frac_trials_below`` and the assistance given (:func:`_assistance_summary`).
    """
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
    if "vacuous" in d:                  # rows of an older run may lack them
        out = out.merge(_assistance_summary(d), on=["group", "rule", "level"], how="left")
    return out


def _assistance_summary(d: pd.DataFrame) -> pd.DataFrame:
    """The assistance given per group, rule and level (the columns :func:`summarise` adds).

    Parameters
    ----------
    d : DataFrame
        The rows of :func:`run_thresholds` with a ``group`` column.

    Returns
    -------
    DataFrame
        ``vacuous`` (cases with assisted fraction below
        :data:`emgdz.metrics.VACUOUS_BELOW`), ``cases_tested`` and ``failures_tested``
        (the others, and their coverage failures), ``mean_assisted_frac``,
        ``mean_precision`` (over the cases that assist at all), ``min_precision``,
        ``mean_wrong_torque`` (N·m) and, over trials, ``precision_trials``,
        ``precise_trials`` and the Clopper-Pearson interval of their fraction
        (``precise_trials_ci_lo`` / ``_hi``, 95 %).
    """
    d = d.assign(_tested=~d.vacuous.astype(bool))
    d = d.assign(_fail=d._tested & ~d.covered.astype(bool))
    g = d.groupby(["group", "rule", "level"], sort=False)
    out = g.agg(vacuous=("vacuous", "sum"), cases_tested=("_tested", "sum"),
                failures_tested=("_fail", "sum"),
                mean_assisted_frac=("assisted_frac", "mean"),
                mean_precision=("precision", "mean"), min_precision=("precision", "min"),
                mean_wrong_torque=("wrong_torque", "mean"),
                precision_trials=("precision_trials", "sum"),
                precise_trials=("precise_trials", "sum")).reset_index()
    ci = [clopper_pearson(k, n) if n else (np.nan, np.nan)
          for k, n in zip(out.precise_trials, out.precision_trials, strict=True)]
    out["precise_trials_ci_lo"] = [a for a, _ in ci]
    out["precise_trials_ci_hi"] = [b for _, b in ci]
    for c in ("vacuous", "cases_tested", "failures_tested"):
        out[c] = out[c].astype(int)
    return out


def closed_loop_summary(df: pd.DataFrame) -> pd.DataFrame:
    """Averages over subjects and tasks per closed-loop condition (TR, DZA, DZC), with the
    assistance given per joint (assisted fraction, precision, wrong torque) where the rows
    have it.

    Parameters
    ----------
    df : DataFrame
        Experiment 2's rows (flat: no per-muscle lists).

    Returns
    -------
    DataFrame
        One row per condition.
    """
    m = df.groupby("condition").agg(
        isj=("isj", "mean"), ldlj=("ldlj", "mean"), activation=("activation", "mean"),
        p_ma_shoulder=("p_ma_shoulder", "mean"), p_ma_elbow=("p_ma_elbow", "mean"),
        min_p_ma_shoulder=("p_ma_shoulder", "min"), min_p_ma_elbow=("p_ma_elbow", "min"),
        pci_shoulder=("pci_shoulder", "mean"), pci_elbow=("pci_elbow", "mean"),
        n=("isj", "size"),
        **{f"{k}_{j}": (f"{k}_{j}", "mean") for k in ("assisted_frac", "precision",
                                                        "wrong_torque")
           for j in ("shoulder", "elbow") if f"{k}_{j}" in df})
    return m.reindex([c for c in CLOSED_LOOP_CONDITIONS if c in m.index]).reset_index()


def run_thresholds_experiment(run, data: Path, cfg, res: dict, progress: bool) -> None:
    """The ``emgdz evaluate thresholds`` driver: tables, figures, results for the report;
    then the closed-loop comparison DZA (paper) vs DZC (:data:`CLOSED_LOOP_RULE`) with the
    simulated human on ``cfg.assist_subjects`` subjects and ``cfg.assist_tasks``.

    Parameters
    ----------
    run : RunDir
        The run (sweeps, tables and figures go in its folder).
    data : pathlib.Path
        The dataset folder.
    cfg : EvalConfig
        The resolved settings (subjects, models, seed, executor, assist subjects, tasks
        and duration).
    res : dict
        The run's results: ``thresholds_rows``, ``thresholds_summary`` and
        ``thresholds_at_p_b_star`` are set, and with a closed loop
        ``thresholds_closed_loop``, ``thresholds_closed_loop_rows`` and
        ``thresholds_closed_loop_t_dz``.
    progress : bool
        Show progress bars.
    """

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
                                        "frac_trials_below", "vacuous", "failures_tested",
                                        "mean_assisted_frac", "mean_precision",
                                        "mean_wrong_torque"]].to_dict("records")
    run.write_table(df, "tables/thresholds_rows")
    run.write_table(summary, "tables/thresholds_summary")
    for name, fn in (("thresholds_coverage", coverage_vs_level),
                     ("thresholds_pci", pci_vs_level)):
        run.figure(name, fn, summary)           # not redrawn when summary is unchanged
    if cfg.assist_subjects and cfg.assist_tasks:

        root = study_root(run.path, {"closed_loop": CLOSED_LOOP_RULE,
                                     "conditions": CLOSED_LOOP_CONDITIONS})
        pair = run_assistance(root, n_subjects=cfg.assist_subjects, seed=cfg.seed,
                              cohort_seed=cfg.seed, duration=cfg.duration,
                              tasks=cfg.assist_tasks, conditions=CLOSED_LOOP_CONDITIONS,
                              executor=cfg.executor, n_jobs=cfg.jobs, address=cfg.address,
                              progress=progress, threshold=CLOSED_LOOP_RULE)
        assert isinstance(pair, tuple)  # internal: without ``also``, one (df, t_dz) pair
        cl, th = pair
        flat = cl.drop(columns=["emg_mean", "emg_max", "tau_h_abs_mean"])
        res["thresholds_closed_loop"] = closed_loop_summary(flat)
        res["thresholds_closed_loop_rows"] = flat
        res["thresholds_closed_loop_t_dz"] = th
        run.write_table(flat, "tables/thresholds_closed_loop_rows")
        run.write_table(res["thresholds_closed_loop"], "tables/thresholds_closed_loop")


__all__ = ["CLOSED_LOOP_RULE", "EPSILONS", "LEVELS", "N_CALIBRATION", "RULES",
           "closed_loop_summary", "run_thresholds", "run_thresholds_experiment", "summarise",
           "thresholds_job"]
