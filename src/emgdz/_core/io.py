"""Atomic file I/O, output-path checks and locks: the write mechanics of every layer.

Every write is atomic: a temp file in the same folder, fsync, a rename, then an fsync of
the folder; files get the mode the umask gives (0644 under umask 022). A run folder gets a
``done`` marker last (:data:`DONE`); :func:`require_complete` refuses one without it.
Run folders themselves are :class:`emgdz.runs.RunDir`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import logging
import os
import platform
import re
import secrets
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from emgdz._core.errors import EMGFileError

log = logging.getLogger("emgdz")

#: The marker a run folder gets last, once everything in it is written.
DONE = "done"
#: The marker a run folder gets when it failed after it was created (its one-line reason).
FAILED = "failed"


def jsonable(obj: Any) -> Any:
    """``obj`` made JSON-safe: dataclasses, numpy values and paths converted, non-finite
    floats as None / "inf" / "-inf"."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return jsonable(dataclasses.asdict(obj))
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        return None if np.isnan(obj) else ("inf" if obj > 0 else "-inf")
    if isinstance(obj, Path):
        return str(obj)
    return obj


def _umask() -> int:
    """The process umask, read without changing it where the OS allows (Linux)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    old = os.umask(0o022)       # elsewhere: the classic set-and-restore
    os.umask(old)
    return old


def fsync_dir(path: str | Path) -> None:
    """fsync a folder so a rename inside it survives a crash (no-op where unsupported)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically.

    A temp file in the same folder gets the mode a plain ``open`` would give (0666 less
    the umask), is written and fsynced, renamed over ``path``, and the folder is fsynced.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise _named(exc, path) from None
    try:
        with os.fdopen(fd, "wb") as fh:
            if hasattr(os, "fchmod"):              # not on Windows
                os.fchmod(fh.fileno(), 0o666 & ~_umask())
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise _named(exc, path) from None
        raise
    fsync_dir(path.parent)
    return path


def _named(exc: OSError, path: Path) -> OSError:
    """``exc`` as an ``OSError`` of the same class and errno naming ``path``, the file the
    caller asked for (not the temp file beside it, nor none: ``os.write`` names no file)."""
    if exc.errno is None:
        return exc
    return type(exc)(exc.errno, exc.strerror or os.strerror(exc.errno), str(path))


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode())


def write_json(path: str | Path, obj: Any) -> Path:
    return atomic_write_text(path, json.dumps(jsonable(obj), indent=2, sort_keys=False) + "\n")


def write_yaml(path: str | Path, obj: Any) -> Path:
    return atomic_write_text(path, yaml.safe_dump(jsonable(obj), sort_keys=False))


def write_table(df, path_stem: str | Path, *, parquet: bool = True) -> list[Path]:
    """Write a DataFrame as ``<stem>.csv`` (and ``<stem>.parquet`` when pyarrow is there)."""
    stem = Path(path_stem)
    out = [atomic_write_text(stem.with_suffix(".csv"), df.to_csv(index=False))]
    if parquet:
        try:
            buf = io.BytesIO()
            df.to_parquet(buf, index=False)
            out.append(atomic_write_bytes(stem.with_suffix(".parquet"), buf.getvalue()))
        except ImportError:
            log.warning("pyarrow is not installed: %s written as CSV only", stem.name)
    return out


def pid_alive(pid: int) -> bool:
    """Whether a process with this id runs on this machine."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError:
        return False
    return True


def remove_stale(parent: str | Path, pattern: str) -> list[Path]:
    """Remove entries of ``parent`` whose name matches ``pattern`` (a regex with a group
    ``pid``) and whose process is gone: temporaries left by a killed writer."""

    parent = Path(parent)
    removed: list[Path] = []
    if not parent.is_dir():
        return removed
    rx = re.compile(pattern)
    for p in parent.iterdir():
        m = rx.fullmatch(p.name)
        if not m or pid_alive(int(m.group("pid"))):
            continue
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        else:
            with contextlib.suppress(FileNotFoundError):
                p.unlink()
        log.info("removed %s, left by a killed process", p)
        removed.append(p)
    return removed


@contextlib.contextmanager
def exclusive_lock(lock: str | Path, what: str):
    """Hold ``lock`` (created with ``O_EXCL``) for the block; a second writer is refused.

    A lock whose process is gone (same machine) is stale and taken over. ``what`` names
    the protected output in the error.
    """
    lock = Path(lock)
    lock.parent.mkdir(parents=True, exist_ok=True)
    host = platform.node()
    # the lock appears with its content in one step (a hard link of a written file): a
    # second writer never reads an empty lock and mistakes it for a stale one
    mine = lock.with_name(f"{lock.name}.{os.getpid()}-{secrets.token_hex(4)}")
    mine.write_text(f"{os.getpid()} {host}\n")
    for _ in range(2):
        try:
            os.link(mine, lock)
        except FileExistsError:
            try:
                pid_s, _, lock_host = lock.read_text().partition(" ")
                pid = int(pid_s)
            except (OSError, ValueError):
                pid, lock_host = -1, host
            if lock_host.strip() == host and not pid_alive(pid):
                log.warning("removing the stale lock %s (process %d is gone)", lock, pid)
                with contextlib.suppress(FileNotFoundError):
                    lock.unlink()
                continue
            mine.unlink()
            raise EMGFileError(what, f"another process (pid {pid} on {lock_host.strip()}) is "
                               f"writing it (lock {lock}); wait for it, or remove the lock "
                               "if that process no longer runs") from None
        break
    else:  # pragma: no cover - a third process raced us twice
        mine.unlink()
        raise EMGFileError(what, f"could not take the lock {lock}")
    mine.unlink()
    try:
        yield lock
    finally:
        with contextlib.suppress(FileNotFoundError):
            lock.unlink()


def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def check_output(out: str | Path, *, expect: str = "dir", inputs=(),
                 option: str = "--out") -> Path:
    """Refuse an output path that would overwrite an input or is the wrong kind of path.

    Parameters
    ----------
    out : path
        The output folder (``expect="dir"``) or file (``expect="file"``).
    inputs : sequence of path
        Input folders (``out`` may not be inside one) and files (``out`` may not be one).
    option : str
        The option's name, for the message.

    Raises
    ------
    ValueError
        One line naming the option, the path and the reason.
    """
    out = Path(out)
    real = out.resolve()
    for inp in inputs:
        if inp is None:
            continue
        inp_real = Path(inp).resolve()
        if inp_real.is_dir() and (real == inp_real or inp_real in real.parents):
            raise ValueError(f"{option} ({out}) is inside the input {inp}; outputs must go "
                             "elsewhere (they would change or break the input)")
        if real == inp_real:
            raise ValueError(f"{option} ({out}) is the input file {inp}; it would be "
                             "overwritten")
    if expect == "dir" and out.exists() and not out.is_dir():
        raise ValueError(f"{option} ({out}) is an existing file; a folder is expected")
    if expect == "file" and out.is_dir():
        raise ValueError(f"{option} ({out}) is a folder; a file name is expected (e.g. "
                         f"{out / 'predictions.csv'})")
    anc = _nearest_existing(out.parent if expect == "file" else out)
    if anc.exists() and not anc.is_dir():
        raise ValueError(f"{option} ({out}): {anc} is a file, not a folder")
    return out


def require_complete(path: str | Path) -> Path:
    """Refuse a run folder without its ``done`` marker (interrupted or still running)."""
    path = Path(path)
    if not path.is_dir():
        raise EMGFileError(path, "run folder does not exist")
    if not (path / DONE).is_file():
        raise EMGFileError(path, f"run is incomplete: no {DONE!r} marker (it was "
                           "interrupted, failed or is still running); rerun it")
    return path
