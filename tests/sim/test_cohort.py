"""End-to-end: a 2-subject simulated cohort in the public layout."""

import hashlib
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from emgdz.cli.app import app
from emgdz.data import PAPER_MUSCLES, load_quesada

runner = CliRunner()


def _digest(root):
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        if p.is_file():
            h.update(str(p.relative_to(root)).encode())
            h.update(p.read_bytes())
    return h.hexdigest()


@pytest.fixture(scope="module")
def cohort(tmp_path_factory):
    root = tmp_path_factory.mktemp("cohort") / "c"
    res = runner.invoke(app, ["-q", "simulate", "cohort", "--subjects", "2", "--trials", "3",
                              "--duration", "12", "--tasks", "pp", "--seed", "3",
                              "--out", str(root), "--json"])
    assert res.exit_code == 0, res.output
    return root


def test_cohort_layout_reads_unchanged(cohort):
    assert sorted(p.name for p in cohort.iterdir()) == ["S1", "S2"]
    assert (cohort / "S1" / "S1.json").exists() and (cohort / "S1" / "MVC").is_dir()
    for f in ("emgFilt.csv", "humanPositions.csv", "humanVelocities.csv", "muscleTorque.csv"):
        assert (cohort / "S2" / "MJ" / "T2" / f).exists()
    ds = load_quesada(cohort)
    assert len(ds.trials()) == 6
    tr = ds.subject("S1").trial("T0")
    assert tr.muscles == PAPER_MUSCLES and tr.n_samples == 1200 and tr.fs == 100.0
    pp = load_quesada(cohort, protocol="PP").subject("S2").trials[0]
    assert pp.task == "pp" and pp.condition == "transparent"
    meta = json.loads((cohort / "S1" / "S1.json").read_text())
    assert 1.55 <= meta["height"] <= 1.95 and "simulated" in meta


def test_same_seed_gives_identical_files(cohort, tmp_path):
    again = tmp_path / "again"
    res = runner.invoke(app, ["-q", "simulate", "cohort", "--subjects", "2", "--trials", "3",
                              "--duration", "12", "--tasks", "pp", "--seed", "3", "--jobs", "1",
                              "--out", str(again)])
    assert res.exit_code == 0, res.output
    assert _digest(again) == _digest(cohort)


def test_data_check_shows_plausible_ranges(cohort):
    res = runner.invoke(app, ["-q", "data", "check", str(cohort), "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    sh, el = doc["torque"]["shoulder_elv"], doc["torque"]["elbow_flexion"]
    assert 8 < sh["max"] < 60 and 3 < el["max"] < 30
    assert all(r["p99"] < 1.0 and r["min"] > -0.05 for r in doc["emg"].values())


def test_simulated_emg_predicts_torque_but_not_perfectly(cohort):
    """The difficulty check in small: linear envelopes -> torque, train 2 / test 1 trial."""
    ds = load_quesada(cohort)
    for s in ds:
        X = [np.column_stack([t.emg[:-10], np.ones(t.n_samples - 10)]) for t in s.trials]
        Y = [t.tau[10:] for t in s.trials]
        coef = np.linalg.lstsq(np.vstack(X[:2]), np.vstack(Y[:2]), rcond=None)[0]
        pred = X[2] @ coef
        r2 = 1 - ((Y[2] - pred) ** 2).sum(0) / ((Y[2] - Y[2].mean(0)) ** 2).sum(0)
        assert (r2 > 0.0).all() and (r2 < 0.99).all(), r2


def test_plot_and_bad_task(cohort, tmp_path):
    out = tmp_path / "t.png"
    res = runner.invoke(app, ["-q", "simulate", "plot", str(cohort), "--subject", "S2",
                              "--trial", "T1", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert out.stat().st_size > 10_000
    res = runner.invoke(app, ["simulate", "cohort", "--subjects", "1", "--tasks", "ppx",
                              "--out", str(tmp_path / "x")])
    assert res.exit_code == 1 and "unknown test task 'ppx'" in res.stderr


def test_raw_emg_reprocessed_gives_the_recorded_envelopes(tmp_path):
    """emgFilt.csv is emgRaw.csv through emgdz.emg (with the MVC trials), as for real data;
    they differ only by zero-phase edge effects (the record was cut from a longer one)."""
    from emgdz.emg import envelope, mvc_from_recordings

    res = runner.invoke(app, ["-q", "simulate", "cohort", "--subjects", "1", "--trials", "1",
                              "--duration", "10", "--raw", "--jobs", "1", "--out",
                              str(tmp_path)])
    assert res.exit_code == 0, res.output
    s = load_quesada(tmp_path).subject("S1")
    tr = s.trials[0]
    assert tr.emg_raw.shape == (20 * tr.n_samples, 8) and tr.fs_raw == 2000.0
    mvc = mvc_from_recordings([r.emg_raw for r in s.mvc], 2000.0)
    env = envelope(tr.emg_raw, 2000.0, mvc=mvc)
    np.testing.assert_allclose(env[200:-200], tr.emg[200:-200], atol=1e-5)
