"""The paper's figures, one function each: ``(results, ax=None) -> Figure``.

Each takes the tables the experiments return (pandas DataFrames) and draws the data
behind the figure; tests check the data, not pixels.
"""

from __future__ import annotations

import numpy as np

MODEL_ORDER = ("mvlr", "nlmap", "4hnn", "lstm", "cnn_lstm")
MODEL_LABEL = {"mvlr": "MVLR", "nlmap": "NLMap", "4hnn": "4HNN", "lstm": "LSTM",
               "cnn_lstm": "CNN-LSTM"}
JOINT_LABEL = {"shoulder_elv": "shoulder", "elbow_flexion": "elbow"}


def _axes(ax, nrows, ncols, size):
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(nrows, ncols, figsize=size, squeeze=False)
        return fig, ax
    ax = np.atleast_2d(ax)
    return ax.flat[0].figure, ax


def _models(df):
    return [m for m in MODEL_ORDER if m in set(df["model"])]


def assistance_types(tau_h, tau_hat, t_dz, s=0.2, ax=None):
    """τ_r against τ_h under DA, SCA and DZA (Fig. assistance type), with the matched region
    (same sign, |τ_r| <= |τ_h|) shaded."""
    from emgdz.control import DeadZone, Direct, Scaled
    from emgdz.metrics import matched_probability

    fig, ax = _axes(ax, 3, 1, (5, 9))
    lim = float(np.quantile(np.abs(tau_h), 0.995)) * 1.1
    for a, (name, mod) in zip(ax[:, 0], (("DA", Direct()), (f"SCA (s = {s})", Scaled(s)),
                                          (f"DZA (T_dz = {t_dz:.2f} N·m)", DeadZone(t_dz))),
                              strict=True):
        tau_r = mod(tau_hat)
        x = np.array([-lim, 0, lim])
        a.fill_between(x, 0, x, color="tab:green", alpha=0.15, label="matched region")
        a.scatter(tau_h, tau_r, s=2, alpha=0.3)
        a.set_title(f"{name}: P(M_a) = {float(matched_probability(tau_r, tau_h)):.2f}")
        a.set_xlim(-lim, lim)
        a.set_ylim(-lim, lim)
        a.set_xlabel("τ_h (N·m)")
        a.set_ylabel("τ_r (N·m)")
        a.axhline(0, color="k", lw=0.5)
        a.axvline(0, color="k", lw=0.5)
    ax[0, 0].legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    return fig


def _paired_points(a, d, models, left, right) -> None:
    """Per model, the subjects' values of two columns side by side: ``left`` / ``right``
    are (column, colour, legend label)."""
    for i, m in enumerate(models):
        dm = d[d.model == m]
        for off, (col, color, label) in ((-0.15, left), (0.15, right)):
            a.scatter(np.full(len(dm), i + off), dm[col], s=10, color=color,
                      label=label if i == 0 else None)
    a.set_xticks(range(len(models)), [MODEL_LABEL[m] for m in models])


def guarantee_a(df, ax=None):
    """L_test and L_B* per model and joint; a gray line per subject (Fig. guarantee A)."""
    fig, ax = _axes(ax, 1, 2, (11, 4))
    models = _models(df)
    for a, joint in zip(ax[0], ("shoulder_elv", "elbow_flexion"), strict=True):
        d = df[df.joint == joint]
        for _, g in d.groupby("subject"):
            g = g.set_index("model").reindex(models)
            xs = np.arange(len(models))
            a.plot(xs - 0.15, g["l_test"], color="0.75", lw=0.7)
            a.plot(xs + 0.15, g["l_b_star"], color="0.75", lw=0.7)
        _paired_points(a, d, models, ("l_test", "tab:blue", "L_test"),
                       ("l_b_star", "tab:red", "L_B*"))
        a.set_ylabel("N·m")
        a.set_title(f"{JOINT_LABEL[joint]}: L_test <= L_B* in "
                    f"{int(d.bound_holds.sum())}/{len(d)}")
        a.legend(fontsize=8)
    fig.tight_layout()
    return fig


def guarantee_b(df, ax=None):
    """P(M_a) without (T_dz = 0) and with the dead-zone (T_dz = 2 L_B*); the line at
    P_B* = 0.89 (Fig. guarantee B)."""
    from emgdz.bound import P_B_STAR

    fig, ax = _axes(ax, 1, 2, (11, 4))
    models = _models(df)
    for a, joint in zip(ax[0], ("shoulder_elv", "elbow_flexion"), strict=True):
        d = df[df.joint == joint]
        for _, g in d.groupby("subject"):
            g = g.set_index("model").reindex(models)
            for i in range(len(models)):
                a.plot([i - 0.15, i + 0.15], [g["p_ma_da"].iloc[i], g["p_ma_dza"].iloc[i]],
                       color="0.75", lw=0.7)
        _paired_points(a, d, models, ("p_ma_da", "tab:orange", "T_dz = 0"),
                       ("p_ma_dza", "tab:green", "T_dz = 2 L_B*"))
        a.axhline(P_B_STAR, color="k", ls="--", lw=0.8, label=f"P_B* = {P_B_STAR:.2f}")
        a.set_ylim(0, 1.02)
        a.set_ylabel("P(M_a)")
        a.set_title(JOINT_LABEL[joint])
        a.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    return fig


def error_distributions(hists: dict, bins: np.ndarray, ax=None):
    """Estimation-error distributions τ_h − τ̂_h: a curve per subject, a panel per model and
    joint (Fig. error distribution). ``hists[(subject, model)][joint]`` are counts."""
    models = [m for m in MODEL_ORDER if any(k[1] == m for k in hists)]
    fig, ax = _axes(ax, 2, len(models), (3 * len(models), 5.5))
    centers = 0.5 * (bins[1:] + bins[:-1])
    width = bins[1] - bins[0]
    for j, joint in enumerate(("shoulder_elv", "elbow_flexion")):
        for i, m in enumerate(models):
            a = ax[j, i]
            for (_, model), h in hists.items():
                if model == m:
                    c = np.asarray(h[joint], dtype=float)
                    a.plot(centers, c / max(c.sum() * width, 1e-12), lw=0.7)
            a.axvline(0, color="k", lw=0.5)
            a.set_title(f"{MODEL_LABEL[m]} {JOINT_LABEL[joint]}", fontsize=9)
            a.set_xlabel("τ_h − τ̂_h (N·m)", fontsize=8)
    fig.tight_layout()
    return fig


def pci_per_model(df, paper: dict | None = None, ax=None):
    """Average PCI with the dead-zone per model and joint (Fig. PCI compare); the paper's
    values (where it gives them) as black marks."""
    fig, ax = _axes(ax, 1, 1, (7, 4))
    a = ax[0, 0]
    models = _models(df)
    xs = np.arange(len(models))
    for off, joint, color in ((-0.2, "shoulder_elv", "tab:blue"),
                              (0.2, "elbow_flexion", "tab:red")):
        vals = [df[(df.model == m) & (df.joint == joint)]["pci_dza"].mean() for m in models]
        a.bar(xs + off, vals, width=0.4, color=color, label=f"{JOINT_LABEL[joint]} (ours)")
        if paper:
            for x, m in zip(xs, models, strict=True):
                if (m, joint) in paper:
                    a.plot(x + off, paper[(m, joint)], "k_", ms=18, mew=2)
    a.plot([], [], "k_", ms=12, mew=2, label="paper")
    a.set_xticks(xs, [MODEL_LABEL[m] for m in models])
    a.set_ylabel("average PCI (N·m)")
    a.legend(fontsize=8)
    fig.tight_layout()
    return fig


def assistance_figure(df, ax=None):
    """ISJ (A) and mean normalised activation (B) per subject and task under each
    condition, with the average over subjects (AVE) (Fig. assistance)."""
    tasks = [t for t in ("ptt", "ltt", "rr", "pp") if t in set(df.task)]
    conds = [c for c in ("tr", "da", "dza", "sca0.15", "sca0.2") if c in set(df.condition)]
    subjects = sorted(set(df.subject), key=lambda s: int(s[1:])) + ["AVE"]
    fig, ax = _axes(ax, 2, len(tasks), (3.2 * len(tasks), 6.5))
    colors = {"tr": "tab:gray", "da": "tab:orange", "dza": "tab:green", "sca0.15": "tab:purple",
              "sca0.2": "tab:pink"}
    w = 0.8 / len(conds)
    for r, metric in enumerate(("isj", "activation")):
        for c_i, task in enumerate(tasks):
            a = ax[r, c_i]
            d = df[df.task == task]
            for k, cond in enumerate(conds):
                dc = d[d.condition == cond].set_index("subject")[metric]
                vals = [dc.get(s, np.nan) for s in subjects[:-1]] + [dc.mean()]
                a.bar(np.arange(len(subjects)) + (k - len(conds) / 2 + 0.5) * w, vals, w,
                      color=colors[cond], label=cond.upper())
            a.set_xticks(range(len(subjects)), subjects, fontsize=7)
            a.set_title(f"{task.upper()}: {'ISJ (m²/s⁵)' if metric == 'isj' else 'activation'}",
                        fontsize=9)
    ax[0, 0].legend(fontsize=7)
    fig.tight_layout()
    return fig


def sca_vs_dza(df, ax=None):
    """P(M_a) and average PCI per subject under SCA and DZA (Fig. SCA vs DZA), 4HNN (or
    the first model present), both joints."""
    fig, ax = _axes(ax, 2, 2, (11, 6))
    model = "4hnn" if "4hnn" in set(df.model) else _models(df)[0]
    for j, joint in enumerate(("shoulder_elv", "elbow_flexion")):
        d = df[(df.joint == joint) & (df.model == model)].sort_values(
            "subject", key=lambda s: s.str[1:].astype(int))
        x = np.arange(len(d))
        for r, metric in enumerate(("p_ma", "pci")):
            a = ax[r, j]
            for off, cond, color in ((-0.27, "sca0.15", "tab:purple"), (0, "sca0.2", "tab:pink"),
                                     (0.27, "dza", "tab:green")):
                a.bar(x + off, d[f"{metric}_{cond}"], 0.27, color=color, label=cond.upper())
            a.set_xticks(x, d["subject"], fontsize=7)
            a.set_title(f"{MODEL_LABEL[model]} {JOINT_LABEL[joint]}: "
                        f"{'P(M_a)' if metric == 'p_ma' else 'average PCI (N·m)'}", fontsize=9)
    ax[0, 0].legend(fontsize=7)
    fig.tight_layout()
    return fig


def unseen_tasks(df, ax=None):
    """The guarantee on unseen tasks: L_test / L_B* and P(M_a) with the dead-zone per test
    task, model and joint (ratio <= 1 means the bound holds)."""
    from emgdz.bound import P_B_STAR

    d = df[df.split != "test"]
    fig, ax = _axes(ax, 2, 2, (11, 6))
    tasks = [t for t in ("ptt", "ltt", "rr", "pp") if t in set(d.split)]
    models = _models(d) if len(d) else []
    for j, joint in enumerate(("shoulder_elv", "elbow_flexion")):
        dj = d[d.joint == joint]
        for i, m in enumerate(models):
            for k, task in enumerate(tasks):
                x = i + (k - len(tasks) / 2 + 0.5) * 0.8 / max(len(tasks), 1)
                dm = dj[(dj.model == m) & (dj.split == task)]
                ax[0, j].scatter(np.full(len(dm), x), dm.l_test / dm.l_b_star, s=8,
                                 color=f"C{k}", label=task.upper() if i == 0 else None)
                ax[1, j].scatter(np.full(len(dm), x), dm.p_ma_dza, s=8, color=f"C{k}")
        ax[0, j].axhline(1.0, color="k", ls="--", lw=0.8)
        ax[1, j].axhline(P_B_STAR, color="k", ls="--", lw=0.8)
        for r in range(2):
            ax[r, j].set_xticks(range(len(models)), [MODEL_LABEL[m] for m in models])
        ax[0, j].set_title(f"{JOINT_LABEL[joint]}: L_test / L_B* on unseen tasks", fontsize=9)
        ax[1, j].set_title(f"{JOINT_LABEL[joint]}: P(M_a) with T_dz = 2 L_B*", fontsize=9)
    if tasks:
        ax[0, 0].legend(fontsize=7)
    fig.tight_layout()
    return fig


FIGURES = {"assistance_types": assistance_types, "guarantee_a": guarantee_a,
           "guarantee_b": guarantee_b, "error_distributions": error_distributions,
           "pci_per_model": pci_per_model, "assistance": assistance_figure,
           "sca_vs_dza": sca_vs_dza, "unseen_tasks": unseen_tasks}
