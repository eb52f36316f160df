"""Assistance metrics (paper Sec. II-B and III-A-3).

Events, per sample, between the desired interaction torque τ_r and the human torque τ_h:

* M_a (matched):    τ_r·τ_h >= 0 and |τ_r| <= |τ_h|
* R_a (reversed):   τ_r·τ_h < 0
* E_a (excessive):  τ_r·τ_h >= 0 and |τ_r| > |τ_h|

P(M_a) = n_{M_a} / n_test (Eq. calculate Pma); PCI (Eq. PCI) is |τ_r| on M_a, −|τ_r| on R_a
and −|τ_r − τ_h| on E_a; L_test is the mean absolute error.
"""

from __future__ import annotations

import numpy as np
from scipy import signal, stats

MATCHED, REVERSED, EXCESSIVE = 0, 1, 2
EVENT_NAMES = ("M_a", "R_a", "E_a")


def _pair(tau_r, tau_h, names: tuple[str, str] = ("tau_r", "tau_h")
          ) -> tuple[np.ndarray, np.ndarray]:
    """Two torque arrays of one shape, finite, as float (``names`` for the messages)."""
    r = np.asarray(tau_r, dtype=float)
    h = np.asarray(tau_h, dtype=float)
    a, b = names
    if r.shape != h.shape:
        raise ValueError(f"{a} {r.shape} and {b} {h.shape} must have the same shape")
    if not (np.isfinite(r).all() and np.isfinite(h).all()):
        raise ValueError(f"{a} and {b} must be finite")
    return r, h


def assistance_events(tau_r, tau_h) -> np.ndarray:
    """Event code per sample: 0 = M_a, 1 = R_a, 2 = E_a (same shape as the inputs).

    Parameters
    ----------
    tau_r : array of shape (n,) or (n, n_joints)
        Desired interaction torque τ_r (N·m).
    tau_h : array of the same shape
        Human torque τ_h (N·m).

    Returns
    -------
    ndarray of int8, of the inputs' shape
        :data:`MATCHED`, :data:`REVERSED` or :data:`EXCESSIVE` per sample.

    Raises
    ------
    ValueError
        The inputs differ in shape or are not finite.
    """
    r, h = _pair(tau_r, tau_h)
    prod = r * h
    ev = np.full(r.shape, EXCESSIVE, dtype=np.int8)
    ev[(prod >= 0) & (np.abs(r) <= np.abs(h))] = MATCHED
    ev[prod < 0] = REVERSED
    return ev


def _prob(code, tau_r, tau_h, axis):
    return (assistance_events(tau_r, tau_h) == code).mean(axis=axis)


def matched_probability(tau_r, tau_h, axis=0):
    """P(M_a) (Eq. calculate Pma), per joint for inputs of shape (n, n_joints).

    Parameters
    ----------
    tau_r : array of shape (n,) or (n, n_joints)
        Desired interaction torque τ_r (N·m).
    tau_h : array of the same shape
        Human torque τ_h (N·m).
    axis : int or None
        Axis the probability is taken over (default 0: per joint; None: all samples).

    Returns
    -------
    float or ndarray
        The fraction of samples in M_a (matched), in [0, 1]; of shape (n_joints,)
        for 2-D inputs with ``axis=0``.

    Raises
    ------
    ValueError
        The inputs differ in shape or are not finite.
    """
    return _prob(MATCHED, tau_r, tau_h, axis)


def reversed_probability(tau_r, tau_h, axis=0):
    """P(R_a).

    Parameters
    ----------
    tau_r : array of shape (n,) or (n, n_joints)
        Desired interaction torque τ_r (N·m).
    tau_h : array of the same shape
        Human torque τ_h (N·m).
    axis : int or None
        Axis the probability is taken over (default 0: per joint; None: all samples).

    Returns
    -------
    float or ndarray
        The fraction of samples in R_a (reversed), in [0, 1]; of shape (n_joints,)
        for 2-D inputs with ``axis=0``.

    Raises
    ------
    ValueError
        The inputs differ in shape or are not finite.
    """
    return _prob(REVERSED, tau_r, tau_h, axis)


def excessive_probability(tau_r, tau_h, axis=0):
    """P(E_a).

    Parameters
    ----------
    tau_r : array of shape (n,) or (n, n_joints)
        Desired interaction torque τ_r (N·m).
    tau_h : array of the same shape
        Human torque τ_h (N·m).
    axis : int or None
        Axis the probability is taken over (default 0: per joint; None: all samples).

    Returns
    -------
    float or ndarray
        The fraction of samples in E_a (excessive), in [0, 1]; of shape (n_joints,)
        for 2-D inputs with ``axis=0``.

    Raises
    ------
    ValueError
        The inputs differ in shape or are not finite.
    """
    return _prob(EXCESSIVE, tau_r, tau_h, axis)


def pci(tau_r, tau_h, *, mean: bool = False, axis=0):
    """Positive contribution index, Eq. (PCI): per sample, or its mean with ``mean=True``.

    Parameters
    ----------
    tau_r : array of shape (n,) or (n, n_joints)
        Desired interaction torque τ_r (N·m).
    tau_h : array of the same shape
        Human torque τ_h (N·m).
    mean : bool
        Return the mean over ``axis`` instead of the per-sample values.
    axis : int or None
        Axis of the mean (default 0: per joint; None: all samples).

    Returns
    -------
    ndarray or float
        PCI (N·m): per sample (the inputs' shape), or its mean.

    Raises
    ------
    ValueError
        The inputs differ in shape or are not finite.
    """
    r, h = _pair(tau_r, tau_h)
    ev = assistance_events(r, h)
    out = np.where(ev == MATCHED, np.abs(r), np.where(ev == REVERSED, -np.abs(r),
                                                       -np.abs(r - h)))
    return out.mean(axis=axis) if mean else out


def assistance_given(tau_r, tau_h) -> dict:
    """What the assistance leaves, beside its safety (P(M_a) counts τ_r = 0 as matched).

    For inputs of shape (n,) or (n, n_joints), per joint:

    * ``frac_zero``: fraction of samples with τ_r = 0 (no assistance);
    * ``mean_abs_tau_r``: mean |τ_r| (N·m);
    * ``matched_ratio``: mean |τ_r| / |τ_h| over matched samples with τ_h ≠ 0 (the share
      of the human's torque the robot provides when it helps correctly; 0 when none);
    * ``pci``: mean PCI (N·m, Eq. PCI).

    Values are floats (1-D input) or lists (one per joint).

    Parameters
    ----------
    tau_r : array of shape (n,) or (n, n_joints)
        Desired interaction torque τ_r (N·m).
    tau_h : array of the same shape
        Human torque τ_h (N·m).

    Returns
    -------
    dict
        ``{"frac_zero", "mean_abs_tau_r", "matched_ratio", "pci"}`` as above.

    Raises
    ------
    ValueError
        The inputs differ in shape or are not finite.
    """
    r, h = _pair(tau_r, tau_h)
    one = r.ndim == 1
    r2, h2 = (r[:, None], h[:, None]) if one else (r, h)
    ev = assistance_events(r2, h2)
    m = (ev == MATCHED) & (h2 != 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(m, np.abs(r2) / np.where(h2 != 0, np.abs(h2), 1.0), 0.0)
    cnt = m.sum(axis=0)
    out = {"frac_zero": (r2 == 0).mean(axis=0),
           "mean_abs_tau_r": np.abs(r2).mean(axis=0),
           "matched_ratio": np.where(cnt > 0, ratio.sum(axis=0) / np.maximum(cnt, 1), 0.0),
           "pci": pci(r2, h2, mean=True)}
    return {k: (float(v[0]) if one else [float(x) for x in v]) for k, v in out.items()}


def l_test(tau_hat, tau_h, axis=0):
    """Test error: mean absolute error (N·m).

    Parameters
    ----------
    tau_hat : array of shape (n,) or (n, n_joints)
        Estimated human torque τ̂_h (N·m).
    tau_h : array of the same shape
        Measured human torque τ_h (N·m).
    axis : int or None
        Axis of the mean (default 0: per joint; None: all samples).

    Returns
    -------
    float or ndarray
        L_test (N·m), of shape (n_joints,) for 2-D inputs with ``axis=0``.

    Raises
    ------
    ValueError
        The inputs differ in shape or are not finite.
    """
    p, h = _pair(tau_hat, tau_h)
    return np.abs(h - p).mean(axis=axis)


def error_summary(tau_hat, tau_h) -> dict:
    """Mean, std, skewness, excess kurtosis and a normality test (D'Agostino-Pearson) of
    the estimation error τ_h − τ̂_h (1-D inputs).

    Parameters
    ----------
    tau_hat : array of shape (n,) or (n, n_joints)
        Estimated human torque τ̂_h (N·m).
    tau_h : array of the same shape
        Measured human torque τ_h (N·m). (inputs of other shapes are flattened).

    Returns
    -------
    dict
        ``mean, std`` (N·m), ``skewness, kurtosis`` (excess), ``n``; with at least 20
        samples also ``normaltest_stat, normaltest_p``.

    Raises
    ------
    ValueError
        The inputs differ in shape or are not finite.
    """
    p, h = _pair(tau_hat, tau_h)
    e = (h - p).reshape(-1)
    out = {"mean": float(e.mean()), "std": float(e.std(ddof=1)),
           "skewness": float(stats.skew(e)), "kurtosis": float(stats.kurtosis(e)),
           "n": int(e.size)}
    if e.size >= 20:
        res = stats.normaltest(e)
        out.update(normaltest_stat=float(res.statistic), normaltest_p=float(res.pvalue))
    return out


def _smooth(p, fs: float, cutoff: float | None) -> np.ndarray:
    """Zero-phase 4th-order Butterworth low-pass of a path (no-op for ``cutoff=None``)."""

    p = np.asarray(p, dtype=float)
    if cutoff:
        p = signal.sosfiltfilt(signal.butter(4, cutoff, fs=fs, output="sos"), p, axis=0)
    return p


def isj(p, fs: float, *, cutoff: float | None = 6.0) -> float:
    """Integrated squared jerk ∫ ||d³p/dt³||² dt of a path p of shape (n, dims) (m²/s⁵),
    after a zero-phase low-pass at ``cutoff`` Hz (the usual 6 Hz of motion capture).

    Parameters
    ----------
    p : array of shape (n,) or (n, dims)
        Path positions sampled at ``fs`` (e.g. m).
    fs : float
        Sampling rate (Hz).
    cutoff : float or None
        Cutoff (Hz) of the zero-phase 4th-order Butterworth low-pass applied first; None or
        0: no filtering.

    Returns
    -------
    float
        The integral (unit of p squared per s⁵; m²/s⁵ for a path in m).
    """
    j = _smooth(p, fs, cutoff)
    for _ in range(3):
        j = np.gradient(j, 1.0 / fs, axis=0)
    return float((j ** 2).sum() / fs)


def ldlj(p, fs: float, *, cutoff: float | None = 6.0) -> float:
    """Log dimensionless jerk, −ln(D³ / v_peak² ∫ ||d³p/dt³||² dt) (Hogan & Sternad 2009);
    higher (less negative) is smoother.

    Parameters
    ----------
    p : array of shape (n,) or (n, dims)
        Path positions sampled at ``fs`` (e.g. m).
    fs : float
        Sampling rate (Hz).
    cutoff : float or None
        Cutoff (Hz) of the zero-phase 4th-order Butterworth low-pass applied first; None or
        0: no filtering.

    Returns
    -------
    float
        LDLJ (dimensionless), with D = n / fs (s); NaN for a path that never moves.
    """
    p = _smooth(p, fs, cutoff)
    v = np.gradient(p, 1.0 / fs, axis=0)
    vpeak = float(np.sqrt((v ** 2).sum(axis=1)).max())
    if vpeak <= 0:
        return float("nan")
    dur = p.shape[0] / fs
    return float(-np.log(dur ** 3 / vpeak ** 2 * isj(p, fs, cutoff=None)))
