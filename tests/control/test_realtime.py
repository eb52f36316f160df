"""The real-time pipeline equals the offline causal computation, on schedule."""

import numpy as np
import pytest

from emgdz.control import DeadZone
from emgdz.control.realtime import AssistPipeline
from emgdz.emg import envelope
from emgdz.models import model_config, train_model
from tests.models.test_train import synthetic_trials


@pytest.fixture(scope="module")
def model():
    return train_model(synthetic_trials()[:2], model=model_config("4hnn", max_epochs=5))


def test_pipeline_releases_causal_estimates_on_schedule(model):
    rng = np.random.default_rng(0)
    raw = rng.standard_normal((2000 * 3, 8)) * (1 + np.sin(np.arange(6000) / 700))[:, None]
    mvc = np.full(8, 0.8)
    pipe = AssistPipeline(model, DeadZone(model.t_dz), mvc=mvc)
    out = []
    for k in range(3000):
        if k % 10 == 0:
            pipe.push_raw(raw[2 * k: 2 * k + 20], 2 * k)     # a 10-ms sensor packet
        out.append(pipe.tick(k))
    out = np.array(out)
    env = envelope(raw, 2000.0, causal=True, mvc=mvc)
    tau_hat, first = model.predict_emg(env, pad=False)
    expect = DeadZone(model.t_dz)(tau_hat)               # estimate for 100-Hz sample first+i
    # after arming (10 samples) and ramping (50 ticks), τ_r(t) is the estimate for t
    for i in range(40, 200):
        k = (first + i) * 10 + 5
        np.testing.assert_allclose(out[k], expect[i], atol=1e-6)
    assert pipe.watchdog.faults == 0


def test_pipeline_nan_emg_goes_transparent_and_recovers(model):
    rng = np.random.default_rng(1)
    pipe = AssistPipeline(model, DeadZone(0.0), mvc=np.ones(8))
    gains = []
    for k in range(4000):
        if k % 10 == 0:
            chunk = rng.standard_normal((20, 8))
            if 1500 <= k < 1600:
                chunk[3, 2] = np.nan                     # a broken channel for 100 ms
            pipe.push_raw(chunk, 2 * k)
        tau = pipe.tick(k)
        assert np.isfinite(tau).all()
        gains.append(pipe.watchdog.gain)
    gains = np.array(gains)
    assert gains[1400] == 1.0 and gains[1560] == 0.0 and gains[3900] == 1.0
    assert pipe.watchdog.faults >= 1


def test_pipeline_stale_emg(model):
    pipe = AssistPipeline(model, DeadZone(0.0), mvc=np.ones(8))
    rng = np.random.default_rng(2)
    for k in range(2000):
        if k % 10 == 0 and k < 1000:
            pipe.push_raw(rng.standard_normal((20, 8)), 2 * k)
        pipe.tick(k)
    assert pipe.watchdog.gain == 0.0 and pipe.watchdog.faults == 1


def test_pipeline_equals_offline_causal_with_direct_assistance(model):
    """The same check with Direct() (no dead-zone), so the compared τ_r are not all 0."""
    from emgdz.control import Direct

    rng = np.random.default_rng(0)
    raw = rng.standard_normal((2000 * 4, 8)) * (1 + np.sin(np.arange(8000) / 700))[:, None]
    mvc = np.full(8, 0.8)
    pipe = AssistPipeline(model, Direct(), mvc=mvc)
    out = np.array([(pipe.push_raw(raw[2 * k: 2 * k + 20], 2 * k) if k % 10 == 0 else None,
                     pipe.tick(k))[1] for k in range(4000)])
    env = envelope(raw, 2000.0, causal=True, mvc=mvc)
    tau_hat, first = model.predict_emg(env, pad=False)
    # armed after the filter settles (pipe.warmup samples), 10 valid samples and the ramp
    start = pipe.warmup + 10 + 6
    idx = [(first + i) * 10 + 5 for i in range(start, 380)]
    assert np.abs(tau_hat[start:380]).min() > 0
    np.testing.assert_allclose(out[idx], tau_hat[start:380], atol=1e-6)
    assert sum(pipe.fault_counts.values()) == 0 and pipe.pending <= pipe._cap


def test_envelope_packets_give_the_offline_estimate_and_count_replays(model):
    """push_envelope (a source that computes envelopes itself): the recorded online
    estimate equals the offline prediction on the same envelopes; a replayed packet is a
    fault and changes nothing."""
    from emgdz.control import Direct

    rng = np.random.default_rng(5)
    env = np.abs(rng.standard_normal((400, 8))).cumsum(axis=0) % 1.0 * 0.5
    pipe = AssistPipeline(model, Direct(), mvc=np.ones(8))
    pipe.record(400)
    for k in range(4000):
        if k % 80 == 0:
            j = k // 10
            pipe.push_envelope(env[j: j + 8], j)        # 80-ms packets of 8 samples
            if k == 800:
                pipe.push_envelope(env[j: j + 8], j)    # replayed
        pipe.tick(k)
    expect, first = model.predict_emg(env, pad=False)
    got = pipe.tau_hat_log[first + model.window: 400 - model.delay]
    np.testing.assert_allclose(got, expect[model.window: 400 - model.delay - first],
                               atol=1e-6)
    assert pipe.fault_counts["replay"] == 1 and pipe.watchdog.armed
    with pytest.raises(ValueError, match="envelope chunk must have shape"):
        pipe.push_envelope(np.zeros((3, 7)), 0)



def test_a_zero_phase_model_warns_unless_asked_not_to(model, caplog):
    import copy
    import logging

    assert model.envelope == "causal"
    zp = copy.copy(model)
    zp.envelope = "zero-phase"
    with caplog.at_level(logging.WARNING, logger="emgdz"):
        AssistPipeline(model, DeadZone(0.0), mvc=np.ones(8))
        assert not caplog.records
        AssistPipeline(zp, DeadZone(0.0), mvc=np.ones(8))
        assert "trained on zero-phase envelopes" in caplog.records[-1].getMessage()
        AssistPipeline(zp, DeadZone(0.0), mvc=np.ones(8), warn_envelope=False)
    assert len(caplog.records) == 1
