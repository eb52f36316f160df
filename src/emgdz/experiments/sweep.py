"""Sweeps of independent jobs that resume.

A job is one (kind, subject, model, seed) tuple; it writes its own folder
``<root>/jobs/<key>/`` with ``result.json``, optionally ``arrays.npz``, and, last, a
``done`` marker. Jobs share one context (their config); ``job_context`` adds entries for
single jobs (a study whose jobs differ by more than the tuple: a draw of parameters per
job), which enter only that job's input key. A rerun reuses the result of a job only if
all of these hold (else it logs a warning naming the reason and recomputes the job):

* the marker exists (a folder without it is a partial run);
* ``result.json`` parses and its ``checksum`` (SHA-256 of its canonical JSON without the
  checksum) matches: a tampered result is never trusted;
* its ``input_key`` equals the job's input key now: a SHA-256 over the job, the job
  function's name, the context (the job's config), the emgdz version,
  :data:`emgdz.sim.SIM_VERSION`, and the path, size and SHA-256 of every input file the job
  reads (``inputs(job, context)``; folders are walked, hidden entries skipped). After the
  dataset or the code version changed, old results are recomputed;
* ``arrays.npz``, when the result records one, exists and matches ``arrays_sha256``.

Reading once: with ``shared=Shared(group, load)``, jobs of one group (e.g. the models of a
subject) run together in one task: the worker calls ``load(jobs, context)`` once and each
job as ``fn(job, context, shared=value)``. Keys, folders and results are those of the jobs
run one by one (``tests/experiments/test_sweep_shared.py``), so a sweep resumes across the
two. Groups are split, largest first, until every worker has as many tasks as the others. On
``slurm`` every job stays its own array job (the time limit is per job) and reads alone.

Executors:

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

Every executor writes a job's folder under the same per-job lock, ``<root>/jobs/<key>.lock``
(:func:`emgdz._core.io.exclusive_lock`: pid and host, taken over when its process is gone
on this machine). A rerun that meets a job another process is still writing (the orphan of
a killed dask client or SLURM driver, a second sweep) waits for the lock up to
``lock_wait`` seconds (default :data:`LOCK_WAIT_S`), then uses the result that process
completed if it validates for the job's key, and recomputes it otherwise; after the wait it
refuses the job with one line naming the lock (``lock_wait=0``: refuse at once).
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import io
import json
import logging
import multiprocessing
import shutil
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, wait
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

# the simulator version is read when a key is made (tests and studies may change it)
import emgdz.sim
from emgdz import __version__
from emgdz._core.errors import EMGFileError
from emgdz._core.extras import require
from emgdz._core.io import atomic_write_bytes, atomic_write_text, exclusive_lock, write_json
from emgdz._core.io import jsonable as _jsonable
from emgdz._core.validation import check_option
from emgdz._core.workers import worker_pool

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


@dataclass(frozen=True)
class Shared:
    """What the jobs of one group read once (``run_jobs(..., shared=...)``).

    Attributes
    ----------
    group : callable
        ``group(job) -> str``: the group of a job (e.g. ``job.subject``).
    load : callable
        ``load(jobs, context) -> object``: the data the given jobs of one group need, read
        once in the worker and passed to each as ``fn(job, context, shared=value)``. It must
        return what each job would read by itself (the union of their needs), and it must
        be a module-level function (it is pickled to the workers).
    """

    group: Callable[[Job], str]
    load: Callable[[Sequence[Job], dict], object]


def _job_dir(root: Path, job: Job) -> Path:
    return Path(root) / "jobs" / job.key


#: Seconds a job waits for the lock of a job folder another process is writing.
LOCK_WAIT_S = 600.0


def _job_lock(root: Path, job: Job) -> Path:
    """The job's lock, beside its folder (the folder is removed and rewritten under it)."""
    return Path(root) / "jobs" / f"{job.key}.lock"


def _hold_job_lock(stack: contextlib.ExitStack, root: Path, job: Job,
                   wait_s: float) -> None:
    """Take the job's lock into ``stack``, waiting up to ``wait_s`` seconds for another
    process that holds it; one-line :class:`EMGFileError` after that."""
    lock, folder = _job_lock(root, job), _job_dir(root, job)
    deadline = time.monotonic() + max(0.0, float(wait_s))
    waited = False
    while True:
        try:
            stack.enter_context(exclusive_lock(lock, str(folder)))
            return
        except EMGFileError as exc:
            left = deadline - time.monotonic()
            if left <= 0:
                raise EMGFileError(folder, f"sweep job {job.key} is still being written by "
                                   f"another process after {float(wait_s):g} s of waiting "
                                   f"({exc.reason})") from None
            if not waited:
                log.warning("sweep job %s is being written by another process (lock %s); "
                            "waiting up to %g s", job.key, lock, float(wait_s))
                waited = True
            time.sleep(min(0.2, left))


def _canonical(obj) -> bytes:
    return json.dumps(_jsonable(obj), sort_keys=True, separators=(",", ":"),
                      allow_nan=False).encode()


def _file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _input_files(paths) -> list[Path]:
    out: list[Path] = []
    for p in paths or ():
        p = Path(p)
        if p.is_dir():
            out += sorted(q for q in p.rglob("*") if q.is_file() and not any(
                part.startswith(".") for part in q.relative_to(p).parts))
        elif p.is_file():
            out.append(p)
        else:
            raise FileNotFoundError(f"{p}: input of a sweep job does not exist")
    return out


def input_key(fn: Callable, job: Job, context: dict, inputs: Callable | None = None,
              location_keys: Sequence[str] = (), hashes: dict | None = None) -> str:
    """SHA-256 of everything a job's result depends on (see the module docstring).

    Input files enter by their path relative to the input they were listed under, size and
    SHA-256; ``location_keys`` name context entries that only locate the inputs (a dataset
    folder): they are left out, so a moved but identical dataset keeps its results.
    ``hashes``: a dict that memoises, across the calls of one sweep, each input's listing
    and each file's digest by (path, size, mtime) (the ten jobs of a subject list the same
    folder: listed and hashed once, not ten times).

    Parameters
    ----------
    fn : callable
        The job function (its module and qualified name enter the key).
    job : Job
        The job.
    context : dict
        The job's context (its config), JSON-able.
    inputs : callable, optional
        ``inputs(job, context)``: the files or folders the job reads (``None``: none).
    location_keys : sequence of str
        Context entries left out of the key (default none).
    hashes : dict, optional
        The memo above, updated in place (``None``: nothing memoised).

    Returns
    -------
    str
        64 hex digits.

    Raises
    ------
    FileNotFoundError
        When a listed input does not exist.
    """

    files = []
    for i, top in enumerate(inputs(job, context) if inputs else ()):
        top = Path(top)
        listed = None if hashes is None else hashes.get(("listing", str(top)))
        if listed is None:
            listed = []
            for f in _input_files([top]):
                rel = f.relative_to(top).as_posix() if top.is_dir() else f.name
                st = f.stat()
                memo = (str(f), st.st_size, st.st_mtime_ns)
                digest = None if hashes is None else hashes.get(memo)
                if digest is None:
                    digest = _file_sha256(f)
                    if hashes is not None:
                        hashes[memo] = digest
                listed.append((rel, st.st_size, digest))
            if hashes is not None:
                hashes[("listing", str(top))] = listed
        files += [[i, rel, size, digest] for rel, size, digest in listed]
    ctx = {k: v for k, v in context.items() if k not in set(location_keys)}
    doc = {"job": asdict(job), "fn": f"{fn.__module__}.{fn.__qualname__}",
           "context": ctx, "emgdz": __version__, "sim_version": emgdz.sim.SIM_VERSION,
           "files": files}
    return hashlib.sha256(_canonical(doc)).hexdigest()


def _run_one(fn: Callable, job: Job, context: dict, root: str, key: str = "",
             lock_wait: float = LOCK_WAIT_S, **shared) -> dict:
    """Execute one job in a worker and write its folder (marker last), under the job's
    lock; a result another process completed for ``key`` while we waited for the lock is
    returned as it is. ``shared``, when given, is passed on to ``fn``."""
    with contextlib.ExitStack() as stack:
        _hold_job_lock(stack, Path(root), job, lock_wait)
        folder = _job_dir(Path(root), job)
        if key and folder.exists():
            done, _ = _validated(folder, job, key)
            if done is not None:           # finished by the process we waited for
                log.info("sweep job %s was completed by another process; using its result",
                         job.key)
                return done
        return _write_job(fn, job, context, folder, key, **shared)


def _write_job(fn: Callable, job: Job, context: dict, folder: Path, key: str,
               **shared) -> dict:
    """Run ``fn`` and write the job's folder from scratch (the caller holds its lock)."""
    if folder.exists():
        shutil.rmtree(folder)              # partial, stale or invalid leftovers
    folder.mkdir(parents=True)
    t0 = time.perf_counter()
    result = fn(job, context, **shared)
    arrays = result.pop("arrays", None)
    extra = {}
    if arrays:

        buf = io.BytesIO()
        # the keys are array names; mypy matches a ** dict against allow_pickle: bool too
        np.savez_compressed(buf, **{k: np.asarray(v, dtype=float)  # type: ignore[arg-type]
                                    for k, v in arrays.items()})
        blob = buf.getvalue()
        atomic_write_bytes(folder / "arrays.npz", blob)
        extra["arrays_sha256"] = hashlib.sha256(blob).hexdigest()
    # twice: numpy scalars become Python floats, whose NaN/inf the second pass maps, so the
    # checksummed document is exactly what write_json writes and a reload reads
    result = _jsonable(_jsonable({"job": asdict(job),
                                  "seconds": round(time.perf_counter() - t0, 3),
                                  "input_key": key, **extra, **result}))
    result["checksum"] = hashlib.sha256(_canonical(result)).hexdigest()
    write_json(folder / "result.json", result)
    atomic_write_text(folder / "done", "ok\n")
    return result


def _run_task(fn: Callable, jobs: Sequence[Job], contexts: Mapping[str, dict], root: str,
              keys: Sequence[str], load: Callable | None = None,
              lock_wait: float = LOCK_WAIT_S) -> list[dict]:
    """Execute the jobs of one task in a worker, in order, each with its own context
    (``contexts[job.key]``) and under its lock (waiting up to ``lock_wait`` s); with
    ``load``, the data they share is read once first (:class:`Shared`, with the first
    job's context)."""
    shared = ({} if load is None
              else {"shared": load(list(jobs), contexts[jobs[0].key])})
    try:
        return [_run_one(fn, job, contexts[job.key], root, key, lock_wait, **shared)
                for job, key in zip(jobs, keys, strict=True)]
    finally:
        # a console handler that collapses repeats (emgdz.cli.common.CollapsingHandler)
        # prints its pending count now, before the task's results reach the caller
        for h in log.handlers:
            flush = getattr(h, "flush_repeats", None)
            if callable(flush):
                flush()


def _tasks(todo: Sequence[Job], shared: Shared | None, n_workers: int) -> list[list[Job]]:
    """The jobs to run, as tasks: one per job, or with ``shared`` one per group, the
    largest split in halves until the task count is a multiple of ``n_workers`` (at most
    one per job), larger tasks first (the halves last, to even out the end). A group is
    halved by alternate jobs, so that each half gets its share of every kind (a subject's
    causal and zero-phase jobs, each model): the zero-phase sequence models train for
    more epochs, and a front/back split left one worker idle for 6 s at the end of the
    17-subject experiment 1."""
    if shared is None:
        return [[job] for job in todo]
    groups: dict[str, list[Job]] = {}
    for job in todo:
        groups.setdefault(shared.group(job), []).append(job)
    tasks = list(groups.values())
    n_workers = max(1, int(n_workers))
    target = min(len(todo), -(-len(tasks) // n_workers) * n_workers)
    while len(tasks) < target:
        i = max(range(len(tasks)), key=lambda k: len(tasks[k]))
        t = tasks.pop(i)
        tasks[i:i] = [t[0::2], t[1::2]]
    return sorted(tasks, key=len, reverse=True)


def load_arrays(root: str | Path, job: Job) -> dict:
    """The arrays a job saved (``arrays.npz``; loaded without pickle), checked against the
    ``arrays_sha256`` recorded in its ``result.json``.

    Parameters
    ----------
    root : path-like
        The sweep's root (the job's folder is ``<root>/jobs/<key>/``).
    job : Job
        The job.

    Returns
    -------
    dict
        Array name -> ndarray (float64); ``{}`` when the job saved none.

    Raises
    ------
    ValueError
        When the job's folder is incomplete or its result or arrays do not match their
        checksums.
    """

    folder = _job_dir(Path(root), job)
    p = folder / "arrays.npz"
    if not p.is_file():
        return {}
    res, why = _validated(folder, job, None)
    if res is None:
        raise ValueError(f"{p}: {why}")
    with np.load(p, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _validated(folder: Path, job: Job, key: str | None) -> tuple[dict | None, str]:
    """(result, "") if the job folder holds a complete, untampered result for ``key``
    (any key when None); else (None, reason)."""
    rpath = folder / "result.json"
    if not (folder / "done").is_file() or not rpath.is_file():
        return None, "incomplete (no done marker or no result.json)"
    try:
        res = json.loads(rpath.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        return None, f"{rpath.name} is unreadable ({exc.__class__.__name__})"
    if not isinstance(res, dict) or not isinstance(res.get("checksum"), str):
        return None, f"{rpath.name} has no checksum"
    body = {k: v for k, v in res.items() if k != "checksum"}
    try:
        ok = hashlib.sha256(_canonical(body)).hexdigest() == res["checksum"]
    except (TypeError, ValueError):
        ok = False
    if not ok:
        return None, f"{rpath.name} does not match its checksum (modified or corrupted)"
    if res.get("job") != asdict(job):
        return None, f"{rpath.name} belongs to another job ({res.get('job')})"
    if key is not None and res.get("input_key") != key:
        return None, ("its inputs changed (data files, config, emgdz or simulator "
                      "version)")
    sha = res.get("arrays_sha256")
    if sha is not None:
        apath = folder / "arrays.npz"
        if not apath.is_file():
            return None, "arrays.npz is missing"
        if _file_sha256(apath) != sha:
            return None, "arrays.npz does not match its checksum (truncated or modified)"
    return res, ""


def load_done(root: Path, job: Job, key: str | None = None) -> dict | None:
    """The validated result of a completed job, or None (with a warning when a folder is
    there but its result cannot be trusted).

    Parameters
    ----------
    root : path-like
        The sweep's root (the job's folder is ``<root>/jobs/<key>/``).
    job : Job
        The job.
    key : str, optional
        The job's input key now (:func:`input_key`); a result of another key is not
        trusted. ``None`` (default) accepts any key.

    Returns
    -------
    dict or None
        The job's ``result.json``, or ``None`` when there is no folder or it cannot be
        trusted (no ``done`` marker, a bad checksum, another job or input key, missing or
        modified arrays).
    """
    folder = _job_dir(Path(root), job)
    if not folder.exists():
        return None
    res, why = _validated(folder, job, key)
    if res is None:
        log.warning("sweep job %s: %s; recomputing it", job.key, why)
    return res


def run_jobs(fn: Callable[[Job, dict], dict], jobs: Sequence[Job], root: str | Path, *,
             context: dict | None = None, executor="process", n_jobs: int = 1,
             address: str | None = None, progress: bool = False,
             inputs: Callable[[Job, dict], Sequence] | None = None,
             location_keys: Sequence[str] = (),
             submitit: SubmititOptions | None = None,
             job_context: Mapping[str, dict] | None = None,
             shared: Shared | None = None,
             then: Callable[[object], None] | None = None,
             lock_wait: float = LOCK_WAIT_S) -> list[dict]:
    """Run ``fn(job, context)`` for every job not already completed under ``root``.

    ``fn`` must be a module-level function (it is pickled to the workers) returning a
    JSON-serialisable dict. ``inputs(job, context)`` lists the files or folders the job
    reads; their contents enter the job's input key (module docstring), the context entries
    named in ``location_keys`` do not. Results come back in the order of ``jobs``.

    Parameters
    ----------
    executor : str or executor object
        One of :data:`EXECUTORS`, or any object with ``submit(fn, *args)`` returning a
        future with ``result()`` (used as given, not shut down here).
    n_jobs : int
        Workers of ``process``; jobs running at once for ``slurm`` / ``submitit-local``.
    submitit : SubmititOptions, optional
        Resources for ``slurm`` / ``submitit-local``.
    job_context : mapping of job key to dict, optional
        Entries merged over ``context`` for the job with that :attr:`Job.key` only (in its
        call and in its input key); every key must name one of ``jobs``.
    shared : Shared, optional
        Read the data a group of jobs shares once per group (module docstring); ``fn``
        then takes ``shared=``.
    then : callable, optional
        ``then(executor)`` is called once every task of the sweep has been submitted to a
        futures-style executor (a local process pool, or an executor object): what it
        submits there queues behind the sweep's tasks, so it runs on the workers the
        sweep's last tasks leave idle. It is not called when nothing is to run, or with
        the ``dask``, ``slurm`` or one-job executors.
    lock_wait : float
        Seconds a job waits for the lock of a job folder that another process is still
        writing (module docstring; default :data:`LOCK_WAIT_S`), before it is refused
        with an :class:`~emgdz.data.EMGFileError`.
    """
    _check_executor(executor)
    root = Path(root)
    contexts = _job_contexts(jobs, context or {}, job_context)
    results: dict[str, dict] = {}
    todo = []
    hashes: dict = {}               # each input file hashed once per sweep
    keys = {job.key: input_key(fn, job, contexts[job.key], inputs, location_keys, hashes)
            for job in jobs}
    for job in jobs:
        done = load_done(root, job, keys[job.key])
        if done is not None:
            results[job.key] = done
        else:
            todo.append(job)
    log.info("sweep %s: %d job(s), %d already done, %d to run (%s executor)", root,
             len(jobs), len(results), len(todo),
             executor if isinstance(executor, str) else type(executor).__name__)
    bar = None
    if progress and todo:
        from tqdm import tqdm  # lazy: tqdm (importing this module does not load it)

        bar = tqdm(total=len(jobs), initial=len(results), desc="jobs", unit="job")

    if executor == "slurm":
        shared = None       # one array job per sweep job: SubmititOptions.time_min stays
    workers = (n_jobs if isinstance(executor, str)               # a per-job limit
               else int(getattr(executor, "_max_workers", 1) or 1))
    tasks = _tasks(todo, shared, workers)
    eta = _Eta(root, len(todo), len(tasks), workers) if todo and not bar else None

    def finished(task_results: list[dict]) -> None:
        for res in task_results:
            results[Job(**res["job"]).key] = res
            if bar:
                bar.update(1)
        if eta:
            eta.step(len(task_results))
    load = shared.load if shared is not None else None
    if todo:
        _dispatch(executor, (fn, tasks, contexts, root, finished, keys, load), n_jobs=n_jobs,
                  address=address, submitit=submitit, then=then, lock_wait=float(lock_wait))
    if bar:
        bar.close()
    return [results[j.key] for j in jobs]

class _Eta:
    """Progress of a sweep in the log when no bar is shown (stderr not a terminal): every
    finished task at most each :attr:`EVERY` seconds, and the last, with the time left at
    the rate so far (``sweep ROOT: 3/12 jobs done, 41 s elapsed, about 2 min 3 s left``).

    The time left is given once as many tasks have finished as there are workers: before,
    the rate counts one worker's first task and none of the others' work in progress (the
    17-subject experiment 1 said "about 58 min left" after 21 s, and took 4 min)."""

    EVERY = 10.0

    def __init__(self, root: Path, total: int, n_tasks: int = 0, workers: int = 1) -> None:
        self.root, self.total, self.done = root, total, 0
        self.tasks_done = 0
        self.warmup = min(max(1, int(workers)), max(1, int(n_tasks)))
        self.t0 = self.last = time.perf_counter()

    def step(self, n: int = 1) -> None:
        """Count ``n`` more finished jobs (one task's) and log at most every
        :attr:`EVERY` seconds, and when all are done."""
        self.done += n
        self.tasks_done += 1
        now = time.perf_counter()
        if now - self.last < self.EVERY and self.done < self.total:
            return
        self.last = now
        spent = now - self.t0
        if self.done >= self.total:
            tail = "finished"
        elif self.tasks_done < self.warmup:
            tail = "time left estimated once each worker has finished a task"
        else:
            tail = f"about {_span(spent / self.done * (self.total - self.done))} left"
        log.info("sweep %s: %d/%d jobs done, %s elapsed, %s", self.root.name, self.done,
                 self.total, _span(spent), tail)


def _span(seconds: float) -> str:
    """``41 s`` or ``2 min 03 s``."""
    s = int(round(seconds))
    return f"{s} s" if s < 60 else f"{s // 60} min {s % 60:02d} s"


def check_executor(executor, address: str | None = None) -> None:
    """Refuse, before any output, an executor :func:`run_jobs` would refuse later: a name
    not in :data:`EXECUTORS` (or an object without ``submit``), or ``dask`` without the
    address of a scheduler.

    Parameters
    ----------
    executor : str or object
        The executor's name or a futures-style executor.
    address : str, optional
        The dask scheduler's address.

    Raises
    ------
    ValueError
        One line naming the setting.
    """
    _check_executor(executor)
    if executor == "dask" and not address:
        raise ValueError("--executor dask needs --address tcp://HOST:PORT of a scheduler")


def _check_executor(executor) -> None:
    """Refuse an executor that is neither a name of :data:`EXECUTORS` nor an object with
    ``submit(fn, *args)``."""
    if isinstance(executor, str):
        check_option("executor", executor, list(EXECUTORS))
    elif not callable(getattr(executor, "submit", None)):
        raise TypeError(f"executor must be one of {list(EXECUTORS)} or an object with a "
                        f"submit(fn, *args) method, got {type(executor).__name__}")


def _job_contexts(jobs: Sequence[Job], context: dict,
                  job_context: Mapping[str, dict] | None) -> dict[str, dict]:
    """Each job's context: ``context`` with its own ``job_context`` entries merged over."""
    extra = dict(job_context or {})
    unknown = sorted(set(extra) - {job.key for job in jobs})
    if unknown:
        raise ValueError(f"job_context names job(s) {unknown} that are not in the sweep")
    return {job.key: {**context, **extra.get(job.key, {})} for job in jobs}


#: What :func:`_dispatch` runs: (fn, tasks, contexts, root, finished, keys, load).
_Run = tuple[Callable, list[list[Job]], dict[str, dict], Path, Callable[[list[dict]], None],
             dict[str, str], Callable | None]


def _dispatch(executor, run: _Run, *, n_jobs: int, address: str | None,
              submitit: SubmititOptions | None, then: Callable[[object], None] | None,
              lock_wait: float = LOCK_WAIT_S) -> None:
    """Run the tasks of ``run`` = (fn, tasks, contexts, root, finished, keys, load) on
    ``executor`` (:func:`run_jobs`); every job under its lock (``lock_wait``)."""
    fn, tasks, contexts, root, finished, keys, load = run
    lw = lock_wait
    if not isinstance(executor, str):
        _run_futures(executor, *run, window=None, then=then, lock_wait=lw)
    elif executor == "dask":
        _run_dask(*run, address, lock_wait=lw)
    elif executor in ("slurm", "submitit-local"):
        opts = submitit or SubmititOptions()
        ex = submitit_executor(executor, root, opts, n_jobs=n_jobs)
        if executor == "slurm":     # one job array, n_jobs running at once
            _run_futures(ex, *run, window=None, batch=True, lock_wait=lw)
        else:   # the local backend starts every submitted job at once: n_jobs in flight
            _run_futures(ex, *run, window=max(1, n_jobs), then=then, lock_wait=lw)
    elif n_jobs <= 1:
        for task in tasks:
            finished(_run_task(fn, task, _of(contexts, task), str(root),
                               [keys[j.key] for j in task], load, lock_wait))
    else:
        with process_pool(n_jobs, _own=True) as ex:     # the run's, or one of its own
            _run_futures(ex, *run, window=None, then=then, lock_wait=lw)



#: Modules a local process pool's workers use, imported once in the parent before the pool
#: forks (or preloaded by the fork server) instead of once per worker and pool. Measured
#: here: ``torch`` 1.1 s, the emgdz training and evaluation modules 0.9 s, the figure
#: modules and pyplot 0.24 s (figures are drawn in the workers:
#: :meth:`emgdz.runs.RunDir.figures`). ``torch._dynamo`` (1.3 s) is not among them: stage 1
#: does not use ``torch.optim``, whose first optimiser imports it
#: (:mod:`emgdz.models.adam`).
PRELOAD = ("torch", "emgdz.data", "emgdz.models.train", "emgdz.bound.diagnostics",
           "emgdz.experiments.offline", "matplotlib.pyplot", "emgdz.plots.paper",
           "emgdz.plots.guarantee_online")

#: the pool of the innermost process_pool(): {"n", "ex", "shared"}
_OPEN_POOL: dict = {}


@contextlib.contextmanager
def process_pool(n_jobs: int, _own: bool = False):
    """A local process pool of ``n_jobs`` workers whose workers start with :data:`PRELOAD`
    imported and their BLAS / OpenMP threads lowered to their share of the cores
    (:func:`emgdz._core.workers.limit_threads`: unlimited, each worker's idle OpenBLAS threads
    spin and take CPU from the others; ``scripts/bench_pool_threads.py``).

    Inside an open ``process_pool(n)``, ``run_jobs(executor="process", n_jobs=n)`` and a
    nested ``process_pool(n)`` reuse it, so the sweeps of one ``emgdz evaluate`` run share
    one pool (workers forked once). Workers hold no state between jobs that a job reads:
    every job seeds itself and reads its inputs.

    Parameters
    ----------
    n_jobs : int
        Worker processes.
    _own : bool
        A sweep's own pool (:func:`run_jobs` outside an open one): not a shared pool for
        :func:`after_submitted` and :class:`Background`.

    Yields
    ------
    concurrent.futures.Executor
        The pool (shut down on exit unless it was an outer one reused).
    """
    n_jobs = int(n_jobs)
    if _OPEN_POOL.get("n") == n_jobs:
        yield _OPEN_POOL["ex"]
        return

    ctx = multiprocessing.get_context()
    if ctx.get_start_method() == "fork":
        t0 = time.perf_counter()
        for name in PRELOAD:
            importlib.import_module(name)
        log.debug("preloaded %s for the workers in %.2f s", ", ".join(PRELOAD),
                  time.perf_counter() - t0)
    elif ctx.get_start_method() == "forkserver":
        ctx.set_forkserver_preload(list(PRELOAD))
    outer = dict(_OPEN_POOL)
    with worker_pool(n_jobs, mp_context=ctx) as ex:
        _OPEN_POOL.update(n=n_jobs, ex=ex, shared=not _own)
        try:
            yield ex
        except BaseException:
            # the run failed (or was interrupted): the tasks still queued, such as another
            # experiment's queued behind this one (Background), would only delay the error;
            # they are cancelled, and the ones running finish (their job folders complete)
            ex.shutdown(wait=True, cancel_futures=True)
            raise
        finally:
            _OPEN_POOL.clear()
            _OPEN_POOL.update(outer)


#: Callbacks of :func:`after_submitted` waiting for the next sweep on the shared pool.
_AFTER_SUBMIT: list[Callable] = []
_AFTER_LOCK = threading.Lock()


@contextlib.contextmanager
def after_submitted(callback: Callable[[object], None]):
    """Within the block, call ``callback(pool)`` once, when the next sweep on the open
    :func:`process_pool` (the run's shared pool) has queued all its tasks.

    What the callback submits waits behind that sweep's tasks (the pool runs them in
    order) and so fills the workers its last tasks leave idle; :class:`Background` starts
    an independent sweep this way. Not called for other executors, or when no sweep on the
    pool runs in the block; removed on leaving the block.

    Parameters
    ----------
    callback : callable
        Called with the pool, in the thread that submitted the sweep.
    """
    with _AFTER_LOCK:
        _AFTER_SUBMIT.append(callback)
    try:
        yield
    finally:
        with _AFTER_LOCK:
            if callback in _AFTER_SUBMIT:
                _AFTER_SUBMIT.remove(callback)


def _submitted(ex) -> None:
    """A sweep has queued its last task on ``ex``: run (once) the :func:`after_submitted`
    callbacks when ``ex`` is the shared pool."""
    if ex is not _OPEN_POOL.get("ex") or not _OPEN_POOL.get("shared"):
        return
    with _AFTER_LOCK:
        todo = list(_AFTER_SUBMIT)
        _AFTER_SUBMIT.clear()
    for cb in todo:
        cb(ex)


class Background:
    """``fn(*args, **kwargs)`` (a sweep: it submits its jobs and waits) run beside the
    caller's own sweep on the run's shared process pool, in a daemon thread.

    Two experiments whose jobs are independent (``emgdz evaluate``'s experiments 1 and 2;
    the threshold study and its closed loop) would otherwise run one after the other, and
    the workers idle while the first one's last tasks finish and while its tables and
    figures are made in the parent. :meth:`start` (for :func:`after_submitted`) starts the
    thread when a shared pool is open; :meth:`result` waits for it, or runs ``fn`` here
    when it was never started (no shared pool, another executor, or nothing queued
    before). The jobs are the same either way, so are their keys, folders and results;
    only the order the pool runs them in changes.

    Parameters
    ----------
    fn : callable
        The sweep.
    *args, **kwargs
        Its arguments.
    """

    def __init__(self, fn: Callable, /, *args, **kwargs) -> None:
        self._call = (fn, args, kwargs)
        self._future: Future | None = None
        self._lock = threading.Lock()

    def start(self, _pool=None) -> None:
        """Start the sweep in its thread (once; only while a shared pool is open).

        Parameters
        ----------
        _pool : Executor, optional
            Ignored (what :func:`after_submitted` passes).
        """
        with self._lock:
            if self._future is not None or not _OPEN_POOL.get("shared"):
                return
            self._future = fut = Future[object]()
        fn, args, kwargs = self._call

        def run() -> None:
            try:
                fut.set_result(fn(*args, **kwargs))
            except BaseException as exc:  # noqa: BLE001 - re-raised by result()
                fut.set_exception(exc)

        threading.Thread(target=run, name=f"emgdz-{getattr(fn, '__name__', 'sweep')}",
                         daemon=True).start()

    @property
    def started(self) -> bool:
        """Whether the sweep runs (or ran) in its thread."""
        return self._future is not None

    def result(self):
        """The sweep's return value (its exception re-raised here); runs it in this thread
        when it was not started.

        Returns
        -------
        object
            What ``fn`` returned.
        """
        with self._lock:
            fut = self._future
        if fut is None:
            fn, args, kwargs = self._call
            return fn(*args, **kwargs)
        return fut.result()


def submitit_executor(kind: str, root: str | Path, opts: SubmititOptions, *,
                      n_jobs: int = 1):
    """A ``submitit.AutoExecutor`` for ``slurm`` or ``submitit-local`` (same parameters;
    only the backend differs).

    Parameters
    ----------
    kind : str
        ``"slurm"`` or ``"submitit-local"``.
    root : path-like
        The sweep's root; submitit's folder is ``<root>/submitit`` unless ``opts.folder``.
    opts : SubmititOptions
        Each job's resources (partition and memory on SLURM only).
    n_jobs : int
        Array jobs running at once on SLURM (default 1).

    Returns
    -------
    submitit.AutoExecutor

    Raises
    ------
    ValueError
        On another ``kind``, or when submitit cannot make the executor (e.g. no SLURM on
        this machine).
    emgdz._core.extras.MissingExtraError
        Without submitit (the ``slurm`` extra).
    """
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


def _of(contexts: Mapping[str, dict], task) -> dict:
    """The contexts of a task's jobs (job key -> context)."""
    return {j.key: contexts[j.key] for j in task}


def _submit(ex, fn, task, contexts, root, keys, load, **kw):
    return ex.submit(_run_task, fn, task, _of(contexts, task), str(root),
                     [keys[j.key] for j in task], load, **kw)


def _run_futures(ex, fn, tasks, contexts, root, finished, keys, load, window: int | None,
                 batch: bool = False, then: Callable | None = None,
                 lock_wait: float = LOCK_WAIT_S) -> None:
    """Submit ``_run_task`` per task to a futures-style executor, at most ``window`` in
    flight (None: all at once; ``batch``: all in one submitit job array), and collect each
    task's results as it completes; ``then(ex)`` once the last task is submitted."""

    queue = list(tasks)
    running: list = []
    if batch:
        with ex.batch():
            running = [_submit(ex, fn, task, contexts, root, keys, load,
                               lock_wait=lock_wait) for task in queue]
        queue = []
    while queue or running:
        while queue and (window is None or len(running) < window):
            running.append(_submit(ex, fn, queue.pop(0), contexts, root, keys, load,
                                   lock_wait=lock_wait))
            if not queue:
                if then is not None:
                    then(ex)
                _submitted(ex)
        if all(isinstance(f, Future) for f in running):
            # with a timeout: a task cancelled by the pool's shutdown (process_pool, when
            # the run fails) never wakes wait(); seen here, its result() raises
            done_set, _ = wait(running, timeout=1.0, return_when=FIRST_COMPLETED)
            done = list(done_set) or [f for f in running if f.cancelled()]
            if not done:
                continue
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


def _run_dask(fn, tasks, contexts, root, finished, keys, load, address,
              lock_wait: float = LOCK_WAIT_S) -> None:
    try:
        from dask.distributed import Client, as_completed  # lazy: optional dependency
    except ImportError as exc:  # pragma: no cover - depends on the optional extra
        raise ImportError("the dask executor needs the 'dask' extra: pip install "
                          "'emgdz[dask]'") from exc
    if not address:
        raise ValueError("--executor dask needs --address tcp://HOST:PORT of a scheduler")
    with Client(address) as client:
        futs = [_submit(client, fn, task, contexts, root, keys, load, pure=False,
                        lock_wait=lock_wait) for task in tasks]
        for f in as_completed(futs):
            finished(f.result())


__all__ = ["EXECUTORS", "LOCK_WAIT_S", "PRELOAD", "Background", "Job", "Shared",
           "SubmititOptions", "after_submitted", "check_executor", "input_key", "load_arrays",
           "load_done", "process_pool", "run_jobs", "submitit_executor"]
