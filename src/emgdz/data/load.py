"""``emgdz.data.load``: one entry point for every supported recording format.

Formats: ``quesada`` (the public layout, :func:`emgdz.data.load_quesada`), ``bids``
(BIDS-EMG + BIDS-Motion), ``edf`` (EDF/EDF+/BDF), ``c3d``, ``opensim`` (``.sto``/``.mot``)
and ``mat`` (MATLAB v5/v7 and v7.3). ``format="auto"`` decides from the path: a folder
with ``dataset_description.json`` is BIDS, one with ``S1/``-style subject folders is the
public layout, otherwise the extension of the EMG files (``files.emg`` in the mapping, or
the only recording extension present) picks the reader.

Files of a trial are grouped by the mapping's templates (``files.emg``, ``files.angle``,
``files.torque``, ``files.mvc``): ``{subject}`` and ``{trial}`` match one path component
part each, ``*`` anything within a component. The EMG template finds the trials; the other
templates, filled with the trial's subject and name, must name existing files (a stream
without a template comes from the EMG file).
"""

from __future__ import annotations

import logging
import re
from collections.abc import Callable, Sequence
from pathlib import Path

from emgdz._core.errors import EMGFileError
from emgdz.data.mapping import Mapping, load_mapping
from emgdz.data.schema import Dataset, Subject
from emgdz.data.signals import Signals, assemble_trial, mvc_from_files, mvc_from_mapping

log = logging.getLogger("emgdz")

FORMATS = ("auto", "quesada", "bids", "edf", "c3d", "opensim", "mat")
_EXT = {".edf": "edf", ".bdf": "edf", ".c3d": "c3d", ".sto": "opensim", ".mot": "opensim",
        ".mat": "mat"}
_DEFAULT_EXT = {"edf": ".edf", "c3d": ".c3d", "opensim": ".sto", "mat": ".mat"}


def _reader(fmt: str) -> Callable[[Path], list[Signals]]:
    if fmt == "edf":
        from emgdz.data.formats.edf import read_edf
        return read_edf
    if fmt == "c3d":
        from emgdz.data.formats.c3d import read_c3d
        return read_c3d
    if fmt == "opensim":
        from emgdz.data.formats.opensim import read_opensim
        return read_opensim
    if fmt == "mat":
        from emgdz.data.formats.matlab import read_mat
        return read_mat
    raise ValueError(f"format {fmt!r} has no single-file reader")


def read_signals(path: Path) -> list[Signals]:
    """Read one recording file by its extension."""
    fmt = _EXT.get(path.suffix.lower())
    if fmt is None:
        raise EMGFileError(path, f"unknown recording extension {path.suffix!r}; known: "
                           f"{sorted(_EXT)}")
    return _reader(fmt)(path)


def detect_format(path: str | Path, mapping: Mapping | None = None) -> str:
    """The format ``load(path, format="auto")`` would use."""
    path = Path(path)
    if path.is_file():
        fmt = _EXT.get(path.suffix.lower())
        if fmt is None:
            raise EMGFileError(path, f"cannot tell the format of {path.name!r}; pass --format")
        return fmt
    if not path.is_dir():
        raise EMGFileError(path, "does not exist")
    if (path / "dataset_description.json").is_file():
        return "bids"
    if any(p.is_dir() and re.fullmatch(r"S\d+", p.name) and
           any(c.is_dir() and c.name != "MVC" for c in p.iterdir()) for p in path.iterdir()):
        if not (mapping and mapping.files.emg):
            return "quesada"
    if mapping and mapping.files.emg:
        fmt = _EXT.get(Path(mapping.files.emg).suffix.lower())
        if fmt:
            return fmt
    exts = {p.suffix.lower() for p in path.rglob("*") if p.suffix.lower() in _EXT}
    fmts = {_EXT[e] for e in exts}
    if len(fmts) > 1:
        fmts.discard("opensim")  # OpenSim tables accompany EMG files of another format
    if len(fmts) == 1:
        return fmts.pop()
    if not exts and next(path.rglob("emgFilt.csv"), None) is not None:
        return "quesada"          # a part of a public-layout dataset: its reader says which
    raise EMGFileError(path, f"cannot tell the format (recording files: {sorted(exts) or 'none'})"
                       f"; pass --format or files.emg in the mapping")


def template_regex(template: str) -> re.Pattern:
    """A template (``{subject}/{trial}_emg.edf``, ``*``) as a regex with named groups."""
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
        One of ``auto``, ``quesada``, ``bids``, ``edf``, ``c3d``, ``opensim``, ``mat``.
    mapping : Mapping or path to a YAML file, optional
        Channel, unit, rate and file-naming mapping (:mod:`emgdz.data.mapping`); the
        default maps channels named like the paper's muscles and OpenSim-named columns.
    subjects : sequence of str, optional
        Subject ids to keep.
    protocol : str or sequence of str
        Public layout only: the protocol folder(s) (see :func:`load_quesada`).
    n_samples : int, optional
        Truncate each trial to its first ``n_samples`` samples.

    Raises
    ------
    EMGFileError
        Any bad file (named), a channel the mapping names that the file lacks, units or
        rates that contradict the mapping, streams whose time ranges do not match.
    MissingExtraError
        An optional reader is not installed (``pip install 'emgdz[io]'``).
    """
    from emgdz._core.validation import check_option

    check_option("format", format, FORMATS)
    mp = load_mapping(mapping) if not isinstance(mapping, Mapping) else mapping
    path = Path(path)
    if not path.exists():
        raise EMGFileError(path, "does not exist")
    fmt = detect_format(path, mp) if format == "auto" else format
    log.debug("reading %s as %s (mapping: %s)", path, fmt, mp.source)
    if fmt == "quesada":
        from emgdz.data.quesada import load_quesada

        kw = {}
        if mapping is not None:
            kw = {"muscles": mp.muscles, "joints": mp.joint_names}
        return load_quesada(path, protocol=protocol, subjects=subjects, n_samples=n_samples,
                            **kw)
    if fmt == "bids":
        from emgdz.data.formats.bids import load_bids

        ds = load_bids(path, mp, subjects=subjects)
    else:
        ds = _load_files(path, fmt, mp, subjects)
    if n_samples is not None:
        for s in ds:
            s.trials[:] = [t.truncate(int(n_samples)) for t in s.trials]
    return ds


def _load_files(path: Path, fmt: str, mp: Mapping, subjects) -> Dataset:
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
        template = mp.files.emg or f"{{subject}}/{{trial}}{_DEFAULT_EXT[fmt]}"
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
    reader = _reader(fmt)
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
                tmpl = getattr(mp.files, stream)
                if tmpl is None:
                    src[stream] = src["emg"]
                    continue
                q = root / _fill(tmpl, sid, trial)
                hits = sorted(root.glob(_fill(tmpl, sid, trial))) if "*" in tmpl else [q]
                if len(hits) != 1 or not hits[0].is_file():
                    raise EMGFileError(q, f"{stream} file of trial {sid}/{trial} (template "
                                       f"{tmpl!r}) is missing" if not hits or not
                                       hits[0].is_file() else f"{stream} template {tmpl!r} "
                                       f"matches {len(hits)} files for trial {sid}/{trial}")
                src[stream] = (hits[0], groups(hits[0], False))
            t_mvc = mvc
            if mp.mvc_values() is not None:
                t_mvc = mvc_from_mapping(src["emg"][1], p, mp)
            trials.append(assemble_trial(src, mp, name=trial, subject=sid,
                                         mvc=_need_mvc(t_mvc, src["emg"], mp)))
        out.append(Subject(sid, {}, trials, recs or []))
    log.info("read %d subject(s), %d trial(s) from %s", len(out),
             sum(len(s.trials) for s in out), path)
    return Dataset(out, root=str(root))


def _need_mvc(mvc, emg_src: tuple[Path, list[Signals]], mp: Mapping):
    """The MVC for raw EMG, or an error saying how to give one."""
    from emgdz.data.signals import emg_kind, find_channels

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
    """Read ``src`` (any format) and write it as ``quesada`` (the public layout) or ``bids``.

    Refuses a non-empty ``out`` folder, so that nothing is mixed with older files.
    """
    from emgdz._core.validation import check_option

    check_option("to", to, ("quesada", "bids"))
    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise EMGFileError(out, "output folder exists and is not empty")
    ds = load(src, format=format, mapping=mapping, protocol=protocol)
    import shutil
    import tempfile

    from emgdz.data.formats.bids import write_bids
    from emgdz.data.quesada import write_quesada

    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        (write_quesada if to == "quesada" else write_bids)(ds, tmp / "d")
        if out.exists():
            out.rmdir()
        (tmp / "d").rename(out)  # nothing half-written: the folder appears complete
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    log.info("wrote %d subject(s) as %s to %s", len(ds), to, out)
    return out


__all__ = ["FORMATS", "convert", "detect_format", "load", "read_signals", "template_regex"]
