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
# # Train and bound one subject
#
# Simulate one subject in the public dataset's layout, train a 4HNN EMG-to-torque model on
# its first three random-tracking trials, retrain the linear head under the bound
# L_B(k) (Eq. LB) and stop at k*, set the dead-zone T_dz = 2 L_B* (Remark 1), and check
# the guarantee of Theorem 1 on the held-out trial.

# %%
import matplotlib

matplotlib.use("Agg")
import numpy as np

from emgdz.bound import P_B_STAR, matched_assistance_bound
from emgdz.control import DeadZone
from emgdz.metrics import l_test, matched_probability, pci
from emgdz.models import model_config, train_model
from emgdz.plots.bound import plot_lb_trace
from emgdz.sim.cohort import cohort_specs
from emgdz.sim.subject import SimSettings, simulate_subject
from emgdz.sim.tasks import TaskSettings

settings = SimSettings(tasks=TaskSettings(duration=8.0))      # 8-s trials keep this short
subject = simulate_subject(cohort_specs(1, seed=0)[0], n_trials=4, settings=settings)
train, test = subject.trials[:3], subject.trials[3]
print(subject.id, [t.name for t in subject.trials], test.emg.shape, "envelopes (MVC)")

# %% [markdown]
# Stage 1 trains the whole network; stage 2 freezes the feature extractor h(x) and retrains
# each joint's head a by gradient descent, tracing L_B(k). (Stage 1 is capped at 40 epochs
# here to keep the notebook short; `configs/models/4hnn.yaml` allows 150.)

# %%
model = train_model(train, model=model_config("4hnn", max_epochs=40), random_state=0)
for joint, b in zip(model.joints, model.bounds, strict=True):
    print(f"{joint:<14} L_B* = {b.l_b_star:.2f} N·m at k* = {b.k_star}  "
          f"(C = {b.C:.2f}, R = {b.R:.2f}, delta = {b.delta})")
fig = plot_lb_trace(model)

# %% [markdown]
# The guarantee on the held-out trial: L_test <= L_B* (Proposition 1) and, with the
# dead-zone, P(M_a) >= P_B* (Theorem 1).

# %%
tau_hat, first = model.predict(test, pad=False)
tau_h = test.tau[first:]
tau_r = DeadZone(model.t_dz)(tau_hat)
print("L_test  ", np.round(l_test(tau_hat, tau_h), 2), "<= L_B*", np.round(model.l_b_star, 2))
print("P(M_a) without the dead-zone", np.round(matched_probability(tau_hat, tau_h), 3))
print("P(M_a) with    the dead-zone", np.round(matched_probability(tau_r, tau_h), 3),
      ">= P_B* =", round(P_B_STAR, 3))
print("bound of Theorem 1 at T_dz = 2 L_B*",
      np.round(matched_assistance_bound(model.t_dz, model.l_b_star), 3))
print("average PCI with the dead-zone (N·m)", np.round(pci(tau_r, tau_h, mean=True), 2))
assert (matched_probability(tau_r, tau_h) >= matched_probability(tau_hat, tau_h)).all()
