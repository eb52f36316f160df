"""Shared CLI plumbing: logging setup, error reporting, JSON output, progress bars."""

from __future__ import annotations

import json
import logging
import sys
from collections.abc import Callable
from functools import wraps
from typing import Any

import typer

from emgdz._extras import MissingExtraError
from emgdz.data.errors import EMGFileError

STATE: dict[str, Any] = {"verbosity": 0, "json": False}


def setup_logging(verbosity: int) -> None:
    """Console handler on stderr: -q warnings only, default INFO, -v DEBUG."""
    lg = logging.getLogger("emgdz")
    for h in list(lg.handlers):
        if getattr(h, "_emgdz_console", False):
            lg.removeHandler(h)
    level = logging.WARNING if verbosity < 0 else logging.INFO if verbosity == 0 else logging.DEBUG
    h = logging.StreamHandler(sys.stderr)
    h.setLevel(level)
    h.setFormatter(logging.Formatter("%(levelname)s: %(message)s"))
    h._emgdz_console = True  # type: ignore[attr-defined]
    lg.addHandler(h)
    lg.setLevel(min(level, logging.INFO))
    STATE["verbosity"] = verbosity


def progress_enabled(json_out: bool = False) -> bool:
    """Progress bars go to stderr, only when it is a terminal and output is not JSON."""
    return not json_out and sys.stderr.isatty() and STATE["verbosity"] >= 0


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
            where = f"{exc.filename}: " if exc.filename else ""
            fail(f"{where}{exc.strerror or exc}")
        except MemoryError:
            fail("out of memory (a file or a setting too large for this machine)")

    return wrapper


def echo_json(obj: Any) -> None:
    from emgdz.runs import _jsonable

    typer.echo(json.dumps(_jsonable(obj), indent=2))
