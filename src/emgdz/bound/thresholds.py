"""One interface for every dead-zone threshold rule: the ``THRESHOLDS`` registry.

* ``paper``: ``T_dz = 2 L_B*`` (Remark 1) at the default level, Theorem 1 inverted
  (:func:`threshold_for`) at any other; promise ``P(M_a) >= level`` under zero-mean
  Gaussian errors and i.i.d. training samples (Proposition 1).
* ``dependent``: as ``paper`` with L_B from Eq. (LB) on the effective sample size
  (Geyer); the same promise without independent samples (a plug-in blocking correction).
* ``dependent-trials``: as ``paper`` with the bound over independent training trials
  (a theorem under i.i.d. trials instead of i.i.d. samples).
* ``conformal``: the split-conformal quantile of ``|e|`` on held-out calibration samples;
  ``P(M_a) >= level`` for an exchangeable test *sample*.
* ``trial-pac``: the ``(1 − beta)`` conformal bound over the calibration trials'
  ``level``-quantiles of ``|e|``; with probability ``>= 1 − beta`` a new trial has a
  matched fraction ``>= level`` (exchangeable *trials*).
* ``conformal-matched``, ``trial-pac-matched``: the same two with the score ``T*`` (the
  smallest T that makes a sample matched) instead of ``|e|``; the same promises, on M_a
  itself, with ``T* <= |e|`` so T_dz is never larger.

Choosing a rule changes nothing but the threshold: the model, its heads and L_B* are the
same. The formulas are in :mod:`emgdz.bound.guarantee`, :mod:`emgdz.bound.dependent` and
:mod:`emgdz.bound.conformal`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from emgdz._core.validation import lookup
from emgdz.bound.conformal import (
    conformal_threshold,
    matched_scores,
    samples_needed,
    trial_pac_threshold,
    trials_needed,
)
from emgdz.bound.dependent import effective_sample_size, l_b_ess, l_b_trials
from emgdz.bound.guarantee import P_B_STAR, threshold_for

#: Default trial-level miss probability of ``trial-pac`` (needs 4 calibration trials).
DEFAULT_BETA = 0.2


@dataclass(frozen=True)
class ThresholdRule:
    """A named threshold rule (an entry of :data:`THRESHOLDS`)."""

    name: str
    needs_calibration: bool
    promise: str
    assumptions: tuple[str, ...]
    reference: str


@dataclass
class Threshold:
    """The chosen thresholds of a model and what they promise.

    Attributes
    ----------
    rule, level, beta : str, float, float or None
        The rule, its level (``1 − alpha``) and, for ``trial-pac``, the trial-level miss
        probability.
    t_dz : list of float
        T_dz per joint (N·m).
    promise, assumptions :
        From the rule's registry entry.
    calibration_trials : list of str
        Names of the held-out trials the threshold was computed on (empty if none).
    details : list of dict
        Per joint: the quantities behind T_dz (n_eff, the bound used, sample counts).
    """

    rule: str
    level: float
    t_dz: list[float]
    beta: float | None = None
    promise: str = ""
    assumptions: list[str] = field(default_factory=list)
    calibration_trials: list[str] = field(default_factory=list)
    details: list[dict] = field(default_factory=list)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> Threshold:
        return cls(**{k: d[k] for k in ("rule", "level", "t_dz", "beta", "promise",
                                         "assumptions", "calibration_trials", "details")
                      if k in d})


_GAUSS = "estimation errors tau_h - tau_hat_h ~ N(0, sigma^2) (Eq. assum)"
THRESHOLDS: dict[str, ThresholdRule] = {r.name: r for r in (
    ThresholdRule("paper", False, "P(M_a) >= level (Theorem 1)",
                  (_GAUSS, "i.i.d. training samples (Proposition 1)",
                   "test samples from the training distribution"),
                  "paper Theorem 1, Remark 1 (T_dz = 2 L_B* at level P_B* = 0.8895)"),
    ThresholdRule("dependent", False, "P(M_a) >= level (Theorem 1 with a dependence-aware "
                  "L_B)", (_GAUSS, "stationary beta-mixing training losses within a trial; "
                           "block length = Geyer's autocorrelation time; mixing term "
                           "assumed negligible (plug-in, not certified)",
                           "independent training trials",
                           "test samples from the training distribution"),
                  "Yu 1994 Ann. Probab. 22:94; Mohri & Rostamizadeh 2010 JMLR 11:789; "
                  "Geyer 1992 Stat. Sci. 7:473"),
    ThresholdRule("dependent-trials", False, "P(M_a) >= level (Theorem 1 with L_B over "
                  "independent trials)", (_GAUSS, "i.i.d. training trials (samples inside "
                                          "a trial may be dependent)",
                                          "test trials from the training distribution"),
                  "Maurer 2016 ALT (vector contraction); Mohri et al. 2018 Thm. 3.3"),
    ThresholdRule("conformal", True, "P(M_a) >= level for one test sample",
                  ("calibration and test samples exchangeable (fails inside a trial)",
                   "calibration trials not used for training"),
                  "split conformal: Lei et al. 2018 JASA 113:1094, Thm. 2.2"),
    ThresholdRule("trial-pac", True, "with probability >= 1 - beta over a new trial, its "
                  "matched fraction >= level",
                  ("calibration and test trials exchangeable (samples inside a trial may be "
                   "dependent)", "calibration trials not used for training"),
                  "conformal over trials (Vovk et al. 2005); a tolerance-region "
                  "(PAC) bound"),
    ThresholdRule("conformal-matched", True, "P(M_a) >= level for one test sample",
                  ("calibration and test samples exchangeable (fails inside a trial)",
                   "calibration trials not used for training"),
                  "split conformal on the score T* = the smallest threshold that makes the "
                  "sample matched (M_a is monotone in T_dz)"),
    ThresholdRule("trial-pac-matched", True, "with probability >= 1 - beta over a new "
                  "trial, its matched fraction >= level",
                  ("calibration and test trials exchangeable (samples inside a trial may be "
                   "dependent)", "calibration trials not used for training"),
                  "trial-pac on the score T* (M_a is monotone in T_dz)"),
)}


def threshold_rule(name: str) -> ThresholdRule:
    """The registry entry of ``name`` (unknown names raise with the valid ones)."""
    return lookup(THRESHOLDS, name, "threshold rule")


def calibration_trials_needed(rule: str, level: float, *, beta: float | None = None,
                              samples_per_trial: float | None = None) -> int:
    """Calibration trials ``rule`` needs to certify ``level`` (0 for rules without
    calibration). ``samples_per_trial`` converts the sample count conformal needs."""
    r = threshold_rule(rule)
    if not r.needs_calibration:
        return 0
    if r.name.startswith("trial-pac"):
        return trials_needed(DEFAULT_BETA if beta is None else beta)
    n = samples_needed(1.0 - level)
    per = max(float(samples_per_trial or 1.0), 1.0)
    return int(np.ceil(n / per))


def check_certifiable(rule: str, level: float, *, n_trials: int, beta: float | None = None,
                      samples_per_trial: float | None = None) -> None:
    """Raise one-line ``ValueError`` if ``n_trials`` calibration trials cannot certify
    ``level`` under ``rule``, naming the number of trials needed."""
    if not 0.0 < float(level) < 1.0:
        raise ValueError(f"level ({level}) must be in (0, 1)")
    r = threshold_rule(rule)
    if beta is not None and not 0.0 < float(beta) < 1.0:
        raise ValueError(f"beta ({beta}) must be in (0, 1)")
    need = calibration_trials_needed(rule, level, beta=beta,
                                     samples_per_trial=samples_per_trial)
    if n_trials < need:
        extra = f" and beta {DEFAULT_BETA if beta is None else beta:g}" \
            if r.name.startswith("trial-pac") else ""
        raise ValueError(f"--threshold {r.name} cannot certify level {level:g}{extra} with "
                         f"{n_trials} calibration trial(s): it needs at least {need} "
                         "(--calibration-trials)")


def _gauss_t(level: float | None, bound: float) -> float:
    """T_dz from a bound on L_D through Theorem 1: exactly 2 L at the paper's level."""
    if level is None or level == P_B_STAR:
        return 2.0 * bound
    return threshold_for(level, bound)


def choose_threshold(rule: str, level: float | None, bounds: Sequence, *,
                     calibration_errors: Sequence | None = None,
                     calibration_tau_hat: Sequence | None = None,
                     calibration_names: Sequence[str] = (), beta: float | None = None
                     ) -> Threshold:
    """T_dz per joint under ``rule`` at ``level``.

    Parameters
    ----------
    rule : str
        A key of :data:`THRESHOLDS`.
    level : float or None
        The promised level ``1 − alpha`` in (0, 1); ``None`` is the paper's P_B* = 0.8895
        (``T_dz = 2 L_B*`` exactly).
    bounds : sequence
        Per joint, objects with the stage-2 results ``l_b_star``, ``train_mae``, ``coef``,
        ``C``, ``R``, ``delta`` and (for the dependent rules) ``train_trial_loss_ess``,
        ``train_trial_mae``, ``train_trial_sizes`` (:class:`emgdz.models.JointBound`).
    calibration_errors : sequence of arrays of shape (n_j, n_joints), optional
        Errors τ_h − τ̂_h (N·m) per held-out calibration trial (rules that need them).
    calibration_tau_hat : sequence of arrays of shape (n_j, n_joints), optional
        The estimates τ̂_h of those samples (the ``*-matched`` rules; τ_h = τ̂_h + error).
    beta : float, optional
        ``trial-pac`` miss probability (default :data:`DEFAULT_BETA`).
    """
    r = threshold_rule(rule)
    lvl = P_B_STAR if level is None else float(level)
    if not 0.0 < lvl < 1.0:
        raise ValueError(f"level ({level}) must be in (0, 1)")
    fn = _RULES[r.name]
    if r.needs_calibration:
        if not calibration_errors:
            raise ValueError(f"--threshold {r.name} needs held-out calibration trials "
                             f"(--calibration-trials); got none")
        errs = [np.asarray(e, dtype=float) for e in calibration_errors]
        errs = [e[:, None] if e.ndim == 1 else e for e in errs]
        per = float(np.mean([e.shape[0] for e in errs]))
        check_certifiable(r.name, lvl, n_trials=len(errs), beta=beta, samples_per_trial=per)
    else:
        errs = None
    pac = r.name.startswith("trial-pac")
    b = DEFAULT_BETA if (beta is None and pac) else beta
    if r.name.endswith("-matched"):
        assert errs is not None  # internal: every *-matched rule needs_calibration
        if calibration_tau_hat is None or len(calibration_tau_hat) != len(errs):
            raise ValueError(f"--threshold {r.name} needs the calibration estimates "
                             "tau_hat (calibration_tau_hat) beside the errors")
        hats = [np.asarray(h, dtype=float).reshape(e.shape)
                for h, e in zip(calibration_tau_hat, errs, strict=True)]
        errs = [matched_scores(h, h + e) for h, e in zip(hats, errs, strict=True)]
    t, det = [], []
    for j, bd in enumerate(bounds):
        tj, dj = fn(level, bd, None if errs is None else [e[:, j] for e in errs], b)
        t.append(float(tj))
        det.append(dj)
    return Threshold(rule=r.name, level=lvl, t_dz=t,
                     beta=b if pac else None, promise=r.promise,
                     assumptions=list(r.assumptions),
                     calibration_trials=list(calibration_names) if r.needs_calibration
                     else [], details=det)


def _paper(level, bd, errs, beta):
    return _gauss_t(level, bd.l_b_star), {"l_b": bd.l_b_star}


def _norm(bd) -> float:
    return float(np.linalg.norm(np.asarray(bd.coef, dtype=float)))


def _need(bd, name):
    v = getattr(bd, name, None)
    if v is None:
        raise ValueError(f"the dependent threshold rules need the per-trial training "
                         f"summary {name!r}; this model was trained without it (retrain)")
    return v


def _dependent(level, bd, errs, beta):
    ess = _need(bd, "train_trial_loss_ess")
    n_eff = float(np.sum(ess))
    lb = l_b_ess(bd.train_mae, _norm(bd), C=bd.C, R=bd.R, delta=bd.delta, n_eff=n_eff)
    return _gauss_t(level, lb), {"l_b": lb, "n_eff": n_eff, "n": int(bd.n)}


def _dependent_trials(level, bd, errs, beta):
    lb = l_b_trials(_need(bd, "train_trial_mae"), _need(bd, "train_trial_sizes"), _norm(bd),
                    C=bd.C, R=bd.R, delta=bd.delta)
    return _gauss_t(level, lb), {"l_b": lb, "m": len(bd.train_trial_mae)}


def _conformal(level, bd, errs, beta):
    lvl = P_B_STAR if level is None else level
    return conformal_threshold(errs, 1.0 - lvl), {"n_cal": int(sum(e.size for e in errs))}


def _trial_pac(level, bd, errs, beta):
    lvl = P_B_STAR if level is None else level
    return trial_pac_threshold(errs, 1.0 - lvl, beta), {"m_cal": len(errs)}


_RULES: dict[str, Callable] = {"paper": _paper, "dependent": _dependent,
                               "dependent-trials": _dependent_trials,
                               "conformal": _conformal, "trial-pac": _trial_pac,
                               "conformal-matched": _conformal,
                               "trial-pac-matched": _trial_pac}


def loss_ess_per_trial(residuals: Sequence) -> list[float]:
    """Effective sizes of per-trial training losses ``|v_i(k*)|`` (Geyer)."""
    return effective_sample_size([np.abs(np.asarray(r, float)) for r in residuals])[1]


__all__ = ["DEFAULT_BETA", "THRESHOLDS", "Threshold", "ThresholdRule",
           "calibration_trials_needed", "check_certifiable", "choose_threshold",
           "loss_ess_per_trial", "threshold_rule"]
