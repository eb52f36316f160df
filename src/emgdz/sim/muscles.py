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
  adds antagonist activity that produces no net torque. Solved by a damped semismooth Newton
  method on the 2 KKT multipliers, vectorised over samples (no generic optimiser per
  sample). Infeasible torques are reported.
* **Activation dynamics**: first order with activation / deactivation time constants
  0.01 / 0.04 s (facts §4, Millard2012 defaults); the neural excitation is obtained by
  inverting it.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator

from emgdz._core import jit as _jit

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

        # the interpolants' breakpoints and power-basis coefficients for _arms_kernel
        x_sh, c_sh, x_el, c_el = (np.ascontiguousarray(a, dtype=float)
                                  for a in (self._sh.x, self._sh.c, self._el.x, self._el.c))
        self._pp = (x_sh, c_sh, x_el, c_el)

    def moment_arms(self, q: np.ndarray) -> np.ndarray:
        """Moment arms R of shape (n, 2, 10) in m for q of shape (n, 2) (rad).

        Compiled (numba), :func:`_arms_kernel` evaluates the PCHIP polynomials with the
        operations of scipy's ``PPoly`` evaluation in its order (bit-identical, pinned by
        a test); without numba the scipy interpolants run.

        Parameters
        ----------
        q : array of shape (n, 2) or (2,)
            Joint angles (rad): shoulder, elbow (each clamped to its table's range).

        Returns
        -------
        ndarray of shape (n, 2, 10)
            Moment arm (m) of each muscle about each joint.
        """
        q = np.atleast_2d(q)
        if _jit.ENABLED and q.ndim == 2 and q.shape[1] == 2:
            out = np.empty((q.shape[0], 2, len(self.names)))
            _arms_kernel(np.ascontiguousarray(q, dtype=float), *self._pp, out)
            return out
        qs = np.clip(q[:, 0], _SH_ANGLES[0], _SH_ANGLES[-1])
        qe = np.clip(q[:, 1], _EL_ANGLES[0], _EL_ANGLES[-1])
        return np.stack([self._sh(qs), self._el(qe)], axis=1)

    def torque_matrix(self, q: np.ndarray) -> np.ndarray:
        """A = R diag(F_max) of shape (n, 2, 10): joint torque (N·m) per unit activation.

        Parameters
        ----------
        q : array of shape (n, 2) or (2,)
            Joint angles (rad).

        Returns
        -------
        ndarray of shape (n, 2, 10)
            Joint torque (N·m) per unit activation of each muscle.
        """
        return self.moment_arms(q) * self.f_max

    def capacity(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-joint (min, max) torque of shape (n, 2) each when that joint alone is loaded.

        Parameters
        ----------
        q : array of shape (n, 2) or (2,)
            Joint angles (rad).

        Returns
        -------
        lo, hi : ndarray of shape (n, 2)
            Least (all muscles of negative moment fully active) and greatest torque per
            joint (N·m).
        """
        A = self.torque_matrix(q)
        return np.minimum(A, 0).sum(axis=2), np.maximum(A, 0).sum(axis=2)

    def load_share(self, tau: np.ndarray, q: np.ndarray, cocontraction=0.0,
                   max_iter: int = 100, tol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
        """Activations producing ``tau`` at posture ``q`` (see module docstring).

        The problem ``min ||a - c||^2 s.t. A a = tau, 0 <= a <= 1`` has, by its KKT
        conditions, the solution ``a = clip(c + A^T lam, 0, 1)`` with the multiplier
        ``lam`` (2 numbers per sample) solving ``A clip(c + A^T lam, 0, 1) = tau``. That
        piecewise-linear equation is the gradient of a convex, piecewise-quadratic dual
        function Phi(lam); it is minimised by Newton steps (generalised Hessian
        ``A_F A_F^T`` over the unsaturated muscles F) with Armijo backtracking on Phi,
        vectorised over samples.

        Parameters
        ----------
        tau : array of shape (n, 2)
            Joint torques (N·m).
        q : array of shape (n, 2)
            Joint angles (rad).
        cocontraction : float or array of shape (n,) or (n, 10)
            Co-contraction level c in [0, 1), common or per muscle.
        max_iter : int
            Most Newton steps per sample.
        tol : float
            A sample's iteration stops once its torque residual max-norm is at most this
            (N·m).

        Returns
        -------
        a : ndarray of shape (n, 10)
            Activations in [0, 1].
        infeasible : ndarray of bool, shape (n,)
            Samples whose torque could not be produced within 1e-6 N·m (activations are
            then the saturated best effort); a warning is logged.
        """
        tau = np.atleast_2d(np.asarray(tau, dtype=float))
        A = self.torque_matrix(q)
        n = tau.shape[0]
        c = self._cocontraction(cocontraction, n)
        if not np.isfinite(tau).all():
            raise ValueError("tau must be finite")
        if _jit.ENABLED:                 # the same algorithm per sample, compiled
            a = np.empty((n, A.shape[2]))
            fnorm = np.empty(n)
            _share_kernel(np.ascontiguousarray(tau), np.ascontiguousarray(A),
                          np.ascontiguousarray(c), a, fnorm, int(max_iter), float(tol))
        else:
            a, fnorm = _newton_share(tau, A, c, max_iter, tol)
        return a, self._report_infeasible(fnorm, n)

    def _cocontraction(self, cocontraction, n: int) -> np.ndarray:
        """The co-contraction level per sample and muscle, shape (n, n_muscles), checked."""
        c = np.asarray(cocontraction, dtype=float)
        if c.ndim == 2:
            if c.shape != (n, len(self.names)):
                raise ValueError(f"cocontraction has shape {c.shape}; expected "
                                 f"({n}, {len(self.names)}) or ({n},)")
            c = c.copy()
        else:
            c = np.broadcast_to(c, (n,))[:, None].repeat(len(self.names), axis=1)
        if np.any((c < 0) | (c >= 1)) or not np.isfinite(c).all():
            raise ValueError("cocontraction must be in [0, 1)")
        return c

    @staticmethod
    def _report_infeasible(fnorm: np.ndarray, n: int) -> np.ndarray:
        infeasible = fnorm > 1e-6
        if infeasible.any():
            log.warning("load sharing: %d of %d torque samples are infeasible (max error "
                        "%.3g N·m); activations saturated", int(infeasible.sum()), n,
                        float(fnorm.max()))
        return infeasible

    def excitation(self, a: np.ndarray, dt: float, a_prev: np.ndarray | None = None
                   ) -> np.ndarray:
        """Neural excitation u (n, 10) whose first-order activation dynamics give ``a``:
        ``da/dt = (u - a) / tau``, tau = tau_act if rising else tau_deact, with a causal
        (backward) difference from ``a_prev`` (the sample before ``a[0]``; default a[0]);
        u clipped to [0, 1]. Compiled (numba) in :func:`_excitation_kernel`, the same
        elementwise operations (bit-identical).

        Parameters
        ----------
        a : array of shape (n, 10)
            Activations in [0, 1].
        dt : float
            Sample period of ``a`` (s).
        a_prev : array of shape (10,), optional
            The activations of the sample before ``a[0]`` (default ``a[0]``).

        Returns
        -------
        ndarray of shape (n, 10)
            Excitations in [0, 1].
        """
        if (_jit.ENABLED and isinstance(a, np.ndarray) and a.ndim == 2 and a.shape[0] > 0
                and a.dtype == np.float64):
            prev = a[0] if a_prev is None else np.asarray(a_prev, dtype=float)
            if prev.shape == a.shape[1:]:
                out = np.empty_like(a, order="C")
                _excitation_kernel(np.ascontiguousarray(a), np.ascontiguousarray(prev),
                                   float(dt), float(self.params.tau_act),
                                   float(self.params.tau_deact), out)
                return out
        prev = a[:1] if a_prev is None else np.asarray(a_prev)[None, :]
        da = np.diff(np.vstack([prev, a]), axis=0) / dt
        tau = np.where(da > 0, self.params.tau_act, self.params.tau_deact)
        return np.clip(a + tau * da, 0.0, 1.0)

    def activation(self, u: np.ndarray, dt: float) -> np.ndarray:
        """Forward activation dynamics (exact exponential step per sample).

        Parameters
        ----------
        u : ndarray of shape (n, 10)
            Excitations in [0, 1]; the activation starts at ``u[0]``.
        dt : float
            Sample period (s).

        Returns
        -------
        ndarray of shape (n, 10)
            Activations, with time constant ``tau_act`` while rising, ``tau_deact`` while
            falling.
        """
        out = np.empty_like(u)
        prev = u[0].copy()
        ka = 1 - np.exp(-dt / self.params.tau_act)
        kd = 1 - np.exp(-dt / self.params.tau_deact)
        for k in range(u.shape[0]):
            gain = np.where(u[k] > prev, ka, kd)
            prev = prev + gain * (u[k] - prev)
            out[k] = prev
        return out



def _newton_share(tau: np.ndarray, A: np.ndarray, c: np.ndarray, max_iter: int,
                  tol: float) -> tuple[np.ndarray, np.ndarray]:
    """:meth:`MuscleModel.load_share`'s Newton iteration on the dual, vectorised over samples
    (numpy; the compiled path is :func:`_share_kernel`). Returns the activations (n, m)
    and the final residual max-norm per sample (N·m)."""
    n = tau.shape[0]
    lam = np.zeros((n, 2))

    def evaluate(rows, lam_rows):
        """z, a, the residual F = grad Phi and the dual objective Phi (convex)."""
        z = c[rows] + np.einsum("nij,ni->nj", A[rows], lam_rows)
        a = np.clip(z, 0.0, 1.0)
        psi = np.where(z < 0, 0.0, np.where(z > 1, z - 0.5, 0.5 * z * z)).sum(axis=1)
        F = np.einsum("nij,nj->ni", A[rows], a) - tau[rows]
        return z, a, F, psi - (lam_rows * tau[rows]).sum(axis=1)

    rows = np.arange(n)
    scale = np.einsum("nij,nij->n", A, A)
    z, a, F, phi = evaluate(rows, lam)
    fnorm = np.abs(F).max(axis=1)
    for _ in range(max_iter):
        act = rows[fnorm > tol]
        if act.size == 0:
            break
        free = (z[act] >= 0) & (z[act] <= 1)
        Af = A[act] * free[:, None, :]
        J = np.einsum("nij,nkj->nik", Af, Af)
        # Levenberg-style regularisation scaled by the full A A^T: where every muscle
        # acting in some direction is saturated, the step falls back to a gradient step
        J[:, [0, 1], [0, 1]] += 1e-6 * scale[act, None]
        d = np.linalg.solve(J, F[act][..., None])[..., 0]
        slope = (F[act] * d).sum(axis=1)
        t = np.ones(act.size)
        pending = np.ones(act.size, dtype=bool)
        for _ in range(30):  # Armijo backtracking on the convex dual objective
            sub = act[pending]
            cand = lam[sub] - t[pending, None] * d[pending]
            zc, ac, Fc, pc = evaluate(sub, cand)
            ok = pc <= phi[sub] - 1e-4 * t[pending] * slope[pending] + 1e-14 * np.abs(
                phi[sub])
            acc = sub[ok]
            lam[acc], z[acc], a[acc] = cand[ok], zc[ok], ac[ok]
            F[acc], phi[acc] = Fc[ok], pc[ok]
            idx = np.flatnonzero(pending)
            pending[idx[ok]] = False
            if not pending.any():
                break
            t[pending] *= 0.5
        fnorm[act] = np.abs(F[act]).max(axis=1)
        if pending.all():
            break  # no descent anywhere: the remaining samples are infeasible
    return a, fnorm


def _dual(tau, A, c, lam0, lam1, z, a, F):
    """z = c + Aᵀλ, a = clip(z, 0, 1), F = A a − τ for one sample (in place); returns the
    dual objective Φ(λ) = Σ ψ(z) − λ·τ."""
    m = c.shape[0]
    psi = 0.0
    f0 = -tau[0]
    f1 = -tau[1]
    for i in range(m):
        zi = c[i] + A[0, i] * lam0 + A[1, i] * lam1
        z[i] = zi
        if zi < 0.0:
            ai = 0.0
        elif zi > 1.0:
            ai = 1.0
            psi += zi - 0.5
        else:
            ai = zi
            psi += 0.5 * zi * zi
        a[i] = ai
        f0 += A[0, i] * ai
        f1 += A[1, i] * ai
    F[0] = f0
    F[1] = f1
    return psi - (lam0 * tau[0] + lam1 * tau[1])


def _share_kernel(tau, A, c, a_out, fnorm_out, max_iter, tol):
    """Per-sample semismooth Newton with Armijo backtracking on the dual (the algorithm
    of :meth:`MuscleModel.load_share`, one sample at a time: its vectorised numpy form is
    dominated by call overhead on the 8-bin packets of the closed loop, this compiled form
    is not). Fills a_out (n, m) and the final max |A a − τ| per sample in fnorm_out."""
    n, m = c.shape
    z = np.empty(m)
    a = np.empty(m)
    zc = np.empty(m)
    ac = np.empty(m)
    F = np.empty(2)
    Fc = np.empty(2)
    for k in range(n):
        Ak, ck, tk = A[k], c[k], tau[k]
        lam0 = 0.0
        lam1 = 0.0
        scale = 0.0
        for j in range(2):
            for i in range(m):
                scale += Ak[j, i] * Ak[j, i]
        phi = _dual(tk, Ak, ck, lam0, lam1, z, a, F)
        fnorm = max(abs(F[0]), abs(F[1]))
        for _ in range(max_iter):
            if not fnorm > tol:
                break
            j00 = 0.0
            j01 = 0.0
            j11 = 0.0
            for i in range(m):
                if 0.0 <= z[i] <= 1.0:
                    j00 += Ak[0, i] * Ak[0, i]
                    j01 += Ak[0, i] * Ak[1, i]
                    j11 += Ak[1, i] * Ak[1, i]
            j00 += 1e-6 * scale
            j11 += 1e-6 * scale
            det = j00 * j11 - j01 * j01
            d0 = (j11 * F[0] - j01 * F[1]) / det
            d1 = (j00 * F[1] - j01 * F[0]) / det
            slope = F[0] * d0 + F[1] * d1
            t = 1.0
            accepted = False
            for _ in range(30):
                c0 = lam0 - t * d0
                c1 = lam1 - t * d1
                pc = _dual(tk, Ak, ck, c0, c1, zc, ac, Fc)
                if pc <= phi - 1e-4 * t * slope + 1e-14 * abs(phi):
                    lam0, lam1, phi = c0, c1, pc
                    for i in range(m):
                        z[i] = zc[i]
                        a[i] = ac[i]
                    F[0] = Fc[0]
                    F[1] = Fc[1]
                    accepted = True
                    break
                t *= 0.5
            fnorm = max(abs(F[0]), abs(F[1]))
            if not accepted:
                break           # no descent: the sample is infeasible
        for i in range(m):
            a_out[k, i] = a[i]
        fnorm_out[k] = fnorm


def _ppoly_eval(x, c, xq, out, r, j):
    """``out[r, j, :]`` = the piecewise polynomial (breakpoints ``x``, power-basis
    coefficients ``c`` of shape (k + 1, n_intervals, m), no extrapolation) at ``xq``
    clipped to [x[0], x[-1]], as scipy's ``PPoly.__call__`` computes it: the interval i
    with x[i] <= xq < x[i + 1] (the last one closed), then
    ``res = res + c[k - p, i] * z * 1.0`` for p = 0..k with z = 1, s, s·s, ... and
    s = xq − x[i]; NaN for a NaN ``xq``."""
    nx = x.shape[0]
    lo, hi = x[0], x[nx - 1]
    v = xq
    if v < lo:                          # np.clip (NaN passes)
        v = lo
    elif v > hi:
        v = hi
    m = c.shape[2]
    if not (lo <= v <= hi):
        for i in range(m):
            out[r, j, i] = np.nan
        return
    if v == hi:
        iv = nx - 2
    else:
        iv = 0
        while iv < nx - 2 and v >= x[iv + 1]:
            iv += 1
    s = v - x[iv]
    kk = c.shape[0]
    for i in range(m):
        res = 0.0
        z = 1.0
        for p in range(kk):
            res = res + c[kk - p - 1, iv, i] * z * 1.0
            if p < kk - 1:
                z *= s
        out[r, j, i] = res


def _arms_kernel(q, x_sh, c_sh, x_el, c_el, out):
    """Moment arms (n, 2, m) of :meth:`MuscleModel.moment_arms` for q (n, 2)."""
    for r in range(q.shape[0]):
        _ppoly_eval(x_sh, c_sh, q[r, 0], out, r, 0)
        _ppoly_eval(x_el, c_el, q[r, 1], out, r, 1)


def _excitation_kernel(a, prev, dt, tau_act, tau_deact, out):
    """:meth:`MuscleModel.excitation` for a (n, m) after ``prev`` (m,): per element
    ``da = (a[k] - a[k-1]) / dt``, ``tau = tau_act if da > 0 else tau_deact``,
    ``out = clip(a + tau * da, 0, 1)`` as ``np.clip`` (NaN passes)."""
    n, m = a.shape
    for k in range(n):
        for i in range(m):
            before = prev[i] if k == 0 else a[k - 1, i]
            da = (a[k, i] - before) / dt
            tau = tau_act if da > 0 else tau_deact
            x = a[k, i] + tau * da
            if not np.isnan(x):
                x = x if x > 0.0 else 0.0
                x = x if x < 1.0 else 1.0
            out[k, i] = x


_excitation_kernel = _jit.njit(_excitation_kernel)
_ppoly_eval = _jit.njit(_ppoly_eval)
_arms_kernel = _jit.njit(_arms_kernel)
_dual = _jit.njit(_dual)
_share_kernel = _jit.njit(_share_kernel)
