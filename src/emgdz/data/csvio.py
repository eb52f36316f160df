"""Strict numeric CSV reading and atomic CSV writing for the public dataset layout."""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from emgdz.data.errors import EMGFileError


def read_numeric_csv(path: Path, required: Sequence[str] = (),
                     aliases: dict[str, Sequence[str]] | None = None) -> dict[str, np.ndarray]:
    """Read a header + numeric-rows CSV strictly.

    Returns a mapping column name -> float64 array for ``TIME`` (if present) and each
    ``required`` column. Every failure raises :class:`EMGFileError` naming the file:
    missing file, missing column, ragged rows (a file cut off mid-row), non-numeric cells,
    NaN/inf values (with column and count), unsorted or duplicated TIME.

    Parameters
    ----------
    path : Path
    required : sequence of str
        Columns that must be present (any order; other columns are ignored).
    aliases : dict, optional
        ``{canonical: [alternative names]}`` accepted in the header.
    """
    path = Path(path)
    if not path.is_file():
        raise EMGFileError(path, "required file is missing")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise EMGFileError(path, f"cannot be read ({exc})") from None
    lines = text.splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines:
        raise EMGFileError(path, "file is empty")
    header = [h.strip() for h in lines[0].split(",")]
    if len(lines) < 2:
        raise EMGFileError(path, "has a header but no data rows")
    n_fields = len(header)
    counts = np.fromiter((ln.count(",") + 1 for ln in lines[1:]), dtype=np.int64,
                         count=len(lines) - 1)
    bad = np.flatnonzero(counts != n_fields)
    if bad.size:
        row = int(bad[0]) + 2
        raise EMGFileError(path, f"line {row} has {int(counts[bad[0]])} fields, the header has "
                           f"{n_fields} (truncated or garbled file)")
    columns = {}
    aliases = aliases or {}
    for name in required:
        cands = [name, *aliases.get(name, ())]
        hit = next((c for c in cands if c in header), None)
        if hit is None:
            raise EMGFileError(path, f"missing required column {name!r} (header: "
                               f"{','.join(header)})")
        columns[name] = hit
    if "TIME" in header:
        columns.setdefault("TIME", "TIME")
    try:
        df = pd.read_csv(io.StringIO("\n".join(lines)), usecols=list(dict.fromkeys(
            columns.values())), dtype=str, keep_default_na=False, skipinitialspace=True)
    except Exception as exc:  # pandas raises several parser error types
        raise EMGFileError(path, f"cannot be parsed as CSV ({exc})") from None
    out: dict[str, np.ndarray] = {}
    for canon, col in columns.items():
        raw = df[col]
        vals = pd.to_numeric(raw.str.strip(), errors="coerce").to_numpy(dtype=float)
        lowered = raw.str.strip().str.lower()
        is_nan_text = lowered.isin(["nan", "inf", "-inf", "+inf", "infinity", "-infinity"])
        garbled = np.isnan(vals) & ~is_nan_text.to_numpy() & (lowered != "").to_numpy()
        if garbled.any():
            i = int(np.flatnonzero(garbled)[0])
            raise EMGFileError(path, f"non-numeric value {raw.iloc[i]!r} in column {col!r} at "
                               f"line {i + 2}")
        nonfinite = ~np.isfinite(vals)
        if nonfinite.any():
            first = int(np.flatnonzero(nonfinite)[0]) + 2
            raise EMGFileError(path, f"column {col!r} has {int(nonfinite.sum())} NaN/inf or "
                               f"empty value(s) (first at line {first})")
        out[canon] = vals
    if "TIME" in out:
        d = np.diff(out["TIME"])
        if (d == 0).any():
            i = int(np.flatnonzero(d == 0)[0])
            raise EMGFileError(path, f"duplicated TIME {out['TIME'][i]} at lines {i + 2}-{i + 3}")
        if (d < 0).any():
            i = int(np.flatnonzero(d < 0)[0])
            raise EMGFileError(path, f"TIME is not sorted (line {i + 3}: {out['TIME'][i + 1]} "
                               f"after {out['TIME'][i]})")
    return out


def write_csv(path: Path, columns: dict[str, np.ndarray], fmt: str = "%.10g") -> None:
    """Write columns as a CSV atomically (temp file + rename)."""
    from emgdz.runs import atomic_write_bytes

    names = list(columns)
    data = np.column_stack([np.asarray(columns[c], dtype=float) for c in names])
    buf = io.BytesIO()
    buf.write((",".join(names) + "\n").encode())
    np.savetxt(buf, data, delimiter=",", fmt=fmt)
    atomic_write_bytes(path, buf.getvalue())
