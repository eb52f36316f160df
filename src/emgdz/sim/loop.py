"""The closed loop at 1 kHz: human motor control, robot controller, coupled plant.

One tick, in order (the equations are those of :mod:`emgdz.sim.human`):

1. the human issues its neural command (H1), applied ``emd`` later, from the internal
   models and the feedback on the error sensed ``fb_delay`` ago;
2. the torque applied now is the command issued ``emd`` ago plus the intrinsic impedance
   (H4) of the current co-activation;
3. the robot computes its motor torque from the previous tick's sensor reading;
4. the load attaches/detaches per the task; the plant takes one RK4 step;
5. the interaction-torque sensor (noise + first-order filter) updates;
6. the human updates its internal model of the robot on the delayed sensation (H2), and,
   every 10-ms bin, its co-activation by the V-shaped rule (H3) and the biceps' own drive.

The loop only composes the human functions, the plant step and the robot's tick; its
state lives in preallocated arrays (no numpy temporaries per tick).

Two paths run these ticks. The Python loop in :func:`run_closed_loop` is the readable
reference. When numba is installed (the ``fast`` extra; see :mod:`emgdz._core.jit`) and the
robot offers a compiled form (:meth:`ViscousMode.compiled`,
:meth:`InteractionControl.compiled`, the validation's field robot), :func:`_ticks` runs the
same operations in the same order, compiled, on the same arrays: the human functions of
:mod:`emgdz.sim.human` compiled as they are, the plant, PI and limiter as flat functions on
parameter arrays (:func:`emgdz.sim.plant.step_flat`, :func:`emgdz.control.lowlevel.pi_tick`,
:func:`emgdz.control.safety.limit_tick`). In assist mode the EMG source is asked, at each
80-tick packet boundary, for the whole packet's τ_r (it depends only on EMG pushed at
earlier boundaries), then the packet's ticks run compiled. The two paths give bit-identical
histories (``tests/sim/test_loop_jit.py``) except in assist mode, where the EMG differs by
~1e-15 because the compiled path's load sharing is a per-sample kernel of the numpy
algorithm (:mod:`emgdz.sim.muscles`); a robot without a compiled form (any
user-supplied :class:`Robot`) runs the Python loop.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from emgdz._core import jit as _jit
from emgdz._core.jit import njit
from emgdz.control.lowlevel import pi_tick
from emgdz.control.safety import limit_tick
from emgdz.sim import human as hm
from emgdz.sim.arm import TwoLinkParams
from emgdz.sim.human import N_ADAPT, N_MUSCLES, HumanParams, HumanState
from emgdz.sim.plant import Plant, dyn_flat, gravity_flat, step_flat
from emgdz.sim.tasks import TaskReference

BIN = 10   # ticks per co-activation update (the 100-Hz bin of the EMG)


class Robot(Protocol):
    """A robot-side controller called once per tick."""

    def bind(self, state: LoopState) -> None: ...

    def tick(self, k: int, q1: float, q2: float, dq1: float, dq2: float, ti1: float,
             ti2: float) -> tuple[float, float, float, float]:
        """Return (τ_m1, τ_m2, τ_r1, τ_r2): motor torque and the desired interaction torque."""
        ...


@dataclass
class LoopState:
    """Histories readable by the robot while the loop runs (filled up to the current
    tick): joint angles q (n, 2), commands tau_cmd (n, 2), co-activation c (n, 10)."""

    n: int
    dt: float
    q: np.ndarray
    tau_cmd: np.ndarray
    c: np.ndarray
    ref: TaskReference | None = None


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
    c: np.ndarray            # (n, 10) effective co-activation per muscle
    tau_m: np.ndarray        # motor torque
    tau_r: np.ndarray        # desired interaction torque (robot side)
    tau_i: np.ndarray        # true interaction torque exo -> human
    tau_i_meas: np.ndarray   # sensor reading
    load: np.ndarray         # kg held
    ref: TaskReference
    saturated: np.ndarray    # bool (n,), human command hit muscle capacity
    stiffness: np.ndarray    # (n, 2) joint stiffness K (N·m/rad) of (H4)
    state: HumanState        # what the subject has learnt by the end of the trial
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


# --- the compiled path --------------------------------------------------------------------
# Compiled twins of the human functions (the Python originals in sim/human.py stay the
# reference), the plant, PI and limiter as flat functions on arrays, and one function
# running loop ticks k0..k1-1 in the order of the reference loop in run_closed_loop.
_features = njit(hm.features)
_command = njit(hm.command)
_feedback = njit(hm.feedback)
_motor_noise = njit(hm.motor_noise)
_saturate = njit(hm.saturate)
_stiffness = njit(hm.stiffness)
_impedance = njit(hm.impedance)
_adapt = njit(hm.adapt_internal_model)
_vrule = njit(hm.vrule)
_biceps = njit(hm.biceps_drive)
_pi_tick = njit(pi_tick)
_limit_tick = njit(limit_tick)

#: Robot kinds of the compiled loop (:class:`CompiledRobot`).
ROBOT_VISCOUS, ROBOT_FIELD, ROBOT_INTERACTION = 0, 1, 2
#: Field kinds of :data:`ROBOT_FIELD` (emgdz.experiments.validate.FieldRobot).
FIELD_KINDS = {"nf": 0, "df": 1, "vf": 2}
# layout of the ROBOT_INTERACTION parameters: PI (11, control.lowlevel.pi_tick), a limiter
# flag, the limiter (4, control.safety.limit_tick); its state: PI (4), last command (2)
_RI_PI, _RI_HASLIM, _RI_LIM, _RS_LAST = 0, 11, 12, 4


@dataclass
class CompiledRobot:
    """A robot as the compiled loop runs it.

    Attributes
    ----------
    kind : int
        :data:`ROBOT_VISCOUS` (τ_m = τ_gc(q) − B q̇; params g1s, g1c, g2s, g2c, B1, B2),
        :data:`ROBOT_FIELD` (a force field on gravity compensation; params g1s..g2c, the
        field kind of :data:`FIELD_KINDS`, its gain) or :data:`ROBOT_INTERACTION` (PI +
        gravity compensation + optional limiter tracking τ_r).
    params : ndarray of shape (p,)
    state : ndarray of shape (s,)
        Updated in place by the ticks.
    source : object, optional
        For interaction control, the τ_r source: ``None`` (τ_r = 0) or an object with an
        int ``block`` (>= 1) and ``references(k0, k1, out)`` filling τ_r (N·m) of ticks k0..k1-1
        into ``out`` (k1 − k0, 2) from the loop's histories before k0 (k0 a multiple of
        ``block``, k1 − k0 ≤ block).
    finish : callable, optional
        Called with ``state`` after the trial, to hand it back to the Python objects.
    """

    kind: int
    params: np.ndarray
    state: np.ndarray
    source: object = None
    finish: Callable[[np.ndarray], None] | None = None


def compiled_robot(robot) -> CompiledRobot | None:
    """``robot.compiled()`` when the compiled loop is enabled and the robot offers it, else
    None (the loop then runs the Python reference with ``robot.tick``)."""
    if not _jit.ENABLED:
        return None
    get = getattr(robot, "compiled", None)
    return None if get is None else get()


def field_robot(plant: Plant, kind: str, gain: float) -> CompiledRobot:
    """The compiled form of a force field ``kind`` of :data:`FIELD_KINDS` (gain in N·m/rad
    or N·m·s/rad) rendered on the exo's gravity compensation."""
    if kind not in FIELD_KINDS:
        raise ValueError(f"field kind ({kind!r}) must be one of {sorted(FIELD_KINDS)}")
    p = np.array([*plant.exo.as_tuple()[4:], FIELD_KINDS[kind], float(gain)])
    return CompiledRobot(ROBOT_FIELD, p, np.zeros(1))


@njit
def _interp_c(tab, r, x0, dx, x):
    """:func:`_interp` on row ``r`` of a table array."""
    i = (x - x0) / dx
    n = tab.shape[1] - 1
    if i <= 0:
        return tab[r, 0]
    if i >= n:
        return tab[r, n]
    j = int(i)
    f = i - j
    return tab[r, j] + f * (tab[r, j + 1] - tab[r, j])


@njit
def _robot_tick(kind, rp, rs, k, qr, tr_in, q1, q2, d1, d2, ti1, ti2):
    """The robot's tick (see :class:`CompiledRobot`): (τ_m1, τ_m2, τ_r1, τ_r2)."""
    if kind == ROBOT_INTERACTION:
        tr1, tr2 = tr_in[k, 0], tr_in[k, 1]
        tm1, tm2 = _pi_tick(rp[_RI_PI:_RI_HASLIM], rs[:_RS_LAST], tr1, tr2, ti1, ti2, q1, q2)
        if rp[_RI_HASLIM] != 0.0:
            tm1, tm2 = _limit_tick(rp[_RI_LIM:], rs[_RS_LAST:], tm1, tm2)
        return tm1, tm2, tr1, tr2
    g1, g2 = gravity_flat(rp, 0, q1, q2)
    if kind == ROBOT_VISCOUS:
        return g1 - rp[4] * d1, g2 - rp[5] * d2, 0.0, 0.0
    fk = rp[4]
    if fk == 1.0:
        g1 += rp[5] * (q1 - qr[k, 0])
    elif fk == 2.0:
        g1 -= rp[5] * d1
        g2 -= rp[5] * d2
    return g1, g2, 0.0, 0.0


@njit
def _ticks(k0, k1, n, n_emd, n_fb, hp, th_int, th_int_load, kfb, bfb, imp_k0, imp_k1, s_eff,
           inertia, rhat, wj, hold, qr, vr, ar, load, xi, xb, xs1, xs2, tabs, p_off, p_on,
           rkind, rp, rs, tr_in, w, c, c_eff, nz, nb, lo, hi, kst, bst, e_acc, xs,
           Q, DQ, DDQ, CMD, TH, IMP, TM, TR, TI, TIM, C, KS, sat):
    """Loop ticks k0..k1-1 of :func:`run_closed_loop`, in the reference loop's order, on its
    preallocated histories (Q .. sat) and carried state (w .. xs: q1, q2, dq1, dq2, the
    sensor's τ_i1, τ_i2, load flag); ``hp`` holds the scalar parameters in the order
    built there."""
    a_noise, b_noise, n_const, n_gain, mu, e_lo, e_hi = hp[0], hp[1], hp[2], hp[3], hp[4], \
        hp[5], hp[6]
    tol, al, be, ga, rate, leak, bdt, c_min, c_max = hp[7], hp[8], hp[9], hp[10], hp[11], \
        hp[12], hp[13], hp[14], hp[15]
    a_bic, b_bic, bic_sd, zeta, a_sens, dt, x0, dx = hp[16], hp[17], hp[18], hp[19], \
        hp[20], hp[21], hp[22], hp[23]
    phi = np.zeros((2, N_ADAPT - 1))
    phi_d = np.zeros((2, N_ADAPT - 1))
    d, fb, u, e, de = np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2)
    imp, a_now, a_kd, ti_kd = np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2)
    q1, q2, d1, d2, tim1, tim2 = xs[0], xs[1], xs[2], xs[3], xs[4], xs[5]
    load_on = xs[6] != 0.0
    pl = p_on if load_on else p_off
    for k in range(k0, k1):
        # human: neural command (H1), applied n_emd later
        kk = k + n_emd if k + n_emd < n else n - 1
        m11, m12, m22, n1, n2 = dyn_flat(th_int_load if load[kk] > 0 else th_int, 0,
                                         qr[kk, 0], qr[kk, 1], vr[kk, 0], vr[kk, 1])
        d[0] = m11 * ar[kk, 0] + m12 * ar[kk, 1] + n1
        d[1] = m12 * ar[kk, 0] + m22 * ar[kk, 1] + n2
        _features(phi, vr[kk], ar[kk], qr[kk, 0], qr[kk, 1])
        kd = k - n_fb
        if kd >= 0:
            e[0], e[1] = qr[kd, 0] - Q[kd, 0], qr[kd, 1] - Q[kd, 1]
            de[0], de[1] = vr[kd, 0] - DQ[kd, 0], vr[kd, 1] - DQ[kd, 1]
            _feedback(fb, e, de, kfb, bfb)
        else:
            e[0] = e[1] = fb[0] = fb[1] = 0.0
        _command(u, d, fb, w, phi, s_eff)
        _motor_noise(u, nz, xi[k], a_noise, b_noise, n_const, n_gain)
        if k % BIN == 0:
            lo[0], hi[0] = _interp_c(tabs, 0, x0, dx, q1), _interp_c(tabs, 1, x0, dx, q1)
            lo[1], hi[1] = _interp_c(tabs, 2, x0, dx, q2), _interp_c(tabs, 3, x0, dx, q2)
        sat[k] = _saturate(u, lo, hi)
        CMD[k, 0], CMD[k, 1] = u[0], u[1]
        for i in range(N_MUSCLES):
            C[k, i] = c_eff[i]
        # human: torque applied now (command of emd ago + impedance (H4))
        if k >= n_emd:
            a_now[0], a_now[1] = CMD[k - n_emd, 0], CMD[k - n_emd, 1]
        else:
            a_now[0], a_now[1] = hold[0], hold[1]
        e_acc[0] += e[0]
        e_acc[1] += e[1]
        de[0], de[1] = vr[k, 0] - d1, vr[k, 1] - d2
        e[0], e[1] = qr[k, 0] - q1, qr[k, 1] - q2
        _impedance(imp, kst, bst, e, de)
        th1, th2 = a_now[0] + imp[0], a_now[1] + imp[1]
        KS[k, 0], KS[k, 1] = kst[0], kst[1]
        # robot
        tm1, tm2, tr1, tr2 = _robot_tick(rkind, rp, rs, k, qr, tr_in, q1, q2, d1, d2, tim1,
                                         tim2)
        # load and plant
        if (load[k] > 0) != load_on:
            load_on = load[k] > 0
            pl = p_on if load_on else p_off
        nq1, nq2, nd1, nd2, f0, f1, f2, f3 = step_flat(pl, q1, q2, d1, d2, th1, th2, tm1,
                                                       tm2, dt)
        Q[k, 0], Q[k, 1], DQ[k, 0], DQ[k, 1] = q1, q2, d1, d2
        DDQ[k, 0], DDQ[k, 1], TI[k, 0], TI[k, 1] = f0, f1, f2, f3
        TH[k, 0], TH[k, 1], IMP[k, 0], IMP[k, 1] = th1, th2, imp[0], imp[1]
        TM[k, 0], TM[k, 1], TR[k, 0], TR[k, 1] = tm1, tm2, tr1, tr2
        # sensor
        tim1 = a_sens * tim1 + (1 - a_sens) * (f2 + xs1[k])
        tim2 = a_sens * tim2 + (1 - a_sens) * (f3 + xs2[k])
        TIM[k, 0], TIM[k, 1] = tim1, tim2
        # human: learning on delayed sensation (H2), co-activation per bin (H3)
        if kd >= 0:
            _features(phi_d, vr[kd], ar[kd], qr[kd, 0], qr[kd, 1])
            if kd >= n_emd:
                a_kd[0], a_kd[1] = CMD[kd - n_emd, 0], CMD[kd - n_emd, 1]
            else:
                a_kd[0], a_kd[1] = hold[0], hold[1]
            ti_kd[0], ti_kd[1] = TI[kd, 0], TI[kd, 1]
            _adapt(w, phi_d, a_kd, ti_kd, s_eff, mu, e_lo, e_hi)
        if k % BIN == BIN - 1:
            e_acc[0] /= BIN
            e_acc[1] /= BIN
            _vrule(c, e_acc, rhat, tol, al, be, ga, rate, leak, bdt, c_min, c_max)
            e_acc[0] = e_acc[1] = 0.0
            _biceps(c_eff, c, nb, xb[k // BIN + 1], a_bic, b_bic, bic_sd, c_max)
            _stiffness(kst, bst, c_eff, wj, imp_k0, imp_k1, zeta, inertia, c_max)
        q1, q2, d1, d2 = nq1, nq2, nd1, nd2
    xs[0], xs[1], xs[2], xs[3], xs[4], xs[5] = q1, q2, d1, d2, tim1, tim2
    xs[6] = 1.0 if load_on else 0.0


def run_closed_loop(plant: Plant, internal: TwoLinkParams, internal_load: TwoLinkParams,
                    robot: Robot, ref: TaskReference, muscles, *,
                    human: HumanParams = HumanParams(), sensor: SensorParams = SensorParams(),
                    rng: np.random.Generator, state: HumanState | None = None,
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
        Task reference at the loop rate; ``ref.tolerance`` (rad), when set, is the task's
        accuracy tolerance in (H3).
    muscles : MuscleModel
        For the posture-dependent torque capacity and the matrices of (H3)/(H4).
    rng : numpy Generator
        Motor, biceps-drive and sensor noise.
    state : HumanState, optional
        What the subject has learnt in earlier trials (default: nothing learnt, c = c_base).
    """
    return _closed_loop(plant, internal, internal_load, robot, ref, muscles, human=human,
                        sensor=sensor, rng=rng, state=state, motor_noise=motor_noise)


def _closed_loop(plant: Plant, internal: TwoLinkParams, internal_load: TwoLinkParams,
                 robot: Robot, ref: TaskReference, muscles, *,
                 human: HumanParams = HumanParams(), sensor: SensorParams = SensorParams(),
                 rng: np.random.Generator, state: HumanState | None = None,
                 motor_noise: bool = True, _prepare: bool = False):
    """The body of :func:`run_closed_loop`; with ``_prepare``, a compiled trial is set up
    and returned unstarted (:class:`_Prepared`, for :func:`run_closed_loop_lockstep`)."""
    dt = 1.0 / ref.fs
    n = ref.n
    n_emd = int(round(human.emd / dt))
    n_fb = int(round(human.fb_delay / dt))
    st = (HumanState.initial(human.c_base) if state is None else state).validate()
    w, c = st.w, st.c
    qr, vr, ar = (np.ascontiguousarray(x, dtype=float) for x in (ref.q, ref.dq, ref.ddq))
    load = ref.load.tolist()
    xi = rng.standard_normal((n, 4))
    xb = rng.standard_normal((n // BIN + 1, 2))
    if not motor_noise:
        xi[:, :2] = 0.0
    xs1, xs2 = (sensor.noise * xi[:, 2]).tolist(), (sensor.noise * xi[:, 3]).tolist()
    x0, dx, lo1, hi1, lo2, hi2 = _capacity_table(muscles)
    rhat, wj = hm.muscle_geometry(muscles)
    # effective inertias (human + exo) at a mid posture, for the gains K = I w^2
    M = (plant.human + plant.exo).mass_matrix(np.array([[0.8, 1.0]]))[0]
    inertia = np.array([M[0, 0] - M[0, 1] ** 2 / M[1, 1], M[1, 1]])
    kfb = inertia * human.fb_omega ** 2
    bfb = 2 * human.fb_zeta * inertia * human.fb_omega
    k0 = human.imp_scale * np.asarray(human.imp_k0, float)
    k1 = human.imp_scale * np.asarray(human.imp_k1, float)
    s_eff = np.asarray(human.eff_scale, float)
    e_lo, e_hi = human.eff_bounds
    tol = float(getattr(ref, "tolerance", None) or human.err_tol)
    mu = dt / human.adapt_tau
    a_noise = math.exp(-dt / human.noise_tau)
    b_noise = math.sqrt(1 - a_noise ** 2)
    a_bic = math.exp(-BIN * dt / human.bic_tau)
    b_bic = math.sqrt(1 - a_bic ** 2)
    a_sens = math.exp(-2 * math.pi * sensor.cutoff * dt)
    th_int = internal.as_tuple()
    th_int_load = (internal + internal_load).as_tuple()
    dyn = Plant._dyn
    # histories
    Q, DQ, DDQ = np.zeros((n, 2)), np.zeros((n, 2)), np.zeros((n, 2))
    CMD, TH, IMP = np.zeros((n, 2)), np.zeros((n, 2)), np.zeros((n, 2))
    TM, TR, TI, TIM = np.zeros((n, 2)), np.zeros((n, 2)), np.zeros((n, 2)), np.zeros((n, 2))
    C, KS = np.zeros((n, N_MUSCLES)), np.zeros((n, 2))
    sat = np.zeros(n, dtype=bool)
    # per-tick work arrays
    phi, phi_d = np.zeros((2, N_ADAPT - 1)), np.zeros((2, N_ADAPT - 1))
    d, fb, u, e, de = (np.zeros(2) for _ in range(5))
    nz, nb, lo, hi = np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2)
    kst, bst, imp, a_now, a_kd, ti_kd = (np.zeros(2) for _ in range(6))
    e_acc = np.zeros(2)
    c_eff = np.zeros(N_MUSCLES)
    zero2 = np.zeros(2)
    tick = robot.tick
    step = plant.step
    robot.bind(LoopState(n, dt, Q, CMD, C, ref))
    q1, q2, d1, d2 = qr[0, 0], qr[0, 1], 0.0, 0.0
    # before t = 0 the subject holds the start posture: its command is the static torque
    _, _, _, g01, g02 = dyn(th_int_load if load[0] > 0 else th_int, q1, q2, 0.0, 0.0)
    hm.features(phi, zero2, zero2, q1, q2)
    hm.command(a_now, np.array([g01, g02]), zero2, w, phi, s_eff)
    hold = a_now.copy()
    hm.biceps_drive(c_eff, c, nb, xb[0], a_bic, 0.0, human.bic_noise, human.c_max)
    hm.stiffness(kst, bst, c_eff, wj, k0, k1, human.imp_zeta, inertia, human.c_max)
    tim1 = tim2 = 0.0
    load_on = load[0] > 0
    plant.set_load(load_on)

    def result():
        return LoopResult(
            fs=ref.fs, q=Q, dq=DQ, ddq=DDQ, tau_h=TH, tau_cmd=CMD, tau_imp=IMP, c=C, tau_m=TM,
            tau_r=TR, tau_i=TI, tau_i_meas=TIM, load=np.asarray(load), ref=ref, saturated=sat,
            stiffness=KS, state=HumanState(w, c),
        )

    cr = compiled_robot(robot)
    if cr is not None:  # the same ticks, compiled (numba); the loop below is the reference
        hp = np.array([a_noise, b_noise, human.noise_const, human.noise_gain, mu, e_lo, e_hi,
                       tol, human.cc_alpha, human.cc_beta, human.cc_gamma, human.cc_rate,
                       human.cc_leak, BIN * dt, human.c_min, human.c_max, a_bic, b_bic,
                       human.bic_noise, human.imp_zeta, a_sens, dt, x0, dx], dtype=float)
        tabs = np.array([lo1, hi1, lo2, hi2], dtype=float)
        xs = np.array([q1, q2, d1, d2, tim1, tim2, 1.0 if load_on else 0.0])
        human_arrays = (np.asarray(th_int, float), np.asarray(th_int_load, float), kfb, bfb,
                        k0, k1, s_eff, inertia, rhat, wj, hold)
        carried = (w, c, c_eff, nz, nb, lo, hi, kst, bst, e_acc, xs)
        hist = (Q, DQ, DDQ, CMD, TH, IMP, TM, TR, TI, TIM, C, KS, sat)
        inputs = (qr, vr, ar, np.asarray(load, dtype=float), xi, xb,
                  np.asarray(xs1, dtype=float), np.asarray(xs2, dtype=float), tabs)
        plants = (plant.flat_params(False), plant.flat_params(True))
        tr_in = np.zeros((n, 2))
        args = (n, n_emd, n_fb, hp, *human_arrays, *inputs, *plants, cr.kind, cr.params,
                cr.state, tr_in, *carried, *hist)
        job = _Prepared(n, args, cr, xs, tr_in, plant, result)
        if _prepare:
            return job
        for a in job.starts():
            job.run_block(a)
        return job.finish()

    for k in range(n):
        # --- human: neural command (H1), applied n_emd later ----------------------------
        kk = k + n_emd if k + n_emd < n else n - 1
        m11, m12, m22, n1, n2 = dyn(th_int_load if load[kk] > 0 else th_int, qr[kk, 0],
                                    qr[kk, 1], vr[kk, 0], vr[kk, 1])
        d[0] = m11 * ar[kk, 0] + m12 * ar[kk, 1] + n1
        d[1] = m12 * ar[kk, 0] + m22 * ar[kk, 1] + n2
        hm.features(phi, vr[kk], ar[kk], qr[kk, 0], qr[kk, 1])
        kd = k - n_fb
        if kd >= 0:
            e[0], e[1] = qr[kd, 0] - Q[kd, 0], qr[kd, 1] - Q[kd, 1]
            de[0], de[1] = vr[kd, 0] - DQ[kd, 0], vr[kd, 1] - DQ[kd, 1]
            hm.feedback(fb, e, de, kfb, bfb)
        else:
            e[0] = e[1] = fb[0] = fb[1] = 0.0
        hm.command(u, d, fb, w, phi, s_eff)
        hm.motor_noise(u, nz, xi[k], a_noise, b_noise, human.noise_const, human.noise_gain)
        if k % BIN == 0:  # muscle capacity at the current posture, refreshed every 10 ms
            lo[0], hi[0] = _interp(lo1, x0, dx, q1), _interp(hi1, x0, dx, q1)
            lo[1], hi[1] = _interp(lo2, x0, dx, q2), _interp(hi2, x0, dx, q2)
        sat[k] = hm.saturate(u, lo, hi)
        CMD[k, 0], CMD[k, 1] = u[0], u[1]
        C[k] = c_eff
        # --- human: torque applied now (command of emd ago + impedance (H4)) ------------
        if k >= n_emd:
            a_now[0], a_now[1] = CMD[k - n_emd, 0], CMD[k - n_emd, 1]
        else:
            a_now[0], a_now[1] = hold[0], hold[1]
        e_acc[0] += e[0]
        e_acc[1] += e[1]
        de[0], de[1] = vr[k, 0] - d1, vr[k, 1] - d2
        e[0], e[1] = qr[k, 0] - q1, qr[k, 1] - q2
        hm.impedance(imp, kst, bst, e, de)
        th1, th2 = a_now[0] + imp[0], a_now[1] + imp[1]
        KS[k, 0], KS[k, 1] = kst[0], kst[1]
        # --- robot ---------------------------------------------------------------------
        tm1, tm2, tr1, tr2 = tick(k, q1, q2, d1, d2, tim1, tim2)
        # --- load and plant --------------------------------------------------------------
        if (load[k] > 0) != load_on:
            load_on = load[k] > 0
            plant.set_load(load_on)
        nq1, nq2, nd1, nd2, first = step(q1, q2, d1, d2, th1, th2, tm1, tm2, dt)
        Q[k, 0], Q[k, 1], DQ[k, 0], DQ[k, 1] = q1, q2, d1, d2
        DDQ[k, 0], DDQ[k, 1], TI[k, 0], TI[k, 1] = first[0], first[1], first[2], first[3]
        TH[k, 0], TH[k, 1], IMP[k, 0], IMP[k, 1] = th1, th2, imp[0], imp[1]
        TM[k, 0], TM[k, 1], TR[k, 0], TR[k, 1] = tm1, tm2, tr1, tr2
        # --- sensor ----------------------------------------------------------------------
        tim1 = a_sens * tim1 + (1 - a_sens) * (first[2] + xs1[k])
        tim2 = a_sens * tim2 + (1 - a_sens) * (first[3] + xs2[k])
        TIM[k, 0], TIM[k, 1] = tim1, tim2
        # --- human: learning on delayed sensation (H2), co-activation per bin (H3) ------
        if kd >= 0:
            hm.features(phi_d, vr[kd], ar[kd], qr[kd, 0], qr[kd, 1])
            if kd >= n_emd:
                a_kd[0], a_kd[1] = CMD[kd - n_emd, 0], CMD[kd - n_emd, 1]
            else:
                a_kd[0], a_kd[1] = hold[0], hold[1]
            ti_kd[0], ti_kd[1] = TI[kd, 0], TI[kd, 1]
            hm.adapt_internal_model(w, phi_d, a_kd, ti_kd, s_eff, mu, e_lo, e_hi)
        if k % BIN == BIN - 1:
            e_acc[0] /= BIN
            e_acc[1] /= BIN
            hm.vrule(c, e_acc, rhat, tol, human.cc_alpha, human.cc_beta, human.cc_gamma,
                     human.cc_rate, human.cc_leak, BIN * dt, human.c_min, human.c_max)
            e_acc[0] = e_acc[1] = 0.0
            hm.biceps_drive(c_eff, c, nb, xb[k // BIN + 1], a_bic, b_bic, human.bic_noise,
                            human.c_max)
            hm.stiffness(kst, bst, c_eff, wj, k0, k1, human.imp_zeta, inertia, human.c_max)
        q1, q2, d1, d2 = nq1, nq2, nd1, nd2

    return result()


class _Prepared:
    """A compiled trial set up by :func:`_closed_loop` and run block by block."""

    def __init__(self, n, args, cr, xs, tr_in, plant, result):
        self.n, self.args, self.cr, self.xs, self.tr_in = n, args, cr, xs, tr_in
        self.plant, self._result = plant, result
        self.source = cr.source
        self.block = max(n, 1) if cr.source is None else int(cr.source.block)

    def starts(self) -> range:
        return range(0, self.n, self.block)

    def run_block(self, a: int) -> None:
        """Ticks a..a+block-1 (τ_r of the block from the source first)."""
        b = min(self.n, a + self.block)
        if self.source is not None:
            self.source.references(a, b, self.tr_in[a:b])
        _ticks(a, b, *self.args)

    def finish(self) -> LoopResult:
        if self.cr.finish is not None:
            self.cr.finish(self.cr.state)
        self.plant.set_load(self.xs[6] != 0.0)
        return self._result()


def run_closed_loop_lockstep(trials: list[dict]) -> list[LoopResult]:
    """Run several independent trials in lockstep, with the same results as calling
    :func:`run_closed_loop` on each in turn.

    ``trials`` holds the keyword arguments of :func:`run_closed_loop` per trial (each its
    own plant, robot, generators and state). Compiled trials whose τ_r sources share a
    packet length step packet by packet together, and at each packet boundary the sources'
    block work runs batched across the trials when their class offers it (a classmethod
    ``prefetch_lockstep(sources, k0)``, e.g.
    :meth:`emgdz.sim.assist.SimulatedAssistSource.prefetch_lockstep`). Trials on the Python
    path (no compiled robot, or numba off) simply run one after another.

    Returns
    -------
    list of LoopResult, in the order of ``trials``.
    """
    out: list = [None] * len(trials)
    jobs: list[tuple[int, _Prepared]] = []
    for i, kw in enumerate(trials):
        r = _closed_loop(**kw, _prepare=True)
        if isinstance(r, _Prepared):
            jobs.append((i, r))
        else:
            out[i] = r
    groups: dict = {}
    for i, job in jobs:
        if job.source is None:
            for a in job.starts():
                job.run_block(a)
            out[i] = job.finish()
        else:
            groups.setdefault((type(job.source), job.block), []).append((i, job))
    for (cls, blk), members in groups.items():
        prefetch = getattr(cls, "prefetch_lockstep", None)
        for a in range(0, max(job.n for _, job in members), blk):
            live = [job for _, job in members if a < job.n]
            if prefetch is not None:
                prefetch([job.source for job in live], a)
            for job in live:
                job.run_block(a)
        for i, job in members:
            out[i] = job.finish()
    return out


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

    def compiled(self) -> CompiledRobot | None:
        """The compiled form of :meth:`tick` (None for a subclass that overrides it)."""
        if type(self).tick is not ViscousMode.tick:
            return None
        p = np.array([*self.plant.exo.as_tuple()[4:], *self.b])
        return CompiledRobot(ROBOT_VISCOUS, p, np.zeros(1))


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

    def compiled(self) -> CompiledRobot | None:
        """The compiled form of :meth:`tick`, called after :meth:`bind`; None (the Python
        path) for a subclass overriding :meth:`tick`, a controller or limiter other than
        :class:`~emgdz.control.lowlevel.LowLevelController` (with a plant's gravity) and
        :class:`~emgdz.control.safety.CommandLimiter`, or a source without ``block`` and
        ``references`` (see :class:`CompiledRobot`)."""
        from emgdz.control.lowlevel import LowLevelController
        from emgdz.control.safety import CommandLimiter

        ctl, lim, src = self.controller, self.limiter, self.source
        if (type(self).tick is not InteractionControl.tick
                or type(ctl).tick is not LowLevelController.tick
                or (lim is not None and type(lim).__call__ is not CommandLimiter.__call__)
                or (src is not None and not (hasattr(src, "references")
                                             and getattr(src, "block", 0) >= 1))):
            return None
        g = ctl.flat_params()
        if g is None:
            return None
        has_lim = lim is not None
        lp = lim.flat_params() if has_lim else np.zeros(4)
        params = np.concatenate([g, [1.0 if has_lim else 0.0], lp])
        state = np.concatenate([ctl.flat_state(), lim.flat_state() if has_lim else np.zeros(2)])

        def finish(s):
            ctl.set_flat_state(s[:_RS_LAST])
            if has_lim:
                lim.set_flat_state(s[_RS_LAST:])

        return CompiledRobot(ROBOT_INTERACTION, params, state, src, finish)
