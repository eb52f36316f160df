"""The matched-assistance guarantee of the dead-zone (paper Sec. II-C-2).

* Theorem 1 (Eq. pb), zero-mean Gaussian errors:
  ``P(M_a) >= 2 Phi(sqrt(2/pi) T_dz / L_B*) - 1``.
* Theorem 2, Appendix B (Eq. worst), Gaussian errors of any mean, valid for T_dz >= L_B*:
  ``P(M_a) >= Phi(sqrt(2/pi) (T_dz - L_B*) / L_B*) + Phi(sqrt(2/pi) (T_dz + L_B*) / L_B*) - 1``.
* Remark 1 (Eq. Pb*): with T_dz = 2 L_B*, the zero-mean bound is 0.8895 ("0.89").
"""

from __future__ import annotations

import math

import numpy as np
from scipy import optimize
from scipy.stats import norm

_K = math.sqrt(2.0 / math.pi)


def _check_lb(l_b_star) -> np.ndarray:
    lb = np.asarray(l_b_star, dtype=float)
    if np.any(~np.isfinite(lb)) or np.any(lb <= 0):
        raise ValueError(f"l_b_star ({l_b_star}) must be positive and finite")
    return lb


def matched_assistance_bound(t_dz, l_b_star, *, zero_mean: bool = True):
    """Lower bound on P(M_a) for a dead-zone of threshold ``t_dz`` (Theorem 1 / Eq. worst).

    Parameters
    ----------
    t_dz : float or array
        Dead-zone threshold (N·m), >= 0.
    l_b_star : float or array
        Generalisation-error upper bound L_B* (N·m), > 0.
    zero_mean : bool
        ``True``: Theorem 1 (Eq. pb), errors ~ N(0, sigma^2). ``False``: Appendix B
        (Eq. worst), errors ~ N(mu, sigma^2), valid only for ``t_dz >= l_b_star``.

    Returns
    -------
    float or ndarray
        The bound (a probability). ``matched_assistance_bound(2, 1)`` is 0.8895...
    """
    lb = _check_lb(l_b_star)
    t = np.asarray(t_dz, dtype=float)
    if np.any(~np.isfinite(t)) or np.any(t < 0):
        raise ValueError(f"t_dz ({t_dz}) must be non-negative and finite")
    if zero_mean:
        out = 2.0 * norm.cdf(_K * t / lb) - 1.0
    else:
        if np.any(t < lb):
            raise ValueError(f"the non-zero-mean bound (Appendix B, Eq. worst) holds only for "
                             f"t_dz >= l_b_star; got t_dz {t_dz} < l_b_star {l_b_star}")
        out = norm.cdf(_K * (t - lb) / lb) + norm.cdf(_K * (t + lb) / lb) - 1.0
    return float(out) if np.ndim(out) == 0 else out


#: P_B* of Eq. (Pb*): the guaranteed P(M_a) at T_dz = 2 L_B* (zero-mean errors).
P_B_STAR: float = matched_assistance_bound(2.0, 1.0)


def threshold_for(p: float, l_b_star: float, *, zero_mean: bool = True) -> float:
    """The smallest ``t_dz`` whose bound reaches ``p`` (the inverse of
    :func:`matched_assistance_bound`).

    For ``zero_mean=True``: ``t_dz = L_B* sqrt(pi/2) Phi^-1((1 + p) / 2)``. For
    ``zero_mean=False`` the bound is increasing in ``t_dz`` on its domain ``t_dz >= L_B*``
    and is solved numerically; a ``p`` the bound already reaches at ``t_dz = L_B*``
    returns ``L_B*``, the smallest threshold the bound is valid for.

    Parameters
    ----------
    p : float
        The probability the bound must reach, in [0, 1).
    l_b_star : float
        Generalisation-error upper bound L_B* (N·m), > 0.
    zero_mean : bool
        ``True``: Theorem 1 (Eq. pb); ``False``: Appendix B (Eq. worst), errors of any mean.

    Returns
    -------
    float
        The threshold t_dz (N·m); ``threshold_for(P_B_STAR, L)`` is ``2 L`` to rounding
        (Remark 1).

    Raises
    ------
    ValueError
        ``p`` outside [0, 1), or ``l_b_star`` not positive and finite.
    """
    lb = float(_check_lb(l_b_star))
    if not 0.0 <= p < 1.0:
        raise ValueError(f"p ({p}) must be in [0, 1)")
    if zero_mean:
        return lb * norm.ppf((1.0 + p) / 2.0) / _K
    if matched_assistance_bound(lb, lb, zero_mean=False) >= p:
        return lb
    hi = 2.0 * lb
    while matched_assistance_bound(hi, lb, zero_mean=False) < p:
        hi *= 2.0
    return float(optimize.brentq(lambda t: matched_assistance_bound(t, lb, zero_mean=False)
                                 - p, lb, hi, xtol=1e-14 * lb, rtol=1e-14))
