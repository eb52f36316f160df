"""A trial at a glance: joint angles, torques and EMG envelopes."""

from __future__ import annotations

import numpy as np

from emgdz.plots import style
from emgdz.plots.style import JOINT_TITLE

#: Envelope panels: muscles acting at the shoulder, and the elbow muscles (facts §4).
MUSCLE_GROUPS = (("Shoulder muscles", ("DELTAnt", "DELTMed", "DELTPost", "TRILong")),
                 ("Elbow muscles", ("TRILat", "TRIMed", "BRA", "BRD")))


@style.styled
def plot_trial(trial, axes=None):
    """Four stacked panels sharing time: joint angles (deg), joint torques (N·m), and the
    EMG envelopes (fraction of MVC) split into shoulder and elbow muscles, each line
    labelled at its right end. Returns the Figure.

    Parameters
    ----------
    trial : Trial
        Reads ``time`` (s), ``q`` (rad, drawn in deg), ``tau`` (N·m), ``emg``
        (MVC-normalised), ``muscles``, ``joints``, ``subject``, ``task`` and ``name``.
    axes : array of Axes, optional
        Draw into these (2 + n_groups) x 1 existing Axes instead of a new figure, n_groups
        the envelope panels (shoulder, elbow, other muscles, those present); fewer Axes
        raise ``ValueError``.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (that of ``axes`` when given).
    """
    groups = [(title, [m for m in names if m in trial.muscles]) for title, names in
              MUSCLE_GROUPS]
    rest = [m for m in trial.muscles if all(m not in g for _, g in groups)]
    if rest:
        groups.append(("Other muscles", rest))
    groups = [g for g in groups if g[1]]
    fig, axes = style.figure(2 + len(groups), 1, height=1.45 * (2 + len(groups)), ax=axes,
                             sharex=True)
    axes = axes[:, 0]
    t = trial.time
    jcol = [style.SERIES_COLOR.get(j, c) for j, c in zip(trial.joints, style.CYCLE,
                                                           strict=False)]
    for j, name in enumerate(trial.joints):
        label = JOINT_TITLE.get(name, name)
        axes[0].plot(t, np.degrees(trial.q[:, j]), color=jcol[j], label=label)
        axes[1].plot(t, trial.tau[:, j], color=jcol[j], label=label)
    axes[0].set_ylabel("Angle (deg)")
    axes[1].set_ylabel("Torque (N·m)")
    axes[1].axhline(0, color="k", lw=0.4)
    for a, (title, names) in zip(axes[2:], groups, strict=True):
        for k, m in enumerate(names):
            i = trial.muscles.index(m)
            a.plot(t, trial.emg[:, i], lw=0.7, color=style.CYCLE[k], label=m)
            a.annotate(m, (1.005, 0.82 - 0.2 * k), xycoords="axes fraction", fontsize=6.5,
                       color=style.CYCLE[k], va="center")
        a.set_ylabel("Envelope (MVC)")
        a.set_ylim(0, None)
        style.note(a, title)
    axes[-1].set_xlabel("Time (s)")
    axes[-1].set_xlim(t[0], t[-1])
    for k, name in enumerate(trial.joints):
        axes[0].annotate(JOINT_TITLE.get(name, name), (1.005, 0.8 - 0.2 * k),
                         xycoords="axes fraction", fontsize=6.5, color=jcol[k], va="center")
    fig.suptitle(f"Subject {trial.subject}, {trial.task.replace('_', ' ')}, trial "
                 f"{trial.name}")
    style.panel_labels(axes)
    return fig
