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
    S1/MJ/T0/emgCausal.csv             causal envelopes, 100 Hz (emgdz; optional)

Columns are picked by name, in any order; other columns and files are ignored. emgdz adds
an optional ``info.json`` per trial (task, condition), which the public data lacks.

Raw EMG (``emgRaw.csv``, ``MVC/emgMVC*.csv``) is in mV, the public dataset's unit and
emgdz's own (:data:`~emgdz.data.schema.RAW_EMG_UNIT`). The writer declares it: key
``emg_raw_unit`` (``"mV"``) in each trial's ``info.json`` and in ``MVC/info.json``; the
reader converts from a declared ``V``, ``mV`` or ``uV`` and assumes mV where nothing is
declared (the public data).

Envelopes come in two kinds (``Trial.envelopes``): ``emgFilt.csv`` is the lab's offline,
zero-phase processing; the causal kind, which an online controller can compute, is read
from ``emgCausal.csv`` (simulated cohorts write it) or computed from ``emgRaw.csv`` with
the subject's MVC recordings (the public data has both).
"""

from __future__ import annotations

import difflib
import json
import logging
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from emgdz._core.errors import EMGFileError
from emgdz._core.io import atomic_write_text
from emgdz.data.csvio import ReadLimits, check_size, read_numeric_csv, write_csv
from emgdz.data.schema import (
    PAPER_JOINTS,
    PAPER_MUSCLES,
    RAW_EMG_UNIT,
    Dataset,
    MVCRecording,
    Subject,
    Trial,
)
from emgdz.data.signals import unit_scale
from emgdz.emg import envelope, mvc_from_recordings

log = logging.getLogger("emgdz")

#: Protocol folder -> task name. Other folders map to their lower-cased name.
PROTOCOL_TASKS = {"MJ": "random_tracking", "SJ": "single_joint"}
_FILES = ("emgFilt.csv", "humanPositions.csv", "humanVelocities.csv", "muscleTorque.csv")
_VEL_ALIASES = {"shoulder_elv": ("dshoulder_elv",), "elbow_flexion": ("delbow_flexion",)}


def _natural_key(s: str) -> list:
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", s)]


_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]*")
_TRIAL_FILES = (*_FILES, "info.json", "emgRaw.csv")
#: Channel kind of each file's data columns (plausibility limits, :class:`ReadLimits`).
_KIND = {"emgFilt.csv": "emg", "humanPositions.csv": "angle",
         "humanVelocities.csv": "velocity", "muscleTorque.csv": "torque",
         "emgRaw.csv": "raw_emg", "exo_q.csv": "angle", "tau_i.csv": "torque",
         "emgCausal.csv": "emg"}


#: The ``info.json`` key declaring the unit of the raw EMG files beside it.
UNIT_KEY = "emg_raw_unit"


def _raw_scale(ipath: Path, info: dict) -> float:
    """Factor from the raw EMG unit ``info`` declares (default mV) to mV."""
    unit = info.get(UNIT_KEY, RAW_EMG_UNIT)
    if not isinstance(unit, str):
        raise EMGFileError(ipath, f"{UNIT_KEY} ({unit!r}) must be a unit string (V, mV, uV)")
    try:
        return unit_scale("emg", unit, str(ipath)) / unit_scale("emg", RAW_EMG_UNIT, "")
    except ValueError as exc:
        raise EMGFileError(ipath, f"{UNIT_KEY}: {exc}") from None


def check_name(what: str, name) -> str:
    """Refuse a subject or protocol name that is not a plain folder name (no paths).

    Parameters
    ----------
    what : str
        What the name is (``"subject"``, ``"protocol"``), for the message.
    name : str
        The name: letters, digits, ``_`` and ``-``, starting with a letter or digit.

    Returns
    -------
    str
        ``name`` unchanged.

    Raises
    ------
    ValueError
        ``name`` is not a string or not a plain folder name.
    """
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise ValueError(f"{what} ({name!r}) must be a folder name (letters, digits, '_', "
                         "'-'), not a path")
    return name


def _hidden(p: Path) -> bool:
    return p.name.startswith((".", "__"))


def _subject_dirs(root: Path) -> list[Path]:
    out = []
    for p in root.iterdir():
        if p.is_dir() and re.fullmatch(r"S\d+", p.name):
            out.append(p)
        elif p.is_dir():
            log.debug("ignoring folder %s (not a subject folder S1, S2, ...)", p)
    return sorted(out, key=lambda p: _natural_key(p.name))


def _trial_dirs(pdir: Path) -> list[Path]:
    """Trial folders of a protocol folder; hidden (``.ipynb_checkpoints``) and unrelated
    folders (no dataset file, not named like ``T0``) are skipped with a debug log."""
    out = []
    for p in pdir.iterdir():
        if not p.is_dir():
            continue
        if _hidden(p):
            log.debug("ignoring hidden folder %s", p)
        elif re.fullmatch(r"T\d+", p.name) or any((p / f).is_file() for f in _TRIAL_FILES):
            out.append(p)
        else:
            log.debug("ignoring folder %s (no dataset files, not a trial folder)", p)
    return sorted(out, key=lambda p: _natural_key(p.name))


def _read_json(path: Path, limits: ReadLimits) -> dict:
    check_size(path, limits)
    try:
        obj = json.loads(path.read_text(encoding="utf-8-sig"))
    except json.JSONDecodeError as exc:
        raise EMGFileError(path, f"invalid JSON ({exc.msg} at line {exc.lineno})") from None
    except RecursionError:
        raise EMGFileError(path, "invalid JSON (nested too deeply)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise EMGFileError(path, f"cannot be read ({exc})") from None
    if not isinstance(obj, dict):
        raise EMGFileError(path, f"must hold a JSON object, got {type(obj).__name__}")
    return obj


def _warn_unread(path: Path, required, limits: ReadLimits) -> None:
    """A file the command does not need: check its header only, warn if it is broken."""
    try:
        read_numeric_csv(path, required, limits=limits, header_only=True)
    except EMGFileError as exc:
        log.warning("not needed here, not read, but broken: %s", exc)


def _missing_subjects(root: Path, missing: list[str]) -> str:
    """The message for requested subjects that are not there: what exists, a close match."""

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
                 raw: bool = True, mvc: bool = True,
                 limits: ReadLimits | None = None, verbose: bool = True) -> Dataset:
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
        Protocol folder name(s) to read (``"MJ"``; simulated cohorts add e.g. ``"PTT"``).
        ``"all"`` reads every protocol folder present. Names, not paths.
    n_samples : int, optional
        Truncate each trial to its first ``n_samples`` samples.
    subjects : sequence of str, optional
        Subject ids to read (default: all).
    raw : bool
        Read ``emgRaw.csv`` when present. When False, only its header is checked and a
        broken one is reported as a warning.
    mvc : bool
        Read the ``MVC/`` recordings (raw, 2 kHz). When False, as for ``raw``.
    limits : ReadLimits, optional
        Plausibility ranges per channel kind and the file-size limit.
    verbose : bool
        Log the one-line summary (``read 17 subject(s), 170 trial(s) from ...``) at INFO
        (False: at DEBUG; the sweeps' workers, which read one subject per task and would
        repeat it once per subject).

    Returns
    -------
    Dataset
        The subjects in natural order (``S2`` before ``S10``), their trials and MVC
        recordings.

    Raises
    ------
    EMGFileError
        On a missing required file or column, a garbled CSV, NaN/inf or implausible
        values, mismatched lengths, TIME grids that disagree between the files of a trial,
        or unsorted/duplicated TIME; the message names the file(s) and the reason.
    ValueError
        On a protocol or subject name that is a path.
    """
    root = Path(root)
    limits = limits or ReadLimits()
    protos = [protocol] if isinstance(protocol, str) else list(protocol)
    for p in protos:
        if p != "all":
            check_name("protocol", p)
    if subjects is not None:
        for sid in subjects:
            check_name("subject", sid)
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
    opts = {"muscles": tuple(muscles), "joints": tuple(joints), "n_samples": n_samples,
            "raw": raw, "mvc": mvc, "limits": limits}
    out = [_load_subject(p, protocol, **opts) for p in sdirs]
    log.log(logging.INFO if verbose else logging.DEBUG,
            "read %d subject(s), %d trial(s) from %s", len(out),
            sum(len(s.trials) for s in out), root)
    return Dataset(out, root=str(root))


def _load_subject(sdir: Path, protocol, *, muscles, joints, n_samples, raw, mvc,
                  limits) -> Subject:
    sid = sdir.name
    anthro: dict = {}
    jpath = sdir / f"{sid}.json"
    if jpath.is_file():
        anthro = _read_json(jpath, limits)
    recs = []
    mdir = sdir / "MVC"
    if mdir.is_dir():
        ipath = mdir / "info.json"
        scale = _raw_scale(ipath, _read_json(ipath, limits) if ipath.is_file() else {})
        for f in sorted(mdir.glob("emgMVC*.csv")):
            if not mvc:
                _warn_unread(f, muscles, limits)
                continue
            cols = read_numeric_csv(f, muscles, kind="raw_emg", limits=limits)
            fs = _fs_from_time(f, cols.get("TIME"), default=2000.0)
            recs.append(MVCRecording(f.stem, np.column_stack([cols[m] for m in muscles]) * scale,
                                     fs, tuple(muscles)))
    if protocol == "all":
        protos = []
        for p in sorted(sdir.iterdir()):
            if not p.is_dir() or p.name == "MVC":
                continue
            if _hidden(p) or not _NAME.fullmatch(p.name) or not _trial_dirs(p):
                log.debug("ignoring folder %s (hidden, or holds no trial folders)", p)
                continue
            protos.append(p.name)
    else:
        protos = [protocol] if isinstance(protocol, str) else list(protocol)
    trials = []
    for proto in protos:
        pdir = sdir / proto
        if not pdir.is_dir():
            raise EMGFileError(pdir, f"protocol folder {proto!r} is missing")
        task = PROTOCOL_TASKS.get(proto, proto.lower())
        for tdir in _trial_dirs(pdir):
            trials.append(_load_trial(tdir, sid, task, muscles, joints, n_samples, raw,
                                      limits))
    _add_causal_envelopes(sdir, trials, recs, muscles)
    return Subject(sid, anthro, trials, recs)


def _add_causal_envelopes(sdir: Path, trials: list[Trial], mvc: list[MVCRecording],
                          muscles) -> None:
    """Causal envelopes from raw EMG for trials that have raw EMG but no emgCausal.csv.

    The raw recording goes through :func:`emgdz.emg.envelope` with ``causal=True`` (the
    filters start at the recording's first sample, as an online controller started with
    the recording would), normalised by the MVC of the subject's MVC recordings (peak of
    their offline envelope, :func:`emgdz.emg.mvc_from_recordings`)."""
    need = [t for t in trials if t.emg_causal is None and t.emg_raw is not None]
    if not need or not mvc:
        return

    fs_mvc = {r.fs for r in mvc}
    if len(fs_mvc) > 1:
        raise EMGFileError(sdir / "MVC", f"MVC recordings have different rates {sorted(fs_mvc)}")
    m = mvc_from_recordings([r.emg_raw for r in mvc], mvc[0].fs, channels=list(muscles))
    for tr in need:
        where = sdir / protocol_folder(tr.task) / tr.name / "emgRaw.csv"
        fs_raw = tr.fs_raw
        assert fs_raw is not None  # Trial.__post_init__: fs_raw is required with emg_raw
        if abs(fs_raw - mvc[0].fs) > 1e-9:
            raise EMGFileError(where, f"raw EMG at {tr.fs_raw} Hz but the MVC recordings are "
                               f"at {mvc[0].fs} Hz")
        try:
            env = envelope(tr.emg_raw, fs_raw, causal=True, mvc=m, fs_out=tr.fs,
                           channels=list(muscles))
        except ValueError as exc:
            raise EMGFileError(where, str(exc)) from None
        if env.shape[0] < tr.n_samples:
            raise EMGFileError(where, f"covers {env.shape[0]} envelope samples but emgFilt.csv "
                               f"has {tr.n_samples}")
        tr.emg_causal = env[: tr.n_samples]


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


def _check_grids(tdir: Path, cols: dict[str, dict[str, np.ndarray]]) -> tuple[np.ndarray, float]:
    """One TIME grid for all the 100-Hz files of a trial (start, step, length).

    ``cols`` maps file name -> its columns. Returns (time of shape (n,), fs in Hz); a
    disagreement raises naming both files.
    """
    lengths = {f: len(next(iter(c.values()))) for f, c in cols.items()}
    if len(set(lengths.values())) > 1:
        desc = ", ".join(f"{f} {n}" for f, n in lengths.items())
        raise EMGFileError(tdir, f"files have different lengths ({desc} rows)")
    timed = {f: c["TIME"] for f, c in cols.items() if "TIME" in c}
    if not timed:
        log.warning("%s: no TIME column in %s; assuming 100 Hz", tdir, ", ".join(cols))
        return np.arange(next(iter(lengths.values()))) / 100.0, 100.0
    ref_name, ref = next(iter(timed.items()))
    fs = _fs_from_time(tdir / ref_name, ref, default=100.0)
    step = 1.0 / fs
    tol = 0.25 * step
    for name, t in timed.items():
        if name == ref_name:
            continue
        fs_f = _fs_from_time(tdir / name, t, default=100.0)
        if abs(fs_f - fs) > 1e-3 * fs:
            raise EMGFileError(tdir, f"TIME grids disagree: {name} is sampled at {fs_f:g} Hz, "
                               f"{ref_name} at {fs:g} Hz")
        if abs(t[0] - ref[0]) > tol:
            raise EMGFileError(tdir, f"TIME grids disagree: {name} starts at {t[0]:.6g} s, "
                               f"{ref_name} at {ref[0]:.6g} s")
        dev = np.abs(t - ref)
        if dev.max() > tol:
            i = int(np.argmax(dev > tol))
            raise EMGFileError(tdir, f"TIME grids disagree: line {i + 2} of {name} is at "
                               f"{t[i]:.6g} s, of {ref_name} at {ref[i]:.6g} s")
    return ref, fs


def _load_trial(tdir: Path, sid: str, task: str, muscles, joints, n_samples, raw,
                limits: ReadLimits) -> Trial:
    def read(fname, cols, **kw):
        return read_numeric_csv(tdir / fname, cols, kind=_KIND[fname], limits=limits, **kw)

    emg = read("emgFilt.csv", muscles)
    pos = read("humanPositions.csv", joints)
    vel = read("humanVelocities.csv", joints, aliases=_VEL_ALIASES)
    tq = read("muscleTorque.csv", joints)
    extra_cols = {}
    for key in ("exo_q", "tau_i"):
        if (tdir / f"{key}.csv").is_file():
            extra_cols[key] = read(f"{key}.csv", joints)
    causal_cols = None
    if (tdir / "emgCausal.csv").is_file():
        causal_cols = read("emgCausal.csv", muscles)
    cols = dict(zip(_FILES, (emg, pos, vel, tq), strict=True))
    cols.update({f"{k}.csv": c for k, c in extra_cols.items()})
    if causal_cols is not None:
        cols["emgCausal.csv"] = causal_cols
    time, fs = _check_grids(tdir, cols)
    info = {}
    ipath = tdir / "info.json"
    if ipath.is_file():
        info = _read_json(ipath, limits)
    emg_raw = fs_raw = None
    rpath = tdir / "emgRaw.csv"
    if rpath.is_file() and not raw:
        _warn_unread(rpath, muscles, limits)
    elif rpath.is_file():
        rc = read("emgRaw.csv", muscles)
        fs_raw = _fs_from_time(rpath, rc.get("TIME"), default=2000.0)
        emg_raw = np.column_stack([rc[m] for m in muscles]) * _raw_scale(ipath, info)
    extra = {k: np.column_stack([c[j] for j in joints]) for k, c in extra_cols.items()}
    emg_causal = None
    if causal_cols is not None:
        emg_causal = np.column_stack([causal_cols[m] for m in muscles])
    try:
        tr = Trial(
            emg=np.column_stack([emg[m] for m in muscles]),
            q=np.column_stack([pos[j] for j in joints]),
            dq=np.column_stack([vel[j] for j in joints]),
            tau=np.column_stack([tq[j] for j in joints]),
            time=time, fs=fs, muscles=tuple(muscles), joints=tuple(joints), name=tdir.name,
            task=str(info.get("task", task)), condition=str(info.get("condition", "")),
            subject=sid, emg_raw=emg_raw, fs_raw=fs_raw, extra=extra, emg_causal=emg_causal,
        )
    except ValueError as exc:
        raise EMGFileError(tdir, str(exc)) from None
    if n_samples is not None:
        tr = tr.truncate(int(n_samples))
    return tr


def protocol_folder(task: str) -> str:
    """The protocol folder a task's trials are written to (``random_tracking`` -> ``MJ``).

    Parameters
    ----------
    task : str
        A task name (a value of :data:`PROTOCOL_TASKS`, or any other task).

    Returns
    -------
    str
        The folder whose task is ``task``; otherwise ``task`` upper-cased.
    """
    for folder, name in PROTOCOL_TASKS.items():
        if name == task:
            return folder
    return task.upper()


def write_quesada(dataset: Dataset, root: str | Path, *, raw: bool = True) -> Path:
    """Write a :class:`Dataset` in the public layout, readable by :func:`load_quesada`.

    Trials of task ``random_tracking`` go to ``MJ/``; other tasks to an upper-cased
    protocol folder (``ptt`` -> ``PTT/``). Raw EMG is written when present and ``raw``, in
    mV (:data:`~emgdz.data.schema.RAW_EMG_UNIT`), declared in ``info.json`` and
    ``MVC/info.json`` (key ``emg_raw_unit``).

    Parameters
    ----------
    dataset : Dataset
        The subjects to write.
    root : str or Path
        The output folder (created).
    raw : bool
        Write ``emgRaw.csv`` for trials that have raw EMG.

    Returns
    -------
    Path
        ``root``.
    """
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    for s in dataset:
        sdir = root / s.id
        atomic_write_text(sdir / f"{s.id}.json", json.dumps(s.anthropometrics, indent=2,
                                                      sort_keys=True))
        if s.mvc:
            atomic_write_text(sdir / "MVC" / "info.json", json.dumps({UNIT_KEY: RAW_EMG_UNIT}))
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
            if tr.emg_causal is not None:
                write_csv(tdir / "emgCausal.csv",
                          {"TIME": t,
                           **{m: tr.emg_causal[:, i] for i, m in enumerate(tr.muscles)}})
            if raw and tr.emg_raw is not None:
                assert tr.fs_raw is not None  # Trial.__post_init__: required with emg_raw
                tr_raw = np.arange(tr.emg_raw.shape[0]) / tr.fs_raw
                write_csv(tdir / "emgRaw.csv",
                          {"TIME": tr_raw,
                           **{m: tr.emg_raw[:, i] for i, m in enumerate(tr.muscles)}})
            atomic_write_text(tdir / "info.json", json.dumps({
                "task": tr.task, "condition": tr.condition, UNIT_KEY: RAW_EMG_UNIT}))
    return root
