"""Reader and writer for the public dataset layout of Quesada et al. (Zenodo 11209324).

Layout (reference facts §1)::

    S1/S1.json                         anthropometrics
    S1/MVC/emgMVCElbow.csv             raw MVC EMG, 2 kHz (optional)
    S1/MVC/emgMVCShoulder.csv
    S1/MJ/T0/emgFilt.csv               processed EMG envelopes, 100 Hz
    S1/MJ/T0/humanPositions.csv        joint angles (rad)
    S1/MJ/T0/humanVelocities.csv       joint velocities (rad/s)
    S1/MJ/T0/muscleTorque.csv          joint torques (N·m)
    S1/MJ/T0/emgRaw.csv                raw EMG, 2 kHz (optional)

Columns are picked by name, in any order; other columns and files are ignored. emgdz adds
an optional ``info.json`` per trial (task, condition), which the public data lacks.
"""

from __future__ import annotations

import json
import logging
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from emgdz.data.csvio import read_numeric_csv, write_csv
from emgdz.data.errors import EMGFileError
from emgdz.data.schema import (
    PAPER_JOINTS,
    PAPER_MUSCLES,
    Dataset,
    MVCRecording,
    Subject,
    Trial,
)
from emgdz.runs import atomic_write_text

log = logging.getLogger("emgdz")

#: Protocol folder -> task name. Other folders map to their lower-cased name.
PROTOCOL_TASKS = {"MJ": "random_tracking", "SJ": "single_joint"}
_FILES = ("emgFilt.csv", "humanPositions.csv", "humanVelocities.csv", "muscleTorque.csv")
_VEL_ALIASES = {"shoulder_elv": ("dshoulder_elv",), "elbow_flexion": ("delbow_flexion",)}


def _natural_key(s: str) -> list:
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", s)]


def _subject_dirs(root: Path) -> list[Path]:
    return sorted((p for p in root.iterdir() if p.is_dir() and re.fullmatch(r"S\d+", p.name)),
                  key=lambda p: _natural_key(p.name))


def _missing_subjects(root: Path, missing: list[str]) -> str:
    """The message for requested subjects that are not there: what exists, a close match."""
    import difflib

    have = [p.name for p in _subject_dirs(root)]
    msg = f"subject folder(s) {missing} not found; the dataset has {have or 'none'}"
    close = difflib.get_close_matches(missing[0], have, n=1)
    return msg + (f" (did you mean {close[0]!r}?)" if close else "")


def _parent_hint(root: Path) -> str:
    """A hint when ``root`` is a subject, protocol or trial folder inside a dataset."""
    here = root.resolve()
    for up in (here.parent, here.parent.parent, here.parent.parent.parent):
        subjects = [p.name for p in _subject_dirs(up)] if up.is_dir() else []
        if subjects:
            shown = ", ".join(subjects[:3]) + (", ..." if len(subjects) > 3 else "")
            return f"; it looks like a folder inside a dataset: pass {up} (holds {shown})"
    return ""


def load_quesada(root: str | Path, *, muscles: Sequence[str] = PAPER_MUSCLES,
                 joints: Sequence[str] = PAPER_JOINTS, protocol: str | Sequence[str] = "MJ",
                 n_samples: int | None = None, subjects: Sequence[str] | None = None,
                 raw: bool = True) -> Dataset:
    """Read a dataset in the public layout.

    Parameters
    ----------
    root : path
        Folder holding ``S1/``, ``S2/``...
    muscles : sequence of str
        EMG columns to keep, in this order (default: the paper's 8).
    joints : sequence of str
        Kinematics/torque columns to keep (default: ``shoulder_elv``, ``elbow_flexion``).
    protocol : str or sequence of str
        Protocol folder(s) to read (``"MJ"``; simulated cohorts add e.g. ``"PTT"``).
        ``"all"`` reads every protocol folder present.
    n_samples : int, optional
        Truncate each trial to its first ``n_samples`` samples.
    subjects : sequence of str, optional
        Subject ids to read (default: all).
    raw : bool
        Read ``emgRaw.csv`` when present.

    Raises
    ------
    EMGFileError
        On a missing required file or column, a garbled CSV, NaN/inf values, mismatched
        lengths or unsorted/duplicated TIME; the message names the file and the reason.
    """
    root = Path(root)
    if not root.is_dir():
        raise EMGFileError(root, "dataset folder does not exist")
    sdirs = _subject_dirs(root)
    if subjects is not None:
        wanted = set(subjects)
        sdirs = [p for p in sdirs if p.name in wanted]
        missing = wanted - {p.name for p in sdirs}
        if missing:
            raise EMGFileError(root, _missing_subjects(root, sorted(missing)))
    if not sdirs:
        raise EMGFileError(root, "no subject folders (S1, S2, ...) found" + _parent_hint(root))
    if n_samples is not None and int(n_samples) < 2:
        raise ValueError(f"n_samples ({n_samples}) must be at least 2")
    out = [_load_subject(p, muscles, joints, protocol, n_samples, raw) for p in sdirs]
    log.info("read %d subject(s), %d trial(s) from %s", len(out),
             sum(len(s.trials) for s in out), root)
    return Dataset(out, root=str(root))


def _load_subject(sdir: Path, muscles, joints, protocol, n_samples, raw) -> Subject:
    sid = sdir.name
    anthro: dict = {}
    jpath = sdir / f"{sid}.json"
    if jpath.is_file():
        try:
            anthro = json.loads(jpath.read_text())
        except json.JSONDecodeError as exc:
            raise EMGFileError(jpath, f"invalid JSON ({exc.msg} at line {exc.lineno})") from None
    mvc = []
    mdir = sdir / "MVC"
    if mdir.is_dir():
        for f in sorted(mdir.glob("emgMVC*.csv")):
            cols = read_numeric_csv(f, muscles)
            fs = _fs_from_time(f, cols.get("TIME"), default=2000.0)
            mvc.append(MVCRecording(f.stem, np.column_stack([cols[m] for m in muscles]), fs,
                                    tuple(muscles)))
    if protocol == "all":
        protos = sorted(p.name for p in sdir.iterdir() if p.is_dir() and p.name != "MVC")
    else:
        protos = [protocol] if isinstance(protocol, str) else list(protocol)
    trials = []
    for proto in protos:
        pdir = sdir / proto
        if not pdir.is_dir():
            raise EMGFileError(pdir, f"protocol folder {proto!r} is missing")
        task = PROTOCOL_TASKS.get(proto, proto.lower())
        tdirs = sorted((p for p in pdir.iterdir() if p.is_dir()),
                       key=lambda p: _natural_key(p.name))
        for tdir in tdirs:
            trials.append(_load_trial(tdir, sid, task, muscles, joints, n_samples, raw))
    return Subject(sid, anthro, trials, mvc)


def _fs_from_time(path: Path, t: np.ndarray | None, default: float) -> float:
    if t is None or t.size < 2:
        return default
    dt = np.diff(t)
    med = float(np.median(dt))
    if med <= 0:
        raise EMGFileError(path, "TIME steps are not positive")
    if np.max(np.abs(dt - med)) > 0.01 * med + 1e-9:
        raise EMGFileError(path, f"TIME is not uniformly sampled (steps from {dt.min():.6g} to "
                           f"{dt.max():.6g} s)")
    return round(1.0 / med, 6)


def _load_trial(tdir: Path, sid: str, task: str, muscles, joints, n_samples, raw) -> Trial:
    emg = read_numeric_csv(tdir / "emgFilt.csv", muscles)
    pos = read_numeric_csv(tdir / "humanPositions.csv", joints)
    vel = read_numeric_csv(tdir / "humanVelocities.csv", joints, aliases=_VEL_ALIASES)
    tq = read_numeric_csv(tdir / "muscleTorque.csv", joints)
    lengths = {f: len(next(iter(c.values()))) for f, c in zip(_FILES, (emg, pos, vel, tq),
                                                                strict=True)}
    if len(set(lengths.values())) > 1:
        desc = ", ".join(f"{f} {n}" for f, n in lengths.items())
        raise EMGFileError(tdir, f"files have different lengths ({desc} rows)")
    if "TIME" in emg:
        time = emg["TIME"]
        fs = _fs_from_time(tdir / "emgFilt.csv", time, default=100.0)
    else:
        fs = 100.0
        time = np.arange(lengths["emgFilt.csv"]) / fs
    info = {}
    ipath = tdir / "info.json"
    if ipath.is_file():
        try:
            info = json.loads(ipath.read_text())
        except json.JSONDecodeError as exc:
            raise EMGFileError(ipath, f"invalid JSON ({exc.msg})") from None
    emg_raw = fs_raw = None
    rpath = tdir / "emgRaw.csv"
    if raw and rpath.is_file():
        rc = read_numeric_csv(rpath, muscles)
        fs_raw = _fs_from_time(rpath, rc.get("TIME"), default=2000.0)
        emg_raw = np.column_stack([rc[m] for m in muscles])
    extra = {}
    for key in ("exo_q", "tau_i"):
        p = tdir / f"{key}.csv"
        if p.is_file():
            c = read_numeric_csv(p, joints)
            extra[key] = np.column_stack([c[j] for j in joints])
    try:
        tr = Trial(
            emg=np.column_stack([emg[m] for m in muscles]),
            q=np.column_stack([pos[j] for j in joints]),
            dq=np.column_stack([vel[j] for j in joints]),
            tau=np.column_stack([tq[j] for j in joints]),
            time=time, fs=fs, muscles=tuple(muscles), joints=tuple(joints), name=tdir.name,
            task=info.get("task", task), condition=info.get("condition", ""), subject=sid,
            emg_raw=emg_raw, fs_raw=fs_raw, extra=extra,
        )
    except ValueError as exc:
        raise EMGFileError(tdir, str(exc)) from None
    if n_samples is not None:
        tr = tr.truncate(int(n_samples))
    return tr


def protocol_folder(task: str) -> str:
    """The protocol folder a task's trials are written to (``random_tracking`` -> ``MJ``)."""
    for folder, name in PROTOCOL_TASKS.items():
        if name == task:
            return folder
    return task.upper()


def write_quesada(dataset: Dataset, root: str | Path, *, raw: bool = True) -> Path:
    """Write a :class:`Dataset` in the public layout, readable by :func:`load_quesada`.

    Trials of task ``random_tracking`` go to ``MJ/``; other tasks to an upper-cased
    protocol folder (``ptt`` -> ``PTT/``). Raw EMG is written when present and ``raw``.
    """
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    for s in dataset:
        sdir = root / s.id
        atomic_write_text(sdir / f"{s.id}.json", json.dumps(s.anthropometrics, indent=2,
                                                      sort_keys=True))
        for rec in s.mvc:
            t = np.arange(rec.emg_raw.shape[0]) / rec.fs
            write_csv(sdir / "MVC" / f"{rec.name}.csv",
                      {"TIME": t, **{m: rec.emg_raw[:, i] for i, m in enumerate(rec.muscles)}})
        for tr in s.trials:
            tdir = sdir / protocol_folder(tr.task) / tr.name
            t = tr.time
            write_csv(tdir / "emgFilt.csv",
                      {"TIME": t, **{m: tr.emg[:, i] for i, m in enumerate(tr.muscles)}})
            for fname, arr in (("humanPositions.csv", tr.q), ("humanVelocities.csv", tr.dq),
                               ("muscleTorque.csv", tr.tau)):
                write_csv(tdir / fname,
                          {"TIME": t, **{j: arr[:, i] for i, j in enumerate(tr.joints)}})
            for key, arr in tr.extra.items():
                if arr.ndim == 2 and arr.shape[1] == len(tr.joints):
                    write_csv(tdir / f"{key}.csv",
                              {"TIME": t, **{j: arr[:, i] for i, j in enumerate(tr.joints)}})
            if raw and tr.emg_raw is not None:
                tr_raw = np.arange(tr.emg_raw.shape[0]) / tr.fs_raw
                write_csv(tdir / "emgRaw.csv",
                          {"TIME": tr_raw,
                           **{m: tr.emg_raw[:, i] for i, m in enumerate(tr.muscles)}})
            atomic_write_text(tdir / "info.json", json.dumps({"task": tr.task,
                                                          "condition": tr.condition}))
    return root
