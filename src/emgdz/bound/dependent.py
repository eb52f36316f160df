"""Dependence-aware versions of the generalisation bound, Eq. (LB).

Proposition 1 (Appendix A) needs the n training samples to be i.i.d.; consecutive 100-Hz
samples of a trial are not. Two replacements, both keeping the head ``a(k*)`` and the
constants C, R, delta of Eq. (LB):

* **effective sample size** (:func:`l_b_ess`): Eq. (LB) with n replaced by
  ``n_eff = sum_j n_j / tau_j``, ``tau_j`` the integrated autocorrelation time of trial j's
  training losses ``|v_i(k*)|`` by Geyer's initial positive sequence estimator (Geyer 1992,
  Stat. Sci. 7:473, Sec. 3.3). This is the blocking argument for stationary beta-mixing
  sequences (Yu 1994, Ann. Probab. 22:94, Lemma 4.1; Mohri & Rostamizadeh 2010, JMLR
  11:789, Prop. 2 / Thm. 2): with blocks long enough to be nearly independent the bound
  holds with n replaced by the number of independent blocks, *plus* a mixing term
  ``(mu − 1) beta(a)`` added to delta. Here the block length is set by the estimated
  tau_j and the mixing term is **assumed negligible**; neither is certified, so this is a
  plug-in (heuristic) correction, not a theorem.
* **independent trials as blocks** (:func:`l_b_trials`): if the m training trials are
  i.i.d. draws (samples inside a trial arbitrarily dependent), the per-trial mean loss
  ``l_j(a) = 1/n_j sum_i |a^T h_ji − y_ji|`` is an i.i.d. sample in ``[0, R]``, and the
  standard Rademacher bound (Mohri, Rostamizadeh & Talwalkar 2018, Thm. 3.3) holds over
  trials. ``l_j`` is ``1/sqrt(n_j)``-Lipschitz in the vector ``(a^T h_ji)_i`` (Euclidean),
  so Maurer's vector contraction (Maurer 2016, ALT, Cor. 1) and ``E sup_{||b||<=A}
  sum sigma_ji b^T h_ji <= A C sqrt(N)`` give a complexity
  ``R_m <= sqrt(2) C ||a|| sqrt(N / n_min) / m``, ``N = sum_j n_j``. With probability
  ``>= 1 − delta`` over the trials::

      E_trial[l(a)] <= 1/m sum_j l_j(a) + 2 sqrt(2) C ||a|| sqrt(N/n_min) / m
                       + 3 R sqrt(log(2/delta) / (2 m))

  This is a theorem under its premises (independent, identically distributed trials;
  ``R >= |error|``; like Appendix A it treats ``||a(k*)||`` as the class radius), and with
  m = 3 training trials it is loose.

Either bound, used as ``L_B*`` in Theorem 1 (``T_dz = 2 L_B``), still needs zero-mean
Gaussian errors for ``P(M_a) >= 0.89``; it removes the independence premise only.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from emgdz.bound.retrain import l_b


def integrated_autocorrelation_time(x) -> float:
    """Geyer's initial positive sequence estimate of ``tau = 1 + 2 sum_k rho_k``.

    Parameters
    ----------
    x : array of shape (n,)
        One stationary series (n >= 4).

    Returns
    -------
    float
        tau >= 1 (capped below at 1: a negatively correlated series is not credited with
        more than n independent samples), ``inf``-free; a constant series returns 1.
    """
    x = np.asarray(x, dtype=float).reshape(-1)
    n = x.size
    if n < 4:
        raise ValueError(f"x needs at least 4 samples for an autocorrelation time, got {n}")
    if not np.isfinite(x).all():
        raise ValueError("x has non-finite values")
    d = x - x.mean()
    g0 = float(d @ d) / n
    if g0 <= 0:
        return 1.0
    m = 1 << (2 * n - 1).bit_length()
    f = np.fft.rfft(d, m)
    acov = np.fft.irfft(f * np.conj(f), m)[:n] / n            # biased, as Geyer's
    pairs = acov[: 2 * (n // 2)].reshape(-1, 2).sum(axis=1)   # Gamma_k = g_2k + g_2k+1
    neg = np.flatnonzero(pairs <= 0)
    K = int(neg[0]) if neg.size else pairs.size
    gam = np.minimum.accumulate(pairs[:K]) if K else pairs[:0]  # initial monotone
    tau = (-g0 + 2.0 * float(gam.sum())) / g0
    return max(tau, 1.0)


def effective_sample_size(series: Sequence) -> tuple[float, list[float]]:
    """``n_eff = sum_j n_j / tau_j`` over independent series (one per trial).

    Parameters
    ----------
    series : sequence of arrays of shape (n_j,)
        One stationary series per trial (n_j >= 4 each), e.g. the training losses
        ``|v_i(k*)|`` (N·m); ``tau_j`` by :func:`integrated_autocorrelation_time`.

    Returns
    -------
    (float, list of float)
        n_eff and the per-series effective sizes.

    Raises
    ------
    ValueError
        ``series`` is empty, or a series has fewer than 4 samples or non-finite values.
    """
    per = [float(np.asarray(s).size) / integrated_autocorrelation_time(s) for s in series]
    if not per:
        raise ValueError("at least one series is needed")
    return float(sum(per)), per


def l_b_ess(mae: float, norm_a: float, *, C: float, R: float, delta: float,
            n_eff: float) -> float:
    """Eq. (LB) with n replaced by the effective sample size ``n_eff`` (see the module
    docstring: a plug-in blocking correction, the mixing term assumed negligible).

    Parameters
    ----------
    mae : float
        Mean absolute training error ``1/n sum_i |v_i(k*)|`` (N·m).
    norm_a : float
        ``||a(k*)||``, the norm of the head.
    C : float
        ``max_i ||h_i||`` over the training features.
    R : float
        Bound on the loss ``|f_h(h) − y|`` (N·m).
    delta : float
        Confidence: the bound holds with probability at least ``1 − delta``.
    n_eff : float
        Effective sample size (> 0), e.g. from :func:`effective_sample_size`.

    Returns
    -------
    float
        The bound (N·m).

    Raises
    ------
    ValueError
        ``n_eff`` is not positive.
    """
    if not n_eff > 0:
        raise ValueError(f"n_eff ({n_eff}) must be positive")
    return float(l_b(mae, norm_a, C=C, R=R, n=n_eff, delta=delta))


def l_b_trials(trial_mae: Sequence[float], trial_sizes: Sequence[int], norm_a: float, *,
               C: float, R: float, delta: float) -> float:
    """The bound over independent trials (module docstring), in N·m.

    Parameters
    ----------
    trial_mae : sequence of float
        Mean absolute training error per trial at k* (N·m).
    trial_sizes : sequence of int
        Samples per trial.
    """
    mae = np.asarray(trial_mae, dtype=float)
    sizes = np.asarray(trial_sizes, dtype=float)
    if mae.size == 0 or mae.shape != sizes.shape or np.any(sizes < 1):
        raise ValueError(f"trial_mae ({mae.size}) and trial_sizes ({sizes.size}) must be "
                         "non-empty, of equal length, sizes >= 1")
    if not 0 < delta < 1:
        raise ValueError(f"delta ({delta}) must be in (0, 1)")
    m = mae.size
    comp = 2.0 * math.sqrt(2.0) * C * norm_a * math.sqrt(sizes.sum() / sizes.min()) / m
    conc = 3.0 * R * math.sqrt(math.log(2.0 / delta) / (2.0 * m))
    return float(mae.mean() + comp + conc)


__all__ = ["effective_sample_size", "integrated_autocorrelation_time", "l_b_ess",
           "l_b_trials"]
