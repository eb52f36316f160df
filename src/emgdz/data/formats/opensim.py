"""OpenSim ``.sto`` / ``.mot`` tables (inverse-dynamics torques, IK coordinates).

The documented format (OpenSim "Storage" files): header lines of ``key=value`` (``version``,
``nRows``, ``nColumns``, ``inDegrees=yes|no``; version-1 files start with a name line), a
line ``endheader``, then a tab-separated line of column labels whose first is ``time``, then
one numeric row per sample. ``inDegrees=yes`` makes every rotational column degrees
(degrees/s for speeds); torques from the ID tool are N·m.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pandas as pd

from emgdz._core.errors import EMGFileError
from emgdz._core.io import atomic_write_text
from emgdz.data.csvio import ReadLimits, check_size
from emgdz.data.formats.base import Format
from emgdz.data.signals import Signals


def read_header(lines: list[str], path: Path) -> tuple[dict[str, str], int]:
    """The header's ``key=value`` pairs (keys lower-cased) and the index of the label line.

    Parameters
    ----------
    lines : list of str
        The file's lines.
    path : Path
        The file (named in errors).

    Returns
    -------
    header : dict of str to str
        ``key=value`` pairs before ``endheader``, keys lower-cased.
    label_line : int
        Index in ``lines`` of the column-label line.

    Raises
    ------
    EMGFileError
        No ``endheader`` line, or no labels after it.
    """
    header: dict[str, str] = {}
    for i, ln in enumerate(lines):
        s = ln.strip()
        if s.lower() == "endheader":
            j = i + 1
            while j < len(lines) and not lines[j].strip():
                j += 1
            if j >= len(lines):
                raise EMGFileError(path, "no column labels after 'endheader'")
            return header, j
        if "=" in s:
            k, v = s.split("=", 1)
            header[k.strip().lower()] = v.strip()
    raise EMGFileError(path, "no 'endheader' line (not an OpenSim .sto/.mot file)")


def read_opensim(path: str | Path) -> list[Signals]:
    """Read an OpenSim table into one :class:`Signals` group (``group="opensim"``).

    Angle and speed columns get unit ``deg`` / ``deg/s`` when ``inDegrees=yes``, else
    ``rad`` / ``rad/s``; other columns carry no declared unit (torques default to N·m when
    assembled).

    Parameters
    ----------
    path : str or Path
        A ``.sto`` or ``.mot`` file.

    Returns
    -------
    list of Signals
        One group, timed by the ``time`` column.

    Raises
    ------
    EMGFileError
        Unreadable text, a bad header, non-numeric or ragged rows, counts that contradict
        ``nRows``/``nColumns``.
    """
    path = Path(path)
    try:
        check_size(path, ReadLimits())
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise EMGFileError(path, f"cannot be read ({exc})") from None
    header, j = read_header(lines, path)
    labels = [c.strip() for c in lines[j].split("\t")] if "\t" in lines[j] else lines[j].split()
    if not labels or labels[0].lower() != "time":
        raise EMGFileError(path, f"the first column after 'endheader' must be 'time', got "
                           f"{labels[:1]}")
    body = "\n".join(ln for ln in lines[j + 1:] if ln.strip())
    try:
        df = pd.read_csv(io.StringIO(body), sep=r"\s+", header=None, dtype=float,
                         engine="python")
    except (ValueError, pd.errors.ParserError) as exc:
        raise EMGFileError(path, f"rows are not numeric ({str(exc).splitlines()[0]})") from None
    if df.shape[1] != len(labels):
        raise EMGFileError(path, f"rows have {df.shape[1]} columns, the labels {len(labels)}")
    for key, n in (("nrows", df.shape[0]), ("ncolumns", df.shape[1])):
        if key in header:
            try:
                declared = int(header[key])
            except ValueError:
                raise EMGFileError(path, f"header {key}={header[key]!r} is not an integer"
                                   ) from None
            if declared != n:
                raise EMGFileError(path, f"header says {key}={declared} but the file has {n}")
    deg = header.get("indegrees", "").lower()
    if deg not in ("", "yes", "no"):
        raise EMGFileError(path, f"header inDegrees={header['indegrees']!r} must be yes or no")
    data = df.to_numpy()
    units: list[str | None] = []
    for lab in labels[1:]:
        low = lab.lower()
        if not deg or low.endswith(("_moment", "_force")) or "_tx" in low or "_ty" in low \
                or "_tz" in low:
            units.append(None)
        elif low.endswith(("_speed", "_u", "/speed")):
            units.append("deg/s" if deg == "yes" else "rad/s")
        else:
            units.append("deg" if deg == "yes" else "rad")
    return [Signals(path, tuple(labels[1:]), data[:, 1:], time=data[:, 0], units=tuple(units),
                    group="opensim")]


def write_opensim(path: str | Path, time: np.ndarray, columns: dict[str, np.ndarray], *,
                  name: str = "emgdz", in_degrees: bool = False) -> Path:
    """Write an OpenSim table (version 1 header, tab-separated) atomically.

    Parameters
    ----------
    path : str or Path
        The file to write.
    time : ndarray, shape (n,)
        Time stamps, s.
    columns : dict of str to ndarray, shape (n,)
        Column label to values (in the units ``in_degrees`` declares for angles).
    name : str
        The name line of the header.
    in_degrees : bool
        The header's ``inDegrees``.

    Returns
    -------
    Path
        ``path``.
    """

    labels = ["time", *columns]
    data = np.column_stack([time, *[np.asarray(v, float) for v in columns.values()]])
    head = [name, "version=1", f"nRows={data.shape[0]}", f"nColumns={data.shape[1]}",
            f"inDegrees={'yes' if in_degrees else 'no'}", "endheader", "\t".join(labels)]
    body = "\n".join("\t".join(f"{v:.10g}" for v in row) for row in data)
    return atomic_write_text(path, "\n".join(head) + "\n" + body + "\n")


FORMAT = Format(name="opensim", description="OpenSim .sto/.mot",
                extensions=(".sto", ".mot"), default_ext=".sto", read=read_opensim,
                companion=True)
