"""Synthetic cohorts written in the public dataset layout.

``simulate_cohort(n_subjects, n_trials, seed)`` draws subjects with
:func:`emgdz.sim.subject.sample_subject` from one ``numpy.random.SeedSequence(seed)``
(one child per subject, so results do not depend on the number of worker processes) and
simulates them in parallel processes. ``write_cohort`` writes the layout that
:func:`emgdz.data.load_quesada` reads unchanged.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

from emgdz.data.quesada import write_quesada
from emgdz.data.schema import Dataset, Subject
from emgdz.sim.subject import SimSettings, SubjectSpec, sample_subject, simulate_subject
from emgdz.sim.tasks import TASKS

log = logging.getLogger("emgdz")


def cohort_specs(n_subjects: int, seed: int = 0) -> list[SubjectSpec]:
    """The subject specs of a cohort (deterministic in ``seed``)."""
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
                    able=None) -> Dataset | Path:
    """Simulate a cohort; return it as a Dataset, or write it to ``out`` and return the path.

    Parameters
    ----------
    n_subjects, n_trials : int
        Subjects, and random-tracking trials per subject (protocol ``MJ``, viscous mode).
    seed : int
        The same seed gives identical files.
    tasks : sequence of str
        Test tasks (``ptt``, ``ltt``, ``rr``, ``pp``), one trial each in transparent mode,
        written to protocol folders ``PTT/``...
    raw : bool
        Keep raw 2 kHz EMG (``emgRaw.csv``).
    jobs : int, optional
        Worker processes (default: the number of CPUs).
    duration : float, optional
        Length of each random-tracking trial (s); default 30 (the paper's).
    progress : callable, optional
        Called with each finished subject id.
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
        if not duration >= 2.0:
            raise ValueError(f"duration ({duration}) must be at least 2 s")
        settings = replace(settings, tasks=replace(settings.tasks, duration=float(duration)))
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(specs)))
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
        with ProcessPoolExecutor(max_workers=jobs) as ex:
            for sid, subj in ex.map(_one, work):
                results[sid] = subj
                if progress:
                    progress(sid)
    if out is not None:
        return Path(out)
    return Dataset([results[s.id] for s in specs])
