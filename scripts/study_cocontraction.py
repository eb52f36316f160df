"""Sensitivity study (not a tuning): how the closed-loop orderings of experiment 2 depend on
the simulated human's co-contraction response: ``HumanParams.c_int_gain`` (to unexpected
interaction torque; documented default 0.012 per N·m) or ``c_err_gain`` (to tracking error;
default 0.5 per rad), optionally with other fields fixed.

Every value is applied to every subject and condition alike; the default model stays the
one `emgdz evaluate` uses. Prints DZA vs TR and DZA vs DA activation, the orderings and the
mean co-contraction per value.

    python scripts/study_cocontraction.py [--param c_int_gain] [--values 0,0.006,0.012]
                                          [--fixed c_err_gain=0] [--subjects 5]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from emgdz.experiments.assistance import orderings, run_assistance


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--param", default="c_int_gain")
    ap.add_argument("--values", default="0,0.006,0.012")
    ap.add_argument("--fixed", default="", help="name=value,... applied in every run")
    ap.add_argument("--subjects", type=int, default=5)
    ap.add_argument("--out", type=Path, default=Path("runs/study_cocontraction"))
    args = ap.parse_args()
    fixed = {k: float(v) for k, v in (kv.split("=") for kv in args.fixed.split(",") if kv)}
    tag = "_".join(f"{k}{v:g}" for k, v in fixed.items())
    rows = []
    for v in (float(x) for x in args.values.split(",")):
        human = {**fixed, args.param: v}
        df, _ = run_assistance(args.out / f"{args.param}_{v:g}{'_' + tag if tag else ''}",
                               n_subjects=args.subjects, conditions=("dza", "da", "tr"),
                               human=human)
        o = orderings(df)
        rows.append({**human,
                     "activation_dza_vs_tr_pct": round(o["dza_vs_tr_activation_pct"], 1),
                     "activation_dza_vs_da_pct": round(o["dza_vs_da_activation_pct"], 1),
                     "isj_order": o["isj_order"], "activation_order": o["activation_order"],
                     "cocontraction": {c: round(float(df[df.condition == c]
                                                      .cocontraction.mean()), 3)
                                       for c in ("tr", "dza", "da")}})
        print(json.dumps(rows[-1]), flush=True)


if __name__ == "__main__":
    main()
