"""The closed loop at 1 kHz: human motor control, robot controller, coupled plant.

One tick, in order: the human computes its neural command (applied ``emd`` later) and its
intrinsic impedance torque; the robot computes its motor torque from the previous tick's
sensor reading; the load attaches/detaches per the task; the plant takes one RK4 step;
the interaction-torque sensor (noise + first-order filter) updates; the human adapts its
expectation of the robot and its co-contraction. The loop runs on Python floats and
preallocated lists (no numpy temporaries per tick).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from emgdz.sim.arm import TwoLinkParams
from emgdz.sim.human import HumanParams
from emgdz.sim.plant import Plant
from emgdz.sim.tasks import TaskReference

#: Features of the human's internal model of the robot, per joint j:
#: (1, q̇_ref,j, q̈_ref,j, sin q1, cos q1, sin(q1+q2), cos(q1+q2)) of the reference.
N_ADAPT = 7


class Robot(Protocol):
    """A robot-side controller called once per tick."""

    def bind(self, state: LoopState) -> None: ...

    def tick(self, k: int, q1: float, q2: float, dq1: float, dq2: float, ti1: float,
             ti2: float) -> tuple[float, float, float, float]:
        """Return (τ_m1, τ_m2, τ_r1, τ_r2): motor torque and the desired interaction torque."""
        ...


@dataclass
class LoopState:
    """Histories readable by the robot while the loop runs (Python lists, length n)."""

    n: int
    dt: float
    q1: list
    q2: list
    tau_cmd1: list
    tau_cmd2: list
    c: list


@dataclass
class LoopResult:
    """Histories of one closed-loop trial at ``fs`` (arrays of shape (n, 2) or (n,))."""

    fs: float
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    tau_h: np.ndarray        # muscle torque applied to the arm (N·m)
    tau_cmd: np.ndarray      # neural command issued at t (applied at t + emd)
    tau_imp: np.ndarray      # intrinsic impedance torque (part of tau_h)
    c: np.ndarray            # co-contraction level
    tau_m: np.ndarray        # motor torque
    tau_r: np.ndarray        # desired interaction torque (robot side)
    tau_i: np.ndarray        # true interaction torque exo -> human
    tau_i_meas: np.ndarray   # sensor reading
    load: np.ndarray         # kg held
    ref: TaskReference
    saturated: np.ndarray    # bool (n,), human command hit muscle capacity
    adapt_w: np.ndarray = field(default_factory=lambda: np.zeros((2, N_ADAPT)))
    emg_raw: np.ndarray | None = None      # raw EMG generated online (assist mode)
    activations: np.ndarray | None = None  # per 10-ms bin, when generated online
    infeasible: np.ndarray | None = None

    @property
    def n(self) -> int:
        return self.q.shape[0]


@dataclass(frozen=True)
class SensorParams:
    noise: float = 0.05      # N·m std (ASSUMED)
    cutoff: float = 50.0     # Hz (ASSUMED)


def _capacity_table(muscles, n_grid=121):
    """Per-joint (min, max) muscle torque on uniform grids over q1 (shoulder) and q2 (elbow).
    Shoulder moment arms depend only on q1 and elbow ones only on q2, so each joint's
    capacity is a function of its own angle."""
    g = np.linspace(-0.5, 3.0, n_grid)
    lo, hi = muscles.capacity(np.column_stack([g, g]))
    return (float(g[0]), float(g[1] - g[0]), lo[:, 0].tolist(), hi[:, 0].tolist(),
            lo[:, 1].tolist(), hi[:, 1].tolist())


def _interp(table, x0, dx, x):
    i = (x - x0) / dx
    n = len(table) - 1
    if i <= 0:
        return table[0]
    if i >= n:
        return table[n]
    j = int(i)
    f = i - j
    return table[j] + f * (table[j + 1] - table[j])


def run_closed_loop(plant: Plant, internal: TwoLinkParams, internal_load: TwoLinkParams,
                    robot: Robot, ref: TaskReference, muscles, *,
                    human: HumanParams = HumanParams(), sensor: SensorParams = SensorParams(),
                    rng: np.random.Generator, adapt_w: np.ndarray | None = None,
                    motor_noise: bool = True) -> LoopResult:
    """Simulate one trial.

    Parameters
    ----------
    plant : Plant
        Coupled dynamics (human + exo + load).
    internal, internal_load : TwoLinkParams
        The human's internal model of its arm and of the held load.
    robot : Robot
        Robot-side controller.
    ref : TaskReference
        Task reference at the loop rate.
    muscles : MuscleModel
        For the posture-dependent torque capacity.
    rng : numpy Generator
        Motor and sensor noise.
    adapt_w : array of shape (2, N_ADAPT), optional
        The human's learnt expectation of the robot, carried over from earlier trials.
    """
    dt = 1.0 / ref.fs
    n = ref.n
    n_emd = int(round(human.emd / dt))
    n_fb = int(round(human.fb_delay / dt))
    qr1, qr2 = ref.q[:, 0].tolist(), ref.q[:, 1].tolist()
    vr1, vr2 = ref.dq[:, 0].tolist(), ref.dq[:, 1].tolist()
    ar1, ar2 = ref.ddq[:, 0].tolist(), ref.ddq[:, 1].tolist()
    load = ref.load.tolist()
    xi = rng.standard_normal((n, 4))
    xm1, xm2 = xi[:, 0].tolist(), xi[:, 1].tolist()
    xs1, xs2 = (sensor.noise * xi[:, 2]).tolist(), (sensor.noise * xi[:, 3]).tolist()
    if not motor_noise:
        xm1 = xm2 = [0.0] * n
    x0, dx, lo1, hi1, lo2, hi2 = _capacity_table(muscles)
    # effective inertias (human + exo) at a mid posture, for the gains K = I w^2
    M = (plant.human + plant.exo).mass_matrix(np.array([[0.8, 1.0]]))[0]
    inertia = (M[0, 0] - M[0, 1] ** 2 / M[1, 1], M[1, 1])
    kfb = [i * human.fb_omega ** 2 for i in inertia]
    bfb = [2 * 0.7 * i * human.fb_omega for i in inertia]
    k0, k1, zeta2 = human.imp_k0, human.imp_k1, 2.0 * human.imp_zeta
    w0 = np.zeros((2, N_ADAPT)) if adapt_w is None else np.asarray(adapt_w, dtype=float)
    if w0.shape != (2, N_ADAPT):
        raise ValueError(f"adapt_w must have shape (2, {N_ADAPT}), got {w0.shape}")
    w = [list(r) for r in w0]
    q12r = ref.q[:, 0] + ref.q[:, 1]
    ps1, pc1 = np.sin(ref.q[:, 0]).tolist(), np.cos(ref.q[:, 0]).tolist()
    ps12, pc12 = np.sin(q12r).tolist(), np.cos(q12r).tolist()
    mu = dt / human.adapt_tau
    a_noise = math.exp(-dt / human.noise_tau)
    b_noise = math.sqrt(1 - a_noise ** 2)
    a_sens = math.exp(-2 * math.pi * sensor.cutoff * dt)
    th_int = internal.as_tuple()
    th_int_load = (internal + internal_load).as_tuple()
    dyn = Plant._dyn
    # histories
    h = {k: [0.0] * n for k in ("q1", "q2", "dq1", "dq2", "ddq1", "ddq2", "th1", "th2",
                                "cmd1", "cmd2", "imp1", "imp2", "c", "tm1", "tm2", "tr1",
                                "tr2", "ti1", "ti2", "tim1", "tim2")}
    sat = [False] * n
    Hq1, Hq2, Hd1, Hd2, Ha1, Ha2 = (h[k] for k in ("q1", "q2", "dq1", "dq2", "ddq1", "ddq2"))
    Hth1, Hth2, Hc1, Hc2, Hi1, Hi2 = (h[k] for k in ("th1", "th2", "cmd1", "cmd2", "imp1",
                                                     "imp2"))
    Htm1, Htm2, Htr1, Htr2, Hti1, Hti2 = (h[k] for k in ("tm1", "tm2", "tr1", "tr2", "ti1",
                                                         "ti2"))
    Hm1, Hm2, Hc = h["tim1"], h["tim2"], h["c"]
    w0, w1 = w
    c_base, c_err, c_int, c_max = human.c_base, human.c_err_gain, human.c_int_gain, human.c_max
    c_rise, c_decay = human.c_rise, human.c_decay
    n_const, n_gain = human.noise_const, human.noise_gain
    step = plant.step
    tick = robot.tick
    state = LoopState(n, dt, Hq1, Hq2, Hc1, Hc2, Hc)
    robot.bind(state)
    q1, q2, d1, d2 = qr1[0], qr2[0], 0.0, 0.0
    # before t = 0 the subject holds the start posture: its command is the static torque
    m11, m12, m22, g01, g02 = dyn(th_int_load if load[0] > 0 else th_int, q1, q2, 0.0, 0.0)
    post0 = (ps1[0], pc1[0], ps12[0], pc12[0])
    hold1 = g01 - w[0][0] - sum(a * b for a, b in zip(w[0][3:], post0, strict=True))
    hold2 = g02 - w[1][0] - sum(a * b for a, b in zip(w[1][3:], post0, strict=True))
    c = human.c_base
    nz1 = nz2 = 0.0
    tim1 = tim2 = 0.0
    load_on = load[0] > 0
    plant.set_load(load_on)
    for k in range(n):
        # --- human: neural command (applied n_emd later) ---------------------------------
        kk = k + n_emd if k + n_emd < n else n - 1
        m11, m12, m22, n1, n2 = dyn(th_int_load if load[kk] > 0 else th_int, qr1[kk],
                                    qr2[kk], vr1[kk], vr2[kk])
        va, vb, aa, ab = vr1[kk], vr2[kk], ar1[kk], ar2[kk]
        sa, ca, sb, cb = ps1[kk], pc1[kk], ps12[kk], pc12[kk]
        u1 = m11 * aa + m12 * ab + n1 - (w0[0] + w0[1] * va + w0[2] * aa + w0[3] * sa
                                         + w0[4] * ca + w0[5] * sb + w0[6] * cb)
        u2 = m12 * aa + m22 * ab + n2 - (w1[0] + w1[1] * vb + w1[2] * ab + w1[3] * sa
                                         + w1[4] * ca + w1[5] * sb + w1[6] * cb)
        kd = k - n_fb
        if kd >= 0:
            e1, e2 = qr1[kd] - Hq1[kd], qr2[kd] - Hq2[kd]
            u1 += kfb[0] * e1 + bfb[0] * (vr1[kd] - Hd1[kd])
            u2 += kfb[1] * e2 + bfb[1] * (vr2[kd] - Hd2[kd])
        else:
            e1 = e2 = 0.0
        nz1 = a_noise * nz1 + b_noise * xm1[k]
        nz2 = a_noise * nz2 + b_noise * xm2[k]
        u1 += (n_const + n_gain * (u1 if u1 > 0 else -u1)) * nz1
        u2 += (n_const + n_gain * (u2 if u2 > 0 else -u2)) * nz2
        s = False
        if k % 10 == 0:  # muscle capacity at the current posture, refreshed every 10 ms
            cap = (_interp(lo1, x0, dx, q1), _interp(hi1, x0, dx, q1),
                   _interp(lo2, x0, dx, q2), _interp(hi2, x0, dx, q2))
        if u1 > cap[1] or u1 < cap[0]:
            u1, s = (cap[1] if u1 > cap[1] else cap[0]), True
        if u2 > cap[3] or u2 < cap[2]:
            u2, s = (cap[3] if u2 > cap[3] else cap[2]), True
        sat[k] = s
        Hc1[k] = u1
        Hc2[k] = u2
        Hc[k] = c
        # --- human: torque applied now ---------------------------------------------------
        if k >= n_emd:
            a1, a2 = Hc1[k - n_emd], Hc2[k - n_emd]
        else:
            a1, a2 = hold1, hold2
        cr = c / c_max
        ks1, ks2 = k0[0] + k1[0] * cr, k0[1] + k1[1] * cr
        im1 = ks1 * (qr1[k] - q1) + zeta2 * math.sqrt(ks1 * inertia[0]) * (vr1[k] - d1)
        im2 = ks2 * (qr2[k] - q2) + zeta2 * math.sqrt(ks2 * inertia[1]) * (vr2[k] - d2)
        th1, th2 = a1 + im1, a2 + im2
        # --- robot ---------------------------------------------------------------------
        tm1, tm2, tr1, tr2 = tick(k, q1, q2, d1, d2, tim1, tim2)
        # --- load and plant --------------------------------------------------------------
        if (load[k] > 0) != load_on:
            load_on = load[k] > 0
            plant.set_load(load_on)
        nq1, nq2, nd1, nd2, first = step(q1, q2, d1, d2, th1, th2, tm1, tm2, dt)
        Hq1[k], Hq2[k], Hd1[k], Hd2[k] = q1, q2, d1, d2
        Ha1[k], Ha2[k], ti1, ti2 = first[0], first[1], first[2], first[3]
        Hth1[k], Hth2[k], Hi1[k], Hi2[k] = th1, th2, im1, im2
        Htm1[k], Htm2[k], Htr1[k], Htr2[k], Hti1[k], Hti2[k] = tm1, tm2, tr1, tr2, ti1, ti2
        # --- sensor ----------------------------------------------------------------------
        tim1 = a_sens * tim1 + (1 - a_sens) * (ti1 + xs1[k])
        tim2 = a_sens * tim2 + (1 - a_sens) * (ti2 + xs2[k])
        Hm1[k] = tim1
        Hm2[k] = tim2
        # --- human: adaptation and co-contraction (on delayed sensation) ----------------
        unexpected = 0.0
        if kd >= 0:
            sa, ca, sb, cb = ps1[kd], pc1[kd], ps12[kd], pc12[kd]
            post = w0[3] * sa + w0[4] * ca + w0[5] * sb + w0[6] * cb
            f1, f2 = vr1[kd], ar1[kd]
            err = Hti1[kd] - (w0[0] + w0[1] * f1 + w0[2] * f2 + post)
            g = mu * err / (3.0 + f1 * f1 + f2 * f2)   # normalised LMS (sin² + cos² = 1)
            w0[0] += g
            w0[1] += g * f1
            w0[2] += g * f2
            w0[3] += g * sa
            w0[4] += g * ca
            w0[5] += g * sb
            w0[6] += g * cb
            unexpected = err if err > 0 else -err
            post = w1[3] * sa + w1[4] * ca + w1[5] * sb + w1[6] * cb
            f1, f2 = vr2[kd], ar2[kd]
            err = Hti2[kd] - (w1[0] + w1[1] * f1 + w1[2] * f2 + post)
            g = mu * err / (3.0 + f1 * f1 + f2 * f2)
            w1[0] += g
            w1[1] += g * f1
            w1[2] += g * f2
            w1[3] += g * sa
            w1[4] += g * ca
            w1[5] += g * sb
            w1[6] += g * cb
            unexpected += err if err > 0 else -err
        target = c_base + c_err * math.sqrt(e1 * e1 + e2 * e2) + c_int * unexpected
        target = c_max if target > c_max else target
        c += (dt / (c_rise if target > c else c_decay)) * (target - c)
        q1, q2, d1, d2 = nq1, nq2, nd1, nd2

    def arr(a, b):
        return np.column_stack([np.asarray(h[a]), np.asarray(h[b])])

    return LoopResult(
        fs=ref.fs, q=arr("q1", "q2"), dq=arr("dq1", "dq2"), ddq=arr("ddq1", "ddq2"),
        tau_h=arr("th1", "th2"), tau_cmd=arr("cmd1", "cmd2"), tau_imp=arr("imp1", "imp2"),
        c=np.asarray(h["c"]), tau_m=arr("tm1", "tm2"), tau_r=arr("tr1", "tr2"),
        tau_i=arr("ti1", "ti2"), tau_i_meas=arr("tim1", "tim2"), load=np.asarray(load),
        ref=ref, saturated=np.asarray(sat), adapt_w=np.asarray(w),
    )


class ViscousMode:
    """Training mode of the paper: τ_m = τ_gc(q) − B q̇ (resists motion; Quesada 2024)."""

    def __init__(self, plant: Plant, damping=(1.5, 0.8)):
        self.plant = plant
        self.b = (float(damping[0]), float(damping[1]))

    def bind(self, state: LoopState) -> None:
        pass

    def tick(self, k, q1, q2, dq1, dq2, ti1, ti2):
        g1, g2 = self.plant.gravity_exo(q1, q2)
        return g1 - self.b[0] * dq1, g2 - self.b[1] * dq2, 0.0, 0.0


class InteractionControl:
    """τ_m from the low-level PI + gravity compensation tracking τ_r.

    ``source`` gives τ_r per tick: ``None`` for transparent mode (τ_r = 0), or an object
    with ``bind(state)`` and ``reference(k, q1, q2) -> (τ_r1, τ_r2)``.
    """

    def __init__(self, controller, source=None, limiter=None):
        self.controller = controller
        self.source = source
        self.limiter = limiter

    def bind(self, state: LoopState) -> None:
        self.controller.reset()
        if self.limiter is not None:
            self.limiter.reset()
        if self.source is not None:
            self.source.bind(state)

    def tick(self, k, q1, q2, dq1, dq2, ti1, ti2):
        tr1, tr2 = (0.0, 0.0) if self.source is None else self.source.reference(k, q1, q2)
        tm1, tm2 = self.controller.tick(tr1, tr2, ti1, ti2, q1, q2)
        if self.limiter is not None:
            tm1, tm2 = self.limiter(tm1, tm2)
        return tm1, tm2, tr1, tr2
