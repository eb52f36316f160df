"""Thread limits for the processes of a local worker pool.

numpy's and scipy's OpenBLAS start one thread per core in every process, and after each
call its threads spin, waiting for the next one, for a while. In a pool of one worker per
core, each worker's BLAS threads then take CPU from the other workers: measured on this
project's 2-core machine, two experiment-1 job sequences (one subject's five models each)
ran 1.20-1.23x slower side by side than alone, and two experiment-2 jobs 1.40x slower;
with OpenBLAS limited to one thread per worker both ran as fast side by side as alone
(``scripts/bench_pool_threads.py`` times both pools in one run).
(torch's own thread pool is set per job by ``torch.set_num_threads``.)

:func:`limit_threads` is the pools' ``initializer``: it limits the libraries already
loaded (by fork, from the parent) through ``threadpoolctl``, the ecosystem's tool for
this, and sets the variables those runtimes read when they load, for the ones a worker
loads later. :func:`threads_per_worker` shares the process's cores among the workers.
"""

from __future__ import annotations

import os

#: Variables the BLAS and OpenMP runtimes read when they load.
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def cores() -> int:
    """The cores this process may run on (its affinity mask, else the machine's count)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:          # pragma: no cover - not Linux
        return os.cpu_count() or 1


def threads_per_worker(n_workers: int) -> int:
    """The native threads each of ``n_workers`` processes may use: the cores shared
    evenly, at least one."""
    return max(1, cores() // max(1, int(n_workers)))


def limit_threads(n_threads: int) -> None:
    """Limit this process's BLAS and OpenMP thread pools to ``n_threads`` (for good: a
    pool worker's initializer)."""
    from threadpoolctl import threadpool_limits

    n = max(1, int(n_threads))
    for name in THREAD_VARIABLES:
        os.environ[name] = str(n)
    threadpool_limits(limits=n)


__all__ = ["THREAD_VARIABLES", "cores", "limit_threads", "threads_per_worker"]
