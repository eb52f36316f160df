"""Run directories (DESIGN.md, "Run directories").

``runs/<experiment>/<run_id>/`` holds ``config.yaml`` (fully resolved), ``env.json``
(versions, git commit, seed, device), ``metrics.json``, tables, ``figures/``, ``log.txt``
and checkpoints. Every write is atomic: a temp file in the same folder, fsync, a rename,
then an fsync of the folder; files get the mode the umask gives (0644 under umask 022).
A run folder is created with ``mkdir`` (never shared: a collision retries with a suffix)
and gets a ``done`` marker last; :func:`require_complete` refuses a run without it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as _dt
import json
import logging
import os
import platform
import re
import secrets
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import yaml

log = logging.getLogger("emgdz")

#: The marker a run folder gets last, once everything in it is written.
DONE = "done"


def _jsonable(obj: Any) -> Any:
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return _jsonable(dataclasses.asdict(obj))
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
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
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            if hasattr(os, "fchmod"):              # not on Windows
                os.fchmod(fh.fileno(), 0o666 & ~_umask())
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    fsync_dir(path.parent)
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode())


def write_json(path: str | Path, obj: Any) -> Path:
    return atomic_write_text(path, json.dumps(_jsonable(obj), indent=2, sort_keys=False) + "\n")


def write_yaml(path: str | Path, obj: Any) -> Path:
    return atomic_write_text(path, yaml.safe_dump(_jsonable(obj), sort_keys=False))


def write_table(df, path_stem: str | Path, *, parquet: bool = True) -> list[Path]:
    """Write a DataFrame as ``<stem>.csv`` (and ``<stem>.parquet`` when pyarrow is there)."""
    stem = Path(path_stem)
    out = [atomic_write_text(stem.with_suffix(".csv"), df.to_csv(index=False))]
    if parquet:
        try:
            import io

            buf = io.BytesIO()
            df.to_parquet(buf, index=False)
            out.append(atomic_write_bytes(stem.with_suffix(".parquet"), buf.getvalue()))
        except ImportError:
            log.warning("pyarrow is not installed: %s written as CSV only", stem.name)
    return out


def git_commit() -> str | None:
    """The current git commit of the emgdz source tree, or None outside a checkout."""
    try:
        here = Path(__file__).resolve().parent
        res = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True,
                             text=True, timeout=5)
        if res.returncode != 0:
            return None
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=here, capture_output=True, text=True, timeout=5).stdout
        return res.stdout.strip() + ("-dirty" if dirty.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return None


def environment(seed: int | None = None) -> dict[str, Any]:
    """Versions, git commit, seed, device and thread count, for ``env.json``."""
    import importlib.metadata as md

    versions = {}
    for pkg in ("emgdz", "numpy", "scipy", "pandas", "torch", "pin", "example-robot-data",
                "matplotlib", "typer", "safetensors"):
        try:
            versions[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            versions[pkg] = None
    try:
        import torch

        threads = torch.get_num_threads()
        device = "cuda" if torch.cuda.is_available() else "cpu"
    except ImportError:  # pragma: no cover
        threads, device = None, "cpu"
    return {
        "python": platform.python_version(), "platform": platform.platform(),
        "versions": versions, "git_commit": git_commit(), "seed": seed,
        "device": device, "torch_threads": threads, "cpu_count": os.cpu_count(),
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }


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
    import shutil

    parent = Path(parent)
    removed = []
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
    from emgdz.data.errors import EMGFileError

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
    from emgdz.data.errors import EMGFileError

    path = Path(path)
    if not path.is_dir():
        raise EMGFileError(path, "run folder does not exist")
    if not (path / DONE).is_file():
        raise EMGFileError(path, f"run is incomplete: no {DONE!r} marker (it was "
                           "interrupted, failed or is still running); rerun it")
    return path



def _sha256(path: Path) -> str:
    import hashlib

    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def render_figure(folder, name: str, draw, args=(), kwargs=None) -> None:
    """Draw ``draw(*args, **kwargs)`` and write ``<folder>/figures/<name>.png`` (300 dpi)
    and ``.pdf`` atomically (:func:`emgdz.plots.style.render`); used by
    :meth:`RunDir.figures`, in this process or in a worker."""
    import matplotlib.pyplot as plt

    from emgdz.plots.style import render

    fig = draw(*args, **(kwargs or {}))
    try:
        for ext in ("png", "pdf"):
            path = Path(folder) / "figures" / f"{name}.{ext}"
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(path, render(fig, ext))
    finally:
        plt.close(fig)


def _figure_key(draw, args, kwargs) -> str:
    """The digest of a figure's inputs and of the code that draws it (RunDir.figure): the
    source of every module of :mod:`emgdz.plots` and of ``draw``'s own module."""
    import inspect
    import sys

    import matplotlib

    import emgdz.plots
    from emgdz import __version__
    from emgdz.digest import digest

    files = sorted(Path(emgdz.plots.__file__).parent.glob("*.py"))
    mod = sys.modules.get(getattr(draw, "__module__", "") or "")
    try:
        own = inspect.getsourcefile(mod) if mod is not None else None
    except TypeError:                       # a built-in module
        own = None
    if own and Path(own) not in files:
        files.append(Path(own))
    sources = [(f.name, f.read_bytes()) for f in files if f.is_file()]
    name = f"{getattr(draw, '__module__', '')}.{getattr(draw, '__qualname__', repr(draw))}"
    return digest(name, sources, __version__, matplotlib.__version__, list(args), kwargs)


def _slug(part: Any) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", str(part)).strip("_.") or "x"


class RunDir:
    """A run directory: ``<root>/<experiment>/<run_id>/``.

    Parameters
    ----------
    path : path
        The run folder (created).
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.mkdir(parents=True, exist_ok=True)
        self._handler: logging.Handler | None = None

    @classmethod
    def create(cls, root: str | Path, experiment: str, *, run_id: str | None = None,
               config: Any = None, seed: int | None = None, command: str | None = None,
               subject: str | None = None, model: str | None = None) -> RunDir:
        """Make a new run folder, write ``config.yaml`` and ``env.json``, start ``log.txt``.

        Without ``run_id`` the folder is ``<time>-<command>-<subject>-<model>`` (the parts
        given; ``command`` defaults to ``experiment``), made with ``mkdir`` without
        ``exist_ok``: when another process made that name first, ``-1``, ``-2``... is
        appended, so two runs never share a folder. With ``run_id`` (a resumable run keyed
        by its settings) an existing folder is reused and its ``done`` marker removed until
        :meth:`finish`.
        """
        parent = Path(root) / experiment
        check_output(root, option="root of run directories")
        parent.mkdir(parents=True, exist_ok=True)
        if run_id is None:
            stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
            base = "-".join(_slug(p) for p in (stamp, command or experiment, subject, model)
                            if p)
            for i in range(10_000):
                path = parent / (base if i == 0 else f"{base}-{i}")
                try:
                    path.mkdir()
                except FileExistsError:
                    continue
                break
            else:  # pragma: no cover
                raise FileExistsError(f"{parent}: no free run folder name for {base}")
            fsync_dir(parent)
        else:
            path = parent / _slug(run_id)
            path.mkdir(exist_ok=True)
            with contextlib.suppress(FileNotFoundError):
                (path / DONE).unlink()
        run = cls(path)
        if config is not None:
            write_yaml(run.path / "config.yaml", config)
        write_json(run.path / "env.json", environment(seed))
        run.start_log()
        return run

    def finish(self) -> Path:
        """Close the log and write the ``done`` marker, last: the run is complete."""
        self.close()
        return write_json(self.path / DONE, {
            "finished": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")})

    @property
    def complete(self) -> bool:
        return (self.path / DONE).is_file()

    def file(self, name: str) -> Path:
        p = self.path / name
        p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def write_json(self, name: str, obj: Any) -> Path:
        return write_json(self.file(name), obj)

    def write_table(self, df, name: str) -> list[Path]:
        return write_table(df, self.file(name))

    def save_figure(self, fig, name: str) -> list[Path]:
        """Save a matplotlib figure as ``figures/<name>.pdf`` (vector) and ``.png`` (300 dpi,
        :func:`emgdz.plots.style.render`)."""
        from emgdz.plots.style import render

        return [atomic_write_bytes(self.file(f"figures/{name}.{ext}"), render(fig, ext))
                for ext in ("png", "pdf")]

    def figure(self, name: str, draw, *args, **kwargs) -> bool:
        """Save ``draw(*args, **kwargs)`` as :meth:`save_figure` does, unless this run
        already saved ``name`` from the same inputs; return whether it was drawn.

        The inputs' digest (:func:`emgdz.digest.digest` of the arguments, ``draw``'s name,
        the source of :mod:`emgdz.plots` and of ``draw``'s module, and the emgdz and
        matplotlib versions) is stored with the SHA-256 of the PNG and PDF in
        ``.figures/<name>.json``, written after them. A figure is redrawn when that record
        is missing or different, or when either file is missing or no longer matches it.
        """
        return self.figures([(name, draw, args, kwargs)]) == [True]

    def figures(self, specs, executor=None) -> list[bool]:
        """:meth:`figure` for several ``(name, draw, args, kwargs)``; with ``executor`` (a
        :class:`concurrent.futures.Executor`, e.g. the run's process pool) the figures that
        must be redrawn are drawn and rendered there in parallel. The files and records
        are those :meth:`figure` writes, whatever the executor. Returns, per figure,
        whether it was drawn."""
        todo = []
        for name, draw, args, kwargs in specs:
            key = _figure_key(draw, args, kwargs)
            if self._figure_current(name, key):
                log.debug("figure %s: inputs unchanged, not redrawn", name)
            else:
                todo.append((name, draw, args, kwargs, key))
        if executor is None or len(todo) < 2:
            for name, draw, args, kwargs, _ in todo:
                render_figure(self.path, name, draw, args, kwargs)
        else:
            futures = [executor.submit(render_figure, self.path, name, draw, args, kwargs)
                       for name, draw, args, kwargs, _ in todo]
            for f in futures:
                f.result()
        for name, _, _, _, key in todo:
            files = [self.path / "figures" / f"{name}.{ext}" for ext in ("png", "pdf")]
            write_json(self.file(f".figures/{name}.json"),
                       {"inputs": key, **{f.suffix[1:]: _sha256(f) for f in files}})
        drawn = {t[0] for t in todo}
        return [spec[0] in drawn for spec in specs]

    def _figure_current(self, name: str, key: str) -> bool:
        """Whether ``figures/<name>`` was saved from inputs of digest ``key`` and both of
        its files are still what was saved."""
        files = [self.path / "figures" / f"{name}.{ext}" for ext in ("png", "pdf")]
        try:
            old = json.loads((self.path / ".figures" / f"{name}.json").read_text())
            return old.get("inputs") == key and all(
                f.is_file() and _sha256(f) == old.get(f.suffix[1:]) for f in files)
        except (OSError, ValueError, AttributeError):
            return False

    def start_log(self) -> None:
        """Copy the package logger's records (INFO and up) to ``log.txt``."""
        if self._handler is not None:
            return
        h = logging.FileHandler(self.path / "log.txt")
        h.setLevel(logging.INFO)
        h.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
        lg = logging.getLogger("emgdz")
        lg.addHandler(h)
        if lg.level == logging.NOTSET or lg.level > logging.INFO:
            lg.setLevel(logging.INFO)
        self._handler = h

    def close(self) -> None:
        if self._handler is not None:
            logging.getLogger("emgdz").removeHandler(self._handler)
            self._handler.close()
            self._handler = None

    def __enter__(self) -> RunDir:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"RunDir({str(self.path)!r})"
