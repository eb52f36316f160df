"""Low-level interaction-torque control at 1 kHz (paper Sec. II-A; facts §5).

    τ_e = τ_gc(q) + K_P e + K_I ∫ e dt,    e = τ_r − τ_i

with K_P = 0.3 and K_I = 1 (the paper, after Quesada et al. 2025), τ_gc the robot's own
gravity compensation and τ_i the measured interaction torque. Anti-windup: the integrator
is frozen while the output is saturated in the direction the error pushes (conditional
integration), and clamped to ``integral_limit``. Optionally τ_r is fed forward
(off by default, as in the paper). Scalar, allocation-free ``tick``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PIGains:
    kp: float = 0.3
    ki: float = 1.0
    feedforward: bool = False
    integral_limit: float = 50.0   # N·m·s, clamp on ∫e


class LowLevelController:
    """PI on the interaction-torque error plus gravity compensation, per joint.

    Parameters
    ----------
    gravity : callable (q1, q2) -> (g1, g2)
        The robot's gravity torque (N·m).
    torque_limit : (float, float)
        Actuator saturation per joint (N·m).
    gains : PIGains
    dt : float
        Tick period (s), 1e-3 for 1 kHz.
    """

    def __init__(self, gravity: Callable[[float, float], tuple[float, float]],
                 torque_limit=(40.0, 25.0), gains: PIGains = PIGains(), dt: float = 1e-3):
        if dt <= 0:
            raise ValueError(f"dt ({dt}) must be positive")
        self.gravity = gravity
        self.limit = (float(torque_limit[0]), float(torque_limit[1]))
        if min(self.limit) <= 0:
            raise ValueError(f"torque_limit {torque_limit} must be positive")
        self.gains = gains
        self.dt = float(dt)
        self.reset()

    def reset(self) -> None:
        self.i1 = 0.0
        self.i2 = 0.0
        self.saturated = (False, False)

    def _joint(self, j, tau_r, ti, g, integ):
        k = self.gains
        e = tau_r - ti
        u = g + k.kp * e + k.ki * integ + (tau_r if k.feedforward else 0.0)
        lim = self.limit[j]
        sat = u > lim or u < -lim
        # conditional integration: integrate unless saturated and the error pushes further
        if not sat or (u > lim and e < 0) or (u < -lim and e > 0):
            integ += e * self.dt
            il = k.integral_limit
            integ = il if integ > il else (-il if integ < -il else integ)
        u = lim if u > lim else (-lim if u < -lim else u)
        return u, integ, sat

    def tick(self, tau_r1: float, tau_r2: float, ti1: float, ti2: float, q1: float,
             q2: float) -> tuple[float, float]:
        """One 1 kHz tick: the motor torque command (N·m) per joint.

        Parameters
        ----------
        tau_r1, tau_r2 : float
            Desired interaction torque τ_r of joints 1 and 2 (N·m).
        ti1, ti2 : float
            Measured interaction torque τ_i of joints 1 and 2 (N·m).
        q1, q2 : float
            Joint angles (rad), for the gravity compensation.

        Returns
        -------
        (float, float)
            Motor torque command per joint (N·m), clamped to ``torque_limit``; the
            integrators and :attr:`saturated` are updated.
        """
        g1, g2 = self.gravity(q1, q2)
        u1, self.i1, s1 = self._joint(0, tau_r1, ti1, g1, self.i1)
        u2, self.i2, s2 = self._joint(1, tau_r2, ti2, g2, self.i2)
        self.saturated = (s1, s2)
        return u1, u2

    def flat_params(self) -> np.ndarray | None:
        """The controller as a parameter array for :func:`pi_tick` (layout: the exo's
        gravity parameters g1s, g1c, g2s, g2c, then kp, ki, feedforward, integral_limit,
        the two torque limits and dt), or None when its gravity compensation is not a
        plant's flat gravity model (a bound method marked ``flat_gravity``, as
        :meth:`emgdz.sim.plant.Plant.gravity_exo` is, whose owner gives the parameters
        through ``exo_gravity_params()``; otherwise only :meth:`tick` can run it)."""
        owner = getattr(self.gravity, "__self__", None)
        func = getattr(self.gravity, "__func__", None)
        if owner is None or not getattr(func, "flat_gravity", False):
            return None
        k = self.gains
        return np.array([*owner.exo_gravity_params(), k.kp, k.ki,
                         1.0 if k.feedforward else 0.0, k.integral_limit, self.limit[0],
                         self.limit[1], self.dt])

    def flat_state(self) -> np.ndarray:
        """The state (∫e of both joints, saturation flags) as an array for :func:`pi_tick`."""
        return np.array([self.i1, self.i2, float(self.saturated[0]), float(self.saturated[1])])

    def set_flat_state(self, s: np.ndarray) -> None:
        """Take back the state written by :func:`pi_tick`.

        Parameters
        ----------
        s : array of shape (4,)
            ∫e of joints 1 and 2 (N·m·s), then their saturation flags (0 or 1), as in
            :meth:`flat_state`.
        """
        self.i1, self.i2 = float(s[0]), float(s[1])
        self.saturated = (bool(s[2]), bool(s[3]))


# --- the flat twin of LowLevelController.tick (compiled by emgdz.sim.loop) ----------------
def pi_tick(g, s, tau_r1, tau_r2, ti1, ti2, q1, q2):
    """:meth:`LowLevelController.tick` on the parameters ``g`` of
    :meth:`~LowLevelController.flat_params` and the state ``s`` (4,) of
    :meth:`~LowLevelController.flat_state`, updated in place. Returns the motor torque
    (N·m) per joint. Plain Python here (this module does not import numba); the closed
    loop compiles it.

    Parameters
    ----------
    g : array of shape (11,)
        The controller's parameters (:meth:`LowLevelController.flat_params`).
    s : array of shape (4,)
        Its state (:meth:`LowLevelController.flat_state`), updated in place.
    tau_r1, tau_r2 : float
        Desired interaction torque τ_r of joints 1 and 2 (N·m).
    ti1, ti2 : float
        Measured interaction torque τ_i of joints 1 and 2 (N·m).
    q1, q2 : float
        Joint angles (rad), for the gravity compensation.

    Returns
    -------
    (float, float)
        Motor torque command per joint (N·m), clamped to the torque limits.
    """
    kp, ki, ff, il, dt = g[4], g[5], g[6], g[7], g[10]
    q12 = q1 + q2
    g2 = g[2] * math.sin(q12) + g[3] * math.cos(q12)
    g1 = g[0] * math.sin(q1) + g[1] * math.cos(q1) + g2
    u1 = u2 = 0.0
    for j in range(2):
        tau_r, ti, grav = (tau_r1, ti1, g1) if j == 0 else (tau_r2, ti2, g2)
        lim, integ = g[8 + j], s[j]
        e = tau_r - ti
        u = grav + kp * e + ki * integ + (tau_r if ff != 0.0 else 0.0)
        sat = u > lim or u < -lim
        # conditional integration: integrate unless saturated and the error pushes further
        if not sat or (u > lim and e < 0) or (u < -lim and e > 0):
            integ += e * dt
            integ = il if integ > il else (-il if integ < -il else integ)
        u = lim if u > lim else (-lim if u < -lim else u)
        s[j] = integ
        s[2 + j] = 1.0 if sat else 0.0
        if j == 0:
            u1 = u
        else:
            u2 = u
    return u1, u2
