"""Read once: the jobs of a subject share one read (``run_jobs(shared=...)``) and give the
results, folders and keys of the jobs run one by one; a sweep resumes across the two; the
shared data cannot be changed by a job; tasks are split to keep every worker busy."""

from __future__ import annotations

import json

import numpy as np
import pytest

from emgdz.experiments import guarantee as g
from emgdz.experiments.sweep import Job, Shared, _tasks, load_arrays, run_jobs
from tests.conftest import simulate_cli

MODELS = ["mvlr", "nlmap", "4hnn", "lstm", "cnn_lstm"]
ENVELOPES = ("causal", "zero-phase")
#: every family, trained briefly (the identity holds at any length; the tests stay fast)
SHORT = {m: {"max_epochs": 5} for m in MODELS}
_READ = g.read_subject


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    root = tmp_path_factory.mktemp("shared") / "c"
    simulate_cli(root, "--subjects", "2", "--trials", "4", "--duration", "6", "--seed", "3",
                 "--tasks", "rr", "--jobs", "1")
    return root


def _sweep(data, out, shared, monkeypatch, models=MODELS, subjects=("S1",), n_jobs=1):
    reads = []
    monkeypatch.setattr(g, "read_subject", lambda *a, **k: reads.append(a[1]) or _READ(*a, **k))
    jobs = [Job(g.job_kind(e), s, m) for e in ENVELOPES for s in subjects for m in models]
    ctx = {"data": str(data), "n_train": 3, "threads": 1, "model_overrides": SHORT}
    res = run_jobs(g.guarantee_job, jobs, out, context=ctx, n_jobs=n_jobs,
                   inputs=g.guarantee_inputs, location_keys=("data",),
                   shared=Shared(g.by_subject, g.guarantee_data) if shared else None)
    return jobs, res, reads


def _stable(res: dict) -> dict:
    out = {k: v for k, v in res.items() if k not in ("seconds", "checksum")}
    out["rows"] = [{k: v for k, v in r.items() if k != "train_seconds"} for r in res["rows"]]
    return out


def test_shared_read_gives_the_per_job_results(tiny, tmp_path, monkeypatch):
    jobs, ref, reads_ref = _sweep(tiny, tmp_path / "each", False, monkeypatch)
    _, got, reads = _sweep(tiny, tmp_path / "once", True, monkeypatch)
    assert reads_ref == ["S1"] * len(jobs) and reads == ["S1"]     # 10 reads -> 1
    for a, b, job in zip(got, ref, jobs, strict=True):
        assert _stable(a) == _stable(b), job.key         # rows, histograms, T_dz, keys
        arr_a, arr_b = load_arrays(tmp_path / "once", job), load_arrays(tmp_path / "each", job)
        assert arr_a.keys() == arr_b.keys() and arr_a
        for k in arr_a:
            np.testing.assert_array_equal(arr_a[k], arr_b[k])
    # a sweep run one way resumes the other way: nothing is recomputed
    stamps = {p: p.stat().st_mtime_ns for p in (tmp_path / "once").glob("jobs/*/result.json")}
    _, again, reads = _sweep(tiny, tmp_path / "once", False, monkeypatch)
    assert reads == [] and len(stamps) == len(jobs)
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
    assert [_stable(r) for r in again] == [_stable(r) for r in got]


def test_a_changed_input_recomputes_only_that_subjects_jobs(tiny, tmp_path, monkeypatch):
    import shutil

    data = tmp_path / "data"
    shutil.copytree(tiny, data)
    _sweep(data, tmp_path / "out", True, monkeypatch, models=["mvlr"], subjects=("S1", "S2"))
    f = data / "S2" / "S2.json"
    doc = json.loads(f.read_text())
    f.write_text(json.dumps({**doc, "note": "edited"}))
    _, _, reads = _sweep(data, tmp_path / "out", True, monkeypatch, models=["mvlr"],
                         subjects=("S1", "S2"))
    assert reads == ["S2"]


def test_shared_data_is_read_only(tiny):
    subj = g.guarantee_data([Job(g.job_kind("causal"), "S1", "mvlr")], {"data": str(tiny)})
    with pytest.raises(ValueError, match="read-only"):
        subj.trials[0].emg[0, 0] = 1.0
    with pytest.raises(ValueError, match="one subject"):
        g.guarantee_data([Job("guarantee-causal", s, "mvlr") for s in ("S1", "S2")],
                         {"data": str(tiny)})


def test_process_pool_with_shared_reads_matches_serial(tiny, tmp_path, monkeypatch):
    _, ser, _ = _sweep(tiny, tmp_path / "ser", True, monkeypatch, models=["mvlr", "4hnn"],
                       subjects=("S1", "S2"))
    _, par, _ = _sweep(tiny, tmp_path / "par", True, monkeypatch, models=["mvlr", "4hnn"],
                       subjects=("S1", "S2"), n_jobs=2)
    assert [_stable(r) for r in par] == [_stable(r) for r in ser]


def _jobs(n_subjects, n_models):
    return [Job("k", f"S{s}", f"m{m}") for s in range(n_subjects) for m in range(n_models)]


def test_tasks_are_groups_split_to_a_multiple_of_the_workers():
    by = Shared(g.by_subject, g.guarantee_data)
    assert _tasks(_jobs(2, 3), None, 2) == [[j] for j in _jobs(2, 3)]
    tasks = _tasks(_jobs(4, 10), by, 2)                     # 4 groups, 2 workers: whole
    assert [len(t) for t in tasks] == [10] * 4
    assert all(len({j.subject for j in t}) == 1 for t in tasks)
    tasks = _tasks(_jobs(17, 10), by, 2)                    # 17 -> 18: one group halved
    assert [len(t) for t in tasks] == [10] * 16 + [5, 5]
    group = [j for j in _jobs(17, 10) if j.subject == tasks[-1][0].subject]
    assert tasks[-2:] == [group[0::2], group[1::2]]        # alternate jobs, not front/back
    tasks = _tasks(_jobs(3, 10), by, 16)                    # few groups, many workers
    assert len(tasks) == 16 and sum(map(len, tasks)) == 30
    assert sorted(j.key for t in tasks for j in t) == sorted(j.key for j in _jobs(3, 10))
    assert len(_tasks(_jobs(1, 3), by, 16)) == 3            # at most one task per job
    assert [len(t) for t in _tasks(_jobs(5, 2), by, 1)] == [2] * 5


def _pid_job(job, context):
    import os
    import sys

    return {"pid": os.getpid(), "preloaded": context["module"] in sys.modules}


def test_one_pool_serves_nested_sweeps_with_modules_preloaded(tmp_path, monkeypatch):
    import concurrent.futures
    import sys

    from emgdz.experiments import sweep
    from emgdz.experiments.sweep import process_pool

    assert "torch" in sweep.PRELOAD and "torch._dynamo" not in sweep.PRELOAD
    monkeypatch.delitem(sys.modules, "colorsys", raising=False)   # a module nobody needs
    monkeypatch.setattr(sweep, "PRELOAD", ("colorsys",))
    ctx = {"module": "colorsys"}
    made = []
    real = concurrent.futures.ProcessPoolExecutor
    from emgdz._core import workers

    monkeypatch.setattr(workers, "ProcessPoolExecutor",       # where the pool is made
                        lambda *a, **k: made.append(k) or real(*a, **k))
    jobs = [Job("pid", f"S{i}", "m") for i in range(4)]
    with process_pool(2):
        a = run_jobs(_pid_job, jobs, tmp_path / "a", n_jobs=2, context=ctx)
        b = run_jobs(_pid_job, jobs, tmp_path / "b", n_jobs=2, context=ctx)
    assert len(made) == 1                                  # one pool for both sweeps
    assert len({r["pid"] for r in a + b}) <= 2
    assert all(r["preloaded"] for r in a + b)              # imported before the fork
    run_jobs(_pid_job, jobs, tmp_path / "c", n_jobs=2, context=ctx)   # a pool of its own
    assert len(made) == 2


def test_memoised_file_digests_give_the_same_keys(tiny):
    from emgdz.experiments.sweep import _input_files, input_key

    ctx = {"data": str(tiny)}
    jobs = [Job(g.job_kind(e), "S1", m) for e in ENVELOPES for m in MODELS]
    hashes: dict = {}
    got = [input_key(g.guarantee_job, j, ctx, g.guarantee_inputs, ("data",), hashes)
           for j in jobs]
    ref = [input_key(g.guarantee_job, j, ctx, g.guarantee_inputs, ("data",)) for j in jobs]
    assert got == ref and len(set(got)) == len(jobs)
    from emgdz.models.config import config_file

    configs = [str(config_file(m)) for m in dict.fromkeys(MODELS)]
    digests = [k for k in hashes if k[0] != "listing"]
    # each file hashed once: the subject's, and each family's packaged model config
    assert len(digests) == len(_input_files([tiny / "S1"])) + len(configs)
    assert [k for k in hashes if k[0] == "listing"] == [("listing", str(tiny / "S1"))] + [
        ("listing", c) for c in configs]


def _slow_job(job, context):
    import time

    time.sleep(0.05)
    return {"done_at": time.time()}


def _stamp():
    import time

    return time.time()


def test_then_queues_work_behind_the_sweeps_tasks(tmp_path):
    """``then(ex)`` runs once, after the last task is submitted; what it submits runs on
    the same workers after the sweep's tasks started; no call when nothing is to run."""
    from emgdz.experiments.sweep import process_pool

    jobs = [Job("slow", f"S{i}", "m") for i in range(4)]
    calls = []

    def then(ex):
        calls.append(ex.submit(_stamp))

    with process_pool(2) as pool:
        res = run_jobs(_slow_job, jobs, tmp_path / "a", n_jobs=2, then=then)
        assert len(calls) == 1
        assert calls[0].result() >= min(r["done_at"] for r in res)   # queued behind them
        again = run_jobs(_slow_job, jobs, tmp_path / "a", n_jobs=2, then=then)
        assert again == res and len(calls) == 1                      # all done: no call
        run_jobs(_slow_job, jobs, tmp_path / "b", executor=pool, then=then)
        assert len(calls) == 2                                         # executor object
    run_jobs(_slow_job, jobs, tmp_path / "c", n_jobs=1, then=then)     # in-process: none
    assert len(calls) == 2


def test_a_changed_packaged_model_config_changes_the_job_key(tiny, tmp_path, monkeypatch):
    """A job's key covers its family's packaged config: a new default (e.g. a patience)
    runs the job again instead of reusing a result trained with the old one."""
    from emgdz.experiments.sweep import input_key
    from emgdz.models import config

    ctx = {"data": str(tiny)}
    job = Job(g.job_kind("causal"), "S1", "4hnn")
    before = input_key(g.guarantee_job, job, ctx, g.guarantee_inputs, ("data",))
    edited = tmp_path / "4hnn.yaml"
    edited.write_text(config.config_file("4hnn").read_text() + "lr: 0.004\n")
    monkeypatch.setattr(g, "config_file", lambda name: edited)
    after = input_key(g.guarantee_job, job, ctx, g.guarantee_inputs, ("data",))
    assert after != before
