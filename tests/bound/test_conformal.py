"""Split-conformal and trial-level thresholds: against MAPIE and crepes, exact ranks, and
Monte Carlo coverage on Gaussian, Student-t(3), biased and AR(1) (rho = 0.99) errors.

Only what theory guarantees is asserted:

* trial-level rule (trials i.i.d.): P(a new trial's matched fraction < 1 − alpha) <= beta
  for every error model (binomial tolerance of 4 standard errors);
* sample conformal: P(|e| <= T) >= 1 − alpha when samples are i.i.d. (Gaussian, t, biased);
  for AR(1) there is no guarantee and the numbers are only measured;
* the paper's rule with L_B* = L_D: P(|e| <= 2 L_D) = P_B* exactly for zero-mean Gaussian
  errors; for the others the Monte Carlo estimate must equal the exact probability of that
  error law (no promise is asserted).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal, stats

from emgdz.bound import P_B_STAR, matched_assistance_bound
from emgdz.bound.conformal import (
    adaptive_thresholds,
    conformal_rank,
    conformal_threshold,
    matched_scores,
    samples_needed,
    trial_pac_threshold,
    trial_quantiles,
    trials_needed,
)
from emgdz.control import DeadZone
from emgdz.metrics import assistance_events, matched_probability


# --- exact ranks and peers -------------------------------------------------------------------
def test_rank_and_counts():
    assert conformal_rank(19, 0.05) == 19 and conformal_rank(99, 0.1) == 90
    assert conformal_rank(4, 0.2) == 4                      # 5 * 0.8 = 4.000000000000001
    with pytest.raises(ValueError, match="needs at least 19"):
        conformal_rank(18, 0.05)
    assert [trials_needed(b) for b in (0.5, 0.2, 0.1, 0.05, 0.01)] == [1, 4, 9, 19, 99]
    for a in (0.3, 0.11, 0.1, 0.05, 0.011, 0.01):
        n = samples_needed(a)
        assert math.ceil((n + 1) * (1 - a) - 1e-9) <= n
        assert math.ceil(n * (1 - a) - 1e-9) > n - 1        # n - 1 would not do


@pytest.mark.parametrize("level", [0.8, 0.89, 0.95, 0.99])
def test_conformal_equals_mapie_and_crepes(level):
    mapie = pytest.importorskip("mapie.regression", reason="mapie (dev extra) not installed")
    crepes = pytest.importorskip("crepes", reason="crepes (dev extra) not installed")
    from sklearn.linear_model import LinearRegression

    rng = np.random.default_rng(1)
    X = rng.normal(size=(1200, 3))
    y = X @ np.array([1.0, -2.0, 0.5]) + 0.7 + rng.standard_t(3, size=1200)
    est = LinearRegression().fit(X[:400], y[:400])
    res = y[400:] - est.predict(X[400:])
    ours = conformal_threshold(res, 1 - level)
    reg = mapie.SplitConformalRegressor(est, confidence_level=level, prefit=True,
                                        conformity_score="absolute")
    reg.conformalize(X[400:], y[400:])
    yp, iv = reg.predict_interval(X[:5])
    assert np.allclose(iv[:, 1, 0] - yp, ours, rtol=0, atol=1e-12)
    assert np.allclose(yp - iv[:, 0, 0], ours, rtol=0, atol=1e-12)
    cr = crepes.ConformalRegressor().fit(res)
    ci = cr.predict_int(np.zeros(1), confidence=level)
    assert ci[0, 1] == pytest.approx(ours, abs=1e-12)


def test_trial_quantiles_and_pac_by_hand():
    e = [np.array([0.1, -0.5, 0.2, 3.0]), np.array([1.0, 2.0, -4.0, 0.0, 0.5]),
         np.array([-0.3, 0.3]), np.array([9.0, 1.0, 1.0, 1.0])]
    # alpha 0.25: ceil(4*.75)=3rd of |e| sorted; ceil(5*.75)=4th; ceil(2*.75)=2nd; 3rd
    assert trial_quantiles(e, 0.25).tolist() == [0.5, 2.0, 0.3, 1.0]
    # beta 0.2, m = 4: k = ceil(5 * 0.8) = 4 -> the largest
    assert trial_pac_threshold(e, 0.25, 0.2) == 2.0
    with pytest.raises(ValueError, match="needs at least 9 calibration trials; got 4"):
        trial_pac_threshold(e, 0.25, 0.1)
    assert conformal_threshold(e, 0.25) == conformal_threshold(np.concatenate(e), 0.25)
    with pytest.raises(ValueError, match="non-finite"):
        conformal_threshold([1.0, np.nan], 0.5)
    with pytest.raises(ValueError, match=r"alpha \(1.5\)"):
        conformal_threshold([1.0, 2.0], 1.5)


def test_matched_score_is_the_smallest_matching_threshold():
    """M_a(T) <=> T >= T* for every sample and threshold, and T* <= |error|."""
    rng = np.random.default_rng(4)
    h = 3 * rng.standard_normal(4000)
    p = h + rng.standard_t(3, size=4000)
    p[:40], h[40:80] = 0.0, 0.0
    s = matched_scores(p, h)
    assert np.all(s >= 0) and np.all(s <= np.abs(h - p) * (1 + 1e-12))    # up to ulps
    assert np.all(assistance_events(DeadZone(s)(p), h) == 0)          # matched at T*
    for t in np.linspace(0, 10, 201):
        assert np.array_equal(assistance_events(DeadZone(t)(p), h) == 0, t >= s)
    with pytest.raises(ValueError, match="same shape"):
        matched_scores([1.0], [1.0, 2.0])


def test_adaptive_conformal_long_run_miss_rate():
    """Gibbs & Candès Prop. 4.1: |miss rate − alpha| <= (max(a1, 1 − a1) + gamma) /
    (gamma T), for any sequence -- here a drifting, autocorrelated one."""
    rng = np.random.default_rng(3)
    n, alpha, gamma = 6000, 0.1, 0.01
    drift = np.linspace(0, 3, n)
    e = signal.lfilter([np.sqrt(1 - 0.95 ** 2)], [1, -0.95], rng.standard_normal(n)) + drift
    thr = adaptive_thresholds(e, alpha, gamma=gamma)
    miss = float((np.abs(e) > thr).mean())
    assert abs(miss - alpha) <= (1 - alpha + gamma) / (gamma * n)


# --- Monte Carlo coverage ----------------------------------------------------------------------
N_REP, M_CAL, LEN = 1500, 4, 400
ALPHA, BETA = 0.11, 0.2


def _errors(kind: str, rng, shape) -> np.ndarray:
    """Errors of shape (reps, trials, samples); trials i.i.d., samples as ``kind``."""
    if kind == "gauss":
        return rng.standard_normal(shape)
    if kind == "t3":
        return rng.standard_t(3, size=shape)
    if kind == "biased":
        return 1.0 + rng.standard_normal(shape)
    if kind == "ar1":
        rho = 0.99
        w = rng.standard_normal(shape)
        x0 = rng.standard_normal(shape[:-1])        # stationary start
        x, _ = signal.lfilter([np.sqrt(1 - rho ** 2)], [1, -rho], w, axis=-1,
                              zi=(rho * x0)[..., None])
        return x
    raise ValueError(kind)


def _l_d(kind: str) -> float:
    """E|e| of each error law (exact)."""
    return {"gauss": math.sqrt(2 / math.pi), "ar1": math.sqrt(2 / math.pi),
            "t3": 2 * math.sqrt(3) / math.pi,
            "biased": 2 * stats.norm.pdf(1.0) + 1.0 * (2 * stats.norm.cdf(1.0) - 1)}[kind]


def _p_within(kind: str, t: float) -> float:
    """P(|e| <= t) of each error law (exact)."""
    if kind in ("gauss", "ar1"):
        return 2 * stats.norm.cdf(t) - 1
    if kind == "t3":
        return 2 * stats.t.cdf(t, 3) - 1
    return stats.norm.cdf(t - 1.0) - stats.norm.cdf(-t - 1.0)


def _study(kind: str, n_rep: int = N_REP, seed: int = 0) -> dict:
    rng = np.random.default_rng([seed, ("gauss", "t3", "biased", "ar1").index(kind)])
    e = _errors(kind, rng, (n_rep, M_CAL + 1, LEN))
    cal, test = e[:, :M_CAL], e[:, M_CAL]
    # tau_h: a random sinusoid per trial; tau_hat = tau_h - e
    tau_all = 5.0 * np.sin(np.linspace(0, 6 * np.pi, LEN)
                           + rng.uniform(0, 6, (n_rep, M_CAL + 1, 1)))
    score = matched_scores(tau_all[:, :M_CAL] - cal, tau_all[:, :M_CAL])
    # trial-level rule, vectorised: per-trial quantiles then the k-th of M_CAL
    a = np.sort(np.abs(cal), axis=-1)
    q = a[..., math.ceil(LEN * (1 - ALPHA) - 1e-9) - 1]
    t_pac = np.sort(q, axis=-1)[:, conformal_rank(M_CAL, BETA) - 1]
    # sample conformal on the pooled calibration samples
    pooled = np.sort(np.abs(cal).reshape(n_rep, -1), axis=-1)
    t_conf = pooled[:, conformal_rank(pooled.shape[1], ALPHA) - 1]
    t_paper = 2.0 * _l_d(kind)
    # the same two rules on the matched score T*
    qm = np.sort(score, axis=-1)[..., math.ceil(LEN * (1 - ALPHA) - 1e-9) - 1]
    t_pac_m = np.sort(qm, axis=-1)[:, conformal_rank(M_CAL, BETA) - 1]
    pooled_m = np.sort(score.reshape(n_rep, -1), axis=-1)
    t_conf_m = pooled_m[:, conformal_rank(pooled_m.shape[1], ALPHA) - 1]
    # matched fraction of the test trial with a real dead-zone
    tau_h = tau_all[:, M_CAL]
    tau_hat = tau_h - test

    def frac(t):
        t = np.broadcast_to(np.asarray(t, float).reshape(-1, 1), tau_hat.shape)
        tau_r = np.sign(tau_hat) * np.maximum(np.abs(tau_hat) - t, 0.0)
        within = (np.abs(test) <= t).mean(axis=1)
        matched = matched_probability(tau_r, tau_h, axis=1)
        assert np.all(matched >= within - 1e-12)            # the key fact (Prop. 1)
        return within, matched

    out = {}
    for name, t in (("trial-pac", t_pac), ("conformal", t_conf), ("paper", t_paper),
                    ("trial-pac-matched", t_pac_m), ("conformal-matched", t_conf_m)):
        within, matched = frac(t)
        out[name] = {"mean_within": float(within.mean()), "mean_matched": float(matched.mean()),
                     "trial_fail": float((within < 1 - ALPHA).mean()),
                     "trial_fail_matched": float((matched < 1 - ALPHA).mean())}
    out["paper"]["exact"] = _p_within(kind, t_paper)
    out["smaller"] = bool(np.all(t_pac_m <= t_pac * (1 + 1e-12))
                          and np.all(t_conf_m <= t_conf * (1 + 1e-12)))
    return out


KINDS = ("gauss", "t3", "biased", "ar1")


@pytest.fixture(scope="module")
def studies():
    return {k: _study(k) for k in KINDS}


@pytest.mark.parametrize("kind", KINDS)
def test_trial_level_rule_keeps_its_promise(studies, kind):
    s = studies[kind]["trial-pac"]
    tol = 4 * math.sqrt(BETA * (1 - BETA) / N_REP)
    assert s["trial_fail"] <= BETA + tol
    assert s["trial_fail_matched"] <= s["trial_fail"]
    # and, marginally, E[matched fraction] >= (1 - alpha)(1 - beta)
    assert s["mean_matched"] >= (1 - ALPHA) * (1 - BETA) - 0.01


@pytest.mark.parametrize("kind", KINDS)
def test_matched_score_rules_keep_their_promise_on_m_a(studies, kind):
    s = studies[kind]["trial-pac-matched"]
    tol = 4 * math.sqrt(BETA * (1 - BETA) / N_REP)
    assert s["trial_fail_matched"] <= BETA + tol
    assert studies[kind]["smaller"]                              # T* <= |e| pointwise
    if kind != "ar1":
        sd = math.sqrt(ALPHA * (1 - ALPHA) / (N_REP * LEN))
        assert studies[kind]["conformal-matched"]["mean_matched"] >= 1 - ALPHA - 6 * sd - 2e-3


@pytest.mark.parametrize("kind", ["gauss", "t3", "biased"])
def test_sample_conformal_covers_in_expectation_for_iid_samples(studies, kind):
    s = studies[kind]["conformal"]
    sd = math.sqrt(ALPHA * (1 - ALPHA) / (N_REP * LEN))      # below the true spread
    assert s["mean_within"] >= 1 - ALPHA - 6 * sd - 2e-3


@pytest.mark.parametrize("kind", KINDS)
def test_paper_rule_measured_not_assumed(studies, kind):
    """With L_B* = L_D the paper's P(|e| <= 2 L_B*) is the error law's own probability:
    exactly P_B* for zero-mean Gaussian errors; below it for t(3) (the promise fails with
    its premise); for N(1, 1) it is 0.908, above P_B* and above Appendix B's bound; for
    AR(1) the *expectation* is P_B* but single trials scatter widely around it."""
    s = studies[kind]["paper"]
    assert s["mean_within"] == pytest.approx(s["exact"], abs=4e-3)
    if kind == "gauss":
        assert s["exact"] == pytest.approx(P_B_STAR, abs=1e-12)
    if kind == "t3":
        assert s["exact"] < P_B_STAR                        # measured: the promise fails
    if kind == "biased":                                    # Appendix B's weaker bound
        assert s["exact"] >= matched_assistance_bound(2.0, 1.0, zero_mean=False)


@pytest.mark.slow
def test_coverage_table_larger(capsys):
    """A larger study printed as a table (run with -m slow -s)."""
    rows = []
    for kind in KINDS:
        s = _study(kind, n_rep=6000, seed=1)
        tol = 4 * math.sqrt(BETA * (1 - BETA) / 6000)
        assert s["trial-pac"]["trial_fail"] <= BETA + tol
        rows.append((kind, *(s[r][k] for r in ("trial-pac", "conformal", "paper")
                              for k in ("mean_within", "trial_fail")),
                     *(s[r][k] for r in ("trial-pac-matched", "conformal-matched")
                       for k in ("mean_matched", "trial_fail_matched"))))
    with capsys.disabled():
        print("\n|e| <= T:  kind  pac:E fail  conf:E fail  paper:E fail | M_a:  pac-m:E fail  "
              "conf-m:E fail")
        for r in rows:
            print(f"{r[0]:<7} " + "  ".join(f"{v:.3f}" for v in r[1:]))
