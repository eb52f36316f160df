"""Input statistics of viscous-mode random-tracking trials, beside their sources.

The simulator is calibrated on *inputs* only (DESIGN.md, honesty rules): torque, angle and
velocity ranges per joint, EMG levels per muscle and the lead of the EMG over the torque.
:func:`input_statistics` measures them on a set of :class:`emgdz.data.Trial`;
:func:`calibration_table` puts each beside its reference in :data:`CALIBRATION_SOURCES`
(the dataset description where it gives a number; a stated, sourced assumption or a
physical bound where it does not) and says whether it lies inside. No outcome of the paper
(P(M_a), PCI, thresholds, ISJ, activation) is a reference here.

The dataset description (Zenodo 11209324 README, the paper Sec. IV)
gives the trial duration, the sampling rate and the EMG processing, but **no** angle,
velocity, torque or EMG-level numbers (``/work/notes/lit.md`` §8): those references are
marked ``basis="assumption"`` and say what they rest on. Run on the real dataset's MJ
trials, the same table gives the true values.

The EMG-to-torque lead (:func:`emg_torque_lead`) is the shift d that maximises the
normalised cross-correlation between the net drive of a joint's muscles at t − d (sum of
the flexors' envelopes minus the extensors', :data:`JOINT_MUSCLES`) and the joint torque at
t, pooled over trials, refined to a fraction of a sample by a parabola through the peak.
Positive d: the EMG leads. Vint et al. 2001 measure the electromechanical delay of the
elbow flexors with the same estimator (60-84 ms). A second estimate, the best lag of a
linear map from all envelopes (:func:`emgdz.models.delay.measure_lead`), is reported beside
it.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from emgdz._core.io import write_table
from emgdz.models.delay import measure_lead

if TYPE_CHECKING:
    from emgdz.runs import RunDir

log = logging.getLogger("emgdz")

#: Muscles whose envelope adds to (flexors) or subtracts from (extensors) the net drive of
#: a joint, by the sign of their sagittal moment arm (reference facts §4: DELTAnt, DELTMed
#: flex and DELTPost, TRILong extend the shoulder; BRA, BRD flex and the three triceps heads
#: extend the elbow; BICLong/BICShort are "biarticular elbow/shoulder flexors"). Muscles
#: without a sourced sign (PECT, LATI) are left out. Absent muscles are skipped.
JOINT_MUSCLES: dict[str, dict[str, tuple[str, ...]]] = {
    "shoulder_elv": {"flexors": ("DELTAnt", "DELTMed", "BICLong", "BICShort"),
                     "extensors": ("DELTPost", "TRILong")},
    "elbow_flexion": {"flexors": ("BRA", "BRD", "BICLong", "BICShort"),
                      "extensors": ("TRILong", "TRILat", "TRIMed")},
}

#: Columns of :func:`calibration_table` (and of ``tables/calibration.csv``).
COLUMNS: tuple[str, ...] = ("statistic", "target", "unit", "simulated", "reference", "low",
                            "high", "basis", "source", "within", "subject_min",
                            "subject_max", "n_subjects", "n_subjects_within", "envelope")
#: Kinds of reference: a number of the dataset description, a published value, a physical
#: bound, a stated assumption, or none at all.
BASES: tuple[str, ...] = ("dataset", "published", "bound", "assumption", "none")


@dataclass(frozen=True)
class Reference:
    """The reference of one statistic.

    ``target`` is a joint, a muscle, ``"both"`` (pooled joints), ``"all"`` (the trial set)
    or ``"*"`` (any joint or muscle). ``low``/``high`` bound the accepted interval (None:
    open on that side; both None: no reference)."""

    statistic: str
    target: str
    unit: str
    low: float | None
    high: float | None
    basis: str
    source: str


_NONE_SRC = ("no number in the dataset description (Quesada et al. dataset, Zenodo "
             "11209324, README; paper Sec. IV) and no sourced assumption")
_LEAD_SRC = ("electromechanical delay of the elbow flexors: 49.5-55.5 ms (Cavanagh & Komi "
             "1979, doi:10.1007/BF00431022), 60.6-83.5 ms by cross-correlation (Vint et al. "
             "2001, Med Sci Sports Exerc 33:978), literature span 30-100 ms; the lab uses "
             "0.1 s (its processing code, after Quesada et al. 2024, cited by the paper). "
             "Accepted: 0.03-0.12 s (Vint mean + 2 SD ~ 0.11 s)")
_ABLE_SRC = ("ABLE axis range (its public controller code, as recorded in "
             "emgdz/configs/robot/able.yaml) in human conventions (that file: "
             "shoulder = -axis3, elbow = axis4 + 0.69, ASSUMED zero offsets): a bound, not a "
             "dataset value")
_ABLE_RANGE = {"shoulder_elv": (-0.16, 2.25), "elbow_flexion": (0.0, 2.19)}
#: The viscous-mode damping the stated range is centred on (configs/robot/able.yaml).
_DAMPING = (5.0, 4.0)
_DAMPING_SRC = ("ASSUMED: the training task's viscous-mode damping (configs/robot/able.yaml, "
                "viscous_mode_damping; a setting of the robot, not a statistic of the "
                "trials). No number in the paper (Sec. III-B: 'to increase the effort'), the "
                "dataset description or the ABLE papers we could reach; stated range x0.5 to "
                "x2 of 5 / 4 N·m·s/rad; the training torques over that range are tabulated "
                "in docs/human.md (scripts/viscous_damping_sensitivity.py)")


def _refs() -> tuple[Reference, ...]:
    r: list[Reference] = [
        Reference("n_trials", "all", "", None, None, "none", _NONE_SRC),
        Reference("fs_hz", "all", "Hz", 100.0, 100.0, "dataset",
                  "processed EMG, angles, velocities, torques at 100 Hz (README of the "
                  "Quesada et al. dataset, Zenodo 11209324)"),
        Reference("duration_min_s", "all", "s", 29.0, 31.0, "dataset",
                  "'Each trajectory lasted 30 seconds' (paper Sec. IV-B-1); the dataset's MJ "
                  "trials are used truncated to 2900 samples = 29 s, as in the dataset "
                  "authors' own analysis"),
        Reference("duration_max_s", "all", "s", 29.0, 31.0, "dataset",
                  "'Each trajectory lasted 30 seconds' (paper Sec. IV-B-1); 29 s as used "
                  "(2900 samples)"),
        Reference("tau_mean_abs", "shoulder_elv", "N·m", 3.0, 15.0, "assumption",
                  "ASSUMED: the arm's gravity torque, 0 to 9.2 N·m over 0-90° elevation "
                  "(example-robot-data 5.0.0 HumanLoader, Dumas 2007 segment ratios, "
                  "1.72 m / 70 kg: emgdz.sim.arm), plus viscous-mode resistance of the same "
                  "order (B not given anywhere); no number in the dataset description"),
        Reference("tau_mean_abs", "elbow_flexion", "N·m", 1.0, 6.0, "assumption",
                  "ASSUMED: the forearm+hand gravity torque, 0 to 3.1 N·m (the same "
                  "model, emgdz.sim.arm), plus "
                  "viscous-mode resistance of the same order (B not given anywhere); no "
                  "number in the dataset description"),
        Reference("dq_rms", "*", "rad/s", 0.2, 1.0, "assumption",
                  "ASSUMED: visually guided tracking of a slowly varying random target "
                  "(~0.5 rad at <= 0.5 Hz gives ~0.3-1 rad/s RMS); no number in the dataset "
                  "description"),
        Reference("dq_abs_p95", "*", "rad/s", 0.4, 2.5, "assumption",
                  "ASSUMED: as dq_rms (about 2 RMS for a Gaussian-like velocity); no number in "
                  "the dataset description"),
        Reference("emg_mean", "*", "MVC", 0.01, 0.30, "assumption",
                  "ASSUMED: sub-maximal tracking against a light viscous load, a few % to "
                  "~30 % MVC on average; no EMG level in the dataset description"),
        Reference("emg_p95", "*", "MVC", 0.02, 1.0, "bound",
                  "envelopes are MVC-normalised (dataset README): a 95th percentile above 1 "
                  "MVC is implausible for tracking; lower end ASSUMED"),
        Reference("emg_lead_xcorr_s", "*", "s", 0.03, 0.12, "published", _LEAD_SRC),
        Reference("emg_lead_fit_s", "both", "s", 0.03, 0.12, "published", _LEAD_SRC),
        Reference("emg_lead_xcorr_r", "*", "", None, None, "none", _NONE_SRC),
        Reference("emd_isometric_s", "elbow_flexion", "s", 0.03, 0.12, "published",
                  _LEAD_SRC + "; measured by the published protocol: isometric elbow "
                  "flexion at 90°, the posture fixed (emgdz.sim.isometric)"),
        Reference("emd_isometric_r", "elbow_flexion", "", None, None, "none", _NONE_SRC),
    ]
    for joint, b in zip(_ABLE_RANGE, _DAMPING, strict=True):
        r.append(Reference("viscous_damping", joint, "N·m·s/rad", 0.5 * b, 2.0 * b,
                           "assumption", _DAMPING_SRC))
    for joint, (lo, hi) in _ABLE_RANGE.items():
        r.append(Reference("q_p05", joint, "rad", lo, hi, "bound", _ABLE_SRC))
        r.append(Reference("q_p95", joint, "rad", lo, hi, "bound", _ABLE_SRC))
    for stat, unit in (("tau_p05", "N·m"), ("tau_p95", "N·m"), ("tau_min", "N·m"),
                       ("tau_max", "N·m"), ("q_span", "rad")):
        r.append(Reference(stat, "*", unit, None, None, "none", _NONE_SRC))
    return tuple(r)


#: The reference of every statistic :func:`input_statistics` computes (see
#: :func:`reference_for`); ``/work/notes/lit.md`` gives the sources in full.
CALIBRATION_SOURCES: tuple[Reference, ...] = _refs()


def sources_frame() -> pd.DataFrame:
    """:data:`CALIBRATION_SOURCES` as a DataFrame (one row per reference)."""
    return pd.DataFrame([r.__dict__ for r in CALIBRATION_SOURCES])


def reference_for(statistic: str, target: str) -> Reference:
    """The reference of ``statistic`` for ``target``: an exact target match first, then
    ``"*"``. An unknown statistic raises ``ValueError`` listing the known ones.

    Parameters
    ----------
    statistic : str
        A statistic of :func:`input_statistics` (e.g. ``"tau_mean_abs"``).
    target : str
        Its joint, muscle, ``"both"`` or ``"all"``.

    Returns
    -------
    Reference

    Raises
    ------
    ValueError
        When :data:`CALIBRATION_SOURCES` has no entry for the pair.
    """
    for want in (target, "*"):
        for r in CALIBRATION_SOURCES:
            if r.statistic == statistic and r.target == want:
                return r
    known = sorted({r.statistic for r in CALIBRATION_SOURCES})
    raise ValueError(f"statistic ({statistic!r}, target {target!r}) has no entry in "
                     f"CALIBRATION_SOURCES; known statistics: {known}")


# --- validation ---------------------------------------------------------------------------
def _check_trials(trials, task: str | None) -> list:
    from emgdz.data.schema import Trial  # lazy: scipy (importing this module does not load it)

    if isinstance(trials, Trial):
        trials = [trials]
    try:
        trials = list(trials)
    except TypeError:
        raise TypeError(f"trials must be a sequence of Trial, got {type(trials).__name__}"
                        ) from None
    if not trials:
        raise ValueError("trials is empty: give at least one random-tracking Trial")
    first = trials[0]
    for tr in trials:
        if not isinstance(tr, Trial):
            raise TypeError(f"trials must be Trial objects, got {type(tr).__name__}")
        where = f"trial {tr.subject + '/' if tr.subject else ''}{tr.name}"
        if task is not None and tr.task != task:
            raise ValueError(f"{where}: field 'task' is {tr.task!r}; calibration statistics are "
                             f"for {task!r} trials only (pass task=None to skip this check)")
        if tr.fs != first.fs:
            raise ValueError(f"{where}: field 'fs' ({tr.fs} Hz) differs from the first "
                             f"trial's ({first.fs} Hz); resample to one rate first")
        if tr.joints != first.joints or tr.muscles != first.muscles:
            raise ValueError(f"{where}: fields 'joints'/'muscles' {tr.joints}/{tr.muscles} "
                             f"differ from the first trial's {first.joints}/{first.muscles}")
    return trials


# --- the EMG-to-torque lead ---------------------------------------------------------------
def net_drive(trial, joint: str, kind: str = "zero-phase") -> np.ndarray:
    """Sum of the flexors' envelopes minus the extensors' (:data:`JOINT_MUSCLES`) for
    ``joint``, of shape (n_samples,), MVC units. Raises ``ValueError`` when the trial has no
    muscle of that joint.

    Parameters
    ----------
    trial : Trial
        The trial (its muscles that belong to the joint are used).
    joint : str
        A key of :data:`JOINT_MUSCLES`.
    kind : str
        The envelope kind, ``"zero-phase"`` (default) or ``"causal"``.

    Returns
    -------
    ndarray of shape (n_samples,)
        MVC-normalised.

    Raises
    ------
    ValueError
        On an unknown joint, or a trial without a muscle of it.
    """
    if joint not in JOINT_MUSCLES:
        raise ValueError(f"joint ({joint!r}) must be one of {list(JOINT_MUSCLES)}")
    env = trial.envelopes(kind)
    groups = JOINT_MUSCLES[joint]
    flex = [trial.muscles.index(m) for m in groups["flexors"] if m in trial.muscles]
    ext = [trial.muscles.index(m) for m in groups["extensors"] if m in trial.muscles]
    if not flex and not ext:
        raise ValueError(f"trial {trial.name}: none of the muscles of {joint} "
                         f"({groups}) is among {list(trial.muscles)}")
    return env[:, flex].sum(axis=1) - env[:, ext].sum(axis=1)


def xcorr_lead(x: Sequence[np.ndarray], y: Sequence[np.ndarray], fs: float, *,
               max_lead: float = 0.5) -> dict:
    """Lead (s) of ``x`` over ``y``: the shift d in [−max_lead, max_lead] maximising the
    normalised cross-correlation r(d) = Σ x(t−d) y(t) / sqrt(Σ x(t−d)² Σ y(t)²), pooled
    over the segment pairs (each de-meaned; every lag scored on the same samples t), refined
    by a parabola through the peak and its two neighbours.

    Parameters
    ----------
    x, y : sequences of arrays of shape (n_i,)
        Paired 1-D signals (e.g. net drive and torque per trial), at ``fs`` Hz.
    fs : float
        Sampling rate (Hz).
    max_lead : float
        Largest shift searched (s).

    Returns
    -------
    dict
        ``lead_s`` (float, s; NaN when no correlation is defined or when the peak lies on
        the edge of the window, ``at_edge`` True: the lead is then not identified),
        ``r_peak`` (float), ``lags`` (array of int, samples), ``r`` (array, r(d) per lag).
    """
    if fs <= 0 or not np.isfinite(fs):
        raise ValueError(f"fs ({fs}) must be a positive finite number")
    m = int(round(max_lead * fs))
    if m < 1:
        raise ValueError(f"max_lead ({max_lead} s) must be at least one sample (1/fs = "
                         f"{1 / fs:g} s)")
    lags = np.arange(-m, m + 1)
    sxy = np.zeros(lags.size)
    sxx = np.zeros(lags.size)
    syy = 0.0
    used = 0
    for xi, yi in zip(x, y, strict=True):
        xi = np.asarray(xi, dtype=float) - np.mean(xi)
        yi = np.asarray(yi, dtype=float) - np.mean(yi)
        n = xi.size
        if yi.size != n:
            raise ValueError(f"x and y segments differ in length ({n} vs {yi.size})")
        if n - 2 * m < 10:
            continue                                   # too short for this lag window
        yc = yi[m:n - m]
        syy += float(yc @ yc)
        for k, d in enumerate(lags):
            xs = xi[m - d:n - m - d]
            sxy[k] += float(xs @ yc)
            sxx[k] += float(xs @ xs)
        used += 1
    if not used:
        raise ValueError(f"every segment is shorter than 2·max_lead + 10 samples "
                         f"({2 * m + 10}); lower max_lead ({max_lead} s)")
    if used < len(x):
        log.warning("cross-correlation lead: %d of %d segment(s) shorter than %d samples "
                    "were left out", len(x) - used, len(x), 2 * m + 10)
    with np.errstate(invalid="ignore", divide="ignore"):
        r = sxy / np.sqrt(sxx * syy)
    if not np.isfinite(r).any():
        return {"lead_s": float("nan"), "r_peak": float("nan"), "lags": lags, "r": r,
                "at_edge": False}
    i = int(np.nanargmax(r))
    if i in (0, lags.size - 1):
        log.warning("cross-correlation peak at the edge of the searched shifts (%+.3f s): the "
                    "lead is not identified; raise max_lead (%.3f s)", lags[i] / fs, max_lead)
        return {"lead_s": float("nan"), "r_peak": float(r[i]), "lags": lags, "r": r,
                "at_edge": True}
    shift = 0.0
    if np.isfinite(r[i - 1]) and np.isfinite(r[i + 1]):
        den = r[i - 1] - 2 * r[i] + r[i + 1]
        if den < 0:
            shift = float(np.clip(0.5 * (r[i - 1] - r[i + 1]) / den, -0.5, 0.5))
    return {"lead_s": (lags[i] + shift) / fs, "r_peak": float(r[i]), "lags": lags, "r": r,
            "at_edge": False}


def emg_torque_lead(trials, joint: str, *, kind: str = "zero-phase",
                    max_lead: float = 0.5) -> dict:
    """Lead (s) of the net drive of ``joint`` (:func:`net_drive`) over its torque, pooled
    over ``trials`` (:func:`xcorr_lead`). Positive: the EMG leads.

    Parameters
    ----------
    trials : sequence of Trial or Trial
        Trials of one sampling rate, joints and muscles.
    joint : str
        A joint of the trials and of :data:`JOINT_MUSCLES`.
    kind : str
        The envelope kind, ``"zero-phase"`` (default) or ``"causal"``.
    max_lead : float
        Largest shift searched (s, default 0.5).

    Returns
    -------
    dict
        As :func:`xcorr_lead`: ``lead_s`` (s), ``r_peak``, ``lags``, ``r``, ``at_edge``.

    Raises
    ------
    ValueError
        On no trials, trials that differ in rate, joints or muscles, a joint the trials or
        :data:`JOINT_MUSCLES` do not have, or segments too short for ``max_lead``.
    TypeError
        When ``trials`` are not :class:`~emgdz.data.Trial` objects.
    """
    trials = _check_trials(trials, None)
    j = trials[0].joints.index(joint) if joint in trials[0].joints else None
    if j is None:
        raise ValueError(f"joint ({joint!r}) is not among the trials' joints "
                         f"{list(trials[0].joints)}")
    xs = [net_drive(tr, joint, kind) for tr in trials]
    ys = [tr.tau[:, j] for tr in trials]
    return xcorr_lead(xs, ys, trials[0].fs, max_lead=max_lead)


# --- the statistics -----------------------------------------------------------------------
def _row(statistic: str, target: str, value: float) -> dict:
    return {"statistic": statistic, "target": target, "simulated": float(value)}


def input_statistics(trials, *, kind: str = "zero-phase", max_lead: float = 0.5,
                     task: str | None = "random_tracking", verbose: bool = True
                     ) -> pd.DataFrame:
    """The input statistics of a set of trials, pooled over all their samples.

    Parameters
    ----------
    trials : sequence of :class:`emgdz.data.Trial`
        Viscous-mode random-tracking trials (same fs, joints and muscles).
    kind : {"zero-phase", "causal"}
        Envelopes used for the EMG levels and the lead (zero-phase: the dataset's
        ``emgFilt.csv`` processing).
    max_lead : float
        Largest EMG-to-torque shift searched (s); a peak on the edge gives NaN.
    task : str or None
        Every trial must have this task (None: no check).
    verbose : bool
        Log the one-line summary at INFO (False: at DEBUG; the per-subject tables of
        :func:`calibration_table`, which would repeat it once per subject).

    Returns
    -------
    DataFrame
        Columns ``statistic``, ``target`` (joint, muscle, ``"both"`` or ``"all"``) and
        ``simulated``. Per joint: ``tau_mean_abs``, ``tau_p05``, ``tau_p95``, ``tau_min``,
        ``tau_max`` (N·m); ``q_p05``, ``q_p95``, ``q_span`` (p95 − p05; rad); ``dq_rms``,
        ``dq_abs_p95`` (rad/s); ``emg_lead_xcorr_s`` (s) and its peak correlation
        ``emg_lead_xcorr_r``. Per muscle: ``emg_mean``, ``emg_p95`` (MVC). Pooled:
        ``emg_lead_fit_s`` (:func:`emgdz.models.delay.measure_lead`), ``n_trials``,
        ``fs_hz``, ``duration_min_s``, ``duration_max_s``.
    """
    # lazy: scipy (importing this module does not load it)
    from emgdz.data.schema import ENVELOPE_KINDS

    if kind not in ENVELOPE_KINDS:
        raise ValueError(f"kind ({kind!r}) must be one of {list(ENVELOPE_KINDS)}")
    trials = _check_trials(trials, task)
    first = trials[0]
    dur = [tr.duration for tr in trials]
    rows = [_row("n_trials", "all", len(trials)), _row("fs_hz", "all", first.fs),
            _row("duration_min_s", "all", min(dur)), _row("duration_max_s", "all", max(dur))]
    tau = np.concatenate([tr.tau for tr in trials])
    q = np.concatenate([tr.q for tr in trials])
    dq = np.concatenate([tr.dq for tr in trials])
    for j, joint in enumerate(first.joints):
        t, a, v = tau[:, j], q[:, j], dq[:, j]
        q05, q95 = np.percentile(a, [5, 95])
        rows += [_row("tau_mean_abs", joint, np.abs(t).mean()),
                 _row("tau_p05", joint, np.percentile(t, 5)),
                 _row("tau_p95", joint, np.percentile(t, 95)),
                 _row("tau_min", joint, t.min()), _row("tau_max", joint, t.max()),
                 _row("q_p05", joint, q05), _row("q_p95", joint, q95),
                 _row("q_span", joint, q95 - q05),
                 _row("dq_rms", joint, np.sqrt(np.mean(v ** 2))),
                 _row("dq_abs_p95", joint, np.percentile(np.abs(v), 95))]
        if joint in JOINT_MUSCLES:
            try:
                lead = emg_torque_lead(trials, joint, kind=kind, max_lead=max_lead)
            except ValueError as exc:                   # no muscle of this joint recorded
                log.warning("calibration: no EMG-to-torque lead for %s (%s)", joint, exc)
            else:
                rows += [_row("emg_lead_xcorr_s", joint, lead["lead_s"]),
                         _row("emg_lead_xcorr_r", joint, lead["r_peak"])]
    env = np.concatenate([tr.envelopes(kind) for tr in trials])
    for k, muscle in enumerate(first.muscles):
        rows += [_row("emg_mean", muscle, env[:, k].mean()),
                 _row("emg_p95", muscle, np.percentile(env[:, k], 95))]
    fit = measure_lead(trials, first.muscles, kind, fs=first.fs, max_lead=max_lead)
    lead_fit = fit["lead_s"]
    if abs(lead_fit) >= max_lead - 0.5 / first.fs:           # on the edge: not identified
        log.warning("calibration: the linear-fit lead is on the edge of ±%.3f s; not "
                    "identified (raise max_lead)", max_lead)
        lead_fit = float("nan")
    rows.append(_row("emg_lead_fit_s", "both", lead_fit))
    log.log(logging.INFO if verbose else logging.DEBUG,
            "calibration: %d trial(s), %d statistics (%s envelopes)", len(trials), len(rows),
            kind)
    return pd.DataFrame(rows)


def isometric_statistics(trials, *, kind: str = "zero-phase", max_lead: float = 0.5
                         ) -> pd.DataFrame:
    """The electromechanical delay measured on isometric trials (the protocol of Vint et
    al. 2001: :func:`emgdz.sim.isometric.isometric_trial`): the lead of the elbow's net
    drive over its torque (:func:`emg_torque_lead`), ``emd_isometric_s`` (s), and its peak
    correlation ``emd_isometric_r``.

    Parameters
    ----------
    trials : sequence of Trial or Trial
        Isometric trials (task ``"isometric"``) of one rate, joints and muscles.
    kind : {"zero-phase", "causal"}
        The envelopes used.
    max_lead : float
        Largest shift searched (s).

    Returns
    -------
    DataFrame
        Columns ``statistic``, ``target``, ``simulated``, as :func:`input_statistics`.
    """
    trials = _check_trials(trials, "isometric")
    lead = emg_torque_lead(trials, "elbow_flexion", kind=kind, max_lead=max_lead)
    return pd.DataFrame([_row("emd_isometric_s", "elbow_flexion", lead["lead_s"]),
                         _row("emd_isometric_r", "elbow_flexion", lead["r_peak"])])


def simulated_isometric(subjects, n_trials: int = 2, duration: float = 15.0) -> list:
    """Isometric trials (:func:`emgdz.sim.isometric.isometric_trials`) of the simulated
    subjects among ``subjects`` (records with their ``simulated`` spec), rebuilt with the
    default simulator settings, the settings of emgdz's own cohort; recorded subjects are
    skipped.

    Parameters
    ----------
    subjects : sequence of emgdz.data.Subject
        The subjects (their ``anthropometrics`` as read from ``S*.json``).
    n_trials : int
        Trials per subject.
    duration : float
        Seconds per trial.

    Returns
    -------
    list of Trial
        Empty when no subject is simulated.
    """
    # lazy: pinocchio, numba (the sim layer; importing this module does not load it)
    from emgdz.sim.isometric import isometric_trials, spec_from_record
    from emgdz.sim.subject import SimulatedSubject

    out: list = []
    for sub in subjects:
        if "simulated" not in sub.anthropometrics:
            continue
        sim = SimulatedSubject(spec_from_record(sub.anthropometrics))
        out += isometric_trials(sim, n_trials, duration=duration)
    return out


def _fmt_ref(r: Reference) -> str:
    if r.low is None and r.high is None:
        return "–"
    if r.low is not None and r.high is not None and r.low == r.high:
        return f"{r.low:g}"
    lo = "−∞" if r.low is None else f"{r.low:g}"
    hi = "∞" if r.high is None else f"{r.high:g}"
    return f"[{lo}, {hi}]"


def _within(value: float, r: Reference) -> bool | None:
    if r.low is None and r.high is None:
        return None
    if not np.isfinite(value):
        return False
    return bool((r.low is None or value >= r.low - 1e-12)
                and (r.high is None or value <= r.high + 1e-12))


def _by_subject(trials) -> dict[str, list]:
    groups: dict[str, list] = {}
    for tr in trials:
        groups.setdefault(tr.subject, []).append(tr)
    return groups


def calibration_table(trials, isometric=(), damping=None, **kwargs) -> pd.DataFrame:
    """:func:`input_statistics` beside :data:`CALIBRATION_SOURCES`.

    One row per statistic and target with the columns of :data:`COLUMNS`: the pooled value
    (``simulated``), its reference, ``within`` (True / False, or None when the statistic has
    no reference); the spread of the same statistic computed per subject (``subject_min``,
    ``subject_max``), the number of subjects (``n_subjects``) and how many of them lie
    inside the reference (``n_subjects_within``, NaN without a reference); ``envelope``: the
    envelope kind. Keyword arguments go to :func:`input_statistics`.

    Parameters
    ----------
    trials : sequence of Trial or Trial
        Viscous-mode random-tracking trials (same fs, joints and muscles), of one or more
        subjects.
    isometric : sequence of Trial
        Isometric trials of the same subjects (:func:`simulated_isometric`); when given,
        the table also has the rows of :func:`isometric_statistics`.
    damping : (float, float), optional
        The viscous-mode damping (N·m·s/rad, shoulder, elbow) the trials were simulated
        with; when given, the table shows it beside its stated range
        (``viscous_damping``).
    **kwargs
        ``kind``, ``max_lead`` and ``task`` of :func:`input_statistics`.

    Returns
    -------
    pandas.DataFrame
        Columns :data:`COLUMNS`.

    Raises
    ------
    ValueError
        On an unknown envelope kind, no trials, or trials of another task or that differ in
        rate, joints or muscles.
    TypeError
        When ``trials`` are not :class:`~emgdz.data.Trial` objects.
    """
    # lazy: scipy (importing this module does not load it)
    from emgdz.data.schema import ENVELOPE_KINDS

    kind = kwargs.get("kind", "zero-phase")
    if kind not in ENVELOPE_KINDS:
        raise ValueError(f"kind ({kind!r}) must be one of {list(ENVELOPE_KINDS)}")
    trials = _check_trials(trials, kwargs.get("task", "random_tracking"))
    stats = input_statistics(trials, **kwargs)
    groups = _by_subject(trials)
    per = [input_statistics(g, **kwargs, verbose=False).set_index(
        ["statistic", "target"]).simulated for g in groups.values()]
    iso = list(isometric)
    if iso:
        lead_kw = {k: v for k, v in kwargs.items() if k in ("kind", "max_lead")}
        stats = pd.concat([stats, isometric_statistics(iso, **lead_kw)], ignore_index=True)
        by = _by_subject(iso)
        per = [pd.concat([p, isometric_statistics(by[sid], **lead_kw).set_index(
            ["statistic", "target"]).simulated]) if sid in by else p
            for sid, p in zip(groups, per, strict=True)]
    if damping is not None:
        rows_d = pd.DataFrame([_row("viscous_damping", j, float(b))
                               for j, b in zip(_ABLE_RANGE, damping, strict=True)])
        stats = pd.concat([stats, rows_d], ignore_index=True)
        d = rows_d.set_index(["statistic", "target"]).simulated
        per = [pd.concat([p, d]) for p in per]        # one setting for every subject
    rows = []
    for s in stats.itertuples(index=False):
        r = reference_for(s.statistic, s.target)
        vals = np.array([p.get((s.statistic, s.target), np.nan) for p in per], dtype=float)
        inside = [_within(v, r) for v in vals]
        finite = vals[np.isfinite(vals)]
        rows.append({"statistic": s.statistic, "target": s.target, "unit": r.unit,
                     "simulated": s.simulated, "reference": _fmt_ref(r), "low": r.low,
                     "high": r.high, "basis": r.basis, "source": r.source,
                     "within": _within(s.simulated, r),
                     "subject_min": finite.min() if finite.size else np.nan,
                     "subject_max": finite.max() if finite.size else np.nan,
                     "n_subjects": len(groups),
                     "n_subjects_within": (np.nan if r.low is None and r.high is None
                                           else float(sum(bool(w) for w in inside))),
                     "envelope": kind})
    return pd.DataFrame(rows, columns=list(COLUMNS))


def write_calibration(trials, out_dir: str | Path, **kwargs) -> pd.DataFrame:
    """Compute :func:`calibration_table` and write it to ``<out_dir>/tables/calibration.csv``
    (and ``.parquet`` when pyarrow is installed), atomically. ``out_dir`` is a folder or a
    :class:`emgdz.runs.RunDir`. Returns the table (put it in ``res["calibration"]`` for the
    report section).

    Parameters
    ----------
    trials : sequence of Trial or Trial
        As for :func:`calibration_table`.
    out_dir : path-like or RunDir
        See above (created when missing).
    **kwargs
        As for :func:`calibration_table`.

    Returns
    -------
    pandas.DataFrame
        The table written.

    Raises
    ------
    ValueError, TypeError
        As :func:`calibration_table` (nothing is written then).
    """
    df = calibration_table(trials, **kwargs)            # computed before anything is written
    return write_calibration_table(df, out_dir)


def write_calibration_table(df: pd.DataFrame, out_dir: str | Path | RunDir) -> pd.DataFrame:
    """Write a :func:`calibration_table` to ``<out_dir>/tables/calibration.csv`` (and
    ``.parquet``) atomically; return it (``out_dir``: a folder or a run, its ``path``)."""

    out = Path(out_dir if isinstance(out_dir, str | os.PathLike) else out_dir.path) / "tables"
    out.mkdir(parents=True, exist_ok=True)
    write_table(df, out / "calibration")
    return df


def read_calibration(path: str | Path) -> pd.DataFrame:
    """Read a ``calibration.csv`` written by :func:`write_calibration`. A file without the
    expected columns, or with a ``within`` cell that is not true/false/empty, raises
    ``ValueError`` naming the file and the field.

    Parameters
    ----------
    path : path-like
        The CSV file.

    Returns
    -------
    pandas.DataFrame
        Columns :data:`COLUMNS`, ``within`` True, False or None.

    Raises
    ------
    FileNotFoundError
        When the file does not exist.
    ValueError
        On an unreadable CSV, a missing column, a non-numeric numeric field, or a bad
        ``within`` cell.
    """
    path = Path(path)
    try:
        df = pd.read_csv(path, keep_default_na=True)
    except FileNotFoundError:
        raise FileNotFoundError(f"calibration table {path} does not exist") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not a readable CSV ({exc})") from None
    missing = [c for c in COLUMNS if c not in df.columns]
    if missing:
        raise ValueError(f"{path}: missing column(s) {missing}; expected {list(COLUMNS)}")
    for col in ("simulated", "subject_min", "subject_max", "n_subjects", "n_subjects_within"):
        if not pd.api.types.is_numeric_dtype(df[col]):
            raise ValueError(f"{path}: field {col!r} must be numeric")
    within: list[bool | None] = []
    for i, v in enumerate(df["within"]):
        key = str(v).strip().lower()
        if key in ("true", "1", "1.0"):
            within.append(True)
        elif key in ("false", "0", "0.0"):
            within.append(False)
        elif key in ("", "nan", "none"):
            within.append(None)
        else:
            raise ValueError(f"{path}: field 'within' row {i + 1} is {v!r}; expected "
                             "True, False or empty")
    df["within"] = pd.Series(within, dtype=object)
    bad = sorted(set(df["basis"].astype(str)) - set(BASES))
    if bad:
        raise ValueError(f"{path}: field 'basis' has unknown value(s) {bad}; allowed {list(BASES)}")
    return df[list(COLUMNS)]


__all__ = ["BASES", "CALIBRATION_SOURCES", "COLUMNS", "JOINT_MUSCLES", "Reference",
           "calibration_table", "emg_torque_lead", "input_statistics", "isometric_statistics",
           "net_drive", "read_calibration", "reference_for", "simulated_isometric",
           "sources_frame", "write_calibration", "xcorr_lead"]
