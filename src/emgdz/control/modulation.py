"""Middle-level modulation: the desired interaction torque τ_r from the estimate τ̂_h.

* :class:`DeadZone` (DZA, Eq. dz): ``τ_r = τ̂_h − sign(τ̂_h) T_dz`` if ``|τ̂_h| >= T_dz``,
  else 0. The paper sets ``T_dz = 2 L_B*`` (Remark 1).
* :class:`Direct` (DA, Hoang et al. 2025): ``τ_r = τ̂_h`` (a dead-zone with T_dz = 0).
* :class:`Scaled` (SCA, Molinaro et al. 2024): ``τ_r = s τ̂_h``, s in 0.15-0.2.
* :class:`Transparent` (TR): ``τ_r = 0``.

Each is a callable on numpy arrays and torch tensors of shape (..., n_joints); per-joint
parameters broadcast over the last axis.
"""

from __future__ import annotations

import numpy as np

from emgdz._core.validation import lookup


def _is_torch(x) -> bool:
    return type(x).__module__.startswith("torch")


def _two(a: np.ndarray) -> tuple[float, float]:
    """A per-joint setting (a scalar or one value per joint) as two floats; an array of
    one value per joint is read as it is (no broadcast on the real-time path)."""
    if a.shape != (2,):
        a = np.broadcast_to(a, (2,))
    return float(a[0]), float(a[1])


class DeadZone:
    """Dead-zone modulation, Eq. (dz).

    Parameters
    ----------
    t_dz : float or array of shape (n_joints,)
        Threshold(s) T_dz >= 0 (N·m), e.g. ``2 * l_b_star`` per joint.
    """

    name = "dza"

    def __init__(self, t_dz):
        t = np.asarray(t_dz, dtype=float)
        if np.any(~np.isfinite(t)) or np.any(t < 0):
            raise ValueError(f"t_dz ({t_dz}) must be non-negative and finite")
        self.t_dz = t

    def __call__(self, tau_hat):
        if _is_torch(tau_hat):
            import torch  # lazy: torch, tqdm (importing this module does not load it)

            t = torch.as_tensor(self.t_dz, dtype=tau_hat.dtype, device=tau_hat.device)
            mag = torch.clamp(tau_hat.abs() - t, min=0.0)
            return torch.sign(tau_hat) * mag
        x = np.asarray(tau_hat, dtype=float)
        return np.sign(x) * np.maximum(np.abs(x) - self.t_dz, 0.0)

    def pair(self, t1: float, t2: float) -> tuple[float, float]:
        """Eq. (dz) on one two-joint sample in plain floats (the real-time path).

        Parameters
        ----------
        t1, t2 : float
            The estimate τ̂_h of joints 1 and 2 (N·m).

        Returns
        -------
        (float, float)
            τ_r of joints 1 and 2 (N·m).
        """
        a, b = self._t2
        r1 = t1 - a if t1 > a else (t1 + a if t1 < -a else 0.0)
        r2 = t2 - b if t2 > b else (t2 + b if t2 < -b else 0.0)
        return r1, r2

    @property
    def _t2(self) -> tuple[float, float]:
        return _two(self.t_dz)

    def __repr__(self) -> str:
        return f"DeadZone(t_dz={self.t_dz.tolist()})"


class Direct(DeadZone):
    """Direct assistance (DA): ``τ_r = τ̂_h``."""

    name = "da"

    def __init__(self):
        super().__init__(0.0)

    def __call__(self, tau_hat):
        return tau_hat.clone() if _is_torch(tau_hat) else np.array(tau_hat, dtype=float)

    def pair(self, t1: float, t2: float) -> tuple[float, float]:
        """``τ_r = τ̂_h`` on one two-joint sample in plain floats (the real-time path).

        Parameters
        ----------
        t1, t2 : float
            The estimate τ̂_h of joints 1 and 2 (N·m).

        Returns
        -------
        (float, float)
            τ_r of joints 1 and 2 (N·m), ``(t1, t2)``.
        """
        return t1, t2

    def __repr__(self) -> str:
        return "Direct()"


class Scaled:
    """Scaled assistance (SCA): ``τ_r = s τ̂_h``."""

    name = "sca"

    def __init__(self, s=0.2):
        arr = np.asarray(s, dtype=float)
        if np.any(~np.isfinite(arr)) or np.any(arr < 0) or np.any(arr > 1):
            raise ValueError(f"s ({s}) must be in [0, 1]")
        self.s = arr

    def __call__(self, tau_hat):
        if _is_torch(tau_hat):
            import torch  # lazy: torch, tqdm (importing this module does not load it)

            return tau_hat * torch.as_tensor(self.s, dtype=tau_hat.dtype,
                                             device=tau_hat.device)
        return np.asarray(tau_hat, dtype=float) * self.s

    def pair(self, t1: float, t2: float) -> tuple[float, float]:
        """``τ_r = s τ̂_h`` on one two-joint sample in plain floats (the real-time path).

        Parameters
        ----------
        t1, t2 : float
            The estimate τ̂_h of joints 1 and 2 (N·m).

        Returns
        -------
        (float, float)
            τ_r of joints 1 and 2 (N·m).
        """
        a, b = _two(self.s)
        return t1 * a, t2 * b

    def __repr__(self) -> str:
        return f"Scaled(s={self.s.tolist()})"


class Transparent:
    """Transparent mode (TR): ``τ_r = 0``."""

    name = "tr"

    def __call__(self, tau_hat):
        if _is_torch(tau_hat):
            import torch  # lazy: torch, tqdm (importing this module does not load it)

            return torch.zeros_like(tau_hat)
        return np.zeros_like(np.asarray(tau_hat, dtype=float))

    def pair(self, t1: float, t2: float) -> tuple[float, float]:
        """``τ_r = 0`` on one two-joint sample in plain floats (the real-time path).

        Parameters
        ----------
        t1, t2 : float
            The estimate τ̂_h of joints 1 and 2 (N·m), ignored.

        Returns
        -------
        (float, float)
            ``(0.0, 0.0)`` (N·m).
        """
        return 0.0, 0.0

    def __repr__(self) -> str:
        return "Transparent()"


STRATEGIES = {"dza": DeadZone, "da": Direct, "sca": Scaled, "tr": Transparent}


def strategy(name: str, **kw):
    """Build a modulation strategy by name (``dza``, ``da``, ``sca``, ``tr``).

    Parameters
    ----------
    name : str
        A key of :data:`STRATEGIES` (case-insensitive).
    **kw
        Passed to the strategy's class: ``t_dz`` for ``dza``, ``s`` for ``sca``, none
        for ``da`` and ``tr``.

    Returns
    -------
    DeadZone, Direct, Scaled or Transparent

    Raises
    ------
    ValueError
        If ``name`` is unknown (the message lists the valid names), or a parameter is
        out of range.
    """
    return lookup(STRATEGIES, name, "strategy")(**kw)
