"""The compiled closed loop (numba) against the Python reference loop of sim/loop.py.

Both paths run the same operations in the same order with IEEE arithmetic (numba's
``fastmath=False``: no reassociation, no fused multiply-add), so the histories agree to
1e-9 (absolute, in rad, rad/s, N·m); in practice they are bit-identical. The flat plant,
PI and limiter functions are pinned against the methods they mirror the same way.
"""

from __future__ import annotations

import numpy as np
import pytest

from emgdz._core import jit as _jit
from emgdz.control import DeadZone, Direct
from emgdz.control.lowlevel import LowLevelController, PIGains, pi_tick
from emgdz.control.safety import CommandLimiter, limit_tick
from emgdz.experiments import validate as va
from emgdz.sim import loop as lp
from emgdz.sim.plant import JointLimits, step_flat
from emgdz.sim.subject import SimSettings, SimulatedSubject, sample_subject
from emgdz.sim.tasks import TaskSettings

#: the compiled-loop tests; the flat functions' tests run on either path
needs_jit = pytest.mark.skipif(not _jit.ENABLED, reason="numba not installed or EMGDZ_JIT=0")

ATOL = 1e-9
FIELDS = ("q", "dq", "ddq", "tau_h", "tau_cmd", "tau_imp", "c", "tau_m", "tau_r", "tau_i",
          "tau_i_meas", "saturated", "stiffness")


@pytest.fixture(scope="module")
def sim():
    return SimulatedSubject(sample_subject("S1", np.random.default_rng(3)),
                            settings=SimSettings(tasks=TaskSettings(duration=3.0)))


@pytest.fixture(scope="module")
def model(sim):
    from emgdz.models import model_config, train_model

    trials = []
    for k in range(2):
        rng = np.random.default_rng(10 + k)
        res = sim.run("random_tracking", "viscous", rng, session="train")
        trials.append(sim.to_trial(res, f"T{k}", rng).trial)
    return train_model(trials, model=model_config("4hnn", max_epochs=5), n_threads=1)


def _both(monkeypatch, sim, run):
    """Run ``run(sim)`` with the reference (Python) loop and then compiled, from the same
    learnt state and seeds; return both results."""
    out = []
    for enabled in (False, True):
        monkeypatch.setattr(_jit, "ENABLED", enabled)
        sim.states.clear()
        out.append(run(sim))
    return out


def _assert_same(ref, fast):
    for f in FIELDS:
        a, b = getattr(ref, f), getattr(fast, f)
        assert a.shape == b.shape, f
        np.testing.assert_allclose(b, a, rtol=0, atol=ATOL, err_msg=f)
    np.testing.assert_allclose(fast.state.w, ref.state.w, rtol=0, atol=ATOL)
    np.testing.assert_allclose(fast.state.c, ref.state.c, rtol=0, atol=ATOL)
@needs_jit
def test_viscous_random_tracking(monkeypatch, sim):
    def run(s):
        s.run("random_tracking", "viscous", np.random.default_rng(1))   # learnt state carries
        return s.run("random_tracking", "viscous", np.random.default_rng(2))

    ref, fast = _both(monkeypatch, sim, run)
    assert np.abs(ref.tau_m).max() > 0.1 and np.abs(ref.q - ref.ref.q).max() > 0
    _assert_same(ref, fast)


@needs_jit
def test_every_human_scalar_reaches_its_slot(monkeypatch):
    """With every human parameter distinct, the compiled loop (reading ``hp`` by its named
    slots) equals the Python one (reading the fields): a slot read as another differs."""
    from tests.sim.test_human import distinct_human

    s = SimulatedSubject(sample_subject("S1", np.random.default_rng(3)),
                         settings=SimSettings(tasks=TaskSettings(duration=2.0),
                                              human=distinct_human()))
    ref, fast = _both(monkeypatch, s, lambda s: s.run("ptt", "transparent",
                                                      np.random.default_rng(6)))
    _assert_same(ref, fast)


@needs_jit
@pytest.mark.parametrize("task", ["ptt", "pp"])
def test_transparent(monkeypatch, sim, task):
    """Interaction control with τ_r = 0 (PI + gravity compensation + limiter); ``pp``
    attaches and detaches the load."""
    ref, fast = _both(monkeypatch, sim, lambda s: s.run(task, "transparent",
                                                        np.random.default_rng(4)))
    if task == "pp":
        assert ref.load.min() == 0 and ref.load.max() > 0
    _assert_same(ref, fast)


@needs_jit
@pytest.mark.parametrize("kind", ["nf", "df", "vf"])
def test_field_robots(monkeypatch, sim, kind):
    gain = va.FIELDS.get(kind, 0.0)
    ref, fast = _both(monkeypatch, sim, lambda s: s.run(
        "rr", "field", np.random.default_rng(5),
        robot=lambda p: va.FieldRobot(p, kind, gain)))
    _assert_same(ref, fast)


@needs_jit
@pytest.mark.parametrize("strategy", ["dza", "da"])
def test_assist_blocks_equal_per_tick(monkeypatch, sim, model, strategy):
    """Assist mode (DZA, and DA so that τ_r is surely non-zero): the compiled loop asks the
    EMG source for a whole 80-tick block of τ_r at each block start; the result equals the
    per-tick Python loop, EMG and the pipeline's online estimates included."""
    mod = DeadZone(model.t_dz) if strategy == "dza" else Direct()

    def run(s):
        s.run_assist("random_tracking", model, mod, np.random.default_rng(5),
                     np.random.default_rng(8))
        return s.run_assist("random_tracking", model, mod, np.random.default_rng(6),
                            np.random.default_rng(7))

    ref, fast = _both(monkeypatch, sim, run)
    if strategy == "da":
        assert np.abs(ref.tau_r).max() > 0.1     # the assistance was on
    _assert_same(ref, fast)
    # the reference path also runs the vectorised load sharing, the compiled one its
    # per-sample kernel: the same steps, sums in another order (differences ~1e-15)
    np.testing.assert_allclose(fast.emg_raw, ref.emg_raw, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.activations, ref.activations, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.pipeline.tau_hat_log, ref.pipeline.tau_hat_log,
                               rtol=0, atol=1e-9)
    assert fast.pipeline.fault_counts == ref.pipeline.fault_counts
@needs_jit
def test_robot_without_compiled_form_runs_python(monkeypatch, sim):
    class Custom(lp.ViscousMode):
        def tick(self, k, q1, q2, dq1, dq2, ti1, ti2):
            return 0.0, 0.0, 0.0, 0.0

    monkeypatch.setattr(_jit, "ENABLED", True)
    assert Custom(sim.plant()).compiled() is None
    assert lp.compiled_robot(object()) is None
    res = sim.run("ptt", "custom", np.random.default_rng(0), robot=Custom)
    assert (res.tau_m == 0).all()
    src = type("S", (), {"reference": lambda self, k, q1, q2: (0.0, 0.0),
                         "bind": lambda self, st: None})()
    ic = lp.InteractionControl(LowLevelController(sim.plant().gravity_exo), src)
    assert ic.compiled() is None               # a source without references()/block


def test_step_flat_equals_plant_step(sim):
    plant = sim.plant()
    rng = np.random.default_rng(0)
    lim = plant.limits
    for on in (False, True):
        plant.set_load(on)
        p = plant.flat_params(on)
        for _ in range(200):
            q = rng.uniform(np.array(lim.q_min) - 0.2, np.array(lim.q_max) + 0.2)
            x = (*q, *rng.normal(0, 2, 2), *rng.normal(0, 5, 4))
            nq1, nq2, nd1, nd2, first = plant.step(*x, 1e-3)
            got = step_flat(p, *x, 1e-3)
            np.testing.assert_allclose(got, [nq1, nq2, nd1, nd2, *first[:4]], rtol=0,
                                       atol=1e-12)
    bare = type(plant)(plant.human, plant.exo, plant.load, limits=None)
    x = (3.0, -0.5, 1.0, -1.0, 1.0, 2.0, 0.0, 0.0)
    nq1, nq2, nd1, nd2, first = bare.step(*x, 1e-3)
    np.testing.assert_allclose(step_flat(bare.flat_params(False), *x, 1e-3),
                               [nq1, nq2, nd1, nd2, *first[:4]], rtol=0, atol=1e-12)
    assert isinstance(JointLimits(), JointLimits)


@pytest.mark.parametrize("ff", [False, True])
def test_pi_and_limiter_flat_equal_objects(sim, ff):
    plant = sim.plant()
    ctl = LowLevelController(plant.gravity_exo, (4.0, 3.0), PIGains(feedforward=ff,
                                                                    integral_limit=0.5))
    lim = CommandLimiter((4.0, 3.0), (300.0, 200.0))
    g, s, lp_, last = ctl.flat_params(), ctl.flat_state(), lim.flat_params(), lim.flat_state()
    s_c, last_c = s.copy(), last.copy()
    rng = np.random.default_rng(1)
    n_sat = 0
    for k in range(3000):
        tr = rng.normal(0, 6, 2)
        ti = rng.normal(0, 3, 2)
        q = rng.uniform(0, 2, 2)
        a = ctl.tick(*tr, *ti, *q)
        b = pi_tick(g, s, *tr, *ti, *q)                 # the flat Python twin
        assert a == b == lp._pi_tick(g, s_c, *tr, *ti, *q)   # and compiled
        assert (s[0], s[1]) == (ctl.i1, ctl.i2) and (s == s_c).all()
        assert (bool(s[2]), bool(s[3])) == ctl.saturated
        n_sat += any(ctl.saturated)
        u = (float("nan"), a[1]) if k % 97 == 0 else a
        assert lim(*u) == limit_tick(lp_, last, *u) == lp._limit_tick(lp_, last_c, *u)
    assert n_sat > 0
    assert LowLevelController(lambda q1, q2: (0.0, 0.0)).flat_params() is None


@needs_jit
@pytest.mark.parametrize("lag", [0.05, 0.0])
def test_proportional_source_blocks(monkeypatch, sim, lag):
    """The validation's proportional assistance (Lenzi) runs compiled in blocks of its lag
    (and per tick in Python without a lag); equal to the per-tick loop."""
    src = va.ProportionalSource(0.5, lag=lag)
    if lag == 0:
        assert src.block == 0
        ic = lp.InteractionControl(LowLevelController(sim.plant().gravity_exo), src)
        assert ic.compiled() is None
        return
    ref, fast = _both(monkeypatch, sim, lambda s: s.run(
        "random_tracking", "assist", np.random.default_rng(3),
        source=va.ProportionalSource(0.5, lag=lag)))
    assert np.abs(ref.tau_r).max() > 0.1
    _assert_same(ref, fast)
@needs_jit
def test_env_switch_and_cache_key(tmp_path):
    """EMGDZ_JIT=0 selects the Python path; the cache directory is named by the content of
    every compiled source file (an edit of human.py must not reuse stale machine code)."""
    import hashlib
    import os
    import subprocess
    import sys
    from pathlib import Path

    code = "from emgdz._core import jit as _jit; print(_jit.ENABLED, _jit._CACHE_DIR)"
    env = {**os.environ, "EMGDZ_JIT": "0"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True).stdout.split()
    assert out == ["False", "None"]
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True).stdout.split()
    root = Path(_jit.__file__).resolve().parent.parent
    h = hashlib.sha256()
    for rel in _jit.SOURCES:
        h.update((root / rel).read_bytes())
    assert out == ["True", str(tmp_path / f"emgdz-{h.hexdigest()[:16]}")]
    assert {"sim/human.py", "sim/loop.py", "sim/plant.py"} <= set(_jit.SOURCES)


def _assist_trial(sim, model, mod, seed, duration, state=None):
    """The keyword arguments of run_closed_loop for one assist trial (as
    SimulatedSubject.run_assist builds them), and its EMG source."""
    from emgdz.control.realtime import AssistPipeline
    from emgdz.sim.assist import SimulatedAssistSource
    from emgdz.sim.tasks import make_task

    plant = sim.plant()
    ref = make_task("random_tracking", sim.geometry, np.random.default_rng(seed),
                    TaskSettings(duration=duration))
    pipe = AssistPipeline(model, mod, mvc=sim.mvc, fs_raw=sim.settings.emg.fs)
    src = SimulatedAssistSource(pipe, sim.emg_generator(np.random.default_rng(100 + seed)))
    sensor = lp.SensorParams(sim.able.torque_sensor_noise, sim.able.torque_sensor_cutoff)
    kw = dict(plant=plant, internal=sim.internal, internal_load=sim.internal_load,
              robot=sim.robot(plant, "assist", src), ref=ref, muscles=sim.muscles,
              human=sim.human_params, sensor=sensor, rng=np.random.default_rng(seed),
              state=state)
    return kw, src
@needs_jit
def test_lockstep_equals_one_at_a_time(sim, model):
    """Conditions in lockstep (DZA, DA, different lengths and learnt states, plus a viscous
    trial and a Python-path robot): the same results as one trial after another, with the
    load sharing batched across the assist trials at each packet boundary."""
    from emgdz.sim.human import HumanState

    learnt = HumanState.initial(0.05)
    learnt.c[:] = np.linspace(0.03, 0.2, 10)

    def build():
        specs = [(DeadZone(model.t_dz), 1, 3.0, None), (Direct(), 2, 2.0, learnt.copy()),
                 (DeadZone(0.5 * model.t_dz), 3, 3.0, None)]
        trials = [_assist_trial(sim, model, m, sd, du, st) for m, sd, du, st in specs]
        kws = [kw for kw, _ in trials]
        plant = sim.plant()
        ref = kws[0]["ref"]
        kws.append({**kws[0], "plant": plant, "robot": lp.ViscousMode(plant), "ref": ref,
                    "rng": np.random.default_rng(9), "state": None})

        class Custom(lp.ViscousMode):       # no compiled form: the Python path
            def tick(self, k, q1, q2, dq1, dq2, ti1, ti2):
                return super().tick(k, q1, q2, dq1, dq2, ti1, ti2)

        plant2 = sim.plant()
        kws.append({**kws[3], "plant": plant2, "robot": Custom(plant2),
                    "rng": np.random.default_rng(10)})
        return kws, [src for _, src in trials]

    kws, srcs1 = build()
    one = [lp.run_closed_loop(**kw) for kw in kws]
    emg_one = [s.finish(r.n) for s, r in zip(srcs1, one, strict=False)]
    kws, srcs = build()
    calls = []
    orig = type(srcs[0]).prefetch_lockstep.__func__

    def spy(cls, sources, k0):
        calls.append(len([s for s in sources if k0 - s.done >= s.block]))
        return orig(cls, sources, k0)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(type(srcs[0]), "prefetch_lockstep", classmethod(spy))
        many = lp.run_closed_loop_lockstep(kws)
    emg_many = [s.finish(r.n) for s, r in zip(srcs, many, strict=False)]
    assert max(calls) == 3                  # the three assist trials were batched
    assert one[1].n < one[0].n
    for a, b in zip(one, many, strict=True):
        _assert_same(a, b)
    for a, b in zip(emg_one, emg_many, strict=True):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(y, x)
    for a, b in zip(srcs1, srcs, strict=True):
        np.testing.assert_array_equal(b.pipeline.tau_hat_log, a.pipeline.tau_hat_log)
        assert b.pipeline.fault_counts == a.pipeline.fault_counts
        assert b.gen.n_infeasible == a.gen.n_infeasible
