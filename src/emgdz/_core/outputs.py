"""What every column of ``emgdz predict``'s CSV and every key of a train run's
``metrics.json`` means: one registry, rendered into ``docs/outputs.md`` by the docs build
(``docs/hooks.py``) and checked against real outputs by the tests (a key added without an
entry here fails ``tests/_core/test_outputs.py`` and ``tests/cli/test_train.py``).

Names may hold placeholders, each matching a family of keys:

* ``<joint>``: a joint name (``shoulder_elv``, ``elbow_flexion``);
* ``<cond>``: an assistance condition (:data:`CONDITIONS`): ``da``, ``dza``, ``sca0.15``,
  ``sca0.2``;
* ``<diag>``: ``diag`` (the test errors τ_h − τ̂_h) or ``train_diag`` (the training
  residuals at k*);
* ``<j>``: ``shoulder`` or ``elbow`` (experiment 2's tables).

The tables of an evaluate run documented here are listed in :data:`TABLES`; the other
experiments' tables (thresholds, validate, robustness, ...) are not yet.
"""

from __future__ import annotations

import re

#: The values of the ``split`` column of ``emgdz predict``'s CSV.
PREDICT_SPLITS = ("train", "calibration", "test", "other")

#: The assistance conditions a key's ``<cond>`` stands for.
CONDITIONS = {
    "da": "direct assistance: τ_r = τ̂_h (no dead-zone)",
    "dza": "dead-zone assistance: τ_r = 0 where |τ̂_h| ≤ T_dz, else τ̂_h (the paper's DZA)",
    "sca<s>": "scaled assistance τ_r = s·τ̂_h (Molinaro et al. 2024), s = 0.15 and 0.2",
}

_PLACEHOLDERS = {"<joint>": r"[A-Za-z0-9_]+?", "<cond>": r"(?:da|dza|sca[0-9.]+)",
                 "<diag>": r"(?:diag|train_diag)", "<s>": r"[0-9.]+"}

#: Columns of the CSV ``emgdz predict`` writes (one row per sample).
PREDICT_COLUMNS = {
    "subject": "Subject id.",
    "task": "Task of the trial (``random_tracking``, ``point_to_point``, ...).",
    "trial": "Trial name within its task (``T0``, ``T1``, ...).",
    "split": "The trial's part in the train run: ``train`` (fitted on: its errors are "
             "optimistic), ``calibration`` (set the threshold of a calibrating rule), "
             "``test`` (held out: the run's metrics.json is computed on these), ``other`` "
             "(not in the run: another task or trial, never seen). Judge the model on "
             "``test`` and ``other`` rows only.",
    "time": "Time from the trial's start (s).",
    "tau_hat_<joint>": "Estimated human torque τ̂_h (N·m). Empty (NaN) for the first samples "
                       "of each trial, before a full EMG window (the model's delay) exists.",
    "tau_r_<joint>": "Desired interaction torque τ_r after the run's dead-zone (N·m): 0 "
                     "inside the dead-zone (no assistance), τ̂_h outside. NaN where "
                     "``tau_hat`` is.",
    "tau_<joint>": "Measured human torque τ_h of the dataset (N·m).",
}

#: Top-level keys of a train run's ``metrics.json``.
TRAIN_METRICS = {
    "subject": "Subject id.",
    "model": "Model family (``mvlr``, ``nlmap``, ``4hnn``, ``lstm``, ``cnn_lstm``).",
    "envelope": "Features: ``causal`` (what runs online) or ``zero-phase`` (offline).",
    "train_seconds": "Wall time of the training (s).",
    "epochs": "Stage-1 epochs run (0 for a closed-form model).",
    "best_epoch": "The stage-1 epoch whose weights the model keeps (lowest validation loss; "
                  "0 for a closed-form model). ``model.json``'s ``info.val_loss`` has the "
                  "validation loss of every epoch.",
    "joints": "One record per joint, on the test trials (keys below, ``joints[].``).",
    "delay.rule": "How the EMG-to-torque delay was chosen.",
    "delay.lead_s": "The lag of the best linear fit of EMG to torque (s).",
    "delay.delay_s": "The delay used: the model sees EMG up to this long before the torque "
                     "it estimates (s).",
    "delay.r2_at_delay": "R² of the linear fit at the delay used.",
    "delay.r2_at_lead": "R² of the linear fit at the best lag.",
    "threshold.rule": "Dead-zone rule (``paper``: T_dz = 2 L_B*; see docs/guarantee.md).",
    "threshold.level": "Promised level 1 − α (None: the paper's P_B* = 0.8895).",
    "threshold.t_dz": "T_dz per joint (N·m), in the order of ``joints``.",
    "threshold.beta": "Trial-level miss probability of the trial-pac rules (None otherwise).",
    "threshold.epsilon": "Promised bound on the expected wrong torque of the risk-control "
                         "rules (N·m); only present for them.",
    "threshold.promise": "What the rule promises, in words.",
    "threshold.assumptions": "What the promise assumes (list of sentences).",
    "threshold.calibration_trials": "Trials the threshold was calibrated on (never tested).",
    "threshold.shift_trials": "The unlabelled trials of the new task (weighted-conformal).",
    "threshold.details": "Per joint, the rule's own working (calibration sizes, quantile "
                         "index, fallbacks); its keys depend on the rule and are not a "
                         "stable interface.",
}

#: Keys of each ``joints[]`` record of a train run's ``metrics.json`` (also the per-joint
#: columns of experiment 1's tables).
JOINT_METRICS = {
    "joint": "Joint name.",
    "split": "Which trials these numbers are computed on (``test``: the held-out trials).",
    "n_test": "Test samples with a full EMG window.",
    "envelope": "Features (as the top-level key).",
    "delay_s": "The model's EMG-to-torque delay (s).",
    "R_rule": "How Eq. (LB)'s loss bound R was set (``max-abs-y``, ...).",
    "R": "Eq. (LB)'s loss bound R (N·m).",
    "C": "Eq. (LB)'s constant C of the linear head.",
    "delta": "Eq. (LB)'s confidence δ (the bound holds with probability 1 − δ).",
    "n_train": "Training samples n of Eq. (LB).",
    "n_eff_train": "Effective number of independent training samples (autocorrelation).",
    "l_b_star": "L_B* = min_k L_B(k), the bound on the test error (N·m), Proposition 1.",
    "l_b_star_n_eff": "L_B* with n replaced by the effective sample size (N·m): what the "
                      "bound is when the samples' autocorrelation is accounted for.",
    "k_star": "The retraining step k* where L_B(k) is smallest.",
    "t_dz": "Dead-zone threshold T_dz (N·m).",
    "train_mae": "Training mean absolute error at k* (N·m).",
    "tau_abs_mean": "Mean |τ_h| on the test trials (N·m): the scale the errors compare with.",
    "l_test": "Test mean absolute error L_test (N·m).",
    "bound_holds": "Whether L_test ≤ L_B* (Proposition 1).",
    "p_ma_bound": "Theorem 1's lower bound on P(M_a) at this T_dz (zero-mean Gaussian errors).",
    "p_ma_bound_any_mean": "The bound for Gaussian errors of any mean (Eq. worst); NaN when "
                           "T_dz < L_B*.",
    "p_ma_<cond>": "P(M_a): fraction of test samples where τ_r matches τ_h (same sign and "
                   "|τ_r| ≤ |τ_h|, or τ_r = 0). τ_r = 0 counts as matched, so a dead-zone "
                   "that never assists scores 1.0: read it with ``assisted_frac``.",
    "p_ra_dza": "P(R_a) under DZA: fraction of samples with reversed assistance (τ_r "
                "against τ_h).",
    "p_ea_dza": "P(E_a) under DZA: fraction with excessive assistance (|τ_r| > |τ_h|, same "
                "sign).",
    "guarantee_holds": "Whether P(M_a) under DZA reaches the promised level (P_B* or the "
                       "rule's level).",
    "pci_<cond>": "Mean positive contribution index, Eq. (PCI) (N·m): useful assistance "
                  "given; 0 when none is given.",
    "frac_zero_<cond>": "Fraction of samples with τ_r = 0 (no assistance).",
    "mean_abs_tau_r_<cond>": "Mean |τ_r| (N·m).",
    "matched_ratio_<cond>": "Mean |τ_r| / |τ_h| over matched samples with τ_h ≠ 0: the share "
                            "of the human's torque the robot provides when it helps "
                            "correctly (0 when it never helps).",
    "assisted_frac_<cond>": "Assisted fraction P(τ_r ≠ 0): share of samples where the robot "
                            "pushes (1 − frac_zero).",
    "precision_<cond>": "Precision of assistance P(M_a | τ_r ≠ 0): of the samples where the "
                        "robot pushes, the share in the right direction and not too much; "
                        "None (NaN) when it never pushes.",
    "wrong_torque_<cond>": "Expected wrong torque E[|τ_r|·1(R_a) + |τ_r − τ_h|·1(E_a)] (N·m).",
    "vacuous_<cond>": "True when the assisted fraction is below 10 %: P(M_a) then says "
                      "nothing about the assistance (the guarantee holds by giving none).",
    "precision_trials_<cond>": "Test trials with some assistance (where a per-trial "
                               "precision exists).",
    "precise_trials_<cond>": "Of them, trials whose precision reaches the promised level.",
    "precise_trials_ci_lo_<cond>": "Lower end of the 95 % Clopper-Pearson interval of that "
                                   "fraction (None without assisted trials).",
    "precise_trials_ci_hi_<cond>": "Upper end of that interval.",
    "precision_trial_min_<cond>": "Lowest per-trial precision.",
    "precision_trial_median_<cond>": "Median per-trial precision.",
    "err_mean": "Mean test error τ_h − τ̂_h (N·m).",
    "err_std": "Its standard deviation (N·m).",
    "err_skewness": "Its skewness.",
    "err_kurtosis": "Its excess kurtosis.",
    "err_normaltest_stat": "D'Agostino-Pearson statistic on every test sample (too many "
                           "dependent samples: rejects almost always; see "
                           "``diag_normaltest_p_thinned``).",
    "err_normaltest_p": "Its p-value.",
    "<diag>_mean": "Mean error (N·m).",
    "<diag>_std": "Standard deviation of the errors (N·m).",
    "<diag>_skewness": "Skewness.",
    "<diag>_excess_kurtosis": "Excess kurtosis.",
    "<diag>_n_eff": "Effective number of independent samples (autocorrelation-aware).",
    "<diag>_tau_int": "Integrated autocorrelation time (samples).",
    "<diag>_acf_lag1": "Lag-1 autocorrelation of the errors.",
    "<diag>_acf_first_zero_s": "Lag where the autocorrelation first crosses 0 (s).",
    "<diag>_normaltest_p_thinned": "D'Agostino-Pearson p-value on the series thinned to "
                                   "about independent samples (None: under 20 of them).",
    "<diag>_n_thinned": "Samples in the thinned series.",
    "<diag>_mean_ci_lo": "Lower end of the autocorrelation-aware 95 % interval of the mean "
                         "error (N·m).",
    "<diag>_mean_ci_hi": "Upper end of that interval (N·m).",
    "<diag>_zero_mean": "Theorem 1's premise 'zero-mean errors' is supported: the interval "
                        "contains 0.",
    "<diag>_gaussian": "Premise 'Gaussian errors' is supported by the thinned test (None: "
                       "not tested, too few independent samples).",
    "<diag>_independent": "Premise 'independent samples' is supported: lag-1 "
                          "autocorrelation inside the white-noise band.",
}

#: Top-level keys of an evaluate run's ``metrics.json`` (the experiments' scalar results
#: beside these; every table below is in ``tables/`` as CSV and Parquet).
EVALUATE_METRICS = {
    "kind": "What ran: ``all`` or one experiment's name.",
    "data": "The dataset of experiment 1 (the cached simulated cohort unless ``--data``).",
    "envelope": "Features of the main model (``causal``).",
    "seconds": "Wall time of the run (s).",
    "body": "Experiment 2: the arm the simulated human drove (``emgdz``, ``myoarm`` or "
            "``myoelbow``; ``--body``).",
    "orderings": "Experiment 2: each of the paper's orderings of the conditions (e.g. DZA "
                 "below TR in ISJ) and whether it holds in this run.",
    "violations_total": "Experiment 1: counts of L_test > L_B* and of P(M_a) < P_B* over "
                        "every subject, model and joint.",
}

#: Columns of experiment 1's ``tables/guarantee_rows`` beyond :data:`JOINT_METRICS`.
GUARANTEE_ROWS = {
    "subject": "Subject id.",
    "model": "Model family.",
    "seed": "Training seed.",
    "train_seconds": "Wall time of the training (s).",
    "epochs": "Stage-1 epochs run.",
}

#: Columns of ``tables/guarantee_violations`` (one row per split, model and joint).
GUARANTEE_VIOLATIONS = {
    "split": "``test`` (held-out random tracking) or an unseen task's name.",
    "model": "Model family.",
    "joint": "Joint name.",
    "n": "Subjects.",
    "l_test_gt_l_b": "Subjects with L_test > L_B* (Proposition 1 violated).",
    "p_ma_lt_bound": "Subjects with P(M_a) under DZA below the promised level (Theorem 1 "
                     "violated).",
    "min_p_ma_dza": "Lowest P(M_a) under DZA.",
    "mean_gain": "Mean P(M_a) with the dead-zone minus without it.",
}

#: Columns of experiment 2's ``tables/assistance`` (and ``assistance_zero-phase``): one row
#: per subject, task and condition of a closed-loop trial; ``<j>`` is ``shoulder`` or
#: ``elbow``.
ASSISTANCE = {
    "subject": "Subject id.",
    "task": "Test task (``rr`` reach and return, ``ptt``, ``ltt``, ``pp``).",
    "condition": "``tr`` (transparent, τ_r = 0), ``da`` (direct), ``dza`` (dead-zone), "
                 "``sca<s>`` (scaled), ``dzc``/``dzp`` (other dead-zone thresholds).",
    "order": "Position of the condition in the subject's randomised order.",
    "envelope": "Features of the model that ran.",
    "isj": "Integrated squared jerk of the wrist path (m²/s⁵): lower is smoother.",
    "ldlj": "Log dimensionless jerk of the wrist path: higher (less negative) is smoother.",
    "activation": "Mean muscle activity relative to TR's peak on the same task (1 = TR's "
                  "peak).",
    "activation_mvc": "Mean muscle activity in MVC units, without the per-task "
                      "normalisation of ``activation`` (which divides a muscle TR hardly "
                      "uses by a small peak).",
    "cocontraction": "Mean co-contraction of the simulated human.",
    "stiffness": "Mean joint stiffness of the simulated human, per joint (a list).",
    "watchdog_faults": "Times the real-time pipeline's watchdog cut the assistance.",
    "online_samples": "100-Hz samples with an online estimate τ̂_h.",
    "online_vs_offline_max_diff": "Largest difference between the online pipeline's τ̂_h "
                                  "and the model run offline on the recorded trial (N·m).",
    "tau_h_abs_<j>": "Mean |τ_h| of the human (N·m).",
    "p_ma_<j>": "P(M_a) online (see ``p_ma_<cond>``).",
    "pci_<j>": "Mean PCI online (N·m).",
    "track_err_deg_<j>": "RMS tracking error of the joint against the task's reference (°).",
    "assisted_frac_<j>": "Assisted fraction P(τ_r ≠ 0) online.",
    "precision_<j>": "Precision of assistance P(M_a | τ_r ≠ 0) online (NaN: never assisted).",
    "wrong_torque_<j>": "Expected wrong torque online (N·m).",
    "vacuous_<j>": "Assisted fraction below 10 %: P(M_a) says nothing about assistance.",
    "l_b_star_<j>": "The model's L_B* (N·m).",
    "t_dz_<j>": "The threshold the condition used (N·m).",
    "online_l_test_<j>": "Online mean absolute error of τ̂_h (N·m).",
    "online_bound_holds_<j>": "Whether the online error is within L_B*.",
    "p_ra_<j>": "P(R_a) online: reversed assistance.",
    "p_ea_<j>": "P(E_a) online: excessive assistance.",
    "p_ma_bound_<j>": "Theorem 1's bound at this threshold.",
    "frac_zero_<j>": "Fraction of samples with τ_r = 0.",
    "mean_abs_tau_r_<j>": "Mean |τ_r| (N·m).",
    "matched_ratio_<j>": "Mean |τ_r| / |τ_h| over matched samples with τ_h ≠ 0.",
}

#: Columns of ``tables/calibration``: the simulated inputs against published references.
CALIBRATION = {
    "statistic": "What is measured (e.g. torque range, EMG-to-torque lead).",
    "target": "Which joint or muscle.",
    "unit": "Its unit.",
    "simulated": "The value over the pooled simulated trials.",
    "reference": "The reference range, as text.",
    "low": "Lower end of the reference (empty: none).",
    "high": "Upper end of the reference (empty: none).",
    "basis": "Where the reference comes from: the dataset's description, a sourced "
             "assumption or a physical bound.",
    "source": "The citation.",
    "within": "Whether the simulated value lies inside the reference (empty: no reference).",
    "subject_min": "Smallest per-subject value.",
    "subject_max": "Largest per-subject value.",
    "n_subjects": "Subjects.",
    "n_subjects_within": "Subjects inside the reference (NaN without one).",
    "envelope": "Envelope kind of the EMG statistics.",
}

_ASSIST_JOINT = {"<j>": r"(?:shoulder|elbow)"}
_PLACEHOLDERS.update(_ASSIST_JOINT)

#: Each documented output, as (heading, what it is, registry).
OUTPUTS = (
    ("predict CSV", "The columns of the CSV `emgdz predict --out FILE` writes.",
     PREDICT_COLUMNS),
    ("train metrics.json", "The top-level keys of a train run's `metrics.json` "
                           "(`a.b`: key `b` of the object under `a`).", TRAIN_METRICS),
    ("train metrics.json: joints[]", "The keys of each per-joint record of a train run's "
                                     "`metrics.json`, and the per-joint columns of "
                                     "experiment 1's `tables/guarantee_rows`.",
     JOINT_METRICS),
    ("evaluate metrics.json", "The top-level keys of an evaluate run's `metrics.json`.",
     EVALUATE_METRICS),
    ("tables/guarantee_rows", "Experiment 1, one row per subject, model, split and joint: "
                              "the columns of `joints[]` above and these.", GUARANTEE_ROWS),
    ("tables/guarantee_violations", "Experiment 1's violations per split, model and joint.",
     GUARANTEE_VIOLATIONS),
    ("tables/assistance", "Experiment 2 (closed loop), one row per subject, task and "
                          "condition; `<j>` is `shoulder` or `elbow`. "
                          "`tables/assistance_zero-phase` has the same columns.", ASSISTANCE),
    ("tables/calibration", "The simulated inputs against published references.",
     CALIBRATION),
)

#: The tables of an evaluate run checked against the registries (name -> registries whose
#: entries document its columns); a table not listed here is not yet documented.
TABLES = {
    "guarantee_rows": (JOINT_METRICS, GUARANTEE_ROWS),
    "guarantee_violations": (GUARANTEE_VIOLATIONS,),
    "assistance": (ASSISTANCE,),
    "assistance_zero-phase": (ASSISTANCE,),
    "calibration": (CALIBRATION,),
}


def _pattern(name: str) -> re.Pattern:
    out = re.escape(name)
    for ph, rx in _PLACEHOLDERS.items():
        out = out.replace(re.escape(ph), rx)
    return re.compile(out + r"\Z")


def undocumented(keys, registry: dict[str, str]) -> list[str]:
    """The keys no entry of ``registry`` documents (placeholders in its names match).

    Parameters
    ----------
    keys : iterable of str
        Column names or (dotted) JSON keys.
    registry : dict
        One of :data:`PREDICT_COLUMNS`, :data:`TRAIN_METRICS`, :data:`JOINT_METRICS`.

    Returns
    -------
    list of str
        The undocumented keys, in the order given.
    """
    pats = [_pattern(n) for n in registry]
    return [k for k in keys if not any(p.match(k) for p in pats)]


def flat_keys(doc: dict, prefix: str = "", *, opaque: tuple[str, ...] = ()) -> list[str]:
    """The dotted keys of a JSON object's leaves, nested objects expanded (``a.b``); lists
    and the keys named in ``opaque`` are leaves.

    Parameters
    ----------
    doc : dict
        A JSON object.
    prefix : str
        Prepended to every key.
    opaque : tuple of str
        Dotted keys whose values are not expanded.

    Returns
    -------
    list of str
    """
    out = []
    for k, v in doc.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and key not in opaque:
            out += flat_keys(v, key + ".", opaque=opaque)
        else:
            out.append(key)
    return out


def markdown() -> str:
    """The tables of ``docs/outputs.md``: one per output, each name and its meaning.

    Returns
    -------
    str
    """
    lines = ["Conditions (`<cond>`):", ""]
    lines += [f"- `{k}`: {v}" for k, v in CONDITIONS.items()]
    lines.append("")
    for head, text, reg in OUTPUTS:
        lines += [f"## {head}", "", text, "", "| name | meaning |", "|---|---|"]
        lines += [f"| `{k}` | {v.replace('|', '&#124;')} |" for k, v in reg.items()]
        lines.append("")
    return "\n".join(lines)


__all__ = ["ASSISTANCE", "CALIBRATION", "CONDITIONS", "EVALUATE_METRICS", "GUARANTEE_ROWS",
           "GUARANTEE_VIOLATIONS", "JOINT_METRICS", "OUTPUTS", "PREDICT_COLUMNS",
           "PREDICT_SPLITS", "TABLES", "TRAIN_METRICS", "flat_keys", "markdown",
           "undocumented"]
