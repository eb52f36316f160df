"""The bound trace L_B(k) of the retraining (Eq. LB) with its early-stopping point."""

from __future__ import annotations

from emgdz.plots import style
from emgdz.plots.style import JOINT_TITLE


@style.styled
def plot_lb_trace(model, ax=None):
    """L_B(k) (Eq. LB) and the training MAE against the gradient-descent step k of the
    bounded head, per joint, with the stopping step k* and L_B* marked.

    Parameters
    ----------
    model : TrainedModel
        A trained model (its ``bounds[j].trace`` holds k, l_b, mae).
    ax : array of Axes, optional
        One Axes per joint.

    Returns
    -------
    Figure
    """
    n = len(model.bounds)
    fig, axes = style.figure(1, n, height=2.4, ax=ax)
    for a, joint, b in zip(axes[0], model.joints, model.bounds, strict=True):
        tr = b.trace
        a.plot(tr.k, tr.l_b, color=style.SERIES_COLOR["l_b_star"], label="L_B(k), Eq. LB")
        a.plot(tr.k, tr.mae, color=style.SERIES_COLOR["l_test"], label="training MAE")
        a.axvline(b.k_star, color="k", ls="--", lw=0.6, label="stopping step k*")
        a.plot([b.k_star], [b.l_b_star], "ko", ms=3)
        a.annotate(f"k* = {int(b.k_star)}\nL_B* = {b.l_b_star:.2f} N·m",
                   (b.k_star, b.l_b_star), xytext=(-6, 10), textcoords="offset points",
                   ha="right", va="bottom", fontsize=6.5)
        a.set_xscale("symlog", linthresh=1)
        a.set_xlabel("Gradient-descent step k (count)")
        a.set_ylabel("Error (N·m)")
        a.set_title(JOINT_TITLE.get(joint, joint))
    style.panel_labels(axes)
    style.legend_outside(fig)
    return fig
