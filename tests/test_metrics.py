import numpy as np
import pytest
from scipy import stats

from emgdz.metrics import (
    EXCESSIVE,
    MATCHED,
    REVERSED,
    assistance_events,
    error_summary,
    excessive_probability,
    l_test,
    matched_probability,
    pci,
    reversed_probability,
)


def test_event_definitions():
    tau_h = np.array([5.0, 5.0, 5.0, -5.0, -5.0, 0.0, 0.0, 3.0])
    tau_r = np.array([2.0, 5.0, 6.0, -1.0, 1.0, 0.0, 1.0, 0.0])
    ev = assistance_events(tau_r, tau_h)
    assert ev.tolist() == [MATCHED, MATCHED, EXCESSIVE, MATCHED, REVERSED, MATCHED, EXCESSIVE,
                           MATCHED]
    assert matched_probability(tau_r, tau_h) == pytest.approx(5 / 8)
    assert reversed_probability(tau_r, tau_h) == pytest.approx(1 / 8)
    assert excessive_probability(tau_r, tau_h) == pytest.approx(2 / 8)
    np.testing.assert_allclose(pci(tau_r, tau_h), [2, 5, -1, 1, -1, 0, -1, 0])
    assert pci(tau_r, tau_h, mean=True) == pytest.approx(5 / 8)


def test_probabilities_sum_to_one_per_joint():
    rng = np.random.default_rng(0)
    h, r = rng.normal(size=(500, 2)), rng.normal(size=(500, 2))
    total = (matched_probability(r, h) + reversed_probability(r, h)
             + excessive_probability(r, h))
    np.testing.assert_allclose(total, 1.0)
    assert matched_probability(np.zeros_like(h), h).tolist() == [1.0, 1.0]   # TR is matched


def test_l_test_and_error_summary():
    rng = np.random.default_rng(1)
    h = rng.normal(size=5000)
    p = h - rng.normal(0.3, 2.0, 5000)
    assert l_test(p, h) == pytest.approx(np.abs(h - p).mean())
    s = error_summary(p, h)
    assert s["mean"] == pytest.approx(0.3, abs=0.1) and s["std"] == pytest.approx(2, abs=0.1)
    assert s["normaltest_p"] == pytest.approx(stats.normaltest(h - p).pvalue)
    with pytest.raises(ValueError, match="same shape"):
        l_test(p[:-1], h)
