"""The numpy predictor's block path (the real-time pipeline's packets)."""

import numpy as np
import pytest

from emgdz.models import model_config, train_model
from tests.models.test_train import FAST, synthetic_trials


@pytest.mark.parametrize("name", ["4hnn", "mvlr"])
def test_predict_block_equals_one_at_a_time(name):
    trials = synthetic_trials()
    m = train_model(trials[:2], model=model_config(name, **FAST), random_state=0)
    npm = m.numpy_predictor()
    X = trials[2].emg[:8]
    block = npm.predict_block(X)
    if name != "4hnn":
        assert block is None                 # other families: one sample at a time
        return
    one = np.array([npm.predict_into(x).copy() for x in X])
    np.testing.assert_allclose(block, one, rtol=0, atol=1e-12)
