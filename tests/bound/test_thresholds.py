"""The THRESHOLDS registry and the dependence-aware bounds."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy import signal

from emgdz.bound import P_B_STAR, THRESHOLDS, choose_threshold, l_b, threshold_for
from emgdz.bound.conformal import conformal_threshold, matched_scores, trial_pac_threshold
from emgdz.bound.dependent import (
    effective_sample_size,
    integrated_autocorrelation_time,
    l_b_ess,
    l_b_trials,
)
from emgdz.bound.thresholds import (
    Threshold,
    calibration_trials_needed,
    check_certifiable,
    loss_ess_per_trial,
)


def _ar1(rho, n, rng):
    return signal.lfilter([1.0], [1, -rho], rng.standard_normal(n))


@pytest.mark.parametrize("rho", [0.0, 0.5, 0.9])
def test_geyer_autocorrelation_time_of_ar1(rho):
    rng = np.random.default_rng(0)
    x = _ar1(rho, 40_000, rng)
    tau = integrated_autocorrelation_time(x)
    assert tau == pytest.approx((1 + rho) / (1 - rho), rel=0.15)
    assert integrated_autocorrelation_time(np.ones(10)) == 1.0
    with pytest.raises(ValueError, match="at least 4"):
        integrated_autocorrelation_time([1.0, 2.0])


def test_effective_sample_size_sums_trials():
    rng = np.random.default_rng(1)
    s = [_ar1(0.9, 5000, rng), _ar1(0.9, 3000, rng)]
    n_eff, per = effective_sample_size(s)
    assert n_eff == pytest.approx(sum(per)) and n_eff < 8000 / 10
    assert loss_ess_per_trial(s) == effective_sample_size([np.abs(x) for x in s])[1]


def test_dependent_bounds_reduce_to_eq_lb():
    kw = {"C": 2.0, "R": 10.0, "delta": 0.05}
    assert l_b_ess(1.5, 0.7, n_eff=900, **kw) == pytest.approx(
        float(l_b(1.5, 0.7, n=900, **kw)), abs=1e-12)
    # trials of equal length: MAE + 2 sqrt2 C |a| / sqrt(m) + 3 R sqrt(log(2/d) / (2m))
    got = l_b_trials([1.0, 2.0, 3.0], [100, 100, 100], 0.7, **kw)
    want = 2.0 + 2 * math.sqrt(2) * 2.0 * 0.7 / math.sqrt(3) + 3 * 10 * math.sqrt(
        math.log(40) / 6)
    assert got == pytest.approx(want, abs=1e-12)
    assert l_b_trials([1.0, 1.0], [100, 400], 0.7, **kw) > l_b_trials([1.0, 1.0], [250, 250],
                                                                      0.7, **kw)


def _bounds(rng, n_joints=2):
    out = []
    for j in range(n_joints):
        res = [_ar1(0.95, 600, rng) for _ in range(3)]
        out.append(SimpleNamespace(
            l_b_star=3.0 + j, train_mae=1.0 + j, coef=np.array([0.3, -0.4]), C=2.0, R=15.0,
            delta=0.05, n=1800, train_trial_sizes=[600] * 3,
            train_trial_mae=[float(np.abs(r).mean()) for r in res],
            train_trial_loss_ess=loss_ess_per_trial(res)))
    return out


def test_choose_threshold_every_rule():
    rng = np.random.default_rng(2)
    bounds = _bounds(rng)
    cal = [rng.standard_t(3, size=(500, 2)) for _ in range(5)]
    paper = choose_threshold("paper", None, bounds)
    assert paper.t_dz == [2.0 * b.l_b_star for b in bounds]     # bit-exact Remark 1
    assert paper.level == P_B_STAR and paper.calibration_trials == []
    p95 = choose_threshold("paper", 0.95, bounds)
    assert p95.t_dz == [threshold_for(0.95, b.l_b_star) for b in bounds]
    dep = choose_threshold("dependent", None, bounds)
    for t, b, d in zip(dep.t_dz, bounds, dep.details, strict=True):
        n_eff = sum(b.train_trial_loss_ess)
        assert d["n_eff"] == pytest.approx(n_eff) and n_eff < b.n
        assert t == 2 * l_b_ess(b.train_mae, 0.5, C=2.0, R=15.0, delta=0.05, n_eff=n_eff)
    dtr = choose_threshold("dependent-trials", 0.95, bounds)
    assert dtr.t_dz[0] == threshold_for(0.95, l_b_trials(
        bounds[0].train_trial_mae, [600] * 3, 0.5, C=2.0, R=15.0, delta=0.05))
    conf = choose_threshold("conformal", 0.95, bounds, calibration_errors=cal,
                            calibration_names=list("abcde"))
    assert conf.t_dz == [conformal_threshold([e[:, j] for e in cal], 0.05) for j in (0, 1)]
    assert conf.calibration_trials == list("abcde")
    pac = choose_threshold("trial-pac", 0.9, bounds, calibration_errors=cal)
    assert pac.beta == 0.2
    assert pac.t_dz == [trial_pac_threshold([e[:, j] for e in cal], 0.1, 0.2) for j in (0, 1)]
    assert Threshold.from_dict(pac.to_dict()) == pac
    hats = [rng.normal(scale=4.0, size=(500, 2)) for _ in range(5)]
    for name in ("conformal", "trial-pac"):
        m = choose_threshold(f"{name}-matched", 0.9, bounds, calibration_errors=cal,
                             calibration_tau_hat=hats)
        plain = choose_threshold(name, 0.9, bounds, calibration_errors=cal)
        scores = [matched_scores(h, h + e) for h, e in zip(hats, cal, strict=True)]
        fn = (lambda x: conformal_threshold(x, 0.1)) if name == "conformal" else (
            lambda x: trial_pac_threshold(x, 0.1, 0.2))
        assert m.t_dz == [fn([x[:, j] for x in scores]) for j in (0, 1)]
        assert all(a <= b * (1 + 1e-12) for a, b in zip(m.t_dz, plain.t_dz, strict=True))
    with pytest.raises(ValueError, match="needs the calibration estimates"):
        choose_threshold("trial-pac-matched", 0.9, bounds, calibration_errors=cal)
    for name in THRESHOLDS:
        th = choose_threshold(name, 0.8, bounds, calibration_errors=cal,
                              calibration_tau_hat=hats)
        assert th.assumptions and th.promise and len(th.t_dz) == 2


def test_refusals_name_what_is_needed():
    rng = np.random.default_rng(3)
    bounds = _bounds(rng)
    cal = [rng.standard_normal((300, 2)) for _ in range(4)]
    with pytest.raises(ValueError, match="needs at least 9 .*--calibration-trials"):
        choose_threshold("trial-pac", 0.9, bounds, calibration_errors=cal, beta=0.1)
    with pytest.raises(ValueError, match="needs held-out calibration trials"):
        choose_threshold("conformal", 0.9, bounds)
    with pytest.raises(ValueError, match="did you mean 'conformal'"):
        choose_threshold("conformall", 0.9, bounds)
    with pytest.raises(ValueError, match=r"level \(1.2\)"):
        check_certifiable("paper", 1.2, n_trials=0)
    # conformal: 0.999 needs 999 samples -> 4 trials of 300
    assert calibration_trials_needed("conformal", 0.999, samples_per_trial=300) == 4
    with pytest.raises(ValueError, match="needs at least 4"):
        check_certifiable("conformal", 0.999, n_trials=3, samples_per_trial=300)
    assert calibration_trials_needed("trial-pac", 0.99, beta=0.05) == 19
    assert calibration_trials_needed("dependent", 0.99) == 0
