"""Offline evaluation of one trained model on held-out trials (experiment 1, SCA study,
and the guarantee on unseen tasks)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from emgdz.bound import P_B_STAR, matched_assistance_bound
from emgdz.control import DeadZone, Direct, Scaled
from emgdz.metrics import error_summary, l_test, matched_probability, pci

#: Scaled-assistance factors of Molinaro et al. 2024 (0.15-0.2).
SCA_FACTORS = (0.15, 0.2)


def predictions(model, trials: Sequence) -> tuple[np.ndarray, np.ndarray]:
    """Concatenated (τ̂_h, τ_h) of shape (n, n_joints) over trials (valid samples only)."""
    P, Y = [], []
    for tr in trials:
        p, first = model.predict(tr, pad=False)
        P.append(p)
        Y.append(tr.tau[first:])
    return np.concatenate(P), np.concatenate(Y)


def joint_rows(model, trials: Sequence, *, split: str) -> tuple[list[dict], np.ndarray]:
    """Per-joint metrics of ``model`` on ``trials``: L_test vs L_B*, P(M_a) and PCI under
    DA, DZA (the model's T_dz: 2 L_B* unless another rule was chosen, see
    :meth:`~emgdz.models.TrainedModel.set_threshold`) and SCA, the bound, and the error
    distribution. ``guarantee_holds`` compares P(M_a) with the rule's promised level.

    Returns the rows and the errors τ_h − τ̂_h of shape (n, n_joints)."""
    pred, tau = predictions(model, trials)
    mods = {"da": Direct(), "dza": DeadZone(model.t_dz),
            **{f"sca{s:g}": Scaled(s) for s in SCA_FACTORS}}
    lt = l_test(pred, tau)
    t_dz = model.t_dz
    th = getattr(model, "threshold", None)
    promised = P_B_STAR if th is None else th.level
    rows = []
    outs = {k: m(pred) for k, m in mods.items()}
    for j, joint in enumerate(model.joints):
        b = model.bounds[j]
        t = float(t_dz[j])
        row = {"joint": joint, "split": split, "n_test": int(tau.shape[0]),
               "tau_abs_mean": float(np.abs(tau[:, j]).mean()),
               "l_b_star": b.l_b_star, "k_star": b.k_star, "t_dz": t, "C": b.C,
               "R": b.R, "delta": b.delta, "n_train": b.n, "train_mae": b.train_mae,
               "l_test": float(lt[j]), "bound_holds": bool(lt[j] <= b.l_b_star),
               "p_ma_bound": matched_assistance_bound(t, b.l_b_star),
               "p_ma_bound_any_mean": matched_assistance_bound(t, b.l_b_star,
                                                               zero_mean=False)
               if t >= b.l_b_star else float("nan")}
        for k, out in outs.items():
            row[f"p_ma_{k}"] = float(matched_probability(out[:, j], tau[:, j]))
            row[f"pci_{k}"] = float(pci(out[:, j], tau[:, j], mean=True))
        row["guarantee_holds"] = bool(row["p_ma_dza"] >= promised)
        es = error_summary(pred[:, j], tau[:, j])
        row.update({f"err_{k}": v for k, v in es.items() if k != "n"})
        rows.append(row)
    return rows, tau - pred
