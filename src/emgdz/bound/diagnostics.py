"""Tests of Theorem 1's and Proposition 1's premises on estimation errors.

Theorem 1 (T_dz = 2 L_B* => P(M_a) >= P_B* = 0.89) assumes the error e = τ_h − τ̂_h is
zero-mean Gaussian; Proposition 1 (L_test <= L_B(k) with probability >= 1 − δ, Eq. LB)
assumes the n samples it is computed on are i.i.d. EMG-driven torque errors are sampled
at 100 Hz from smooth signals, so neighbouring samples are strongly dependent. This
module measures, for one error series (possibly several trials, ``segments``):

* the mean and a 95 % interval that accounts for autocorrelation (σ / sqrt(n_eff));
* normality: D'Agostino-Pearson (``scipy.stats.normaltest``) on the series thinned to
  roughly independent samples (every ``ceil(n / n_eff)``-th sample, per trial), skewness
  and excess kurtosis of the whole series;
* the autocorrelation function (pooled over trials, each trial's ACF computed by FFT
  about the pooled mean and weighted by its length), its lag-1 value and its first zero
  crossing;
* the effective sample size by **Geyer's initial positive sequence** estimator (Geyer
  1992, Stat. Sci. 7:473, Sec. 3.3): τ_int = −1 + 2 Σ_m Γ_m with Γ_m = ρ(2m) + ρ(2m+1),
  summed while Γ_m > 0 and made monotone (initial monotone sequence); n_eff = n / τ_int.

:func:`premises` turns these into the three yes/no statements the report prints.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import stats

#: Estimator named in every result.
N_EFF_ESTIMATOR = "geyer-initial-monotone-sequence"


def _segments(e: np.ndarray, segments: Sequence[int] | None) -> list[np.ndarray]:
    if segments is None:
        return [e]
    segments = [int(s) for s in segments]
    if sum(segments) != e.size or any(s < 1 for s in segments):
        raise ValueError(f"segments {segments} must be positive and sum to the number of "
                         f"errors ({e.size})")
    return np.split(e, np.cumsum(segments)[:-1])


def acf(errors, *, segments: Sequence[int] | None = None, max_lag: int = 200) -> np.ndarray:
    """Autocorrelation ρ(0..max_lag) of an error series, pooled over ``segments`` (trial
    lengths); each trial contributes lag products within itself only, and every lag is
    normalised by the same total (the biased estimator, |ρ| <= 1).

    Parameters
    ----------
    errors : array of shape (n,)
        The series in time order (n >= 2, finite; trials concatenated), e.g. errors in N·m.
    segments : sequence of int, optional
        Trial lengths, positive and summing to n; default: one segment (the whole series).
    max_lag : int
        Largest lag (samples); lags beyond a trial's length contribute nothing.

    Returns
    -------
    rho : ndarray of shape (max_lag + 1,), rho[0] = 1
        All zeros after lag 0 for a constant series.

    Raises
    ------
    ValueError
        Fewer than 2 samples, non-finite values, or ``segments`` not positive or not
        summing to n.
    """
    e = np.asarray(errors, dtype=float).reshape(-1)
    if e.size < 2:
        raise ValueError(f"errors must have at least 2 samples, got {e.size}")
    if not np.isfinite(e).all():
        raise ValueError("errors must be finite")
    mu = e.mean()
    max_lag = int(max_lag)
    num = np.zeros(max_lag + 1)
    for seg in _segments(e, segments):
        x = seg - mu
        n = x.size
        L = min(max_lag, n - 1)
        size = 1 << int(2 * n - 1).bit_length()
        f = np.fft.rfft(x, size)
        c = np.fft.irfft(f * np.conj(f), size)[: L + 1]
        num[: L + 1] += c
    if num[0] <= 0:
        out = np.zeros(max_lag + 1)
        out[0] = 1.0
        return out
    # the standard (biased) estimator: every lag's sum over the same total count, so the
    # ACF is positive semi-definite and |rho| <= 1 (dividing lag k by its own count n - k
    # inflates the long lags that Geyer's sum reads)
    return num / num[0]


def geyer_tau(rho: np.ndarray) -> float:
    """Integrated autocorrelation time τ_int = n / n_eff from an ACF (Geyer's initial
    monotone sequence). ``rho`` must reach far enough for the pair sums to turn
    non-positive; if it does not, the sum over the lags given is a lower bound (warned
    by ``truncated`` in :func:`effective_sample_size`).

    Parameters
    ----------
    rho : array of shape (L + 1,)
        Autocorrelations at lags 0..L (``rho[0] = 1``), e.g. from :func:`acf`.

    Returns
    -------
    float
        τ_int (in samples), at least ``1 / (L + 1)``.
    """
    rho = np.asarray(rho, dtype=float)
    m = (rho.size) // 2
    gam = rho[0: 2 * m: 2] + rho[1: 2 * m: 2]
    pos = np.flatnonzero(gam <= 0)
    k = int(pos[0]) if pos.size else gam.size
    g = np.minimum.accumulate(gam[:k]) if k else gam[:0]
    return float(max(-1.0 + 2.0 * g.sum(), 1.0 / max(rho.size, 1)))


def effective_sample_size(errors, *, segments: Sequence[int] | None = None,
                          max_lag: int | None = None) -> tuple[float, float, bool]:
    """(n_eff, τ_int, truncated): Geyer's estimator on the pooled ACF. ``max_lag``
    defaults to min(n − 1, 2000).

    Parameters
    ----------
    errors : array of shape (n,)
        The series in time order (trials concatenated), e.g. errors τ_h − τ̂_h (N·m).
    segments : sequence of int, optional
        Trial lengths summing to n (lags never cross a trial); default: one segment.
    max_lag : int, optional
        Largest lag of the ACF (samples); default ``min(n_longest − 1, 2000)`` with
        n_longest the longest segment.

    Returns
    -------
    n_eff : float
        Effective sample size ``n / τ_int``, at most n.
    tau_int : float
        Integrated autocorrelation time (samples, :func:`geyer_tau`).
    truncated : bool
        The ACF's pair sums never turned non-positive within ``max_lag``: τ_int is then a
        lower bound (n_eff an upper one).

    Raises
    ------
    ValueError
        As :func:`acf`.
    """
    e = np.asarray(errors, dtype=float).reshape(-1)
    segs = _segments(e, segments)
    L = max_lag or min(max(s.size for s in segs) - 1, 2000)
    rho = acf(e, segments=segments, max_lag=L)
    tau = geyer_tau(rho)
    m = rho.size // 2
    gam = rho[0: 2 * m: 2] + rho[1: 2 * m: 2]
    truncated = bool(not (gam <= 0).any())
    tau = max(tau, 1e-12)
    return float(min(e.size, e.size / tau)), tau, truncated


def error_diagnostics(errors, *, fs: float, segments: Sequence[int] | None = None,
                      acf_seconds: float = 2.0, alpha: float = 0.05) -> dict:
    """Premise diagnostics of one error series e = τ_h − τ̂_h (N·m).

    Parameters
    ----------
    errors : array of shape (n,)
        Errors in time order (trials concatenated).
    fs : float
        Sampling rate (Hz) of the series, for lags in seconds.
    segments : sequence of int, optional
        Trial lengths (the series is their concatenation); lags never cross a trial.
    acf_seconds : float
        Length of the ACF returned (s).
    alpha : float
        Level of the normality test and of the white-noise band for lag 1.

    Returns
    -------
    dict
        ``n, mean, mean_ci95 (lo, hi), std, skewness, excess_kurtosis, n_eff, tau_int,
        n_eff_estimator, n_eff_truncated, acf_lag1, acf_first_zero_s, thin, n_thinned,
        normaltest_p_thinned, acf`` (list, lags 0..acf_seconds·fs).
    """
    e = np.asarray(errors, dtype=float).reshape(-1)
    if e.size < 8:
        raise ValueError(f"errors must have at least 8 samples, got {e.size}")
    if not np.isfinite(e).all():
        raise ValueError("errors must be finite")
    if not (np.isfinite(fs) and fs > 0):
        raise ValueError(f"fs ({fs}) must be a positive number")
    n_eff, tau, truncated = effective_sample_size(e, segments=segments)
    sd = float(e.std(ddof=1))
    half = 1.96 * sd / math.sqrt(max(n_eff, 1.0))
    L = int(round(acf_seconds * fs))
    segs = _segments(e, segments)
    rho_long = acf(e, segments=segments, max_lag=min(max(s.size for s in segs) - 1,
                                                    max(L, 2000)))
    zero = np.flatnonzero(rho_long <= 0)
    thin = max(1, int(math.ceil(e.size / max(n_eff, 1.0))))
    thinned = np.concatenate([s[::thin] for s in segs])
    p_norm = float(stats.normaltest(thinned).pvalue) if thinned.size >= 20 else float("nan")
    return {
        "n": int(e.size), "mean": float(e.mean()),
        "mean_ci95": [float(e.mean() - half), float(e.mean() + half)],
        "std": sd, "skewness": float(stats.skew(e)),
        "excess_kurtosis": float(stats.kurtosis(e)),
        "n_eff": float(n_eff), "tau_int": float(tau), "n_eff_estimator": N_EFF_ESTIMATOR,
        "n_eff_truncated": truncated,
        "acf_lag1": float(rho_long[1]) if rho_long.size > 1 else float("nan"),
        "acf_first_zero_s": float(zero[0] / fs) if zero.size else float("nan"),
        "thin": thin, "n_thinned": int(thinned.size), "normaltest_p_thinned": p_norm,
        "alpha": float(alpha),
        "acf": rho_long[: L + 1].tolist(),
    }


def premises(diag: dict) -> dict:
    """Which premises of Theorem 1 / Proposition 1 the diagnostics support.

    * ``zero_mean``: the autocorrelation-aware 95 % interval of the mean contains 0;
    * ``gaussian``: D'Agostino-Pearson on the thinned series does not reject at α
      (``None``: not tested, fewer than 20 thinned samples);
    * ``independent``: lag-1 autocorrelation inside the white-noise band ±1.96/sqrt(n)
      (i.e. the samples could be i.i.d.), equivalently n_eff close to n.

    Parameters
    ----------
    diag : dict
        The result of :func:`error_diagnostics` (reads ``mean_ci95``,
        ``normaltest_p_thinned``, ``n``, ``acf_lag1`` and ``alpha``, default 0.05).

    Returns
    -------
    dict
        ``{"zero_mean": bool, "gaussian": bool or None, "independent": bool}``.
    """
    lo, hi = diag["mean_ci95"]
    p = diag["normaltest_p_thinned"]
    band = 1.96 / math.sqrt(diag["n"])
    gaussian = None if p is None or not np.isfinite(p) else bool(p >= diag.get("alpha", 0.05))
    return {"zero_mean": bool(lo <= 0.0 <= hi), "gaussian": gaussian,
            "independent": bool(abs(diag["acf_lag1"]) <= band)}


__all__ = ["N_EFF_ESTIMATOR", "acf", "effective_sample_size", "error_diagnostics",
           "geyer_tau", "premises"]
