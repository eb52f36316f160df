"""Sweep executors: any concurrent.futures-style executor, submitit's local backend through
the CLI (tables equal the process executor's), resume across executors, and the SLURM
parameters submitit would submit with."""

import os
import stat
from concurrent.futures import ThreadPoolExecutor

import pandas as pd
import pytest
from typer.testing import CliRunner

from emgdz.cli.app import app
from emgdz.experiments.guarantee import run_guarantee
from tests.conftest import simulate_cli

runner = CliRunner()
VOLATILE = ["train_seconds", "seconds"]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    # the scale of tests/test_evaluate.py's cohort
    root = tmp_path_factory.mktemp("sweep") / "c"
    simulate_cli(root, "--subjects", "3", "--trials", "4", "--duration", "8", "--seed", "2")
    return root


def _rows(out):
    (run,) = (out / "evaluate").iterdir()
    df = pd.read_csv(run / "tables" / "guarantee_rows.csv")
    return run, df.drop(columns=[c for c in VOLATILE if c in df]).sort_values(
        ["subject", "model", "split", "joint"]).reset_index(drop=True)


def _evaluate(data, out, executor):
    return runner.invoke(app, ["-q", "evaluate", "guarantee", "--data", str(data), "--models",
                               "mvlr", "--subjects", "2", "--jobs", "2", "--executor",
                               executor, "--time", "20", "--out", str(out)])


def test_submitit_local_evaluation_equals_process(tiny, tmp_path):
    pytest.importorskip("submitit")
    res = _evaluate(tiny, tmp_path / "proc", "process")
    assert res.exit_code == 0, res.output
    res = _evaluate(tiny, tmp_path / "sub", "submitit-local")
    assert res.exit_code == 0, res.output
    run, got = _rows(tmp_path / "sub")
    _, ref = _rows(tmp_path / "proc")
    assert len(got) > 0
    pd.testing.assert_frame_equal(got, ref)
    # the jobs really went through submitit (its scripts and logs), and the report exists
    assert list((run / "submitit").glob("*/*_result.pkl"))
    assert (run / "report.md").is_file()


def test_resume_across_executors(tiny, tmp_path):
    pytest.importorskip("submitit")
    out = tmp_path / "mixed"
    run_guarantee(tiny, out, models=["mvlr"], subjects=["S1"], n_jobs=1)       # process
    stamp = next(out.glob("jobs/*S1*/result.json")).stat().st_mtime_ns
    with ThreadPoolExecutor(1) as ex:                                           # any executor
        run_guarantee(tiny, out, models=["mvlr"], subjects=["S1", "S2"], executor=ex)
    df, _ = run_guarantee(tiny, out, models=["mvlr"], subjects=["S1", "S2", "S3"],
                          executor="submitit-local", n_jobs=1)
    assert next(out.glob("jobs/*S1*/result.json")).stat().st_mtime_ns == stamp
    assert len(list(out.glob("submitit/*/*_result.pkl"))) == 1      # only S3 ran there
    ref, _ = run_guarantee(tiny, tmp_path / "ref", models=["mvlr"],
                           subjects=["S1", "S2", "S3"], n_jobs=1)
    drop = [c for c in VOLATILE if c in df]
    pd.testing.assert_frame_equal(df.drop(columns=drop), ref.drop(columns=drop))


def test_bad_executor_objects_and_names(tiny, tmp_path):
    with pytest.raises(TypeError, match="submit"):
        run_guarantee(tiny, tmp_path, models=["mvlr"], subjects=["S1"], executor=object())
    res = _evaluate(tiny, tmp_path / "x", "pbs")
    assert res.exit_code == 1 and "--executor ('pbs') must be one of" in res.output
    assert "Traceback" not in res.output


def test_slurm_without_a_cluster_is_one_line(tiny, tmp_path, monkeypatch):
    pytest.importorskip("submitit")
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    res = _evaluate(tiny, tmp_path / "s", "slurm")
    assert res.exit_code == 1 and "--executor slurm:" in res.output and "srun" in res.output
    assert len(res.output.strip().splitlines()) == 1


def test_slurm_parameters_reach_the_sbatch_script(tmp_path, monkeypatch):
    """No SLURM here: a stand-in ``srun`` on PATH lets submitit build its executor, and the
    sbatch script it would submit carries --partition, --time and --mem."""
    pytest.importorskip("submitit")
    from emgdz.experiments.sweep import SubmititOptions, submitit_executor

    bindir = tmp_path / "bin"
    bindir.mkdir()
    fake = bindir / "srun"
    fake.write_text("#!/bin/sh\nexit 0\n")
    fake.chmod(fake.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setenv("PATH", f"{bindir}{os.pathsep}{os.environ['PATH']}")
    ex = submitit_executor("slurm", tmp_path, SubmititOptions(partition="gpu", time_min=30,
                                                              mem_gb=8), n_jobs=4)
    script = ex._executor._make_submission_file_text("echo hi", "uid")
    for line in ("#SBATCH --partition=gpu", "#SBATCH --time=30", "#SBATCH --mem=8GB",
                 "#SBATCH --cpus-per-task=1"):
        assert line in script, script
    assert ex._executor.parameters["array_parallelism"] == 4          # --jobs at once
    with pytest.raises(ValueError, match="time_min"):
        SubmititOptions(time_min=0)
