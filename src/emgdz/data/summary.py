"""Dataset summaries (what ``emgdz data check`` prints)."""

from __future__ import annotations

from typing import Any

import numpy as np

from emgdz.data.schema import Dataset


def _ranges(x: np.ndarray) -> dict[str, float]:
    return {"min": float(x.min()), "p50": float(np.median(x)),
            "p99": float(np.quantile(x, 0.99)), "max": float(x.max())}


def summarise(ds: Dataset) -> dict[str, Any]:
    """Counts, durations, sampling rates and per-channel ranges of a dataset.

    Parameters
    ----------
    ds : Dataset
        The dataset (at least one trial; joints and muscles as in its first trial).

    Returns
    -------
    dict
        ``root, n_subjects, n_trials, total_duration_s`` (s), ``fs`` and ``fs_raw`` (Hz; a
        list when trials differ, ``fs_raw`` None without raw EMG), ``subjects`` (per
        subject: ``id, n_trials, duration_s, tasks, has_mvc``) and ``torque`` (N·m),
        ``angle`` (rad), ``emg`` (MVC-normalised): per joint or muscle
        ``{min, p50, p99, max}``.

    Raises
    ------
    ValueError
        The dataset has no trials.
    """
    trials = ds.trials()
    if not trials:
        raise ValueError("the dataset has no trials")
    fs = sorted({t.fs for t in trials})
    fs_raw = sorted({t.fs_raw for t in trials if t.fs_raw})
    joints = trials[0].joints
    muscles = trials[0].muscles
    tau = np.vstack([t.tau for t in trials])
    q = np.vstack([t.q for t in trials])
    emg = np.vstack([t.emg for t in trials])
    return {
        "root": ds.root,
        "n_subjects": len(ds), "n_trials": len(trials),
        "total_duration_s": float(sum(t.duration for t in trials)),
        "fs": fs[0] if len(fs) == 1 else fs,
        "fs_raw": (fs_raw[0] if len(fs_raw) == 1 else fs_raw) if fs_raw else None,
        "subjects": [{"id": s.id, "n_trials": len(s.trials),
                      "duration_s": float(sum(t.duration for t in s.trials)),
                      "tasks": s.tasks, "has_mvc": bool(s.mvc)} for s in ds],
        "torque": {j: _ranges(tau[:, i]) for i, j in enumerate(joints)},
        "angle": {j: _ranges(q[:, i]) for i, j in enumerate(joints)},
        "emg": {m: _ranges(emg[:, i]) for i, m in enumerate(muscles)},
    }
