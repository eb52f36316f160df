"""Experiment 2: EMG assistance in closed loop with the simulated human (paper Sec. III-B).

Per subject: session 1 records 3 random-tracking trials of 30 s in viscous mode and trains
the 4HNN (stage 1 + bounded heads, T_dz = 2 L_B* per joint). A familiarisation PTT trial in
transparent mode sets the subject's learnt state (internal model of the robot and co-
activation, :class:`~emgdz.sim.human.HumanState`). Session 2 runs every condition — DZA
(T_dz = 2 L_B*), DZP (the dead-zone at the paper's mean T_dz = 8.12 / 5.76 N·m, a fixed
input: the paper's operating point whatever our L_B*), DA (T_dz = 0), TR (τ_r = 0), SCA (s
= 0.15, 0.2) — as a block, the conditions in a random order per subject. Each block starts
from the same familiarised state, begins with one unrecorded PTT familiarisation trial
under its own controller (the same for every condition), then runs the test tasks PTT, LTT,
RR and PP in that order, as one session: the subject's learnt state carries over from trial
to trial, the pipeline and the robot's controller run on between trials (no restart, no
warm-up without assistance), and the subject moves from where one trial ended to the next
one's start. Trials use the same noise seeds for a given (subject, task) in every
condition, so conditions differ only by the controller; the order is recorded.

Metrics per subject × task × condition: ISJ of the wrist path (and LDLJ), the mean
normalised muscle activation (each envelope divided by its maximum under TR for that
task, then averaged over time and the 8 muscles), online P(M_a) and PCI of τ_r against
the human's muscle torque τ_h, and the RMS tracking error.
"""

from __future__ import annotations

import logging
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from emgdz._core.validation import check_option
from emgdz.bound import matched_assistance_bound
from emgdz.bound.thresholds import DEFAULT_CALIBRATION_TRIALS, Threshold, ThresholdSpec
from emgdz.control import DeadZone, Direct, Scaled, Transparent
from emgdz.data.schema import ENVELOPE_KINDS
from emgdz.experiments.paper import T_DZ_MEAN
from emgdz.experiments.sweep import Job, run_jobs
from emgdz.experiments.validate import experiment_settings
from emgdz.metrics import (
    assistance_given,
    assistance_precision,
    assisted_fraction,
    excessive_probability,
    is_vacuous,
    isj,
    ldlj,
    matched_probability,
    pci,
    reversed_probability,
    wrong_torque,
)
from emgdz.models.config import config_file
from emgdz.models.windows import make_inputs
from emgdz.sim.human import HumanParams, from_overrides, overrides_of
from emgdz.sim.mujoco_model import body_context
from emgdz.sim.tasks import lead_in, make_task

log = logging.getLogger("emgdz")

CONDITIONS = ("dza", "dzp", "da", "tr", "sca0.15", "sca0.2")
#: T_dz of condition ``dzp`` (N·m, shoulder, elbow): the paper's mean thresholds of its
#: experiment 2 (:data:`emgdz.experiments.paper.T_DZ_MEAN`), a fixed input, so that the
#: closed loop is also compared at the paper's operating point whatever our L_B*.
PAPER_T_DZ = (T_DZ_MEAN["shoulder_elv"], T_DZ_MEAN["elbow_flexion"])
TASK_ORDER = ("ptt", "ltt", "rr", "pp")


def modulation_for(cond: str, model):
    """The torque modulation of a condition of experiment 2.

    Parameters
    ----------
    cond : str
        ``"dza"`` (dead-zone at the model's T_dz), ``"dzp"`` (dead-zone at the paper's
        mean T_dz, :data:`PAPER_T_DZ`), ``"da"`` (direct), ``"tr"``
        (transparent, τ_r = 0) or ``"sca<s>"`` (scaled by ``s``, e.g. ``"sca0.15"``).
    model : TrainedModel
        The subject's model (its ``t_dz``, N·m, for ``dza``).

    Returns
    -------
    DeadZone, Direct, Transparent or Scaled

    Raises
    ------
    ValueError
        On another condition (naming :data:`CONDITIONS`).
    """

    if cond == "dza":
        return DeadZone(model.t_dz)
    if cond == "dzp":
        return DeadZone(np.array(PAPER_T_DZ))
    if cond == "da":
        return Direct()
    if cond == "tr":
        return Transparent()
    if cond.startswith("sca"):
        return Scaled(float(cond[3:]))
    raise ValueError(f"unknown condition {cond!r}; valid: {list(CONDITIONS)}")


def assistance_job(job: Job, context: dict) -> dict:
    """One subject of experiment 2. Returns per (task, condition) metric rows, the model's
    thresholds, and decimated time series (in ``arrays``).

    Parameters
    ----------
    job : Job
        The subject (``"S<i>"``, the i-th of the simulated cohort), the model family and
        the seed.
    context : dict
        The sweep's context, all optional: ``cohort_seed`` (default 0), ``human``
        (overrides of the frozen human), ``duration`` (s per trial, default 30) and
        ``task_settings`` (:func:`~emgdz.experiments.validate.experiment_settings`),
        ``tasks`` (default :data:`TASK_ORDER`), ``body`` (default ``"emgdz"``,
        :data:`emgdz.sim.mujoco_model.BODIES`), ``conditions`` (default
        :data:`CONDITIONS`; ``"dzc"`` needs ``threshold``), ``n_train`` (training trials,
        default 3), ``envelope`` (default ``"causal"``), ``model_overrides`` (per family,
        fields of its ``ModelConfig``) and ``threshold`` (``{"rule", "level", "beta",
        "n_calibration"}``, the rule of condition ``dzc``).

    Returns
    -------
    dict
        ``rows`` (one per task and condition: ``subject``, ``task``, ``condition``,
        ``order``, ``envelope``, the trial's metrics and :func:`online_guarantee`),
        ``t_dz`` and ``l_b_star`` (per joint, N·m), ``arrays`` (per task and condition the
        wrist path and every 10th τ_r and τ_h) and, with ``threshold``,
        ``threshold_alt`` (the dzc threshold's record).

    Raises
    ------
    ValueError
        On an invalid human override or threshold setting, or an unknown condition.
    """
    import torch  # lazy: torch, tqdm (importing this module does not load it)

    # lazy: torch, tqdm (importing this module does not load it)
    from emgdz.models import model_config, train_model

    # lazy: numba (importing this module does not load it)
    from emgdz.sim.cohort import cohort_specs

    # lazy: numba (importing this module does not load it)
    from emgdz.sim.subject import SimulatedSubject

    torch.set_num_threads(1)
    idx = int(job.subject[1:]) - 1
    specs = cohort_specs(idx + 1, context.get("cohort_seed", 0))
    # the frozen human of the validation (+ overrides of sensitivity/robustness studies)
    settings = replace(experiment_settings(context), body=context.get("body", "emgdz"))
    th_spec = _threshold_spec(context.get("threshold"))    # checked before any training
    sim = SimulatedSubject(specs[idx], settings=settings)
    tasks = list(context.get("tasks", TASK_ORDER))
    conds = list(context.get("conditions", CONDITIONS))
    ss = np.random.SeedSequence([int(job.seed), idx])
    s_train, s_fam, s_order, *s_tasks = ss.spawn(3 + len(tasks))
    # session 1: training data in viscous mode
    trials = []
    for k, seed in enumerate(s_train.spawn(int(context.get("n_train", 3)))):
        rng = np.random.default_rng(seed)
        res = sim.run("random_tracking", "viscous", rng)
        trials.append(sim.to_trial(res, f"T{k}", rng, condition="viscous").trial)
    envelope = context.get("envelope", "causal")
    overrides = context.get("model_overrides", {}).get(job.model, {})
    model = train_model(trials, model=model_config(job.model, **overrides),
                        random_state=job.seed, envelope=envelope)
    alt = _alternative_threshold(sim, model, th_spec, job)
    # familiarisation in transparent mode

    s_fam_tr, s_fam_cond = s_fam.spawn(2)
    sim.run("ptt", "transparent", np.random.default_rng(s_fam_tr), session="familiarisation")
    fam = sim.states["familiarisation"].copy()
    fam_seeds = s_fam_cond.spawn(3)
    fam_ref = make_task("ptt", sim.geometry, np.random.default_rng(fam_seeds[2]),
                        settings.tasks)
    # one set of noise seeds per task, reused by every condition (SeedSequence.spawn is
    # stateful: spawning again per condition would give each condition other noise)
    task_seeds = {t: s_tasks[i].spawn(4) for i, t in enumerate(tasks)}
    refs = {t: make_task(t, sim.geometry, np.random.default_rng(task_seeds[t][3]),
                         settings.tasks) for t in tasks}
    perm = np.random.default_rng(s_order).permutation(len(conds))
    order = [(t, conds[i]) for i in perm for t in tasks]
    rows, series = _blocks(sim, model, alt, order, tasks[0], fam, (fam_ref, fam_seeds),
                           refs, task_seeds, envelope, job.subject)
    out = {"rows": rows, "t_dz": model.t_dz.tolist(), "l_b_star": model.l_b_star.tolist(),
           "arrays": series}
    if alt is not None:
        out["threshold_alt"] = alt.to_dict()
    return out


def _blocks(sim, model, alt, order, first_task, fam, fam_trial, refs, task_seeds,
            envelope, subject) -> tuple[list, dict]:
    """Session 2 of :func:`assistance_job`: each condition's block of trials (``order``:
    (task, condition) in the order they run), the rows of their metrics and the decimated
    series. A block starts from the familiarised state ``fam`` with one unrecorded trial
    (``fam_trial``: its reference and seeds) and runs as one session: the pipeline and the
    robot run on from trial to trial, and the subject moves from where the last trial's
    reference ended to the next one's start (:func:`~emgdz.sim.tasks.lead_in`)."""
    fam_ref, fam_seeds = fam_trial
    rows, series = [], {}
    for rank, (task, cond) in enumerate(order):
        s_loop, s_emg, s_post, _ = task_seeds[task]
        key = f"session-{cond}"
        if task == first_task:      # the block's start: familiarised state + one trial
            mod = modulation_for(cond, model) if cond != "dzc" else _dzc(alt)
            sim.states[key] = fam.copy()
            # a zero-phase model online is the comparison this envelope asks for (the
            # report says so once): no warning per block
            prev = sim.run_assist("ptt", model, mod, np.random.default_rng(fam_seeds[0]),
                                  np.random.default_rng(fam_seeds[1]), session=key,
                                  ref=fam_ref, warn_envelope=False)
        ref = lead_in(refs[task], prev.ref.q[-1], float(prev.ref.load[-1]))
        res = sim.run_assist(task, model, mod,
                             np.random.default_rng(s_loop), np.random.default_rng(s_emg),
                             session=key, ref=ref, resume=prev)
        prev = res
        tr = sim.to_trial(res, "T0", np.random.default_rng(s_post), condition=cond).trial
        wrist = sim.geometry.wrist(tr.q)
        rows.append({"subject": subject, "task": task, "condition": cond, "order": rank,
                     "envelope": envelope, **_trial_metrics(res, tr, wrist, model)})
        assert res.ref.crop is not None  # TaskReference.__post_init__ fills it
        i0, i1 = res.ref.crop
        dec = slice(i0, i1, 10)
        sk = f"{task}-{cond}"
        series[f"{sk}/wrist"] = wrist
        series[f"{sk}/tau_r"] = res.tau_r[dec]
        series[f"{sk}/tau_h"] = res.tau_h[dec]
    return rows, series


def _trial_metrics(res, tr, wrist: np.ndarray, model) -> dict:
    """The metrics of one closed-loop trial over its cropped span: smoothness of the wrist
    path (m), muscle activity, co-contraction, stiffness, online P(M_a), PCI and tracking
    error per joint, and the Theorem-1 bound of the threshold used."""

    i0, i1 = res.ref.crop
    sl = slice(i0, i1)
    p_ma = matched_probability(res.tau_r[sl], res.tau_h[sl])
    pc = pci(res.tau_r[sl], res.tau_h[sl], mean=True)
    err = np.degrees(np.sqrt(((res.q[sl] - res.ref.q[sl]) ** 2).mean(axis=0)))
    row = {"isj": isj(wrist, tr.fs), "ldlj": ldlj(wrist, tr.fs),
           "emg_mean": tr.emg.mean(axis=0).tolist(), "emg_max": tr.emg.max(axis=0).tolist(),
           "cocontraction": float(res.c[sl].mean()),
           "stiffness": res.stiffness[sl].mean(axis=0).tolist(),
           "tau_h_abs_mean": np.abs(res.tau_h[sl]).mean(axis=0).tolist(),
           "watchdog_faults": int(res.pipeline.watchdog.faults)}
    for j, name in enumerate(("shoulder", "elbow")):
        row[f"p_ma_{name}"] = float(p_ma[j])
        row[f"pci_{name}"] = float(pc[j])
        row[f"track_err_deg_{name}"] = float(err[j])
    row.update(online_guarantee(res, model, tr))
    return row


def _threshold_spec(setting: dict | None) -> ThresholdSpec | None:
    """The ``threshold`` setting of experiment 2 as a spec (None: no condition ``dzc``).

    Parameters
    ----------
    setting : dict or None
        ``{"rule", "level", "beta", "n_calibration"}`` (``level``, ``beta`` optional;
        ``n_calibration`` defaults to :data:`~emgdz.bound.thresholds.DEFAULT_CALIBRATION_TRIALS`).

    Returns
    -------
    ThresholdSpec or None
    """
    if not setting:
        return None
    return ThresholdSpec(setting["rule"], setting.get("level"), setting.get("beta"),
                         calibration_trials=int(setting.get("n_calibration",
                                                            DEFAULT_CALIBRATION_TRIALS)))


def _alternative_threshold(sim, model, spec: ThresholdSpec | None, job: Job
                           ) -> Threshold | None:
    """Condition ``dzc``: the dead-zone with another rule of :data:`emgdz.bound.THRESHOLDS`
    (``spec``, from :func:`_threshold_spec`), calibrated on ``spec.calibration_trials`` extra
    random-tracking trials recorded in session 1 (viscous mode, like the training ones)
    from their own seed stream, so every other condition is unchanged."""
    if spec is None:
        return None
    cal = []
    if spec.rule.needs_calibration:
        n_cal = spec.calibration_request
        if not isinstance(n_cal, int):
            raise ValueError(f"condition 'dzc' calibrates on a number of simulated trials, "
                             f"not {n_cal!r}")
        ss = np.random.SeedSequence([int(job.seed), int(job.subject[1:]) - 1, 7919])
        for k, seed in enumerate(ss.spawn(n_cal)):
            rng = np.random.default_rng(seed)
            res = sim.run("random_tracking", "viscous", rng, session="calibration")
            cal.append(sim.to_trial(res, f"C{k}", rng, condition="viscous").trial)
    return model.calibrated_threshold(spec, cal)


def _dzc(alt):
    if alt is None:
        raise ValueError("condition 'dzc' needs a threshold rule (threshold=...)")
    return DeadZone(alt.t_dz)


def online_guarantee(res, model, trial) -> dict:
    """The guarantee checked where it is used: the online estimate τ̂_h that the real-time
    pipeline computed during the trial (``pipeline.tau_hat_log``, one per 100-Hz sample),
    against the human's muscle torque τ_h at the same instants, over the recorded part.

    Returns, per joint (``_shoulder``, ``_elbow``): the online L_test (N·m) and whether
    it stayed under the model's offline L_B*; P(R_a), P(E_a) of the applied τ_r (1 kHz;
    the caller adds P(M_a)) and the Theorem-1 bound for the threshold used; the assistance
    given (fraction of τ_r = 0, mean |τ_r|, matched |τ_r|/|τ_h|) and its quality: the
    assisted fraction P(τ_r ≠ 0) (``assisted_frac_``), the precision of assistance
    P(M_a | τ_r ≠ 0) (``precision_``, NaN when nothing is assisted), the expected wrong
    torque (``wrong_torque_``, N·m) and ``vacuous_`` (assisted fraction below
    :data:`emgdz.metrics.VACUOUS_BELOW`); the precision's interval over trials is taken
    over the rows (one trial each) by the report. Also the largest
    difference between the online estimate and the offline causal prediction on the same
    trial (the identity the real-time pipeline is tested for).

    Parameters
    ----------
    res : LoopResult
        The closed-loop trial (1 kHz), with its ``pipeline`` (the real-time pipeline that
        ran it) and its reference's ``crop`` (the recorded ticks).
    model : TrainedModel
        The model the pipeline ran.
    trial : Trial
        The recorded trial of ``res`` (100 Hz, with causal envelopes).

    Returns
    -------
    dict
        ``online_samples``, ``online_vs_offline_max_diff`` (N·m) and per joint
        ``l_b_star_<j>``, ``t_dz_<j>``, ``online_l_test_<j>`` (N·m),
        ``online_bound_holds_<j>``, ``p_ra_<j>``, ``p_ea_<j>``, ``p_ma_bound_<j>``,
        ``frac_zero_<j>``, ``mean_abs_tau_r_<j>`` and ``matched_ratio_<j>``.
    """

    log_hat = res.pipeline.tau_hat_log
    tps = res.pipeline.ticks_per_sample
    i0, i1 = res.ref.crop
    s0, s1 = -(-i0 // tps), min(i1 // tps, log_hat.shape[0])
    hat = log_hat[s0:s1]
    h100 = res.tau_h[np.arange(s0, s1) * tps]
    ok = np.isfinite(hat).all(axis=1)
    sl = slice(i0, i1)
    tau_r, tau_h = res.tau_r[sl], res.tau_h[sl]
    given = assistance_given(tau_r, tau_h)
    p_ra = reversed_probability(tau_r, tau_h)
    p_ea = excessive_probability(tau_r, tau_h)
    out = {"online_samples": int(ok.sum()), **assistance_quality(tau_r, tau_h)}
    # the model on the recorded trial's causal envelopes (what the pipeline computes,
    # whatever the envelopes the model was trained on), aligned to loop samples; evaluated
    # with the pipeline's float64 numpy export, so the two differ only by the streaming
    # envelope (the float32 torch path differs by up to ~1e-6 N·m of rounding)

    model.check_compatible(trial)
    X, first = make_inputs(trial.select_muscles(model.muscles, "causal"), delay=model.delay,
                           window=model.window, sequence=model.config.sequence)
    npred = model.numpy_predictor()
    pred = npred.predict_block(X) if X.ndim == 2 else None      # 4HNN: one product
    if pred is None:
        pred = np.array([npred.predict(x) for x in X]).reshape(-1, len(model.joints))
    t0 = -(-i0 // tps)            # loop sample of trial sample 0
    idx = t0 + first + np.arange(pred.shape[0])
    keep = idx < log_hat.shape[0]
    diff = np.abs(log_hat[idx[keep]] - pred[keep])
    out["online_vs_offline_max_diff"] = float(np.nanmax(diff)) if diff.size else float("nan")
    for j, name in enumerate(("shoulder", "elbow")):
        lt = float(np.abs(hat[ok, j] - h100[ok, j]).mean()) if ok.any() else float("nan")
        lb = float(model.l_b_star[j])
        out[f"l_b_star_{name}"] = lb
        out[f"t_dz_{name}"] = float(model.t_dz[j])
        out[f"online_l_test_{name}"] = lt
        out[f"online_bound_holds_{name}"] = bool(lt <= lb)
        out[f"p_ra_{name}"] = float(p_ra[j])
        out[f"p_ea_{name}"] = float(p_ea[j])
        out[f"p_ma_bound_{name}"] = float(matched_assistance_bound(float(model.t_dz[j]), lb))
        for g in ("frac_zero", "mean_abs_tau_r", "matched_ratio"):
            out[f"{g}_{name}"] = given[g][j]
    return out


def assistance_quality(tau_r: np.ndarray, tau_h: np.ndarray) -> dict:
    """The assistance given in one trial, per joint (suffix ``_shoulder``, ``_elbow``).

    Parameters
    ----------
    tau_r, tau_h : ndarray, shape (n, 2)
        Applied interaction torque and the human's muscle torque (N·m), 1 kHz.

    Returns
    -------
    dict
        ``assisted_frac_<joint>`` (P(τ_r ≠ 0)), ``precision_<joint>`` (P(M_a | τ_r ≠ 0),
        NaN when nothing is assisted), ``wrong_torque_<joint>`` (N·m) and
        ``vacuous_<joint>`` (assisted fraction below :data:`emgdz.metrics.VACUOUS_BELOW`).
    """
    assisted = assisted_fraction(tau_r)
    precision = assistance_precision(tau_r, tau_h)
    wrong = wrong_torque(tau_r, tau_h)
    out = {}
    for j, name in enumerate(("shoulder", "elbow")):
        out[f"assisted_frac_{name}"] = float(assisted[j])
        out[f"precision_{name}"] = float(precision[j])
        out[f"wrong_torque_{name}"] = float(wrong[j])
        out[f"vacuous_{name}"] = bool(is_vacuous(assisted[j]))
    return out


def assistance_inputs(job: Job, context: dict) -> list[Path]:
    """The files an experiment-2 job reads: its family's packaged model config
    (:func:`emgdz.models.config.config_file`; the subject is simulated).

    Parameters
    ----------
    job : Job
    context : dict
        The sweep's context (unused).

    Returns
    -------
    list of pathlib.Path
    """
    return [config_file(job.model)]


def run_assistance(out: str | Path, *, n_subjects: int = 5, seed: int = 0,
                   cohort_seed: int = 0, duration: float = 30.0, tasks=TASK_ORDER,
                   conditions=CONDITIONS, executor: str = "process", n_jobs: int = 2,
                   address: str | None = None, progress: bool = False,
                   model: str = "4hnn", human: HumanParams | dict | None = None,
                   envelope: str = "causal", threshold: dict | None = None, submitit=None,
                   model_overrides: dict | None = None, also=(), body: str = "emgdz"
                   ) -> tuple[pd.DataFrame, dict] | list[tuple[pd.DataFrame, dict]]:
    """Run experiment 2 as a resumable sweep (one job per subject). ``human``: the
    :class:`~emgdz.sim.human.HumanParams` of every subject and condition alike, or a mapping
    of the fields that differ from the documented model (for sensitivity studies; the
    default is the documented model). ``envelope``: the
    features the model is trained on (the pipeline always computes causal ones; a
    zero-phase model shows what the paper's offline bound says about the online error).
    ``threshold`` (``{"rule", "level", "beta", "n_calibration"}``) enables condition
    ``dzc``, the dead-zone with that rule's T_dz (thresholds in
    ``thresholds["<S>/dzc"]``). ``model_overrides`` maps a family to fields of its
    :class:`~emgdz.models.config.ModelConfig`.

    ``also``: more variants ``(envelope, conditions)`` of the same experiment, run in the
    same sweep (one pool, the longest jobs first, so that no worker idles between two
    sweeps); their jobs, keys and folders are those they would have run alone. With
    ``also``, returns ``[(df, thresholds)]`` for the main variant then each of ``also``.

    Parameters
    ----------
    out : path-like
        The sweep's root (job folders under ``<out>/jobs/``).
    n_subjects : int
        Simulated subjects ``S1``... (default 5).
    seed : int
        Every job's seed (default 0).
    cohort_seed : int
        Seed of the simulated cohort's subjects (default 0).
    duration : float
        Seconds per trial (default 30).
    tasks : sequence of str
        Test tasks, in the order they run (default :data:`TASK_ORDER`).
    conditions : sequence of str
        Conditions of the main variant (default :data:`CONDITIONS`).
    executor, n_jobs, address, submitit :
        As for :func:`~emgdz.experiments.sweep.run_jobs`.
    progress : bool
        Show a progress bar.
    model : str
        Model family (default ``"4hnn"``).
    human, envelope, threshold, model_overrides, also :
        See above.
    body : str
        The arm the human drives (:data:`emgdz.sim.mujoco_model.BODIES`); a MuJoCo one
        enters the jobs' context (and so their keys: never an emgdz-body job's cache).

    Returns
    -------
    (pandas.DataFrame, dict) or list of them
        The rows of :func:`assistance_job` with ``activation``
        (:func:`normalise_activation`), and T_dz per subject (N·m, per joint); a list
        with ``also``.

    Raises
    ------
    ValueError
        On an invalid human override, an unknown envelope kind, or one given twice.
    """
    if isinstance(human, HumanParams):            # the context's form: fields that differ
        over = overrides_of(human)
    else:
        from_overrides(human)
        over = dict(human or {})
    variants = [(envelope, tuple(conditions))] + [(e, tuple(c)) for e, c in also]
    common = {"cohort_seed": cohort_seed, "duration": duration, "tasks": list(tasks),
              "human": over}
    if threshold:
        common["threshold"] = dict(threshold)
    if model_overrides:
        common["model_overrides"] = dict(model_overrides)
    common.update(body_context(body))          # nothing for emgdz's own body
    jobs, job_context, kinds = [], {}, []
    for env, conds in variants:
        check_option("envelope", env, list(ENVELOPE_KINDS))
        kind = "assistance" if env == "causal" else f"assistance-{env}"
        if kind in kinds:
            raise ValueError(f"envelope {env!r} is given twice")
        kinds.append(kind)
        for i in range(int(n_subjects)):
            job = Job(kind, f"S{i + 1}", model, seed)
            jobs.append(job)
            job_context[job.key] = {"conditions": list(conds), "envelope": env}
    # the per-job contexts hold everything: the keys are those of a sweep of one variant
    # whose context is ``common`` plus its conditions and envelope
    order = sorted(range(len(jobs)), key=lambda k: -len(job_context[jobs[k].key]
                                                         ["conditions"]))
    results = run_jobs(assistance_job, [jobs[k] for k in order], out, context=common,
                       job_context=job_context, executor=executor, n_jobs=n_jobs,
                       address=address, progress=progress, submitit=submitit,
                       inputs=assistance_inputs)
    by_key = {Job(**res["job"]).key: res for res in results}
    outs = []
    for kind in kinds:
        mine = [by_key[j.key] for j in jobs if j.kind == kind]
        df = normalise_activation(pd.DataFrame([r for res in mine for r in res["rows"]]))
        thresholds = {res["job"]["subject"]: res["t_dz"] for res in mine}
        thresholds.update({f"{res['job']['subject']}/dzc": res["threshold_alt"]["t_dz"]
                           for res in mine if "threshold_alt" in res})
        outs.append((df, thresholds))
    return outs if also else outs[0]


def normalise_activation(df: pd.DataFrame) -> pd.DataFrame:
    """Mean normalised activation: each muscle's mean envelope divided by its maximum under
    TR for the same subject and task, averaged over the 8 muscles.

    Parameters
    ----------
    df : pandas.DataFrame
        Rows of :func:`assistance_job` (``subject``, ``task``, ``condition``, per-muscle
        ``emg_mean`` and ``emg_max``), with a ``tr`` row for every subject and task.

    Returns
    -------
    pandas.DataFrame
        A copy with ``activation`` (1 = TR's peak) and ``activation_mvc``: the mean of the
        8 envelopes in MVC units, without the per-task normalisation (which divides a
        muscle that TR hardly uses by a small peak).
    """
    df = df.copy()
    tr = df[df.condition == "tr"].set_index(["subject", "task"])["emg_max"]
    act = []
    for _, r in df.iterrows():
        ref = np.asarray(tr.loc[(r.subject, r.task)])
        act.append(float(np.mean(np.asarray(r.emg_mean) / ref)))
    df["activation"] = act
    df["activation_mvc"] = [float(np.mean(v)) for v in df.emg_mean]
    return df


def orderings(df: pd.DataFrame) -> dict:
    """Averages over subjects and tasks and the orderings the paper reports.

    Parameters
    ----------
    df : pandas.DataFrame
        Rows of :func:`run_assistance` (``condition``, ``isj``, ``activation``, ``ldlj``).

    Returns
    -------
    dict
        Per condition, the means of ``isj``, ``activation``, ``ldlj`` (and
        ``activation_mvc`` when the rows have it); with DZA, TR and DA present also
        ``dza_vs_tr_activation_pct``, ``dza_vs_da_activation_pct`` (%), with
        ``activation_mvc`` ``dza_vs_tr_activation_mvc_pct`` and
        ``da_vs_tr_activation_mvc_pct`` (%),
        and ``isj_order`` and ``activation_order`` (conditions, lowest first, joined by
        ``" < "``).
    """
    cols = ["isj", "activation", "ldlj"] + (["activation_mvc"] if "activation_mvc" in df
                                             else [])
    m = df.groupby("condition")[cols].mean()
    out = {c: m.loc[c].to_dict() for c in m.index}
    if {"dza", "tr", "da"} <= set(m.index) and "activation_mvc" in m:
        for c in ("dza", "da"):
            out[f"{c}_vs_tr_activation_mvc_pct"] = 100 * (m.loc[c, "activation_mvc"]
                                                          / m.loc["tr", "activation_mvc"] - 1)
    if {"dza", "tr", "da"} <= set(m.index):
        out["dza_vs_tr_activation_pct"] = 100 * (m.loc["dza", "activation"]
                                                 / m.loc["tr", "activation"] - 1)
        out["dza_vs_da_activation_pct"] = 100 * (m.loc["dza", "activation"]
                                                 / m.loc["da", "activation"] - 1)
        out["isj_order"] = " < ".join(m["isj"].sort_values().index)
        out["activation_order"] = " < ".join(m["activation"].sort_values().index)
    return out
