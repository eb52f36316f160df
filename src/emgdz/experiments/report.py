"""``report.md`` and ``report.html``: the run written up as a short paper.

Order: the protocol of this run beside the paper's; how to run the full reproduction and
how long it takes; every claim of the paper in one table (paper / ours / holds?), computed
from the experiment tables; each difference explained once; then the experiments in detail
with their figures. Every number is computed here from the results; the paper's values
come from :mod:`emgdz.experiments.paper`.

Other modules add sections without editing this file: :func:`register_section` takes a
function ``(res, report) -> list[str]`` (markdown lines) that may also append to
``report.claims`` (:class:`Claim`) and ``report.differences`` (one string per difference).
"""

from __future__ import annotations

import base64
import html
import re
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from emgdz._core.io import atomic_write_text
from emgdz.bound import P_B_STAR
from emgdz.experiments import paper
from emgdz.plots.style import MODEL_LABEL, MODEL_ORDER

JOINT_LABEL = {"shoulder_elv": "shoulder", "elbow_flexion": "elbow"}
JOINTS = ("shoulder_elv", "elbow_flexion")

#: The last measured full reproduction (``emgdz evaluate`` with the defaults: 17 + 5
#: simulated subjects, 10 trials of 30 s, five models), on the 2-core development machine.
FULL_RUN = {"command": "emgdz evaluate --out runs", "seconds": 197.7,
            "machine": "a 2-core CPU machine (2 worker processes, no GPU, numba installed; "
                       "the default cohort already cached, simulating it takes about 20 s "
                       "more; nothing else computing)"}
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


_SECTIONS: list[tuple[str, Callable]] = []


def register_section(fn: Callable, *, name: str | None = None) -> Callable:
    """Add a section ``fn(res, report) -> list[str]`` after the built-in ones (usable as a
    decorator). Registering the same name again replaces it."""
    key = name or f"{fn.__module__}.{fn.__qualname__}"
    _SECTIONS[:] = [(k, f) for k, f in _SECTIONS if k != key]
    _SECTIONS.append((key, fn))
    return fn


# --- formatting ---------------------------------------------------------------------------
def _num(v, digits: int = 2, unit: str = "") -> str:
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "–"
    s = f"{v:.{digits}f}"
    return f"{s} {unit}".rstrip()


def _count(bad: int, n: int) -> str:
    return f"{int(bad)}/{int(n)}"


def _pct(v: float) -> str:
    return f"{v:+.1f} %"


def _duration(seconds: float) -> str:
    seconds = float(seconds)
    m, s = divmod(int(round(seconds)), 60)
    if not m:
        return f"{seconds:.1f} s"
    return f"{m} min {s:02d} s" if s else f"{m} min"


def _md(df: pd.DataFrame) -> str:
    """A markdown table; cells are already formatted strings (floats get 2 decimals)."""
    cols = list(df.columns)
    lines = ["| " + " | ".join(str(c) for c in cols) + " |",
             "|" + "|".join("---" for _ in cols) + "|"]
    for _, r in df.iterrows():
        cells = []
        for c in cols:
            v = r[c]
            if isinstance(v, (float, np.floating)):
                cells.append(_num(float(v)))
            elif isinstance(v, (bool, np.bool_)):
                cells.append("yes" if v else "no")
            else:
                cells.append(str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _fig(name: str, caption: str) -> str:
    return f"![{caption}](figures/{name}.png)\n\n*{caption}* ([PDF](figures/{name}.pdf))\n"


def _close(ours: float, ref: float) -> bool:
    return abs(ours - ref) <= TOLERANCE * abs(ref)


def _yn(b: bool) -> str:
    return "yes" if b else "no"


# --- the report ---------------------------------------------------------------------------
def write_report(run, res: dict) -> None:
    """Write ``report.md`` and ``report.html`` (figures inline) into the run folder."""
    from emgdz.experiments import report_guarantee as rg

    rep = Report()
    if "guarantee" in res:
        rep.body += _guarantee_section(res, rep)
        rep.body += rg.envelope_section(res) + rg.premises_section(res)
    if "assistance" in res:
        rep.body += _assistance_section(res, rep)
        rep.body += rg.online_section(res)
    if "thresholds_summary" in res:
        from emgdz.experiments.report_thresholds import thresholds_section

        rep.body += thresholds_section(res, rep.differences)
    from emgdz.experiments.validate import validate_section

    rep.body += validate_section(res, rep)
    for _, fn in _SECTIONS:
        rep.body += list(fn(res, rep) or [])
    rep.differences.append(
        "Every result here comes from simulated subjects unless `--data` names the public "
        "dataset: a simulated human (motor control of `emgdz.sim.human`) with the ABLE "
        "parameters marked ASSUMED in `configs/robot/able.yaml`, not identified on people. "
        "No parameter differs between control conditions and none was tuned toward the "
        "paper's numbers.")
    out = [f"# Reproduction of Hoang et al.: {_kind_title(res['kind'])}", ""]
    out += _abstract(res, rep)
    out += rg.headline(res)
    out += _protocol_section(res)
    out += _claims_section(rep)
    out += ["## Where we differ from the paper, and why we think so", ""]
    out += [f"{i}. {d}" for i, d in enumerate(rep.differences, 1)] or ["(none)"]
    out += [""] + rep.body
    out += ["Tables are in `tables/` (CSV and Parquet), figures in `figures/` (PDF and "
            "300-dpi PNG).", ""]
    text = "\n".join(out) + "\n"
    atomic_write_text(run.file("report.md"), text)
    atomic_write_text(run.file("report.html"), to_html(text, run.path))


def _kind_title(kind: str) -> str:
    return {"all": "both experiments", "guarantee": "experiment 1 (the guarantee)",
            "assistance": "experiment 2 (closed-loop assistance)",
            "sca": "SCA vs DZA offline",
            "validate": "validation of the simulated human",
            "robustness": "experiment 2 across plausible simulated humans"}.get(kind, kind)


def _abstract(res: dict, rep: Report) -> list[str]:
    rated = [c for c in rep.claims if c.holds in ("yes", "no")]
    held = sum(c.holds == "yes" for c in rated)
    scale = "a reduced (`--quick`) run" if res["config"].get("quick") else "the full protocol"
    return [f"This report was generated by `emgdz` from {scale}. Of the paper's "
            f"{len(rated)} checkable claims, **{held} hold** in this run and "
            f"{len(rated) - held} do not; each is listed below with the value we computed, "
            "and each difference is explained once.", ""]


def _protocol_section(res: dict) -> list[str]:
    cfg = res["config"]
    p = paper.PROTOCOL
    g = res.get("guarantee")
    test = g[g.split == "test"] if g is not None else None
    rows = []
    data = f"`{cfg['data']}` (public layout)" if cfg.get("data") else \
        "simulated cohort (ABLE arm + 8-muscle human arm), cached"
    rows.append(("Data", p["data"], data))
    if test is not None:
        n_sub = test.subject.nunique()
        tasks = [t for t in ("ptt", "ltt", "rr", "pp") if t in set(g.split)]
        n_test = int(test.groupby("subject").n_test.first().mean()) if len(test) else 0
        rows += [
            ("Subjects, experiment 1", str(p["subjects_exp1"]), str(n_sub)),
            ("Trials per subject", p["trials"],
             f"{cfg['trials']} random-tracking trials"
             + (f" + one each of {', '.join(t.upper() for t in tasks)} (unseen tasks)"
                if tasks else "")),
            ("Trial duration", p["duration"], _num(cfg.get("duration"), 0, "s")),
            ("Split", p["split"], f"3 train / {cfg['trials'] - 3} test trials "
                                  f"(mean {n_test} test samples per subject)"),
            ("Models", p["models"], ", ".join(MODEL_LABEL[m] for m in MODEL_ORDER
                                              if m in set(test.model))),
            ("δ (confidence 1 − δ)", p["delta"], ", ".join(
                f"{d:g}" for d in sorted(set(test.delta)))),
            ("R", p["R"], f"rule `{', '.join(sorted(set(test.R_rule)))}` "
                          f"(`max-abs-y`: max_i |τ_h,i| of the training sample): "
                          f"{_num(test.R.min())}–{_num(test.R.max())} N·m across subjects "
                          "and joints" if "R_rule" in test else
             f"max_i |τ_h,i| of the training sample: {_num(test.R.min())}–"
             f"{_num(test.R.max())} N·m across subjects and joints"),
            ("Estimation delay", "0.1 s (electromechanical delay)",
             ", ".join(f"{e}: {_num(d.delay_s.median(), 2, 's')}" for e, d in
                       res.get("guarantee_all", g).groupby("envelope"))
             if "envelope" in g else "0.1 s"),
            ("C", "max_i ‖h(x_i)‖ over the training sample", "same rule"),
        ]
    rows.append(("Seeds", p["seeds"], f"{cfg['seed']} (cohort, training and noise)"))
    kinds = list(cfg.get("envelopes") or ["zero-phase"])
    rows.append(("EMG envelope", p["envelope"], "same filters; the models are trained on the "
                 f"**{kinds[0]}** form (forward filters only: what the real-time pipeline "
                 "computes)" + (f", and, side by side in experiment 1, on the "
                                f"{' and '.join(kinds[1:])} form (`emgFilt.csv`)"
                                if len(kinds) > 1 else "")
                 + "; the closed loop of experiment 2 runs the causal streaming form"))
    if "assistance" in res:
        a = res["assistance"]
        rows += [("Subjects, experiment 2", str(p["subjects_exp2"]),
                  f"{a.subject.nunique()} (simulated)"),
                 ("Tasks, experiment 2", p["tasks_exp2"],
                  ", ".join(t.upper() for t in ("ptt", "ltt", "rr", "pp")
                            if t in set(a.task))),
                 ("Conditions, experiment 2", p["conditions_exp2"],
                  ", ".join(_cond(c) for c in ("dza", "da", "tr", "sca0.15", "sca0.2")
                            if c in set(a.condition))),
                 ("Training, experiment 2", p["training_exp2"],
                  f"3 random-tracking trials of {_num(cfg.get('duration'), 0, 's')} in "
                  "viscous mode (4HNN)")]
    scale = "reduced (`--quick`)" if cfg.get("quick") else "full"
    rows.append(("Scale of this run", "–", f"{scale}; wall time "
                 f"{_duration(res.get('seconds', float('nan')))} with {cfg['jobs']} "
                 f"worker(s) ({cfg['executor']} executor; finished jobs are reused)"))
    df = pd.DataFrame(rows, columns=["", "paper", "this run"])
    full = FULL_RUN
    return ["## Protocol", "", _md(df), "",
            f"**Full reproduction**: `{full['command']}` (no `--quick`) took "
            f"{_duration(full['seconds'])} when last measured on {full['machine']}; a rerun "
            "with the same options reuses finished jobs. `--data DIR` runs experiment 1 "
            "on the public dataset instead of the simulated cohort.", ""]


def _claims_section(rep: Report) -> list[str]:
    df = pd.DataFrame([{"claim of the paper": c.claim, "paper": c.paper, "ours": c.ours,
                        "holds?": c.holds, "criterion": c.criterion} for c in rep.claims])
    if df.empty:
        return ["## Claims", "", "(no claim is checkable from this run)", ""]
    return ["## The paper's claims, checked", "", _md(df), "",
            f"A numeric claim holds when ours is within ±{TOLERANCE:.0%} of the paper's "
            "value; an ordering or bound holds when it holds in every case counted.", ""]


# --- experiment 1 ---------------------------------------------------------------------------
def _guarantee_section(res: dict, rep: Report) -> list[str]:
    df = res["guarantee"]
    test = df[df.split == "test"]
    models = [m for m in MODEL_ORDER if m in set(test.model)]
    n_bound = int((test.l_test > test.l_b_star).sum())
    n_pma = int((test.p_ma_dza < P_B_STAR).sum())
    pmin = float(test.p_ma_dza.min())
    res["violations_total"] = {"l_test_gt_l_b": n_bound, "p_ma_lt_bound": n_pma,
                               "cases": len(test), "min_p_ma_dza": pmin}
    if models:
        rep.claims += [
            Claim("L_test ≤ L_B* for every model, subject and joint (Prop. 1)", "all",
                  f"{_count(len(test) - n_bound, len(test))}", _yn(n_bound == 0),
                  "no violation"),
            Claim("P(M_a) ≥ P_B* = 0.89 with T_dz = 2 L_B*, always (Thm. 1)", "always",
                  f"{_count(len(test) - n_pma, len(test))}", _yn(n_pma == 0),
                  "no violation"),
            Claim("Minimum observed P(M_a) with the dead-zone", f"{paper.P_MA_MIN:.2f}",
                  f"{pmin:.3f}", _yn(pmin >= paper.P_MA_MIN), "ours ≥ paper")]
    gains = {m: float((test[test.model == m].p_ma_dza - test[test.model == m].p_ma_da)
                      .mean()) for m in models}
    if models:
        rep.claims.append(Claim(
            "Mean P(M_a) gain of the dead-zone over none, per model",
            " / ".join(f"{paper.P_MA_GAIN[m]:.2f}" for m in models),
            " / ".join(f"{gains[m]:.2f}" for m in models),
            _yn(all(_close(gains[m], paper.P_MA_GAIN[m]) for m in models)),
            "each within tolerance (" + " / ".join(MODEL_LABEL[m] for m in models) + ")"))
        off = [f"{MODEL_LABEL[m]} {gains[m]:.2f} vs {paper.P_MA_GAIN[m]:.2f}" for m in models
               if not _close(gains[m], paper.P_MA_GAIN[m])]
        if off:
            da = float(test.p_ma_da.mean())
            rep.differences.append(
                f"P(M_a) gain of the dead-zone (ours vs paper): {'; '.join(off)}. The gain "
                f"is 1 − P(M_a) without the dead-zone once the dead-zone reaches ≈1; ours "
                f"starts from P(M_a) = {da:.2f} without it, which depends on the error level "
                "and torque distribution of our simulated subjects, not on the method.")
    pci = {(m, j): float(test[(test.model == m) & (test.joint == j)].pci_dza.mean())
           for m in models for j in JOINTS}
    rep.claims += _pci_claims(models, pci)
    _pci_difference(res, models, pci, rep)
    rep.claims += _training_claims(test, models)
    out = ["## Experiment 1: the general performance guarantee", "",
           f"{test.subject.nunique()} subject(s) × {len(models)} model(s) × 2 joints; per "
           "subject the first 3 random-tracking trials train (stage 1, then the bounded "
           "heads), the others test. T_dz = 2 L_B* per subject, model and joint (Remark 1).",
           "", _md(_model_table(test, models)), "",
           f"**Violations**: L_test > L_B* in {_count(n_bound, len(test))} subject × model "
           f"× joint cases; P(M_a) < P_B* = {P_B_STAR:.4f} in {_count(n_pma, len(test))}. "
           f"Minimum P(M_a) with the dead-zone: {pmin:.3f} (paper {paper.P_MA_MIN}).", "",
           _md(_gain_table(test, models)), "",
           _fig("guarantee_a", "L_test (circles) and L_B* (triangles) per subject, linked, "
                "per model and joint"),
           _fig("guarantee_b", "P(M_a) without (DA) and with (DZA) the dead-zone per "
                "subject; dashed: P_B* = 0.89 of Theorem 1"),
           _fig("error_distributions", "Estimation-error distributions per subject (steps) "
                "with the Gaussian of the same mean and SD (dashed)"),
           _fig("pci_per_model", "Average PCI with the dead-zone: mean ± SD over subjects, "
                "each subject a dot, the paper's value a black bar"),
           _fig("assistance_types", "τ_r against τ_h under DA, SCA and DZA for one subject "
                "(shaded: matched)")]
    out += _normality(test, models)
    out += _detail(test)
    out += _unseen(df, rep)
    out += _sca(test, models, rep)
    return out


def _model_table(test: pd.DataFrame, models) -> pd.DataFrame:
    rows = []
    for m in models:
        for j in JOINTS:
            d = test[(test.model == m) & (test.joint == j)]
            rows.append({
                "model": MODEL_LABEL[m], "joint": JOINT_LABEL[j],
                "L_B* (N·m)": _num(d.l_b_star.mean()), "L_test (N·m)": _num(d.l_test.mean()),
                "L_test > L_B*": _count((d.l_test > d.l_b_star).sum(), len(d)),
                "P(M_a), DA": _num(d.p_ma_da.mean()), "P(M_a), DZA": _num(d.p_ma_dza.mean()),
                "min P(M_a), DZA": _num(d.p_ma_dza.min()),
                "P(M_a) < 0.89": _count((d.p_ma_dza < P_B_STAR).sum(), len(d)),
                "PCI, DZA (N·m)": _num(d.pci_dza.mean()),
                "PCI, paper (N·m)": _num(paper.PCI.get((m, j))),
                "k* (median)": str(int(round(float(d.k_star.median())))),
                "training (s)": _num(d.train_seconds.mean(), 1)})
    return pd.DataFrame(rows)


def _gain_table(test: pd.DataFrame, models) -> pd.DataFrame:
    """The paper gives the P(M_a) gain per model (both joints together): so do we."""
    rows = []
    for m in models:
        d = test[test.model == m]
        rows.append({"model": MODEL_LABEL[m], "P(M_a), DA": _num(d.p_ma_da.mean()),
                     "P(M_a), DZA": _num(d.p_ma_dza.mean()),
                     "gain, ours (both joints)": _num((d.p_ma_dza - d.p_ma_da).mean()),
                     "gain, paper": _num(paper.P_MA_GAIN.get(m))})
    return pd.DataFrame(rows)


def _pci_claims(models, pci) -> list[Claim]:
    out = []
    simple = [m for m in ("mvlr", "nlmap") if m in models]
    deep = [m for m in ("4hnn", "lstm", "cnn_lstm") if m in models]
    if simple and deep:
        ok = {j: min(pci[(m, j)] for m in deep) > max(pci[(m, j)] for m in simple)
              for j in JOINTS}
        out.append(Claim(
            "PCI rises from MVLR and NLMap to the deep models", "yes",
            "; ".join(f"{JOINT_LABEL[j]}: {'yes' if ok[j] else 'no'}" for j in JOINTS),
            _yn(all(ok.values())), "every deep model above both simple ones, per joint"))
    for (m, j), ref in paper.PCI.items():
        if m in models and m != "cnn_lstm":            # LSTM and CNN-LSTM share one pair
            ours = pci[(m, j)]
            if m == "lstm" and "cnn_lstm" in models:
                ours = 0.5 * (pci[("lstm", j)] + pci[("cnn_lstm", j)])
            name = "LSTM / CNN-LSTM" if m == "lstm" else MODEL_LABEL[m]
            out.append(Claim(f"Average PCI with DZA, {name}, {JOINT_LABEL[j]}",
                             _num(ref, 1, "N·m"), _num(ours, 2, "N·m"),
                             _yn(_close(ours, ref)), "within tolerance"))
    return out


def _pci_difference(res, models, pci, rep: Report) -> None:
    pairs = [(m, j) for (m, j) in paper.PCI if m in models and not _close(pci[(m, j)],
                                                                           paper.PCI[(m, j)])]
    if not pairs:
        return
    test = res["guarantee"][res["guarantee"].split == "test"]
    tau = {j: float(test[test.joint == j].tau_abs_mean.mean()) for j in JOINTS}
    lbs = {j: float(test[test.joint == j].l_b_star.mean()) for j in JOINTS}
    zero = [f"{MODEL_LABEL[m]} {JOINT_LABEL[j]}" for (m, j) in pairs if pci[(m, j)] < 0.01]
    listing = "; ".join(f"{MODEL_LABEL[m]} {JOINT_LABEL[j]} {pci[(m, j)]:.2f} vs "
                        f"{paper.PCI[(m, j)]}" for m, j in pairs)
    rep.differences.append(
        f"Average PCI with the dead-zone is lower than the paper's ({listing}; N·m). PCI "
        "counts only what exceeds T_dz = 2 L_B*: our mean |τ_h| on the test trials is "
        + ", ".join(f"{tau[j]:.1f} N·m ({JOINT_LABEL[j]})" for j in JOINTS)
        + " against a mean T_dz of " + ", ".join(f"{2 * lbs[j]:.1f} N·m" for j in JOINTS)
        + ", so the estimate rarely leaves the dead-zone"
        + (f" (PCI ≈ 0 for {', '.join(zero)}: τ_r = 0 on almost every sample)" if zero
           else "")
        + ". The paper reports neither its torque scale nor its thresholds in experiment 1.")


def _training_claims(test, models) -> list[Claim]:
    out = []
    secs = {m: float(test[test.model == m].train_seconds.mean()) for m in models}
    for m, (op, lim) in paper.TRAINING_SECONDS.items():
        if m in secs:
            ok = secs[m] < lim if op == "<" else secs[m] > lim
            out.append(Claim(f"Training time, {MODEL_LABEL[m]}",
                             f"{'under' if op == '<' else 'over'} {_duration(lim)}",
                             _duration(secs[m]), "n/a" if op == ">" else _yn(ok),
                             "different hardware and data size: not comparable" if op == ">"
                             else "ours under the paper's limit"))
    return out


def _normality(test, models) -> list[str]:
    rows = []
    for m in models:
        d = test[test.model == m]
        rows.append({"model": MODEL_LABEL[m], "mean (N·m)": _num(d.err_mean.mean()),
                     "SD (N·m)": _num(d.err_std.mean()), "skewness": _num(d.err_skewness.mean()),
                     "excess kurtosis": _num(d.err_kurtosis.mean()),
                     "normality rejected (p < 0.05)": _count(
                         (d.err_normaltest_p < 0.05).sum(), len(d))})
    return ["### Is the error Gaussian? (the premise of Theorem 1)", "",
            "τ_h − τ̂_h on the test trials, averaged over subjects and joints; the "
            "D'Agostino-Pearson test per subject, model and joint:", "",
            _md(pd.DataFrame(rows)), "",
            "With tens of thousands of samples the test rejects even small departures; "
            "the histograms above show how far the distributions are from the Gaussian.", ""]


def _detail(test) -> list[str]:
    d = test.assign(_s=test.subject.map(lambda v: (len(v), v)),
                    _m=test.model.map(MODEL_ORDER.index), _j=test.joint.map(JOINTS.index))
    d = d.sort_values(["_s", "_m", "_j"])
    rows = pd.DataFrame({
        "subject": d.subject, "model": d.model.map(MODEL_LABEL),
        "joint": d.joint.map(JOINT_LABEL), "L_B* (N·m)": d.l_b_star.map(_num),
        "L_test (N·m)": d.l_test.map(_num), "T_dz (N·m)": d.t_dz.map(_num),
        "k*": d.k_star.map(lambda v: str(int(v))), "P(M_a), DA": d.p_ma_da.map(_num),
        "P(M_a), DZA": d.p_ma_dza.map(_num), "PCI, DA (N·m)": d.pci_da.map(_num),
        "PCI, DZA (N·m)": d.pci_dza.map(_num)})
    return ["<details><summary>Per subject, model and joint</summary>", "", _md(rows), "",
            "</details>", ""]


def _unseen(df, rep: Report) -> list[str]:
    unseen = df[df.split != "test"]
    if not len(unseen):
        return []
    rows = []
    for (task, m, j), d in unseen.groupby(["split", "model", "joint"], sort=False):
        rows.append({"task": task.upper(), "model": MODEL_LABEL[m], "joint": JOINT_LABEL[j],
                     "L_B* (N·m)": _num(d.l_b_star.mean()),
                     "L_test (N·m)": _num(d.l_test.mean()),
                     "L_test > L_B*": _count((d.l_test > d.l_b_star).sum(), len(d)),
                     "P(M_a), DA": _num(d.p_ma_da.mean()),
                     "P(M_a), DZA": _num(d.p_ma_dza.mean()),
                     "P(M_a) < 0.89": _count((d.p_ma_dza < P_B_STAR).sum(), len(d))})
    rank = {**{t: i for i, t in enumerate(("PTT", "LTT", "RR", "PP"))},
            **{MODEL_LABEL[m]: i for i, m in enumerate(MODEL_ORDER)}, "shoulder": 0,
            "elbow": 1}
    tab = pd.DataFrame(rows).sort_values(["task", "model", "joint"],
                                         key=lambda col: col.map(rank))
    nb = int((unseen.l_test > unseen.l_b_star).sum())
    npm = int((unseen.p_ma_dza < P_B_STAR).sum())
    if nb:
        by_task = unseen.assign(v=unseen.l_test > unseen.l_b_star).groupby("split").v.sum()
        worst = ", ".join(f"{t.upper()} {_count(v, (unseen.split == t).sum())}"
                          for t, v in by_task.items() if v)
        rep.differences.append(
            f"On unseen tasks (ours; the paper tests only held-out random tracking) L_test > "
            f"L_B* in {_count(nb, len(unseen))} cases ({worst}), while P(M_a) < 0.89 in "
            f"{_count(npm, len(unseen))}. Proposition 1 bounds the error over the "
            "distribution the training samples came from (random tracking in viscous mode); "
            "the test tasks are recorded in transparent mode with other postures, speeds "
            "and loads, so the i.i.d. premise does not cover them; the dead-zone's margin "
            "(T_dz = 2 L_B*) still kept P(M_a) above the bound.")
    return ["## The guarantee on unseen tasks", "",
            "Models trained on random tracking, tested on the four test tasks:", "",
            _md(tab), "",
            f"**Violations on unseen tasks**: L_test > L_B* in {_count(nb, len(unseen))}; "
            f"P(M_a) < 0.89 in {_count(npm, len(unseen))}.", "",
            _fig("unseen_tasks", "L_test / L_B* and P(M_a) with the dead-zone on unseen "
                 "tasks, a dot per subject")]


def _sca(test, models, rep: Report) -> list[str]:
    model = "4hnn" if "4hnn" in models else models[0]
    d = test[test.model == model]
    conds = ("sca0.15", "sca0.2", "dza")
    rows, wins = [], {}
    for j in JOINTS:
        dj = d[d.joint == j]
        row = {"joint": JOINT_LABEL[j]}
        for metric, key, unit in (("P(M_a)", "p_ma", ""), ("PCI", "pci", " (N·m)")):
            for c in conds:
                row[f"{metric}{unit}, {c.upper().replace('SCA', 'SCA ')}"] = _num(
                    dj[f"{key}_{c}"].mean())
        wins[j] = {k: dj[f"{k}_dza"].mean() > max(dj[f"{k}_sca0.15"].mean(),
                                                   dj[f"{k}_sca0.2"].mean())
                   for k in ("p_ma", "pci")}
        rows.append(row)
    rep.claims.append(Claim(
        f"Offline, {paper.SCA_CLAIM} ({MODEL_LABEL[model]})", "yes",
        "; ".join(f"{JOINT_LABEL[j]}: P(M_a) {_yn(w['p_ma'])}, PCI {_yn(w['pci'])}"
                  for j, w in wins.items()),
        _yn(all(all(w.values()) for w in wins.values())), "both metrics, both joints"))
    lost = [j for j, w in wins.items() if not w["pci"]]
    if lost:
        rep.differences.append(
            "Offline SCA vs DZA: DZA has the higher P(M_a) "
            + ("on both joints" if all(w["p_ma"] for w in wins.values()) else
               "on " + ", ".join(JOINT_LABEL[j] for j, w in wins.items() if w["p_ma"]))
            + ", but not the higher PCI on " + " and ".join(JOINT_LABEL[j] for j in lost)
            + " (" + "; ".join(
                f"{JOINT_LABEL[j]} DZA {d[d.joint == j].pci_dza.mean():.2f} vs SCA 0.2 "
                f"{d[d.joint == j]['pci_sca0.2'].mean():.2f} N·m" for j in lost)
            + "): with thresholds near our torque scale the dead-zone keeps τ_r = 0 on most "
            "samples, while scaling passes a fraction of every estimate.")
    return ["## SCA vs DZA (offline)", "", _md(pd.DataFrame(rows)), "",
            _fig("sca_vs_dza", "P(M_a) and average PCI per subject under SCA and DZA")]


# --- experiment 2 ---------------------------------------------------------------------------
_ASSIST_COLS = {"isj": "ISJ (m²/s⁵)", "ldlj": "LDLJ", "activation": "activation (1 = TR peak)",
                "cocontraction": "co-contraction c", "tau_h_abs_shoulder":
                "mean abs. τ_h, shoulder (N·m)", "tau_h_abs_elbow":
                "mean abs. τ_h, elbow (N·m)", "p_ma_shoulder": "P(M_a) shoulder",
                "p_ma_elbow": "P(M_a) elbow", "pci_shoulder": "PCI shoulder (N·m)",
                "pci_elbow": "PCI elbow (N·m)", "track_err_deg_shoulder":
                "tracking RMS shoulder (deg)", "track_err_deg_elbow": "tracking RMS elbow (deg)"}
_COND_ORDER = ("tr", "da", "dza", "sca0.15", "sca0.2")
#: Decimals per column of the experiment-2 tables (2 unless listed).
_DIGITS = {"isj": 0, "activation": 3, "cocontraction": 3}


def _cond(c: str) -> str:
    return c.upper().replace("SCA", "SCA ")


def _assistance_section(res: dict, rep: Report) -> list[str]:
    df = res["assistance_flat"]
    o = res["orderings"]
    conds = [c for c in _COND_ORDER if c in set(df.condition)]
    cols = [c for c in _ASSIST_COLS if c in df.columns]
    agg = df.groupby("condition")[cols].mean().reindex(conds)
    th = np.array(list(res["thresholds"].values()), dtype=float)
    th_mean = {j: float(th[:, i].mean()) for i, j in enumerate(JOINTS)}
    for j in JOINTS:
        ref = paper.T_DZ_MEAN[j]
        rep.claims.append(Claim(f"Mean threshold T_dz, {JOINT_LABEL[j]} (experiment 2)",
                                _num(ref, 2, "N·m"), _num(th_mean[j], 2, "N·m"),
                                _yn(_close(th_mean[j], ref)), "within tolerance"))
    table = agg.copy()
    for col in cols:
        table[col] = table[col].map(lambda v, c=col: _num(v, _DIGITS.get(c, 2)))
    table = table.reset_index().rename(columns=_ASSIST_COLS)
    table["condition"] = table.condition.map(_cond)
    out = ["## Experiment 2: EMG assistance in closed loop (simulated human)", "",
           f"{df.subject.nunique()} simulated subject(s) × {df.task.nunique()} task(s) × "
           f"{len(conds)} condition(s); 4HNN trained on 3 random-tracking trials in viscous "
           "mode; each condition a block (blocks in a random order per subject) that starts "
           "from the same familiarised state with one unrecorded familiarisation trial under "
           "its own controller, then PTT, LTT, RR, PP with what the human learns (internal "
           "model of the robot, co-activation) carried over; the same noise seeds across "
           "conditions. The human model is the validated, frozen one (`emgdz evaluate "
           "validate`). "
           "Activation: each muscle's mean envelope over its maximum under TR in the same "
           "subject and task, averaged over the 8 muscles (so 1 is TR's peak, and a "
           "condition can exceed it).", "",
           f"Mean thresholds T_dz: shoulder {th_mean['shoulder_elv']:.2f} N·m (paper "
           f"{paper.T_DZ_MEAN['shoulder_elv']}), elbow {th_mean['elbow_flexion']:.2f} N·m "
           f"(paper {paper.T_DZ_MEAN['elbow_flexion']}).", "",
           "Averages over subjects and tasks (P(M_a) and PCI online, τ_r against τ_h):", "",
           _md(table), ""]
    per = df.pivot_table(index="subject", columns="condition", values=["isj", "activation"],
                         aggfunc="mean")
    per = per.reindex(columns=[(v, c) for v in ("isj", "activation") for c in conds])
    per.columns = [f"{'ISJ (m²/s⁵)' if v == 'isj' else 'activation'}, {_cond(c)}"
                   for v, c in per.columns]
    per = per.loc[sorted(per.index, key=lambda s: (len(s), s))]
    pct = {}
    if {"dza", "tr", "da"} <= set(conds):
        a_s = df.pivot_table(index="subject", columns="condition", values="activation",
                             aggfunc="mean").reindex(per.index)
        pct = {"activation DZA vs TR": 100 * (a_s["dza"] / a_s["tr"] - 1),
               "activation DZA vs DA": 100 * (a_s["dza"] / a_s["da"] - 1)}
    per = per.apply(lambda col: col.map(lambda v: _num(
        v, 0 if col.name.startswith("ISJ") else 3)))
    for name, v in pct.items():
        per[name] = v.map(_pct)
    per = per.reset_index()
    out += ["Per subject (averaged over tasks):", "", _md(per), "",
            _fig("assistance", "ISJ and mean normalised activation per subject and task; "
                 "AVE: average over subjects; dashed: TR's peak activation")]
    if "dza_vs_tr_activation_pct" in o:
        out += _assist_claims(o, agg, rep)
    return out


def _assist_claims(o: dict, agg: pd.DataFrame, rep: Report) -> list[str]:
    a_tr, a_da = o["dza_vs_tr_activation_pct"], o["dza_vs_da_activation_pct"]
    isj = {c: o[c]["isj"] for c in o if isinstance(o[c], dict)}
    act = {c: o[c]["activation"] for c in o if isinstance(o[c], dict)}
    ratio = isj["dza"] / isj["tr"]
    da_top = isj["da"] >= max(isj["tr"], isj["dza"])
    rep.claims += [
        Claim("DZA smoothness (ISJ) comparable to TR", "comparable",
              f"DZA / TR = {ratio:.2f}", _yn(abs(ratio - 1) <= TOLERANCE), "within tolerance"),
        Claim("DA the least smooth of DZA, DA, TR", "yes",
              f"ISJ DA {isj['da']:.0f}, TR {isj['tr']:.0f}, DZA {isj['dza']:.0f} m²/s⁵",
              _yn(da_top), "DA has the highest mean ISJ"),
        Claim("Muscle activation, DZA vs TR", _pct(paper.ACTIVATION_DZA_VS_TR), _pct(a_tr),
              _yn(a_tr < 0), "same sign (DZA lower)"),
        Claim("Muscle activation, DZA vs DA", _pct(paper.ACTIVATION_DZA_VS_DA), _pct(a_da),
              _yn(a_da < 0), "same sign (DZA lower)")]
    # the paper's two percentages imply TR/DA = (1 + DZA vs DA) / (1 + DZA vs TR)
    paper_da_vs_tr = 100 * ((1 + paper.ACTIVATION_DZA_VS_TR / 100)
                            / (1 + paper.ACTIVATION_DZA_VS_DA / 100) - 1)
    ours_da_vs_tr = 100 * (act["da"] / act["tr"] - 1)
    rep.claims.append(Claim("Activation, DA vs TR (implied by the two above)",
                            _pct(paper_da_vs_tr), _pct(ours_da_vs_tr),
                            _yn(np.sign(ours_da_vs_tr) == np.sign(paper_da_vs_tr)),
                            "same sign"))
    c = {k: float(agg.loc[k, "cocontraction"]) for k in ("tr", "da", "dza")}
    t = {k: float(agg.loc[k, "tau_h_abs_shoulder"]) for k in ("tr", "da", "dza")}
    if np.sign(ours_da_vs_tr) != np.sign(paper_da_vs_tr) or a_tr > 0:
        rep.differences.append(
            "Muscle activation is reversed against the paper: "
            + (f"DA is {_pct(ours_da_vs_tr)} vs TR here where the paper's numbers imply "
               f"{_pct(paper_da_vs_tr)}, " if np.sign(ours_da_vs_tr) != np.sign(paper_da_vs_tr)
               else "")
            + f"and DZA is {_pct(a_tr)} vs TR (paper {_pct(paper.ACTIVATION_DZA_VS_TR)}). "
            f"The assistance does lower the simulated human's own shoulder torque (mean "
            f"absolute τ_h TR {t['tr']:.2f}, DZA {t['dza']:.2f}, DA {t['da']:.2f} N·m), but "
            "the human model learns co-activation from its tracking errors (the V-shaped "
            "rule of Franklin et al. 2008, per muscle, validated on Franklin 2003, Burdet "
            f"2001 and Gribble 2003; mean c: TR {c['tr']:.3f}, DZA {c['dza']:.3f}, DA "
            f"{c['da']:.3f}), "
            "and in the activation average that co-activation outweighs the lower agonist "
            "drive, most of all under DA, whose reversed and excessive torques disturb the "
            "movement. Its parameters were frozen on the validation, before this experiment "
            "ran; `emgdz evaluate robustness` shows how often each ordering holds across "
            "plausible human models.")
    sca = [s for s in ("sca0.15", "sca0.2") if s in isj]
    beat = [s for s in sca if act[s] < act["dza"] and isj[s] < isj["dza"]]
    if beat:
        rep.differences.append(
            "In closed loop " + " and ".join(_cond(s) for s in beat) + " beat DZA on both "
            "smoothness and activation here (" + "; ".join(
                f"{_cond(s)}: ISJ {isj[s]:.0f} vs {isj['dza']:.0f} m²/s⁵, activation "
                f"{act[s]:.3f} vs {act['dza']:.3f}" for s in beat)
            + "). The paper runs SCA only offline; our SCA passes a small fraction of every "
            "estimate, which disturbs our simulated human's movement (and so its learnt "
            "co-activation) less than the larger, intermittent torque of the dead-zone.")
    return ["**Orderings in this run**: ISJ " + " < ".join(
                _cond(s) for s in o["isj_order"].split(" < "))
            + "; activation " + " < ".join(_cond(s) for s in o["activation_order"].split(" < "))
            + ".", ""]


# --- HTML -----------------------------------------------------------------------------------
def to_html(markdown_text: str, run_path=None) -> str:
    """A self-contained HTML page of the report: PNG figures inlined as data URIs (the PDF
    links stay relative). Uses ``markdown-it-py`` (a dependency of the CLI's ``rich``)."""
    from markdown_it import MarkdownIt

    md = MarkdownIt("commonmark", {"html": True}).enable("table")
    body = md.render(markdown_text)
    if run_path is not None:
        from pathlib import Path

        def inline(m: re.Match) -> str:
            p = Path(run_path) / html.unescape(m.group(1))
            if not p.is_file():
                return m.group(0)
            data = base64.b64encode(p.read_bytes()).decode()
            return f'src="data:image/png;base64,{data}"'

        body = re.sub(r'src="(figures/[^"]+\.png)"', inline, body)
    title = markdown_text.splitlines()[0].lstrip("# ").strip() if markdown_text else "report"
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{html.escape(title)}</title><style>{_CSS}</style></head>\n<body>\n"
            f"{body}</body></html>\n")


_CSS = ("body{font-family:system-ui,sans-serif;max-width:60rem;margin:2rem auto;"
        "padding:0 1rem;line-height:1.45;color:#222}table{border-collapse:collapse;"
        "margin:1rem 0;font-size:.85rem}th,td{border:1px solid #ccc;padding:.2rem .45rem;"
        "text-align:left}th{background:#f3f3f3}img{max-width:100%}code{background:#f5f5f5;"
        "padding:0 .2rem}em{color:#444}")


__all__ = ["Claim", "FULL_RUN", "Report", "register_section", "to_html", "write_report"]
