"""`emgdz evaluate thresholds` on a tiny simulated cohort: tables, figures, report section,
and the invariants that make the comparison fair (one model per case, only T_dz varies)."""

import json

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from emgdz.bound import P_B_STAR, threshold_for
from emgdz.cli.app import app
from tests.conftest import simulate_cli

runner = CliRunner()


@pytest.fixture(scope="module")
def cohort(tmp_path_factory):
    root = tmp_path_factory.mktemp("thr") / "c"
    simulate_cli(root, "--subjects", "1", "--trials", "9", "--duration", "6", "--seed", "3",
                 "--tasks", "rr")
    return root


def _cfg(cohort):
    from emgdz.evaluate import EvalConfig

    return EvalConfig(data=str(cohort), models=("mvlr",), assist_subjects=1,
                      assist_tasks=("rr",), duration=6.0, jobs=1)


@pytest.fixture(scope="module")
def run(cohort, tmp_path_factory):
    from emgdz.evaluate import evaluate

    out = tmp_path_factory.mktemp("out")
    path = evaluate("thresholds", _cfg(cohort), out)
    doc = {"run": str(path), **json.loads((path / "metrics.json").read_text())}
    return doc, out


def test_outputs(run):
    doc, _ = run
    from pathlib import Path

    path = Path(doc["run"])
    assert {p.name for p in (path / "figures").iterdir()} == {
        f"thresholds_{n}.{e}" for n in ("coverage", "pci") for e in ("png", "pdf")}
    report = (path / "report.md").read_text()
    for needle in ("## Beyond the paper: threshold rules", "### Level 0.89", "*unseen*",
                   "**At level 0.89**", "trial-pac, seen task", "kept its own promise"):
        assert needle in report, needle
    rows = pd.read_csv(path / "tables" / "thresholds_rows.csv")
    summ = pd.read_csv(path / "tables" / "thresholds_summary.csv")
    from emgdz.bound import THRESHOLDS

    assert set(rows.rule) == set(THRESHOLDS)                # every rule of the registry
    assert set(rows.split) == {"test", "rr"} and set(summ.group) == {"seen", "unseen"}
    assert sorted(set(rows.level.round(4))) == [0.8, 0.8895, 0.95, 0.99]
    # at 0.89 the closing note is in metrics.json, one record per group and rule
    assert len(doc["thresholds_at_p_b_star"]) == 2 * len(THRESHOLDS)


def test_only_the_threshold_varies(run):
    doc, _ = run
    from pathlib import Path

    rows = pd.read_csv(Path(doc["run"]) / "tables" / "thresholds_rows.csv")
    for _, d in rows.groupby(["split", "joint"]):
        assert d.l_b_star.nunique() == 1 and d.n_test.nunique() == 1
        lb = float(d.l_b_star.iloc[0])
        paper = d[d.rule == "paper"].set_index("level").t_dz
        assert paper[P_B_STAR] == 2.0 * lb                                # Remark 1, exact
        assert paper[0.95] == pytest.approx(threshold_for(0.95, lb), abs=1e-12)
        for rule in ("conformal", "trial-pac", "dependent", "trial-pac-matched"):
            t = d[d.rule == rule].sort_values("level").t_dz.to_numpy()
            assert np.all(np.diff(t) >= 0)                    # higher level, larger T_dz
        for rule in ("conformal", "trial-pac"):               # the matched score: T* <= |e|
            a = d[d.rule == rule].sort_values("level").t_dz.to_numpy()
            b = d[d.rule == f"{rule}-matched"].sort_values("level").t_dz.to_numpy()
            assert np.all(b <= a * (1 + 1e-12))
        # a larger threshold never assists more samples
        p = d[d.rule == "paper"].sort_values("level")
        assert np.all(np.diff(p.frac_zero.to_numpy()) >= 0)
    pac = rows.rule.str.startswith("trial-pac") | (rows.rule == "selective")
    assert (rows[pac].beta == 0.2).all() and rows[~pac].beta.isna().all()


def test_cases_and_summary_carry_the_assistance_given(run):
    """Issue 23: per case the assisted fraction, precision, wrong torque and vacuous flag;
    the summary counts vacuous cases and the failures among the others."""
    doc, _ = run
    from pathlib import Path

    path = Path(doc["run"])
    rows = pd.read_csv(path / "tables" / "thresholds_rows.csv")
    summ = pd.read_csv(path / "tables" / "thresholds_summary.csv")
    np.testing.assert_allclose(rows.assisted_frac, 1 - rows.frac_zero, atol=1e-12)
    assert (rows.vacuous == (rows.assisted_frac < 0.10)).all()
    assert (rows.wrong_torque >= 0).all()
    assert (rows.precise_trials <= rows.precision_trials).all()
    assert (rows.precision_trials <= rows.n_trials).all()
    p = rows.precision.dropna()
    assert ((p >= 0) & (p <= 1)).all()
    assert (rows.precision.isna() == (rows.assisted_frac == 0)).all()
    assert (summ.cases_tested + summ.vacuous == summ.cases).all()
    assert (summ.failures_tested <= summ.failures).all()
    # the largest threshold never assists more (per rule, over levels)
    for _, d in rows[rows.rule == "paper"].groupby(["split", "joint"]):
        a = d.sort_values("level").assisted_frac.to_numpy()
        assert np.all(np.diff(a) <= 0)
    report = (path / "report.md").read_text()
    assert "| vacuous | failures, tested | assisted | precision |" in report


def test_rerun_resumes(cohort, run, caplog):
    from emgdz.evaluate import evaluate

    doc, out = run
    with caplog.at_level("INFO", logger="emgdz"):
        evaluate("thresholds", _cfg(cohort), out)
    assert "1 job(s), 1 already done, 0 to run" in caplog.text          # offline + closed
    assert caplog.text.count("already done, 0 to run") == 2
    res = runner.invoke(app, ["evaluate", "thresholds", "--models", "mvlr,bogus"])
    assert res.exit_code == 1 and "unknown model 'bogus'" in res.stderr


def test_closed_loop_dzc_leaves_the_other_conditions_unchanged(run, tmp_path):
    """DZC (trial-pac) runs beside TR and DZA; its calibration trials use their own seed
    stream, so TR and DZA equal a run without it."""
    from pathlib import Path

    from emgdz.experiments.assistance import run_assistance

    doc, _ = run
    path = Path(doc["run"])
    rows = pd.read_csv(path / "tables" / "thresholds_closed_loop_rows.csv")
    assert set(rows.condition) == {"tr", "dza", "dzc"}
    report = (path / "report.md").read_text()
    assert "### Closed loop: the paper's DZA against DZC (trial-pac" in report
    plain, th = run_assistance(tmp_path, n_subjects=1, duration=6.0, tasks=("rr",),
                               conditions=("tr", "dza"), n_jobs=1)
    cols = ["isj", "activation", "p_ma_shoulder", "pci_shoulder", "p_ma_elbow", "pci_elbow"]
    for cond in ("tr", "dza"):
        a = rows[rows.condition == cond][cols].to_numpy()
        b = plain[plain.condition == cond][cols].to_numpy()
        assert np.allclose(a, b, rtol=1e-9, atol=1e-12), cond
    assert "S1/dzc" not in th


def test_shared_read_gives_the_per_job_rows(cohort, monkeypatch):
    """Read once (``run_jobs(shared=...)``): a job given the shared, read-only subject
    returns exactly the rows it returns reading the subject itself."""
    import logging

    from emgdz.experiments.sweep import Job

    # the console handler an earlier CLI test left on the logger writes to that test's
    # closed stream: keep this test's records away from it
    lg = logging.getLogger("emgdz")
    monkeypatch.setattr(lg, "handlers", [h for h in lg.handlers
                                         if not getattr(h, "_emgdz_console", False)])
    from emgdz.experiments.thresholds import thresholds_data, thresholds_job

    job = Job("thresholds", "S1", "mvlr")
    ctx = {"data": str(cohort), "n_train": 3, "n_calibration": 4, "threads": 1,
           "rules": ["paper", "conformal"], "levels": [0.9],
           "model_overrides": {"mvlr": {"max_epochs": 5}}}
    alone = thresholds_job(job, ctx)
    shared = thresholds_job(job, ctx, shared=thresholds_data([job], ctx))
    assert pd.DataFrame(shared["rows"]).equals(pd.DataFrame(alone["rows"]))


def test_edited_data_is_recomputed_not_reused(cohort, tmp_path, caplog):
    """The study's jobs are keyed on the subject's files: a dataset edited in place (same
    path) recomputes its jobs instead of reusing results computed from the old files."""
    import logging
    import shutil

    from emgdz.experiments.thresholds import run_thresholds

    data = tmp_path / "data"
    shutil.copytree(cohort, data)
    first = run_thresholds(data, tmp_path / "out", models=["mvlr"], n_jobs=1)
    f = data / "S1" / "S1.json"
    f.write_text(json.dumps({**json.loads(f.read_text()), "note": "edited"}))
    with caplog.at_level(logging.INFO, logger="emgdz"):
        again = run_thresholds(data, tmp_path / "out", models=["mvlr"], n_jobs=1)
    assert "0 already done, 1 to run" in caplog.text
    pd.testing.assert_frame_equal(first, again)      # the edit changed no number


def test_the_assistance_rules_are_judged_on_their_own_promise(cohort, monkeypatch):
    """risk-control on the mean wrong torque against epsilon (one epsilon, 0.5 N·m),
    risk-control-trials uncertifiable with 4 calibration trials (no assistance, as its
    theorem says), weighted-conformal calibrated per split on that split's EMG only."""
    import logging

    from emgdz.bound.risk import wrong_torque  # noqa: F401  (the column's definition)
    from emgdz.experiments.sweep import Job
    from emgdz.experiments.thresholds import EPSILONS, thresholds_job

    lg = logging.getLogger("emgdz")
    monkeypatch.setattr(lg, "handlers", [h for h in lg.handlers
                                         if not getattr(h, "_emgdz_console", False)])
    ctx = {"data": str(cohort), "n_train": 3, "n_calibration": 4, "threads": 1,
           "rules": ["conformal-matched", "risk-control", "risk-control-trials", "selective",
                     "mondrian", "weighted-conformal"], "levels": [0.9],
           "model_overrides": {"mvlr": {"max_epochs": 5}}}
    rows = pd.DataFrame(thresholds_job(Job("thresholds", "S1", "mvlr"), ctx)["rows"])
    assert EPSILONS == (0.5,)
    rc = rows[rows.rule == "risk-control"]
    assert (rc.epsilon == 0.5).all() and (rc.covered == (rc.wrong_torque <= 0.5)).all()
    assert rows[rows.rule != "risk-control"].query("rule != 'risk-control-trials'"
                                                   ).epsilon.isna().all()
    rct = rows[rows.rule == "risk-control-trials"]
    assert np.isinf(rct.t_dz).all() and (rct.frac_zero == 1).all()
    assert (rct.wrong_torque == 0).all() and rct.detail_uncertified.str.contains(
        "needs at least").all()
    wc = rows[rows.rule == "weighted-conformal"]
    assert wc.detail_ess.notna().all() and set(wc.split) == {"test", "rr"}
    assert wc.groupby("joint").detail_n_shift.nunique().eq(2).all()    # one recording each
    mon = rows[rows.rule == "mondrian"]
    q = [c for c in ("detail_q_neg", "detail_q_pos") if c in mon]   # groups calibrated
    assert q and (mon.t_dz == mon[q].max(axis=1)).all()
    for _, d in rows.groupby(["split", "joint"]):       # the T* rules: never above |e|-based
        assert d.l_b_star.nunique() == 1


# --- task shift: load added vs load removed -------------------------------------------------

_SHIFT_CTX = {"n_train": 3, "n_calibration": 4, "threads": 1,
              "rules": ["paper", "conformal", "trial-pac"], "levels": [P_B_STAR],
              "model_overrides": {"mvlr": {"max_epochs": 5}}}


@pytest.fixture(scope="module")
def shift_cohorts(tmp_path_factory):
    """One subject twice: experiment 1's test tasks once each, and the threshold study's
    own cohort (each test task four times, the first four trials the same)."""
    from emgdz.experiments.thresholds import COHORT_TASKS

    base = tmp_path_factory.mktemp("shift")
    common = ("--subjects", "1", "--trials", "8", "--duration", "6", "--seed", "5")
    once = simulate_cli(base / "once", *common, "--tasks", "ptt,ltt,rr,pp")
    four = simulate_cli(base / "four", *common, "--tasks", ",".join(COHORT_TASKS))
    return once, four


@pytest.fixture(scope="module")
def shift_results(shift_cohorts):
    from emgdz.experiments.sweep import Job
    from emgdz.experiments.thresholds import thresholds_job

    job = Job("thresholds", "S1", "mvlr")
    return [thresholds_job(job, {**_SHIFT_CTX, "data": str(c)}) for c in shift_cohorts]


def test_shift_splits_have_the_right_tasks(shift_cohorts):
    from emgdz.experiments.guarantee import read_subject
    from emgdz.experiments.thresholds import LOAD_TASKS, NO_LOAD_TASKS, _shift_trials

    subj = read_subject(shift_cohorts[1], "S1", raw=False)
    splits = _shift_trials(subj, _SHIFT_CTX, 7)
    assert set(splits) == {"load-added", "load-removed"}
    for shift, (train, test) in (("load-added", (NO_LOAD_TASKS, LOAD_TASKS)),
                                 ("load-removed", (LOAD_TASKS, NO_LOAD_TASKS))):
        fit, cal, tst = splits[shift]
        assert len(fit) == 3 and len(cal) == 4 and len(tst) == 8
        assert {t.task for t in fit} == {t.task for t in cal} == set(train)
        assert {t.task for t in tst} == set(test)
        assert len({(t.task, t.name) for t in fit + cal + tst}) == 15     # no trial twice
    # the same amount of training data on both sides (paired tasks, same lengths)
    n = {k: sum(len(t.tau) for t in v[0]) for k, v in splits.items()}
    assert n["load-added"] == n["load-removed"]
    # experiment 1's cohort lacks the repeats: no shift split
    assert _shift_trials(read_subject(shift_cohorts[0], "S1", raw=False), _SHIFT_CTX, 7) == {}


def test_shift_rows_and_da_reference(shift_results):
    once, four = shift_results
    rows = pd.DataFrame(four["shift_rows"])
    assert set(rows["shift"]) == {"seen", "load-added", "load-removed"}
    assert set(pd.DataFrame(once["shift_rows"])["shift"]) == {"seen"}
    got = rows.groupby("shift")[["train_tasks", "test_tasks"]].first().to_dict("index")
    assert got["load-added"] == {"train_tasks": "ptt,rr", "test_tasks": "ltt,pp"}
    assert got["load-removed"] == {"train_tasks": "ltt,pp", "test_tasks": "ptt,rr"}
    assert got["seen"] == {"train_tasks": "random_tracking", "test_tasks": "random_tracking"}
    for shift, d in rows[rows.samples == "all"].groupby("shift"):
        assert set(d.rule) == {"paper", "conformal", "trial-pac", "da"}, shift
        assert (d[d.rule == "da"].t_dz == 0).all()
        assert d.n_test.nunique() == 1                          # one test set per shift
    assert (rows[rows["shift"] != "seen"].n_trials[rows.samples == "all"] == 8).all()
    n_fit = rows.groupby("shift").n_train_samples.unique()
    assert list(n_fit["load-added"]) == list(n_fit["load-removed"])     # same training size
    # DA is never matched on the excessive samples
    exc = rows[(rows.samples == "excessive") & (rows.rule == "da")]
    assert len(exc) and (exc.p_ma == 0).all()
    from emgdz.experiments.thresholds import shift_summary

    s = shift_summary(rows)
    assert {"kept", "frac_trials_kept", "frac_cases_kept", "does_not_test"} <= set(s.columns)
    assert not s[s.samples == "excessive"].does_not_test.any()


def test_repeated_task_trials_leave_the_existing_splits_unchanged(shift_results):
    """The study's own cohort (test tasks repeated) gives the seen and unseen rows of
    experiment 1's cohort, bit for bit."""
    once, four = shift_results
    a, b = pd.DataFrame(once["rows"]), pd.DataFrame(four["rows"])
    assert set(a.split) == {"test", "ptt", "ltt", "rr", "pp"}
    pd.testing.assert_frame_equal(a, b)
    sa = pd.DataFrame(once["shift_rows"])
    sb = pd.DataFrame(four["shift_rows"])
    pd.testing.assert_frame_equal(sa, sb[sb["shift"] == "seen"].reset_index(drop=True))


class _Bound:
    l_b_star = 1.0


class _Model:
    joints = ("shoulder", "elbow")
    bounds = (_Bound(), _Bound())


class _Th:
    def __init__(self, t, epsilon=None, beta=None):
        self.t_dz, self.level, self.beta, self.details = np.array([t, t]), P_B_STAR, beta, [{}, {}]
        self.epsilon = epsilon


def _synthetic(gain: float, ths: dict | None = None) -> pd.DataFrame:
    from emgdz.experiments.thresholds import shift_rows, shift_summary

    t = np.linspace(0, 20, 2000)
    taus = [np.column_stack([10 * np.sin(t + k), 6 * np.cos(t + k)]) for k in range(5)]
    preds = [gain * y for y in taus]
    rows = shift_rows({"subject": "S1", "model": "m", "seed": 0, "shift": "synthetic",
                       "train_tasks": "a", "test_tasks": "b"}, _Model(),
                      ths or {("paper", P_B_STAR): _Th(1.0)}, preds, taus)
    return shift_summary(pd.DataFrame(rows))


def test_shift_rows_judge_each_rule_and_da_on_that_rules_promise():
    """A 2 % over-estimate: DA is never matched (P(M_a) ~ 0, the paper's promise is tested)
    and its trials are imprecise (the selective rule's promise is tested), but its mean
    wrong torque is ~0.1 N·m, so DA keeps risk control's promise at epsilon = 0.5 N·m: that
    shift does not test it. Each rule's own ``kept`` follows its own promise."""
    ths = {("paper", None, None): _Th(1.0), ("risk-control", None, 0.5): _Th(1.0, 0.5),
           ("risk-control", None, 0.05): _Th(1.0, 0.05),
           ("selective", None, None): _Th(1.0, beta=0.2)}
    s = _synthetic(1.02, ths)
    a = s[s.samples == "all"]
    da = a[a.rule == "da"].iloc[0]
    assert da.mean_p_ma < 0.05 and 0.05 < da.wrong_torque < 0.5
    assert len(a[a.rule == "da"]) == 1                 # one DA row per level
    rc = a[a.rule == "risk-control"].set_index("epsilon")
    assert set(rc.index) == {0.5, 0.05}                # one row per epsilon
    assert rc.loc[0.5, "does_not_test"] and not rc.loc[0.05, "does_not_test"]
    assert (rc.kept == (rc.wrong_torque <= rc.index.to_numpy())).all()
    assert not a[a.rule == "paper"].does_not_test.iloc[0]
    sel = a[a.rule == "selective"].iloc[0]
    assert not sel.does_not_test
    assert sel.kept == (sel.trials_below / sel.trials <= 0.2)
    # the risk-control rows carry their epsilon, the others none; per joint columns for all
    assert a[a.rule != "risk-control"].epsilon.isna().all()
    assert a.assisted_frac_elbow.notna().all() and a.wrong_torque_shoulder.notna().all()


def test_does_not_test_marks_under_estimation_only():
    """Under-estimation (|τ̂| < |τ|, same sign) is matched without a dead-zone: DA keeps
    the promise and the shift does not test it. Over-estimation is never matched by DA:
    the shift tests the promise, and only the dead-zone can keep it."""
    under = _synthetic(0.5)
    over = _synthetic(1.5)
    u = under[under.samples == "all"].set_index("rule")
    o = over[over.samples == "all"].set_index("rule")
    assert u.loc["da", "mean_p_ma"] == 1.0 and u.loc["da", "kept"]
    assert u.loc["paper", "does_not_test"] and u.loc["da", "does_not_test"]
    assert o.loc["da", "mean_p_ma"] < 0.05 and not o.loc["da", "kept"]
    assert not o.loc["paper", "does_not_test"] and not o.loc["da", "does_not_test"]
    # a 1 N·m dead-zone rescues the over-estimates below 1 N·m only: broken here
    assert not o.loc["paper", "kept"] and o.loc["paper", "mean_p_ma"] > o.loc["da", "mean_p_ma"]
    assert set(under.samples) == {"all"}          # no excessive sample when under-estimating
    assert set(over.samples) == {"all", "excessive"}


def test_evaluate_writes_the_shift_table_and_section(run):
    """On a cohort without the repeated load tasks the shift table has the seen task only,
    with DA; the section says which shifts did not run."""
    from pathlib import Path

    doc, _ = run
    path = Path(doc["run"])
    s = pd.read_csv(path / "tables" / "thresholds_shift_summary.csv")
    assert (path / "tables" / "thresholds_shift_summary.parquet").is_file()
    assert set(s["shift"]) == {"seen"} and "da" in set(s.rule)
    assert set(s.samples) == {"all", "excessive"}
    report = (path / "report.md").read_text()
    assert "### Task shift: load added vs load removed" in report
    assert "Not run (the dataset lacks the trials): load-added, load-removed." in report
    assert {r["shift"] for r in doc["thresholds_shift_at_p_b_star"]} == {"seen"}


def test_shift_summary_carries_the_case_metrics_it_does_not_know(monkeypatch):
    """A column the case metrics add (e.g. the assisted fraction) is averaged into the
    summary, per joint too, and shown by the report section."""
    from emgdz.experiments import thresholds as thr
    from emgdz.report.thresholds_shift import shift_section

    plain = thr._case_metrics

    def more(t, preds, taus, j, level, promise=("matched", None)):
        m = plain(t, preds, taus, j, level, promise)
        return {**m, "assisted_fraction": 1.0 - m["frac_zero"]}

    monkeypatch.setattr(thr, "_case_metrics", more)
    s = _synthetic(1.5)
    assert {"assisted_fraction", "assisted_fraction_elbow", "frac_zero_elbow"} <= set(s.columns)
    assert np.allclose(s.assisted_fraction, 1.0 - s.frac_zero)
    assert s.assisted_fraction_elbow.notna().all() and s.frac_zero_shoulder.notna().all()
    assert np.allclose(s.assisted_frac_elbow, 1.0 - s.frac_zero_elbow)   # _case_metrics' own
    rows = pd.DataFrame({"shift": ["synthetic"], "subject": ["S1"]})
    lines = "\n".join(shift_section({"thresholds_shift_summary": s.assign(shift="seen"),
                                     "thresholds_shift_rows": rows.assign(shift="seen")}))
    assert "assisted_fraction" in lines and "τ_r = 0 elbow" in lines
    assert "Not run (the dataset lacks the trials): load-added, load-removed." in lines


def test_shift_section_says_which_rules_break():
    """Over-estimation under a shift: the paper's 1 N·m rule is tested and broken, and no
    rule is listed as keeping its promise under every shift."""
    from emgdz.report.thresholds_shift import shift_section

    s = _synthetic(1.5).assign(shift="load-removed")
    rows = pd.DataFrame({"shift": ["load-removed"], "subject": ["S1"]})
    text = "\n".join(shift_section({"thresholds_shift_summary": s,
                                    "thresholds_shift_rows": rows}))
    assert "Tested (1 rule(s)): kept by none; broken by paper." in text
    assert "(load-removed; at least one does): none" in text
    u = _synthetic(0.5).assign(shift="load-added")
    text = "\n".join(shift_section({"thresholds_shift_summary": u,
                                    "thresholds_shift_rows": rows.assign(shift="load-added")}))
    assert "This shift **does not test** any rule's promise" in text
    assert "No shift tests any rule's promise." in text


def test_shift_models_restrict_the_task_shift_to_those_families(shift_cohorts, shift_results):
    """``shift_models`` (the reduced run: QUICK_SHIFT_MODELS) leaves a family out of the
    task shift only: its seen rows are those of the full study, it trains no shift model;
    a family in the list gets its shift rows as before."""
    from emgdz.experiments.sweep import Job
    from emgdz.experiments.thresholds import QUICK_SHIFT_MODELS, thresholds_job

    assert "lstm" not in QUICK_SHIFT_MODELS and "cnn_lstm" not in QUICK_SHIFT_MODELS
    ctx = {**_SHIFT_CTX, "data": str(shift_cohorts[1])}
    job = Job("thresholds", "S1", "mvlr")
    out = thresholds_job(job, {**ctx, "shift_models": ["4hnn"]})
    full = shift_results[1]

    def frame(rows):
        return pd.DataFrame(rows).reset_index(drop=True)

    pd.testing.assert_frame_equal(frame(out["rows"]), frame(full["rows"]))
    seen = [r for r in full["shift_rows"] if r["shift"] == "seen"]
    assert len(seen) < len(full["shift_rows"])
    pd.testing.assert_frame_equal(frame(out["shift_rows"]), frame(seen))
    assert out["shift_train_seconds"] == {}
    kept = thresholds_job(job, {**ctx, "shift_models": ["mvlr"]})
    pd.testing.assert_frame_equal(frame(kept["shift_rows"]), frame(full["shift_rows"]))


class _Recorded(Exception):
    pass


def test_quick_run_says_which_families_the_shift_trains(monkeypatch, tmp_path,
                                                         shift_results):
    """The reduced run passes QUICK_SHIFT_MODELS (of its models) and the section says so;
    the full run passes none, so its jobs' keys do not change."""
    from emgdz.evaluate import EvalConfig
    from emgdz.experiments import thresholds as thr
    from emgdz.report.thresholds_shift import shift_section

    got = {}

    def record(*a, **k):
        got[cfg.quick] = k["shift_models"]
        raise _Recorded

    monkeypatch.setattr(thr, "thresholds_results", record)
    monkeypatch.setattr(thr, "_subject_dirs", lambda data: [])
    for quick in (True, False):
        cfg = EvalConfig(quick=quick, assist_tasks=("rr",)).resolved()
        res: dict = {}
        with pytest.raises(_Recorded):
            thr.run_thresholds_experiment(type("Run", (), {"path": tmp_path})(), tmp_path,
                                          cfg, res, False)
        assert ("thresholds_shift_models" in res) is quick
    assert got == {True: list(thr.QUICK_SHIFT_MODELS), False: None}

    rows = pd.DataFrame(shift_results[1]["shift_rows"])
    lstm = rows[rows["shift"] == "seen"].assign(model="lstm")
    rows = pd.concat([rows, lstm], ignore_index=True)
    res = {"thresholds_shift_rows": rows, "thresholds_shift_summary": thr.shift_summary(rows)}
    assert not any("Reduced run" in ln for ln in shift_section(res))        # the full run
    lines = shift_section({**res, "thresholds_shift_models": ["mvlr"]})
    line = next(ln for ln in lines if "Reduced run" in ln)
    assert "models of MVLR only" in line and "seen task has MVLR, LSTM" in line
