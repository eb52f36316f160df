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

Task shift (:data:`SHIFTS`, its own table): per subject and model, one more model per shift,
trained and calibrated on one side of the load (the test tasks without it, or with it) and
tested on the other side, beside the seen task; each rule and DA (T_dz = 0) on all test
samples and on the *excessive* ones (τ̂_h·(τ̂_h − τ_h) > 0, where DA is never matched). A
shift under which DA already keeps a rule's promise does not test that promise
(:func:`shift_summary`; DA judged by that rule's promise). The rules are calibrated on
the shift's training side; weighted-conformal's unlabelled recording is the shift's test
EMG (without torque). The study's default cohort (:data:`COHORT_TASKS`) has the
trials this needs; a dataset without them gets the seen task only.
"""

from __future__ import annotations

import contextlib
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
from emgdz.experiments.sweep import Background, Job, Shared, after_submitted, run_jobs
from emgdz.metrics import assistance_events, assistance_summary, clopper_pearson, pci
from emgdz.plots.thresholds import coverage_vs_level, pci_vs_level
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
#: Bounds on the expected wrong torque (N·m) the risk-control rules are run at.
EPSILONS = (0.5,)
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
#: The families a reduced run (``--quick``) trains task-shift models for. Each shift
#: trains one more model per (subject, family) on 3 test-task trials (26 s each, against 15
#: s of random tracking); in ``emgdz evaluate thresholds --quick`` these trainings were 61 %
#: of the CPU time (py-spy, 4 subjects), the LSTM and CNN-LSTM ones 85 % of that. The seen
#: and unseen splits keep every family; the full run trains shift models for every family.
QUICK_SHIFT_MODELS = ("mvlr", "nlmap", "4hnn")
#: Trials of each test task in the study's own default cohort: each shift needs
#: 3 training + :data:`N_CALIBRATION` calibration trials of its training tasks (2 tasks x 4
#: trials = 8, the 8th unused), the same count and length on both sides.
TRIALS_PER_TASK = 4
#: The test tasks of the study's own default cohort: :data:`emgdz.sim.tasks.TEST_TASKS`
#: :data:`TRIALS_PER_TASK` times over. Its first four entries are experiment 1's cohort's,
#: so its random-tracking trials and first test-task trials are experiment 1's, bit for
#: bit (each trial's seed depends on its position only).
COHORT_TASKS = tuple(TEST_TASKS) * TRIALS_PER_TASK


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
        ``levels`` (default :data:`LEVELS`; P_B* is the paper's rule level), ``epsilons``
        (default :data:`EPSILONS`: the risk-control rules' bounds, N·m),
        ``model_overrides`` (per family, fields of its ``ModelConfig``), ``shifts``
        (default :data:`SHIFTS`; ``{}``: none) and ``shift_models`` (the families that get
        task-shift models; default every one).
    shared : Subject, optional
        See above.

    Returns
    -------
    dict
        ``rows`` (one per rule, level, split and joint: ``subject``, ``model``, ``seed``,
        ``rule``, ``level``, ``beta``, ``split`` (``test`` or a task), ``joint``,
        ``l_b_star``, the threshold's ``detail_*``, and ``t_dz`` (N·m), ``p_ma``,
        ``covered``, ``pci`` (N·m), ``frac_zero``, ``n_test``, ``n_trials``,
        ``trials_below``, ``min_trial_p_ma``, ``epsilon`` and the assistance given, each
        rule judged on its own promise: :func:`_case_metrics`), ``shift_rows``
        (:func:`shift_rows`, seen task and each shift the subject has the trials for),
        ``train_seconds`` and
        ``shift_train_seconds`` (per shift).

    Raises
    ------
    ValueError
        When ``shared`` is another subject's, or the subject has too few random-tracking
        trials for training, calibration and a test.
    """
    import torch  # lazy: torch, tqdm (importing this module does not load it)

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
    splits = {"test": mj[n_train + n_cal:]}
    for task in [t for t in subj.tasks if t != "random_tracking"]:
        # the first trial of each test task, the one experiment 1's cohort has; repeats
        # (the study's own cohort, COHORT_TASKS) feed the task-shift splits only
        splits[task] = subj.select(tasks=task)[:1]
    # weighted-conformal: calibrated per split, on that split's EMG without its torque
    ths = _thresholds(context, model, _calibration(model, cal, [t.name for t in cal]),
                      {split: _shift_features(model, trials) for split, trials in splits.items()})
    data = {split: _predict(model, trials) for split, trials in splits.items()}
    key = {"subject": job.subject, "model": job.model, "seed": job.seed}
    rows = []
    for (rule, _, _), per_split in ths.items():
        kind = THRESHOLDS[rule].promise_kind
        for split, (preds, taus) in data.items():
            th = per_split[split]
            for j, joint in enumerate(model.joints):
                rows.append({**key, "rule": rule, "level": th.level, "beta": th.beta,
                             "split": split, "joint": joint,
                             "l_b_star": model.bounds[j].l_b_star,
                             **{f"detail_{k}": v for k, v in th.details[j].items()},
                             **_case_metrics(th.t_dz[j], preds, taus, j, th.level,
                                             (kind, th.epsilon))})
    seen = shift_rows({**key, "shift": "seen", "train_tasks": "random_tracking",
                       "test_tasks": "random_tracking",
                       "n_train_samples": sum(len(t.tau) for t in mj[:n_train])},
                      model, {k: v["test"] for k, v in ths.items()}, *data["test"])
    shift_models = context.get("shift_models")
    shifted, seconds = (_shift_job(job, context, subj, n_train + n_cal)
                        if shift_models is None or job.model in shift_models else ([], {}))
    return {"rows": rows, "shift_rows": seen + shifted,
            "train_seconds": model.info["train_seconds"], "shift_train_seconds": seconds}


def _shift_job(job: Job, context: dict, subj, n_fit: int) -> tuple[list[dict], dict]:
    """The task-shift part of :func:`thresholds_job`: per shift the subject has the trials
    for (:func:`_shift_trials`), a model trained and calibrated on its training tasks and
    tested on its test tasks (weighted-conformal's unlabelled recording: the test tasks'
    EMG, without torque). Returns the :func:`shift_rows` of every shift and the training
    time per shift (s)."""
    key = {"subject": job.subject, "model": job.model, "seed": job.seed}
    rows: list[dict] = []
    seconds = {}
    for shift, (train_tr, cal_tr, test_tr) in _shift_trials(subj, context, n_fit).items():
        m = _train(job, context, train_tr)
        cal = _calibration(m, cal_tr, [f"{t.task}/{t.name}" for t in cal_tr])
        ths = _thresholds(context, m, cal, {shift: _shift_features(m, test_tr)})
        tasks = context.get("shifts", SHIFTS)[shift]
        rows += shift_rows({**key, "shift": shift, "train_tasks": ",".join(tasks[0]),
                            "test_tasks": ",".join(tasks[1]),
                            "n_train_samples": sum(len(t.tau) for t in train_tr)},
                           m, {k: v[shift] for k, v in ths.items()}, *_predict(m, test_tr))
        seconds[shift] = m.info["train_seconds"]
    return rows, seconds


def _train(job: Job, context: dict, trials: list):
    """The job's model family trained on ``trials`` (the job's seed and overrides)."""
    # lazy: torch, tqdm (importing this module does not load it)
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


def _calibration(model, cal: list, names: list[str]) -> tuple:
    """The calibration data of :func:`_choose`: per trial of ``cal`` (recorded under
    ``names``), the errors τ_h − τ̂_h and the estimates τ̂_h (N·m, shape (n_i, n_joints)),
    the names, and the model's shift features (:meth:`shift_features`, warm-up dropped)."""
    pairs = [model.predict(tr, pad=False) for tr in cal]
    return ([tr.tau[f:] - p for tr, (p, f) in zip(cal, pairs, strict=True)],
            [p for p, _ in pairs], list(names),
            [model.shift_features(tr)[f:] for tr, (_, f) in zip(cal, pairs, strict=True)])


def _shift_features(model, trials: list) -> np.ndarray:
    """The unlabelled recording of a test set for weighted-conformal: the model's shift
    features of ``trials``, stacked (no torque read)."""
    return np.vstack([model.shift_features(tr) for tr in trials])


def _thresholds(context: dict, model, cal_data: tuple, shift: dict[str, np.ndarray]
                ) -> dict[tuple, dict[str, Threshold]]:
    """``{(rule, level, epsilon): {split: Threshold}}`` for every rule of ``context`` and
    each of its settings (:func:`_settings`), calibrated on ``cal_data``
    (:func:`_calibration`). A rule that needs the new task's recording (``needs_shift``)
    is calibrated once per split of ``shift`` (``{split: features}``); the others once,
    the same for every split."""
    out = {}
    for rule in context.get("rules", list(THRESHOLDS)):
        r = THRESHOLDS[rule]
        for lvl, eps in _settings(rule, context):
            th = None if r.needs_shift else _choose(rule, lvl, eps, model, cal_data, None)
            out[(rule, lvl, eps)] = {
                split: th or _choose(rule, lvl, eps, model, cal_data, feats)
                for split, feats in shift.items()}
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
        ``{(rule, ...): Threshold}`` (the key's first item the rule, e.g. ``(rule, level,
        epsilon)``; ``t_dz`` per joint, ``level``, ``beta``, ``epsilon``). Each rule is
        judged on its own promise (its ``promise_kind`` and epsilon, :func:`_case_metrics`);
        DA on P(M_a) (:func:`shift_summary` judges it by each rule's promise).
    preds, taus : list of ndarray of shape (n_j, n_joints)
        Per test trial, τ̂_h and τ_h (N·m).

    Returns
    -------
    list of dict
        ``key``, ``rule``, ``level``, ``beta``, ``samples`` (``all`` or ``excessive``),
        ``joint``, ``l_b_star`` and the columns of the threshold study's case metrics
        (``t_dz``, ``p_ma``, ``covered``, ``pci``, ``frac_zero``, ``n_test``,
        ``n_trials``, ``trials_below``, ``min_trial_p_ma``, ``epsilon``, the assistance
        given: ``assisted_frac``, ``precision``, ``wrong_torque``, ...).
        A trial without excessive samples is left out of that subset; a joint without any,
        of its rows.
    """
    sets = {"all": [(preds, taus)] * len(model.joints)}
    sets["excessive"] = []
    for j in range(len(model.joints)):
        masks = [excessive_mask(p[:, j], y[:, j]) for p, y in zip(preds, taus, strict=True)]
        sets["excessive"].append(([p[m] for p, m in zip(preds, masks, strict=True) if m.any()],
                                  [y[m] for y, m in zip(taus, masks, strict=True) if m.any()]))
    da = {(DA_RULE, th.level): (np.zeros(len(model.joints)), th.level, None,
                                ("matched", None)) for th in ths.values()}
    cases = {k: (th.t_dz, th.level, th.beta, (THRESHOLDS[k[0]].promise_kind, th.epsilon))
             for k, th in ths.items()} | da
    rows = []
    for (rule, *_), (t_dz, level, beta, promise) in cases.items():
        for samples, per_joint in sets.items():
            for j, joint in enumerate(model.joints):
                p, y = per_joint[j]
                if not p:
                    continue
                rows.append({**key, "rule": rule, "level": level, "beta": beta,
                             "samples": samples, "joint": joint,
                             "l_b_star": model.bounds[j].l_b_star,
                             **_case_metrics(t_dz[j], p, y, j, level, promise)})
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
    return _frame(results, "rows")


def _frame(results: list[dict], key: str) -> pd.DataFrame:
    """The rows under ``key`` (``rows`` or ``shift_rows``) of every job's result, as one
    table; a rule that cannot certify gives T_dz = inf, which the job's JSON stores as
    ``"inf"``: ``t_dz`` is made float again."""
    df = pd.DataFrame([r for res in results for r in res.get(key, [])])
    return df.assign(t_dz=df.t_dz.astype(float)) if "t_dz" in df else df


def thresholds_results(data: str | Path, out: str | Path, *, models, subjects=None,
                       seed: int = 0, executor: str = "process", n_jobs: int = 2,
                       address: str | None = None, progress: bool = False,
                       model_overrides: dict | None = None,
                       shift_models: list[str] | None = None) -> list[dict]:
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
    shift_models : list of str, optional
        The families that get task-shift models (default: every one; the reduced run:
        :data:`QUICK_SHIFT_MODELS`).

    Returns
    -------
    list of dict
        Per (subject, model), the result of :func:`thresholds_job` (``rows``,
        ``shift_rows``, ...).
    """
    data = Path(data)
    sids = subjects or [p.name for p in _subject_dirs(data)]
    jobs = [Job("thresholds", s, m, seed) for s in sids for m in models]
    ctx = {"data": str(data), "n_train": 3, "n_calibration": N_CALIBRATION, "threads": 1,
           "rules": list(THRESHOLDS), "levels": list(LEVELS), "epsilons": list(EPSILONS),
           "model_overrides": model_overrides or {},
           "shifts": {k: [list(a), list(b)] for k, (a, b) in SHIFTS.items()}}
    if shift_models is not None:          # only then: the full run's keys are unchanged
        ctx["shift_models"] = list(shift_models)

    # keyed on the subject's files, like experiment 1: data edited in place is recomputed
    return run_jobs(thresholds_job, jobs, study_root(out, ctx), context=ctx,
                    executor=executor, n_jobs=n_jobs, address=address, progress=progress,
                    inputs=guarantee_inputs, location_keys=("data",),
                    shared=Shared(by_subject, thresholds_data))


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


#: Columns of the shift rows that identify a case or are summarised explicitly; any other
#: numeric column (what :func:`_case_metrics` adds, e.g. the assistance metrics) is
#: averaged over cases by :func:`shift_summary` under its own name.
_SHIFT_KEYS = ("subject", "model", "seed", "shift", "train_tasks", "test_tasks",
               "n_train_samples", "rule", "level", "beta", "samples", "joint", "l_b_star",
               "t_dz", "p_ma", "covered", "pci", "frac_zero", "n_test", "n_trials",
               "trials_below", "min_trial_p_ma", "epsilon")
#: A shift summary's group: one rule at one setting (level, or epsilon for risk control).
_SHIFT_GROUP = ["shift", "samples", "rule", "level", "epsilon"]


def promise_kept(rule: str, level: float, beta: float | None, failures: int,
                 mean_p_ma: float, frac_trials_below: float, *,
                 epsilon: float | None = None, mean_wrong_torque: float | None = None
                 ) -> bool:
    """Whether a rule's own promise at ``level`` holds on a group of cases: the
    risk-control rules (``promise_kind`` ``wrong_torque``), mean wrong torque <= epsilon;
    trial-level rules (``uses_beta``; the selective rule's trials judged on their
    precision of assistance), at most a fraction beta of test trials below the level;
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
        Cases that break the promise (:func:`_case_metrics`' ``covered`` is False).
    mean_p_ma : float
        Mean P(M_a) over the cases.
    frac_trials_below : float
        Fraction of test trials that break the promise (matched fraction, or precision
        for the selective rule, below ``level``).
    epsilon : float, optional
        The risk-control rules' bound on the mean wrong torque (N·m).
    mean_wrong_torque : float, optional
        Mean wrong torque over the cases (N·m; the risk-control rules).

    Returns
    -------
    bool
    """
    entry = THRESHOLDS.get(rule)
    if entry is not None and entry.uses_epsilon:
        return bool(epsilon is not None and mean_wrong_torque is not None
                    and mean_wrong_torque <= epsilon)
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
    rows = rows.assign(epsilon=rows.epsilon if "epsilon" in rows else np.nan)
    if "precise_trials" in rows:        # DA judged by the selective rule's promise
        rows = rows.assign(_imprecise=rows.precision_trials - rows.precise_trials)
    g = rows.groupby(_SHIFT_GROUP, sort=False, dropna=False)
    out = g.agg(beta=("beta", "first"), train_tasks=("train_tasks", "first"),
                test_tasks=("test_tasks", "first"), cases=("p_ma", "size"),
                failures=("covered", lambda s: int((~s.astype(bool)).sum())),
                trials=("n_trials", "sum"), trials_below=("trials_below", "sum"),
                mean_p_ma=("p_ma", "mean"), min_p_ma=("p_ma", "min"),
                mean_pci=("pci", "mean"), mean_t_dz=("t_dz", "mean"),
                frac_zero=("frac_zero", "mean"), n_test=("n_test", "sum"),
                **({"train_samples": ("n_train_samples", "mean")}
                   if "n_train_samples" in rows else {}),
                **({"_imprecise": ("_imprecise", "sum")} if "_imprecise" in rows else {}),
                **{c: (c, "mean") for c in extra}).reset_index()
    out["frac_trials_kept"] = 1.0 - out.trials_below / out.trials
    out["frac_cases_kept"] = 1.0 - out.failures / out.cases
    out["kept"] = [promise_kept(r.rule, r.level, r.beta, r.failures, r.mean_p_ma,
                                1.0 - r.frac_trials_kept, epsilon=r.epsilon,
                                mean_wrong_torque=getattr(r, "wrong_torque", None))
                   for r in out.itertuples()]
    out["da_kept"] = _da_kept(out)
    out["does_not_test"] = out.da_kept
    first = [c for c in out.columns if c not in extra and c != "_imprecise"]
    return _per_joint(out[first + extra], rows, ["frac_zero", *extra])


def _da_kept(out: pd.DataFrame) -> list[bool]:
    """Per row of the shift summary ``out``: whether DA (T_dz = 0) of the same shift,
    subset and level keeps that row's rule's promise (:func:`promise_kept`): the same
    numbers, but the trials judged on their precision for the selective rule and the mean
    wrong torque against the rule's epsilon for risk control."""
    da = out[out.rule == DA_RULE].set_index(["shift", "samples", "level"])
    kept = []
    for r in out.itertuples():
        k = (r.shift, r.samples, r.level)
        if k not in da.index:
            kept.append(False)
            continue
        d = da.loc[k]
        entry = THRESHOLDS.get(r.rule)
        below = 1.0 - d.frac_trials_kept
        if entry is not None and entry.promise_kind == "precision" and "_imprecise" in da:
            below = d._imprecise / d.trials
        kept.append(promise_kept(r.rule, r.level, r.beta, d.failures, d.mean_p_ma, below,
                                 epsilon=r.epsilon,
                                 mean_wrong_torque=d.get("wrong_torque")))
    return kept


def _per_joint(out: pd.DataFrame, rows: pd.DataFrame, cols: list[str]) -> pd.DataFrame:
    """``out`` with ``<col>_<joint>``: the mean of each of ``cols`` over the cases of each
    joint (e.g. ``frac_zero_elbow``; NaN where a joint has no case)."""
    # a rule without epsilon has NaN there, which a merge does not match: -1 meanwhile
    na = -1.0
    out = out.assign(epsilon=out.epsilon.fillna(na))
    rows = rows.assign(epsilon=rows.epsilon.fillna(na))
    for joint, d in rows.groupby("joint", sort=False):
        m = d.groupby(_SHIFT_GROUP, sort=False)[cols].mean()
        m.columns = [f"{c}_{joint}" for c in cols]
        out = out.merge(m, left_on=_SHIFT_GROUP, right_index=True, how="left")
    return out.assign(epsilon=out.epsilon.where(out.epsilon != na))


#: The shift summary's columns kept in ``metrics.json`` (level 0.89, all samples).
_SHIFT_AT = ("shift", "rule", "cases", "kept", "frac_trials_kept", "frac_cases_kept",
             "mean_p_ma", "mean_pci", "mean_t_dz", "frac_zero", "does_not_test")


def _shift_tables(run, results: list[dict], res: dict) -> None:
    """Write the task-shift tables of the study's job ``results`` into ``run``
    (``tables/thresholds_shift_rows``, ``tables/thresholds_shift_summary``) and set
    ``res["thresholds_shift_rows"]``, ``res["thresholds_shift_summary"]`` and
    ``res["thresholds_shift_at_p_b_star"]`` (records at level 0.89 on all samples: the
    columns of ``_SHIFT_AT`` and the extra ones :func:`shift_summary` carries)."""
    rows = _frame(results, "shift_rows")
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
    sids = [p.name for p in _subject_dirs(data)][: cfg.subjects]
    # the closed loop's jobs are independent of the study's: on a shared pool they queue
    # behind the study's (sweep.Background), else they run after it
    closed = (Background(_closed_loop_sweep, run.path, cfg, False)
              if cfg.assist_subjects and cfg.assist_tasks else None)
    shift_models = ([m for m in cfg.models if m in QUICK_SHIFT_MODELS] if cfg.quick
                    else None)
    if shift_models is not None:
        res["thresholds_shift_models"] = shift_models
    with after_submitted(closed.start) if closed else contextlib.nullcontext():
        results = thresholds_results(data, run.path, models=list(cfg.models),
                                     subjects=sids, seed=cfg.seed, executor=cfg.executor,
                                     n_jobs=cfg.jobs, address=cfg.address,
                                     progress=progress, shift_models=shift_models)
    df = _frame(results, "rows")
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
    _shift_tables(run, results, res)
    if closed is not None:
        cl, th = closed.result()
        flat = cl.drop(columns=["emg_mean", "emg_max", "tau_h_abs_mean"])
        res["thresholds_closed_loop"] = closed_loop_summary(flat)
        res["thresholds_closed_loop_rows"] = flat
        res["thresholds_closed_loop_t_dz"] = th
        run.write_table(flat, "tables/thresholds_closed_loop_rows")
        run.write_table(res["thresholds_closed_loop"], "tables/thresholds_closed_loop")


def _closed_loop_sweep(out: Path, cfg, progress: bool) -> tuple[pd.DataFrame, dict]:
    """The closed-loop comparison's jobs: DZA (paper) vs DZC (:data:`CLOSED_LOOP_RULE`)
    and TR with the simulated human (:func:`~emgdz.experiments.assistance.run_assistance`
    on ``cfg.assist_subjects`` subjects and ``cfg.assist_tasks``), in a sweep folder of
    its own under ``out``. Returns the rows and T_dz per subject."""
    root = study_root(out, {"closed_loop": CLOSED_LOOP_RULE,
                            "conditions": CLOSED_LOOP_CONDITIONS})
    pair = run_assistance(root, n_subjects=cfg.assist_subjects, seed=cfg.seed,
                          cohort_seed=cfg.seed, duration=cfg.duration,
                          tasks=cfg.assist_tasks, conditions=CLOSED_LOOP_CONDITIONS,
                          executor=cfg.executor, n_jobs=cfg.jobs, address=cfg.address,
                          progress=progress, threshold=CLOSED_LOOP_RULE)
    assert isinstance(pair, tuple)  # internal: without ``also``, one (df, t_dz) pair
    return pair


__all__ = ["CLOSED_LOOP_RULE", "COHORT_TASKS", "DA_RULE", "EPSILONS", "LEVELS", "LOAD_TASKS",
           "N_CALIBRATION", "NO_LOAD_TASKS", "QUICK_SHIFT_MODELS", "RULES", "SHIFTS",
           "closed_loop_summary", "excessive_mask", "promise_kept", "run_thresholds",
           "run_thresholds_experiment", "shift_rows", "shift_summary", "summarise",
           "thresholds_job", "thresholds_results"]
