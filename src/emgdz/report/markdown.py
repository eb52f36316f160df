"""Markdown building blocks of every report section: the claims table's rows, the report
being built, and one formatter per kind of cell. Sections (one module per experiment in
:mod:`emgdz.report`) import these; nothing here knows an experiment."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

JOINT_LABEL = {"shoulder_elv": "shoulder", "elbow_flexion": "elbow"}
JOINTS = ("shoulder_elv", "elbow_flexion")

#: Relative tolerance under which a numeric claim of the paper counts as reproduced.
TOLERANCE = 0.20


@dataclass
class Claim:
    """One row of the claims table."""

    claim: str
    paper: str
    ours: str
    holds: str            # "yes", "no" or "n/a"
    criterion: str = ""


@dataclass
class Report:
    """What the sections build: the claims table, the differences, the body."""

    claims: list[Claim] = field(default_factory=list)
    differences: list[str] = field(default_factory=list)
    body: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class Section:
    """One section of a report, listed explicitly in an experiment's entry
    (:data:`emgdz.evaluate.EXPERIMENTS`).

    Attributes
    ----------
    name : str
        A short name (unique among the sections of a report).
    body : callable
        ``body(res, report) -> list[str]``: the section's markdown lines, ``[]`` when
        ``res`` holds none of its tables; it may append to ``report.claims`` and
        ``report.differences``.
    headline : callable, optional
        ``headline(res) -> list[str]``: lines for the report's opening (after the
        abstract), ``[]`` when it has nothing to say.
    """

    name: str
    body: Callable[[dict, Report], list[str]]
    headline: Callable[[dict], list[str]] | None = None


def fmt_num(v, digits: int = 2, unit: str = "") -> str:
    """``v`` with ``digits`` decimals and an optional unit; "–" for None or non-finite.

    Parameters
    ----------
    v : float or None
        The number (any real; ints get the decimals too).
    digits : int
        Decimals (default 2).
    unit : str
        Appended after a space when not empty (default none).

    Returns
    -------
    str
    """
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "–"
    s = f"{v:.{digits}f}"
    return f"{s} {unit}".rstrip()


def fmt_count(bad: int, n: int) -> str:
    """``bad/n``.

    Parameters
    ----------
    bad : int
        The count of the bad cases.
    n : int
        The count of all cases.

    Returns
    -------
    str
    """
    return f"{int(bad)}/{int(n)}"


def fmt_pct(v: float) -> str:
    """A signed percentage, ``+1.2 %``.

    Parameters
    ----------
    v : float
        The value, already in percent.

    Returns
    -------
    str
    """
    return f"{v:+.1f} %"


def fmt_duration(seconds: float) -> str:
    """``12.3 s`` or ``3 min 05 s``.

    Parameters
    ----------
    seconds : float
        The duration (s); a minute or more is rounded to whole seconds.

    Returns
    -------
    str
    """
    seconds = float(seconds)
    m, s = divmod(int(round(seconds)), 60)
    if not m:
        return f"{seconds:.1f} s"
    return f"{m} min {s:02d} s" if s else f"{m} min"


def md_table(df: pd.DataFrame) -> str:
    """A markdown table; cells are already formatted strings (floats get 2 decimals).

    Parameters
    ----------
    df : pandas.DataFrame
        One table row per row, its columns as headers; float cells are formatted by
        :func:`fmt_num`, booleans as "yes"/"no", anything else by ``str``.

    Returns
    -------
    str
        The table's lines joined by newlines (no trailing newline).
    """
    cols = list(df.columns)
    lines = ["| " + " | ".join(str(c) for c in cols) + " |",
             "|" + "|".join("---" for _ in cols) + "|"]
    for _, r in df.iterrows():
        cells = []
        for c in cols:
            v = r[c]
            if isinstance(v, (float, np.floating)):
                cells.append(fmt_num(float(v)))
            elif isinstance(v, (bool, np.bool_)):
                cells.append("yes" if v else "no")
            else:
                cells.append(str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def fig_ref(name: str, caption: str) -> str:
    """Markdown of figure ``figures/<name>.png`` with its caption and a link to the PDF.

    Parameters
    ----------
    name : str
        The figure's file stem under ``figures/``.
    caption : str
        Its caption (also the image's alt text).

    Returns
    -------
    str
    """
    return f"![{caption}](figures/{name}.png)\n\n*{caption}* ([PDF](figures/{name}.pdf))\n"


def within_tolerance(ours: float, ref: float) -> bool:
    """Whether ``ours`` is within :data:`TOLERANCE` (relative) of the paper's ``ref``.

    Parameters
    ----------
    ours : float
        The reproduced value.
    ref : float
        The paper's value, in the same unit.

    Returns
    -------
    bool
    """
    return abs(ours - ref) <= TOLERANCE * abs(ref)


def yes_no(b: bool) -> str:
    """"yes" or "no".

    Parameters
    ----------
    b : bool

    Returns
    -------
    str
    """
    return "yes" if b else "no"


def cond_label(c: str) -> str:
    """A condition's label: ``dza`` -> ``DZA``, ``sca0.15`` -> ``SCA 0.15``.

    Parameters
    ----------
    c : str
        A condition's key (upper-cased; a space after ``SCA``).

    Returns
    -------
    str
    """
    return c.upper().replace("SCA", "SCA ")


__all__ = ["JOINTS", "JOINT_LABEL", "TOLERANCE", "Claim", "Report", "Section", "cond_label",
           "fig_ref", "fmt_count", "fmt_duration", "fmt_num", "fmt_pct", "md_table",
           "within_tolerance", "yes_no"]
