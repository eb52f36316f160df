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

from emgdz.plots.paper import JOINT_LABEL, _axes

JOINTS = ("shoulder_elv", "elbow_flexion")
#: Okabe-Ito colours (colour-blind safe)
COLOURS = {"dza": "#0072B2", "da": "#D55E00", "tr": "#999999", "sca0.15": "#009E73",
           "sca0.2": "#CC79A7"}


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
    from scipy import stats

    fig, ax = _axes(ax, 2, 3, (10, 6))
    subjects = [s for s in arrays if arrays[s]]
    for r, joint in enumerate(JOINTS):
        a_acf, a_qq, a_hist = ax[r]
        errs = []
        for s in subjects:
            arr = arrays[s]
            rho = arr.get(f"acf/{joint}")
            if rho is not None:
                a_acf.plot(np.arange(rho.size) / fs, rho, lw=0.8, color="#0072B2", alpha=0.5)
            e = arr["tau_h"][:, r] - arr["tau_hat"][:, r]
            errs.append(e)
        n_mean = float(rows[rows.joint == joint].n_test.mean()) if len(rows) else 1.0
        band = 1.96 / np.sqrt(max(n_mean, 1.0))
        a_acf.axhspan(-band, band, color="0.8", label="white-noise 95 % band")
        a_acf.axhline(0, color="k", lw=0.5)
        d = rows[rows.joint == joint]
        a_acf.set_title(f"{JOINT_LABEL[joint].capitalize()}: ACF of the errors "
                        f"(lag-1 {d.diag_acf_lag1.median():.3f}, n_eff "
                        f"{d.diag_n_eff.median():.0f}/{d.n_test.median():.0f})", fontsize=9)
        a_acf.set_xlabel("lag (s)")
        a_acf.set_ylabel("autocorrelation (–)")
        a_acf.legend(fontsize=7, loc="upper right")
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
            a_qq.scatter(osm, osr, s=6, color="#0072B2")
            a_qq.plot(osm, slope * osm + icpt, color="k", lw=0.8, label="Gaussian")
            a_qq.set_title(f"QQ plot, {s0}, thinned to {et.size} samples", fontsize=9)
            a_qq.set_xlabel("standard normal quantile (–)")
            a_qq.set_ylabel("error quantile (N·m)")
            a_qq.legend(fontsize=7, loc="upper left")
            allv = np.concatenate(errs)
            lo, hi = np.quantile(allv, [0.001, 0.999])
            bins = np.linspace(lo, hi, 60)
            a_hist.hist(allv, bins=bins, density=True, color="#56B4E9",
                        label=f"{len(subjects)} subject(s)")
            x = np.linspace(lo, hi, 200)
            a_hist.plot(x, stats.norm.pdf(x, allv.mean(), allv.std()), color="k", lw=1,
                        label=f"Gaussian fit (μ {allv.mean():+.2f}, σ {allv.std():.2f})")
            a_hist.axvline(0, color="#D55E00", lw=0.8, ls="--", label="zero")
            a_hist.set_title(f"Errors pooled, skew {stats.skew(allv):+.2f}, excess "
                             f"kurtosis {stats.kurtosis(allv):+.2f}", fontsize=9)
            a_hist.set_xlabel("τ_h − τ̂_h (N·m)")
            a_hist.set_ylabel("density (1/N·m)")
            a_hist.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    return fig


def assistance_given(df, ax=None):
    """Safety beside assistance, offline (experiment-1 test rows of the primary envelope
    kind): per model and joint, P(M_a) with the dead-zone, the fraction of samples that
    receive assistance (τ_r ≠ 0) and the mean |τ_r|; a dot per subject, a bar for the
    mean."""
    from emgdz.plots.paper import MODEL_LABEL, _models

    fig, ax = _axes(ax, 2, 3, (10, 5.5))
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
            a.bar(x, [v.mean() if v.size else np.nan for v in vals], color="#56B4E9",
                  width=0.6, label="mean over subjects")
            for i, v in enumerate(vals):
                a.scatter(np.full(v.size, x[i]), v, s=8, color="k", zorder=3,
                          label="one subject" if i == 0 else None)
            if col == "p_ma_dza":
                a.axhline(0.89, color="#D55E00", ls="--", lw=0.8, label="P_B* = 0.89")
                a.set_ylim(0.8, 1.005)
            a.set_xticks(x, [MODEL_LABEL[m] for m in models], fontsize=8)
            a.set_ylabel(label, fontsize=8)
            a.set_title(f"{JOINT_LABEL[joint].capitalize()}: {label.split(' (')[0]}",
                        fontsize=9)
    ax[0, 0].legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    return fig


def online_vs_offline(df, ax=None):
    """Online L_test per closed-loop trial against the offline L_B* of its model.

    ``df``: experiment-2 rows with ``condition``, ``l_b_star_<joint>`` and
    ``online_l_test_<joint>`` for joint in (shoulder, elbow)."""
    fig, ax = _axes(ax, 1, 2, (9, 4.2))
    for a, j in zip(ax[0], ("shoulder", "elbow"), strict=True):
        lb, lt = df[f"l_b_star_{j}"].to_numpy(), df[f"online_l_test_{j}"].to_numpy()
        top = float(np.nanmax(np.concatenate([lb, lt]))) * 1.1 if len(df) else 1.0
        a.plot([0, top], [0, top], color="k", lw=0.8, label="L_test = L_B* (the bound)")
        for c in [c for c in COLOURS if c in set(df.condition)]:
            d = df[df.condition == c]
            a.scatter(d[f"l_b_star_{j}"], d[f"online_l_test_{j}"], s=18,
                      color=COLOURS[c], label=c.upper(), alpha=0.8)
        held = int((lt <= lb).sum())
        a.set_title(f"{j.capitalize()}: online L_test <= L_B* in {held}/{len(df)}",
                    fontsize=9)
        a.set_xlim(0, top)
        a.set_ylim(0, top)
        a.set_xlabel("offline bound L_B* (N·m)")
        a.set_ylabel("online L_test (N·m)")
    ax[0, 1].legend(fontsize=7, loc="center left", bbox_to_anchor=(1.02, 0.5))
    fig.tight_layout()
    return fig


__all__ = ["assistance_given", "error_diagnostics", "online_vs_offline"]
