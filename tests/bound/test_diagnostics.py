"""Premise diagnostics: Geyer's n_eff against AR(1) theory, the pooled ACF against a direct
computation, and the autocorrelation-aware interval's coverage by Monte Carlo."""

import numpy as np
import pytest

from emgdz.bound.diagnostics import (
    acf,
    effective_sample_size,
    error_diagnostics,
    geyer_tau,
    premises,
)


def ar1(phi, n, rng, m=1):
    """m independent AR(1) series of length n with unit innovations, stationary start."""
    x = np.empty((m, n))
    w = rng.standard_normal((m, n))
    x[:, 0] = w[:, 0] / np.sqrt(1 - phi ** 2)
    for i in range(1, n):
        x[:, i] = phi * x[:, i - 1] + w[:, i]
    return x[0] if m == 1 else x


@pytest.mark.parametrize("phi", [0.0, 0.5, 0.9])
def test_geyer_tau_matches_ar1_theory(phi):
    e = ar1(phi, 200_000, np.random.default_rng(1))
    n_eff, tau, truncated = effective_sample_size(e)
    assert not truncated
    assert tau == pytest.approx((1 + phi) / (1 - phi), rel=0.08)
    assert n_eff == pytest.approx(min(e.size, e.size / tau))     # capped at n


def test_acf_pooled_equals_direct_computation():
    rng = np.random.default_rng(2)
    segs = [ar1(0.8, n, rng) for n in (300, 500, 411)]
    e = np.concatenate(segs)
    rho = acf(e, segments=[s.size for s in segs], max_lag=40)
    mu = e.mean()
    direct = []               # the biased estimator: every lag over the same total count
    for lag in range(41):
        direct.append(sum(float(((s[lag:] - mu) * (s[: s.size - lag] - mu)).sum())
                          for s in segs))
    direct = np.array(direct) / direct[0]
    assert np.abs(rho).max() <= 1.0
    np.testing.assert_allclose(rho, direct, atol=1e-10)


def test_geyer_tau_iid_and_antithetic_floor():
    rho = np.zeros(50)
    rho[0] = 1.0
    assert geyer_tau(rho) == pytest.approx(1.0)


def test_interval_covers_zero_mean_only_when_dependence_counted():
    """95 % intervals of the mean of AR(1) (phi 0.95) series: the n_eff-based interval
    covers 0 about 95 % of the time; the naive sigma / sqrt(n) one far less."""
    rng = np.random.default_rng(3)
    X = ar1(0.95, 3000, rng, m=300)
    ok_eff = ok_naive = 0
    for x in X:
        d = error_diagnostics(x, fs=100.0)
        lo, hi = d["mean_ci95"]
        ok_eff += lo <= 0 <= hi
        half = 1.96 * x.std(ddof=1) / np.sqrt(x.size)
        ok_naive += abs(x.mean()) <= half
    assert ok_eff / len(X) >= 0.88
    assert ok_naive / len(X) <= 0.45


def test_premises_verdicts():
    rng = np.random.default_rng(4)
    iid = rng.standard_normal(20_000)
    p = premises(error_diagnostics(iid, fs=100.0))
    assert p == {"zero_mean": True, "gaussian": True, "independent": True}
    dep = ar1(0.99, 9000, rng) + 2.0           # biased, dependent
    d = error_diagnostics(dep, fs=100.0, segments=[3000, 3000, 3000])
    assert d["n_eff"] < 0.05 * d["n"]
    pv = premises(d)
    assert pv["independent"] is False
    heavy = rng.standard_t(3, size=20_000)
    assert premises(error_diagnostics(heavy, fs=100.0))["gaussian"] is False
    # too few thinned samples for the test: not tested, not "failing"
    short = error_diagnostics(ar1(0.99, 900, rng), fs=100.0)
    assert short["n_thinned"] < 20 and premises(short)["gaussian"] is None


def test_diagnostics_validate_inputs():
    with pytest.raises(ValueError, match="segments"):
        error_diagnostics(np.zeros(100), fs=100.0, segments=[50, 40])
    with pytest.raises(ValueError, match="finite"):
        error_diagnostics(np.full(100, np.nan), fs=100.0)
    with pytest.raises(ValueError, match="fs"):
        error_diagnostics(np.ones(100), fs=0.0)
