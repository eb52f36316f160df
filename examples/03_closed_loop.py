# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Closed loop on one task
#
# Experiment 2 in miniature: one simulated subject, a 4HNN trained on three short
# random-tracking trials in viscous mode, then the reach-and-return task (RR) under the
# transparent mode (TR, τ_r = 0), direct assistance (DA, T_dz = 0) and the dead-zone
# (DZA, T_dz = 2 L_B*), with the human, the ABLE arm and the low-level PI at 1 kHz.

# %%
import tempfile

import matplotlib

matplotlib.use("Agg")
from emgdz.experiments.assistance import run_assistance

with tempfile.TemporaryDirectory() as tmp:
    df, thresholds = run_assistance(tmp, n_subjects=1, duration=6.0, tasks=("rr",),
                                    conditions=("tr", "da", "dza"), n_jobs=1)
print("T_dz (N·m), shoulder and elbow:", [round(v, 2) for v in thresholds["S1"]])
cols = ["condition", "isj", "activation", "p_ma_shoulder", "p_ma_elbow", "pci_shoulder",
        "track_err_deg_shoulder"]
print(df[cols].round(3).to_string(index=False))

# %% [markdown]
# TR is matched by construction (τ_r = 0). The dead-zone assists only where |τ̂_h| exceeds
# T_dz: P(M_a) stays near 1, and PCI tells how much assistance is left (0 means the robot
# gave nothing, which is safe but no result). DA assists everywhere and mismatches most.

# %%
dza = df.set_index("condition").loc["dza"]
if dza.pci_shoulder == 0 and dza.pci_elbow == 0:
    print("DZA never left the dead-zone on this short task: it behaved exactly like TR")
else:
    print(f"DZA assisted: PCI {dza.pci_shoulder:.2f} / {dza.pci_elbow:.2f} N·m")

# %%
from emgdz.plots.paper import assistance_figure  # noqa: E402 (a later notebook cell)

fig = assistance_figure(df)
tr = df.set_index("condition")
assert tr.loc["tr", "p_ma_shoulder"] == 1.0
assert tr.loc["dza", "p_ma_shoulder"] >= tr.loc["da", "p_ma_shoulder"]
