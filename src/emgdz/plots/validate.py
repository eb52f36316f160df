"""Figure of the validation of the simulated human (``emgdz evaluate validate``).

Four panels: (A) Lenzi et al. 2012: activation and tracking error against the gain of
proportional EMG assistance; (B) Franklin et al. 2003: co-activation per trial, null field
then divergent (DF) or velocity-dependent (VF) field; (C) Burdet et al. 2001: stiffness in
the field relative to the null field, per joint; (D) Gribble et al. 2003: co-activation
against the accuracy tolerance.
"""

from __future__ import annotations

import numpy as np

from emgdz.plots import style
from emgdz.plots.style import OKABE_ITO

BLUE, ORANGE, GREEN = OKABE_ITO["blue"], OKABE_ITO["vermillion"], OKABE_ITO["bluish_green"]


@style.styled
def validation_figure(df, *, ax=None):
    """The validation figure from the rows of :func:`emgdz.experiments.validate.run_validate`.

    Parameters
    ----------
    df : DataFrame
        Reads ``protocol`` (``lenzi``, ``franklin``, ``gribble``); Lenzi rows: ``gain``,
        ``activation``, ``err_shoulder``, ``err_elbow`` (RMS tracking error, deg) and
        optional ``estimator`` (``proportional``, ``mvlr``); Franklin rows: ``field``
        (``df``, ``vf``), ``trial``, ``cocontraction``, ``phase`` (``nf``, ``field``),
        ``k_shoulder``, ``k_elbow`` (stiffness); Gribble rows: ``tolerance`` (rad) and
        ``cocontraction``. A protocol without rows leaves its panel empty.
    ax : array of Axes, optional
        Draw into these 1 x 4 existing Axes (row-major: panels A-D) instead of a new figure;
        fewer Axes raise ``ValueError``.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (that of ``ax`` when given).
    """
    fig, axes = style.figure(1, 4, height=2.6, ax=ax)
    a_l, a_f, a_b, a_g = axes[0]
    lz = df[df.protocol == "lenzi"]
    if len(lz):
        est = lz.estimator.fillna("proportional") if "estimator" in lz else None
        prop = lz if est is None else lz[est == "proportional"]
        m = prop.groupby("gain")[["activation", "err_shoulder", "err_elbow"]].mean()
        base = m.activation.iloc[0]
        a_l.plot(m.index, m.activation / base, "o-", color=BLUE, label="proportional")
        if est is not None and (est == "mvlr").any():
            mv = lz[est == "mvlr"].groupby("gain").activation.mean()
            a_l.plot([0.0, *mv.index], [1.0, *(mv / base)], "^-", color=GREEN, ms=3,
                     label="our MVLR pipeline")
        g = np.linspace(0, m.index.max(), 50)
        a_l.plot(g, 1 / (1 + g), ":", color="0.4", label="1/(1+G), full adaptation")
        a_l.set_xlabel("assistance gain G (–)")
        a_l.set_ylabel("activation / at G = 0 (–)")
        a_l.set_ylim(0, max(1.3, float(a_l.get_ylim()[1])))
        t = a_l.twinx()
        t.plot(m.index, m[["err_shoulder", "err_elbow"]].mean(axis=1), "s--", color=ORANGE)
        t.set_ylabel("RMS tracking error (°)", color=ORANGE)
        t.set_ylim(bottom=0)
        a_l.legend(loc="lower left", frameon=False)
    style.title(a_l, "Lenzi 2012", "proportional EMG assistance")
    fr = df[df.protocol == "franklin"]
    for kind, col in (("df", ORANGE), ("vf", GREEN)):
        d = fr[fr.field == kind].groupby("trial").cocontraction.mean()
        if len(d):
            a_f.plot(d.index, d.to_numpy(), "o-", color=col, ms=3, label=kind.upper())
    a_f.axvline(0.5, color="0.6", lw=0.6)
    a_f.set_xlabel("trial (≤ 0: null field)")
    a_f.set_ylabel("co-activation (–)")
    if len(fr):
        a_f.legend(frameon=False)
    style.title(a_f, "Franklin 2003", "DF vs VF over learning")
    if len(fr):
        kk = fr[fr.field == "df"].groupby("phase")[["k_shoulder", "k_elbow"]].mean()
        ratio = kk.loc["field"] / kk.loc["nf"]
        a_b.bar([0, 1], ratio.to_numpy(), color=[ORANGE, BLUE])
        a_b.set_xticks([0, 1], ["shoulder\n(unstable)", "elbow"])
        a_b.axhline(1, color="k", lw=0.5)
        a_b.set_ylabel("stiffness DF / NF (–)")
    style.title(a_b, "Burdet 2001", "selective stiffness")
    gb = df[df.protocol == "gribble"]
    if len(gb):
        g = gb.groupby("tolerance").cocontraction.mean()
        a_g.plot(np.degrees(g.index), g.to_numpy(), "o-", color=BLUE)
        a_g.set_xlabel("accuracy tolerance (°)")
        a_g.set_ylabel("co-activation (–)")
    style.title(a_g, "Gribble 2003", "accuracy demands")
    style.panel_labels(axes.flat)
    return fig
