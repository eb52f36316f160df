"""Offline evaluation of one trained model on held-out trials (experiment 1, SCA study,
and the guarantee on unseen tasks)."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from emgdz.bound import P_B_STAR, matched_assistance_bound
from emgdz.bound.diagnostics import error_diagnostics, premises
from emgdz.control import DeadZone, Direct, Scaled
from emgdz.metrics import (
    assistance_given,
    assistance_summary,
    error_summary,
    excessive_probability,
    l_test,
    matched_probability,
    pci,
    reversed_probability,
)

#: Diagnostics copied into the per-joint rows (prefix ``diag_``).
DIAG_FIELDS = ("mean", "std", "skewness", "excess_kurtosis", "n_eff", "tau_int", "acf_lag1",
               "acf_first_zero_s", "normaltest_p_thinned", "n_thinned")

#: Scaled-assistance factors of Molinaro et al. 2024 (0.15-0.2).
SCA_FACTORS = (0.15, 0.2)


def predictions(model, trials: Sequence, *, counts: bool = False):
    """Concatenated (τ̂_h, τ_h) of shape (n, n_joints) over trials (valid samples only);
    with ``counts=True`` also the number of samples per trial.

    Parameters
    ----------
    model : TrainedModel
        The model (:meth:`~emgdz.models.TrainedModel.predict` without padding: the first
        samples a window or delay cannot cover are dropped).
    trials : sequence of Trial
        The trials, concatenated in order.
    counts : bool
        Also return the valid samples per trial (default False).

    Returns
    -------
    tau_hat, tau : ndarray of shape (n, n_joints)
        The estimates and the measured torques (N·m).
    counts : list of int
        Only with ``counts=True``: samples per trial (they sum to n).
    """
    P, Y = [], []
    for tr in trials:
        p, first = model.predict(tr, pad=False)
        P.append(p)
        Y.append(tr.tau[first:])
    out = np.concatenate(P), np.concatenate(Y)
    return (*out, [p.shape[0] for p in P]) if counts else out


def diagnostic_fields(diag: dict, prefix: str = "diag_") -> dict:
    """The scalar diagnostics and premise verdicts of :func:`error_diagnostics` as flat
    row fields.

    Parameters
    ----------
    diag : dict
        The result of :func:`emgdz.bound.diagnostics.error_diagnostics`.
    prefix : str
        Prefix of every field name (default ``"diag_"``).

    Returns
    -------
    dict
        ``<prefix><name>`` for each of :data:`DIAG_FIELDS`, ``<prefix>mean_ci_lo`` and
        ``<prefix>mean_ci_hi`` (the 95 % interval of the mean error, N·m) and the premise
        verdicts of :func:`emgdz.bound.diagnostics.premises`.
    """
    out = {f"{prefix}{k}": diag[k] for k in DIAG_FIELDS}
    out[f"{prefix}mean_ci_lo"], out[f"{prefix}mean_ci_hi"] = diag["mean_ci95"]
    out.update({f"{prefix}{k}": v for k, v in premises(diag).items()})
    return out


def assistance_fields(tau_r, tau_h, condition: str, *, level: float, segments=None
                      ) -> dict:
    """The metrics of the assistance given (:func:`emgdz.metrics.assistance_summary`) as
    row fields suffixed ``_<condition>``: ``assisted_frac``, ``precision``,
    ``wrong_torque`` (N·m), ``vacuous`` and the per-trial precision (``precision_trials``,
    ``precise_trials``, ``precise_trials_ci_lo`` / ``_hi``, ``precision_trial_min``,
    ``precision_trial_median``).

    Parameters
    ----------
    tau_r, tau_h : ndarray, shape (n,)
        Desired interaction torque and human torque of one joint (N·m).
    condition : str
        The suffix (``dza``, ``da``, ...).
    level : float
        The promised level the per-trial precision is compared with.
    segments : sequence of int, optional
        Samples per trial.

    Returns
    -------
    dict
    """
    s = assistance_summary(tau_r, tau_h, level=level, segments=segments)
    return {f"{k}_{condition}": v for k, v in s.items()}


def joint_rows(model, trials: Sequence, *, split: str, predicted=None
               ) -> tuple[list[dict], np.ndarray]:
    """Per-joint metrics of ``model`` on ``trials``: L_test vs L_B*, P(M_a) and PCI under
    DA, DZA (the model's T_dz: 2 L_B* unless another rule was chosen, see
    :meth:`~emgdz.models.TrainedModel.set_threshold`) and SCA, the bound, and the error
    distribution. ``guarantee_holds`` compares P(M_a) with the rule's promised level;
    per condition the assistance given (:func:`assistance_fields`: assisted fraction,
    precision of assistance, wrong torque, ``vacuous``, the precision over trials).

    ``predicted``: ``predictions(model, trials, counts=True)`` when the caller already
    has it (it is not recomputed). Returns the rows and the errors τ_h − τ̂_h of shape
    (n, n_joints).

    Parameters
    ----------
    model : TrainedModel
        The trained model with its bounds and threshold.
    trials : sequence of Trial
        The held-out trials, pooled.
    split : str
        Recorded in each row's ``split`` (e.g. ``"test"`` or an unseen task's name).
    predicted : tuple, optional
        ``(tau_hat, tau, counts)`` of :func:`predictions` with ``counts=True``; ``None``
        (default) computes it.

    Returns
    -------
    rows : list of dict
        One per joint: the bound's fields (``l_b_star``, ``k_star``, ``t_dz``, ``C``, ``R``,
        ``delta``...), ``l_test``, ``bound_holds``, ``p_ma_<c>``, ``pci_<c>`` and the
        assistance given per condition ``c`` (``da``, ``dza``, ``sca0.15``, ``sca0.2``),
        ``p_ra_dza``, ``p_ea_dza``, ``guarantee_holds``, ``err_*`` and ``diag_*``
        (torques in N·m).
    errors : ndarray of shape (n, n_joints)
        τ_h − τ̂_h (N·m).
    """
    pred, tau, counts = (predictions(model, trials, counts=True) if predicted is None
                         else predicted)
    mods: dict[str, Callable[[np.ndarray], np.ndarray]] = {
        "da": Direct(), "dza": DeadZone(model.t_dz),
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
               "envelope": getattr(model, "envelope", "zero-phase"),
               "delay_s": float(model.config.delay), "R_rule": b.R_rule,
               "l_b_star_n_eff": b.l_b_star_n_eff,
               "n_eff_train": (b.diagnostics or {}).get("n_eff"),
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
            given = assistance_given(out[:, j], tau[:, j])
            for g in ("frac_zero", "mean_abs_tau_r", "matched_ratio"):
                row[f"{g}_{k}"] = given[g]
            row.update(assistance_fields(out[:, j], tau[:, j], k, level=promised,
                                         segments=counts))
        row["p_ra_dza"] = float(reversed_probability(outs["dza"][:, j], tau[:, j]))
        row["p_ea_dza"] = float(excessive_probability(outs["dza"][:, j], tau[:, j]))
        row["guarantee_holds"] = bool(row["p_ma_dza"] >= promised)
        es = error_summary(pred[:, j], tau[:, j])
        row.update({f"err_{k}": v for k, v in es.items() if k != "n"})
        row.update(diagnostic_fields(error_diagnostics(tau[:, j] - pred[:, j], fs=model.fs,
                                                       segments=counts)))
        rows.append(row)
    return rows, tau - pred
