"""Thread limits for the processes of a local worker pool.

numpy's and scipy's OpenBLAS start one thread per core in every process, and after each
call those threads spin for a while, waiting for the next one. In a pool of one worker per
core, each worker's idle BLAS threads then take CPU from the other workers. On this
project's 2-core machine, ``scripts/bench_pool_threads.py`` (the same 2-worker sweeps with
and without the limit, in one run) measured experiment-1 tasks 1.07x and experiment-2
closed-loop jobs 1.24x faster with one BLAS thread per worker, with equal results.

:func:`limit_threads` is the initializer of the local pools (:func:`worker_pool`, which
``sweep.process_pool`` and ``simulate_cohort`` use). It only ever lowers a limit: the
libraries already loaded (by fork, from the parent) through ``threadpoolctl``, the
ecosystem's tool for this, and the variables the runtimes read when they load, for the
ones a worker loads later (a lower value the user set is kept). The OpenMP runtime it
limits is torch's; jobs that set ``torch.set_num_threads`` themselves (every model job:
``--threads``) override it.
:func:`threads_per_worker` shares the process's cores among the workers; :func:`cores`
(also the default worker count of ``EvalConfig`` and ``simulate_cohort``) counts the cores
of the affinity mask (a SLURM or ``taskset`` CPU set), capped by a container's CPU quota.
"""

from __future__ import annotations

import logging
import math
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

log = logging.getLogger("emgdz")

#: Variables the BLAS and OpenMP runtimes read when they load.
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def cgroup_cpus(root: str | Path = "/sys/fs/cgroup") -> int | None:
    """The CPUs the CPU quota of the cgroup root as this process sees it allows, rounded
    up (1.5 CPUs: 2): cgroup v2 ``cpu.max`` or v1 ``cpu/cpu.cfs_quota_us`` and
    ``cpu.cfs_period_us`` under ``root``; None without a quota or a readable one. That is a
    container's quota (``docker --cpus``, Kubernetes limits) when it has its own cgroup
    namespace, the default; quotas of nested groups (systemd slices, a host's cgroup
    namespace) are not read, so the count is never too low, only sometimes too high."""
    root = Path(root)
    try:
        quota, period = (root / "cpu.max").read_text().split()[:2]
    except (OSError, ValueError):
        try:
            quota = (root / "cpu" / "cpu.cfs_quota_us").read_text().strip()
            period = (root / "cpu" / "cpu.cfs_period_us").read_text().strip()
        except (OSError, ValueError):     # unreadable, or not text
            return None
    try:
        q, p = int(quota), int(period)
    except ValueError:                  # "max": no quota
        return None
    return max(1, math.ceil(q / p)) if q > 0 and p > 0 else None


def cores() -> int:
    """The cores this process may use: its affinity mask (``os.process_cpu_count`` on
    Python >= 3.13; else the machine's count), at most what a container's CPU quota
    allows (:func:`cgroup_cpus`)."""
    count = getattr(os, "process_cpu_count", None)
    if count is not None:           # pragma: no cover - Python >= 3.13
        n = count() or 1
    else:
        try:
            n = len(os.sched_getaffinity(0))
        except AttributeError:      # pragma: no cover - not Linux
            n = os.cpu_count() or 1
    quota = cgroup_cpus()
    return max(1, min(n, quota) if quota else n)


def threads_per_worker(n_workers: int) -> int:
    """The native threads each of ``n_workers`` processes may use: the cores divided
    among them (rounded down), at least one."""
    return max(1, cores() // max(1, int(n_workers)))


def _positive(value) -> int | None:
    try:
        n = int(value)
    except (TypeError, ValueError):
        return None
    return n if n > 0 else None


def limit_threads(n_threads: int) -> None:
    """Lower this process's BLAS and OpenMP thread pools, and the variables their runtimes
    read, to at most ``n_threads`` (for good: a pool worker's initializer). Best effort: a
    failure is logged, not raised (a raising initializer would break the whole pool)."""
    n = max(1, int(n_threads))
    try:
        for name in THREAD_VARIABLES:
            user = _positive(os.environ.get(name))
            os.environ[name] = str(n if user is None else min(n, user))
        from threadpoolctl import ThreadpoolController  # lazy: optional dependency

        ctl = ThreadpoolController()
        ctl.limit(limits={lib["filepath"]: min(int(lib["num_threads"]), n)
                          for lib in ctl.info()})
    except Exception as exc:  # noqa: BLE001 - a speed setting: never fail the pool
        log.warning("could not limit the worker's BLAS/OpenMP threads to %d (%s: %s)", n,
                    type(exc).__name__, exc)


def worker_pool(n_workers: int, **kwargs):
    """A ``concurrent.futures.ProcessPoolExecutor`` of ``n_workers`` whose workers start
    with :func:`limit_threads` at their share (:func:`threads_per_worker`); ``kwargs``
    (e.g. ``mp_context``) go to the executor."""

    return ProcessPoolExecutor(max_workers=n_workers, initializer=limit_threads,
                               initargs=(threads_per_worker(n_workers),), **kwargs)


__all__ = ["THREAD_VARIABLES", "cgroup_cpus", "cores", "limit_threads", "threads_per_worker",
           "worker_pool"]
