"""The estimation delay follows from the features: zero-phase keeps the lab's 0.1 s;
causal picks the best-fitting lag that the real-time pipeline can release on time."""

import numpy as np
import pytest

from emgdz.data import Trial
from emgdz.models import model_config
from emgdz.models.delay import measure_lead, resolve_delay


def lead_trials(lead_samples: int, n=1500, seed=0):
    """Torque(t) = W · env(t − lead): envelopes lead the torque by ``lead`` samples
    (negative: they lag it, as causal envelopes do)."""
    rng = np.random.default_rng(seed)
    from scipy.signal import butter, sosfiltfilt

    w = rng.normal(size=(8, 2))
    out = []
    for k in range(3):
        e = np.abs(sosfiltfilt(butter(2, 1.5, fs=100.0, output="sos"),
                               rng.normal(size=(n + 80, 8)), axis=0))
        tau = np.roll(e, lead_samples, axis=0) @ w + 0.01 * rng.normal(size=(n + 80, 2))
        sl = slice(40, 40 + n)
        out.append(Trial(emg=e[sl], q=np.zeros((n, 2)), dq=np.zeros((n, 2)), tau=tau[sl],
                         time=np.arange(n) / 100.0, fs=100.0, name=f"T{k}",
                         emg_causal=e[sl]))
    return out


@pytest.mark.parametrize("lead", [15, -10])
def test_measured_lead_recovers_the_shift(lead):
    trials = lead_trials(lead)
    meas = measure_lead(trials, trials[0].muscles, "causal", fs=100.0)
    assert meas["lead_s"] == pytest.approx(lead / 100.0)


def test_causal_delay_is_the_best_lag_the_pipeline_allows():
    cfg = model_config("mvlr")
    d, info = resolve_delay(cfg, "causal", lead_trials(15), lead_trials(15)[0].muscles, 100.0)
    assert d == pytest.approx(0.15) and info["lead_s"] == pytest.approx(0.15)
    # envelopes lagging the torque: the best causal choice is the least allowed delay
    d, info = resolve_delay(cfg, "causal", lead_trials(-10), lead_trials(-10)[0].muscles,
                            100.0)
    assert d == pytest.approx(cfg.min_delay) and info["lead_s"] == pytest.approx(-0.10)
    d, _ = resolve_delay(cfg, "zero-phase", lead_trials(-10), lead_trials(-10)[0].muscles,
                         100.0)
    assert d == pytest.approx(0.1)
    fixed = model_config("mvlr", causal_delay=0.12)
    assert resolve_delay(fixed, "causal", lead_trials(0), lead_trials(0)[0].muscles,
                         100.0)[0] == pytest.approx(0.12)
    with pytest.raises(ValueError, match="causal_delay"):
        resolve_delay(model_config("mvlr", causal_delay=-1.0), "causal", lead_trials(0),
                      lead_trials(0)[0].muscles, 100.0)


def test_trial_without_causal_envelopes_says_how_to_get_them():
    from emgdz.models import train_model

    tr = lead_trials(0)
    bare = [Trial(emg=t.emg, q=t.q, dq=t.dq, tau=t.tau, time=t.time, fs=t.fs, name=t.name,
                  subject="S1") for t in tr]
    with pytest.raises(ValueError, match="no causal envelopes.*emgRaw.csv.*zero-phase"):
        train_model(bare, model="mvlr")
    m = train_model(bare, model=model_config("mvlr"), envelope="zero-phase")
    assert m.envelope == "zero-phase" and m.delay == 10
    with pytest.raises(ValueError, match="envelope"):
        train_model(bare, model="mvlr", envelope="acausal")


def _lag_r2_full_design(trials, muscles, kind, lags):
    """The direct form: one least-squares fit on the full design per lag."""
    lo, hi = min(lags), max(lags)
    out = []
    for d in lags:
        Xs, Ys = [], []
        for tr in trials:
            e, y = tr.select_muscles(muscles, kind), tr.tau
            t0, t1 = max(hi, 0), e.shape[0] + min(lo, 0)
            Xs.append(e[t0 - d: t1 - d])
            Ys.append(y[t0:t1])
        X = np.column_stack([np.concatenate(Xs), np.ones(sum(len(x) for x in Xs))])
        Y = np.concatenate(Ys)
        coef, *_ = np.linalg.lstsq(X, Y, rcond=None)
        out.append(1.0 - ((Y - X @ coef) ** 2).sum() / ((Y - Y.mean(axis=0)) ** 2).sum())
    return np.array(out)


@pytest.mark.parametrize("flat_channel", [False, True])
def test_lag_r2_equals_the_full_design_least_squares(flat_channel):
    from emgdz.models.delay import lag_r2

    trials = lead_trials(7, n=600, seed=3)
    rng = np.random.default_rng(5)
    for tr in trials:          # a noisier map, so R² is not ~1 at the best lag
        tr.tau = tr.tau + 0.5 * rng.normal(size=tr.tau.shape)
        if flat_channel:       # a dead electrode: the Gram matrix is singular
            tr.emg_causal[:, 3] = 0.2
    lags = list(range(-20, 21))
    got = lag_r2(trials, trials[0].muscles, "causal", lags)
    ref = _lag_r2_full_design(trials, trials[0].muscles, "causal", lags)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9)
    assert int(np.argmax(got)) == int(np.argmax(ref)) == lags.index(7)
    assert 0.0 < ref.min() < ref.max() < 0.999
