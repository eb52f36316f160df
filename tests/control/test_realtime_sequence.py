"""A sequence model (a window of envelope samples) in the real-time pipeline equals the
offline causal computation, on schedule (regression: the window's ring indices)."""

import numpy as np
import pytest

from emgdz.control import Direct
from emgdz.control.realtime import AssistPipeline
from emgdz.emg import envelope
from emgdz.models import model_config, train_model
from tests.models.test_train import synthetic_trials


@pytest.fixture(scope="module")
def model():
    return train_model(synthetic_trials()[:2], model=model_config("lstm", max_epochs=2))


def test_sequence_pipeline_releases_causal_estimates_on_schedule(model):
    assert model.config.sequence and model.window > 1
    rng = np.random.default_rng(0)
    raw = rng.standard_normal((2000 * 3, 8)) * (1 + np.sin(np.arange(6000) / 700))[:, None]
    mvc = np.full(8, 0.8)
    pipe = AssistPipeline(model, Direct(), mvc=mvc)
    out = np.empty((3000, 2))
    for k in range(3000):
        if k % 10 == 0:
            pipe.push_raw(raw[2 * k: 2 * k + 20], 2 * k)     # a 10-ms sensor packet
        out[k] = pipe.tick(k)
    env = envelope(raw, 2000.0, causal=True, mvc=mvc)
    tau_hat, first = model.predict_emg(env, pad=False)
    for i in range(60, 200):
        k = (first + i) * 10 + 5
        np.testing.assert_allclose(out[k], tau_hat[i], atol=1e-5)
    assert pipe.watchdog.faults == 0
