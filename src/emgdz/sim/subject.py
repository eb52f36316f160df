"""Simulated subjects: anthropometrics, arms, muscles, motor control, EMG, and trials.

A :class:`SubjectSpec` holds everything random about one subject (drawn by
:func:`sample_subject` from the cohort distribution: height 175 ± 7 cm, mass 70 ± 11 kg,
reference facts §1; strength, EMG gains and noise levels), so that a subject is
reproducible from its spec alone. :class:`SimulatedSubject` builds the models and
simulates trials into :class:`emgdz.data.Trial` objects at 100 Hz, processed exactly as
the public dataset is: raw EMG at 2 kHz through :func:`emgdz.emg.envelope` with the MVC
from simulated MVC trials, and torque labels from inverse dynamics (pinocchio RNEA) of the
measured kinematics minus the measured interaction torque, as OpenSim ID does for the
real data.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass, field, replace

import numpy as np
from scipy import signal

from emgdz._core.validation import check_range
from emgdz._core.yamlcfg import load_yaml, packaged
from emgdz.control.lowlevel import LowLevelController
from emgdz.control.realtime import AssistPipeline
from emgdz.control.safety import CommandLimiter
from emgdz.data.schema import PAPER_JOINTS, MVCRecording, Subject, Trial
from emgdz.emg import envelope, mvc_from_recordings
from emgdz.sim.arm import (
    TwoLinkParams,
    able_model,
    add_point_mass,
    human_arm_model,
    human_segments,
    identify_two_link,
    model_geometry,
    point_mass_params,
)
from emgdz.sim.assist import SimulatedAssistSource
from emgdz.sim.emg_stream import EMGGenerator
from emgdz.sim.emg_synth import EMGSynth, EMGSynthParams, mvc_excitation, synthesize
from emgdz.sim.human import HumanParams, HumanState
from emgdz.sim.loop import (
    InteractionControl,
    LoopResult,
    SensorParams,
    ViscousMode,
    run_closed_loop,
)
from emgdz.sim.mujoco_loop import MujocoEMGGenerator, run_closed_loop_mujoco
from emgdz.sim.mujoco_model import build_arm, check_body
from emgdz.sim.muscles import MUSCLES, RECORDED, MuscleModel
from emgdz.sim.plant import JointLimits, Plant
from emgdz.sim.tasks import TaskSettings, make_task

log = logging.getLogger("emgdz")


@dataclass(frozen=True)
class AbleConfig:
    """ABLE arm parameters. ``configs/robot/able.yaml`` is the single source of the values,
    with their sources and the assumptions marked; every key is required."""

    upper_length: float
    upper_mass: float
    upper_com: float
    upper_inertia: float
    fore_mass: float
    fore_com: float
    fore_inertia: float
    viscous: tuple[float, float]
    coulomb: tuple[float, float]
    coulomb_velocity: float
    q_min: tuple[float, float]
    q_max: tuple[float, float]
    torque_limit: tuple[float, float]
    slew_limit: tuple[float, float]
    viscous_mode_damping: tuple[float, float]
    torque_sensor_noise: float
    torque_sensor_cutoff: float

    def __post_init__(self) -> None:
        """Every value finite; lengths, masses, inertias, limits and rates > 0, friction,
        damping and noise >= 0, ``q_min < q_max`` (each error names ``robot.KEY``)."""
        for name in ("upper_length", "upper_mass", "upper_inertia", "fore_mass",
                     "fore_inertia", "coulomb_velocity", "torque_limit", "slew_limit",
                     "torque_sensor_cutoff"):
            check_range(f"robot.{name}", getattr(self, name), gt=0)
        for name in ("upper_com", "fore_com", "viscous", "coulomb", "viscous_mode_damping",
                     "torque_sensor_noise"):
            check_range(f"robot.{name}", getattr(self, name), ge=0)
        check_range("robot.q_min", self.q_min)
        check_range("robot.q_max", self.q_max)
        if len(self.q_min) != len(self.q_max) or not all(
                lo < hi for lo, hi in zip(self.q_min, self.q_max, strict=True)):
            raise ValueError(f"robot.q_min = {self.q_min!r} must be below robot.q_max = "
                             f"{self.q_max!r}, joint by joint")


def load_able_config(path=None, **overrides) -> AbleConfig:
    """Read the ABLE config (default: the packaged ``robot/able.yaml``).

    Parameters
    ----------
    path : str or Path, optional
        A YAML file with every key of :class:`AbleConfig`.
    **overrides
        Keys of :class:`AbleConfig` whose values replace the file's.

    Returns
    -------
    AbleConfig

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ValueError
        If the file is not valid YAML, not a mapping, or its keys or values do not fit
        :class:`AbleConfig`.
    """
    return load_yaml(AbleConfig, path or packaged("robot/able.yaml"), **overrides)


@dataclass(frozen=True)
class SubjectSpec:
    """Everything random about one simulated subject."""

    id: str
    height: float = 1.75
    weight: float = 70.0
    strength: float = 1.0
    emg_gains: tuple[float, ...] = (1.0,) * 8
    emg_noise: tuple[float, ...] = (0.01,) * 8
    mvc_level: tuple[float, ...] = (1.0,) * 10
    internal_error: tuple[float, ...] = (0.0,) * 8
    c_base: float = 0.04
    noise_gain: float = 0.04
    seed: int = 0
    emd_u: float = 0.5   # uniform variate of the electromechanical delay (HumanParams.draw_emd)

    def anthropometrics(self, geom=None) -> dict:
        """The subject's anthropometrics as the dataset's subject record holds them.

        Parameters
        ----------
        geom : optional
            Not used.

        Returns
        -------
        dict
            ``height`` (m), ``weight`` (kg), segment ``masses`` (kg: 2.8, 1.6 and 0.6 % of
            the body mass), segment ``lengths`` (m, :func:`emgdz.sim.arm.human_segments`)
            and the whole spec under ``simulated``.
        """

        seg = human_segments(self.height, self.weight)
        return {
            "height": round(self.height, 4), "weight": round(self.weight, 3),
            "masses": {"arm": round(0.028 * self.weight, 4),
                       "forearm": round(0.016 * self.weight, 4),
                       "hand": round(0.006 * self.weight, 4)},
            "lengths": {k: round(v, 4) for k, v in seg.items()},
            "simulated": {k: (list(v) if isinstance(v, tuple) else v)
                          for k, v in asdict(self).items()},
        }


def sample_subject(sid: str, rng: np.random.Generator) -> SubjectSpec:
    """Draw a subject from the cohort distribution (facts §1 anthropometrics; the rest
    ASSUMED: strength log-normal sd 0.2 scaled by (mass/70)^0.67, electrode gains
    log-normal sd 0.3 around 1 mV, electrode noise 0.5-2 % of that, MVC effort 0.9-1,
    internal-model error 5 %, electromechanical delay uniform in HumanParams' range).

    Parameters
    ----------
    sid : str
        The subject's id.
    rng : numpy.random.Generator
        Source of every draw (the subject's own ``seed`` included).

    Returns
    -------
    SubjectSpec
    """
    height = float(np.clip(rng.normal(1.754, 0.07), 1.55, 1.95))
    weight = float(np.clip(rng.normal(70.0, 11.0), 48.0, 105.0))
    strength = float(np.exp(rng.normal(0, 0.2)) * (weight / 70.0) ** 0.67)
    gains = np.exp(rng.normal(0, 0.3, 8))
    return SubjectSpec(
        id=sid, height=height, weight=weight, strength=strength,
        emg_gains=tuple(gains.tolist()),
        emg_noise=tuple((gains * rng.uniform(0.005, 0.02, 8)).tolist()),
        mvc_level=tuple(rng.uniform(0.9, 1.0, 10).tolist()),
        internal_error=tuple(rng.normal(0, HumanParams().model_error, 8).tolist()),
        c_base=float(rng.uniform(0.02, 0.07)), noise_gain=float(rng.uniform(0.03, 0.06)),
        seed=int(rng.integers(2**31)), emd_u=float(rng.uniform()),
    )


@dataclass(frozen=True)
class SimSettings:
    """Simulation-wide settings (the same for every subject and condition)."""

    tasks: TaskSettings = field(default_factory=TaskSettings)
    human: HumanParams = field(default_factory=HumanParams)
    emg: EMGSynthParams = field(default_factory=EMGSynthParams)
    label_cutoff: float = 20.0     # Hz, zero-phase anti-alias filter before 100 Hz
    fs_out: float = 100.0
    grip_fraction: float = 0.4     # grip point along the hand (fraction of hand length)
    sensor_noise: bool = True
    motor_noise: bool = True
    #: the arm the human drives (:data:`emgdz.sim.mujoco_model.BODIES`): emgdz's own or a
    #: MuJoCo one (the ``mujoco`` extra)
    body: str = "emgdz"


@dataclass
class SimulatedTrial:
    """A simulated trial: the dataset view (100 Hz) and the full 1 kHz loop result."""

    trial: Trial
    loop: LoopResult
    activations: np.ndarray      # (n_bins, 10) per 10-ms bin
    infeasible: np.ndarray       # (n_bins,) bool


class SimulatedSubject:
    """Models of one subject: human arm, load, ABLE arm, muscles, and its MVC.

    Parameters
    ----------
    spec : SubjectSpec
    able : AbleConfig, optional
    settings : SimSettings, optional
    """

    def __init__(self, spec: SubjectSpec, able: AbleConfig | None = None,
                 settings: SimSettings | None = None):
        self.spec = spec
        self.able = able or load_able_config()
        self.settings = settings or SimSettings()
        h = self.settings.human
        self.human_params = replace(h, c_base=min(max(spec.c_base, h.c_min), h.c_max),
                                    noise_gain=spec.noise_gain, emd=h.draw_emd(spec.emd_u))
        self.model = human_arm_model(spec.height, spec.weight)
        self.arm = identify_two_link(self.model)
        self.geometry = model_geometry(self.model)
        hand = 0.108 * spec.height
        self.grip = self.geometry.l2 + self.settings.grip_fraction * hand
        load_mass = self.settings.tasks.load_mass
        self.model_load = add_point_mass(self.model, load_mass, self.grip)
        self.load = point_mass_params(load_mass, self.geometry.l1, self.grip)
        self.exo_model = able_model(self.able)
        self.exo = identify_two_link(self.exo_model)
        #: the MuJoCo arm (None on emgdz's own body); its ABLE links sit on the subject's
        #: segments, and the plant's exo (gravity compensation, sensor) is theirs
        self.mujoco_arm = None
        if check_body(self.settings.body) != "emgdz":
            self.mujoco_arm = build_arm(self.settings.body, self.model, self.able,
                                        strength=spec.strength, grip=self.grip)
            self.exo = self.mujoco_arm.exo
        self.muscles = MuscleModel(strength=spec.strength)
        err = 1.0 + np.asarray(spec.internal_error)
        self.internal = TwoLinkParams(*(np.asarray(self.arm.as_tuple()) * err))
        self.internal_load = self.load
        self._rng = np.random.default_rng(spec.seed)
        #: what the subject has learnt, per session (carried over across its trials)
        self.states: dict[str, HumanState] = {}
        self.mvc_recordings = self._simulate_mvc()
        self.mvc = mvc_from_recordings([r.emg_raw for r in self.mvc_recordings],
                                       self.settings.emg.fs, channels=RECORDED)

    def plant(self) -> Plant:
        a = self.able
        lim = JointLimits(q_min=(max(-0.3, a.q_min[0]), max(0.0, a.q_min[1])),
                          q_max=(min(2.6, a.q_max[0]), min(2.5, a.q_max[1])))
        return Plant(self.arm, self.exo, self.load, viscous=a.viscous, coulomb=a.coulomb,
                     coulomb_velocity=a.coulomb_velocity, limits=lim)

    def _simulate_mvc(self) -> list[MVCRecording]:
        out = []
        level = np.asarray(self.spec.mvc_level)
        for name, group in (("emgMVCElbow", "elbow"), ("emgMVCShoulder", "shoulder")):
            u = mvc_excitation(1000.0, group, level)
            raw = synthesize(u, 1000.0, np.asarray(self.spec.emg_gains),
                             np.asarray(self.spec.emg_noise), self._rng, self.settings.emg)
            out.append(MVCRecording(name, raw, self.settings.emg.fs, RECORDED))
        return out

    def robot(self, plant: Plant, mode: str, source=None):
        """Robot controller for ``mode``: 'viscous', 'transparent' or 'assist' (with
        ``source`` giving τ_r).

        Parameters
        ----------
        plant : Plant
            The trial's plant (its exo gravity is compensated).
        mode : {"viscous", "transparent", "assist"}
            :class:`~emgdz.sim.loop.ViscousMode` with the ABLE's damping, or the PI
            :class:`~emgdz.sim.loop.InteractionControl` with the ABLE's torque and slew
            limits (τ_r = 0 in transparent mode).
        source : optional
            The τ_r source in assist mode (e.g.
            :class:`~emgdz.sim.assist.SimulatedAssistSource`); ignored otherwise.

        Returns
        -------
        ViscousMode or InteractionControl

        Raises
        ------
        ValueError
            If ``mode`` is not one of the three.
        """

        if mode == "viscous":
            return ViscousMode(plant, self.able.viscous_mode_damping)
        if mode in ("transparent", "assist"):
            ctl = LowLevelController(plant.gravity_exo, self.able.torque_limit)
            lim = CommandLimiter(self.able.torque_limit, self.able.slew_limit)
            return InteractionControl(ctl, source if mode == "assist" else None, lim)
        raise ValueError(f"mode ({mode!r}) must be one of ['viscous', 'transparent', 'assist']")

    def run(self, task: str, mode: str, rng: np.random.Generator, *, source=None,
            session: str | None = None, ref=None, robot=None) -> LoopResult:
        """Run the 1 kHz closed loop for one task; what the human learns (its internal
        model of the robot and its co-activation) carries over within ``session``
        (default: the mode).

        Parameters
        ----------
        task : str
            A task of :func:`emgdz.sim.tasks.make_task` (ignored when ``ref`` is given).
        mode : str
            The robot mode (see :meth:`robot`).
        rng : numpy.random.Generator
            Source of the task's draws and the loop's noise.
        source : optional
            The τ_r source in assist mode.
        session : str, optional
            Key of the learnt state carried over (default ``mode``).
        ref : TaskReference, optional
            The reference to track, instead of drawing one for ``task``.
        robot : callable, optional
            ``robot(plant)`` building the robot controller, instead of :meth:`robot`.

        Returns
        -------
        LoopResult
        """
        plant = self.plant()
        ref = ref if ref is not None else make_task(task, self.geometry, rng,
                                                    self.settings.tasks)
        key = session or mode
        sensor = SensorParams(self.able.torque_sensor_noise if self.settings.sensor_noise
                              else 0.0, self.able.torque_sensor_cutoff)
        ctl = robot(plant) if robot is not None else self.robot(plant, mode, source)
        state, noise = self.states.get(key), self.settings.motor_noise
        if self.mujoco_arm is None:
            res = run_closed_loop(plant, self.internal, self.internal_load, ctl, ref,
                                  self.muscles, human=self.human_params, sensor=sensor,
                                  rng=rng, state=state, motor_noise=noise)
        else:
            res = run_closed_loop_mujoco(self.mujoco_arm, plant, self.internal,
                                         self.internal_load, ctl, ref, self.muscles,
                                         human=self.human_params, sensor=sensor, rng=rng,
                                         state=state, motor_noise=noise,
                                         load_mass=self.settings.tasks.load_mass)
        self.states[key] = res.state
        return res

    def run_assist(self, task: str, model, modulation, rng: np.random.Generator,
                   rng_emg: np.random.Generator, *, session: str | None = None, ref=None,
                   block: int = 80, resume: LoopResult | None = None,
                   warn_envelope: bool = True) -> LoopResult:
        """A closed-loop trial with EMG-driven assistance: the EMG is generated from the
        human's commands while the trial runs and drives ``model`` -> ``modulation`` ->
        the PI + gravity-compensation controller.

        Parameters
        ----------
        task : str
            A task of :func:`emgdz.sim.tasks.make_task` (ignored when ``ref`` is given).
        model : emgdz.models.TrainedModel
            The model driving :class:`~emgdz.control.realtime.AssistPipeline`.
        modulation : callable
            The modulation strategy (see :mod:`emgdz.control.modulation`).
        rng : numpy.random.Generator
            Source of the task's draws and the loop's noise.
        rng_emg : numpy.random.Generator
            Source of the EMG synthesis.
        session : str, optional
            Key of the learnt state carried over (default ``"assist"``).
        ref : TaskReference, optional
            The reference to track, instead of drawing one for ``task``.
        block : int
            Ticks per EMG packet (see :class:`~emgdz.sim.assist.SimulatedAssistSource`).
        resume : LoopResult, optional
            The previous trial of the same block (what this method returned for it): the
            session continues instead of restarting. Its pipeline runs on
            (:meth:`AssistPipeline.resume <emgdz.control.realtime.AssistPipeline.resume>`:
            no filter restart, no warm-up without assistance) and so does the robot's
            PI controller and command limiter
            (:meth:`~emgdz.sim.loop.InteractionControl.carry`), as in a real session where
            acquisition, pipeline and robot keep running between trials. ``model`` and
            ``modulation`` must be the ones it ran. Default: a new session (the block's
            first trial).
        warn_envelope : bool
            Warn when ``model`` was not trained on causal envelopes (the pipeline's
            ``warn_envelope``; default True).

        Returns
        -------
        LoopResult
            With ``emg_raw``, ``activations``, ``infeasible`` generated online and the
            ``pipeline`` attached.

        Raises
        ------
        ValueError
            If ``pipeline`` runs another model or modulation.
        """

        if resume is None:
            pipeline = AssistPipeline(model, modulation, mvc=self.mvc,
                                      fs_raw=self.settings.emg.fs,
                                      warn_envelope=warn_envelope)
        else:
            pipeline = resume.pipeline  # type: ignore[attr-defined]  # set below
            if pipeline.model is not model or pipeline.modulation is not modulation:
                raise ValueError("run_assist: the trial to resume ran another model or "
                                 "modulation; a block's trials share one of each")
        source = SimulatedAssistSource(pipeline, self.emg_generator(rng_emg), block=block,
                                       resume=resume is not None)
        robots = []

        def build(plant):
            ctl = self.robot(plant, "assist", source)
            if resume is not None:
                ctl.carry(resume.robot_state)   # set below, on the trial resumed
            robots.append(ctl)
            return ctl

        res = self.run(task, "assist", rng, session=session, ref=ref, robot=build)
        res.emg_raw, res.activations, res.infeasible = source.finish(res.n)
        # dynamic attributes of assist runs only: what the next trial of the block resumes
        res.pipeline = pipeline  # type: ignore[attr-defined]
        res.robot_state = robots[0].snapshot(res.q[-1])  # type: ignore[attr-defined]
        return res

    def emg_generator(self, rng: np.random.Generator, fs_cmd: float = 1000.0
                      ) -> EMGGenerator | MujocoEMGGenerator:
        """A fresh stateful command-to-raw-EMG generator for one trial.

        Parameters
        ----------
        rng : numpy.random.Generator
            Source of the EMG synthesis.
        fs_cmd : float
            Rate of the commands it is fed (Hz), the loop's 1 kHz.

        Returns
        -------
        EMGGenerator
        """
        bin_ticks = int(round(fs_cmd / self.settings.fs_out))
        synth = EMGSynth(self.settings.fs_out, np.asarray(self.spec.emg_gains),
                         np.asarray(self.spec.emg_noise), rng, self.settings.emg)
        if self.mujoco_arm is not None:       # from the excitations written to MuJoCo
            return MujocoEMGGenerator(synth, bin_ticks)
        return EMGGenerator(self.muscles, synth, fs_cmd, bin_ticks)

    def to_trial(self, res: LoopResult, name: str, rng: np.random.Generator, *,
                 condition: str = "", keep_raw: bool = False) -> SimulatedTrial:
        """Process a loop result as the lab processes a recording: EMG envelopes at 100 Hz,
        kinematics and torque labels from inverse dynamics.

        Parameters
        ----------
        res : LoopResult
            The trial's loop result (its EMG generated from ``rng`` unless it was
            generated online).
        name : str
            The trial's name.
        rng : numpy.random.Generator
            Source of the EMG synthesis when the result holds no EMG.
        condition : str
            The trial's condition (e.g. ``"viscous"``).
        keep_raw : bool
            Whether the trial keeps the raw EMG of its recorded part.

        Returns
        -------
        SimulatedTrial
        """
        s = self.settings
        dec = int(round(res.fs / s.fs_out))
        n_bins = res.n // dec
        if res.emg_raw is not None:            # recorded online during the loop
            raw, a, infeasible = res.emg_raw, res.activations, res.infeasible
            assert a is not None and infeasible is not None  # set with emg_raw (run_assist)
        elif getattr(res, "excitations", None) is not None:   # a MuJoCo body's trial
            synth = EMGSynth(s.fs_out, np.asarray(self.spec.emg_gains),
                             np.asarray(self.spec.emg_noise), rng, s.emg)
            raw = synth(res.excitations)  # type: ignore[attr-defined]
            a, infeasible = res.activations, res.infeasible
            assert a is not None and infeasible is not None  # set with excitations
        else:
            raw, a, infeasible = self.emg_generator(rng, res.fs)(
                res.tau_cmd[: n_bins * dec], res.q[: n_bins * dec], res.c[: n_bins * dec])
        env = envelope(raw, s.emg.fs, mvc=self.mvc, channels=RECORDED, fs_out=s.fs_out)
        # the causal form over the whole loop, pre-roll included: what the real-time
        # pipeline (reset when the loop starts) computes from the same raw EMG
        env_c = envelope(raw, s.emg.fs, causal=True, mvc=self.mvc, channels=RECORDED,
                         fs_out=s.fs_out)
        sos = signal.butter(4, s.label_cutoff, fs=res.fs, output="sos")

        def down(x):
            return signal.sosfiltfilt(sos, x, axis=0)[::dec]

        q, dq, ti = down(res.q), down(res.dq), down(res.tau_i_meas)
        load = res.load[::dec]
        # the hand load enters ID as an external load filtered like every other signal:
        # its held fraction, low-passed, weights the with-load dynamics
        held = np.clip(down((res.load > 0).astype(float)), 0.0, 1.0)
        ddq = np.gradient(dq, 1.0 / s.fs_out, axis=0)
        assert res.ref.crop is not None  # TaskReference.__post_init__ fills it
        i0, i1 = (-(-c // dec) for c in res.ref.crop)  # recorded part, 100 Hz samples
        i1 = min(i1, env.shape[0], env_c.shape[0], q.shape[0])
        sl = slice(i0, i1)
        tau = self.inverse_dynamics(q[sl], dq[sl], ddq[sl], held[sl]) - ti[sl]
        n = i1 - i0
        time = np.arange(n) / s.fs_out
        up = int(s.emg.fs / s.fs_out)
        trial = Trial(emg=env[sl], q=q[sl], dq=dq[sl], tau=tau, time=time, fs=s.fs_out,
                      muscles=RECORDED, joints=PAPER_JOINTS, name=name, task=res.ref.name,
                      condition=condition, subject=self.spec.id,
                      emg_raw=raw[i0 * up: i1 * up] if keep_raw else None,
                      fs_raw=s.emg.fs if keep_raw else None,
                      extra={"tau_i": ti[sl], "load": load[sl]}, emg_causal=env_c[sl])
        return SimulatedTrial(trial, res, a, infeasible)

    def inverse_dynamics(self, q, dq, ddq, held=None) -> np.ndarray:
        """Human-arm inverse dynamics (N·m) by pinocchio RNEA, of shape (n, 2).

        ``held`` (n,) in [0, 1] weights the model with the hand load against the model
        without it (1: load held over the whole sample).

        Parameters
        ----------
        q : ndarray of shape (n, 2)
            Joint angles (rad).
        dq : ndarray of shape (n, 2)
            Joint velocities (rad/s).
        ddq : ndarray of shape (n, 2)
            Joint accelerations (rad/s²).
        held : array of shape (n,), optional
            Held fraction of the hand load (default 0: no load).

        Returns
        -------
        ndarray of shape (n, 2)
            Joint torque (N·m).
        """
        import pinocchio as pin  # lazy: pinocchio (importing this module does not load it)

        out = np.empty_like(q)
        m0, d0 = self.model, self.model.createData()
        m1, d1 = self.model_load, self.model_load.createData()
        held = np.zeros(q.shape[0]) if held is None else np.asarray(held, dtype=float)
        for k in range(q.shape[0]):
            out[k] = pin.rnea(m0, d0, q[k], dq[k], ddq[k])
            f = held[k]
            if f > 0:
                out[k] += f * (pin.rnea(m1, d1, q[k], dq[k], ddq[k]) - out[k])
        return out

    def subject_record(self, trials: list[Trial]) -> Subject:
        """The dataset record of the subject.

        Parameters
        ----------
        trials : list of Trial
            Its trials.

        Returns
        -------
        Subject
            With :meth:`SubjectSpec.anthropometrics` and the simulated MVC recordings.
        """
        return Subject(self.spec.id, self.spec.anthropometrics(), trials, self.mvc_recordings)


def simulate_subject(spec: SubjectSpec, *, n_trials: int = 10, tasks=(), raw: bool = False,
                     able: AbleConfig | None = None, settings: SimSettings | None = None
                     ) -> Subject:
    """Simulate one subject: ``n_trials`` random-tracking trials in viscous mode (protocol
    MJ) and one trial per entry of ``tasks`` (test tasks) in transparent mode.

    Parameters
    ----------
    spec : SubjectSpec
        The subject.
    n_trials : int
        Random-tracking trials in viscous mode (``T0`` .. ``T<n_trials − 1>``).
    tasks : sequence of str
        Test tasks of :func:`emgdz.sim.tasks.make_task`, one transparent-mode trial per
        entry; a task listed k times gives trials ``T0`` .. ``T<k − 1>`` of its protocol.
        Each trial's seed depends only on its position (``n_trials + j``), so appending
        entries leaves the earlier trials unchanged.
    raw : bool
        Whether the trials keep their raw EMG.
    able : AbleConfig, optional
        Default :func:`load_able_config`.
    settings : SimSettings, optional
        Default ``SimSettings()``.

    Returns
    -------
    Subject
    """
    sim = SimulatedSubject(spec, able, settings)
    ss = np.random.SeedSequence(spec.seed)
    trials = []
    seeds = ss.spawn(n_trials + len(tasks))
    for k in range(n_trials):
        rng = np.random.default_rng(seeds[k])
        res = sim.run("random_tracking", "viscous", rng)
        trials.append(sim.to_trial(res, f"T{k}", rng, condition="viscous",
                                   keep_raw=raw).trial)
    repeat: dict[str, int] = {}
    for j, task in enumerate(tasks):
        rng = np.random.default_rng(seeds[n_trials + j])
        res = sim.run(task, "transparent", rng)
        k = repeat[task] = repeat.get(task, -1) + 1
        trials.append(sim.to_trial(res, f"T{k}", rng, condition="transparent",
                                   keep_raw=raw).trial)
    log.info("simulated subject %s: %d trial(s)", spec.id, len(trials))
    return sim.subject_record(trials)


__all__ = ["AbleConfig", "SimSettings", "SimulatedSubject", "SubjectSpec", "MUSCLES",
           "sample_subject", "simulate_subject", "load_able_config"]
