"""Low-level interaction-torque control at 1 kHz (paper Sec. II-A; facts §5).

    τ_e = τ_gc(q) + K_P e + K_I ∫ e dt,    e = τ_r − τ_i

with K_P = 0.3 and K_I = 1 (the paper, after Quesada et al. 2025), τ_gc the robot's own
gravity compensation and τ_i the measured interaction torque. Anti-windup: the integrator
is frozen while the output is saturated in the direction the error pushes (conditional
integration), and clamped to ``integral_limit``. Optionally τ_r is fed forward
(off by default, as in the paper). Scalar, allocation-free ``tick``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass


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
        """One 1 kHz tick: the motor torque command (N·m) per joint."""
        g1, g2 = self.gravity(q1, q2)
        u1, self.i1, s1 = self._joint(0, tau_r1, ti1, g1, self.i1)
        u2, self.i2, s2 = self._joint(1, tau_r2, ti2, g2, self.i2)
        self.saturated = (s1, s2)
        return u1, u2
