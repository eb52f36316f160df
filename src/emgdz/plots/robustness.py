"""Figures of the robustness study (:mod:`emgdz.experiments.robustness`), one function each:
``(table, constants..., ax=None) -> Figure``; the study's constants come as arguments."""

from __future__ import annotations

import numpy as np

from emgdz.plots import style
from emgdz.plots.style import OKABE_ITO as _C


def _paper_marks(key: str, isj_tolerance: float):
    """(value, label) reference lines per outcome: the paper's number, or the level its
    ordering refers to."""
    if key == "isj_dza_tr":
        return [(1.0, "paper: comparable"), (1 - isj_tolerance, None),
                (1 + isj_tolerance, None)]
    if key == "isj_da_tr":
        return [(1.0, "paper: DA > TR")]
    if key == "act_dza_vs_tr_pct":
        return [(-8.9, "paper −8.9 %"), (0.0, None)]
    if key == "act_dza_vs_da_pct":
        return [(-6.0, "paper −6.0 %"), (0.0, None)]
    return []


@style.styled
def outcome_distributions(draws, outcomes, isj_tolerance, ax=None):
    """The distribution of each continuous outcome across the draws: a violin (when the
    values vary) with every draw as a jittered point; the paper's value (solid black) and
    the ordering's boundary (dotted; for ISJ DZA/TR the ±tolerance band of "≈") marked; the
    count of draws where the panel's ordering holds ((a) for both ISJ panels) in its title.

    Parameters
    ----------
    draws : DataFrame
        ``tables/robustness_draws``: the outcome columns and ``holds_*``.
    outcomes : mapping
        Outcome column -> (label, ...), in panel order
        (:data:`emgdz.experiments.robustness.OUTCOMES`).
    isj_tolerance : float
        The relative band of "ISJ DZA ≈ TR"
        (:data:`emgdz.experiments.robustness.ISJ_TOLERANCE`).
    ax : array of Axes, optional
        Axes to draw into (one per outcome).

    Returns
    -------
    Figure
    """
    keys = [k for k in outcomes if k in draws]
    fig, axes = style.figure(1, len(keys), height=2.6, ax=ax)
    axes = axes[0]
    holds = {"isj_dza_tr": "holds_isj_dza_eq_tr_lt_da", "isj_da_tr": "holds_isj_dza_eq_tr_lt_da",
             "act_dza_vs_tr_pct": "holds_act_dza_lt_tr",
             "act_dza_vs_da_pct": "holds_act_dza_lt_da"}
    letter = {"isj_dza_tr": "a", "isj_da_tr": "a", "act_dza_vs_tr_pct": "c",
              "act_dza_vs_da_pct": "b"}                   # the ordering coloured per panel
    rng = np.random.default_rng(0)                 # jitter only (no data depends on it)
    n = len(draws)
    for a, key in zip(axes, keys, strict=True):
        y = draws[key].to_numpy(float)
        y = y[np.isfinite(y)]
        if y.size >= 3 and np.ptp(y) > 0:
            parts = a.violinplot([y], positions=[0], widths=0.8, showextrema=False)
            for body in parts["bodies"]:
                body.set_facecolor(_C["sky_blue"])
                body.set_alpha(0.35)
                body.set_edgecolor("none")
        ok = draws[holds[key]].to_numpy(bool) if holds[key] in draws else np.zeros(n, bool)
        yy = draws[key].to_numpy(float)
        x = rng.uniform(-0.12, 0.12, n)
        a.scatter(x[ok], yy[ok], s=9, color=_C["bluish_green"], zorder=3,
                  label="ordering holds")
        a.scatter(x[~ok], yy[~ok], s=9, color=_C["vermillion"], marker="x", zorder=3,
                  label="ordering fails")
        for v, lab in _paper_marks(key, isj_tolerance):
            a.axhline(v, color=_C["black"] if lab else "0.5", lw=0.8 if lab else 0.6,
                      ls="-" if lab else ":", zorder=1)
            if lab:
                style.line_label(a, v, lab)
        a.set_xticks([])
        a.set_xlim(-0.6, 0.6)
        a.set_ylabel(outcomes[key][0])
        style.title(a, outcomes[key][0].split(" (")[0],
                    f"({letter[key]}) holds in {int(ok.sum())}/{n} draws")
    style.legend_outside(fig)
    return fig


@style.styled
def driver_heatmap(drivers, outcomes, ax=None):
    """Spearman's rank correlation of each parameter (rows) with each outcome (columns),
    colour from −1 to 1 and printed in each cell; ``*`` marks a Benjamini-Hochberg
    adjusted p < 0.05.

    Parameters
    ----------
    drivers : DataFrame
        ``tables/robustness_drivers`` (:func:`emgdz.experiments.robustness.drivers`).
    outcomes : mapping
        Outcome -> (label, ...), in column order (:data:`emgdz.experiments.robustness.OUTCOMES`).
    ax : Axes, optional
        Axes to draw into.

    Returns
    -------
    Figure
    """
    cols = [o for o in outcomes if o in set(drivers.outcome)]
    params = list(dict.fromkeys(drivers.parameter))
    rho = drivers.pivot(index="parameter", columns="outcome", values="rho").reindex(
        index=params, columns=cols)
    padj = drivers.pivot(index="parameter", columns="outcome", values="p_bh").reindex(
        index=params, columns=cols)
    fig, axes = style.figure(1, 1, width="column", height=0.22 * len(params) + 1.2, ax=ax)
    a = axes[0, 0]
    m = rho.to_numpy(float)
    im = a.imshow(np.ma.masked_invalid(m), cmap="RdBu_r", vmin=-1, vmax=1, aspect="auto")
    for i in range(m.shape[0]):
        for j in range(m.shape[1]):
            v = m[i, j]
            star = "*" if np.isfinite(padj.iat[i, j]) and padj.iat[i, j] < 0.05 else ""
            a.text(j, i, "–" if not np.isfinite(v) else f"{v:+.2f}{star}", ha="center",
                   va="center", fontsize=6, color="white" if abs(v) > 0.6 else "black")
    a.set_xticks(range(len(cols)), [outcomes[o][0] for o in cols], rotation=30,
                 ha="right")
    a.set_yticks(range(len(params)), params)
    fig.colorbar(im, ax=a, label="Spearman ρ", shrink=0.8)
    n = int(drivers.n.max()) if len(drivers) else 0
    style.title(a, "What drives each outcome", f"{n} draws; * BH-adjusted p < 0.05")
    return fig


__all__ = ["driver_heatmap", "outcome_distributions"]
