"""One figure style for every emgdz figure: sizes of a two-column paper (IEEE), the
Okabe-Ito colour-blind-safe palette, 8-pt type, one legend outside the data, panel letters,
and saving as vector PDF plus a 300-dpi PNG.

Figure functions draw inside :func:`figure` (which applies :data:`RC`) and return the
Figure; :func:`save` writes ``<stem>.pdf`` and ``<stem>.png``.
"""

from __future__ import annotations

import functools
import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from cycler import cycler

from emgdz._core.io import atomic_write_bytes
from emgdz.models.families import FAMILIES

#: Widths of an IEEE two-column page (in): one column, and the full text width.
COLUMN_WIDTH = 3.5
PAGE_WIDTH = 7.16
#: Resolution of the PNG copy of every figure (dpi).
PNG_DPI = 300

#: Okabe & Ito (2008) colour-blind-safe palette.
OKABE_ITO = {"black": "#000000", "orange": "#E69F00", "sky_blue": "#56B4E9",
             "bluish_green": "#009E73", "yellow": "#F0E442", "blue": "#0072B2",
             "vermillion": "#D55E00", "reddish_purple": "#CC79A7", "grey": "#999999"}
CYCLE = [OKABE_ITO[k] for k in ("blue", "vermillion", "bluish_green", "orange",
                                "reddish_purple", "sky_blue", "yellow", "black")]

#: One colour per control condition, the same in every figure.
CONDITION_COLOR = {"tr": OKABE_ITO["grey"], "da": OKABE_ITO["vermillion"],
                   "dza": OKABE_ITO["bluish_green"], "dzp": OKABE_ITO["reddish_purple"],
                   "sca0.15": OKABE_ITO["blue"], "sca0.2": OKABE_ITO["sky_blue"]}
#: A hatch per condition, so that the two SCA factors differ in grey-scale prints too.
CONDITION_HATCH = {"tr": "", "da": "", "dza": "", "dzp": "\\\\", "sca0.15": "",
                   "sca0.2": "///"}
CONDITION_LABEL = {"tr": "TR (transparent)", "da": "DA (T_dz = 0)",
                   "dza": "DZA (T_dz = 2 L_B*)", "dzp": "DZP (paper's T_dz)",
                   "sca0.15": "SCA, s = 0.15",
                   "sca0.2": "SCA, s = 0.2"}
#: Quantities drawn in several figures.
SERIES_COLOR = {"l_test": OKABE_ITO["blue"], "l_b_star": OKABE_ITO["vermillion"],
                "p_ma_da": OKABE_ITO["vermillion"], "p_ma_dza": OKABE_ITO["bluish_green"],
                "shoulder_elv": OKABE_ITO["blue"], "elbow_flexion": OKABE_ITO["orange"],
                "paper": OKABE_ITO["black"], "matched": OKABE_ITO["bluish_green"]}

#: Model families in the paper's order, and their labels (:mod:`emgdz.models.families`).
MODEL_ORDER = tuple(FAMILIES)
MODEL_LABEL = {name: fam.label for name, fam in FAMILIES.items()}
JOINTS = ("shoulder_elv", "elbow_flexion")
#: Human names of the dataset's joint columns (facts §1).
JOINT_TITLE = {"shoulder_elv": "Shoulder elevation", "elbow_flexion": "Elbow flexion"}
TASK_LABEL = {"ptt": "PTT", "ltt": "LTT", "rr": "RR", "pp": "PP", "test": "random tracking"}

RC = {
    "font.size": 8, "axes.titlesize": 8, "axes.labelsize": 8, "xtick.labelsize": 7,
    "ytick.labelsize": 7, "legend.fontsize": 7, "figure.titlesize": 9,
    "axes.spines.top": False, "axes.spines.right": False, "axes.linewidth": 0.6,
    "xtick.major.width": 0.6, "ytick.major.width": 0.6, "lines.linewidth": 1.0,
    "lines.markersize": 3.5, "legend.frameon": False, "axes.titleweight": "bold",
    "axes.prop_cycle": None, "savefig.dpi": PNG_DPI, "pdf.fonttype": 42, "ps.fonttype": 42,
    "figure.dpi": 100, "axes.grid": False,
}


def _rc() -> dict:
    return {**RC, "axes.prop_cycle": cycler(color=CYCLE)}


def styled(fn):
    """Run a figure function under :data:`RC`, so every artist it makes (labels, ticks,
    legends, text) takes the emgdz sizes.

    Parameters
    ----------
    fn : callable
        A figure function.

    Returns
    -------
    callable
        ``fn`` wrapped (same signature and result) in ``matplotlib.pyplot.rc_context``.
    """

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        import matplotlib.pyplot as plt  # lazy: matplotlib (importing this module does not load it)

        with plt.rc_context(_rc()):
            return fn(*args, **kwargs)

    return wrapper


def figure(nrows: int = 1, ncols: int = 1, *, width: str | float = "page",
           height: float | None = None, ax=None, **kw):
    """A Figure and a 2-D array of Axes in the emgdz style (constrained layout).

    Parameters
    ----------
    width : "page", "column" or float
        Figure width: the full text width (7.16 in), one column (3.5 in) or inches.
    height : float, optional
        Height (in); default 2.2 in per row.
    ax : Axes or array of Axes, optional
        Draw into existing axes instead (their figure is returned; nothing is created).
    """
    import matplotlib.pyplot as plt  # lazy: matplotlib (importing this module does not load it)

    if ax is not None:
        axes = np.atleast_2d(np.asarray(ax, dtype=object))
        if axes.size < nrows * ncols:
            raise ValueError(f"ax has {axes.size} Axes; this figure needs {nrows * ncols} "
                             f"({nrows} x {ncols})")
        axes = axes.reshape(-1)[: nrows * ncols].reshape(nrows, ncols)
        return axes.flat[0].figure, axes
    w = PAGE_WIDTH if width == "page" else COLUMN_WIDTH if width == "column" else width
    h = height if height is not None else 2.2 * nrows
    with plt.rc_context(_rc()):
        fig, axes = plt.subplots(nrows, ncols, figsize=(float(w), h), squeeze=False,
                                 layout="constrained", **kw)
    for a in axes.flat:
        _style_axes(a)
    return fig, axes


def _style_axes(a) -> None:
    rc = _rc()
    a.tick_params(labelsize=rc["xtick.labelsize"], width=rc["xtick.major.width"])
    for side in ("top", "right"):
        a.spines[side].set_visible(False)
    a.title.set_fontsize(rc["axes.titlesize"])
    a.title.set_fontweight(rc["axes.titleweight"])
    a.xaxis.label.set_fontsize(rc["axes.labelsize"])
    a.yaxis.label.set_fontsize(rc["axes.labelsize"])
    a.set_prop_cycle(rc["axes.prop_cycle"])


#: ``gid`` of the bold first line of a two-line panel title (:func:`title`) and of a panel
#: letter (:func:`panel_labels`), so that tests and :func:`panel_labels` can find them.
TITLE_HEAD_GID = "emgdz-title-head"
PANEL_LABEL_GID = "emgdz-panel-label"


def panel_labels(axes, start: str = "A") -> None:
    """Bold panel letters (A, B, ...) at the top left of each Axes, outside the data.

    Parameters
    ----------
    axes : Axes or array of Axes
        The panels, lettered in row-major order.
    start : str
        The first letter.
    """
    for i, a in enumerate(np.asarray(axes, dtype=object).flat):
        # beside a two-line title (:func:`title`) the letter sits on the bold head's line,
        # left of the axes, so that it never runs into the second line
        dy = 12 if any(t.get_gid() == TITLE_HEAD_GID for t in a.texts) else 2
        a.annotate(chr(ord(start) + i), xy=(0.0, 1.0), xycoords="axes fraction",
                   xytext=(-3, dy), textcoords="offset points", ha="right", va="bottom",
                   fontsize=9, fontweight="bold", annotation_clip=False, gid=PANEL_LABEL_GID)


def legend_outside(fig, handles: Sequence | None = None, labels: Sequence | None = None,
                   *, loc: str = "outside upper center", ncol: int | None = None):
    """One figure-level legend outside every Axes (default: above them).

    Parameters
    ----------
    fig : Figure
        The figure.
    handles, labels : sequence, optional
        The entries; default: those of every Axes of ``fig``, each label once, labels
        starting with ``_`` skipped.
    loc : str
        ``Figure.legend`` location (``"outside ..."`` places it outside the Axes).
    ncol : int, optional
        Columns; default one per entry, at most 5.

    Returns
    -------
    Legend or None
        None when there is nothing to show.
    """
    if handles is None:
        handles, labels, seen = [], [], set()
        for a in fig.axes:
            for h, lab in zip(*a.get_legend_handles_labels(), strict=True):
                if lab not in seen and not lab.startswith("_"):
                    seen.add(lab)
                    handles.append(h)
                    labels.append(lab)
    if not handles:
        return None
    return fig.legend(handles, labels, loc=loc, ncol=ncol or min(len(handles), 5),
                      fontsize=RC["legend.fontsize"], frameon=False)


def note(a, text: str, *, loc: str = "upper left") -> None:
    """A short text inside an Axes corner (for values such as counts).

    Parameters
    ----------
    a : Axes
        The panel.
    text : str
        The text (7 pt).
    loc : str
        The corner: ``"upper"`` or else lower, ``"left"`` or else right (e.g.
        ``"lower right"``).
    """
    x, ha = (0.02, "left") if "left" in loc else (0.98, "right")
    y, va = (0.98, "top") if "upper" in loc else (0.02, "bottom")
    a.text(x, y, text, transform=a.transAxes, ha=ha, va=va, fontsize=7)


def title(a, head: str, sub: str | None = None) -> None:
    """A panel title: ``head`` in bold, an optional second line ``sub`` (counts) below."""
    if sub:
        a.set_title(sub, fontsize=6.5, fontweight="normal", pad=2)
        a.annotate(head, xy=(0.5, 1.0), xycoords="axes fraction", xytext=(0, 12),
                   textcoords="offset points", ha="center", va="bottom",
                   fontsize=RC["axes.titlesize"], fontweight="bold", annotation_clip=False,
                   gid=TITLE_HEAD_GID)
    else:
        a.set_title(head)


def line_label(a, y: float, text: str) -> None:
    """Label a horizontal reference line at ``y`` just outside the right edge of ``a``."""
    a.annotate(text, xy=(1.0, y), xycoords=("axes fraction", "data"), xytext=(2, 0),
               textcoords="offset points", ha="left", va="center", fontsize=6,
               annotation_clip=False)


def render(fig, fmt: str) -> bytes:
    """The figure as ``pdf`` (vector) or ``png`` (300 dpi) bytes.

    Parameters
    ----------
    fig : Figure
        The figure (tight bounding box, 0.02 in padding).
    fmt : str
        ``"pdf"`` or ``"png"`` (any format ``Figure.savefig`` writes).

    Returns
    -------
    bytes
    """
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=PNG_DPI if fmt == "png" else "figure",
                bbox_inches="tight", pad_inches=PAD_INCHES)
    return buf.getvalue()


#: Padding around the tight bounding box of a saved figure (inches).
PAD_INCHES = 0.02


def render_all(fig, fmts=("png", "pdf")) -> list[bytes]:
    """The figure in each format of ``fmts`` (as :func:`render`), laid out once.

    ``Figure.savefig`` with ``bbox_inches="tight"`` and constrained layout runs the layout
    in a full draw without output before every file, then measures the tight box: for a
    PNG and a PDF, two layout draws for two real ones (half of the drawing time measured
    on the figures of ``emgdz evaluate --quick``). Here the layout runs once
    (``Figure.draw_without_rendering``) and the tight box is measured once, both at the
    PNG's dpi, and each format is printed with that box and the layout kept: the PNG is
    the one :func:`render` writes; the PDF's layout is the PNG's (the PDF's own, measured
    at 72 dpi, differs by a fraction of a point). A figure with an axes locator
    (inset axes: the box then depends on the renderer) is rendered by :func:`render`.

    Parameters
    ----------
    fig : Figure
        The figure.
    fmts : sequence of str
        Formats (``"png"`` at :data:`PNG_DPI`, ``"pdf"``, or any ``Figure.savefig`` writes).

    Returns
    -------
    list of bytes
        One per format, in order.
    """
    if (len(fmts) < 2 or not hasattr(fig, "_layout_engine")
            or any(ax.get_axes_locator() is not None for ax in fig.axes)):
        return [render(fig, fmt) for fmt in fmts]
    dpi = fig.dpi
    fig.dpi = PNG_DPI                   # the layout and box of the PNG, as savefig gets them
    try:
        fig.draw_without_rendering()                    # the (constrained) layout, once
        box = fig.get_tightbbox(fig.canvas.get_renderer()).padded(PAD_INCHES)
    finally:
        fig.dpi = dpi
    engine = fig.get_layout_engine()
    # no engine at all, so that savefig keeps the positions just computed without its
    # layout draw (set_layout_engine("none") leaves a placeholder engine, which savefig
    # still lays out for); matplotlib's private attribute, checked above
    fig._layout_engine = None
    try:
        out = []
        for fmt in fmts:
            buf = io.BytesIO()
            fig.savefig(buf, format=fmt, dpi=PNG_DPI if fmt == "png" else "figure",
                        bbox_inches=box)
            out.append(buf.getvalue())
        return out
    finally:
        fig._layout_engine = engine


def save(fig, stem: str | Path, fmts=("pdf", "png")) -> list[Path]:
    """Write ``<stem>.pdf`` (vector) and ``<stem>.png`` (300 dpi) atomically, laid out once
    (:func:`render_all`).

    Parameters
    ----------
    fig : Figure
        The figure.
    stem : str or Path
        The path without suffix (its folder is created if missing).
    fmts : sequence of str
        The formats, in the order written and returned (default PDF, PNG).

    Returns
    -------
    list of Path
        The files written, in the order of ``fmts``.
    """

    stem = Path(stem)
    return [atomic_write_bytes(stem.with_name(f"{stem.name}.{fmt}"), data)
            for fmt, data in zip(fmts, render_all(fig, fmts), strict=True)]


__all__ = ["CONDITION_COLOR", "COLUMN_WIDTH", "JOINT_TITLE", "MODEL_LABEL", "OKABE_ITO",
           "PAD_INCHES", "PAGE_WIDTH", "PNG_DPI", "figure", "legend_outside", "note",
           "panel_labels", "render", "render_all", "save", "styled"]
