"""Synthetic cohorts written in the public dataset layout.

``simulate_cohort(n_subjects, n_trials, seed)`` draws subjects with
:func:`emgdz.sim.subject.sample_subject` from one ``numpy.random.SeedSequence(seed)``
(one child per subject, so results do not depend on the number of worker processes) and
simulates them in parallel processes, writing the layout that
:func:`emgdz.data.load_quesada` reads unchanged.

Writing is all or nothing: the subjects go to a temporary sibling of ``out``
(``.<name>.tmp-<pid>-<hex>``) that is renamed into place once complete, under a lock file
(``.<name>.lock``) that refuses a second concurrent writer; an ``out`` that is not empty
is refused unless ``overwrite``, so stale trials or another seed's subjects never mix in.
"""

from __future__ import annotations

import logging
import math
import os
import re
import secrets
import shutil
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from emgdz._core.io import check_output, exclusive_lock, fsync_dir, remove_stale
from emgdz._core.workers import cores, worker_pool
from emgdz.data.quesada import write_quesada
from emgdz.data.schema import Dataset, Subject
from emgdz.sim.subject import SimSettings, SubjectSpec, sample_subject, simulate_subject
from emgdz.sim.tasks import TASKS

log = logging.getLogger("emgdz")


def cohort_specs(n_subjects: int, seed: int = 0) -> list[SubjectSpec]:
    """The subject specs of a cohort (deterministic in ``seed``).

    Parameters
    ----------
    n_subjects : int
        Number of subjects (>= 1), named ``S1``, ``S2``, ...
    seed : int
        Seed of the ``numpy.random.SeedSequence`` with one child per subject.

    Returns
    -------
    list of SubjectSpec

    Raises
    ------
    ValueError
        If ``n_subjects`` is not a positive integer.
    """
    if int(n_subjects) != n_subjects or n_subjects < 1:
        raise ValueError(f"n_subjects ({n_subjects}) must be a positive integer")
    children = np.random.SeedSequence(int(seed)).spawn(int(n_subjects))
    return [sample_subject(f"S{i + 1}", np.random.default_rng(c))
            for i, c in enumerate(children)]


def _one(args) -> tuple[str, Subject | None]:
    spec, n_trials, tasks, raw, settings, out, able = args
    subj = simulate_subject(spec, n_trials=n_trials, tasks=tasks, raw=raw, settings=settings,
                            able=able)
    if out is not None:
        write_quesada(Dataset([subj]), out, raw=raw)
        return spec.id, None
    return spec.id, subj


def simulate_cohort(n_subjects: int = 17, n_trials: int = 10, *, seed: int = 0,
                    tasks: Sequence[str] = (), raw: bool = False, jobs: int | None = None,
                    out: str | Path | None = None, settings: SimSettings | None = None,
                    duration: float | None = None, progress=None,
                    overwrite: bool = False, able=None) -> Dataset | Path:
    """Simulate a cohort; return it as a Dataset, or write it to ``out`` and return the path.

    Parameters
    ----------
    n_subjects, n_trials : int
        Subjects, and random-tracking trials per subject (protocol ``MJ``, viscous mode).
    seed : int
        The same seed gives identical files.
    tasks : sequence of str
        Test tasks (``ptt``, ``ltt``, ``rr``, ``pp``), one trial per entry in transparent
        mode, written to protocol folders ``PTT/``...; a task listed k times gets trials
        ``T0`` .. ``T<k − 1>`` (appending entries leaves the earlier trials unchanged).
    raw : bool
        Keep raw 2 kHz EMG (``emgRaw.csv``).
    jobs : int, optional
        Worker processes (default: the usable cores, :func:`emgdz._core.workers.cores`).
    duration : float, optional
        Length of each random-tracking trial (s); default 30 (the paper's).
    progress : callable, optional
        Called with each finished subject id.
    overwrite : bool
        Replace a non-empty ``out`` (refused otherwise).

    Raises
    ------
    ValueError
        On a bad setting, an ``out`` that is a file, or a non-empty ``out`` without
        ``overwrite``.
    EMGFileError
        When another process is writing ``out``.
    able : AbleConfig, optional
        ABLE arm parameters (default: the packaged ``configs/robot/able.yaml``).
    """
    valid = sorted(set(TASKS) - {"random_tracking"})
    for t in tasks:
        if t not in valid:
            raise ValueError(f"unknown test task {t!r}; valid: {valid}")
    if int(n_trials) != n_trials or n_trials < 0:
        raise ValueError(f"n_trials ({n_trials}) must be a non-negative integer")
    specs = cohort_specs(n_subjects, seed)
    settings = settings or SimSettings()
    if duration is not None:
        if not (math.isfinite(duration) and duration >= 2.0):
            raise ValueError(f"duration ({duration}) must be a finite number of seconds, "
                             "at least 2")
        settings = replace(settings, tasks=replace(settings.tasks, duration=float(duration)))
    jobs = max(1, min(jobs or cores(), len(specs)))   # affinity mask and CPU quota
    if out is None:
        results = _simulate(specs, n_trials, tasks, raw, settings, None, jobs, progress, able)
        return Dataset([results[s.id] for s in specs])
    out = check_output(out, expect="dir")
    real = out.resolve()
    with exclusive_lock(real.parent / f".{real.name}.lock", str(out)):
        if real.is_dir() and any(real.iterdir()):
            if not overwrite:
                raise ValueError(f"out ({out}) is not empty; pass --overwrite "
                                 "(overwrite=True) to replace it")
            foreign = sorted(p.name for p in real.iterdir()
                             if not (p.is_dir() and re.fullmatch(r"S\d+", p.name))
                             and not p.name.startswith("."))
            if foreign:
                raise ValueError(f"out ({out}) holds {foreign[:3]}, which a simulated cohort "
                                 "does not; refusing to replace it (choose another folder)")
        # we hold the lock: any other temporary of this output is a killed writer's
        remove_stale(real.parent, rf"\.{re.escape(real.name)}\.(tmp|old)-(?P<pid>\d+)-\w+")
        tmp = real.parent / f".{real.name}.tmp-{os.getpid()}-{secrets.token_hex(3)}"
        tmp.mkdir()
        try:
            _simulate(specs, n_trials, tasks, raw, settings, tmp, jobs, progress, able)
            _replace_dir(tmp, real)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    return out


def _replace_dir(tmp: Path, dest: Path) -> None:
    """Rename the finished folder ``tmp`` to ``dest``, replacing what is there."""
    if dest.is_dir() and any(dest.iterdir()):
        old = dest.parent / f".{dest.name}.old-{os.getpid()}-{secrets.token_hex(3)}"
        os.rename(dest, old)
        os.rename(tmp, dest)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, dest)             # dest absent, or an empty folder
    fsync_dir(dest.parent)


def _simulate(specs, n_trials, tasks, raw, settings, out, jobs, progress, able=None) -> dict:
    work = [(s, int(n_trials), tuple(tasks), raw, settings, out, able) for s in specs]
    log.info("simulating %d subject(s) x %d trial(s) (+%d test task(s)) on %d process(es)",
             len(specs), n_trials, len(tasks), jobs)
    results: dict[str, Subject | None] = {}
    if jobs == 1:
        for w in work:
            sid, subj = _one(w)
            results[sid] = subj
            if progress:
                progress(sid)
    else:
        with worker_pool(jobs) as ex:
            for sid, subj in ex.map(_one, work):
                results[sid] = subj
                if progress:
                    progress(sid)
    return results
