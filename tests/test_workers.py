"""Local worker pools limit each worker's BLAS / OpenMP threads to its share of the cores
(emgdz._workers): unlimited, every worker's spinning OpenBLAS threads took CPU from the
other workers."""

from __future__ import annotations

import numpy as np

from emgdz import _workers
from emgdz.experiments.sweep import Job, run_jobs


def _threads() -> dict:
    """In a worker: the thread count of every BLAS / OpenMP pool, and the variables."""
    import os

    import numpy as np
    from threadpoolctl import threadpool_info

    np.ones((64, 64)) @ np.ones((64, 64))            # BLAS loaded and used
    return {"pools": sorted({d["user_api"]: d["num_threads"]
                             for d in threadpool_info()}.items()),
            "env": {v: os.environ.get(v) for v in _workers.THREAD_VARIABLES}}


def _threads_job(job, context) -> dict:
    return _threads()


def test_threads_per_worker_shares_the_cores(monkeypatch):
    monkeypatch.setattr(_workers, "cores", lambda: 8)
    assert [_workers.threads_per_worker(n) for n in (1, 2, 3, 8, 16, 0)] == [8, 4, 2, 1, 1, 8]


def _limited(n: int) -> dict:
    """In a fresh worker (no initializer): limit_threads(n), then what it left."""
    _workers.limit_threads(n)
    return _threads()


def test_limit_threads_limits_loaded_pools_and_sets_the_variables():
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(1) as ex:            # not in this process: it lasts
        before, after = ex.submit(_threads).result(), ex.submit(_limited, 1).result()
    assert len(before["pools"]) == len(after["pools"]) >= 1      # BLAS at least
    assert {n for _, n in after["pools"]} == {1}
    assert set(after["env"].values()) == {"1"}


def test_sweep_pool_workers_run_with_their_share(tmp_path, monkeypatch):
    monkeypatch.setattr(_workers, "cores", lambda: 6)
    jobs = [Job("threads", f"S{i}", "m") for i in range(2)]
    res = run_jobs(_threads_job, jobs, tmp_path, n_jobs=2)
    for r in res:
        assert {n for _, n in r["pools"]} == {3}       # 6 cores / 2 workers
        assert set(r["env"].values()) == {"3"}


def _fake_subject(work):
    return work[0], _threads()


def test_cohort_pool_workers_run_with_their_share(monkeypatch):
    from emgdz.sim import cohort

    monkeypatch.setattr(_workers, "cores", lambda: 2)
    monkeypatch.setattr(cohort, "_one", _fake_subject)       # forked: the workers see it
    got = cohort._simulate(["S1", "S2"], 1, (), False, None, None, 2, None)
    for r in got.values():
        assert {n for _, n in r["pools"]} == {1}
        assert set(r["env"].values()) == {"1"}


def test_the_limit_does_not_change_a_blas_result():
    """A worker's BLAS result with one thread equals the parent's (with its default
    threads) on a product large enough for OpenBLAS to split."""
    from concurrent.futures import ProcessPoolExecutor

    rng = np.random.default_rng(0)
    a, b = rng.standard_normal((400, 300)), rng.standard_normal((300, 200))
    with ProcessPoolExecutor(1, initializer=_workers.limit_threads, initargs=(1,)) as ex:
        got = ex.submit(np.matmul, a, b).result()
    assert np.array_equal(got, a @ b)
