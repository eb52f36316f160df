"""Report sections on what the guarantee covers: the headline (safety *and* assistance),
causal vs zero-phase features, the premises of Theorem 1 tested in our data, and the
guarantee checked online in the closed loop. Every number is computed from the tables."""

from __future__ import annotations

import numpy as np
import pandas as pd

from emgdz.bound import P_B_STAR

JOINT_NAME = {"shoulder_elv": "shoulder", "elbow_flexion": "elbow"}
MODEL_NAME = {"mvlr": "MVLR", "nlmap": "NLMap", "4hnn": "4HNN", "lstm": "LSTM",
              "cnn_lstm": "CNN-LSTM"}


def _md(df: pd.DataFrame) -> str:
    from emgdz.experiments.report import _md as md

    return md(df)


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def _frac(k: int, n: int) -> str:
    return f"{k}/{n}"


def headline(res: dict) -> list[str]:
    """The report's opening sentences: the guarantee beside the assistance it leaves, and
    which premises of Theorem 1 fail."""
    out = ["**In short** (the guarantee beside the assistance it leaves):", ""]
    need = {"guarantee_holds", "bound_holds", "frac_zero_dza", "mean_abs_tau_r_dza", "pci_dza",
            "p_ma_dza"}
    if "guarantee" in res and need <= set(res["guarantee"].columns):
        test = res["guarantee"][res["guarantee"].split == "test"]
        n = len(test)
        n_ok = int(test.guarantee_holds.sum())
        env = res.get("envelope", "zero-phase")
        parts = []
        for joint in ("shoulder_elv", "elbow_flexion"):
            d = test[test.joint == joint]
            if len(d):
                parts.append(f"the {JOINT_NAME[joint]} receives assistance (τ_r ≠ 0) on "
                             f"{_pct(1 - d.frac_zero_dza.mean())} of samples (mean |τ_r| "
                             f"{d.mean_abs_tau_r_dza.mean():.2f} N·m, PCI "
                             f"{d.pci_dza.mean():.2f} N·m)")
        out.append(f"- Offline ({env} features): P(M_a) ≥ {P_B_STAR:.2f} in "
                   f"{_frac(n_ok, n)} subject × model × joint cases (minimum "
                   f"{test.p_ma_dza.min():.3f}); L_test ≤ L_B* in "
                   f"{_frac(int(test.bound_holds.sum()), n)}; " + "; ".join(parts) + ".")
        if "diag_zero_mean" in test:
            fails = premise_failures(test)
            out.append("- Theorem 1's premises in these errors: " + "; ".join(
                f"{name}: holds in {_frac(k, n)}" for name, k in fails.items()) + ".")
    if "assistance_flat" in res:
        df = res["assistance_flat"]
        d = df[df.condition == "dza"]
        if len(d) and "online_bound_holds_shoulder" in d:
            n = len(d)
            held = {j: int(d[f"online_bound_holds_{j}"].sum()) for j in ("shoulder", "elbow")}
            pma = {j: int((d[f"p_ma_{j}"] >= P_B_STAR).sum()) for j in ("shoulder", "elbow")}
            out.append(
                f"- Online (closed loop, DZA, {n} subject × task trials): P(M_a) ≥ "
                f"{P_B_STAR:.2f} in {pma['shoulder']}/{n} (shoulder) and {pma['elbow']}/{n} "
                f"(elbow); the online error stayed under the offline bound in "
                f"{held['shoulder']}/{n} and {held['elbow']}/{n}; assistance on "
                f"{_pct(1 - d.frac_zero_shoulder.mean())} (shoulder) and "
                f"{_pct(1 - d.frac_zero_elbow.mean())} (elbow) of samples.")
    if len(out) == 2:
        return []
    return out + [""]


def premise_failures(test: pd.DataFrame) -> dict:
    """How many cases support each premise (diag_* verdicts of the rows; a Gaussian verdict
    of None -- too few thinned samples to test -- supports nothing)."""
    return {"zero-mean": int((test.diag_zero_mean == True).sum()),  # noqa: E712
            "Gaussian": int((test.diag_gaussian == True).sum()),  # noqa: E712
            "independent samples": int((test.diag_independent == True).sum())}  # noqa: E712


def envelope_section(res: dict) -> list[str]:
    """Causal vs zero-phase features, side by side, on the same subjects and trials."""
    df = res.get("guarantee_all")
    if df is None or df.envelope.nunique() < 2:
        return []
    rows = []
    for split in ("test", "unseen"):
        d0 = df[df.split == "test"] if split == "test" else df[df.split != "test"]
        if not len(d0):
            continue
        for env in ("causal", "zero-phase"):
            for joint in ("shoulder_elv", "elbow_flexion"):
                d = d0[(d0.envelope == env) & (d0.joint == joint)]
                if not len(d):
                    continue
                rows.append({
                    "split": "held-out random tracking" if split == "test" else "unseen tasks",
                    "features": env, "joint": JOINT_NAME[joint],
                    "L_test ≤ L_B*": _frac(int(d.bound_holds.sum()), len(d)),
                    "P(M_a) ≥ 0.89": _frac(int(d.guarantee_holds.sum()), len(d)),
                    "mean L_B* (N·m)": d.l_b_star.mean(), "mean L_test (N·m)": d.l_test.mean(),
                    "min P(M_a)": d.p_ma_dza.min(),
                    "τ_r = 0": _pct(d.frac_zero_dza.mean()),
                    "PCI (N·m)": d.pci_dza.mean(), "delay (s)": d.delay_s.median()})
    t = pd.DataFrame(rows)
    out = ["## Causal vs zero-phase features", "",
           "The paper trains and tests on zero-phase envelopes, which an online controller "
           "cannot compute; the closed loop runs causal ones. Both kinds on the same trials "
           "(delay: zero-phase uses the lab's 0.1 s; causal uses the best-fitting lag the "
           "80-ms EMG packets allow):", "", _md(t), ""]
    out += ["![Safety beside assistance](figures/assistance_given.png)", "",
            "*P(M_a) with the dead-zone beside the fraction of samples assisted and the mean "
            "|τ_r|, per model and joint (primary envelope kind)* "
            "([PDF](figures/assistance_given.pdf))", ""]
    te = df[df.split == "test"]
    c, z = te[te.envelope == "causal"], te[te.envelope == "zero-phase"]
    if len(c) and len(z):
        out += [f"Causality costs {100 * (c.l_test.mean() / z.l_test.mean() - 1):+.0f} % in "
                f"L_test and {100 * (c.l_b_star.mean() / z.l_b_star.mean() - 1):+.0f} % in "
                "L_B* on held-out random tracking.", ""]
    return out


def premises_section(res: dict) -> list[str]:
    """Theorem 1's premises (zero mean, Gaussian) and Proposition 1's (i.i.d.) tested in
    the test errors of every fitted head."""
    test = res["guarantee"][res["guarantee"].split == "test"]
    if "diag_n_eff" not in test:
        return []
    g = test.groupby(["model", "joint"], sort=False).agg(
        n=("subject", "size"), mean=("diag_mean", "mean"),
        zero_mean=("diag_zero_mean", "sum"), skew=("diag_skewness", "mean"),
        kurt=("diag_excess_kurtosis", "mean"),
        gaussian=("diag_gaussian", lambda v: int((v == True).sum())),  # noqa: E712
        tested=("diag_gaussian", lambda v: int(v.notna().sum())),
        lag1=("diag_acf_lag1", "median"), zero_s=("diag_acf_first_zero_s", "median"),
        n_eff=("diag_n_eff", "median"), n_test=("n_test", "median"),
        independent=("diag_independent", "sum"), lb=("l_b_star", "mean"),
        lb_eff=("l_b_star_n_eff", "mean")).reset_index()
    t = pd.DataFrame({
        "model": g.model.map(MODEL_NAME), "joint": g.joint.map(JOINT_NAME),
        "mean error (N·m)": g["mean"],
        "CI ∋ 0": [_frac(int(a), int(b)) for a, b in zip(g.zero_mean, g.n, strict=True)],
        "skew": g["skew"], "excess kurtosis": g["kurt"],
        "Gaussian (thinned DP test)": [_frac(int(a), int(b))
                                       for a, b in zip(g.gaussian, g.tested, strict=True)],
        "lag-1 ACF": g.lag1, "ACF first zero (s)": g.zero_s,
        "n_eff / n": [f"{a:.0f}/{b:.0f}" for a, b in zip(g.n_eff, g.n_test, strict=True)],
        "L_B* (N·m)": g.lb, "L_B* with n_eff (train, N·m)": g.lb_eff})
    n = len(test)
    f = premise_failures(test)
    ratio = float((test.l_b_star_n_eff / test.l_b_star).median())
    out = ["## Are Theorem 1's premises true here?", "",
           "Theorem 1 assumes zero-mean Gaussian errors; Proposition 1 (Eq. LB) assumes "
           "i.i.d. samples. Tested per subject × model × joint on the test errors: the mean "
           "with a 95 % interval that accounts for autocorrelation, D'Agostino-Pearson on "
           "the series thinned to about one sample per integrated autocorrelation time, and "
           "the effective sample size by Geyer's initial monotone sequence estimator. "
           "`figures/error_diagnostics` shows the ACF, a QQ plot and the histogram with the "
           "fitted Gaussian.", "", _md(t), "",
           f"**Which premises hold**: zero-mean in {_frac(f['zero-mean'], n)} cases, "
           f"Gaussian in {_frac(f['Gaussian'], n)} (tested in "
           f"{int(test.diag_gaussian.notna().sum())}; too few independent samples for the "
           f"others), independent samples in "
           f"{_frac(f['independent samples'], n)} (median lag-1 autocorrelation "
           f"{test.diag_acf_lag1.median():.3f}; median n_eff "
           f"{test.diag_n_eff.median():.0f} of {test.n_test.median():.0f} samples). With "
           f"the training set's n_eff in place of n, L_B* would be {ratio:.1f}× larger "
           "(median). Where P(M_a) ≥ 0.89 holds anyway, it holds because the errors are "
           "smaller than the bound, not because the theorem's premises are met.", "",
           "![Error diagnostics](figures/error_diagnostics.png)", "",
           "*Error diagnostics: ACF per subject, QQ plot of the thinned errors, histogram "
           "with the fitted Gaussian (4HNN)* ([PDF](figures/error_diagnostics.pdf))", ""]
    unseen = res["guarantee"][res["guarantee"].split != "test"]
    if len(unseen):
        u = unseen.groupby("split").agg(n=("subject", "size"), mean=("diag_mean", "mean"),
                                        zero_mean=("diag_zero_mean", "sum"),
                                        holds=("guarantee_holds", "sum"))
        out += ["On unseen tasks the errors are biased: " + "; ".join(
            f"{t.upper()} mean error {r['mean']:+.2f} N·m, interval ∋ 0 in "
            f"{_frac(int(r.zero_mean), int(r.n))}" for t, r in u.iterrows()) + ". A "
                "positive mean where τ_h is mostly positive (lifting against gravity) is an "
                "underestimate, and the matched event counts underestimates as matched: "
                "P(M_a) can hold on these tasks while the zero-mean premise fails.", ""]
    rule = sorted(set(test.R_rule)) if "R_rule" in test else ["max-abs-y"]
    out += [f"R of Eq. (LB): `{', '.join(rule)}` (the paper gives no value; `max-abs-y` is "
            "max |y| of the training set; `--R norm-ball` bounds |a^T h − y| over the "
            "training ranges of ‖h‖ and |y|; see `emgdz.bound.retrain`).", ""]
    return out


def online_section(res: dict) -> list[str]:
    """The offline bound against the online error, per condition (experiment 2)."""
    df = res.get("assistance_flat")
    if df is None or "online_l_test_shoulder" not in df:
        return []
    conds = [c for c in ("dza", "da", "tr", "sca0.15", "sca0.2") if c in set(df.condition)]
    rows = []
    for c in conds:
        d = df[df.condition == c]
        for j in ("shoulder", "elbow"):
            rows.append({
                "condition": c.upper(), "joint": j, "trials": len(d),
                "L_B* (N·m)": d[f"l_b_star_{j}"].mean(),
                "online L_test (N·m)": d[f"online_l_test_{j}"].mean(),
                "online L_test ≤ L_B*": _frac(int(d[f"online_bound_holds_{j}"].sum()), len(d)),
                "P(M_a)": d[f"p_ma_{j}"].mean(),
                "P(M_a) ≥ 0.89": _frac(int((d[f"p_ma_{j}"] >= P_B_STAR).sum()), len(d)),
                "P(R_a)": d[f"p_ra_{j}"].mean(), "P(E_a)": d[f"p_ea_{j}"].mean(),
                "τ_r = 0": _pct(d[f"frac_zero_{j}"].mean()),
                "mean |τ_r| (N·m)": d[f"mean_abs_tau_r_{j}"].mean(),
                "|τ_r|/|τ_h| matched": d[f"matched_ratio_{j}"].mean(),
                "PCI (N·m)": d[f"pci_{j}"].mean()})
    t = pd.DataFrame(rows)
    n_all = int(len(df))
    held = int(df.online_bound_holds_shoulder.sum() + df.online_bound_holds_elbow.sum())
    diff = float(np.nanmax(df.online_vs_offline_max_diff)) if len(df) else float("nan")
    comp = []
    other = res.get("assistance_other")
    if other is not None and len(other):
        crow = []
        for label, d0 in (("causal", df), (str(other.envelope.iloc[0]), other)):
            for c in ("dza", "da", "tr"):
                d = d0[d0.condition == c]
                for j in ("shoulder", "elbow"):
                    if len(d):
                        crow.append({
                            "model trained on": label, "condition": c.upper(), "joint": j,
                            "L_B* (N·m)": d[f"l_b_star_{j}"].mean(),
                            "online L_test (N·m)": d[f"online_l_test_{j}"].mean(),
                            "online L_test ≤ L_B*": _frac(
                                int(d[f"online_bound_holds_{j}"].sum()), len(d)),
                            "P(M_a) ≥ 0.89": _frac(int((d[f"p_ma_{j}"] >= P_B_STAR).sum()),
                                                   len(d)),
                            "τ_r = 0": _pct(d[f"frac_zero_{j}"].mean())})
        comp = ["The same loop with a model trained on zero-phase envelopes (the paper's "
                "offline features; the pipeline still computes causal ones, so its L_B* "
                "was computed on a signal that never runs):", "",
                _md(pd.DataFrame(crow)), ""]
    return ["## The guarantee online (closed loop)", "",
            "The real-time pipeline records its estimate τ̂_h at every 100-Hz sample of "
            "each closed-loop trial; it equals the offline causal prediction of the same "
            f"model on the recorded trial to {diff:.1e} N·m (largest difference). The "
            "online L_test is measured against the simulated human's muscle torque τ_h; "
            "P(M_a), P(R_a), P(E_a) and the assistance are of the applied τ_r at 1 kHz. "
            "The estimate is the same model in every condition; its online error differs "
            "because the human moves and contracts differently under each controller.", "",
            _md(t), "",
            f"**Online error under the offline bound**: {held}/{2 * n_all} trial × joint "
            "cases over all conditions.", "",
            "![Offline bound vs online error](figures/online_vs_offline.png)", "",
            "*Online L_test per closed-loop trial against the model's offline L_B*; the "
            "diagonal is the bound* ([PDF](figures/online_vs_offline.pdf))", "", *comp]


__all__ = ["envelope_section", "headline", "online_section", "premises_section"]
