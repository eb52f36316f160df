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
