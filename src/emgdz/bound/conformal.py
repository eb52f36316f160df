"""Distribution-free dead-zone thresholds from held-out calibration errors.

Key fact (the dead-zone of Eq. dz, Proposition 1): ``|τ̂_h − τ_h| <= T`` implies the
matched event M_a for ``τ_r = sign(τ̂_h) max(|τ̂_h| − T, 0)``. So any valid upper bound
``T`` on ``|τ_h − τ̂_h|`` at level ``1 − alpha`` gives ``P(M_a) >= 1 − alpha``, with no
assumption on the error's distribution (no Gaussian, no zero mean).

* :func:`conformal_threshold` — split conformal (Vovk et al. 2005; Lei et al. 2018,
  JASA 113:1094, Thm. 2.2): with n calibration errors exchangeable with the test error,
  ``T`` = the ``ceil((n + 1)(1 − alpha))``-th smallest ``|e_i|`` gives
  ``P(|e_{n+1}| <= T) >= 1 − alpha`` over calibration and test draw together. The
  premise is exchangeability of *samples*; samples inside an EMG trial are strongly
  autocorrelated, so the premise fails within trials and the promise is checked, not
  assumed.
* :func:`trial_pac_threshold` — the same argument with *trials* as the exchangeable units
  (samples inside a trial may be arbitrarily dependent). Each calibration trial j gives its
  own ``(1 − alpha)``-quantile ``q_j`` of ``|e|`` (the smallest t with at least a fraction
  ``1 − alpha`` of its samples inside ``[−t, t]``). For a new trial exchangeable with the
  calibration trials, ``q_{m+1}`` is exchangeable with ``q_1..q_m``, so
  ``T = q_(k)``, ``k = ceil((m + 1)(1 − beta))``, gives
  ``P(q_{m+1} <= T) >= 1 − beta``: with probability ``>= 1 − beta`` over the new trial
  (and the calibration set), at least a fraction ``1 − alpha`` of its samples are matched.
  It needs ``m >= ceil(1 / beta − 1)`` calibration trials (:func:`trials_needed`); it also
  implies the marginal ``E[matched fraction] >= (1 − alpha)(1 − beta)``.

* **matched scores** (:func:`matched_scores`): the matched event is monotone in T (a
  larger T only shrinks ``|τ_r|`` towards 0 with the sign of τ̂_h), so each sample has a
  smallest threshold ``T*_i`` that makes it matched: ``max(|τ̂| − |τ_h|, 0)`` when τ̂_h and
  τ_h have the same sign, ``|τ̂|`` otherwise, 0 when τ̂_h = 0; and ``M_a(T) <=> T >= T*_i``.
  Since ``T*_i <= |e_i|``, using ``T*`` as the conformity score in either rule keeps the
  promise on M_a *exactly* (not through the sufficient ``|e| <= T``) with a threshold that
  is never larger.

Both bounds are *marginal* over the calibration draw (Vovk 2012 for the conditional
version); both need calibration trials that did not train the model.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence

import numpy as np

from emgdz.metrics import _pair

#: Tolerance on ``(n + 1)(1 − alpha)`` before the ceiling (``5 * 0.8`` is 4.000000000000001).
_EPS = 1e-9


def _check_level(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number, got {type(value).__name__}") from None
    if not 0.0 < v < 1.0:
        raise ValueError(f"{name} ({value}) must be in (0, 1)")
    return v


def conformal_rank(n: int, alpha: float) -> int:
    """The rank ``k = ceil((n + 1)(1 − alpha))`` (1-based) of the split-conformal quantile
    among ``n`` calibration scores. Raises ``ValueError`` when ``k > n`` (the level cannot
    be certified with ``n`` scores).

    Parameters
    ----------
    n : int
        Number of calibration scores.
    alpha : float
        Miscoverage in (0, 1) (the level is ``1 − alpha``).

    Returns
    -------
    int
        k in ``1..n``.

    Raises
    ------
    TypeError
        ``alpha`` is not a number.
    ValueError
        ``alpha`` is outside (0, 1), or ``k > n`` (fewer than :func:`samples_needed`
        scores).
    """
    alpha = _check_level("alpha", alpha)
    n = int(n)
    k = max(math.ceil((n + 1) * (1.0 - alpha) - _EPS), 1)
    if k > n:
        raise ValueError(f"level {1 - alpha:g} needs at least {samples_needed(alpha)} "
                         f"calibration scores; got {n}")
    return k


def samples_needed(alpha: float) -> int:
    """The smallest n with ``ceil((n + 1)(1 − alpha)) <= n``, i.e. ``ceil(1/alpha − 1)``.

    Parameters
    ----------
    alpha : float
        Miscoverage in (0, 1).

    Returns
    -------
    int
        The number of calibration scores (at least 1).

    Raises
    ------
    TypeError
        ``alpha`` is not a number.
    ValueError
        ``alpha`` is outside (0, 1).
    """
    alpha = _check_level("alpha", alpha)
    n = max(math.ceil(1.0 / alpha - 1.0 - _EPS), 1)
    while math.ceil((n + 1) * (1.0 - alpha) - _EPS) > n:     # guard the float edge
        n += 1
    return n


def trials_needed(beta: float) -> int:
    """Calibration trials the trial-level rule needs for miss probability ``beta``:
    ``ceil(1/beta − 1)`` (e.g. 4 for beta = 0.2, 9 for 0.1, 19 for 0.05).

    Parameters
    ----------
    beta : float
        Trial-level miss probability in (0, 1).

    Returns
    -------
    int
        The number of calibration trials (:func:`samples_needed` of ``beta``).

    Raises
    ------
    TypeError
        ``beta`` is not a number.
    ValueError
        ``beta`` is outside (0, 1).
    """
    return samples_needed(beta)


def finite_1d(x, name: str) -> np.ndarray:
    """``x`` flattened to float, refused (one line naming ``name``) when empty or not
    finite: the check of every calibration array of the conformal and risk rules."""
    a = np.asarray(x, dtype=float).reshape(-1)
    if a.size == 0:
        raise ValueError(f"{name} is empty")
    if not np.isfinite(a).all():
        raise ValueError(f"{name} has {int((~np.isfinite(a)).sum())} non-finite value(s)")
    return a


def _abs_errors(errors, name: str) -> np.ndarray:
    return np.abs(finite_1d(errors, name))


def conformal_threshold(errors_cal, alpha: float) -> float:
    """Split-conformal dead-zone threshold (N·m).

    Parameters
    ----------
    errors_cal : array of shape (n,) or sequence of such arrays
        Estimation errors ``τ_h − τ̂_h`` (N·m) on held-out calibration samples (not the
        training samples); a sequence of per-trial arrays is pooled.
    alpha : float
        Miscoverage in (0, 1); the promise is ``P(M_a) >= 1 − alpha`` for a test sample
        exchangeable with the calibration samples.

    Returns
    -------
    float
        The ``ceil((n + 1)(1 − alpha))``-th smallest ``|e_i|`` (the finite-sample
        corrected ``(1 − alpha)`` quantile, ``ceil((n + 1)(1 − alpha)) / n``).
    """
    if isinstance(errors_cal, (list, tuple)):
        errors_cal = np.concatenate([np.asarray(e, float).reshape(-1) for e in errors_cal])
    a = _abs_errors(errors_cal, "errors_cal")
    k = conformal_rank(a.size, alpha)
    return float(np.partition(a, k - 1)[k - 1])


def trial_quantiles(errors_by_trial: Sequence, alpha: float) -> np.ndarray:
    """Per-trial ``(1 − alpha)``-quantiles ``q_j`` of ``|e|``: the smallest t such that at
    least a fraction ``1 − alpha`` of trial j's samples have ``|e| <= t``.

    Parameters
    ----------
    errors_by_trial : sequence of arrays of shape (n_j,)
        Errors (N·m) per calibration trial.

    Returns
    -------
    ndarray of shape (n_trials,)
    """
    alpha = _check_level("alpha", alpha)
    out = []
    for j, e in enumerate(errors_by_trial):
        a = np.sort(_abs_errors(e, f"errors_by_trial[{j}]"))
        r = max(math.ceil(a.size * (1.0 - alpha) - _EPS), 1)
        out.append(a[r - 1])
    return np.asarray(out, dtype=float)


def trial_pac_threshold(errors_by_trial: Sequence, alpha: float, beta: float) -> float:
    """Trial-level (PAC) dead-zone threshold (N·m).

    With calibration trials exchangeable with a new trial (samples inside a trial may be
    dependent), with probability ``>= 1 − beta`` the new trial has at least a fraction
    ``1 − alpha`` of matched samples. See the module docstring for the argument.

    Parameters
    ----------
    errors_by_trial : sequence of arrays of shape (n_j,)
        Errors ``τ_h − τ̂_h`` (N·m) per held-out calibration trial.
    alpha : float
        Allowed fraction of unmatched samples per trial.
    beta : float
        Allowed probability that a trial misses its ``1 − alpha``.

    Raises
    ------
    ValueError
        With fewer than :func:`trials_needed` ``(beta)`` trials.
    """
    beta = _check_level("beta", beta)
    q = trial_quantiles(errors_by_trial, alpha)
    if q.size < trials_needed(beta):
        raise ValueError(f"the trial-level rule with beta {beta:g} needs at least "
                         f"{trials_needed(beta)} calibration trials; got {q.size}")
    k = conformal_rank(q.size, beta)
    return float(np.sort(q)[k - 1])


def matched_scores(tau_hat, tau_h) -> np.ndarray:
    """The smallest dead-zone threshold ``T*`` (N·m) that makes each sample matched:
    ``M_a(T) <=> T >= T*`` for the dead-zone of Eq. (dz) (module docstring).

    Parameters
    ----------
    tau_hat, tau_h : arrays of the same shape
        Estimated and true human torque (N·m).

    Returns
    -------
    ndarray of that shape, ``0 <= T* <= |tau_h - tau_hat|`` (up to a few ulps: T* is
    nudged so that the dead-zone at T* is matched in floating point too).
    """

    p, h = _pair(tau_hat, tau_h, ("tau_hat", "tau_h"))
    same = (p * h) > 0
    ap, ah = np.abs(p), np.abs(h)
    t = np.where(same, np.maximum(ap - ah, 0.0), ap)
    # round-off: make |tau_hat| - T* <= |tau_h| hold in floating point too (a few ulps)
    for _ in range(8):
        bad = same & (np.maximum(ap - t, 0.0) > ah)
        if not bad.any():
            break
        t = np.where(bad, np.nextafter(t, np.inf), t)
    return t


def adaptive_thresholds(errors, alpha: float, *, gamma: float = 0.005,
                        t0: float = 0.0) -> np.ndarray:
    """Adaptive conformal inference (Gibbs & Candès 2021, NeurIPS, Eq. 2) for a stream of
    observed errors (e.g. a transparent phase where τ_h is measured).

    The threshold at step t is the ``1 − alpha_t`` empirical quantile of the past
    ``|e_1..e_{t-1}|`` (``t0`` before any), and ``alpha_{t+1} = alpha_t + gamma (alpha −
    err_t)`` with ``err_t = 1{|e_t| > T_t}``. Their Prop. 4.1 bounds the long-run miss
    rate, ``|mean(err) − alpha| <= (max(alpha_1, 1 − alpha_1) + gamma) / (gamma T)``, for
    any sequence (no exchangeability).

    Parameters
    ----------
    errors : array of shape (n,)
        Errors (N·m) in time order.

    Returns
    -------
    ndarray of shape (n,)
        ``T_t`` used at each step (before seeing ``e_t``).
    """
    alpha = _check_level("alpha", alpha)
    if not gamma > 0:
        raise ValueError(f"gamma ({gamma}) must be positive")
    a = _abs_errors(errors, "errors")
    out = np.empty(a.size)
    past: list[float] = []

    a_t = alpha
    for t, x in enumerate(a):
        if not past or a_t >= 1.0:
            thr = t0 if not past else 0.0
        elif a_t <= 0.0:
            thr = math.inf
        else:
            k = min(max(math.ceil(len(past) * (1.0 - a_t) - _EPS), 1), len(past))
            thr = past[k - 1]
        out[t] = thr
        a_t += gamma * (alpha - float(x > thr))
        bisect.insort(past, float(x))
    return out


__all__ = ["adaptive_thresholds", "conformal_rank", "conformal_threshold", "matched_scores",
           "samples_needed", "trial_pac_threshold", "trial_quantiles", "trials_needed"]
