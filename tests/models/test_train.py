"""Models on small synthetic trials: training, determinism, numpy export, checkpoints."""

import json

import numpy as np
import pytest

from emgdz.data import PAPER_MUSCLES, Trial
from emgdz.models import MODEL_NAMES, TrainedModel, model_config, train_model
from emgdz.models.windows import make_inputs


def synthetic_trials(n_trials=3, n=600, seed=0, fs=100.0):
    """Torque = nonlinear function of envelopes delayed by 0.1 s, plus noise."""
    rng = np.random.default_rng(seed)
    out = []
    w = rng.normal(size=(8, 2)) * 6
    for k in range(n_trials):
        from scipy.signal import butter, sosfiltfilt

        e = np.abs(sosfiltfilt(butter(2, 2.0, fs=fs, output="sos"),
                               rng.normal(size=(n + 10, 8)), axis=0)) + 0.02
        e = e / e.max()
        tau = np.tanh(e[:-10] * 2) @ w + rng.normal(0, 0.3, (n, 2))
        # the same synthetic envelopes serve as both kinds (the relation is what matters)
        out.append(Trial(emg=e[10:], q=np.zeros((n, 2)), dq=np.zeros((n, 2)), tau=tau,
                         time=np.arange(n) / fs, fs=fs, name=f"T{k}", subject="S1",
                         emg_causal=e[10:]))
    return out


FAST = dict(max_epochs=8, patience=3)


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_every_family_trains_bounds_and_exports(name, tmp_path):
    trials = synthetic_trials()
    m = train_model(trials[:2], model=model_config(name, **FAST), random_state=0)
    assert m.coef.shape[1] == 2 and len(m.bounds) == 2
    assert all(b.l_b_star > 0 and b.k_star >= 0 for b in m.bounds)
    assert m.t_dz == pytest.approx(2 * m.l_b_star)
    pred, first = m.predict(trials[2], pad=False)
    assert pred.shape == (trials[2].n_samples - first, 2) and np.isfinite(pred).all()
    # numpy export equals torch (float32 weights evaluated in float64: ~1e-6)
    X, _ = make_inputs(trials[2].emg, delay=m.delay, window=m.window,
                       sequence=m.config.sequence)
    npm = m.numpy_predictor()
    for i in (0, 57, X.shape[0] - 1):
        np.testing.assert_allclose(npm.predict(X[i]), pred[i], atol=1e-5)
    # checkpoint round trip (safetensors + json)
    m.save(tmp_path)
    back = TrainedModel.load(tmp_path)
    np.testing.assert_allclose(back.predict(trials[2], pad=False)[0], pred, atol=1e-12)
    meta = json.loads((tmp_path / "model.json").read_text())
    assert meta["muscles"] == list(PAPER_MUSCLES) and meta["bounds"][0]["t_dz"] > 0


def test_training_is_deterministic():
    trials = synthetic_trials()
    cfg = model_config("4hnn", **FAST)
    a = train_model(trials[:2], model=cfg, random_state=7).coef
    b = train_model(trials[:2], model=cfg, random_state=7).coef
    c = train_model(trials[:2], model=cfg, random_state=8).coef
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_learns_better_than_chance():
    trials = synthetic_trials(n=1500)
    m = train_model(trials[:2], model=model_config("4hnn", max_epochs=60), random_state=0)
    pred, first = m.predict(trials[2], pad=False)
    y = trials[2].tau[first:]
    r2 = 1 - ((y - pred) ** 2).sum(0) / ((y - y.mean(0)) ** 2).sum(0)
    assert (r2 > 0.8).all(), r2


def test_mismatched_trials_are_refused(tmp_path):
    trials = synthetic_trials()
    m = train_model(trials[:2], model=model_config("mvlr", **FAST))
    t = trials[2]
    wrong = Trial(emg=t.emg[:, ::-1], q=t.q, dq=t.dq, tau=t.tau, time=t.time, fs=t.fs,
                  muscles=("A", "B", "C", "D", "E", "F", "G", "H"), name="T9")
    with pytest.raises(ValueError, match=r"muscles: expected \['BRD'.*actual \['A'"):
        m.predict(wrong)
    slow = Trial(emg=t.emg, q=t.q, dq=t.dq, tau=t.tau, time=t.time * 2, fs=50.0, name="T8")
    with pytest.raises(ValueError, match="sampling rate: expected 100.0 Hz, actual 50.0 Hz"):
        m.predict(slow)
    with pytest.raises(ValueError, match="unknown model 'cnn'"):
        model_config("cnn")
    with pytest.raises(FileNotFoundError, match="model.json"):
        TrainedModel.load(tmp_path)


def test_inputs_respect_delay_and_window():
    emg = np.arange(30.0)[:, None] * np.ones((1, 8))
    X, first = make_inputs(emg, delay=10, window=20, sequence=True)
    assert first == 29 and X.shape == (1, 20, 8) and X[0, -1, 0] == 19.0
    X, first = make_inputs(emg, delay=10, window=1, sequence=False)
    assert first == 10 and X[0, 0] == 0.0
    Xp, first = make_inputs(emg, delay=10, window=1, sequence=False, pad=True)
    assert first == 0 and Xp.shape[0] == 30
