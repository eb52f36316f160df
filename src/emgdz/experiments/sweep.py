"""Sweeps of independent jobs that resume.

A job is one (kind, subject, model, seed) tuple; it writes its own folder
``<root>/jobs/<key>/`` with ``result.json`` and, last, a ``done`` marker. A rerun loads the
results of completed jobs instead of recomputing them and redoes partial ones (a folder
without its marker). Executors:

* ``process``: a local process pool, ``n_jobs`` workers;
* ``dask``: ``dask.distributed`` at ``address`` (the ``dask`` extra);
* ``slurm``: submitit on a SLURM cluster (the ``slurm`` extra), one job array with
  ``SubmititOptions`` (partition, time, memory, CPUs; ``n_jobs`` running at once);
* ``submitit-local``: the same submitit path with its local backend (subprocesses on this
  machine), for tests and for a workstation;
* any object with a ``concurrent.futures``-style ``submit(fn, *args)`` whose futures
  have ``result()`` (``ThreadPoolExecutor``, ``ProcessPoolExecutor``, a submitit
  executor, a ``dask`` client...).

Whatever runs a job, it writes the same folder; resume reads only those folders, so a sweep
started with one executor resumes with any other.
"""

from __future__ import annotations

import json
import logging
import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

from emgdz._extras import require
from emgdz._validation import check_option
from emgdz.runs import atomic_write_text, write_json

log = logging.getLogger("emgdz")


EXECUTORS = ("process", "dask", "slurm", "submitit-local")


@dataclass(frozen=True)
class SubmititOptions:
    """Resources of each submitit job (``--executor slurm`` / ``submitit-local``).

    Attributes
    ----------
    partition : str, optional
        SLURM partition (``slurm_partition``); ignored by the local backend.
    time_min : int
        Wall-clock limit per job (minutes).
    mem_gb : float
        Memory per job (GB); ignored by the local backend.
    cpus_per_task : int
        CPUs per job.
    folder : str, optional
        Where submitit keeps its scripts, pickles and logs (default ``<root>/submitit``).
    """

    partition: str | None = None
    time_min: int = 60
    mem_gb: float = 4.0
    cpus_per_task: int = 1
    folder: str | None = None

    def __post_init__(self):
        if int(self.time_min) != self.time_min or self.time_min < 1:
            raise ValueError(f"time_min ({self.time_min}) must be a positive integer "
                             "(minutes)")
        if not float(self.mem_gb) > 0:
            raise ValueError(f"mem_gb ({self.mem_gb}) must be positive")
        if int(self.cpus_per_task) != self.cpus_per_task or self.cpus_per_task < 1:
            raise ValueError(f"cpus_per_task ({self.cpus_per_task}) must be a positive "
                             "integer")


@dataclass(frozen=True)
class Job:
    kind: str
    subject: str
    model: str
    seed: int = 0

    @property
    def key(self) -> str:
        return f"{self.kind}-{self.subject}-{self.model}-s{self.seed}"


def _job_dir(root: Path, job: Job) -> Path:
    return Path(root) / "jobs" / job.key


def _run_one(fn: Callable, job: Job, context: dict, root: str) -> dict:
    """Execute one job in a worker and write its folder (marker last)."""
    folder = _job_dir(Path(root), job)
    if folder.exists():
        shutil.rmtree(folder)              # partial leftovers of an interrupted run
    folder.mkdir(parents=True)
    t0 = time.perf_counter()
    result = fn(job, context)
    arrays = result.pop("arrays", None)
    if arrays:
        import io

        import numpy as np

        from emgdz.runs import atomic_write_bytes

        buf = io.BytesIO()
        np.savez_compressed(buf, **{k: np.asarray(v, dtype=float) for k, v in arrays.items()})
        atomic_write_bytes(folder / "arrays.npz", buf.getvalue())
    result = {"job": asdict(job), "seconds": round(time.perf_counter() - t0, 3), **result}
    write_json(folder / "result.json", result)
    atomic_write_text(folder / "done", "ok\n")
    return result


def load_arrays(root: str | Path, job: Job) -> dict:
    """The arrays a job saved (``arrays.npz``; loaded without pickle)."""
    import numpy as np

    p = _job_dir(Path(root), job) / "arrays.npz"
    if not p.is_file():
        return {}
    with np.load(p, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def load_done(root: Path, job: Job) -> dict | None:
    folder = _job_dir(root, job)
    if (folder / "done").is_file() and (folder / "result.json").is_file():
        return json.loads((folder / "result.json").read_text())
    return None


def run_jobs(fn: Callable[[Job, dict], dict], jobs: Sequence[Job], root: str | Path, *,
             context: dict | None = None, executor="process", n_jobs: int = 1,
             address: str | None = None, progress: bool = False,
             submitit: SubmititOptions | None = None) -> list[dict]:
    """Run ``fn(job, context)`` for every job not already completed under ``root``.

    ``fn`` must be a module-level function (it is pickled to the workers) returning a
    JSON-serialisable dict. Results come back in the order of ``jobs``.

    Parameters
    ----------
    executor : str or executor object
        One of :data:`EXECUTORS`, or any object with ``submit(fn, *args)`` returning a
        future with ``result()`` (used as given, not shut down here).
    n_jobs : int
        Workers of ``process``; jobs running at once for ``slurm`` / ``submitit-local``.
    submitit : SubmititOptions, optional
        Resources for ``slurm`` / ``submitit-local``.
    """
    if isinstance(executor, str):
        check_option("executor", executor, list(EXECUTORS))
    elif not callable(getattr(executor, "submit", None)):
        raise TypeError(f"executor must be one of {list(EXECUTORS)} or an object with a "
                        f"submit(fn, *args) method, got {type(executor).__name__}")
    root = Path(root)
    context = context or {}
    results: dict[str, dict] = {}
    todo = []
    for job in jobs:
        done = load_done(root, job)
        if done is not None:
            results[job.key] = done
        else:
            todo.append(job)
    log.info("sweep %s: %d job(s), %d already done, %d to run (%s executor)", root,
             len(jobs), len(results), len(todo),
             executor if isinstance(executor, str) else type(executor).__name__)
    bar = None
    if progress and todo:
        from tqdm import tqdm

        bar = tqdm(total=len(jobs), initial=len(results), desc="jobs", unit="job")

    def finished(res: dict) -> None:
        results[Job(**res["job"]).key] = res
        if bar:
            bar.update(1)

    if todo:
        if not isinstance(executor, str):
            _run_futures(executor, fn, todo, context, root, finished, window=None)
        elif executor == "dask":
            _run_dask(fn, todo, context, root, address, finished)
        elif executor in ("slurm", "submitit-local"):
            opts = submitit or SubmititOptions()
            ex = submitit_executor(executor, root, opts, n_jobs=n_jobs)
            if executor == "slurm":     # one job array, n_jobs running at once
                _run_futures(ex, fn, todo, context, root, finished, window=None,
                             batch=True)
            else:   # the local backend starts every submitted job at once: n_jobs in flight
                _run_futures(ex, fn, todo, context, root, finished, window=max(1, n_jobs))
        elif n_jobs <= 1:
            for job in todo:
                finished(_run_one(fn, job, context, str(root)))
        else:
            from concurrent.futures import ProcessPoolExecutor

            with ProcessPoolExecutor(max_workers=n_jobs) as ex:
                _run_futures(ex, fn, todo, context, root, finished, window=None)
    if bar:
        bar.close()
    return [results[j.key] for j in jobs]


def submitit_executor(kind: str, root: str | Path, opts: SubmititOptions, *,
                      n_jobs: int = 1):
    """A ``submitit.AutoExecutor`` for ``slurm`` or ``submitit-local`` (same parameters;
    only the backend differs)."""
    check_option("executor", kind, ["slurm", "submitit-local"])
    submitit = require("submitit", "slurm")
    folder = Path(opts.folder) if opts.folder else Path(root) / "submitit"
    cluster = "slurm" if kind == "slurm" else "local"
    try:
        ex = submitit.AutoExecutor(folder=folder / "%j", cluster=cluster)
    except RuntimeError as exc:        # e.g. no srun/sbatch: not on a SLURM cluster
        raise ValueError(f"--executor {kind}: {exc}") from exc
    params = {"timeout_min": int(opts.time_min), "cpus_per_task": int(opts.cpus_per_task),
              "name": "emgdz-sweep"}
    if kind == "slurm":
        params.update(mem_gb=float(opts.mem_gb), slurm_array_parallelism=max(1, n_jobs))
        if opts.partition:
            params["slurm_partition"] = opts.partition
    ex.update_parameters(**params)
    log.info("submitit %s executor: %s (folder %s)", cluster, params, folder)
    return ex


def _run_futures(ex, fn, todo, context, root, finished, window: int | None,
                 batch: bool = False) -> None:
    """Submit ``_run_one`` per job to a futures-style executor, at most ``window`` in
    flight (None: all at once; ``batch``: all in one submitit job array), and collect each
    result as it completes."""
    from concurrent.futures import FIRST_COMPLETED, Future, wait

    queue = list(todo)
    running: list = []
    if batch:
        with ex.batch():
            running = [ex.submit(_run_one, fn, job, context, str(root)) for job in queue]
        queue = []
    while queue or running:
        while queue and (window is None or len(running) < window):
            running.append(ex.submit(_run_one, fn, queue.pop(0), context, str(root)))
        if all(isinstance(f, Future) for f in running):
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            done = list(done)
        elif all(callable(getattr(f, "done", None)) for f in running):
            done = [f for f in running if f.done()]
            if not done:
                time.sleep(0.2)
                continue
        else:                              # futures without done(): wait in order
            done = [running[0]]
        for f in done:
            running.remove(f)
            finished(f.result())


def _run_dask(fn, todo, context, root, address, finished) -> None:
    try:
        from dask.distributed import Client, as_completed
    except ImportError as exc:  # pragma: no cover - depends on the optional extra
        raise ImportError("the dask executor needs the 'dask' extra: pip install "
                          "'emgdz[dask]'") from exc
    if not address:
        raise ValueError("--executor dask needs --address tcp://HOST:PORT of a scheduler")
    with Client(address) as client:
        futs = [client.submit(_run_one, fn, job, context, str(root), pure=False)
                for job in todo]
        for f in as_completed(futs):
            finished(f.result())


__all__ = ["EXECUTORS", "Job", "SubmititOptions", "load_arrays", "load_done", "run_jobs",
           "submitit_executor"]
