"""``emgdz.data.load``: one entry point for every supported recording format.

Formats (one :class:`~emgdz.data.formats.base.Format` each, listed in
:data:`emgdz.data.formats.REGISTRY`): ``quesada`` (the public layout,
:func:`emgdz.data.load_quesada`), ``bids`` (BIDS-EMG + BIDS-Motion), ``edf``
(EDF/EDF+/BDF), ``c3d``, ``opensim`` (``.sto``/``.mot``)
and ``mat`` (MATLAB v5/v7 and v7.3). ``format="auto"`` decides from the path: a folder
with ``dataset_description.json`` is BIDS, one with ``S1/``-style subject folders is the
public layout, otherwise the extension of the EMG files (``files.emg`` in the mapping, or
the only recording extension present) picks the reader (:func:`detect_format`).

Files of a trial are grouped by the mapping's templates (``files.emg``, ``files.angle``,
``files.torque``, ``files.mvc``): ``{subject}`` and ``{trial}`` match one path component
part each, ``*`` anything within a component. The EMG template finds the trials; the other
templates, filled with the trial's subject and name, must name existing files (a stream
without a template comes from the EMG file).
"""

from __future__ import annotations

import logging
import re
import shutil
import tempfile
from collections.abc import Sequence
from pathlib import Path

import emgdz.data.formats as formats
from emgdz._core.errors import EMGFileError
from emgdz._core.validation import check_option
from emgdz.data.formats.base import Format, LoadRequest, truncated
from emgdz.data.mapping import Mapping, load_mapping
from emgdz.data.schema import Dataset, Subject
from emgdz.data.signals import (
    Signals,
    assemble_trial,
    emg_kind,
    find_channels,
    mvc_from_files,
    mvc_from_mapping,
)

log = logging.getLogger("emgdz")

FORMATS = ("auto", *formats.names())
"""The names ``load(format=...)`` accepts (``auto`` and every registered format)."""


def read_signals(path: Path) -> list[Signals]:
    """Read one recording file with the reader of the format its extension belongs to.

    Parameters
    ----------
    path : Path
        A recording file (``.edf``, ``.c3d``, ``.sto``...).

    Returns
    -------
    list of Signals
        Its channel groups.

    Raises
    ------
    EMGFileError
        The extension belongs to no registered format, or the file cannot be read.
    """
    by_ext = formats.by_extension()
    fmt = by_ext.get(path.suffix.lower())
    if fmt is None:
        raise EMGFileError(path, f"unknown recording extension {path.suffix!r}; known: "
                           f"{sorted(by_ext)}")
    return fmt.reader()(path)


def detect_format(path: str | Path, mapping: Mapping | None = None) -> str:
    """The format ``load(path, format="auto")`` would use.

    A file goes by its extension. A folder is, in this order: the format whose ``marker``
    file it holds, the first whose ``detect`` accepts it, the format of the mapping's
    ``files.emg`` extension, the one format of the recording files below it (companion
    formats such as OpenSim tables count only alone), or, with no recording files at all,
    the format whose ``member_file`` is found below it.

    Parameters
    ----------
    path : str or Path
        A recording file or a dataset folder.
    mapping : Mapping, optional
        The mapping the dataset will be read with.

    Returns
    -------
    str
        A registered format name.

    Raises
    ------
    EMGFileError
        ``path`` does not exist, or its format cannot be told.
    """
    path = Path(path)
    by_ext = formats.by_extension()
    if path.is_file():
        fmt = by_ext.get(path.suffix.lower())
        if fmt is None:
            raise EMGFileError(path, f"cannot tell the format of {path.name!r}; pass --format")
        return fmt.name
    if not path.is_dir():
        raise EMGFileError(path, "does not exist")
    layout = _detect_layout(path, mapping)
    if layout is not None:
        return layout
    if mapping and mapping.files.emg:
        fmt = by_ext.get(Path(mapping.files.emg).suffix.lower())
        if fmt:
            return fmt.name
    exts = {p.suffix.lower() for p in path.rglob("*") if p.suffix.lower() in by_ext}
    names = {by_ext[e].name for e in exts}
    if len(names) > 1:  # OpenSim tables accompany EMG files of another format
        names -= {f.name for f in formats.REGISTRY if f.companion}
    if len(names) == 1:
        return names.pop()
    if not exts:  # a part of a dataset in a folder layout: its reader says which
        for f in formats.REGISTRY:
            if f.member_file and next(path.rglob(f.member_file), None) is not None:
                return f.name
    raise EMGFileError(path, f"cannot tell the format (recording files: {sorted(exts) or 'none'})"
                       f"; pass --format or files.emg in the mapping")


def _detect_layout(path: Path, mapping: Mapping | None) -> str | None:
    """The format a folder's marker file or layout test names, or None."""
    for f in formats.REGISTRY:
        if f.marker and (path / f.marker).is_file():
            return f.name
    for f in formats.REGISTRY:
        if f.detect is not None and f.detect(path, mapping):
            return f.name
    return None


def template_regex(template: str) -> re.Pattern:
    """A template (``{subject}/{trial}_emg.edf``, ``*``) as a regex with named groups.

    Parameters
    ----------
    template : str
        A ``files.*`` template of the mapping (``/``-separated, relative to the root).

    Returns
    -------
    re.Pattern
        Matches a POSIX relative path; groups ``subject`` and ``trial`` where the
        template has them (a repeated placeholder must match the same text).
    """
    out, i = [], 0
    seen = set()
    for m in re.finditer(r"\{(subject|trial)\}|\*", template):
        out.append(re.escape(template[i:m.start()]))
        if m.group(0) == "*":
            out.append(r"[^/]*")
        else:
            key = m.group(1)
            out.append(f"(?P={key})" if key in seen else f"(?P<{key}>[^/]+?)")
            seen.add(key)
        i = m.end()
    out.append(re.escape(template[i:]))
    return re.compile("".join(out))


def _fill(template: str, subject: str, trial: str) -> str:
    return template.replace("{subject}", subject).replace("{trial}", trial)


def _discover(root: Path, template: str) -> list[tuple[str, str, Path]]:
    rx = template_regex(template)
    found = []
    for p in sorted(root.rglob("*")):
        if not p.is_file():
            continue
        m = rx.fullmatch(p.relative_to(root).as_posix())
        if m:
            d = m.groupdict()
            found.append((d.get("subject") or "", d.get("trial") or p.stem, p))
    return found


def _natural(s: str) -> list:
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", s)]


def load(path: str | Path, format: str = "auto", mapping: Mapping | str | Path | None = None,
         *, subjects: Sequence[str] | None = None, protocol: str | Sequence[str] = "MJ",
         n_samples: int | None = None) -> Dataset:
    """Read recordings in any supported format into a :class:`Dataset`.

    Parameters
    ----------
    path : path
        A dataset folder, or one recording file (one trial; with ``files.emg`` in the
        mapping, the other templates are resolved from the folder it matches from).
    format : str
        ``auto`` or a registered format name (:data:`emgdz.data.formats.REGISTRY`:
        ``quesada``, ``bids``, ``edf``, ``c3d``, ``opensim``, ``mat``).
    mapping : Mapping or path to a YAML file, optional
        Channel, unit, rate and file-naming mapping (:mod:`emgdz.data.mapping`); the
        default maps channels named like the paper's muscles and OpenSim-named columns.
    subjects : sequence of str, optional
        Subject ids to keep.
    protocol : str or sequence of str
        Public layout only: the protocol folder(s) (see :func:`load_quesada`).
    n_samples : int, optional
        Truncate each trial to its first ``n_samples`` samples.

    Returns
    -------
    Dataset
        The subjects and their trials (angles in rad, torques in N·m, EMG envelopes).

    Raises
    ------
    ValueError
        ``format`` is not ``auto`` or a registered name.
    EMGFileError
        Any bad file (named), a channel the mapping names that the file lacks, units or
        rates that contradict the mapping, streams whose time ranges do not match.
    MissingExtraError
        An optional reader is not installed (``pip install 'emgdz[io]'``).
    """
    check_option("format", format, ("auto", *formats.names()))
    mp = load_mapping(mapping) if not isinstance(mapping, Mapping) else mapping
    path = Path(path)
    if not path.exists():
        raise EMGFileError(path, "does not exist")
    fmt = formats.get_format(detect_format(path, mp) if format == "auto" else format)
    log.debug("reading %s as %s (mapping: %s)", path, fmt.name, mp.source)
    if fmt.load is not None:
        return fmt.load(path, LoadRequest(mp, mapping is not None, subjects, protocol,
                                          n_samples))
    return truncated(_load_files(path, fmt, mp, subjects), n_samples)


def _entries(path: Path, fmt: Format, mp: Mapping, subjects: Sequence[str] | None
             ) -> tuple[Path, dict[str, list[tuple[str, Path]]]]:
    """The dataset root and each kept subject's (trial name, EMG file) pairs."""
    if path.is_file():
        root = path.parent
        entries = [(mp.trials.subject, path.stem, path)]
        if mp.files.emg:  # the dataset root is the ancestor the EMG template matches from
            rx = template_regex(mp.files.emg)
            for anc in path.parents:
                m = rx.fullmatch(path.relative_to(anc).as_posix())
                if m:
                    d = m.groupdict()
                    root = anc
                    entries = [(d.get("subject") or mp.trials.subject,
                                d.get("trial") or path.stem, path)]
                    break
    else:
        root = path
        template = mp.files.emg or f"{{subject}}/{{trial}}{fmt.default_ext}"
        entries = _discover(root, template)
        if not entries:
            raise EMGFileError(root, f"no EMG files match the template {template!r}")
    by_sub: dict[str, list[tuple[str, Path]]] = {}
    for sid, trial, p in entries:
        by_sub.setdefault(sid or mp.trials.subject, []).append((trial, p))
    if subjects is not None:
        missing = set(subjects) - set(by_sub)
        if missing:
            raise EMGFileError(root, f"subject(s) {sorted(missing)} not found (found "
                               f"{sorted(by_sub)})")
        by_sub = {s: v for s, v in by_sub.items() if s in set(subjects)}
    return root, by_sub


def _load_files(path: Path, fmt: Format, mp: Mapping, subjects: Sequence[str] | None
                ) -> Dataset:
    """Read a file-by-file format: trials found by the mapping's templates."""
    root, by_sub = _entries(path, fmt, mp, subjects)
    reader = fmt.reader()
    cache: dict[Path, list[Signals]] = {}

    def groups(p: Path, own: bool) -> list[Signals]:
        if p not in cache:
            cache[p] = reader(p) if own else read_signals(p)
        return cache[p]

    out = []
    for sid in sorted(by_sub, key=_natural):
        mvc = recs = None
        if mp.files.mvc:
            mvc_paths = sorted(root.glob(_fill(mp.files.mvc, sid, "*")))
            if not mvc_paths:
                raise EMGFileError(root / _fill(mp.files.mvc, sid, "*"),
                                   f"no MVC recordings for subject {sid}")
            mvc, recs = mvc_from_files([read_signals(p) for p in mvc_paths], mvc_paths, mp)
        trials = []
        for trial, p in sorted(by_sub[sid], key=lambda e: _natural(e[0])):
            src = {"emg": (p, groups(p, True))}
            for stream in ("angle", "torque"):
                q = _stream_file(root, mp, stream, sid, trial)
                src[stream] = src["emg"] if q is None else (q, groups(q, False))
            t_mvc = mvc
            if mp.mvc_values() is not None:
                t_mvc = mvc_from_mapping(src["emg"][1], p, mp)
            trials.append(assemble_trial(src, mp, name=trial, subject=sid,
                                         mvc=_need_mvc(t_mvc, src["emg"], mp)))
        out.append(Subject(sid, {}, trials, recs or []))
    log.info("read %d subject(s), %d trial(s) from %s", len(out),
             sum(len(s.trials) for s in out), path)
    return Dataset(out, root=str(root))


def _stream_file(root: Path, mp: Mapping, stream: str, sid: str, trial: str) -> Path | None:
    """The file the mapping's ``files.<stream>`` template names for a trial (None: no
    template, the stream comes from the EMG file)."""
    tmpl = getattr(mp.files, stream)
    if tmpl is None:
        return None
    q = root / _fill(tmpl, sid, trial)
    hits = sorted(root.glob(_fill(tmpl, sid, trial))) if "*" in tmpl else [q]
    if len(hits) != 1 or not hits[0].is_file():
        raise EMGFileError(q, f"{stream} file of trial {sid}/{trial} (template "
                           f"{tmpl!r}) is missing" if not hits or not
                           hits[0].is_file() else f"{stream} template {tmpl!r} "
                           f"matches {len(hits)} files for trial {sid}/{trial}")
    return hits[0]


def _need_mvc(mvc, emg_src: tuple[Path, list[Signals]], mp: Mapping):
    """The MVC for raw EMG, or an error saying how to give one."""
    if mvc is not None or mp.emg.mvc == "none":
        return mvc
    path, groups = emg_src
    grp, _ = find_channels(groups, [lab for _, lab in mp.emg.channels], "emg", path)
    _, fs = grp.timestamps(mp.emg.fs, "emg", mp.source)
    if emg_kind(mp, fs) == "envelope":
        return None
    raise EMGFileError(path, "raw EMG needs MVC normalisation: give files.mvc (MVC "
                       "recordings) or emg.mvc (per-muscle peaks) in the mapping, or "
                       "emg.mvc: none to keep envelopes in the recording's units")


def convert(src: str | Path, to: str, out: str | Path, *, format: str = "auto",
            mapping: Mapping | str | Path | None = None, protocol: str = "all") -> Path:
    """Read ``src`` (any format) and write it with the writer of format ``to``.

    Refuses a non-empty ``out`` folder, so that nothing is mixed with older files; the
    folder appears only once it is complete.

    Parameters
    ----------
    src : str or Path
        A dataset folder or recording file, as for :func:`load`.
    to : str
        A registered format with a writer: ``quesada`` (the public layout) or ``bids``.
    out : str or Path
        The output folder (absent or empty).
    format, mapping, protocol
        How ``src`` is read (see :func:`load`).

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    ValueError
        ``to`` names no format with a writer.
    EMGFileError
        ``out`` is not empty, or ``src`` cannot be read.
    """
    check_option("to", to, formats.writers())
    write = formats.get_format(to).writer()
    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise EMGFileError(out, "output folder exists and is not empty")
    ds = load(src, format=format, mapping=mapping, protocol=protocol)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        write(ds, tmp / "d")
        if out.exists():
            out.rmdir()
        (tmp / "d").rename(out)  # nothing half-written: the folder appears complete
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    log.info("wrote %d subject(s) as %s to %s", len(ds), to, out)
    return out


__all__ = ["FORMATS", "convert", "detect_format", "load", "read_signals", "template_regex"]
