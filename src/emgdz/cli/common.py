"""Shared CLI plumbing: logging setup, error reporting, JSON output, progress bars."""

from __future__ import annotations

import atexit
import json
import logging
import os
import sys
from collections.abc import Callable
from functools import wraps
from multiprocessing import util
from typing import Any

import typer

from emgdz._core.errors import EMGFileError
from emgdz._core.extras import MissingExtraError

STATE: dict[str, Any] = {"verbosity": 0, "json": False}

# The --format help: emgdz.data.formats.format_help() spelled out, because importing the
# registry imports the readers (numpy, pandas, scipy: ~2 s) and every command's help would
# wait for it. The values themselves are checked against the registry by emgdz.data.load;
# tests/data/test_format_registry.py fails when this line and the registry differ.
FORMAT_HELP = "auto, quesada, bids, edf, c3d, opensim, mat or xdf."


class CollapsingHandler(logging.StreamHandler):
    """A stream handler that prints a message repeated back to back once, then one line
    ``(the previous message was repeated N more times)`` when a different one arrives or the
    handler closes. A forked worker process collapses its own repeats."""

    def __init__(self, stream=None) -> None:
        super().__init__(stream)
        self._last: tuple[int, str] | None = None
        self._repeats = 0

    def _summary(self) -> None:
        if self._repeats:
            n, self._repeats = self._repeats, 0
            if getattr(self.stream, "closed", False):    # e.g. a test runner's captured
                return                                   # stream, gone before exit
            rec = logging.LogRecord("emgdz", logging.INFO, __file__, 0,
                                    "(the previous message was repeated %d more time%s)",
                                    (n, "s" if n > 1 else ""), None)
            super().emit(rec)

    def emit(self, record: logging.LogRecord) -> None:
        try:
            key = (record.levelno, record.getMessage())
        except Exception:  # pragma: no cover - a bad format string: let logging report it
            super().emit(record)
            return
        if key == self._last:
            self._repeats += 1
            self._flush_at_exit()
            return
        self._summary()
        self._last = key
        super().emit(record)

    def close(self) -> None:
        self._summary()
        super().close()

    def flush_repeats(self) -> None:
        """Print the pending ``(the previous message was repeated N more times)`` line now
        (a sweep worker calls it after each task, so that the count comes before the
        sweep's "finished" rather than at the worker's exit)."""
        self._summary()

    def _flush_at_exit(self) -> None:
        """Print a pending count when this process exits: worker processes of a pool end
        through multiprocessing's exit hook, not through ``logging.shutdown``."""

        if getattr(self, "_hooked_pid", None) == os.getpid():
            return
        self._hooked_pid = os.getpid()

        util.Finalize(self, CollapsingHandler._summary, args=(self,), exitpriority=10)
        atexit.register(self._summary)


def setup_logging(verbosity: int) -> None:
    """Console handler on stderr: -q warnings only, default INFO, -v DEBUG."""
    lg = logging.getLogger("emgdz")
    for h in list(lg.handlers):
        if getattr(h, "_emgdz_console", False):
            lg.removeHandler(h)
    level = logging.WARNING if verbosity < 0 else logging.INFO if verbosity == 0 else logging.DEBUG
    h = CollapsingHandler(sys.stderr)
    h.setLevel(level)
    h.setFormatter(logging.Formatter("%(levelname)s: %(message)s"))
    h._emgdz_console = True  # type: ignore[attr-defined]
    lg.addHandler(h)
    lg.setLevel(min(level, logging.INFO))
    STATE["verbosity"] = verbosity


def progress_enabled(json_out: bool = False) -> bool:
    """Progress bars go to stderr, only when it is a terminal and output is not JSON."""
    return not json_out and sys.stderr.isatty() and STATE["verbosity"] >= 0


def check_given_paths(*paths: tuple[str | os.PathLike[str] | None, str]) -> None:
    """Refuse a missing input path before the library is imported (a wrong ``--data`` or
    ``--run`` answers in well under a second instead of after seconds of imports). The
    reasons are the library's own, so the line is the same either way.

    Parameters
    ----------
    *paths : (path or None, str)
        Each path given on the command line (None: the option was not given) and the
        reason printed when it does not exist, e.g. ``(data, "does not exist")``.

    Raises
    ------
    EMGFileError
        ``PATH: REASON`` for the first missing path.
    """
    for path, reason in paths:
        if path is not None and not os.path.exists(path):
            raise EMGFileError(os.fspath(path), reason)


def fail(msg: str, code: int = 1) -> None:
    typer.echo(f"error: {msg}", err=True)
    raise typer.Exit(code)


def handle_errors(fn: Callable) -> Callable:
    """Turn library errors into one line on stderr and a non-zero exit, no traceback."""

    @wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except typer.Exit:
            raise
        except (EMGFileError, MissingExtraError) as exc:
            fail(str(exc))
        except (ValueError, TypeError, KeyError, FileNotFoundError) as exc:
            if STATE["verbosity"] > 0:
                raise
            msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
            fail(" ".join(str(msg).split()))
        except OSError as exc:            # missing, unreadable, full disk, a file for a folder
            if STATE["verbosity"] > 0:
                raise
            fail(os_error_line(exc))
        except MemoryError:
            fail("out of memory (a file or a setting too large for this machine)")

    return wrapper


def os_error_line(exc: OSError) -> str:
    """The one line of an ``OSError``: ``PATH: no space left on device`` (the file that
    failed, the OS's reason in lower case), or the reason alone when no file is named.

    Parameters
    ----------
    exc : OSError
        The error (``ENOSPC``, ``EACCES``, ``EROFS``...).

    Returns
    -------
    str
    """
    reason = exc.strerror or str(exc)
    if exc.strerror and reason[:1].isupper() and not reason[1:2].isupper():
        reason = reason[0].lower() + reason[1:]
    return f"{exc.filename}: {reason}" if exc.filename else reason


def echo_json(obj: Any) -> None:
    # lazy: the CLI parses its arguments before importing the library
    from emgdz._core.io import jsonable as _jsonable

    typer.echo(json.dumps(_jsonable(obj), indent=2))


_METAVARS = {"int": "INTEGER", "int range": "INTEGER", "float": "NUMBER",
             "float range": "NUMBER", "str": "TEXT", "path": "PATH", "file": "FILE",
             "directory": "DIR"}


def _plain_metavars() -> None:
    """Help shows click-style metavars (``INTEGER``, ``PATH``, nothing after a flag) instead
    of typer's ``<bool>`` / ``<int>``. Typer >= 0.2x renders its own ``<type>`` strings
    through ``display_type_rich``; older versions lack the method and need nothing."""
    try:
        from typer.core import TyperArgument, TyperOption  # lazy: optional dependency
    except ImportError:  # pragma: no cover
        return
    for cls in (TyperOption, TyperArgument):
        orig = getattr(cls, "display_type_rich", None)
        if orig is None or getattr(orig, "_emgdz", False):
            continue

        def display(self, ctx, _orig=orig):
            if getattr(self, "is_flag", False) or getattr(self, "count", False):
                return None
            if self.metavar is not None:
                return self.metavar
            shown = _orig(self, ctx)
            if shown and shown.startswith("<") and shown.endswith(">"):
                shown = _METAVARS.get(shown[1:-1], shown[1:-1].upper())
            return shown

        display._emgdz = True  # type: ignore[attr-defined]
        # deliberate monkeypatch of typer's help rendering (typer >= 0.27 prints "<str>";
        # setattr: the attribute exists in those versions only, 0.26 prints TEXT itself)
        setattr(cls, "display_type_rich", display)  # noqa: B010


_plain_metavars()
