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
    adapt_w: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))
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
    adapt_w : array of shape (2, 3), optional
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
    w = [list(r) for r in (np.zeros((2, 3)) if adapt_w is None else np.asarray(adapt_w))]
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
    state = LoopState(n, dt, h["q1"], h["q2"], h["cmd1"], h["cmd2"], h["c"])
    robot.bind(state)
    q1, q2, d1, d2 = qr1[0], qr2[0], 0.0, 0.0
    # before t = 0 the subject holds the start posture: its command is the static torque
    m11, m12, m22, g01, g02 = dyn(th_int_load if load[0] > 0 else th_int, q1, q2, 0.0, 0.0)
    hold1, hold2 = g01 - w[0][0], g02 - w[1][0]
    c = human.c_base
    nz1 = nz2 = 0.0
    tim1 = tim2 = 0.0
    load_on = load[0] > 0
    plant.set_load(load_on)
    for k in range(n):
        # --- human: neural command (applied n_emd later) ---------------------------------
        kk = k + n_emd if k + n_emd < n else n - 1
        p = th_int_load if load[kk] > 0 else th_int
        m11, m12, m22, n1, n2 = dyn(p, qr1[kk], qr2[kk], vr1[kk], vr2[kk])
        ff1 = m11 * ar1[kk] + m12 * ar2[kk] + n1 - (w[0][0] + w[0][1] * vr1[kk]
                                                    + w[0][2] * ar1[kk])
        ff2 = m12 * ar1[kk] + m22 * ar2[kk] + n2 - (w[1][0] + w[1][1] * vr2[kk]
                                                    + w[1][2] * ar2[kk])
        kd = k - n_fb
        if kd >= 0:
            e1, e2 = qr1[kd] - h["q1"][kd], qr2[kd] - h["q2"][kd]
            ed1, ed2 = vr1[kd] - h["dq1"][kd], vr2[kd] - h["dq2"][kd]
        else:
            e1 = e2 = ed1 = ed2 = 0.0
        u1 = ff1 + kfb[0] * e1 + bfb[0] * ed1
        u2 = ff2 + kfb[1] * e2 + bfb[1] * ed2
        nz1 = a_noise * nz1 + b_noise * xm1[k]
        nz2 = a_noise * nz2 + b_noise * xm2[k]
        u1 += (human.noise_const + human.noise_gain * abs(u1)) * nz1
        u2 += (human.noise_const + human.noise_gain * abs(u2)) * nz2
        lo, hi = _interp(lo1, x0, dx, q1), _interp(hi1, x0, dx, q1)
        s = False
        if u1 > hi or u1 < lo:
            u1, s = (hi if u1 > hi else lo), True
        lo, hi = _interp(lo2, x0, dx, q2), _interp(hi2, x0, dx, q2)
        if u2 > hi or u2 < lo:
            u2, s = (hi if u2 > hi else lo), True
        sat[k] = s
        h["cmd1"][k] = u1
        h["cmd2"][k] = u2
        h["c"][k] = c
        # --- human: torque applied now ---------------------------------------------------
        if k >= n_emd:
            a1, a2 = h["cmd1"][k - n_emd], h["cmd2"][k - n_emd]
        else:
            a1, a2 = hold1, hold2
        cr = c / human.c_max
        ks1, ks2 = k0[0] + k1[0] * cr, k0[1] + k1[1] * cr
        im1 = ks1 * (qr1[k] - q1) + zeta2 * math.sqrt(ks1 * inertia[0]) * (vr1[k] - d1)
        im2 = ks2 * (qr2[k] - q2) + zeta2 * math.sqrt(ks2 * inertia[1]) * (vr2[k] - d2)
        th1, th2 = a1 + im1, a2 + im2
        # --- robot ---------------------------------------------------------------------
        tm1, tm2, tr1, tr2 = robot.tick(k, q1, q2, d1, d2, tim1, tim2)
        # --- load and plant --------------------------------------------------------------
        if (load[k] > 0) != load_on:
            load_on = load[k] > 0
            plant.set_load(load_on)
        nq1, nq2, nd1, nd2, first = plant.step(q1, q2, d1, d2, th1, th2, tm1, tm2, dt)
        dd1, dd2, ti1, ti2 = first[0], first[1], first[2], first[3]
        for key, val in (("q1", q1), ("q2", q2), ("dq1", d1), ("dq2", d2), ("ddq1", dd1),
                         ("ddq2", dd2), ("th1", th1), ("th2", th2), ("imp1", im1),
                         ("imp2", im2), ("tm1", tm1), ("tm2", tm2), ("tr1", tr1),
                         ("tr2", tr2), ("ti1", ti1), ("ti2", ti2)):
            h[key][k] = val
        # --- sensor ----------------------------------------------------------------------
        tim1 = a_sens * tim1 + (1 - a_sens) * (ti1 + xs1[k])
        tim2 = a_sens * tim2 + (1 - a_sens) * (ti2 + xs2[k])
        h["tim1"][k] = tim1
        h["tim2"][k] = tim2
        # --- human: adaptation and co-contraction (on delayed sensation) ----------------
        unexpected = 0.0
        if kd >= 0:
            for j, (vr, ar, ti) in enumerate(((vr1, ar1, h["ti1"]), (vr2, ar2, h["ti2"]))):
                f1, f2 = vr[kd], ar[kd]
                wj = w[j]
                err = ti[kd] - (wj[0] + wj[1] * f1 + wj[2] * f2)
                g = mu * err / (1.0 + f1 * f1 + f2 * f2)
                wj[0] += g
                wj[1] += g * f1
                wj[2] += g * f2
                unexpected += abs(err)
        target = (human.c_base + human.c_err_gain * math.sqrt(e1 * e1 + e2 * e2)
                  + human.c_int_gain * unexpected)
        target = human.c_max if target > human.c_max else target
        c += (dt / (human.c_rise if target > c else human.c_decay)) * (target - c)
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

    def __init__(self, controller, source=None):
        self.controller = controller
        self.source = source

    def bind(self, state: LoopState) -> None:
        self.controller.reset()
        if self.source is not None:
            self.source.bind(state)

    def tick(self, k, q1, q2, dq1, dq2, ti1, ti2):
        tr1, tr2 = (0.0, 0.0) if self.source is None else self.source.reference(k, q1, q2)
        tm1, tm2 = self.controller.tick(tr1, tr2, ti1, ti2, q1, q2)
        return tm1, tm2, tr1, tr2
