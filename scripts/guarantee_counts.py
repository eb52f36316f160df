"""Counts of the guarantee for an `emgdz evaluate` run folder: L_test <= L_B* and
P(M_a) >= 0.89, causal vs zero-phase features, offline (held-out random tracking and
unseen tasks) and online (closed loop), with the assistance left (fraction of tau_r = 0).

    python scripts/guarantee_counts.py runs/evaluate/<run>
"""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd

P_B = 0.8895


def _table(run: Path, name: str) -> pd.DataFrame | None:
    for ext in (".parquet", ".csv"):
        p = run / "tables" / f"{name}{ext}"
        if p.is_file():
            return pd.read_parquet(p) if ext == ".parquet" else pd.read_csv(p)
    return None


def main(run: Path) -> None:
    rows = _table(run, "guarantee_rows")
    if rows is not None:
        print("offline (experiment 1): kind / split / joint: L_test<=L_B*, P(M_a)>=0.89, "
              "min P(M_a), tau_r=0, PCI")
        rows["where"] = rows.split.where(rows.split == "test", "unseen")
        for (env, where, joint), d in rows.groupby(["envelope", "where", "joint"]):
            print(f"  {env:10s} {where:6s} {joint:14s} {int(d.bound_holds.sum())}/{len(d)}  "
                  f"{int(d.guarantee_holds.sum())}/{len(d)}  {d.p_ma_dza.min():.3f}  "
                  f"{100 * d.frac_zero_dza.mean():.1f} %  {d.pci_dza.mean():.2f}")
        for (env, where), d in rows.groupby(["envelope", "where"]):
            print(f"  {env:10s} {where:6s} all            {int(d.bound_holds.sum())}/{len(d)}  "
                  f"{int(d.guarantee_holds.sum())}/{len(d)}")
        t = rows[rows.split == "test"]
        for env, d in t.groupby("envelope"):
            print(f"  premises ({env}, test): zero-mean {int(d.diag_zero_mean.sum())}/{len(d)}, "
                  f"Gaussian {int(d.diag_gaussian.sum())}/{len(d)}, independent "
                  f"{int(d.diag_independent.sum())}/{len(d)}; lag-1 ACF "
                  f"{d.diag_acf_lag1.min():.3f}-{d.diag_acf_lag1.max():.3f}; n_eff "
                  f"{d.diag_n_eff.min():.0f}-{d.diag_n_eff.max():.0f} of "
                  f"{d.n_test.median():.0f}; L_B*(n_eff)/L_B* "
                  f"{(d.l_b_star_n_eff / d.l_b_star).min():.2f}-"
                  f"{(d.l_b_star_n_eff / d.l_b_star).max():.2f}; delay {d.delay_s.median():.2f} s")
    for name, label in (("assistance", "causal"), ("assistance_zero-phase", "zero-phase")):
        a = _table(run, name)
        if a is None:
            continue
        print(f"online (experiment 2, model trained on {label} features):")
        for c, d in a.groupby("condition"):
            parts = []
            for j in ("shoulder", "elbow"):
                parts.append(f"{j}: L_test<=L_B* {int(d[f'online_bound_holds_{j}'].sum())}/"
                             f"{len(d)}, P(M_a)>=0.89 {int((d[f'p_ma_{j}'] >= P_B).sum())}/"
                             f"{len(d)}, tau_r=0 {100 * d[f'frac_zero_{j}'].mean():.1f} %")
            print(f"  {c:8s} " + "; ".join(parts))


if __name__ == "__main__":
    if len(sys.argv) != 2 or not (Path(sys.argv[1]) / "tables").is_dir():
        sys.exit("usage: python scripts/guarantee_counts.py RUN (an emgdz evaluate run folder "
                 "with tables/)")
    main(Path(sys.argv[1]))
