"""Thresholds that promise something about the assistance given: conformal risk control of
the wrong torque, a selective (precision-of-assistance) rule and Mondrian calibration by
the sign of τ̂_h.

Everything here is written on the **matched score** ``T*_i`` of
:func:`emgdz.bound.conformal.matched_scores` (the smallest T_dz that makes sample i
matched, ``M_a(T) <=> T >= T*_i``) and on ``|τ̂_h|`` (sample i is assisted,
``τ_r = DZ(τ̂_h; T) != 0`` for the dead-zone of Eq. (dz), iff ``|τ̂_h| > T``).

* **The wrong torque is a hinge of the matched score.** For the dead-zone of Eq. (dz),
  ``τ_r = sign(τ̂_h) max(|τ̂_h| − T, 0)``, the wrong torque of a sample

  .. math:: \\ell(T) = |τ_r|\\,1(R_a) + |τ_r − τ_h|\\,1(E_a) = \\max(T^*_i − T, 0)

  (opposite signs or τ_h = 0: ``ℓ = |τ_r| = max(|τ̂| − T, 0)`` and ``T* = |τ̂|``; same
  signs: ``ℓ = max(|τ̂| − T − |τ_h|, 0)`` and ``T* = max(|τ̂| − |τ_h|, 0)``). So ℓ is
  continuous, monotone non-increasing and convex in T, and ``0 <= ℓ(T) <= T*_i <= |τ̂_h|``:
  a bound B on ``|τ̂_h|`` bounds the loss (:func:`wrong_torque`).
* :func:`risk_control_threshold` — conformal risk control (Angelopoulos, Bates, Fisch,
  Lei & Schuster, "Conformal Risk Control", ICLR 2024, Thm. 1): with n calibration losses
  exchangeable with the test loss, non-increasing in T and bounded by B,

  .. math:: \\hat T = \\inf\\{T \\ge 0 : \\tfrac{n}{n+1}\\hat R_n(T) + \\tfrac{B}{n+1}
            \\le \\varepsilon\\}, \\qquad \\hat R_n(T) = \\tfrac1n \\sum_i \\ell_i(T)

  gives ``E[ℓ_{n+1}(T̂)] <= ε`` (N·m) over calibration and test draw together. ``R̂_n`` is
  piecewise linear, so T̂ is solved exactly (no grid). When no finite T qualifies
  (``B/(n+1) > ε``), CRC's answer is "no assistance" (T = ∞); we refuse instead
  (:class:`UncertifiableError`, naming the calibration size needed).
* :func:`risk_control_trials_threshold` — the same with *trials* as the exchangeable units:
  trial j's loss is its mean wrong torque ``L_j(T) = mean_i ℓ_ji(T)`` (also non-increasing,
  ``<= B``); the promise is ``E[a new trial's mean wrong torque] <= ε``.
* :func:`selective_threshold` — precision of assistance per trial. Trial j's precision
  ``π_j(T) = #{matched and assisted} / #{assisted}`` (1 when nothing is assisted) is *not*
  monotone in T, so its score is ``s_j = inf{T : π_j(T') >= level for every T' >= T}``
  (exact, from the breakpoints ``T*_i`` and ``|τ̂_i|``). For a new trial exchangeable with
  the m calibration trials, ``T = s_(k)``, ``k = ceil((m + 1)(1 − β))``, gives
  ``P(π_{m+1}(T) >= level) >= 1 − β`` (conformal over trials, as ``trial-pac``; Vovk et
  al. 2005). A trial with no assistance counts as precise: the rule's assisted fraction
  must be read beside it.
* :func:`mondrian_threshold` — group-conditional (Mondrian) split conformal (Vovk et al.
  2005, Sec. 4.5; Vovk 2012): per group g the conformal quantile ``q_g`` of the scores of
  its ``n_g`` calibration samples gives ``P(score <= q_g | group g) >= level``; one T_dz
  per joint, ``T = max_g q_g``, keeps every group's coverage because M_a is monotone in T.
  A group with no calibration sample (e.g. an elbow whose τ̂_h is never negative) has no
  quantile and so no promise.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from emgdz.bound.conformal import conformal_rank, matched_scores, samples_needed
from emgdz.bound.conformal import finite_1d as _finite_1d


class UncertifiableError(ValueError):
    """A rule cannot certify its promise with the calibration data given (one line; the
    message says how much calibration data it needs)."""


def _check_epsilon(epsilon) -> float:
    e = float(epsilon)
    if not (math.isfinite(e) and e > 0):
        raise ValueError(f"epsilon ({epsilon}) must be positive and finite (N·m)")
    return e


def wrong_torque(tau_hat, tau_h, t_dz: float) -> np.ndarray:
    """The wrong torque ``ℓ(T) = |τ_r| 1(R_a) + |τ_r − τ_h| 1(E_a)`` (N·m) of each sample
    under the dead-zone ``τ_r = DZ(τ̂_h; T)`` of Eq. (dz), as ``max(T* − T, 0)`` (module
    docstring).

    Parameters
    ----------
    tau_hat, tau_h : arrays of the same shape
        Estimated and true human torque (N·m).
    t_dz : float
        The threshold T >= 0 (N·m).

    Returns
    -------
    ndarray of that shape, ``0 <= ℓ <= |tau_hat|``
    """
    return np.maximum(matched_scores(tau_hat, tau_h) - float(t_dz), 0.0)


def _hinge_level(t: np.ndarray, w: np.ndarray, target: float) -> float:
    """The smallest T >= 0 with ``f(T) = sum_i w_i max(t_i − T, 0) <= target``.

    ``f`` is continuous, piecewise linear and non-increasing; with the scores sorted
    descending, on the segment where the k largest are active ``f(T) = C_k − W_k T``.
    """
    if target < 0:
        raise ValueError("target must be >= 0")
    order = np.argsort(-t, kind="stable")
    ts, ws = t[order], w[order]
    cw = np.cumsum(ws)
    cwt = np.cumsum(ws * ts)
    f_at = cwt - cw * ts                       # f(ts[k]) (the k+1 largest, the last at 0)
    k = int(np.searchsorted(f_at, target, side="right"))   # f_at is non-decreasing
    if k >= ts.size:                           # f(min t) <= target: solve on [0, min t]
        k = ts.size
    T = max((cwt[k - 1] - target) / cw[k - 1], 0.0)
    for _ in range(64):                        # round-off: make f(T) <= target hold
        if float(np.sum(w * np.maximum(t - T, 0.0))) <= target:
            break
        T = float(np.nextafter(T, np.inf))
    return float(T)


def loss_bound(tau_hat) -> float:
    """The loss bound B of the risk-control rules: ``max |τ̂_h|`` (N·m) over the
    calibration samples, since ``ℓ(T) <= |τ̂_h|`` for every T (module docstring). The
    premise it brings: ``|τ̂_h| <= B`` on the test samples too (checkable without torque).

    Parameters
    ----------
    tau_hat : array or sequence of arrays
        Calibration estimates (N·m).

    Returns
    -------
    float
    """
    if isinstance(tau_hat, (list, tuple)):
        tau_hat = np.concatenate([np.asarray(h, float).reshape(-1) for h in tau_hat])
    return float(np.max(np.abs(_finite_1d(tau_hat, "tau_hat"))))


def _crc(t: np.ndarray, w: np.ndarray, n: int, epsilon: float, B: float, unit: str
         ) -> tuple[float, dict]:
    """CRC on hinge losses ``L_j(T) = sum_i w_i max(t_i − T, 0)`` over n units."""
    target = (n + 1) * epsilon - B             # n R_n(T) <= (n + 1) eps - B
    if target < 0:
        need = max(math.ceil(B / epsilon - 1.0 - 1e-9), n + 1)
        raise UncertifiableError(
            f"risk control at epsilon {epsilon:g} N·m with loss bound B = {B:.3g} N·m "
            f"needs at least {need} calibration {unit}; got {n} (B/(n+1) > epsilon)")
    T = _hinge_level(t, w, target)
    risk = float(np.sum(w * np.maximum(t - T, 0.0))) / n
    return T, {"loss_bound": B, "risk_cal": risk, "n_units": n,
               "crc_bound": n / (n + 1) * risk + B / (n + 1)}


def risk_control_threshold(tau_hat, tau_h, epsilon: float, *,
                           bound: float | None = None) -> tuple[float, dict]:
    """Conformal risk control of the wrong torque over calibration *samples* (module
    docstring; Angelopoulos et al. 2024, Thm. 1).

    Parameters
    ----------
    tau_hat, tau_h : arrays of shape (n,) or sequences of such arrays (pooled)
        Calibration estimates and true torques (N·m), held out from training.
    epsilon : float
        The promised bound on the expected wrong torque (N·m), > 0.
    bound : float, optional
        The loss bound B (N·m); default :func:`loss_bound` (``max |τ̂_h|``).

    Returns
    -------
    (float, dict)
        T̂ (N·m) and ``{"loss_bound", "risk_cal", "n_units", "crc_bound"}``.

    Raises
    ------
    UncertifiableError
        When ``B / (n + 1) > epsilon`` (no finite T qualifies).
    """
    eps = _check_epsilon(epsilon)
    h = _pool(tau_hat, "tau_hat")
    y = _pool(tau_h, "tau_h")
    t = matched_scores(h, y)
    B = loss_bound(h) if bound is None else float(bound)
    return _crc(t, np.ones_like(t), t.size, eps, B, "samples")


def risk_control_trials_threshold(tau_hat_by_trial: Sequence, tau_h_by_trial: Sequence,
                                  epsilon: float, *, bound: float | None = None
                                  ) -> tuple[float, dict]:
    """Conformal risk control of the per-trial mean wrong torque over calibration *trials*:
    ``E[a new trial's mean wrong torque] <= epsilon`` (module docstring).

    Parameters
    ----------
    tau_hat_by_trial, tau_h_by_trial : sequences of arrays of shape (n_j,)
        Calibration estimates and true torques (N·m) per held-out trial.
    epsilon : float
        The promised bound (N·m), > 0.
    bound : float, optional
        The loss bound B (N·m); default ``max |τ̂_h|`` over all calibration samples.

    Returns
    -------
    (float, dict)
        T̂ (N·m) and the quantities behind it (``n_units`` = trials).
    """
    eps = _check_epsilon(epsilon)
    if len(tau_hat_by_trial) != len(tau_h_by_trial) or not tau_hat_by_trial:
        raise ValueError("tau_hat_by_trial and tau_h_by_trial must be non-empty and of "
                         "equal length")
    ts, ws = [], []
    for j, (h, y) in enumerate(zip(tau_hat_by_trial, tau_h_by_trial, strict=True)):
        t = matched_scores(_finite_1d(h, f"tau_hat[{j}]"), _finite_1d(y, f"tau_h[{j}]"))
        ts.append(t)
        ws.append(np.full(t.size, 1.0 / t.size))
    B = loss_bound(list(tau_hat_by_trial)) if bound is None else float(bound)
    return _crc(np.concatenate(ts), np.concatenate(ws), len(ts), eps, B, "trials")


def _pool(x, name: str) -> np.ndarray:
    if isinstance(x, (list, tuple)):
        x = np.concatenate([np.asarray(e, float).reshape(-1) for e in x])
    return _finite_1d(x, name)


def precision_score(tau_hat, tau_h, level: float) -> float:
    """A trial's selective score ``s = inf{T >= 0 : π(T') >= level for all T' >= T}``,
    ``π(T)`` its precision of assistance ``P(M_a | τ_r != 0)`` under ``DZ(·; T)`` (1 when
    nothing is assisted).

    ``π`` is piecewise constant with breakpoints at the matched scores ``T*_i`` (a sample
    is matched from ``T*_i`` on) and at ``|τ̂_i|`` (assisted below it); it is evaluated
    exactly at each breakpoint: assisted ``A(T) = #{|τ̂| > T}``, assisted and matched
    ``C(T) = #{T* <= T} − #{|τ̂| <= T}`` (as ``T* <= |τ̂|``).

    Parameters
    ----------
    tau_hat, tau_h : arrays of shape (n,)
        One trial's estimates and true torques (N·m).
    level : float
        The precision asked for, in (0, 1).

    Returns
    -------
    float
        s (N·m); ``π(T) >= level`` for every ``T >= s``.
    """
    h = _finite_1d(tau_hat, "tau_hat")
    ts = np.sort(matched_scores(h, _finite_1d(tau_h, "tau_h")))
    ah = np.sort(np.abs(h))
    cand = np.unique(np.concatenate([[0.0], ts, ah]))
    n_le = np.searchsorted(ah, cand, side="right")
    A = ah.size - n_le
    C = np.searchsorted(ts, cand, side="right") - n_le
    bad = np.flatnonzero((A > 0) & (C < level * A))
    return float(cand[0] if bad.size == 0 else cand[bad[-1] + 1])


def selective_threshold(tau_hat_by_trial: Sequence, tau_h_by_trial: Sequence,
                        level: float, beta: float) -> tuple[float, dict]:
    """Per-trial precision of assistance: ``T = s_(k)``, ``k = ceil((m + 1)(1 − beta))``,
    over the m calibration trials' :func:`precision_score` (module docstring). With a new
    trial exchangeable with them, ``P(its precision at T >= level) >= 1 − beta``.

    Parameters
    ----------
    tau_hat_by_trial, tau_h_by_trial : sequences of arrays of shape (n_j,)
        Calibration estimates and true torques (N·m) per held-out trial.
    level : float
        Precision asked for, in (0, 1).
    beta : float
        Allowed probability that a trial misses it, in (0, 1).

    Returns
    -------
    (float, dict)
        T (N·m) and ``{"m_cal", "rank", "min_trial_score", "max_trial_score"}``.
    """
    s = np.asarray([precision_score(h, y, level) for h, y in
                    zip(tau_hat_by_trial, tau_h_by_trial, strict=True)])
    if s.size < samples_needed(beta):
        raise UncertifiableError(f"the selective rule with beta {beta:g} needs at least "
                                 f"{samples_needed(beta)} calibration trials; got {s.size}")
    k = conformal_rank(s.size, beta)
    return float(np.sort(s)[k - 1]), {"m_cal": int(s.size), "rank": k,
                                      "min_trial_score": float(s.min()),
                                      "max_trial_score": float(s.max())}


def mondrian_threshold(scores, groups, alpha: float) -> tuple[float, dict]:
    """Mondrian split conformal: per group the ``ceil((n_g + 1)(1 − alpha))``-th smallest
    score, and one threshold ``T = max_g q_g`` (module docstring).

    Parameters
    ----------
    scores : array of shape (n,)
        Calibration scores (N·m), e.g. the matched scores T*.
    groups : array of shape (n,)
        Group label of each sample (hashable values).
    alpha : float
        Miscoverage per group in (0, 1).

    Returns
    -------
    (float, dict)
        T (N·m) and, per group label g, ``q_<g>`` (its quantile, N·m) and ``n_<g>``.

    Raises
    ------
    UncertifiableError
        When a group has fewer scores than the level needs.
    """
    s = _finite_1d(scores, "scores")
    g = np.asarray(groups).reshape(-1)
    if g.shape != s.shape:
        raise ValueError(f"groups {g.shape} and scores {s.shape} must have the same shape")
    out: dict[str, float] = {}
    for lab in np.unique(g):
        sg = s[g == lab]
        if sg.size < samples_needed(alpha):
            raise UncertifiableError(
                f"Mondrian group {lab!s} has {sg.size} calibration sample(s); level "
                f"{1 - alpha:g} needs at least {samples_needed(alpha)} per group")
        k = conformal_rank(sg.size, alpha)
        out[f"q_{lab}"] = float(np.partition(sg, k - 1)[k - 1])
        out[f"n_{lab}"] = int(sg.size)
    return max(v for k_, v in out.items() if k_.startswith("q_")), out


def sign_groups(tau_hat) -> np.ndarray:
    """The Mondrian groups of :func:`mondrian_threshold` by the sign of τ̂_h (observable at
    test time): ``"neg"`` for ``τ̂_h < 0``, ``"pos"`` for ``τ̂_h >= 0``.

    Parameters
    ----------
    tau_hat : array_like
        Estimated human torque (N·m).

    Returns
    -------
    ndarray of str, of its shape
    """
    return np.where(np.asarray(tau_hat, dtype=float) < 0, "neg", "pos")


__all__ = ["UncertifiableError", "loss_bound", "mondrian_threshold", "precision_score",
           "risk_control_threshold", "risk_control_trials_threshold", "selective_threshold",
           "sign_groups", "wrong_torque"]
