"""Sensitivity study (not a tuning): how the closed-loop orderings of experiment 2 depend on
the simulated human's co-contraction response to unexpected interaction torque
(``HumanParams.c_int_gain``; the documented default is 0.012 per N·m).

Every value is applied to every subject and condition alike; the default model stays the
one `emgdz evaluate` uses. Prints DZA vs TR and DZA vs DA activation and the ISJ ordering
per value.

    python scripts/study_cocontraction.py [--values 0,0.006,0.012] [--subjects 5]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from emgdz.experiments.assistance import orderings, run_assistance


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--values", default="0,0.006,0.012")
    ap.add_argument("--subjects", type=int, default=5)
    ap.add_argument("--out", type=Path, default=Path("runs/study_cocontraction"))
    args = ap.parse_args()
    rows = []
    for v in (float(x) for x in args.values.split(",")):
        df, _ = run_assistance(args.out / f"c_int_{v:g}", n_subjects=args.subjects,
                               conditions=("dza", "da", "tr"), human={"c_int_gain": v})
        o = orderings(df)
        rows.append({"c_int_gain": v,
                     "activation_dza_vs_tr_pct": round(o["dza_vs_tr_activation_pct"], 1),
                     "activation_dza_vs_da_pct": round(o["dza_vs_da_activation_pct"], 1),
                     "isj_order": o["isj_order"], "activation_order": o["activation_order"],
                     "cocontraction": {c: round(float(df[df.condition == c]
                                                      .cocontraction.mean()), 3)
                                       for c in ("tr", "dza", "da")}})
        print(json.dumps(rows[-1]), flush=True)


if __name__ == "__main__":
    main()
