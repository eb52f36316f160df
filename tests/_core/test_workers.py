"""Local worker pools lower each worker's BLAS / OpenMP threads to its share of the cores
(emgdz._core.workers): unlimited, every worker's spinning OpenBLAS threads took CPU from the
other workers.

The pools start from a parent whose thread pools are raised to 4 threads, so that a
worker left at its inherited count (no limit) is told apart from a limited one whatever
the machine's cores or the CI's environment variables."""

from __future__ import annotations

import contextlib

import pytest

from emgdz._core import workers as _workers
from emgdz.experiments.sweep import Job, run_jobs

VARS = _workers.THREAD_VARIABLES


def _threads() -> dict:
    """In a process: the thread count of every BLAS / OpenMP library (one entry per
    library file), and the variables."""
    import os

    import numpy as np
    from threadpoolctl import threadpool_info

    np.ones((64, 64)) @ np.ones((64, 64))            # BLAS loaded and used
    return {"pools": sorted((d["filepath"], d["num_threads"]) for d in threadpool_info()),
            "env": {v: os.environ.get(v) for v in VARS}}


def _counts(res: dict) -> set[int]:
    return {n for _, n in res["pools"]}


def _threads_job(job, context) -> dict:
    return _threads()


@contextlib.contextmanager
def _parent_at(n: int, monkeypatch, env: dict | None = None):
    """This process's thread pools at ``n`` threads (restored afterwards), the thread
    variables unset (or ``env``), for the pools a test forks."""
    from threadpoolctl import threadpool_limits

    for v in VARS:
        monkeypatch.delenv(v, raising=False)
    for k, v in (env or {}).items():
        monkeypatch.setenv(k, v)
    with threadpool_limits(limits=n):
        assert _counts(_threads()) == {n}
        yield


def test_threads_per_worker_shares_the_cores(monkeypatch):
    monkeypatch.setattr(_workers, "cores", lambda: 8)
    assert [_workers.threads_per_worker(n) for n in (1, 2, 3, 8, 16, 0)] == [8, 4, 2, 1, 1, 8]


def _limited(n: int) -> dict:
    """In a worker without initializer: what it inherited, then limit_threads(n)."""
    before = _threads()
    _workers.limit_threads(n)
    return {"before": before, "after": _threads()}


def test_limit_threads_lowers_every_pool_and_sets_the_variables(monkeypatch):
    from concurrent.futures import ProcessPoolExecutor

    with _parent_at(4, monkeypatch), ProcessPoolExecutor(1) as ex:   # not in this process
        got = ex.submit(_limited, 2).result()
    assert _counts(got["before"]) == {4}
    assert len(got["after"]["pools"]) == len(got["before"]["pools"]) >= 1
    assert _counts(got["after"]) == {2}
    assert set(got["after"]["env"].values()) == {"2"}


def test_limit_threads_never_raises_a_limit(monkeypatch):
    """A pool at 1 thread stays at 1 when the share is 3; a lower variable the user set is
    kept, a higher one lowered."""
    from concurrent.futures import ProcessPoolExecutor

    env = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "8"}
    with _parent_at(1, monkeypatch, env), ProcessPoolExecutor(1) as ex:
        got = ex.submit(_limited, 3).result()
    assert _counts(got["after"]) == {1}
    assert got["after"]["env"] == {"OMP_NUM_THREADS": "3", "OPENBLAS_NUM_THREADS": "1",
                                   "MKL_NUM_THREADS": "3"}


def test_a_failing_limit_is_logged_not_raised(monkeypatch, caplog):
    """A raising initializer would break the whole pool (BrokenProcessPool)."""
    import threadpoolctl

    def fail(self, **_):
        raise RuntimeError("no controller")

    monkeypatch.setattr(threadpoolctl.ThreadpoolController, "limit", fail)
    for v in VARS:
        monkeypatch.setenv(v, "64")               # recorded: restored after the test
    with caplog.at_level("WARNING", logger="emgdz"):
        _workers.limit_threads(1)
    assert "could not limit the worker's BLAS/OpenMP threads to 1" in caplog.text
    assert "RuntimeError: no controller" in caplog.text


def test_sweep_pool_workers_run_with_their_share(tmp_path, monkeypatch):
    monkeypatch.setattr(_workers, "cores", lambda: 4)
    jobs = [Job("threads", f"S{i}", "m") for i in range(2)]
    with _parent_at(4, monkeypatch):
        res = run_jobs(_threads_job, jobs, tmp_path, n_jobs=2)
    for r in res:
        assert _counts(r) == {2}                     # 4 cores / 2 workers
        assert set(r["env"].values()) == {"2"}


def _fake_subject(work):
    return work[0], _threads()


def test_cohort_pool_workers_run_with_their_share(monkeypatch):
    from emgdz.sim import cohort

    monkeypatch.setattr(_workers, "cores", lambda: 2)
    # the pool maps cohort._one, looked up when _simulate runs: this stand-in
    monkeypatch.setattr(cohort, "_one", _fake_subject)
    with _parent_at(4, monkeypatch):
        got = cohort._simulate(["S1", "S2"], 1, (), False, None, None, 2, None)
    for r in got.values():
        assert _counts(r) == {1}
        assert set(r["env"].values()) == {"1"}


def test_cgroup_cpus_reads_v2_and_v1_quotas(tmp_path):
    v2, v1, none, bad = (tmp_path / n for n in ("v2", "v1", "none", "bad"))
    v2.mkdir()
    (v2 / "cpu.max").write_text("150000 100000\n")
    assert _workers.cgroup_cpus(v2) == 2                       # 1.5 CPUs, rounded up
    (v2 / "cpu.max").write_text("max 100000\n")
    assert _workers.cgroup_cpus(v2) is None                    # no quota
    (v1 / "cpu").mkdir(parents=True)
    (v1 / "cpu" / "cpu.cfs_quota_us").write_text("400000\n")
    (v1 / "cpu" / "cpu.cfs_period_us").write_text("100000\n")
    assert _workers.cgroup_cpus(v1) == 4
    (v1 / "cpu" / "cpu.cfs_quota_us").write_text("-1\n")       # v1: no quota
    assert _workers.cgroup_cpus(v1) is None
    none.mkdir()
    assert _workers.cgroup_cpus(none) is None
    bad.mkdir()
    (bad / "cpu.max").write_text("garbage\n")
    assert _workers.cgroup_cpus(bad) is None


def test_cores_is_capped_by_the_quota(monkeypatch):
    import os

    monkeypatch.setattr(_workers, "cgroup_cpus", lambda *a: None)
    free = _workers.cores()
    assert free >= 1
    if hasattr(os, "sched_getaffinity") and not hasattr(os, "process_cpu_count"):
        assert free == len(os.sched_getaffinity(0))
    monkeypatch.setattr(_workers, "cgroup_cpus", lambda *a: 1)
    assert _workers.cores() == 1
    monkeypatch.setattr(_workers, "cgroup_cpus", lambda *a: 10_000)
    assert _workers.cores() == free


class _Seen(Exception):
    pass


def test_evaluate_and_cohort_default_to_the_usable_cores(monkeypatch):
    from emgdz.evaluate import EvalConfig
    from emgdz.sim import cohort

    def fake(specs, n, tasks, raw, settings, out, jobs, *a):
        raise _Seen(jobs)

    monkeypatch.setattr(_workers, "cgroup_cpus", lambda *a: 1)     # a 1-CPU container
    assert EvalConfig().jobs == 1
    monkeypatch.setattr(cohort, "_simulate", fake)
    with pytest.raises(_Seen) as seen:
        cohort.simulate_cohort(3, 1)
    assert seen.value.args == (1,)
    monkeypatch.setattr(_workers, "cgroup_cpus", lambda *a: None)
    with pytest.raises(_Seen) as seen:
        cohort.simulate_cohort(3, 1, jobs=0)
    assert seen.value.args == (min(3, _workers.cores()),)
