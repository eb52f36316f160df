"""Run directories (DESIGN.md, "Run directories").

``runs/<experiment>/<run_id>/`` holds ``config.yaml`` (fully resolved), ``env.json``
(versions, git commit, seed, device), ``metrics.json``, tables, ``figures/``, ``log.txt``
and checkpoints. Every write is atomic: a temp file in the same folder, fsync, a rename,
then an fsync of the folder; files get the mode the umask gives (0644 under umask 022).
A run folder is created with ``mkdir`` (never shared: a collision retries with a suffix)
and gets a ``done`` marker last; :func:`emgdz._core.io.require_complete` refuses a run
without it. An error after the folder is made (bad data found late, a full disk, an
interrupt) leaves a ``failed`` marker with its one-line reason instead (:meth:`RunDir.fail`).
The write mechanics are in :mod:`emgdz._core.io`.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import hashlib
import importlib.metadata as md
import inspect
import json
import logging
import os
import platform
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import emgdz.plots
from emgdz import __version__
from emgdz._core.io import (
    DONE,
    FAILED,
    atomic_write_text,
    check_output,
    fsync_dir,
    write_json,
    write_table,
    write_yaml,
)
from emgdz.plots.style import save

log = logging.getLogger("emgdz")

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
    """Versions, git commit, seed, device and thread count, for ``env.json``.

    Parameters
    ----------
    seed : int, optional
        The run's seed, recorded as is (``None``: none given).

    Returns
    -------
    dict
        ``python``, ``platform``, ``versions`` (per package, ``None`` when not installed),
        ``git_commit`` (:func:`git_commit`), ``seed``, ``device`` (``"cuda"`` or ``"cpu"``),
        ``torch_threads``, ``cpu_count`` and ``created`` (UTC, ISO 8601).
    """

    versions: dict[str, str | None] = {}
    for pkg in ("emgdz", "numpy", "scipy", "pandas", "torch", "pin", "example-robot-data",
                "matplotlib", "typer", "safetensors"):
        try:
            versions[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            versions[pkg] = None
    try:
        import torch  # lazy: optional dependency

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


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def render_figure(folder, name: str, draw, args=(), kwargs=None) -> None:
    """Draw ``draw(*args, **kwargs)`` and write ``<folder>/figures/<name>.png`` (300 dpi)
    and ``.pdf`` atomically (:func:`emgdz.plots.style.save`: laid out once); used by
    :meth:`RunDir.figures`, in this process or in a worker.

    Parameters
    ----------
    folder : path-like
        The run folder (``figures/`` is created under it).
    name : str
        The figure's file stem.
    draw : callable
        Returns a matplotlib figure; the figure is closed afterwards.
    args : tuple
        Positional arguments of ``draw`` (default none).
    kwargs : dict, optional
        Keyword arguments of ``draw`` (default none).
    """
    import matplotlib.pyplot as plt  # lazy: matplotlib (importing this module does not load it)

    fig = draw(*args, **(kwargs or {}))
    try:
        save(fig, Path(folder) / "figures" / name, ("png", "pdf"))
    finally:
        plt.close(fig)


def _figure_key(draw, args, kwargs) -> str:
    """The digest of a figure's inputs and of the code that draws it (RunDir.figure): the
    source of every module of :mod:`emgdz.plots` and of ``draw``'s own module."""

    import matplotlib  # lazy: matplotlib (importing this module does not load it)

    # lazy: pandas, pyarrow (importing this module does not load it)
    from emgdz._core.digest import digest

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
        self._fresh = False             # made by create() for this run alone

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

        Parameters
        ----------
        root : path-like
            The root of run directories; the run goes under ``<root>/<experiment>/``.
        experiment : str
            The experiment's name (the parent folder).
        run_id : str, optional
            A fixed folder name (made filesystem-safe); ``None`` (default) makes a fresh,
            time-stamped one.
        config : object, optional
            The fully resolved settings, written as ``config.yaml`` (not written when ``None``).
        seed : int, optional
            Recorded in ``env.json`` (:func:`environment`).
        command, subject, model : str, optional
            Parts of the time-stamped folder name (the parts given).

        Returns
        -------
        RunDir

        Raises
        ------
        ValueError
            When ``root`` is an existing file or cannot be written
            (:func:`emgdz._core.io.check_output`).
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
            for marker in (DONE, FAILED):
                with contextlib.suppress(FileNotFoundError):
                    (path / marker).unlink()
        run = cls(path)
        run._fresh = run_id is None
        try:
            if config is not None:
                write_yaml(run.path / "config.yaml", config)
            write_json(run.path / "env.json", environment(seed))
            run.start_log()
        except BaseException as exc:            # e.g. a full disk: never an unmarked run
            run.fail(exc)
            raise
        return run

    def finish(self) -> Path:
        """Close the log and write the ``done`` marker, last: the run is complete."""
        self.close()
        return write_json(self.path / DONE, {
            "finished": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")})

    def fail(self, reason: str | BaseException) -> Path | None:
        """Close the log and mark the run visibly failed: a ``failed`` marker holding the
        one-line ``reason`` (:data:`emgdz._core.io.FAILED`), so a folder left by an error
        never looks like an unfinished run. Best effort: when even the marker cannot be
        written (a full disk), the folder is left as it is, without ``done``.

        Parameters
        ----------
        reason : str or BaseException
            Why the run failed (one line; whitespace is collapsed; an exception gives its
            message, or its class name when it has none). On a full disk, where the
            reason cannot be written, an empty marker is tried; a fresh folder of
            :meth:`create` where even that fails is removed.

        Returns
        -------
        pathlib.Path or None
            The marker written, or ``None`` when none could be written.
        """
        self.close()
        if isinstance(reason, BaseException):
            reason = str(reason) or type(reason).__name__
        line = " ".join(str(reason).split()) or "failed"
        marker = self.path / FAILED
        try:
            return atomic_write_text(marker, line + "\n")
        except OSError:
            pass
        try:                    # an empty file needs an inode, no data block
            marker.touch()
            return marker
        except OSError:
            if self._fresh:
                shutil.rmtree(self.path, ignore_errors=True)
            return None

    @property
    def complete(self) -> bool:
        return (self.path / DONE).is_file()

    def file(self, name: str) -> Path:
        """The path of ``name`` in the run folder, its parent folders created.

        Parameters
        ----------
        name : str
            A path relative to the run folder, e.g. ``"tables/rows"``.

        Returns
        -------
        pathlib.Path
        """
        p = self.path / name
        p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def write_json(self, name: str, obj: Any) -> Path:
        """Write ``obj`` as JSON to ``name`` in the run folder, atomically.

        Parameters
        ----------
        name : str
            A path relative to the run folder, e.g. ``"metrics.json"``.
        obj : object
            JSON-able after :func:`emgdz._core.io.jsonable` (numpy values, paths, dataclasses).

        Returns
        -------
        pathlib.Path
            The file written.
        """
        return write_json(self.file(name), obj)

    def write_table(self, df, name: str) -> list[Path]:
        """Write ``df`` as ``<name>.csv`` (and ``<name>.parquet`` when pyarrow is there) in the run
        folder (:func:`emgdz._core.io.write_table`).

        Parameters
        ----------
        df : pandas.DataFrame
            The table (written without its index).
        name : str
            The files' stem relative to the run folder, e.g. ``"tables/guarantee"``.

        Returns
        -------
        list of pathlib.Path
            The files written.
        """
        return write_table(df, self.file(name))

    def save_figure(self, fig, name: str) -> list[Path]:
        """Save a matplotlib figure as ``figures/<name>.pdf`` (vector) and ``.png`` (300 dpi,
        :func:`emgdz.plots.style.save`).

        Parameters
        ----------
        fig : matplotlib.figure.Figure
            The figure (left open).
        name : str
            The files' stem under ``figures/``.

        Returns
        -------
        list of pathlib.Path
            The PNG and the PDF.
        """

        return save(fig, self.path / "figures" / name, ("png", "pdf"))

    def figure(self, name: str, draw, *args, **kwargs) -> bool:
        """Save ``draw(*args, **kwargs)`` as :meth:`save_figure` does, unless this run
        already saved ``name`` from the same inputs; return whether it was drawn.

        The inputs' digest (:func:`emgdz._core.digest.digest` of the arguments, ``draw``'s name,
        the source of :mod:`emgdz.plots` and of ``draw``'s module, and the emgdz and
        matplotlib versions) is stored with the SHA-256 of the PNG and PDF in
        ``.figures/<name>.json``, written after them. A figure is redrawn when that record
        is missing or different, or when either file is missing or no longer matches it.

        Parameters
        ----------
        name : str
            The files' stem under ``figures/``.
        draw : callable
            Returns a matplotlib figure (closed after rendering).
        *args, **kwargs
            Its arguments (part of the digest).

        Returns
        -------
        bool
            Whether the figure was drawn.
        """
        return self.figures([(name, draw, args, kwargs)]) == [True]

    def figures(self, specs, executor=None) -> list[bool]:
        """:meth:`figure` for several ``(name, draw, args, kwargs)``; with ``executor`` (a
        :class:`concurrent.futures.Executor`, e.g. the run's process pool) the figures that
        must be redrawn are drawn and rendered there in parallel. The files and records
        are those :meth:`figure` writes, whatever the executor. Returns, per figure,
        whether it was drawn.

        Parameters
        ----------
        specs : iterable of tuple
            ``(name, draw, args, kwargs)`` per figure, as :meth:`figure` takes them (``args`` a
            tuple, ``kwargs`` a dict or ``None``).
        executor : concurrent.futures.Executor, optional
            Where to draw when two or more figures must be redrawn; ``None`` (default) draws
            in this process.

        Returns
        -------
        list of bool
            Per spec, in order, whether it was drawn.
        """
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

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc is not None and not self.complete:
            self.fail(exc)
        self.close()

    def __repr__(self) -> str:
        return f"RunDir({str(self.path)!r})"
