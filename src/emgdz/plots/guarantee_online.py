"""Figures of the guarantee's premises and of the guarantee online (not in the paper).

* :func:`error_diagnostics`: per joint, the autocorrelation of the test errors of every
  subject, a normal QQ plot of the thinned errors and their histogram with the fitted
  Gaussian: the three premises of Theorem 1 / Proposition 1 (independent, Gaussian,
  zero-mean) at a glance.
* :func:`assistance_given`: P(M_a) beside the assistance the dead-zone leaves.
* :func:`online_vs_offline`: the online L_test of every closed-loop trial against the
  model's offline bound L_B* (the diagonal is the bound).
"""

from __future__ import annotations

import numpy as np

from emgdz.plots import style
from emgdz.plots.style import CONDITION_COLOR, JOINT_TITLE, JOINTS, OKABE_ITO

COLOURS = CONDITION_COLOR
BLUE, ORANGE, SKY = OKABE_ITO["blue"], OKABE_ITO["vermillion"], OKABE_ITO["sky_blue"]


@style.styled
def error_diagnostics(arrays: dict, rows, *, model: str, fs: float = 100.0, ax=None):
    """ACF, QQ plot and histogram of the test errors e = τ_h − τ̂_h of ``model``.

    Parameters
    ----------
    arrays : dict
        subject -> the job's arrays: ``acf/<joint>`` (ACF at lags 0..), ``tau_h`` and
        ``tau_hat`` of shape (n, 2) (every 5th test sample).
    rows : DataFrame
        Experiment-1 test rows of ``model`` (``subject``, ``joint``, ``diag_n_eff``,
        ``n_test``, ``diag_mean``, ``diag_acf_lag1``).
    """
    from scipy import stats  # lazy: scipy (importing this module does not load it)

    fig, ax = style.figure(2, 3, height=4.8, ax=ax)
    subjects = [s for s in arrays if arrays[s]]
    for r, joint in enumerate(JOINTS):
        a_acf, a_qq, a_hist = ax[r]
        errs = []
        for s in subjects:
            arr = arrays[s]
            rho = arr.get(f"acf/{joint}")
            if rho is not None:
                a_acf.plot(np.arange(rho.size) / fs, rho, lw=0.8, color=BLUE, alpha=0.5,
                           label="one subject")
            e = arr["tau_h"][:, r] - arr["tau_hat"][:, r]
            errs.append(e)
        n_mean = float(rows[rows.joint == joint].n_test.mean()) if len(rows) else 1.0
        band = 1.96 / np.sqrt(max(n_mean, 1.0))
        a_acf.axhspan(-band, band, color="0.85", label="white-noise 95 % band")
        a_acf.axhline(0, color="k", lw=0.5)
        d = rows[rows.joint == joint]
        style.title(a_acf, f"{JOINT_TITLE[joint]}: ACF",
                    f"median lag-1 {d.diag_acf_lag1.median():.3f}, n_eff "
                    f"{d.diag_n_eff.median():.0f}/{d.n_test.median():.0f}")
        a_acf.set_xlabel("lag (s)")
        a_acf.set_ylabel("autocorrelation (–)")
        if errs:
            e0 = errs[0]
            s0 = subjects[0]
            row0 = d[d.subject == s0]
            thin = 1
            if len(row0):
                thin = max(1, int(np.ceil(float(row0.n_test.iloc[0])
                                          / max(float(row0.diag_n_eff.iloc[0]), 1.0) / 5)))
            et = e0[::thin]
            (osm, osr), (slope, icpt, _) = stats.probplot(et, dist="norm")
            a_qq.scatter(osm, osr, s=5, color=BLUE, label="thinned errors")
            a_qq.plot(osm, slope * osm + icpt, color="k", lw=0.8, label="Gaussian (fit)")
            style.title(a_qq, f"{JOINT_TITLE[joint]}: QQ plot", f"{s0}, {et.size} thinned")
            a_qq.set_xlabel("standard normal quantile (–)")
            a_qq.set_ylabel("error quantile (N·m)")
            allv = np.concatenate(errs)
            lo, hi = np.quantile(allv, [0.001, 0.999])
            bins = np.linspace(lo, hi, 40)
            a_hist.hist(allv, bins=bins, density=True, color=SKY,
                        label="errors, all subjects")
            x = np.linspace(lo, hi, 200)
            a_hist.plot(x, stats.norm.pdf(x, allv.mean(), allv.std()), color="k", lw=1,
                        label="Gaussian (fit)")
            a_hist.axvline(0, color=ORANGE, lw=0.8, ls="--", label="zero error")
            style.title(a_hist, f"{JOINT_TITLE[joint]}: histogram",
                        f"μ {allv.mean():+.2f}, σ {allv.std():.2f}; skew "
                        f"{stats.skew(allv):+.2f}, kurt {stats.kurtosis(allv):+.2f}")
            a_hist.set_xlabel("τ_h − τ̂_h (N·m)")
            a_hist.set_ylabel("density (1/(N·m))")
    style.panel_labels(ax)
    style.legend_outside(fig)
    return fig


@style.styled
def assistance_given(df, ax=None):
    """Safety beside assistance, offline (experiment-1 test rows of the primary envelope
    kind): per model and joint, P(M_a) with the dead-zone, the fraction of samples that
    receive assistance (τ_r ≠ 0) and the mean |τ_r|; a dot per subject, a bar for the
    mean.

    Parameters
    ----------
    df : DataFrame
        Reads ``model``, ``joint``, ``p_ma_dza`` (fraction), ``frac_zero_dza`` (fraction
        of samples with τ_r = 0) and ``mean_abs_tau_r_dza`` (N·m).
    ax : array of Axes, optional
        Draw into these 2 x 3 existing Axes (row-major: joints by the three quantities)
        instead of a new figure; fewer Axes raise ``ValueError``.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (that of ``ax`` when given).
    """
    # lazy: pandas, pyarrow, scipy, sklearn (importing this module does not load it)
    from emgdz.plots.paper import MODEL_LABEL, _models

    fig, ax = style.figure(2, 3, height=4.6, ax=ax)
    models = _models(df)
    x = np.arange(len(models))
    panels = (("p_ma_dza", "P(M_a) with DZ (–)", lambda v: v),
              ("frac_zero_dza", "samples assisted, τ_r ≠ 0 (%)", lambda v: 100 * (1 - v)),
              ("mean_abs_tau_r_dza", "mean |τ_r| (N·m)", lambda v: v))
    for r, joint in enumerate(JOINTS):
        d = df[df.joint == joint]
        for c, (col, label, f) in enumerate(panels):
            a = ax[r, c]
            vals = [f(d[d.model == m][col].to_numpy()) for m in models]
            a.bar(x, [v.mean() if v.size else np.nan for v in vals], color=SKY,
                  width=0.6, label="mean over subjects")
            for i, v in enumerate(vals):
                a.scatter(np.full(v.size, x[i]), v, s=8, color="k", zorder=3,
                          label="one subject" if i == 0 else None)
            if col == "p_ma_dza":
                a.axhline(0.89, color=ORANGE, ls="--", lw=0.8, label="P_B* = 0.89")
                a.set_ylim(0.8, 1.005)
            else:
                top = max([float(v.max()) for v in vals if v.size] + [0.0])
                a.set_ylim(0, top * 1.15 if top > 0 else 1.0)
                if top == 0:
                    style.note(a, "no assistance: τ_r = 0 on every sample")
            a.set_xticks(x, [MODEL_LABEL[m] for m in models], rotation=30, ha="right",
                         rotation_mode="anchor")
            a.set_ylabel(label)
            short = JOINT_TITLE[joint].split()[0]
            style.title(a, f"{short}: {label.split(' (')[0].split(',')[0]}")
    style.panel_labels(ax)
    style.legend_outside(fig)
    return fig


@style.styled
def online_vs_offline(df, ax=None):
    """Online L_test per closed-loop trial against the offline L_B* of its model.

    ``df``: experiment-2 rows with ``condition``, ``l_b_star_<joint>`` and
    ``online_l_test_<joint>`` for joint in (shoulder, elbow).

    Parameters
    ----------
    df : DataFrame
        Reads ``condition``, ``l_b_star_shoulder``, ``l_b_star_elbow``,
        ``online_l_test_shoulder`` and ``online_l_test_elbow`` (N·m); one row per trial.
    ax : array of Axes, optional
        Draw into these 1 x 2 existing Axes (row-major: shoulder, elbow) instead of a new
        figure; fewer Axes raise ``ValueError``.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (that of ``ax`` when given).
    """
    fig, ax = style.figure(1, 2, height=2.8, ax=ax)
    for a, j in zip(ax[0], ("shoulder", "elbow"), strict=True):
        lb, lt = df[f"l_b_star_{j}"].to_numpy(), df[f"online_l_test_{j}"].to_numpy()
        top = float(np.nanmax(np.concatenate([lb, lt]))) * 1.1 if len(df) else 1.0
        a.plot([0, top], [0, top], color="k", lw=0.8, label="L_test = L_B* (the bound)")
        for c in [c for c in COLOURS if c in set(df.condition)]:
            d = df[df.condition == c]
            a.scatter(d[f"l_b_star_{j}"], d[f"online_l_test_{j}"], s=14,
                      color=COLOURS.get(c, "k"), label=style.CONDITION_LABEL.get(c, c.upper()),
                      alpha=0.8)
        held = int((lt <= lb).sum())
        name = "shoulder_elv" if j == "shoulder" else "elbow_flexion"
        style.title(a, JOINT_TITLE[name], f"online L_test ≤ L_B* in {held}/{len(df)} trials")
        a.set_xlim(0, top)
        a.set_ylim(0, top)
        a.set_xlabel("offline bound L_B* (N·m)")
        a.set_ylabel("online L_test (N·m)")
    style.panel_labels(ax)
    style.legend_outside(fig)
    return fig


__all__ = ["assistance_given", "error_diagnostics", "online_vs_offline"]
