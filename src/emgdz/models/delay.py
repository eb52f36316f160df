"""The estimation delay of a model, chosen from the features it will run on.

The model estimates τ_h(t) from envelopes up to t − d. For the zero-phase envelopes of
the lab's offline processing, d is the electromechanical delay the lab uses (0.1 s,
reference facts §2; the paper's choice). A zero-phase envelope at t − 0.1 s already
contains EMG from after t − 0.1 s, so that model cannot run online.

For causal envelopes every d >= 0 is causal, and the filter lag (the causal 3 Hz order-5
low-pass has a group delay of about 0.2 s) takes up the electromechanical lead: on five
simulated subjects the measured lead of causal envelopes over the torque is -0.02 to
+0.03 s, against +0.16 to +0.20 s for the zero-phase ones. The lead
of the features over the torque is measured here as the shift that maximises the R² of a
least-squares linear map (with intercept) from the envelopes at t − d to τ(t), pooled
over the training trials and joints (:func:`measure_lead`). The delay is then the
best-fitting d among those the real-time pipeline can release on schedule,
d >= ``min_delay`` (the EMG packet period: an estimate of τ_h(t) must be computed before
tick t, from packets that arrive every 80 ms).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import cast

import numpy as np

log = logging.getLogger("emgdz")


def lag_r2(trials: Sequence, muscles: Sequence[str], kind: str,
           lags: Sequence[int] | np.ndarray) -> np.ndarray:
    """R² (pooled over joints) of the least-squares map envelope(t − d) -> τ(t) (with
    intercept) for each lag d in samples (negative: envelopes from the future), on the
    given trials.

    Every lag is scored on the same τ samples (the support common to all lags). The fit
    is solved from its sufficient statistics: per lag, the centred Gram matrix of the
    shifted envelopes and their cross-products with τ, summed over trials on views (no
    copies), then one small least-squares solve (minimum norm, so a flat channel is
    handled as :func:`numpy.linalg.lstsq` on the full design would), and RSS = TSS −
    cᵀβ. Equal to the full-design ``lstsq`` to rounding (tested to 1e-9 in R²); about
    10× faster on a cohort's trials, where that design has 10⁵-10⁶ rows per lag.

    Parameters
    ----------
    trials : sequence of Trial
        Training trials (reads their envelopes and ``tau``).
    muscles : sequence of str
        The model's muscles, in input order.
    kind : {"zero-phase", "causal"}
        Which envelopes (:meth:`emgdz.data.Trial.envelopes`).
    lags : sequence of int
        The lags d (samples at the trials' rate).

    Returns
    -------
    ndarray of shape (len(lags),)
        R² per lag.

    Raises
    ------
    ValueError
        No trial has 10 samples of common support for the lags.
    """
    lags = [int(d) for d in lags]
    lo, hi = min(lags), max(lags)
    parts = []
    for tr in trials:
        e = np.asarray(tr.select_muscles(muscles, kind), dtype=float)
        y = np.asarray(tr.tau, dtype=float)
        # common support for every lag, so each lag is scored on the same τ samples
        t0, t1 = max(hi, 0), e.shape[0] + min(lo, 0)
        if t1 - t0 >= 10:
            parts.append((e, y[t0:t1], t0, t1))
    if not parts:
        raise ValueError(f"trials are too short for lags {lo}..{hi} samples")
    n = sum(y.shape[0] for _, y, _, _ in parts)
    # parts is not empty (checked above): the sum is an array, not the start value 0
    y_mean = cast(np.ndarray, sum(y.sum(axis=0) for _, y, _, _ in parts) / n)
    tss = sum(((y - y_mean) ** 2).sum() for _, y, _, _ in parts)
    m = parts[0][0].shape[1]
    out = np.empty(len(lags))
    for i, d in enumerate(lags):
        G = np.zeros((m, m))
        B = np.zeros((m, y_mean.shape[0]))
        s = np.zeros(m)
        for e, y, t0, t1 in parts:
            v = e[t0 - d: t1 - d]
            G += v.T @ v
            B += v.T @ (y - y_mean)
            s += v.sum(axis=0)
        mu = s / n
        C = G - n * np.outer(mu, mu)            # centred: the intercept is fitted
        beta, *_ = np.linalg.lstsq(C, B, rcond=None)
        out[i] = 1.0 - float((tss - (B * beta).sum()) / tss)
    return out


def measure_lead(trials: Sequence, muscles: Sequence[str], kind: str, *, fs: float,
                 max_lead: float = 0.3) -> dict:
    """The lead (s) of the envelopes over the torque: argmax of :func:`lag_r2` over
    shifts in [−max_lead, max_lead] (positive: the envelopes lead).

    Parameters
    ----------
    trials : sequence of Trial
        Training trials (reads their envelopes and ``tau``).
    muscles : sequence of str
        The model's muscles, in input order.
    kind : {"zero-phase", "causal"}
        Which envelopes (:meth:`emgdz.data.Trial.envelopes`).
    fs : float
        The trials' sampling rate (Hz).
    max_lead : float
        Largest shift tried either way (s).

    Returns
    -------
    dict
        ``lead_s`` (s), ``lags`` (ndarray of int, samples) and ``r2`` (R² per lag).

    Raises
    ------
    ValueError
        As :func:`lag_r2`.
    """
    m = int(round(max_lead * fs))
    lags = np.arange(-m, m + 1)
    r2 = lag_r2(trials, muscles, kind, lags)
    best = int(lags[int(np.argmax(r2))])
    return {"lead_s": best / fs, "lags": lags, "r2": r2}


def resolve_delay(cfg, kind: str, trials: Sequence, muscles: Sequence[str], fs: float
                  ) -> tuple[float, dict]:
    """The delay (s) for a model of config ``cfg`` on envelopes of ``kind``, and what was
    measured: ``{"rule", "lead_s", "delay_s", "r2_at_delay"}``.

    ``zero-phase``: ``cfg.delay`` (the paper's 0.1 s). ``causal``: ``cfg.causal_delay`` when
    it is a number, else (``"auto"``) the best lag >= ``cfg.min_delay``.

    Parameters
    ----------
    cfg : ModelConfig
        Reads ``delay``, ``causal_delay``, ``min_delay`` and ``max_lead`` (s).
    kind : {"zero-phase", "causal"}
        The envelopes the model runs on.
    trials : sequence of Trial
        Training trials (reads their envelopes and ``tau``).
    muscles : sequence of str
        The model's muscles, in input order.
    fs : float
        The trials' sampling rate (Hz).

    Returns
    -------
    delay : float
        The delay (s); for ``"auto"`` a multiple of ``1 / fs``, at most 0.5 s.
    info : dict
        What was measured (``r2_at_lead`` too for ``"auto"``).

    Raises
    ------
    ValueError
        ``causal_delay`` is neither ``"auto"`` nor a number >= 0, ``min_delay`` leaves no
        lag to choose, or as :func:`lag_r2`.
    """
    if kind == "zero-phase":
        return float(cfg.delay), {"rule": "config (zero-phase: the lab's electromechanical "
                                          "delay)", "delay_s": float(cfg.delay)}
    if cfg.causal_delay != "auto":
        d = float(cfg.causal_delay)
        if not (np.isfinite(d) and d >= 0):
            raise ValueError(f"causal_delay ({cfg.causal_delay}) must be 'auto' or a delay "
                             "in seconds >= 0")
        return d, {"rule": "config", "delay_s": d}
    meas = measure_lead(trials, muscles, kind, fs=fs, max_lead=cfg.max_lead)
    lags, r2 = meas["lags"], meas["r2"]
    d_min = int(np.ceil(cfg.min_delay * fs - 1e-9))
    ok = (lags >= d_min) & (lags <= int(round(0.5 * fs)))    # checkpoints allow <= 0.5 s
    if not ok.any():
        raise ValueError(f"min_delay ({cfg.min_delay} s) exceeds max_lead ({cfg.max_lead} s)")
    i = int(np.flatnonzero(ok)[np.argmax(r2[ok])])
    d = int(lags[i]) / fs
    info = {"rule": f"auto: best linear-fit lag >= min_delay {cfg.min_delay:g} s",
            "lead_s": float(meas["lead_s"]), "delay_s": d, "r2_at_delay": float(r2[i]),
            "r2_at_lead": float(r2.max())}
    log.debug("causal features lead the torque by %.2f s (R² %.3f); delay %.2f s (R² %.3f)",
              meas["lead_s"], r2.max(), d, r2[i])
    return d, info


__all__ = ["lag_r2", "measure_lead", "resolve_delay"]
