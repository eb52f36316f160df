"""A trial at a glance: joint angles, torques and EMG envelopes."""

from __future__ import annotations

import numpy as np


def plot_trial(trial, axes=None):
    """Three stacked panels: q (deg), τ (N·m), envelopes (MVC). Returns the Figure."""
    import matplotlib.pyplot as plt

    if axes is None:
        fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    else:
        fig = axes[0].figure
    t = trial.time
    for j, name in enumerate(trial.joints):
        axes[0].plot(t, np.degrees(trial.q[:, j]), label=name)
        axes[1].plot(t, trial.tau[:, j], label=name)
    axes[0].set_ylabel("angle (deg)")
    axes[1].set_ylabel("torque (N·m)")
    for i, m in enumerate(trial.muscles):
        axes[2].plot(t, trial.emg[:, i], lw=0.8, label=m)
    axes[2].set_ylabel("envelope (MVC)")
    axes[2].set_xlabel("time (s)")
    for ax in axes[:2]:
        ax.legend(loc="upper right", fontsize=8)
    axes[2].legend(loc="upper right", fontsize=7, ncol=4)
    axes[0].set_title(f"{trial.subject} {trial.task} {trial.name}")
    return fig
