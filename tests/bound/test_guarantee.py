"""Theorem 1 and Appendix B against scipy.stats.norm and Monte Carlo; Propositions 1-2."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import norm

from emgdz.bound import P_B_STAR, BoundedLinearHead, matched_assistance_bound, threshold_for
from emgdz.control import DeadZone
from emgdz.metrics import MATCHED, assistance_events, matched_probability


def test_paper_value():
    assert matched_assistance_bound(2, 1) == pytest.approx(0.8895, abs=5e-5)
    assert P_B_STAR == pytest.approx(2 * norm.cdf(2 * math.sqrt(2 / math.pi)) - 1, abs=1e-15)


@pytest.mark.parametrize("t, lb", [(0.5, 1.0), (2.0, 1.0), (3.0, 2.0), (8.12, 4.06)])
def test_formulas_against_scipy(t, lb):
    k = math.sqrt(2 / math.pi)
    assert matched_assistance_bound(t, lb) == pytest.approx(
        norm.cdf(k * t / lb) - norm.cdf(-k * t / lb), abs=1e-14)
    if t >= lb:
        ref = norm.cdf(k * (t - lb) / lb) + norm.cdf(k * (t + lb) / lb) - 1
        assert matched_assistance_bound(t, lb, zero_mean=False) == pytest.approx(ref, abs=1e-14)


def test_appendix_b_domain_and_inverse():
    with pytest.raises(ValueError, match="t_dz >= l_b_star"):
        matched_assistance_bound(0.5, 1.0, zero_mean=False)
    for p in (0.5, 0.8895, 0.95, 0.99):
        t = threshold_for(p, 1.7)
        assert matched_assistance_bound(t, 1.7) == pytest.approx(p, abs=1e-12)
        t2 = threshold_for(p, 1.7, zero_mean=False)
        assert t2 >= 1.7
        if t2 > 1.7:
            assert matched_assistance_bound(t2, 1.7, zero_mean=False) == pytest.approx(p,
                                                                                      abs=1e-10)
    assert threshold_for(P_B_STAR, 1.0) == pytest.approx(2.0, abs=1e-12)
    assert threshold_for(0.3, 1.0, zero_mean=False) == 1.0   # reached at the domain edge


@pytest.mark.parametrize("mu_frac", [0.0, 0.5, 0.9])
def test_monte_carlo_gaussian_errors_meet_the_bounds(mu_frac):
    """Errors ~ N(mu, sigma^2) with E|e| = L_D; set L_B* = L_D (the tightest case)."""
    rng = np.random.default_rng(0)
    n = 400_000
    sigma = 1.3
    mu = mu_frac * sigma
    e = rng.normal(mu, sigma, n)
    l_d = float(np.mean(np.abs(e)))
    tau_h = rng.normal(0, 8, n)
    tau_hat = tau_h - e
    for t_mult in (1.0, 2.0, 3.0):
        t_dz = t_mult * l_d
        p = float(matched_probability(DeadZone(t_dz)(tau_hat), tau_h))
        p_err = float(np.mean(np.abs(e) <= t_dz))            # Proposition 2's lower bound
        assert p >= p_err - 1e-12
        b_any = matched_assistance_bound(t_dz, l_d, zero_mean=False)
        assert p_err >= b_any - 3e-3
        if mu_frac == 0.0:
            b0 = matched_assistance_bound(t_dz, l_d)
            # zero mean and L_B* = L_D exactly: the theorem's bound is tight
            assert p_err == pytest.approx(b0, abs=3e-3)


@settings(max_examples=200, deadline=None)
@given(st.floats(-50, 50), st.floats(-50, 50), st.floats(0, 20))
def test_proposition_2_samplewise(tau_h, tau_hat, t_dz):
    """|τ̂ − τ| <= T_dz implies matched assistance (the event inclusion behind Eq. app 1)."""
    if abs(tau_hat - tau_h) <= t_dz:
        tau_r = DeadZone(t_dz)(np.array([tau_hat]))
        assert assistance_events(tau_r, np.array([tau_h]))[0] == MATCHED


def test_proposition_1_bound_holds_with_probability_one_minus_delta():
    """L_D <= L_B* on >= 1 - delta of training samples drawn from a bounded distribution."""
    rng = np.random.default_rng(1)
    m, n, delta = 5, 400, 0.05
    a_true = rng.normal(size=m)

    def draw(k):
        H = np.column_stack([rng.uniform(-1, 1, (k, m - 1)), np.ones(k)])
        y = np.clip(H @ a_true + rng.uniform(-1, 1, k) + 0.5 * np.sin(3 * H[:, 0]), -4, 4)
        return H, y

    Ht, yt = draw(200_000)
    violations = 0
    for _ in range(60):
        H, y = draw(n)
        head = BoundedLinearHead(delta=delta, R=8.0, max_steps=5000).fit(H, y)
        l_d = np.abs(Ht @ head.coef_ - yt).mean()
        violations += l_d > head.l_b_star_
    assert violations <= 60 * delta + 2
