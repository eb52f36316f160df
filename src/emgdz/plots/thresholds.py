"""Figures of the threshold study (:mod:`emgdz.experiments.thresholds`), one function each:
``(summary, ax=None) -> Figure``, with ``summary`` from
:func:`emgdz.experiments.thresholds.summarise`."""

from __future__ import annotations

import numpy as np

RULE_ORDER = ("paper", "dependent", "dependent-trials", "conformal", "trial-pac",
              "conformal-matched", "trial-pac-matched")
RULE_STYLE = {"paper": ("k", "o"), "dependent": ("tab:purple", "s"),
              "dependent-trials": ("tab:brown", "v"), "conformal": ("tab:blue", "^"),
              "trial-pac": ("tab:green", "D"), "conformal-matched": ("tab:cyan", "<"),
              "trial-pac-matched": ("tab:olive", ">")}


def _axes(ax, n):
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(1, n, figsize=(5 * n, 4.2), squeeze=False)
        return fig, ax[0]
    ax = np.atleast_1d(ax)
    return ax[0].figure, ax


def _groups(summary):
    return [g for g in ("seen", "unseen") if g in set(summary["group"])]


def coverage_vs_level(summary, ax=None):
    """Empirical P(M_a) against the promised level per rule: the mean over cases (line) and
    the 10 % quantile (dashed); the diagonal is the promise. One panel per group."""
    groups = _groups(summary)
    fig, ax = _axes(ax, len(groups))
    for a, g in zip(ax, groups, strict=False):
        d = summary[summary.group == g]
        lo = float(d.level.min()) - 0.03
        a.plot([lo, 1], [lo, 1], color="0.6", lw=1, ls=":", label="promise")
        for rule in [r for r in RULE_ORDER if r in set(d.rule)]:
            s = d[d.rule == rule].sort_values("level")
            c, m = RULE_STYLE[rule]
            a.plot(s.level, s.mean_p_ma, color=c, marker=m, label=rule)
            a.plot(s.level, s.q10_p_ma, color=c, ls="--", lw=0.8)
        a.set_xlabel("promised level")
        a.set_ylabel("empirical P(M_a) (mean; dashed: 10 % quantile)")
        a.set_title(f"{g} task(s)")
        a.set_ylim(min(lo, float(d.q10_p_ma.min()) - 0.02), 1.005)
    ax[0].legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    return fig


def pci_vs_level(summary, ax=None):
    """Mean PCI (N·m) against the promised level per rule; one panel per group."""
    groups = _groups(summary)
    fig, ax = _axes(ax, len(groups))
    for a, g in zip(ax, groups, strict=False):
        d = summary[summary.group == g]
        for rule in [r for r in RULE_ORDER if r in set(d.rule)]:
            s = d[d.rule == rule].sort_values("level")
            c, m = RULE_STYLE[rule]
            a.plot(s.level, s.mean_pci, color=c, marker=m, label=rule)
        a.axhline(0, color="k", lw=0.5)
        a.set_xlabel("promised level")
        a.set_ylabel("mean PCI (N·m)")
        a.set_title(f"{g} task(s)")
    ax[0].legend(fontsize=8)
    fig.tight_layout()
    return fig


__all__ = ["coverage_vs_level", "pci_vs_level"]
