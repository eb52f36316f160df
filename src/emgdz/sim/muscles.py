"""Ten arm muscles: the 8 recorded ones plus the unrecorded biceps heads (facts §4).

* Moment arms (m, + = flexion) are shape-preserving (PCHIP) interpolants of the tables of
  reference facts §4, held constant outside the tabulated range; the elbow moment arms do
  not depend on the shoulder angle.
* Forces are ``F_max * strength * a`` (no force-length/velocity scaling: an ASSUMED
  simplification; the tabulated moment arms carry the posture dependence).
* **Load sharing**: activations solve ``min sum_i (a_i - c)^2`` subject to
  ``A(q) a = tau`` and ``0 <= a <= 1``, with ``A = R(q) diag(F_max)`` of shape (2, 10) and a
  co-contraction level ``c >= 0``. For ``c = 0`` this is the classic ``min sum a^2``
  criterion (Crowninshield & Brand 1981); ``c > 0`` pulls every muscle towards ``c``, which
  adds antagonist activity that produces no net torque. Solved by a small closed-form active
  set (2x2 solves), vectorised over samples. Infeasible torques are reported.
* **Activation dynamics**: first order with activation / deactivation time constants
  0.01 / 0.04 s (facts §4, Millard2012 defaults); the neural excitation is obtained by
  inverting it.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator

log = logging.getLogger("emgdz")

MUSCLES: tuple[str, ...] = ("BRD", "BRA", "TRILong", "TRIMed", "TRILat", "DELTAnt",
                            "DELTPost", "DELTMed", "BICLong", "BICShort")
RECORDED: tuple[str, ...] = MUSCLES[:8]

#: F_max (N), facts §4.
F_MAX = {"DELTAnt": 1218.9, "DELTMed": 1103.5, "DELTPost": 201.6, "TRILong": 771.8,
         "TRILat": 717.5, "TRIMed": 717.5, "BRA": 1177.4, "BRD": 276.0,
         "BICLong": 525.1, "BICShort": 316.8}

_SH_ANGLES = np.deg2rad([0, 30, 60, 90])
_EL_ANGLES = np.deg2rad([0, 45, 90, 120])
#: Shoulder moment arms (cm) at 0/30/60/90 deg, facts §4. Biceps: ASSUMED (not in the
#: tables): long head a weak shoulder flexor (+1.5 cm), short head +1.0 cm.
_SHOULDER_CM = {
    "DELTAnt": [3.86, 4.45, 4.24, 2.58], "DELTMed": [0.11, 1.30, 1.89, 2.09],
    "DELTPost": [-3.00, -2.51, -1.97, -1.33], "TRILong": [-1.59, -2.11, -2.33, -2.45],
    "BICLong": [1.5, 1.5, 1.5, 1.5], "BICShort": [1.0, 1.0, 1.0, 1.0],
}
#: Elbow moment arms (cm) at 0/45/90/120 deg, facts §4. Biceps: ASSUMED, a typical
#: MoBL-ARMS-like profile (not in the tables).
_ELBOW_CM = {
    "TRILong": [-1.98, -2.42, -2.15, -2.09], "TRILat": [-1.98, -2.42, -2.15, -2.09],
    "TRIMed": [-1.98, -2.42, -2.15, -2.09], "BRA": [1.08, 1.41, 2.37, 2.44],
    "BRD": [1.45, 4.89, 8.53, 9.84], "BICLong": [1.5, 3.2, 4.5, 4.0],
    "BICShort": [1.5, 3.2, 4.5, 4.0],
}


@dataclass(frozen=True)
class MuscleParams:
    """Muscle settings (defaults: facts §4)."""

    tau_act: float = 0.01
    tau_deact: float = 0.04
    strength: float = 1.0


class MuscleModel:
    """Moment arms, load sharing and activation dynamics of the ten muscles.

    Parameters
    ----------
    strength : float
        Scales every F_max (per-subject strength).
    params : MuscleParams, optional
    """

    def __init__(self, strength: float = 1.0, params: MuscleParams | None = None):
        self.params = params or MuscleParams()
        self.strength = float(strength)
        if not self.strength > 0:
            raise ValueError(f"strength ({strength}) must be positive")
        self.names = MUSCLES
        self.f_max = np.array([F_MAX[m] for m in MUSCLES]) * self.strength
        zero = [0.0] * 4
        self._sh = PchipInterpolator(_SH_ANGLES, np.array(
            [_SHOULDER_CM.get(m, zero) for m in MUSCLES]).T / 100.0, extrapolate=False)
        self._el = PchipInterpolator(_EL_ANGLES, np.array(
            [_ELBOW_CM.get(m, zero) for m in MUSCLES]).T / 100.0, extrapolate=False)

    def moment_arms(self, q: np.ndarray) -> np.ndarray:
        """Moment arms R of shape (n, 2, 10) in m for q of shape (n, 2) (rad)."""
        q = np.atleast_2d(q)
        qs = np.clip(q[:, 0], _SH_ANGLES[0], _SH_ANGLES[-1])
        qe = np.clip(q[:, 1], _EL_ANGLES[0], _EL_ANGLES[-1])
        return np.stack([self._sh(qs), self._el(qe)], axis=1)

    def torque_matrix(self, q: np.ndarray) -> np.ndarray:
        """A = R diag(F_max) of shape (n, 2, 10): joint torque (N·m) per unit activation."""
        return self.moment_arms(q) * self.f_max

    def capacity(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-joint (min, max) torque of shape (n, 2) each when that joint alone is loaded."""
        A = self.torque_matrix(q)
        return np.minimum(A, 0).sum(axis=2), np.maximum(A, 0).sum(axis=2)

    def load_share(self, tau: np.ndarray, q: np.ndarray, cocontraction=0.0,
                   max_iter: int = 25) -> tuple[np.ndarray, np.ndarray]:
        """Activations producing ``tau`` at posture ``q`` (see module docstring).

        Parameters
        ----------
        tau : array of shape (n, 2)
            Joint torques (N·m).
        q : array of shape (n, 2)
            Joint angles (rad).
        cocontraction : float or array of shape (n,)
            Co-contraction level c in [0, 1).

        Returns
        -------
        a : ndarray of shape (n, 10)
            Activations in [0, 1].
        infeasible : ndarray of bool, shape (n,)
            Samples whose torque could not be produced within 1e-6 N·m.
        """
        tau = np.atleast_2d(np.asarray(tau, dtype=float))
        A = self.torque_matrix(q)
        n = tau.shape[0]
        c = np.broadcast_to(np.asarray(cocontraction, dtype=float), (n,))
        if np.any((c < 0) | (c >= 1)):
            raise ValueError("cocontraction must be in [0, 1)")
        target = np.repeat(c[:, None], A.shape[2], axis=1)
        fixed = np.zeros((n, A.shape[2]), dtype=bool)  # at a bound
        a = target.copy()
        for _ in range(max_iter):
            free = ~fixed
            af = np.where(free[:, None, :], A, 0.0)
            resid = tau - np.einsum("nij,nj->ni", A, np.where(free, target, a))
            G = np.einsum("nij,nkj->nik", af, af)
            G[:, [0, 1], [0, 1]] += 1e-12 * (1 + G[:, [0, 1], [0, 1]])
            lam = np.linalg.solve(G, resid[..., None])[..., 0]
            a_new = np.where(free, target + np.einsum("nij,ni->nj", af, lam), a)
            low, high = a_new < -1e-12, a_new > 1 + 1e-12
            if not (low | high).any():
                a = a_new
                break
            fixed = fixed | low | high
            a = np.where(low, 0.0, np.where(high, 1.0, a_new))
        a = np.clip(a, 0.0, 1.0)
        # Release muscles fixed at a bound whose multiplier says they should move back
        # (one KKT pass); then recheck feasibility.
        err = np.abs(np.einsum("nij,nj->ni", A, a) - tau).max(axis=1)
        infeasible = err > 1e-6
        if infeasible.any():
            a[infeasible] = self._project_infeasible(tau[infeasible], A[infeasible],
                                                     c[infeasible])
            err = np.abs(np.einsum("nij,nj->ni", A, a) - tau).max(axis=1)
            infeasible = err > 1e-6
            if infeasible.any():
                log.warning("load sharing: %d of %d torque samples are infeasible (max "
                            "error %.3g N·m); activations saturated", int(infeasible.sum()),
                            n, float(err.max()))
        return a, infeasible

    @staticmethod
    def _project_infeasible(tau, A, c) -> np.ndarray:
        """Fallback for samples where the active set cycled: bounded least squares."""
        from scipy.optimize import lsq_linear

        out = np.empty((tau.shape[0], A.shape[2]))
        w = 1e-4  # small pull towards c keeps the solution unique
        for i in range(tau.shape[0]):
            M = np.vstack([A[i], w * np.eye(A.shape[2])])
            b = np.concatenate([tau[i], w * np.full(A.shape[2], c[i])])
            out[i] = lsq_linear(M, b, bounds=(0, 1), method="bvls").x
        return out

    def excitation(self, a: np.ndarray, dt: float) -> np.ndarray:
        """Neural excitation u (n, 10) whose first-order activation dynamics give ``a``:
        ``da/dt = (u - a) / tau``, tau = tau_act if u > a else tau_deact; u clipped to [0, 1]."""
        da = np.gradient(a, dt, axis=0)
        tau = np.where(da > 0, self.params.tau_act, self.params.tau_deact)
        return np.clip(a + tau * da, 0.0, 1.0)

    def activation(self, u: np.ndarray, dt: float) -> np.ndarray:
        """Forward activation dynamics (exact exponential step per sample)."""
        out = np.empty_like(u)
        prev = u[0].copy()
        ka = 1 - np.exp(-dt / self.params.tau_act)
        kd = 1 - np.exp(-dt / self.params.tau_deact)
        for k in range(u.shape[0]):
            gain = np.where(u[k] > prev, ka, kd)
            prev = prev + gain * (u[k] - prev)
            out[k] = prev
        return out
