"""``report.md``: every table, the paper's value beside ours, violation counts, and a plain
statement of where we differ and why we think so. Every number is computed here from the
experiment tables; the paper's values come from :mod:`emgdz.experiments.paper`."""

from __future__ import annotations

import numpy as np
import pandas as pd

from emgdz.bound import P_B_STAR
from emgdz.experiments import paper
from emgdz.plots.paper import JOINT_LABEL, MODEL_LABEL, MODEL_ORDER
from emgdz.runs import atomic_write_text


def _md(df: pd.DataFrame, floatfmt: str = "{:.3f}") -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(str(c) for c in cols) + " |",
             "|" + "|".join("---" for _ in cols) + "|"]
    for _, r in df.iterrows():
        cells = []
        for c in cols:
            v = r[c]
            if isinstance(v, (float, np.floating)):
                cells.append("–" if np.isnan(v) else floatfmt.format(v))
            else:
                cells.append(str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _fig(name: str, caption: str) -> str:
    return f"![{caption}](figures/{name}.png)\n\n*{caption}* ([PDF](figures/{name}.pdf))\n"


def write_report(run, res: dict) -> None:
    cfg = res["config"]
    out = [f"# emgdz evaluation: {res['kind']}", "",
           f"- data: `{res.get('data', 'simulated (closed loop)')}`",
           f"- seed {cfg['seed']}; quick = {cfg['quick']}; models: "
           f"{', '.join(cfg['models'])}",
           f"- wall time: {res.get('seconds', float('nan')):.1f} s "
           f"({cfg['jobs']} worker(s), executor {cfg['executor']})", "",
           "Tables are in `tables/` as CSV and Parquet; figures in `figures/` as PNG and PDF.",
           ""]
    from emgdz.experiments import report_guarantee as rg

    out += rg.headline(res)
    differ: list[str] = []
    if "guarantee" in res:
        out += _guarantee_section(res, differ)
        out += rg.envelope_section(res) + rg.premises_section(res)
    if "assistance" in res:
        out += _assistance_section(res, differ)
        out += rg.online_section(res)
    if "thresholds_summary" in res:
        from emgdz.experiments.report_thresholds import thresholds_section

        out += thresholds_section(res, differ)
    out += ["## Where we differ from the paper, and why we think so", ""]
    out += [f"- {d}" for d in differ] or ["- (no comparison available in this run)"]
    out += ["", "Simulation parameters come from the reference facts or are documented "
            "assumptions in `configs/` and the module docstrings; none differs between "
            "control conditions and none was tuned toward the paper's numbers.", ""]
    atomic_write_text(run.file("report.md"), "\n".join(out) + "\n")


def _guarantee_section(res: dict, differ: list[str]) -> list[str]:
    df = res["guarantee"]
    test = df[df.split == "test"]
    models = [m for m in MODEL_ORDER if m in set(test.model)]
    n_sub = test.subject.nunique()
    out = ["## Experiment 1: the general performance guarantee", "",
           f"{n_sub} subject(s); per subject the first random-tracking trials train, the "
           "others test. T_dz = 2 L_B* per subject, model and joint.", ""]
    rows = []
    for m in models:
        for joint in ("shoulder_elv", "elbow_flexion"):
            d = test[(test.model == m) & (test.joint == joint)]
            gain = float((d.p_ma_dza - d.p_ma_da).mean())
            rows.append({
                "model": MODEL_LABEL[m], "joint": JOINT_LABEL[joint], "n": len(d),
                "L_B* (N·m)": d.l_b_star.mean(), "L_test (N·m)": d.l_test.mean(),
                "L_test > L_B*": f"{int((~d.bound_holds).sum())}/{len(d)}",
                "P(M_a) DA": d.p_ma_da.mean(), "P(M_a) DZA": d.p_ma_dza.mean(),
                "min P(M_a) DZA": d.p_ma_dza.min(),
                "P(M_a) < 0.89": f"{int((~d.guarantee_holds).sum())}/{len(d)}",
                "gain (ours)": gain, "gain (paper)": paper.P_MA_GAIN.get(m, np.nan),
                "PCI DZA (ours)": d.pci_dza.mean(),
                "PCI DZA (paper)": paper.PCI.get((m, joint), np.nan),
                "k*": d.k_star.median(), "train s": d.train_seconds.mean()})
    summary = pd.DataFrame(rows)
    out += [_md(summary), ""]
    n_bound = int((~test.bound_holds).sum())
    n_pma = int((~test.guarantee_holds).sum())
    pmin = float(test.p_ma_dza.min())
    res["violations_total"] = {"l_test_gt_l_b": n_bound, "p_ma_lt_bound": n_pma,
                               "cases": len(test), "min_p_ma_dza": pmin}
    out += [f"**Violations**: L_test > L_B* in {n_bound} of {len(test)} subject × model × "
            f"joint cases; P(M_a) < P_B* = {P_B_STAR:.4f} in {n_pma} of {len(test)}. "
            f"Minimum P(M_a) with the dead-zone: {pmin:.3f} (paper: {paper.P_MA_MIN}).", ""]
    out += [_fig("guarantee_a", "L_test and L_B* per model; a gray line per subject"),
            _fig("guarantee_b", "P(M_a) without and with the dead-zone; P_B* = 0.89"),
            _fig("error_distributions", "Estimation-error distributions, a curve per "
                                        "subject"),
            _fig("pci_per_model", "Average PCI with the dead-zone; black marks: paper"),
            _fig("assistance_types", "τ_r against τ_h under DA, SCA and DZA (one subject)")]
    normal = test.groupby("model")[["err_mean", "err_std", "err_skewness",
                                    "err_kurtosis"]].mean().reindex(models).reset_index()
    out += ["### Error distributions (τ_h − τ̂_h, averaged over subjects and joints)", "",
            _md(normal.assign(model=[MODEL_LABEL[m] for m in normal.model])), "",
            "A D'Agostino-Pearson test per subject/model/joint is in "
            "`tables/guarantee_rows` (`err_normaltest_p`).", ""]
    # per-subject detail
    detail = test[["subject", "model", "joint", "l_b_star", "l_test", "p_ma_da", "p_ma_dza",
                   "pci_da", "pci_dza", "k_star", "t_dz"]].copy()
    detail["model"] = detail.model.map(MODEL_LABEL)
    detail["joint"] = detail.joint.map(JOINT_LABEL)
    out += ["<details><summary>Per subject, model and joint</summary>", "",
            _md(detail), "", "</details>", ""]
    # unseen tasks
    unseen = df[df.split != "test"]
    if len(unseen):
        out += ["## The guarantee on unseen tasks", "",
                "Models trained on random tracking, tested on the test tasks recorded in "
                "transparent mode (the paper tests only held-out random tracking).", ""]
        u = unseen.groupby(["split", "model", "joint"]).agg(
            n=("subject", "size"), l_b=("l_b_star", "mean"), l_test=("l_test", "mean"),
            viol_bound=("bound_holds", lambda s: int((~s).sum())),
            p_ma_da=("p_ma_da", "mean"), p_ma_dza=("p_ma_dza", "mean"),
            min_p_ma_dza=("p_ma_dza", "min"),
            viol_pma=("guarantee_holds", lambda s: int((~s).sum()))).reset_index()
        u["model"] = u.model.map(MODEL_LABEL)
        u["joint"] = u.joint.map(JOINT_LABEL)
        u["split"] = u.split.str.upper()
        u = u.rename(columns={"split": "task", "viol_bound": "L_test > L_B*",
                              "viol_pma": "P(M_a) < 0.89"})
        nb, npm = int((~unseen.bound_holds).sum()), int((~unseen.guarantee_holds).sum())
        out += [_md(u), "", f"**Violations on unseen tasks**: L_test > L_B* in {nb} of "
                f"{len(unseen)}; P(M_a) < 0.89 in {npm} of {len(unseen)}.", "",
                _fig("unseen_tasks", "L_test / L_B* and P(M_a) on unseen tasks")]
        if nb:
            differ.append(f"On unseen tasks the bound L_test <= L_B* failed in {nb} of "
                          f"{len(unseen)} cases. Proposition 1 bounds the error over the "
                          "distribution the training samples were drawn from (random "
                          "tracking in viscous mode); the test tasks are recorded in "
                          "transparent mode, with other postures, speeds and loads, so "
                          "the i.i.d. assumption behind the bound does not cover them.")
    # SCA vs DZA
    sca = test[test.model == ("4hnn" if "4hnn" in models else models[0])]
    s = pd.DataFrame([{"joint": JOINT_LABEL[j], **{
        f"{metric} {c.upper()}": sca[sca.joint == j][f"{key}_{c}"].mean()
        for metric, key in (("P(M_a)", "p_ma"), ("PCI", "pci"))
        for c in ("sca0.15", "sca0.2", "dza")}} for j in ("shoulder_elv", "elbow_flexion")])
    out += ["## SCA vs DZA (offline)", "", _md(s), "",
            _fig("sca_vs_dza", "P(M_a) and average PCI per subject, SCA and DZA")]
    for j in ("shoulder_elv", "elbow_flexion"):
        d = sca[sca.joint == j]
        better_p = d.p_ma_dza.mean() > max(d["p_ma_sca0.15"].mean(), d["p_ma_sca0.2"].mean())
        better_c = d.pci_dza.mean() > max(d["pci_sca0.15"].mean(), d["pci_sca0.2"].mean())
        if not (better_p and better_c):
            differ.append(
                f"SCA vs DZA, {JOINT_LABEL[j]}: the paper finds DZA higher on both P(M_a) "
                f"and PCI; here DZA is {'higher' if better_p else 'not higher'} on P(M_a) "
                f"and {'higher' if better_c else 'not higher'} on PCI (means "
                f"{d.pci_dza.mean():.2f} vs SCA 0.2 {d['pci_sca0.2'].mean():.2f} N·m). "
                "With our thresholds the dead-zone keeps τ_r at 0 for most samples of "
                "this joint, while scaling passes a small fraction of every estimate.")
    # comparisons with the paper's numbers
    for m in models:
        d = test[test.model == m]
        gain = float((d.p_ma_dza - d.p_ma_da).mean())
        ref = paper.P_MA_GAIN.get(m)
        if ref is not None and abs(gain - ref) > 0.05:
            differ.append(f"{MODEL_LABEL[m]}: P(M_a) gain {gain:.2f} vs the paper's {ref}; "
                          f"P(M_a) without the dead-zone is {d.p_ma_da.mean():.2f} here. "
                          "Our simulated estimators have a different error level and "
                          "torque distribution than the real subjects.")
    for (m, joint), ref in paper.PCI.items():
        d = test[(test.model == m) & (test.joint == joint)]
        if len(d) and abs(d.pci_dza.mean() - ref) > 0.5:
            differ.append(f"{MODEL_LABEL[m]} {JOINT_LABEL[joint]} PCI {d.pci_dza.mean():.2f} "
                          f"N·m vs the paper's {ref}: PCI scales with how far |τ̂_h| exceeds "
                          f"T_dz; our mean |τ_h| on the test trials is "
                          f"{_mean_abs_tau(res, joint):.1f} N·m and its L_B* "
                          f"{d.l_b_star.mean():.2f} N·m; the paper reports neither "
                          "torque scale.")
    return out


def _mean_abs_tau(res, joint) -> float:
    d = res["guarantee"]
    d = d[(d.split == "test") & (d.joint == joint)]
    return float(d.tau_abs_mean.mean())


def _assistance_section(res: dict, differ: list[str]) -> list[str]:
    df = res["assistance_flat"]
    o = res["orderings"]
    conds = [c for c in ("tr", "da", "dza", "sca0.15", "sca0.2") if c in set(df.condition)]
    agg = df.groupby("condition").agg(
        ISJ=("isj", "mean"), LDLJ=("ldlj", "mean"), activation=("activation", "mean"),
        cocontraction=("cocontraction", "mean"), tau_h_sh=("tau_h_abs_shoulder", "mean"),
        tau_h_el=("tau_h_abs_elbow", "mean"), p_ma_sh=("p_ma_shoulder", "mean"),
        p_ma_el=("p_ma_elbow", "mean"), pci_sh=("pci_shoulder", "mean"),
        pci_el=("pci_elbow", "mean"), track_sh=("track_err_deg_shoulder", "mean"),
        track_el=("track_err_deg_elbow", "mean")).reindex(conds).reset_index()
    agg["condition"] = agg.condition.str.upper()
    th = np.array(list(res["thresholds"].values()))
    n_sub = df.subject.nunique()
    out = ["## Experiment 2: EMG assistance in closed loop (simulated human)", "",
           f"{n_sub} simulated subject(s) × {df.task.nunique()} task(s) × {len(conds)} "
           "condition(s); 4HNN trained on 3 random-tracking trials in viscous mode; "
           "conditions in a random order per subject, same noise seeds across conditions, "
           "every trial from the same familiarised adaptation state.", "",
           f"Mean thresholds T_dz: shoulder {th[:, 0].mean():.2f} N·m (paper "
           f"{paper.T_DZ_MEAN['shoulder_elv']}), elbow {th[:, 1].mean():.2f} N·m (paper "
           f"{paper.T_DZ_MEAN['elbow_flexion']}).", "",
           "Averages over subjects and tasks (τ_h: the human's muscle torque, |mean| in "
           "N·m; P(M_a) and PCI online, τ_r against τ_h; tracking error RMS in degrees):", "",
           _md(agg), ""]
    per = df.pivot_table(index="subject", columns="condition", values=["isj", "activation"],
                         aggfunc="mean")
    per.columns = [f"{a} {b.upper()}" for a, b in per.columns]
    out += ["Per subject (averaged over tasks):", "", _md(per.reset_index()), "",
            _fig("assistance", "ISJ and mean normalised activation per subject and task; "
                               "AVE: average")]
    if "dza_vs_tr_activation_pct" in o:
        a_tr, a_da = o["dza_vs_tr_activation_pct"], o["dza_vs_da_activation_pct"]
        isj = {c: o[c]["isj"] for c in ("tr", "da", "dza")}
        out += ["**Orderings in our simulation**:", "",
                f"- ISJ: {o['isj_order'].upper()} (DZA {isj['dza']:.0f}, TR {isj['tr']:.0f}, "
                f"DA {isj['da']:.0f}; paper: {paper.ISJ_ORDER}).",
                f"- activation: {o['activation_order'].upper()}; DZA vs TR {a_tr:+.1f} % "
                f"(paper {paper.ACTIVATION_DZA_VS_TR} %), DZA vs DA {a_da:+.1f} % (paper "
                f"{paper.ACTIVATION_DZA_VS_DA} %).", ""]
        c = {k: float(agg.set_index("condition").loc[k.upper(), "cocontraction"])
             for k in ("tr", "da", "dza")}
        t = {k: float(agg.set_index("condition").loc[k.upper(), "tau_h_sh"])
             for k in ("tr", "da", "dza")}
        if a_tr > 0:
            differ.append(
                f"Muscle activation: DZA is {a_tr:+.1f} % vs TR here (paper −8.9 %). The "
                f"assistance does lower the simulated human's own shoulder torque (mean "
                f"|τ_h| TR {t['tr']:.2f}, DZA {t['dza']:.2f}, DA {t['da']:.2f} N·m), but "
                f"the human model raises co-contraction with tracking error and with "
                f"interaction torque it did not expect (mean c: TR {c['tr']:.3f}, DZA "
                f"{c['dza']:.3f}, DA {c['da']:.3f}), and in the activation average that "
                "co-contraction outweighs the lower agonist drive. The paper's subjects may "
                "well have adapted to the assistance with less co-contraction than our "
                "model assumes; its co-contraction gains are literature-motivated "
                "assumptions, not fitted, and `scripts/study_cocontraction.py` shows how "
                "the ordering moves with them.")
        if isj["dza"] > 1.15 * isj["tr"]:
            differ.append(f"Smoothness: DZA ISJ is {100 * (isj['dza'] / isj['tr'] - 1):.0f} % "
                          "above TR (paper: comparable).")
        if isj["da"] < max(isj["tr"], isj["dza"]):
            differ.append("Smoothness: DA is not the least smooth condition here (paper: "
                          "it is).")
        if a_da > 0:
            differ.append(f"Activation DZA vs DA {a_da:+.1f} % (paper −6.0 %).")
    differ.append("Closed-loop results come from a simulated human (motor control model of "
                  "`emgdz.sim.human`), not from people; the ABLE parameters marked ASSUMED "
                  "in `configs/robot/able.yaml` and the human model's gains are not "
                  "identified on real data.")
    return out
