"""The live runner (no transport): timestamps drive the tick clock, the output equals the
offline causal computation, and dropout / reordering / rate mismatch are faults."""

import numpy as np
import pytest

from emgdz.control import DeadZone
from emgdz.emg import envelope
from emgdz.live import LiveRunner, StreamMonitor
from emgdz.models import model_config, train_model
from tests.models.test_train import synthetic_trials

FS = 2000.0


@pytest.fixture(scope="module")
def model():
    return train_model(synthetic_trials()[:2], model=model_config("4hnn", max_epochs=5))


def raw_emg(seconds=3.0, seed=0):
    rng = np.random.default_rng(seed)
    n = int(seconds * FS)
    return rng.standard_normal((n, 8)) * (1 + np.sin(np.arange(n) / 700))[:, None]


def offline(model, raw, mvc, t_dz):
    env = envelope(raw, FS, causal=True, mvc=mvc)
    tau_hat, first = model.predict_emg(env, pad=False)
    return tau_hat, DeadZone(t_dz)(tau_hat), first


def run(runner, raw, t0=100.0, packet=20, stamps=None):
    stamps = t0 + np.arange(raw.shape[0]) / FS if stamps is None else stamps
    rows = []
    for a in range(0, raw.shape[0], packet):
        rows += runner.feed(raw[a:a + packet], stamps[a:a + packet])
    return np.array(rows)


def test_timestamps_drive_ticks_and_match_offline(model):
    raw, mvc = raw_emg(), np.full(8, 0.8)
    t_dz = np.median(np.abs(model.predict_emg(envelope(raw, FS, causal=True, mvc=mvc))[0]),
                     axis=0)                     # a threshold inside the estimate's range
    runner = LiveRunner(model, mvc=mvc, fs_in=FS, modulation=DeadZone(t_dz))
    rows = run(runner, raw, t0=100.0)
    tau_hat, tau_r, first = offline(model, raw, mvc, t_dz)
    idx = np.round((rows[:, 0] - 100.0) * model.fs).astype(int)   # sample of each row
    assert (np.diff(idx) == 1).all() and idx[0] == 0
    ok = (rows[:, 5] == 1.0) & (idx >= first)     # armed and fully ramped
    assert ok.sum() > 200
    i = idx[ok] - first
    # float64 numpy predictor vs the float32 torch features offline: ~1e-7 (as in
    # tests/control/test_realtime.py)
    np.testing.assert_allclose(rows[ok, 1:3], tau_hat[i], rtol=0, atol=1e-6)
    np.testing.assert_allclose(rows[ok, 3:5], tau_r[i], rtol=0, atol=1e-6)
    assert (rows[ok, 3:5] == 0).any() and (rows[ok, 3:5] != 0).any()
    assert runner.monitor.faults == 0 and rows[-1, 7] == 0


def _faulted(rows, t_fault, t0=100.0):
    # armed from about t0 + 0.6 s: the envelope filter settles (0.41 s), 10 valid estimates
    # re-arm the watchdog and its gain ramps up in 50 ms
    after = rows[(rows[:, 0] > t_fault + 0.06) & (rows[:, 0] < t_fault + 0.09)]
    before = rows[(rows[:, 0] > t0 + 0.8) & (rows[:, 0] < t_fault)]
    return before, after


def test_dropout_is_a_fault_and_keeps_the_clock(model):
    raw = raw_emg()
    stamps = 100.0 + np.arange(raw.shape[0]) / FS
    keep = np.ones(raw.shape[0], bool)
    keep[3000:3100] = False                       # 50 ms of samples lost at t0 + 1.5 s
    runner = LiveRunner(model, mvc=np.full(8, 0.8), fs_in=FS)
    rows = run(runner, raw[keep], stamps=stamps[keep])
    assert runner.monitor.counts["dropout"] == 1 and runner.pipe.watchdog.faults == 1
    before, after = _faulted(rows, 101.5)
    assert (before[:, 5] == 1).all() and (after[:, 5] < 1).all()
    assert rows[-1, 5] == 1.0                     # re-armed later
    idx = np.round((rows[:, 0] - 100.0) * model.fs).astype(int)
    assert (np.diff(idx) == 1).all()              # no tick skipped or repeated
    assert runner.pipe.n_env == raw.shape[0] // 20   # gap filled: sample count on time


def test_reordered_samples_are_a_fault(model):
    raw = raw_emg()
    stamps = 100.0 + np.arange(raw.shape[0]) / FS
    order = np.arange(raw.shape[0])
    order[3000], order[3001] = 3001, 3000         # two samples swapped
    runner = LiveRunner(model, mvc=np.full(8, 0.8), fs_in=FS)
    rows = run(runner, raw[order], stamps=stamps[order])
    assert runner.monitor.counts["reorder"] == 1 and runner.pipe.watchdog.faults >= 1
    assert rows[-1, 5] == 1.0


def test_rate_mismatch_is_a_fault(model):
    raw = raw_emg(seconds=4.0)
    stamps = 100.0 + np.arange(raw.shape[0]) / 1900.0   # declared 2000 Hz, runs at 1900
    runner = LiveRunner(model, mvc=np.full(8, 0.8), fs_in=FS)
    rows = run(runner, raw, stamps=stamps)
    assert runner.monitor.counts["rate"] > 0 and runner.monitor.counts["dropout"] == 0
    assert (rows[rows[:, 0] > 102.0, 5] == 0).all()         # transparent while it lasts


def test_stream_stops_watchdog_ramps_down(model):
    raw = raw_emg(seconds=2.0)
    runner = LiveRunner(model, mvc=np.full(8, 0.8), fs_in=FS, stale_grace=0.05)
    rows = []
    stamps = 100.0 + np.arange(raw.shape[0]) / FS
    for a in range(0, raw.shape[0], 20):            # local clock = stream clock + 2 ms
        rows += runner.feed(raw[a:a + 20], stamps[a:a + 20], local_now=stamps[a + 19] + 2e-3)
    assert rows[-1][5] == 1.0
    assert runner.idle(stamps[-1] + 0.03) == []      # within the grace: nothing
    n = len(rows)
    rows += runner.idle(stamps[-1] + 0.5)            # 0.5 s of silence
    # columns: t, tau_hat (2), tau_r (2), gain, armed, watchdog faults, stream faults
    assert len(rows) > n + 40 and rows[-1][5] == 0.0 and rows[-1][7] == 1.0
    assert rows[-1][0] == pytest.approx(stamps[-1] + 0.5 - 2e-3, abs=0.011)


def test_envelope_input_and_bad_settings(model):
    raw, mvc = raw_emg(), np.full(8, 0.8)
    env = envelope(raw, FS, causal=True, mvc=mvc)
    r = LiveRunner(model, fs_in=model.fs, kind="envelope")
    rows = run(r, env, packet=1, stamps=100.0 + np.arange(env.shape[0]) / model.fs)
    ref = LiveRunner(model, mvc=mvc, fs_in=FS)
    rows_raw = run(ref, raw)
    # the raw path holds its estimates back while the envelope filter settles (0.41 s);
    # an envelope source has no filter to settle: compare once both run
    late = rows[:, 0] > 100.0 + 1.0
    np.testing.assert_allclose(rows[late, 1:5], rows_raw[: len(rows)][late, 1:5], atol=1e-9)
    with pytest.raises(ValueError, match="model rate"):
        LiveRunner(model, fs_in=2000.0, kind="envelope")
    with pytest.raises(ValueError, match="MVC"):
        LiveRunner(model, fs_in=FS)
    with pytest.raises(ValueError, match="irregular"):
        StreamMonitor(0.0)
