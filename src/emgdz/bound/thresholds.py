"""One interface for every dead-zone threshold rule: the ``THRESHOLDS`` registry (one
:class:`ThresholdRule` subclass per rule, carrying its promise, premises and formula) and
the :class:`ThresholdSpec` (rule, level, beta) validated once where it is built.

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
same. Adding a rule is one subclass of :class:`ThresholdRule` and one entry of
:data:`THRESHOLDS`; every consumer (the CLI, :func:`choose_threshold`, the threshold study,
its report and figures, the checkpoint reader) asks the rule or the registry. The formulas
are in :mod:`emgdz.bound.guarantee`, :mod:`emgdz.bound.dependent` and
:mod:`emgdz.bound.conformal`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar

import numpy as np

from emgdz._core.validation import lookup
from emgdz.bound.conformal import (
    conformal_threshold,
    matched_scores,
    samples_needed,
    trial_pac_threshold,
)
from emgdz.bound.conformal import trials_needed as _trials_for_beta
from emgdz.bound.dependent import effective_sample_size, l_b_ess, l_b_trials
from emgdz.bound.guarantee import P_B_STAR, threshold_for

#: Default trial-level miss probability of ``trial-pac`` (needs 4 calibration trials).
DEFAULT_BETA = 0.2
#: Calibration trials a rule that needs them takes by default (``trial-pac`` at its default
#: beta = 0.2 needs 4).
DEFAULT_CALIBRATION_TRIALS = 4


@dataclass
class Threshold:
    """The chosen thresholds of a model and what they promise.

    Attributes
    ----------
    rule, level, beta : str, float, float or None
        The rule, its level (``1 − alpha``) and, for the rules with a trial-level promise
        (``trial-pac``), the trial-level miss probability.
    t_dz : list of float
        T_dz per joint (N·m).
    promise, assumptions :
        From the rule (:class:`ThresholdRule`).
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
        """The record as plain JSON-able values (``model.json``, ``metrics.json``)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> Threshold:
        """Inverse of :meth:`to_dict` (unknown keys are ignored).

        Parameters
        ----------
        d : dict
            A record as written by :meth:`to_dict`; ``rule``, ``level`` and ``t_dz`` are
            required, the other fields default as on the class.

        Returns
        -------
        Threshold
        """
        return cls(**{k: d[k] for k in ("rule", "level", "t_dz", "beta", "promise",
                                         "assumptions", "calibration_trials", "details")
                      if k in d})


# --- the rules ------------------------------------------------------------------------------
class ThresholdRule:
    """A dead-zone threshold rule: what it promises, under which premises, and how it
    computes T_dz per joint. One subclass per rule; its instance is the rule's entry of
    :data:`THRESHOLDS`.

    Subclasses set the class attributes and implement :meth:`compute`; a rule that
    calibrates sets ``needs_calibration`` and implements :meth:`trials_needed`.

    Attributes
    ----------
    name : str
        The registry key (``--threshold NAME``).
    promise : str
        What the threshold promises (at ``level``; with probability ``1 − beta`` over a
        trial for the rules that use beta).
    assumptions : tuple of str
        The premises the promise needs.
    reference : str
        Where the promise is proved.
    needs_calibration : bool
        Whether T_dz is computed from held-out calibration trials.
    uses_beta : bool
        Whether the promise is trial-level PAC, with trial-level miss probability ``beta``.
    matched : bool
        Whether the calibration score is ``T*`` (the smallest threshold that makes a sample
        matched) instead of ``|e|``.
    """

    name: ClassVar[str]
    promise: ClassVar[str]
    assumptions: ClassVar[tuple[str, ...]]
    reference: ClassVar[str]
    needs_calibration: ClassVar[bool] = False
    uses_beta: ClassVar[bool] = False
    matched: ClassVar[bool] = False

    def trials_needed(self, level: float, beta: float | None = None,
                      samples_per_trial: float | None = None) -> int:
        """Calibration trials needed to certify ``level``.

        Parameters
        ----------
        level : float
            The promised level in (0, 1).
        beta : float, optional
            Trial-level miss probability (rules that use it; default :data:`DEFAULT_BETA`).
        samples_per_trial : float, optional
            Mean samples per calibration trial (rules that count samples).

        Returns
        -------
        int
            0 for the rules without calibration.
        """
        return 0

    def scores(self, errors: list[np.ndarray], tau_hat: Sequence | None) -> list[np.ndarray]:
        """Calibration scores per trial: the errors, or for a ``matched`` rule ``T*``.

        Parameters
        ----------
        errors : list of arrays of shape (n_j, n_joints)
            Errors τ_h − τ̂_h (N·m) per calibration trial.
        tau_hat : sequence of arrays of shape (n_j, n_joints), or None
            The estimates τ̂_h of those samples (N·m; needed by the matched rules).

        Returns
        -------
        list of arrays of shape (n_j, n_joints)
        """
        if not self.matched:
            return errors
        if tau_hat is None or len(tau_hat) != len(errors):
            raise ValueError(f"--threshold {self.name} needs the calibration estimates "
                             "tau_hat (calibration_tau_hat) beside the errors")
        hats = [np.asarray(h, dtype=float).reshape(e.shape)
                for h, e in zip(tau_hat, errors, strict=True)]
        return [matched_scores(h, h + e) for h, e in zip(hats, errors, strict=True)]

    def compute(self, level: float | None, bound: Any, errors: list[np.ndarray] | None,
                beta: float | None) -> tuple[float, dict]:
        """T_dz of one joint.

        Parameters
        ----------
        level : float or None
            The promised level; ``None`` is the paper's P_B* (T_dz = 2 L_B* exactly).
        bound : JointBound-like
            The joint's stage-2 results (:class:`emgdz.models.JointBound`).
        errors : list of 1-D arrays, or None
            The joint's calibration scores per trial (N·m; rules that calibrate).
        beta : float or None
            Trial-level miss probability (rules that use it).

        Returns
        -------
        (float, dict)
            T_dz (N·m) and the quantities behind it.
        """
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"


_GAUSS = "estimation errors tau_h - tau_hat_h ~ N(0, sigma^2) (Eq. assum)"


def _gauss_t(level: float | None, bound: float) -> float:
    """T_dz from a bound on L_D through Theorem 1: exactly 2 L at the paper's level."""
    if level is None or level == P_B_STAR:
        return 2.0 * bound
    return threshold_for(level, bound)


def _norm(bd) -> float:
    return float(np.linalg.norm(np.asarray(bd.coef, dtype=float)))


def _need(bd, name):
    v = getattr(bd, name, None)
    if v is None:
        raise ValueError(f"the dependent threshold rules need the per-trial training "
                         f"summary {name!r}; this model was trained without it (retrain)")
    return v


class PaperRule(ThresholdRule):
    """``paper``: T_dz = 2 L_B* (Remark 1), Theorem 1 inverted at another level."""

    name = "paper"
    promise = "P(M_a) >= level (Theorem 1)"
    assumptions = (_GAUSS, "i.i.d. training samples (Proposition 1)",
                   "test samples from the training distribution")
    reference = "paper Theorem 1, Remark 1 (T_dz = 2 L_B* at level P_B* = 0.8895)"

    def compute(self, level, bound, errors, beta):
        """T_dz of one joint: ``2 L_B*`` at P_B*, else :func:`threshold_for` of L_B*.

        Parameters
        ----------
        level : float or None
            The promised level; ``None`` is the paper's P_B* (T_dz = 2 L_B* exactly).
        bound : JointBound-like
            The joint's stage-2 results (:class:`emgdz.models.JointBound`): reads ``l_b_star``.
        errors : list of 1-D arrays, or None
            Unused.
        beta : float or None
            Unused.

        Returns
        -------
        (float, dict)
            T_dz (N·m) and ``{"l_b": L_B*}``.
        """
        return _gauss_t(level, bound.l_b_star), {"l_b": bound.l_b_star}


class DependentRule(ThresholdRule):
    """``dependent``: Theorem 1 with L_B from Eq. (LB) on the effective sample size."""

    name = "dependent"
    promise = "P(M_a) >= level (Theorem 1 with a dependence-aware L_B)"
    assumptions = (_GAUSS, "stationary beta-mixing training losses within a trial; "
                   "block length = Geyer's autocorrelation time; mixing term "
                   "assumed negligible (plug-in, not certified)",
                   "independent training trials",
                   "test samples from the training distribution")
    reference = ("Yu 1994 Ann. Probab. 22:94; Mohri & Rostamizadeh 2010 JMLR 11:789; "
                 "Geyer 1992 Stat. Sci. 7:473")

    def compute(self, level, bound, errors, beta):
        """T_dz of one joint from :func:`~emgdz.bound.dependent.l_b_ess` (Theorem 1).

        Parameters
        ----------
        level : float or None
            The promised level; ``None`` is the paper's P_B* (T_dz = 2 L_B* exactly).
        bound : JointBound-like
            The joint's stage-2 results (:class:`emgdz.models.JointBound`);
            reads ``train_trial_loss_ess``, ``train_mae``, ``coef``, ``C``, ``R``, ``delta``, ``n``.
        errors : list of 1-D arrays, or None
            Unused.
        beta : float or None
            Unused.

        Returns
        -------
        (float, dict)
            T_dz (N·m) and ``{"l_b", "n_eff", "n"}``.

        Raises
        ------
        ValueError
            The model was trained without ``train_trial_loss_ess``.
        """
        ess = _need(bound, "train_trial_loss_ess")
        n_eff = float(np.sum(ess))
        lb = l_b_ess(bound.train_mae, _norm(bound), C=bound.C, R=bound.R, delta=bound.delta,
                     n_eff=n_eff)
        return _gauss_t(level, lb), {"l_b": lb, "n_eff": n_eff, "n": int(bound.n)}


class DependentTrialsRule(ThresholdRule):
    """``dependent-trials``: Theorem 1 with the bound over independent training trials."""

    name = "dependent-trials"
    promise = "P(M_a) >= level (Theorem 1 with L_B over independent trials)"
    assumptions = (_GAUSS, "i.i.d. training trials (samples inside a trial may be "
                   "dependent)", "test trials from the training distribution")
    reference = "Maurer 2016 ALT (vector contraction); Mohri et al. 2018 Thm. 3.3"

    def compute(self, level, bound, errors, beta):
        """T_dz of one joint from :func:`~emgdz.bound.dependent.l_b_trials` (Theorem 1).

        Parameters
        ----------
        level : float or None
            The promised level; ``None`` is the paper's P_B* (T_dz = 2 L_B* exactly).
        bound : JointBound-like
            The joint's stage-2 results (:class:`emgdz.models.JointBound`);
            reads ``train_trial_mae``, ``train_trial_sizes``, ``coef``, ``C``, ``R``, ``delta``.
        errors : list of 1-D arrays, or None
            Unused.
        beta : float or None
            Unused.

        Returns
        -------
        (float, dict)
            T_dz (N·m) and ``{"l_b", "m"}`` (m training trials).

        Raises
        ------
        ValueError
            The model was trained without the per-trial training summaries.
        """
        lb = l_b_trials(_need(bound, "train_trial_mae"), _need(bound, "train_trial_sizes"),
                        _norm(bound), C=bound.C, R=bound.R, delta=bound.delta)
        return _gauss_t(level, lb), {"l_b": lb, "m": len(bound.train_trial_mae)}


class ConformalRule(ThresholdRule):
    """``conformal``: the split-conformal quantile of ``|e|`` on held-out samples."""

    name = "conformal"
    promise = "P(M_a) >= level for one test sample"
    assumptions = ("calibration and test samples exchangeable (fails inside a trial)",
                   "calibration trials not used for training")
    reference = "split conformal: Lei et al. 2018 JASA 113:1094, Thm. 2.2"
    needs_calibration = True

    def trials_needed(self, level, beta=None, samples_per_trial=None):
        """Trials holding :func:`~emgdz.bound.conformal.samples_needed` samples.

        Parameters
        ----------
        level : float
            The promised level in (0, 1).
        beta : float, optional
            Unused.
        samples_per_trial : float, optional
            Mean samples per calibration trial (default, and at least, 1).

        Returns
        -------
        int
            ``ceil(samples_needed(1 − level) / samples_per_trial)``.
        """
        n = samples_needed(1.0 - level)
        per = max(float(samples_per_trial or 1.0), 1.0)
        return int(np.ceil(n / per))

    def compute(self, level, bound, errors, beta):
        """T_dz of one joint: :func:`~emgdz.bound.conformal.conformal_threshold` of the
        pooled calibration scores at ``alpha = 1 − level``.

        Parameters
        ----------
        level : float or None
            The promised level; ``None`` is the paper's P_B* = 0.8895.
        bound : JointBound-like
            The joint's stage-2 results (:class:`emgdz.models.JointBound`) (unused).
        errors : list of 1-D arrays, or None
            The joint's calibration scores per trial (N·m), pooled.
        beta : float or None
            Unused.

        Returns
        -------
        (float, dict)
            T_dz (N·m) and ``{"n_cal"}`` (calibration samples).

        Raises
        ------
        ValueError
            Too few calibration samples for the level.
        """
        lvl = P_B_STAR if level is None else level
        return conformal_threshold(errors, 1.0 - lvl), {"n_cal": int(sum(e.size
                                                                         for e in errors))}


class TrialPacRule(ThresholdRule):
    """``trial-pac``: the ``(1 − beta)`` conformal bound over the calibration trials'
    ``level``-quantiles."""

    name = "trial-pac"
    promise = ("with probability >= 1 - beta over a new trial, its matched fraction >= "
               "level")
    assumptions = ("calibration and test trials exchangeable (samples inside a trial may be "
                   "dependent)", "calibration trials not used for training")
    reference = "conformal over trials (Vovk et al. 2005); a tolerance-region (PAC) bound"
    needs_calibration = True
    uses_beta = True

    def trials_needed(self, level, beta=None, samples_per_trial=None):
        """``ceil(1/beta − 1)`` trials (:func:`~emgdz.bound.conformal.trials_needed`).

        Parameters
        ----------
        level : float
            The promised level (unused: the count depends on beta only).
        beta : float, optional
            Trial-level miss probability; default :data:`DEFAULT_BETA`.
        samples_per_trial : float, optional
            Unused.

        Returns
        -------
        int
        """
        return _trials_for_beta(DEFAULT_BETA if beta is None else beta)

    def compute(self, level, bound, errors, beta):
        """T_dz of one joint: :func:`~emgdz.bound.conformal.trial_pac_threshold` of the
        calibration trials at ``alpha = 1 − level``.

        Parameters
        ----------
        level : float or None
            The promised level; ``None`` is the paper's P_B* = 0.8895.
        bound : JointBound-like
            The joint's stage-2 results (:class:`emgdz.models.JointBound`) (unused).
        errors : list of 1-D arrays, or None
            The joint's calibration scores per trial (N·m).
        beta : float or None
            Trial-level miss probability in (0, 1).

        Returns
        -------
        (float, dict)
            T_dz (N·m) and ``{"m_cal"}`` (calibration trials).

        Raises
        ------
        ValueError
            Fewer calibration trials than :meth:`trials_needed`.
        """
        lvl = P_B_STAR if level is None else level
        return trial_pac_threshold(errors, 1.0 - lvl, beta), {"m_cal": len(errors)}


class ConformalMatchedRule(ConformalRule):
    """``conformal-matched``: ``conformal`` on the score ``T*``."""

    name = "conformal-matched"
    reference = ("split conformal on the score T* = the smallest threshold that makes the "
                 "sample matched (M_a is monotone in T_dz)")
    matched = True


class TrialPacMatchedRule(TrialPacRule):
    """``trial-pac-matched``: ``trial-pac`` on the score ``T*``."""

    name = "trial-pac-matched"
    reference = "trial-pac on the score T* (M_a is monotone in T_dz)"
    matched = True


#: Every threshold rule, by name (the order of reports and figures).
THRESHOLDS: dict[str, ThresholdRule] = {r.name: r for r in (
    PaperRule(), DependentRule(), DependentTrialsRule(), ConformalRule(), TrialPacRule(),
    ConformalMatchedRule(), TrialPacMatchedRule())}


def threshold_rule(name: str) -> ThresholdRule:
    """The registry entry of ``name`` (unknown names raise with the valid ones).

    Parameters
    ----------
    name : str
        A key of :data:`THRESHOLDS` (case-insensitive).

    Returns
    -------
    ThresholdRule
    """
    return lookup(THRESHOLDS, name, "threshold rule")


# --- the spec -------------------------------------------------------------------------------
@dataclass(frozen=True, init=False)
class ThresholdSpec:
    """A threshold rule with its level, beta and calibration request, validated once here.

    Parameters
    ----------
    rule : str or ThresholdRule
        A key of :data:`THRESHOLDS` (unknown names raise with the valid ones) or a rule.
    level : float, optional
        The promised level ``1 − alpha`` in (0, 1); ``None`` is the paper's P_B* = 0.8895
        (``T_dz = 2 L_B*`` exactly for the Gaussian rules).
    beta : float, optional
        Trial-level miss probability in (0, 1) (rules with ``uses_beta``; default
        :data:`DEFAULT_BETA`; ignored by the others unless ``cli``).
    calibration_trials : int or sequence of str, optional
        The calibration trials asked for: a count or trial names
        (:func:`emgdz.workflows.split_trials`); ``None``: :attr:`calibration_request`.
    cli : bool
        Messages name the CLI options (``--level``, ``--beta``) and a ``beta`` the rule
        does not use is refused rather than ignored.

    Raises
    ------
    ValueError
        One line: an unknown rule, a level or beta outside (0, 1).
    """

    rule: ThresholdRule
    level: float | None = None
    beta: float | None = None
    calibration_trials: int | tuple[str, ...] | None = None

    def __init__(self, rule: str | ThresholdRule = "paper", level: float | None = None,
                 beta: float | None = None,
                 calibration_trials: int | Sequence[str] | None = None, *,
                 cli: bool = False) -> None:
        r = rule if isinstance(rule, ThresholdRule) else threshold_rule(rule)
        dash = "--" if cli else ""
        if level is not None and not 0.0 < float(level) < 1.0:
            raise ValueError(f"{dash}level ({level}) must be in (0, 1)")
        if beta is not None:
            if cli and not r.uses_beta:
                raise ValueError(f"--beta applies to the trial-pac rules only, not to "
                                 f"{r.name!r}")
            if not 0.0 < float(beta) < 1.0:
                raise ValueError(f"{dash}beta ({beta}) must be in (0, 1)")
        cal = (calibration_trials if calibration_trials is None
               or isinstance(calibration_trials, int) else tuple(calibration_trials))
        object.__setattr__(self, "rule", r)
        object.__setattr__(self, "level", level)
        object.__setattr__(self, "beta", beta)
        object.__setattr__(self, "calibration_trials", cal)

    @property
    def resolved_level(self) -> float:
        """The level as a number: P_B* for ``level=None``."""
        return P_B_STAR if self.level is None else float(self.level)

    @property
    def resolved_beta(self) -> float | None:
        """The beta the rule computes with: :data:`DEFAULT_BETA` for ``None`` when the rule
        uses beta."""
        return DEFAULT_BETA if (self.beta is None and self.rule.uses_beta) else self.beta

    @property
    def is_default(self) -> bool:
        """Whether this is the paper's rule at the paper's level (T_dz = 2 L_B*)."""
        return self.rule.name == "paper" and self.level is None

    @property
    def calibration_request(self) -> int | tuple[str, ...] | None:
        """The calibration trials asked for; by default
        :data:`DEFAULT_CALIBRATION_TRIALS` for a rule that needs them, none otherwise."""
        if self.calibration_trials is None and self.rule.needs_calibration:
            return DEFAULT_CALIBRATION_TRIALS
        return self.calibration_trials

    def to_config(self) -> dict:
        """``{"rule", "level", "beta"}`` as asked (a run's ``config.yaml``)."""
        return {"rule": self.rule.name, "level": self.level, "beta": self.beta}

    def trials_needed(self, samples_per_trial: float | None = None) -> int:
        """Calibration trials the rule needs to certify the level (0 without calibration).

        Parameters
        ----------
        samples_per_trial : float, optional
            Mean samples per calibration trial (converts a sample count into trials).
        """
        if not self.rule.needs_calibration:
            return 0
        return self.rule.trials_needed(self.resolved_level, self.resolved_beta,
                                       samples_per_trial)

    def check_certifiable(self, n_trials: int, samples_per_trial: float | None = None
                          ) -> None:
        """Raise a one-line ``ValueError`` if ``n_trials`` calibration trials cannot certify
        the level, naming the number of trials needed.

        Parameters
        ----------
        n_trials : int
            Calibration trials available.
        samples_per_trial : float, optional
            Their mean number of samples.
        """
        need = self.trials_needed(samples_per_trial)
        if n_trials < need:
            extra = f" and beta {self.resolved_beta:g}" if self.rule.uses_beta else ""
            raise ValueError(f"--threshold {self.rule.name} cannot certify level "
                             f"{self.resolved_level:g}{extra} with {n_trials} calibration "
                             f"trial(s): it needs at least {need} (--calibration-trials)")

    def choose(self, bounds: Sequence, *, calibration_errors: Sequence | None = None,
               calibration_tau_hat: Sequence | None = None,
               calibration_names: Sequence[str] = ()) -> Threshold:
        """T_dz per joint under this rule at this level.

        Parameters
        ----------
        bounds : sequence
            Per joint, objects with the stage-2 results ``l_b_star``, ``train_mae``,
            ``coef``, ``C``, ``R``, ``delta`` and (for the dependent rules)
            ``train_trial_loss_ess``, ``train_trial_mae``, ``train_trial_sizes``
            (:class:`emgdz.models.JointBound`).
        calibration_errors : sequence of arrays of shape (n_j, n_joints), optional
            Errors τ_h − τ̂_h (N·m) per held-out calibration trial (rules that need them).
        calibration_tau_hat : sequence of arrays of shape (n_j, n_joints), optional
            The estimates τ̂_h of those samples (the matched rules; τ_h = τ̂_h + error).
        calibration_names : sequence of str
            Names of the calibration trials (recorded).

        Returns
        -------
        Threshold
        """
        r = self.rule
        errs = (self._calibration_scores(calibration_errors, calibration_tau_hat)
                if r.needs_calibration else None)
        b = self.resolved_beta
        t, det = [], []
        for j, bd in enumerate(bounds):
            tj, dj = r.compute(self.level, bd, None if errs is None else [e[:, j] for e in errs],
                               b)
            t.append(float(tj))
            det.append(dj)
        return Threshold(rule=r.name, level=self.resolved_level, t_dz=t,
                         beta=b if r.uses_beta else None, promise=r.promise,
                         assumptions=list(r.assumptions),
                         calibration_trials=list(calibration_names) if r.needs_calibration
                         else [], details=det)

    def _calibration_scores(self, calibration_errors, calibration_tau_hat
                            ) -> list[np.ndarray]:
        """The calibration trials' scores (shape (n_j, n_joints) each), once the trials
        are known to certify the level."""
        if not calibration_errors:
            raise ValueError(f"--threshold {self.rule.name} needs held-out calibration "
                             f"trials (--calibration-trials); got none")
        errs = [np.asarray(e, dtype=float) for e in calibration_errors]
        errs = [e[:, None] if e.ndim == 1 else e for e in errs]
        per = float(np.mean([e.shape[0] for e in errs]))
        self.check_certifiable(len(errs), samples_per_trial=per)
        return self.rule.scores(errs, calibration_tau_hat)


# --- the string API: one ThresholdSpec each -------------------------------------------------
def calibration_trials_needed(rule: str, level: float, *, beta: float | None = None,
                              samples_per_trial: float | None = None) -> int:
    """Calibration trials ``rule`` needs to certify ``level`` (0 for rules without
    calibration); :meth:`ThresholdSpec.trials_needed`.

    Parameters
    ----------
    rule, level, beta :
        As :class:`ThresholdSpec`.
    samples_per_trial : float, optional
        Converts the sample count conformal needs into trials.

    Returns
    -------
    int
    """
    return ThresholdSpec(rule, level, beta).trials_needed(samples_per_trial)


def check_certifiable(rule: str, level: float, *, n_trials: int, beta: float | None = None,
                      samples_per_trial: float | None = None) -> None:
    """Raise one-line ``ValueError`` if ``n_trials`` calibration trials cannot certify
    ``level`` under ``rule``, naming the number of trials needed;
    :meth:`ThresholdSpec.check_certifiable`.

    Parameters
    ----------
    rule, level, beta :
        As :class:`ThresholdSpec` (validated there).
    n_trials : int
        Calibration trials available.
    samples_per_trial : float, optional
        Their mean number of samples.
    """
    ThresholdSpec(rule, level, beta).check_certifiable(n_trials, samples_per_trial)


def choose_threshold(rule: str | ThresholdRule, level: float | None, bounds: Sequence, *,
                     calibration_errors: Sequence | None = None,
                     calibration_tau_hat: Sequence | None = None,
                     calibration_names: Sequence[str] = (), beta: float | None = None
                     ) -> Threshold:
    """T_dz per joint under ``rule`` at ``level``: ``ThresholdSpec(rule, level,
    beta).choose(bounds, ...)`` (:meth:`ThresholdSpec.choose`).

    Parameters
    ----------
    rule : str or ThresholdRule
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
        The estimates τ̂_h of those samples (the matched rules; τ_h = τ̂_h + error).
    calibration_names : sequence of str
        Names of the calibration trials (recorded).
    beta : float, optional
        Trial-level miss probability of the rules that use it (default
        :data:`DEFAULT_BETA`).

    Returns
    -------
    Threshold
    """
    return ThresholdSpec(rule, level, beta).choose(
        bounds, calibration_errors=calibration_errors, calibration_tau_hat=calibration_tau_hat,
        calibration_names=calibration_names)


def loss_ess_per_trial(residuals: Sequence) -> list[float]:
    """Effective sizes of per-trial training losses ``|v_i(k*)|`` (Geyer).

    Parameters
    ----------
    residuals : sequence of arrays of shape (n_j,)
        Training residuals ``v_i(k*)`` (N·m) per training trial (n_j >= 4).

    Returns
    -------
    list of float
        ``n_j / tau_j`` per trial (:func:`~emgdz.bound.dependent.effective_sample_size`).
    """
    return effective_sample_size([np.abs(np.asarray(r, float)) for r in residuals])[1]


__all__ = ["DEFAULT_BETA", "DEFAULT_CALIBRATION_TRIALS", "THRESHOLDS", "ConformalMatchedRule",
           "ConformalRule", "DependentRule", "DependentTrialsRule", "PaperRule", "Threshold",
           "ThresholdRule", "ThresholdSpec", "TrialPacMatchedRule", "TrialPacRule",
           "calibration_trials_needed", "check_certifiable", "choose_threshold",
           "loss_ess_per_trial", "threshold_rule"]
