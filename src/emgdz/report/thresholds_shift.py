"""The report section of the threshold study's task shift ("Task shift: load added vs load
removed"): every number is computed here from
:func:`emgdz.experiments.thresholds.shift_summary`."""

from __future__ import annotations

import pandas as pd

from emgdz.bound import P_B_STAR, THRESHOLDS
from emgdz.experiments.thresholds import DA_RULE, N_CALIBRATION, SHIFTS
from emgdz.models.families import family
from emgdz.report.markdown import Report, Section, md_table

#: Shifts in report order (the seen task first).
_ORDER = ("seen", *SHIFTS)
#: Summary columns shown, with their headers.
_COLS = {"rule": "rule", "kept": "promise kept", "frac_trials_kept": "trials kept",
         "frac_cases_kept": "cases kept", "mean_p_ma": "P(M_a)", "min_p_ma": "min P(M_a)",
         "mean_pci": "PCI (N·m)", "mean_t_dz": "T_dz (N·m)", "frac_zero": "τ_r = 0",
         "does_not_test": "does not test"}
#: Words that mark the assistance metrics a summary may carry (assisted fraction, precision
#: of assistance, wrong torque, vacuous): shown when present, whatever their exact names.
_ASSIST_WORDS = ("assist", "precision", "wrong", "vacuous")
#: Below this assisted fraction P(τ_r ≠ 0) a kept promise is said to be kept by withholding
#: assistance (issue 23's "vacuous" limit, 10 %).
_MIN_ASSISTED = 0.10


def _assist_columns(s: pd.DataFrame) -> list[str]:
    """τ_r = 0 per joint, then the assistance metrics' columns (means over the joints)."""
    joints = [c for c in s.columns if c.startswith("frac_zero_")]
    assist = [c for c in s.columns if any(w in c for w in _ASSIST_WORDS)
              and not any(c.endswith(j.removeprefix("frac_zero")) for j in joints)]
    return joints + assist


def _one_epsilon(s: pd.DataFrame) -> pd.DataFrame:
    """``s`` with the risk-control rules at their smallest epsilon only (one row per rule,
    level and subset; the table has every epsilon)."""
    if "epsilon" not in s or not s.epsilon.notna().any():
        return s
    low = s.groupby("rule").epsilon.transform("min")
    return s[s.epsilon.isna() | (s.epsilon == low)]


def _rules(s: pd.DataFrame) -> list[str]:
    present = set(s.rule)
    return [r for r in THRESHOLDS if r in present] + [DA_RULE] * (DA_RULE in present)


def _table(d: pd.DataFrame, rules: list[str], extra: list[str]) -> str:
    d = d.set_index("rule").reindex([r for r in rules if r in set(d.rule)]).reset_index()
    t = d[list(_COLS) + extra].rename(
        columns={**_COLS, **{c: f"τ_r = 0 {c.removeprefix('frac_zero_')}" for c in extra
                             if c.startswith("frac_zero_")}})
    t["rule"] = [f"{r} (T_dz = 0)" if r == DA_RULE else r for r in d.rule]
    t["cases kept"] = [f"{round(f * c)}/{c}" for f, c in zip(d.frac_cases_kept, d.cases,
                                                            strict=True)]
    return md_table(t)


def shift_section(res: dict) -> list[str]:
    """Markdown lines of the task-shift section.

    Parameters
    ----------
    res : dict
        The run's results; reads ``res["thresholds_shift_summary"]`` (the table of
        :func:`emgdz.experiments.thresholds.shift_summary`) and
        ``res["thresholds_shift_rows"]`` (its rows, for the counts).

    Returns
    -------
    list of str
        The section's lines (``[]`` without the summary).
    """
    s: pd.DataFrame | None = res.get("thresholds_shift_summary")
    if s is None or not len(s):
        return []
    rows: pd.DataFrame = res["thresholds_shift_rows"]
    s = _one_epsilon(s)
    eps = sorted(set(s.epsilon.dropna())) if "epsilon" in s else []
    lv = P_B_STAR if P_B_STAR in set(s.level) else sorted(set(s.level))[0]
    lvl = "0.89" if lv == P_B_STAR else f"{lv:.2f}"
    rules, extra = _rules(s), _assist_columns(s)
    out = ["### Task shift: load added vs load removed", "",
           "Per subject and model, beside the seen task (the model above, tested on held-out "
           "random tracking), one more model per shift, trained on 3 trials and calibrated "
           f"on {N_CALIBRATION} of one side of the load, tested on every trial of the "
           "other: "
           + "; ".join(f"*{k}*: {'+'.join(a).upper()} → {'+'.join(b).upper()}"
                       for k, (a, b) in SHIFTS.items())
           + ". Both sides are the same paths in transparent mode, the same number and "
           "length of trials; they differ by the 1.5 kg load only. DA (T_dz = 0) is the "
           "reference: where DA already keeps a rule's promise, keeping it says nothing of "
           "the rule, and the row is marked *does not test*. *Excessive* samples are those "
           "where τ̂_h·(τ̂_h − τ_h) > 0 (the estimate over-shoots or has the wrong sign): "
           "DA is never matched there, only the dead-zone can help. *Promise kept*: the "
           "rule's own promise (risk-control rules: mean wrong torque ≤ ε"
           + (f" (ε = {', '.join(f'{e:g}' for e in eps)} N·m)" if eps else "")
           + "; trial-level rules: at most beta of the test trials below the level, the "
           "selective rule's trials judged on their precision of assistance; conformal "
           "rules: mean P(M_a) ≥ level; the Gaussian rules and DA: no case below it; DA is "
           "judged by each rule's promise for *does not test*); *trials kept*: the fraction "
           "of test trials that keep the rule's promise; *cases kept*: cases (subject × "
           "model × joint) that keep it.", ""]
    present = [k for k in _ORDER if k in set(s["shift"])]
    missing = [k for k in _ORDER if k not in present]
    if "train_samples" in s:
        n_fit = s.groupby("shift").train_samples.mean()
        out += ["Training samples per model (mean): " + ", ".join(
            f"{k} {n_fit[k]:.0f}" for k in present if k in n_fit.index) + ".", ""]
    if missing:
        out += [f"Not run (the dataset lacks the trials): {', '.join(missing)}.", ""]
    if res.get("thresholds_shift_models") is not None:
        seen = rows[rows["shift"] == "seen"].model.unique()
        out += ["Reduced run: the task shifts train models of "
                + ", ".join(family(m).label for m in res["thresholds_shift_models"])
                + " only (the sequence models' shift trainings were most of its time); the "
                "seen task has " + ", ".join(family(m).label for m in seen)
                + ". The full run trains shift models for every family.", ""]
    n = rows.groupby("shift").subject.nunique()
    for samples in ("all", "excessive"):
        for k in present:
            d = s[(s["shift"] == k) & (s.samples == samples) & (s.level == lv)]
            if not len(d):
                continue
            out += [f"*{k}, {samples} samples, level {lvl}* ({int(n.get(k, 0))} subject(s), "
                    f"{int(d.trials.iloc[0] / max(d.cases.iloc[0], 1))} test trial(s) per "
                    "case):", "", _table(d, rules, extra), ""]
    return out + _verdicts(s, lv, lvl, present, rules)


def _verdicts(s: pd.DataFrame, lv: float, lvl: str, present: list[str],
              rules: list[str]) -> list[str]:
    """The plain statements: per shift, whether it tests the promise and which rules keep
    it (all samples, at level ``lv``)."""
    out = [f"**At level {lvl}, all samples:**", ""]
    for k in present:
        d = s[(s["shift"] == k) & (s.samples == "all") & (s.level == lv)].set_index("rule")
        real = [r for r in rules if r != DA_RULE and r in d.index]
        if DA_RULE in d.index:
            da = d.loc[DA_RULE]
            out.append(f"- {k}: DA has P(M_a) {da.mean_p_ma:.3f} (minimum {da.min_p_ma:.3f}) "
                       f"and keeps the level on {da.frac_trials_kept:.0%} of trials.")
        untested = [r for r in real if bool(d.loc[r, "does_not_test"])]
        tested = [r for r in real if r not in untested]
        if untested and not tested:
            out.append("  This shift **does not test** any rule's promise: DA keeps each "
                       "without a dead-zone.")
        else:
            kept = [r for r in tested if bool(d.loc[r, "kept"])]
            broke = [r for r in tested if r not in kept]
            silent = [r for r in kept if d.loc[r, "frac_zero"] > 1 - _MIN_ASSISTED]
            out.append(f"  Tested ({len(tested)} rule(s)): kept by "
                       f"{', '.join(kept) or 'none'}; broken by {', '.join(broke) or 'none'}"
                       + (f"; not tested (DA keeps it too): {', '.join(untested)}"
                          if untested else "") + ".")
            if silent:
                out.append(f"  Of those that kept it, {', '.join(silent)} gave no assistance "
                           f"on more than {1 - _MIN_ASSISTED:.0%} of samples (τ_r = 0): "
                           "kept by withholding assistance.")
    shifts = [k for k in present if k != "seen"]
    if shifts:
        verdicts = {r: [_verdict(s, k, r, lv) for k in shifts] for r in rules if r != DA_RULE}
        both = [r for r, v in verdicts.items() if "broken" not in v and "kept" in v]
        assisting = [r for r in both if all(_assists(s, k, r, lv) for k in shifts)]
        out += ["", f"Rules that keep their promise under every shift that tests it "
                f"({', '.join(shifts)}; at least one does): {', '.join(both) or 'none'}; "
                f"of those, assisting on at least {_MIN_ASSISTED:.0%} of samples under each "
                f"shift: {', '.join(assisting) or 'none'}."]
        if not any("untested" != x for v in verdicts.values() for x in v):
            out.append("No shift tests any rule's promise.")
    return out + [""]


def _assists(s: pd.DataFrame, shift: str, rule: str, lv: float) -> bool:
    """Whether ``rule`` assists (τ_r ≠ 0) on at least :data:`_MIN_ASSISTED` of the samples
    of ``shift`` (all samples, level ``lv``)."""
    d = s[(s["shift"] == shift) & (s.samples == "all") & (s.level == lv) & (s.rule == rule)]
    return bool(len(d)) and float(d.frac_zero.iloc[0]) <= 1 - _MIN_ASSISTED


def _verdict(s: pd.DataFrame, shift: str, rule: str, lv: float) -> str:
    """``kept``, ``broken`` or ``untested`` (DA keeps it too, or the rule is absent)."""
    d = s[(s["shift"] == shift) & (s.samples == "all") & (s.level == lv) & (s.rule == rule)]
    if not len(d) or bool(d.does_not_test.iloc[0]):
        return "untested"
    return "kept" if bool(d.kept.iloc[0]) else "broken"


def section(res: dict, rep: Report) -> list[str]:
    """The task-shift section (``[]`` without its table)."""
    return shift_section(res)


SECTION = Section("thresholds-shift", section)

__all__ = ["SECTION", "shift_section"]
