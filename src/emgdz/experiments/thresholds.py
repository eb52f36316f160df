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

Task shift (:data:`SHIFTS`, its own table): per subject and model, one more model per shift,
trained and calibrated on one side of the load (the test tasks without it, or with it) and
tested on the other side, beside the seen task; each rule and DA (T_dz = 0) on all test
samples and on the *excessive* ones (τ̂_h·(τ̂_h − τ_h) > 0, where DA is never matched). A
shift under which DA already keeps a rule's promise does not test that promise
(:func:`shift_summary`). The study's default cohort (:data:`COHORT_TASKS`) has the
trials this needs; a dataset without them gets the seen task only.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pandas as pd

from emgdz.bound import P_B_STAR, THRESHOLDS, choose_threshold
from emgdz.experiments.sweep import Job, Shared, run_jobs
from emgdz.sim.tasks import TEST_TASKS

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
#: The test tasks without and with a load (:mod:`emgdz.sim.tasks`: ``ltt`` is ``ptt``'s star
#: holding 1.5 kg throughout, ``pp`` moves 1.5 kg between the two points ``rr`` reaches),
#: paired so that the two sides differ by the load only (same paths, durations and
#: transparent mode).
NO_LOAD_TASKS = ("ptt", "rr")
LOAD_TASKS = ("ltt", "pp")
#: Task shifts, ``name: (training and calibration tasks, test tasks)``. ``load-added`` is
#: the unseen-task case where the errors lean to under-estimation (which counts as M_a);
#: ``load-removed`` turns it into over-estimation, which a dead-zone must absorb.
SHIFTS = {"load-added": (NO_LOAD_TASKS, LOAD_TASKS),
          "load-removed": (LOAD_TASKS, NO_LOAD_TASKS)}
#: The shift table's reference rule: DA, the estimate passed on (T_dz = 0).
DA_RULE = "da"
#: Trials of each test task in the study's own default cohort: each shift needs
#: 3 training + :data:`N_CALIBRATION` calibration trials of its training tasks (2 tasks x 4
#: trials = 8, the 8th unused), the same count and length on both sides.
TRIALS_PER_TASK = 4
#: The test tasks of the study's own default cohort: :data:`emgdz.sim.tasks.TEST_TASKS`
#: :data:`TRIALS_PER_TASK` times over. Its first four entries are experiment 1's cohort's,
#: so its random-tracking trials and first test-task trials are experiment 1's, bit for
#: bit (each trial's seed depends on its position only).
COHORT_TASKS = tuple(TEST_TASKS) * TRIALS_PER_TASK


def _case_metrics(t: float, preds: list, taus: list, j: int, level: float) -> dict:
    from emgdz.control import DeadZone
    from emgdz.metrics import assistance_events, pci

    dz = DeadZone(t)
    matched, zero, contrib, fracs = 0, 0, 0.0, []
    n = 0
    for p, y in zip(preds, taus, strict=True):
        r = dz(p[:, j])
        m = assistance_events(r, y[:, j]) == 0
        matched += int(m.sum())
        zero += int((r == 0).sum())
        contrib += float(pci(r, y[:, j]).sum())
        fracs.append(float(m.mean()))
        n += r.size
    p_ma = matched / n
    fr = np.asarray(fracs)
    return {"t_dz": float(t), "p_ma": p_ma, "covered": bool(p_ma >= level),
            "pci": contrib / n, "frac_zero": zero / n, "n_test": n, "n_trials": fr.size,
            "trials_below": int((fr < level).sum()), "min_trial_p_ma": float(fr.min())}


def thresholds_data(jobs, context: dict):
    """The subject the given threshold jobs (one subject) read, read once, read-only (what
    each reads alone: every protocol it uses, raw EMG and MVC recordings)."""
    from emgdz.experiments.guarantee import _one_subject, read_only, read_subject

    return read_only(read_subject(context["data"], _one_subject(jobs), raw=True))


def thresholds_job(job: Job, context: dict, shared=None) -> dict:
    """One (subject, model, seed): train once, then every rule x level on the same tests;
    then the task-shift splits of :data:`SHIFTS` (one more model each, see
    :func:`shift_rows`).

    ``shared``: the subject as :func:`thresholds_data` read it (None: read it here).

    Parameters
    ----------
    job : Job
        The subject, the model family and the seed.
    context : dict
        ``data`` (the dataset folder), and optionally ``n_train`` (default 3),
        ``n_calibration`` (default :data:`N_CALIBRATION`), ``threads`` (torch threads,
        default 1), ``rules`` (default every rule of :data:`emgdz.bound.THRESHOLDS`),
        ``levels`` (default :data:`LEVELS`; P_B* is the paper's rule level),
        ``model_overrides`` (per family, fields of its ``ModelConfig``) and ``shifts``
        (default :data:`SHIFTS`; ``{}``: none).
    shared : Subject, optional
        See above.

    Returns
    -------
    dict
        ``rows`` (one per rule, level, split and joint: ``subject``, ``model``, ``seed``,
        ``rule``, ``level``, ``beta``, ``split`` (``test`` or a task), ``joint``,
        ``l_b_star``, the threshold's ``detail_*``, and ``t_dz`` (N·m), ``p_ma``,
        ``covered``, ``pci`` (N·m), ``frac_zero``, ``n_test``, ``n_trials``,
        ``trials_below``, ``min_trial_p_ma``), ``shift_rows`` (:func:`shift_rows`, seen
        task and each shift the subject has the trials for), ``train_seconds`` and
        ``shift_train_seconds`` (per shift).

    Raises
    ------
    ValueError
        When ``shared`` is another subject's, or the subject has too few random-tracking
        trials for training, calibration and a test.
    """
    import torch

    from emgdz.experiments.guarantee import read_subject

    torch.set_num_threads(int(context.get("threads", 1)))
    n_train = int(context.get("n_train", 3))
    n_cal = int(context.get("n_calibration", N_CALIBRATION))
    subj = shared if shared is not None else read_subject(Path(context["data"]), job.subject,
                                                          raw=True)
    if subj.id != job.subject:
        raise ValueError(f"job {job.key} was given subject {subj.id}'s data")
    mj = subj.select(tasks="random_tracking")
    if len(mj) <= n_train + n_cal:
        raise ValueError(f"subject {job.subject} has {len(mj)} random-tracking trials; the "
                         f"threshold study needs more than {n_train} training + {n_cal} "
                         "calibration trials")
    model = _train(job, context, mj[:n_train])
    cal = mj[n_train:n_train + n_cal]
    ths = _thresholds(context, model, cal, [t.name for t in cal])
    splits = {"test": mj[n_train + n_cal:]}
    for task in [t for t in subj.tasks if t != "random_tracking"]:
        # the first trial of each test task, the one experiment 1's cohort has; repeats
        # (the study's own cohort, COHORT_TASKS) feed the task-shift splits only
        splits[task] = subj.select(tasks=task)[:1]
    data = {split: _predict(model, trials) for split, trials in splits.items()}
    key = {"subject": job.subject, "model": job.model, "seed": job.seed}
    rows = []
    for (rule, _), th in ths.items():
        for split, (preds, taus) in data.items():
            for j, joint in enumerate(model.joints):
                rows.append({**key, "rule": rule, "level": th.level, "beta": th.beta,
                             "split": split, "joint": joint,
                             "l_b_star": model.bounds[j].l_b_star,
                             **{f"detail_{k}": v for k, v in th.details[j].items()},
                             **_case_metrics(th.t_dz[j], preds, taus, j, th.level)})
    seen = shift_rows({**key, "shift": "seen", "train_tasks": "random_tracking",
                       "test_tasks": "random_tracking",
                       "n_train_samples": sum(len(t.tau) for t in mj[:n_train])},
                      model, ths, *data["test"])
    shifted, seconds = _shift_job(job, context, subj, n_train + n_cal)
    return {"rows": rows, "shift_rows": seen + shifted,
            "train_seconds": model.info["train_seconds"], "shift_train_seconds": seconds}


def _shift_job(job: Job, context: dict, subj, n_fit: int) -> tuple[list[dict], dict]:
    """The task-shift part of :func:`thresholds_job`: per shift the subject has the trials
    for (:func:`_shift_trials`), a model trained and calibrated on its training tasks and
    tested on its test tasks. Returns the :func:`shift_rows` of every shift and the
    training time per shift (s)."""
    key = {"subject": job.subject, "model": job.model, "seed": job.seed}
    rows: list[dict] = []
    seconds = {}
    for shift, (train_tr, cal_tr, test_tr) in _shift_trials(subj, context, n_fit).items():
        m = _train(job, context, train_tr)
        ths = _thresholds(context, m, cal_tr, [f"{t.task}/{t.name}" for t in cal_tr])
        tasks = context.get("shifts", SHIFTS)[shift]
        rows += shift_rows({**key, "shift": shift, "train_tasks": ",".join(tasks[0]),
                            "test_tasks": ",".join(tasks[1]),
                            "n_train_samples": sum(len(t.tau) for t in train_tr)},
                           m, ths, *_predict(m, test_tr))
        seconds[shift] = m.info["train_seconds"]
    return rows, seconds


def _train(job: Job, context: dict, trials: list):
    """The job's model family trained on ``trials`` (the job's seed and overrides)."""
    from emgdz.models import model_config, train_model

    overrides = context.get("model_overrides", {}).get(job.model, {})
    return train_model(trials, model=model_config(job.model, **overrides),
                       random_state=job.seed)


def _predict(model, trials: list) -> tuple[list, list]:
    """Per trial, the estimate τ̂_h and the measured τ_h it is compared with (both of shape
    (n_samples, n_joints), N·m; the model's warm-up samples dropped)."""
    pairs = [model.predict(tr, pad=False) for tr in trials]
    return ([p for p, _ in pairs],
            [tr.tau[f:] for tr, (_, f) in zip(trials, pairs, strict=True)])


def _thresholds(context: dict, model, cal: list, names: list[str]) -> dict:
    """``{(rule, level): Threshold}`` for every rule and level of ``context``, calibrated on
    the trials ``cal`` (recorded under ``names``)."""
    cal_pairs = [model.predict(tr, pad=False) for tr in cal]
    cal_hat = [p for p, _ in cal_pairs]
    cal_err = [tr.tau[f:] - p for tr, (p, f) in zip(cal, cal_pairs, strict=True)]
    out = {}
    for rule in context.get("rules", list(THRESHOLDS)):
        for level in context.get("levels", LEVELS):
            lvl = None if level == P_B_STAR else float(level)
            out[(rule, level)] = choose_threshold(
                rule, lvl, model.bounds, calibration_errors=cal_err,
                calibration_tau_hat=cal_hat, calibration_names=names)
    return out


def _interleave(groups: list[list]) -> list:
    """The items of ``groups`` taken in turn (a0, b0, a1, b1, ...), so that any prefix
    holds every group as evenly as it can."""
    out = []
    for k in range(max((len(g) for g in groups), default=0)):
        out += [g[k] for g in groups if k < len(g)]
    return out


def _shift_trials(subj, context: dict, n_fit: int) -> dict:
    """Per shift of ``context["shifts"]`` (default :data:`SHIFTS`) whose training tasks
    have at least ``n_fit`` trials and whose test tasks have one: (training, calibration,
    test) trials. Training and calibration take the training tasks' trials in turn
    (:func:`_interleave`): the first ``n_train``, then the next ``n_calibration``; the test
    is every trial of the test tasks. A shift the subject lacks the trials for is left out
    (logged)."""
    n_train = int(context.get("n_train", 3))
    out = {}
    for shift, (train_tasks, test_tasks) in context.get("shifts", SHIFTS).items():
        side = _interleave([subj.select(tasks=t) for t in train_tasks])
        test = _interleave([subj.select(tasks=t) for t in test_tasks])
        if len(side) < n_fit or not test:
            log.info("threshold study, subject %s: no %s split (%d trial(s) of %s, %d of "
                     "%s; it needs %d and 1)", subj.id, shift, len(side),
                     ",".join(train_tasks), len(test), ",".join(test_tasks), n_fit)
            continue
        out[shift] = (side[:n_train], side[n_train:n_fit], test)
    return out


def excessive_mask(tau_hat: np.ndarray, tau_h: np.ndarray) -> np.ndarray:
    """The samples where the error's sign makes the assistance excessive:
    τ̂_h·(τ̂_h − τ_h) > 0 (|τ̂_h| over-estimates |τ_h| with the same sign, or has the
    other sign). These are exactly the samples where DA (T_dz = 0) is not matched: only
    the dead-zone can make them M_a.

    Parameters
    ----------
    tau_hat, tau_h : ndarray of shape (n_samples,) or (n_samples, n_joints)
        The estimate and the measured human torque (N·m).

    Returns
    -------
    ndarray of bool, of the inputs' shape
    """
    return tau_hat * (tau_hat - tau_h) > 0


def shift_rows(key: dict, model, ths: dict, preds: list, taus: list) -> list[dict]:
    """The shift table's rows of one model on one test set: every threshold of ``ths`` and
    DA (rule :data:`DA_RULE`, T_dz = 0) at each level, on all samples and on the excessive
    ones (:func:`excessive_mask`, per joint), per joint.

    Parameters
    ----------
    key : dict
        Columns every row starts with (``subject``, ``model``, ``seed``, ``shift``,
        ``train_tasks``, ``test_tasks``, ``n_train_samples``: the model's training
        samples).
    model : object
        With ``joints`` and ``bounds`` (per joint, ``l_b_star``).
    ths : dict
        ``{(rule, level): Threshold}`` (``t_dz`` per joint, ``level``, ``beta``).
    preds, taus : list of ndarray of shape (n_j, n_joints)
        Per test trial, τ̂_h and τ_h (N·m).

    Returns
    -------
    list of dict
        ``key``, ``rule``, ``level``, ``beta``, ``samples`` (``all`` or ``excessive``),
        ``joint``, ``l_b_star`` and the columns of the threshold study's case metrics
        (``t_dz``, ``p_ma``, ``covered``, ``pci``, ``frac_zero``, ``n_test``,
        ``n_trials``, ``trials_below``, ``min_trial_p_ma``, and whatever else they carry).
        A trial without excessive samples is left out of that subset; a joint without any,
        of its rows.
    """
    sets = {"all": [(preds, taus)] * len(model.joints)}
    sets["excessive"] = []
    for j in range(len(model.joints)):
        masks = [excessive_mask(p[:, j], y[:, j]) for p, y in zip(preds, taus, strict=True)]
        sets["excessive"].append(([p[m] for p, m in zip(preds, masks, strict=True) if m.any()],
                                  [y[m] for y, m in zip(taus, masks, strict=True) if m.any()]))
    da = {(DA_RULE, lv): (np.zeros(len(model.joints)), lv_th.level, None)
          for (_, lv), lv_th in ths.items()}
    cases = {k: (th.t_dz, th.level, th.beta) for k, th in ths.items()} | da
    rows = []
    for (rule, _), (t_dz, level, beta) in cases.items():
        for samples, per_joint in sets.items():
            for j, joint in enumerate(model.joints):
                p, y = per_joint[j]
                if not p:
                    continue
                rows.append({**key, "rule": rule, "level": level, "beta": beta,
                             "samples": samples, "joint": joint,
                             "l_b_star": model.bounds[j].l_b_star,
                             **_case_metrics(t_dz[j], p, y, j, level)})
    return rows


def run_thresholds(data: str | Path, out: str | Path, *, models, subjects=None, seed: int = 0,
                   executor: str = "process", n_jobs: int = 2, address: str | None = None,
                   progress: bool = False, model_overrides: dict | None = None
                   ) -> pd.DataFrame:
    """Run the threshold study as a resumable sweep; return one row per case, rule and
    level (:func:`thresholds_results`' ``rows``).

    Parameters
    ----------
    data, out, models, subjects, seed, executor, n_jobs, address, progress,
    model_overrides :
        As for :func:`thresholds_results`.

    Returns
    -------
    pandas.DataFrame
        The ``rows`` of every :func:`thresholds_job`.
    """
    results = thresholds_results(data, out, models=models, subjects=subjects, seed=seed,
                                 executor=executor, n_jobs=n_jobs, address=address,
                                 progress=progress, model_overrides=model_overrides)
    return pd.DataFrame([r for res in results for r in res["rows"]])


def thresholds_results(data: str | Path, out: str | Path, *, models, subjects=None,
                       seed: int = 0, executor: str = "process", n_jobs: int = 2,
                       address: str | None = None, progress: bool = False,
                       model_overrides: dict | None = None) -> list[dict]:
    """Run the threshold study as a resumable sweep; return every job's result.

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
    list of dict
        Per (subject, model), the result of :func:`thresholds_job` (``rows``,
        ``shift_rows``, ...).
    """
    from emgdz.data.quesada import _subject_dirs

    data = Path(data)
    sids = subjects or [p.name for p in _subject_dirs(data)]
    jobs = [Job("thresholds", s, m, seed) for s in sids for m in models]
    ctx = {"data": str(data), "n_train": 3, "n_calibration": N_CALIBRATION, "threads": 1,
           "rules": list(THRESHOLDS), "levels": list(LEVELS),
           "model_overrides": model_overrides or {},
           "shifts": {k: [list(a), list(b)] for k, (a, b) in SHIFTS.items()}}
    from emgdz.experiments.guarantee import by_subject, guarantee_inputs

    # keyed on the subject's files, like experiment 1: data edited in place is recomputed
    return run_jobs(thresholds_job, jobs, study_root(out, ctx), context=ctx,
                    executor=executor, n_jobs=n_jobs, address=address, progress=progress,
                    inputs=guarantee_inputs, location_keys=("data",),
                    shared=Shared(by_subject, thresholds_data))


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
    test trials whose matched fraction is below the level.

    Parameters
    ----------
    df : pandas.DataFrame
        The rows of :func:`run_thresholds`.

    Returns
    -------
    pandas.DataFrame
        ``group``, ``rule``, ``level``, ``cases``, ``failures``, ``mean_p_ma``,
        ``min_p_ma``, ``q10_p_ma``, ``mean_pci`` (N·m), ``mean_t_dz`` (N·m),
        ``frac_zero``, ``trials``, ``trials_below``, ``beta``, ``failure_rate`` and
        ``frac_trials_below``.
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
    return out


#: Columns of the shift rows that identify a case or are summarised explicitly; any other
#: numeric column (what :func:`_case_metrics` adds, e.g. the assistance metrics) is
#: averaged over cases by :func:`shift_summary` under its own name.
_SHIFT_KEYS = ("subject", "model", "seed", "shift", "train_tasks", "test_tasks",
               "n_train_samples", "rule", "level", "beta", "samples", "joint", "l_b_star",
               "t_dz", "p_ma", "covered", "pci", "frac_zero", "n_test", "n_trials",
               "trials_below", "min_trial_p_ma")


def promise_kept(rule: str, level: float, beta: float | None, failures: int,
                 mean_p_ma: float, frac_trials_below: float) -> bool:
    """Whether a rule's own promise at ``level`` holds on a group of cases: trial-level
    rules (``uses_beta``), at most a fraction beta of test trials below the level;
    conformal rules (a marginal promise), mean P(M_a) >= level; the Gaussian rules and DA
    (a promise for every case), no case below the level. The same verdict as
    :func:`emgdz.report.thresholds.kept_promise`, from plain numbers.

    Parameters
    ----------
    rule : str
        A rule of :data:`emgdz.bound.THRESHOLDS`, or :data:`DA_RULE`.
    level : float
        The promised level.
    beta : float or None
        The trial-level miss probability (trial-level rules).
    failures : int
        Cases whose P(M_a) is below ``level``.
    mean_p_ma : float
        Mean P(M_a) over the cases.
    frac_trials_below : float
        Fraction of test trials whose matched fraction is below ``level``.

    Returns
    -------
    bool
    """
    entry = THRESHOLDS.get(rule)
    if entry is not None and entry.uses_beta and beta is not None and beta == beta:
        return bool(frac_trials_below <= beta)
    if entry is not None and entry.needs_calibration:
        return bool(mean_p_ma >= level)
    return bool(failures == 0)


def shift_summary(rows: pd.DataFrame) -> pd.DataFrame:
    """Per shift, sample subset, rule (and DA) and level: the promise kept, P(M_a), PCI,
    T_dz, and whether the shift tests the promise at all.

    Parameters
    ----------
    rows : pandas.DataFrame
        The rows of :func:`shift_rows` (every job's).

    Returns
    -------
    pandas.DataFrame
        ``shift``, ``samples``, ``rule``, ``level``, ``beta``, ``train_tasks``,
        ``test_tasks``, ``cases``, ``failures`` (cases below the level), ``trials``,
        ``trials_below``, ``mean_p_ma``, ``min_p_ma``, ``mean_pci`` (N·m), ``mean_t_dz``
        (N·m), ``frac_zero``, ``n_test`` (samples), ``train_samples`` (mean per model,
        when the rows have ``n_train_samples``), ``frac_trials_kept`` (promise kept per
        trial: the fraction of test trials whose own matched fraction meets the level),
        ``frac_cases_kept`` (cases with P(M_a) >= level), ``kept`` (the rule's own promise,
        :func:`promise_kept`), ``da_kept`` (DA's numbers of the same shift, subset and
        level judged by this rule's promise) and ``does_not_test`` (= ``da_kept``: DA,
        without any dead-zone, already keeps the promise, so keeping it says nothing of
        the rule); then the mean of every other numeric column of ``rows`` (the
        assistance metrics, when the case metrics carry them); then per joint the mean of
        ``frac_zero`` and of those columns, named ``<column>_<joint>``.
    """
    extra = [c for c in rows.columns if c not in _SHIFT_KEYS
             and pd.api.types.is_numeric_dtype(rows[c])]
    g = rows.groupby(["shift", "samples", "rule", "level"], sort=False)
    out = g.agg(beta=("beta", "first"), train_tasks=("train_tasks", "first"),
                test_tasks=("test_tasks", "first"), cases=("p_ma", "size"),
                failures=("covered", lambda s: int((~s.astype(bool)).sum())),
                trials=("n_trials", "sum"), trials_below=("trials_below", "sum"),
                mean_p_ma=("p_ma", "mean"), min_p_ma=("p_ma", "min"),
                mean_pci=("pci", "mean"), mean_t_dz=("t_dz", "mean"),
                frac_zero=("frac_zero", "mean"), n_test=("n_test", "sum"),
                **({"train_samples": ("n_train_samples", "mean")}
                   if "n_train_samples" in rows else {}),
                **{c: (c, "mean") for c in extra}).reset_index()
    out["frac_trials_kept"] = 1.0 - out.trials_below / out.trials
    out["frac_cases_kept"] = 1.0 - out.failures / out.cases
    out["kept"] = [promise_kept(r.rule, r.level, r.beta, r.failures, r.mean_p_ma,
                                1.0 - r.frac_trials_kept) for r in out.itertuples()]
    da = out[out.rule == DA_RULE].set_index(["shift", "samples", "level"])
    da_kept = []
    for r in out.itertuples():
        k = (r.shift, r.samples, r.level)
        d = da.loc[k] if k in da.index else None
        da_kept.append(d is not None and promise_kept(
            r.rule, r.level, r.beta, d.failures, d.mean_p_ma, 1.0 - d.frac_trials_kept))
    out["da_kept"] = da_kept
    out["does_not_test"] = out.da_kept
    first = [c for c in out.columns if c not in extra]
    return _per_joint(out[first + extra], rows, ["frac_zero", *extra])


def _per_joint(out: pd.DataFrame, rows: pd.DataFrame, cols: list[str]) -> pd.DataFrame:
    """``out`` with ``<col>_<joint>``: the mean of each of ``cols`` over the cases of each
    joint (e.g. ``frac_zero_elbow``; NaN where a joint has no case)."""
    keys = ["shift", "samples", "rule", "level"]
    for joint, d in rows.groupby("joint", sort=False):
        m = d.groupby(keys, sort=False)[cols].mean()
        m.columns = [f"{c}_{joint}" for c in cols]
        out = out.merge(m, left_on=keys, right_index=True, how="left")
    return out


def closed_loop_summary(df: pd.DataFrame) -> pd.DataFrame:
    """Averages over subjects and tasks per closed-loop condition (TR, DZA, DZC).

    Parameters
    ----------
    df : pandas.DataFrame
        Experiment 2's rows of the closed-loop comparison (``condition``, ``isj``,
        ``ldlj``, ``activation``, ``p_ma_<joint>``, ``pci_<joint>``).

    Returns
    -------
    pandas.DataFrame
        One row per condition of :data:`CLOSED_LOOP_CONDITIONS` present: the means, the
        minimum P(M_a) per joint and ``n`` (rows).
    """
    m = df.groupby("condition").agg(
        isj=("isj", "mean"), ldlj=("ldlj", "mean"), activation=("activation", "mean"),
        p_ma_shoulder=("p_ma_shoulder", "mean"), p_ma_elbow=("p_ma_elbow", "mean"),
        min_p_ma_shoulder=("p_ma_shoulder", "min"), min_p_ma_elbow=("p_ma_elbow", "min"),
        pci_shoulder=("pci_shoulder", "mean"), pci_elbow=("pci_elbow", "mean"),
        n=("isj", "size"))
    return m.reindex([c for c in CLOSED_LOOP_CONDITIONS if c in m.index]).reset_index()


#: The shift summary's columns kept in ``metrics.json`` (level 0.89, all samples).
_SHIFT_AT = ("shift", "rule", "cases", "kept", "frac_trials_kept", "frac_cases_kept",
             "mean_p_ma", "mean_pci", "mean_t_dz", "frac_zero", "does_not_test")


def _shift_tables(run, results: list[dict], res: dict) -> None:
    """Write the task-shift tables of the study's job ``results`` into ``run``
    (``tables/thresholds_shift_rows``, ``tables/thresholds_shift_summary``) and set
    ``res["thresholds_shift_rows"]``, ``res["thresholds_shift_summary"]`` and
    ``res["thresholds_shift_at_p_b_star"]`` (records at level 0.89 on all samples: the
    columns of ``_SHIFT_AT`` and the extra ones :func:`shift_summary` carries)."""
    rows = pd.DataFrame([r for r_ in results for r in r_.get("shift_rows", [])])
    if not len(rows):
        return
    summary = shift_summary(rows)
    res["thresholds_shift_rows"] = rows
    res["thresholds_shift_summary"] = summary
    extra = [c for c in summary.columns if c not in _SHIFT_AT and c in rows.columns
             and c not in _SHIFT_KEYS]
    at = summary[(summary.level == P_B_STAR) & (summary.samples == "all")]
    res["thresholds_shift_at_p_b_star"] = at[list(_SHIFT_AT) + extra].to_dict("records")
    run.write_table(rows, "tables/thresholds_shift_rows")
    run.write_table(summary, "tables/thresholds_shift_summary")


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
        ``thresholds_at_p_b_star`` are set, with the task-shift splits
        ``thresholds_shift_rows``, ``thresholds_shift_summary`` and
        ``thresholds_shift_at_p_b_star`` (:func:`_shift_tables`), and with a closed loop
        ``thresholds_closed_loop``, ``thresholds_closed_loop_rows`` and
        ``thresholds_closed_loop_t_dz``.
    progress : bool
        Show progress bars.
    """
    from emgdz.data.quesada import _subject_dirs
    from emgdz.plots.thresholds import coverage_vs_level, pci_vs_level

    sids = [p.name for p in _subject_dirs(data)][: cfg.subjects]
    results = thresholds_results(data, run.path, models=list(cfg.models), subjects=sids,
                                 seed=cfg.seed, executor=cfg.executor, n_jobs=cfg.jobs,
                                 address=cfg.address, progress=progress)
    df = pd.DataFrame([r for r_ in results for r in r_["rows"]])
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
    _shift_tables(run, results, res)
    if cfg.assist_subjects and cfg.assist_tasks:
        from emgdz.experiments.assistance import run_assistance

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


__all__ = ["CLOSED_LOOP_RULE", "COHORT_TASKS", "DA_RULE", "LEVELS", "LOAD_TASKS",
           "N_CALIBRATION", "NO_LOAD_TASKS", "RULES", "SHIFTS", "closed_loop_summary",
           "excessive_mask", "promise_kept", "run_thresholds", "run_thresholds_experiment",
           "shift_rows", "shift_summary", "summarise", "thresholds_job",
           "thresholds_results"]
