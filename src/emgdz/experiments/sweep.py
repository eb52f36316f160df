"""Sweeps of independent jobs that resume.

A job is one (kind, subject, model, seed) tuple; it writes its own folder
``<root>/jobs/<key>/`` with ``result.json`` and, last, a ``done`` marker. A rerun loads the
results of completed jobs instead of recomputing them and redoes partial ones (a folder
without its marker). Executors: ``process`` (a local process pool, ``jobs`` workers) or
``dask`` (``dask.distributed`` at ``address``; an optional extra).
"""

from __future__ import annotations

import json
import logging
import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

from emgdz._validation import check_option
from emgdz.runs import atomic_write_text, write_json

log = logging.getLogger("emgdz")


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
             context: dict | None = None, executor: str = "process", n_jobs: int = 1,
             address: str | None = None, progress: bool = False) -> list[dict]:
    """Run ``fn(job, context)`` for every job not already completed under ``root``.

    ``fn`` must be a module-level function (it is pickled to the workers) returning a
    JSON-serialisable dict. Results come back in the order of ``jobs``.
    """
    check_option("executor", executor, ["process", "dask"])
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
             len(jobs), len(results), len(todo), executor)
    bar = None
    if progress and todo:
        from tqdm import tqdm

        bar = tqdm(total=len(jobs), initial=len(results), desc="jobs", unit="job")

    def finished(res: dict) -> None:
        results[Job(**res["job"]).key] = res
        if bar:
            bar.update(1)

    if todo:
        if executor == "dask":
            _run_dask(fn, todo, context, root, address, finished)
        elif n_jobs <= 1:
            for job in todo:
                finished(_run_one(fn, job, context, str(root)))
        else:
            from concurrent.futures import ProcessPoolExecutor, as_completed

            with ProcessPoolExecutor(max_workers=n_jobs) as ex:
                futs = [ex.submit(_run_one, fn, job, context, str(root)) for job in todo]
                for f in as_completed(futs):
                    finished(f.result())
    if bar:
        bar.close()
    return [results[j.key] for j in jobs]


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


__all__ = ["Job", "load_arrays", "load_done", "run_jobs"]
