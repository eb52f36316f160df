"""Coupled human + exoskeleton + load dynamics, integrated at 1 kHz.

The exo is joint-aligned and rigidly coupled to the arm (an orthosis at the wrist, facts §5
and the paper Sec. III-A-1), so both move with one q:

    (M_h + M_e + M_l)(q) q̈ + (C + g)_{h+e+l}(q, q̇) + f_e(q̇) = τ_h + τ_lim(q, q̇) + τ_m

with τ_h the human muscle torque, τ_lim the anatomical joint-limit torque, τ_m the motor
torque and f_e the exo's viscous + smooth-Coulomb friction. The interaction torque the exo
applies to the human is what the human side needs beyond its own torques:

    τ_i = (M_h + M_l) q̈ + (C + g)_{h+l} − τ_h − τ_lim

Integration: classical RK4 at dt = 1 ms, the torques held constant over the tick (zero-order
hold, as a 1 kHz controller applies them). Semi-implicit Euler was measured first: on the
unforced, frictionless arm released from q = (1.2, 0.5) rad its energy oscillated by 7.2 %
of E0 at dt = 1 ms (0.66 % at 0.1 ms): first order is not enough for the double pendulum's
fast elbow mode. RK4 costs four closed-form evaluations per tick (about 20 µs in pure
Python), keeps the energy error far below 0.5 % over 10 s (a test), and the loop still runs
well above 20x real time. τ_i is reported from the first stage, at the tick's own state.
The closed forms are those of :mod:`emgdz.sim.arm`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from emgdz._core.jit import njit
from emgdz.sim.arm import TwoLinkParams


@dataclass(frozen=True)
class JointLimits:
    """Anatomical joint limits as stiff one-sided spring-dampers."""

    q_min: tuple[float, float] = (-0.3, 0.0)
    q_max: tuple[float, float] = (2.6, 2.5)
    stiffness: float = 200.0   # N·m/rad, ASSUMED
    damping: float = 2.0       # N·m·s/rad, ASSUMED


class Plant:
    """Scalar, allocation-free dynamics of the coupled arm for the 1 kHz loop.

    Parameters
    ----------
    human, exo : TwoLinkParams
        Base parameters of the human arm and of the exo.
    load : TwoLinkParams
        Base parameters of a held load (added while ``load_on`` is set).
    viscous, coulomb : (float, float)
        Exo friction per joint (N·m·s/rad, N·m).
    coulomb_velocity : float
        Velocity scale of the tanh Coulomb model (rad/s).
    limits : JointLimits or None
    """

    def __init__(self, human: TwoLinkParams, exo: TwoLinkParams | None = None,
                 load: TwoLinkParams | None = None, *, viscous=(0.0, 0.0), coulomb=(0.0, 0.0),
                 coulomb_velocity: float = 0.01, limits: JointLimits | None = JointLimits()):
        self.human = human
        self.exo = exo or TwoLinkParams()
        self.load = load or TwoLinkParams()
        self.viscous = tuple(float(v) for v in viscous)
        self.coulomb = tuple(float(v) for v in coulomb)
        self.coulomb_velocity = float(coulomb_velocity)
        self.limits = limits
        self._exo = self.exo.as_tuple()
        self.set_load(False)

    def set_load(self, on: bool) -> None:
        """Attach (True) or detach (False) the load.

        Parameters
        ----------
        on : bool
            Whether the load's base parameters are added to the human side.
        """
        self.load_on = bool(on)
        side = self.human + self.load if on else self.human
        self._side = side.as_tuple()
        self._total = (side + self.exo).as_tuple()

    @staticmethod
    def _dyn(p, q1, q2, dq1, dq2):
        """(M11, M12, M22, n1, n2) for base parameters p: n = C q̇ + g."""
        a1, a2, a3, a4, g1s, g1c, g2s, g2c = p
        c2, s2 = math.cos(q2), math.sin(q2)
        m12 = a2 + a3 * c2 + a4 * s2
        m11 = a1 + 2.0 * (a3 * c2 + a4 * s2)
        h = -a3 * s2 + a4 * c2
        q12 = q1 + q2
        gg2 = g2s * math.sin(q12) + g2c * math.cos(q12)
        n1 = h * (2.0 * dq1 * dq2 + dq2 * dq2) + g1s * math.sin(q1) + g1c * math.cos(q1) + gg2
        n2 = -h * dq1 * dq1 + gg2
        return m11, m12, a2, n1, n2

    def limit_torque(self, q1, q2, dq1, dq2):
        """The anatomical joint-limit torque τ_lim: a one-sided spring-damper beyond each
        limit of :class:`JointLimits` (damping only while moving further out).

        Parameters
        ----------
        q1, q2 : float
            Joint angles (rad).
        dq1, dq2 : float
            Joint velocities (rad/s).

        Returns
        -------
        (float, float)
            τ_lim per joint (N·m); zero within the limits or without ``limits``.
        """
        lim = self.limits
        if lim is None:
            return 0.0, 0.0
        return (self._limit(q1, dq1, lim.q_min[0], lim.q_max[0], lim),
                self._limit(q2, dq2, lim.q_min[1], lim.q_max[1], lim))

    @staticmethod
    def _limit(q, dq, lo, hi, lim):
        if q < lo:
            return lim.stiffness * (lo - q) - (lim.damping * dq if dq < 0 else 0.0)
        if q > hi:
            return lim.stiffness * (hi - q) - (lim.damping * dq if dq > 0 else 0.0)
        return 0.0

    def _acc(self, q1, q2, dq1, dq2, th1, th2, tm1, tm2):
        """Accelerations only (the inner RK stages); :meth:`_dyn` inlined for speed."""
        a1, a2, a3, a4, g1s, g1c, g2s, g2c = self._total
        c2, s2 = math.cos(q2), math.sin(q2)
        m12 = a2 + a3 * c2 + a4 * s2
        m11 = a1 + 2.0 * (a3 * c2 + a4 * s2)
        h = a4 * c2 - a3 * s2
        q12 = q1 + q2
        gg2 = g2s * math.sin(q12) + g2c * math.cos(q12)
        lim = self.limits
        if lim is not None and not (lim.q_min[0] <= q1 <= lim.q_max[0]
                                    and lim.q_min[1] <= q2 <= lim.q_max[1]):
            tl1, tl2 = self.limit_torque(q1, q2, dq1, dq2)
        else:
            tl1 = tl2 = 0.0
        cv = self.coulomb_velocity
        r1 = (th1 + tl1 + tm1 - h * (2.0 * dq1 * dq2 + dq2 * dq2) - g1s * math.sin(q1)
              - g1c * math.cos(q1) - gg2 - self.viscous[0] * dq1
              - self.coulomb[0] * math.tanh(dq1 / cv))
        r2 = (th2 + tl2 + tm2 + h * dq1 * dq1 - gg2 - self.viscous[1] * dq2
              - self.coulomb[1] * math.tanh(dq2 / cv))
        det = m11 * a2 - m12 * m12
        return (a2 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det

    def accel(self, q1, q2, dq1, dq2, th1, th2, tm1, tm2):
        """Accelerations and interaction torque for one tick.

        Returns ``(ddq1, ddq2, ti1, ti2, tl1, tl2)``: joint accelerations (rad/s²), the
        interaction torque exo -> human (N·m) and the joint-limit torque (N·m).

        Parameters
        ----------
        q1, q2 : float
            Joint angles (rad).
        dq1, dq2 : float
            Joint velocities (rad/s).
        th1, th2 : float
            Human muscle torque τ_h per joint (N·m).
        tm1, tm2 : float
            Motor torque τ_m per joint (N·m).

        Returns
        -------
        (float, float, float, float, float, float)
            ``(ddq1, ddq2, ti1, ti2, tl1, tl2)`` as above.
        """
        ddq1, ddq2 = self._acc(q1, q2, dq1, dq2, th1, th2, tm1, tm2)
        tl1, tl2 = self.limit_torque(q1, q2, dq1, dq2)
        s11, s12, s22, sn1, sn2 = self._dyn(self._side, q1, q2, dq1, dq2)
        ti1 = s11 * ddq1 + s12 * ddq2 + sn1 - th1 - tl1
        ti2 = s12 * ddq1 + s22 * ddq2 + sn2 - th2 - tl2
        return ddq1, ddq2, ti1, ti2, tl1, tl2

    def step(self, q1, q2, dq1, dq2, th1, th2, tm1, tm2, dt):
        """One RK4 step with torques held; returns the new state and the first-stage
        ``(ddq1, ddq2, ti1, ti2, tl1, tl2)``.

        Parameters
        ----------
        q1, q2 : float
            Joint angles (rad).
        dq1, dq2 : float
            Joint velocities (rad/s).
        th1, th2 : float
            Human muscle torque τ_h per joint (N·m), held over the step.
        tm1, tm2 : float
            Motor torque τ_m per joint (N·m), held over the step.
        dt : float
            Step length (s).

        Returns
        -------
        nq1, nq2, nd1, nd2 : float
            Joint angles (rad) and velocities (rad/s) after the step.
        first : tuple of 6 floats
            :meth:`accel` at the step's start state.
        """
        acc = self._acc
        first = self.accel(q1, q2, dq1, dq2, th1, th2, tm1, tm2)
        k1a, k1b = first[0], first[1]
        h = 0.5 * dt
        v2a, v2b = dq1 + h * k1a, dq2 + h * k1b
        k2a, k2b = acc(q1 + h * dq1, q2 + h * dq2, v2a, v2b, th1, th2, tm1, tm2)
        v3a, v3b = dq1 + h * k2a, dq2 + h * k2b
        k3a, k3b = acc(q1 + h * v2a, q2 + h * v2b, v3a, v3b, th1, th2, tm1, tm2)
        v4a, v4b = dq1 + dt * k3a, dq2 + dt * k3b
        k4a, k4b = acc(q1 + dt * v3a, q2 + dt * v3b, v4a, v4b, th1, th2, tm1, tm2)
        s = dt / 6.0
        nq1 = q1 + s * (dq1 + 2 * v2a + 2 * v3a + v4a)
        nq2 = q2 + s * (dq2 + 2 * v2b + 2 * v3b + v4b)
        nd1 = dq1 + s * (k1a + 2 * k2a + 2 * k3a + k4a)
        nd2 = dq2 + s * (k1b + 2 * k2b + 2 * k3b + k4b)
        return nq1, nq2, nd1, nd2, first

    def flat_params(self, load_on: bool) -> np.ndarray:
        """The plant as one parameter array for the flat step functions below, with the
        load attached (``load_on``) or not; layout :data:`P_TOTAL` .. :data:`P_DAMP`.

        Parameters
        ----------
        load_on : bool
            Whether the load's base parameters are included.

        Returns
        -------
        ndarray of shape (P_SIZE,)
        """
        side = self.human + self.load if load_on else self.human
        lim = self.limits
        p = np.zeros(P_SIZE)
        p[P_TOTAL:P_TOTAL + 8] = (side + self.exo).as_tuple()
        p[P_SIDE:P_SIDE + 8] = side.as_tuple()
        p[P_VISC:P_VISC + 2] = self.viscous
        p[P_COUL:P_COUL + 2] = self.coulomb
        p[P_CV] = self.coulomb_velocity
        if lim is not None:
            p[P_HASLIM] = 1.0
            p[P_QMIN:P_QMIN + 2] = lim.q_min
            p[P_QMAX:P_QMAX + 2] = lim.q_max
            p[P_STIFF], p[P_DAMP] = lim.stiffness, lim.damping
        return p

    def gravity_exo(self, q1, q2):
        """Gravity torque of the exo alone (what its gravity compensation cancels).

        Parameters
        ----------
        q1, q2 : float
            Joint angles (rad).

        Returns
        -------
        (float, float)
            Gravity torque per joint (N·m).
        """
        g1s, g1c, g2s, g2c = self._exo[4:]
        q12 = q1 + q2
        g2 = g2s * math.sin(q12) + g2c * math.cos(q12)
        return g1s * math.sin(q1) + g1c * math.cos(q1) + g2, g2

    #: Marks :meth:`gravity_exo` as the gravity model whose parameters
    #: :meth:`exo_gravity_params` gives flat (what the compiled PI tick reads; an override
    #: in a subclass is a new function without the mark, so it runs through ``tick``).
    gravity_exo.flat_gravity = True  # type: ignore[attr-defined]

    def exo_gravity_params(self) -> tuple[float, float, float, float]:
        """The exo's gravity parameters (g1s, g1c, g2s, g2c) of :meth:`gravity_exo`."""
        g1s, g1c, g2s, g2c = self.exo.as_tuple()[4:]
        return g1s, g1c, g2s, g2c

    def simulate_passive(self, q0, dq0, duration: float, dt: float = 1e-3) -> tuple[np.ndarray,
                                                                                    np.ndarray]:
        """Integrate with zero human and motor torque; returns q, dq of shape (n, 2).

        Parameters
        ----------
        q0 : (float, float)
            Initial joint angles (rad).
        dq0 : (float, float)
            Initial joint velocities (rad/s).
        duration : float
            Simulated time (s).
        dt : float
            Step length (s).

        Returns
        -------
        q, dq : ndarray of shape (n, 2)
            Joint angles (rad) and velocities (rad/s) at ``n = round(duration / dt) + 1``
            instants from t = 0.
        """
        n = int(round(duration / dt)) + 1
        q = np.empty((n, 2))
        dq = np.empty((n, 2))
        q1, q2 = map(float, q0)
        d1, d2 = map(float, dq0)
        for k in range(n):
            q[k] = q1, q2
            dq[k] = d1, d2
            q1, q2, d1, d2, _ = self.step(q1, q2, d1, d2, 0.0, 0.0, 0.0, 0.0, dt)
        return q, dq


# --- flat twins of Plant's methods, on a parameter array (compiled when numba is on) ----
# Layout of Plant.flat_params: the base parameters (a1..a4, g1s, g1c, g2s, g2c) of the
# whole plant and of the human side, exo friction, Coulomb velocity, joint limits.
P_TOTAL, P_SIDE, P_VISC, P_COUL, P_CV, P_HASLIM = 0, 8, 16, 18, 20, 21
P_QMIN, P_QMAX, P_STIFF, P_DAMP, P_SIZE = 22, 24, 26, 27, 28


@njit
def dyn_flat(p, o, q1, q2, dq1, dq2):
    """:meth:`Plant._dyn` on the 8 base parameters ``p[o:o + 8]``.

    Parameters
    ----------
    p : ndarray
        Holds the base parameters (a1..a4, g1s, g1c, g2s, g2c) from index ``o``.
    o : int
        Offset of the base parameters in ``p`` (e.g. :data:`P_SIDE`).
    q1, q2 : float
        Joint angles (rad).
    dq1, dq2 : float
        Joint velocities (rad/s).

    Returns
    -------
    (float, float, float, float, float)
        ``(M11, M12, M22, n1, n2)``: the mass matrix (kg·m²) and ``n = C q̇ + g`` (N·m).
    """
    a1, a2, a3, a4 = p[o], p[o + 1], p[o + 2], p[o + 3]
    g1s, g1c, g2s, g2c = p[o + 4], p[o + 5], p[o + 6], p[o + 7]
    c2, s2 = math.cos(q2), math.sin(q2)
    m12 = a2 + a3 * c2 + a4 * s2
    m11 = a1 + 2.0 * (a3 * c2 + a4 * s2)
    h = -a3 * s2 + a4 * c2
    q12 = q1 + q2
    gg2 = g2s * math.sin(q12) + g2c * math.cos(q12)
    n1 = h * (2.0 * dq1 * dq2 + dq2 * dq2) + g1s * math.sin(q1) + g1c * math.cos(q1) + gg2
    n2 = -h * dq1 * dq1 + gg2
    return m11, m12, a2, n1, n2


@njit
def _limit_flat(q, dq, lo, hi, stiff, damp):
    if q < lo:
        return stiff * (lo - q) - (damp * dq if dq < 0 else 0.0)
    if q > hi:
        return stiff * (hi - q) - (damp * dq if dq > 0 else 0.0)
    return 0.0


@njit
def limit_flat(p, q1, q2, dq1, dq2):
    """:meth:`Plant.limit_torque`.

    Parameters
    ----------
    p : ndarray of shape (P_SIZE,)
        The plant's parameters (:meth:`Plant.flat_params`).
    q1, q2 : float
        Joint angles (rad).
    dq1, dq2 : float
        Joint velocities (rad/s).

    Returns
    -------
    (float, float)
        τ_lim per joint (N·m).
    """
    if p[P_HASLIM] == 0.0:
        return 0.0, 0.0
    return (_limit_flat(q1, dq1, p[P_QMIN], p[P_QMAX], p[P_STIFF], p[P_DAMP]),
            _limit_flat(q2, dq2, p[P_QMIN + 1], p[P_QMAX + 1], p[P_STIFF], p[P_DAMP]))


@njit
def acc_flat(p, q1, q2, dq1, dq2, th1, th2, tm1, tm2):
    """:meth:`Plant._acc`: the accelerations of the coupled plant.

    Parameters
    ----------
    p : ndarray of shape (P_SIZE,)
        The plant's parameters (:meth:`Plant.flat_params`).
    q1, q2 : float
        Joint angles (rad).
    dq1, dq2 : float
        Joint velocities (rad/s).
    th1, th2 : float
        Human muscle torque per joint (N·m).
    tm1, tm2 : float
        Motor torque per joint (N·m).

    Returns
    -------
    (float, float)
        Joint accelerations (rad/s²).
    """
    a1, a2, a3, a4 = p[0], p[1], p[2], p[3]
    g1s, g1c, g2s, g2c = p[4], p[5], p[6], p[7]
    c2, s2 = math.cos(q2), math.sin(q2)
    m12 = a2 + a3 * c2 + a4 * s2
    m11 = a1 + 2.0 * (a3 * c2 + a4 * s2)
    h = a4 * c2 - a3 * s2
    q12 = q1 + q2
    gg2 = g2s * math.sin(q12) + g2c * math.cos(q12)
    if p[P_HASLIM] != 0.0 and not (p[P_QMIN] <= q1 <= p[P_QMAX]
                                   and p[P_QMIN + 1] <= q2 <= p[P_QMAX + 1]):
        tl1, tl2 = limit_flat(p, q1, q2, dq1, dq2)
    else:
        tl1 = tl2 = 0.0
    cv = p[P_CV]
    r1 = (th1 + tl1 + tm1 - h * (2.0 * dq1 * dq2 + dq2 * dq2) - g1s * math.sin(q1)
          - g1c * math.cos(q1) - gg2 - p[P_VISC] * dq1
          - p[P_COUL] * math.tanh(dq1 / cv))
    r2 = (th2 + tl2 + tm2 + h * dq1 * dq1 - gg2 - p[P_VISC + 1] * dq2
          - p[P_COUL + 1] * math.tanh(dq2 / cv))
    det = m11 * a2 - m12 * m12
    return (a2 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det


@njit
def step_flat(p, q1, q2, dq1, dq2, th1, th2, tm1, tm2, dt):
    """:meth:`Plant.step`: one RK4 step with torques held. Returns ``(nq1, nq2, nd1, nd2,
    ddq1, ddq2, ti1, ti2)``, the new state and the first stage's accelerations and
    interaction torque.

    Parameters
    ----------
    p : ndarray of shape (P_SIZE,)
        The plant's parameters (:meth:`Plant.flat_params`).
    q1, q2 : float
        Joint angles (rad).
    dq1, dq2 : float
        Joint velocities (rad/s).
    th1, th2 : float
        Human muscle torque per joint (N·m), held over the step.
    tm1, tm2 : float
        Motor torque per joint (N·m), held over the step.
    dt : float
        Step length (s).

    Returns
    -------
    tuple of 8 floats
        New angles (rad) and velocities (rad/s), then the first stage's accelerations
        (rad/s²) and interaction torque exo -> human (N·m).
    """
    k1a, k1b = acc_flat(p, q1, q2, dq1, dq2, th1, th2, tm1, tm2)
    tl1, tl2 = limit_flat(p, q1, q2, dq1, dq2)
    s11, s12, s22, sn1, sn2 = dyn_flat(p, P_SIDE, q1, q2, dq1, dq2)
    ti1 = s11 * k1a + s12 * k1b + sn1 - th1 - tl1
    ti2 = s12 * k1a + s22 * k1b + sn2 - th2 - tl2
    h = 0.5 * dt
    v2a, v2b = dq1 + h * k1a, dq2 + h * k1b
    k2a, k2b = acc_flat(p, q1 + h * dq1, q2 + h * dq2, v2a, v2b, th1, th2, tm1, tm2)
    v3a, v3b = dq1 + h * k2a, dq2 + h * k2b
    k3a, k3b = acc_flat(p, q1 + h * v2a, q2 + h * v2b, v3a, v3b, th1, th2, tm1, tm2)
    v4a, v4b = dq1 + dt * k3a, dq2 + dt * k3b
    k4a, k4b = acc_flat(p, q1 + dt * v3a, q2 + dt * v3b, v4a, v4b, th1, th2, tm1, tm2)
    s = dt / 6.0
    nq1 = q1 + s * (dq1 + 2 * v2a + 2 * v3a + v4a)
    nq2 = q2 + s * (dq2 + 2 * v2b + 2 * v3b + v4b)
    nd1 = dq1 + s * (k1a + 2 * k2a + 2 * k3a + k4a)
    nd2 = dq2 + s * (k1b + 2 * k2b + 2 * k3b + k4b)
    return nq1, nq2, nd1, nd2, k1a, k1b, ti1, ti2


@njit
def gravity_flat(g, o, q1, q2):
    """:meth:`Plant.gravity_exo` on the exo's gravity parameters ``g[o:o + 4]`` (g1s, g1c,
    g2s, g2c).

    Parameters
    ----------
    g : ndarray
        Holds the gravity parameters (N·m) from index ``o``.
    o : int
        Their offset in ``g``.
    q1, q2 : float
        Joint angles (rad).

    Returns
    -------
    (float, float)
        Gravity torque per joint (N·m).
    """
    g1s, g1c, g2s, g2c = g[o], g[o + 1], g[o + 2], g[o + 3]
    q12 = q1 + q2
    g2 = g2s * math.sin(q12) + g2c * math.cos(q12)
    return g1s * math.sin(q1) + g1c * math.cos(q1) + g2, g2
