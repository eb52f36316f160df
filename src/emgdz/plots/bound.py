"""The bound trace L_B(k) of the retraining (Eq. LB) with its early-stopping point."""

from __future__ import annotations


def plot_lb_trace(model, ax=None):
    """L_B(k), the empirical MAE and k* per joint of a trained model; returns the Figure."""
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(1, len(model.bounds), figsize=(5 * len(model.bounds), 3.6))
    else:
        fig = (ax[0] if hasattr(ax, "__len__") else ax).figure
    axes = ax if hasattr(ax, "__len__") else [ax]
    for a, joint, b in zip(axes, model.joints, model.bounds, strict=True):
        tr = b.trace
        a.plot(tr.k, tr.l_b, label="L_B(k)")
        a.plot(tr.k, tr.mae, label="training MAE")
        a.axvline(b.k_star, color="k", ls="--", lw=0.8)
        a.plot([b.k_star], [b.l_b_star], "ko", label=f"k* = {b.k_star}, "
               f"L_B* = {b.l_b_star:.2f} N·m")
        a.set_xscale("symlog")
        a.set_xlabel("GD step k")
        a.set_ylabel("N·m")
        a.set_title(joint)
        a.legend(fontsize=8)
    return fig
