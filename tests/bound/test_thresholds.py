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
    DEFAULT_BETA,
    Threshold,
    ThresholdRule,
    ThresholdSpec,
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
    feats = [rng.standard_normal((500, 3)) for _ in range(5)]
    shift = rng.standard_normal((400, 3)) + 0.2
    for name, rule in THRESHOLDS.items():
        # risk-control-trials over 5 trials needs epsilon >= B / 6 (B = max |tau_hat|)
        eps = 5.0 if rule.uses_epsilon else None
        th = choose_threshold(name, 0.8, bounds, calibration_errors=cal,
                              calibration_tau_hat=hats, epsilon=eps,
                              calibration_features=feats, shift_features=shift)
        assert th.assumptions and th.promise and len(th.t_dz) == 2
        assert (th.epsilon == 5.0) if rule.uses_epsilon else (th.epsilon is None)
        assert Threshold.from_dict(th.to_dict()) == th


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


# --- the rules as classes, the spec, and the registry as the single source ------------------
class _HalfPaperRule(ThresholdRule):
    """A rule registered by a test only: T_dz = L_B* (needs no calibration)."""

    name = "test-half"
    promise = "none (a test rule)"
    assumptions = ("a test",)
    reference = "tests/bound/test_thresholds.py"

    def compute(self, level, bound, errors, beta):
        return bound.l_b_star, {"l_b": bound.l_b_star, "level": level}


class _MaxTrialRule(ThresholdRule):
    """A calibrating, trial-level, matched rule registered by a test only: the largest
    score of the calibration trials, needing ``1 / beta`` trials."""

    name = "test-max"
    promise = "a test promise"
    assumptions = ("a test",)
    reference = "tests/bound/test_thresholds.py"
    needs_calibration = True
    uses_beta = True
    matched = True

    def trials_needed(self, level, beta=None, samples_per_trial=None):
        return round(1 / beta)

    def compute(self, level, bound, errors, beta):
        return max(float(np.abs(e).max()) for e in errors), {"beta": beta}


def test_a_rule_registered_in_a_test_is_selectable_with_no_other_edit(monkeypatch):
    rng = np.random.default_rng(4)
    bounds = _bounds(rng)
    monkeypatch.setitem(THRESHOLDS, "test-half", _HalfPaperRule())
    monkeypatch.setitem(THRESHOLDS, "test-max", _MaxTrialRule())
    th = choose_threshold("test-half", 0.9, bounds)
    assert th.rule == "test-half" and th.t_dz == [b.l_b_star for b in bounds]
    assert th.promise == "none (a test rule)" and th.assumptions == ["a test"]
    assert th.beta is None and th.details[0] == {"l_b": 3.0, "level": 0.9}
    spec = ThresholdSpec("TEST-HALF")                     # resolved like every name
    assert spec.rule is THRESHOLDS["test-half"] and not spec.is_default
    assert spec.choose(bounds).t_dz == th.t_dz and spec.trials_needed() == 0
    # calibrating, trial-level and matched: the spec asks the rule, never its name
    cal = [rng.standard_normal((200, 2)) for _ in range(5)]
    hats = [rng.normal(scale=4.0, size=(200, 2)) for _ in range(5)]
    with pytest.raises(ValueError, match=r"test-max cannot certify level 0.9 and beta 0.2 "
                                         r"with 1 calibration trial\(s\): it needs at least 5"):
        choose_threshold("test-max", 0.9, bounds, calibration_errors=cal[:1],
                         calibration_tau_hat=hats[:1])
    with pytest.raises(ValueError, match="test-max needs the calibration estimates"):
        choose_threshold("test-max", 0.9, bounds, calibration_errors=cal)
    m = choose_threshold("test-max", 0.9, bounds, calibration_errors=cal,
                         calibration_tau_hat=hats, calibration_names=list("abcde"))
    scores = [matched_scores(h, h + e) for h, e in zip(hats, cal, strict=True)]
    assert m.t_dz == [max(float(np.abs(s[:, j]).max()) for s in scores) for j in (0, 1)]
    assert m.beta == DEFAULT_BETA                         # the spec's default beta
    assert m.details[0] == {"beta": DEFAULT_BETA} and m.calibration_trials == list("abcde")
    assert calibration_trials_needed("test-max", 0.9, beta=0.25) == 4
    # the CLI's refusal of a beta the rule does not use asks the rule too
    assert ThresholdSpec("test-max", beta=0.3, cli=True).beta == 0.3
    with pytest.raises(ValueError, match=r"--beta applies to the trial-level rules only "
                                         r"\(.*selective, test-max\), not to 'test-half'"):
        ThresholdSpec("test-half", beta=0.3, cli=True)
    with pytest.raises(ValueError, match="valid names are .*'test-half', 'test-max'"):
        ThresholdSpec("test-nope")


def test_consumers_read_the_registry(monkeypatch):
    import matplotlib.pyplot as plt
    import pandas as pd

    from emgdz.experiments import thresholds
    from emgdz.plots.thresholds import coverage_vs_level
    from emgdz.report import thresholds as report_thresholds

    assert thresholds.RULES == tuple(THRESHOLDS)
    monkeypatch.setitem(THRESHOLDS, "test-max", _MaxTrialRule())
    row = SimpleNamespace(rule="test-max", frac_trials_below=0.3, beta=0.2, mean_p_ma=0.99,
                          level=0.9, failures=0)
    assert not report_thresholds.kept_promise(row)        # judged as a trial-level promise
    assert report_thresholds.kept_promise(SimpleNamespace(**{**vars(row), "beta": 0.4}))
    s = pd.DataFrame({"group": "seen", "rule": ["paper", "paper", "test-max", "test-max"],
                      "level": [0.8, 0.9] * 2, "mean_p_ma": [0.8, 0.9, 0.85, 0.95],
                      "q10_p_ma": [0.7, 0.8, 0.8, 0.9]})
    fig = coverage_vs_level(s)
    labels = {t.get_text() for leg in fig.legends for t in leg.get_texts()}
    plt.close(fig)
    assert {"paper", "test-max"} <= labels


def test_the_rules_say_what_they_are():
    """The attributes consumers ask instead of parsing names."""
    calibrate = {n for n, r in THRESHOLDS.items() if r.needs_calibration}
    assert calibrate == {"conformal", "trial-pac", "conformal-matched", "trial-pac-matched",
                         "risk-control", "risk-control-trials", "selective", "mondrian",
                         "weighted-conformal"}
    assert {n for n, r in THRESHOLDS.items() if r.uses_beta} == {"trial-pac",
                                                                  "trial-pac-matched",
                                                                  "selective"}
    assert {n for n, r in THRESHOLDS.items() if r.matched} == {"conformal-matched",
                                                                "trial-pac-matched",
                                                                "weighted-conformal"}
    assert {n for n, r in THRESHOLDS.items() if r.uses_epsilon} == {"risk-control",
                                                                     "risk-control-trials"}
    assert {n for n, r in THRESHOLDS.items() if not r.uses_level} == {
        "risk-control", "risk-control-trials"}
    assert {n for n, r in THRESHOLDS.items() if r.needs_shift} == {"weighted-conformal"}
    for name, rule in THRESHOLDS.items():
        assert isinstance(rule, ThresholdRule) and rule.name == name
        assert rule.promise and rule.assumptions and rule.reference
    assert list(THRESHOLDS) == ["paper", "dependent", "dependent-trials", "conformal",
                                "trial-pac", "conformal-matched", "trial-pac-matched",
                                "risk-control", "risk-control-trials", "selective",
                                "mondrian", "weighted-conformal"]


def test_the_spec_is_validated_once_with_the_messages_of_its_caller():
    spec = ThresholdSpec("Trial-PAC", 0.9, calibration_trials=["T3", "T4"])
    assert spec.rule is THRESHOLDS["trial-pac"] and spec.calibration_trials == ("T3", "T4")
    assert spec.resolved_beta == DEFAULT_BETA and spec.beta is None
    assert spec.to_config() == {"rule": "trial-pac", "level": 0.9, "beta": None}
    assert ThresholdSpec().is_default and ThresholdSpec().resolved_level == P_B_STAR
    assert not ThresholdSpec("paper", 0.95).is_default
    assert ThresholdSpec("conformal").calibration_request == 4
    assert ThresholdSpec("conformal", calibration_trials=0).calibration_request == 0
    assert ThresholdSpec("dependent").calibration_request is None
    assert ThresholdSpec("conformal", 0.9) == ThresholdSpec("conformal", 0.9)
    with pytest.raises(AttributeError):
        spec.level = 0.5                                   # frozen
    for lvl in (0.0, 1.0, 1.5, float("nan"), float("inf")):
        with pytest.raises(ValueError, match=r"^level \(.*\) must be in \(0, 1\)$"):
            ThresholdSpec("paper", lvl)
        with pytest.raises(ValueError, match=r"^--level \(.*\) must be in \(0, 1\)$"):
            ThresholdSpec("paper", lvl, cli=True)
    with pytest.raises(ValueError, match=r"^beta \(1.2\) must be in \(0, 1\)$"):
        ThresholdSpec("trial-pac", 0.9, 1.2)
    with pytest.raises(ValueError, match=r"^--beta \(0.0\) must be in \(0, 1\)$"):
        ThresholdSpec("trial-pac", 0.9, 0.0, cli=True)
    # the library ignores a beta the rule does not use; the CLI refuses it
    assert choose_threshold("paper", None, _bounds(np.random.default_rng(5)),
                            beta=0.1).beta is None
    with pytest.raises(ValueError, match=r"^--beta applies to the trial-level rules only "
                                         r"\(trial-pac, trial-pac-matched, selective\), not "
                                         "to 'conformal'$"):
        ThresholdSpec("conformal", 0.9, 0.1, cli=True)
    with pytest.raises(ValueError, match="unknown threshold rule 'bogus'"):
        ThresholdSpec("bogus", 0.9, cli=True)


def test_the_cli_help_names_every_rule():
    """``emgdz train --help`` lists the rules in a literal (importing the registry there
    would slow every CLI call): this keeps the list and the registry equal."""
    import inspect

    from emgdz.cli.train import train

    text = inspect.signature(train).parameters["threshold"].default.help
    named = [w.strip(" .,") for w in text.split(":", 1)[1].replace(" or ", ", ").split(",")]
    assert [w.split(" (")[0] for w in named] == list(THRESHOLDS)
