"""Low-level PI + gravity compensation, command limiter and watchdog."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from emgdz.control.lowlevel import LowLevelController, PIGains
from emgdz.control.safety import CommandLimiter, Watchdog
from emgdz.sim.arm import TwoLinkParams, able_model, identify_two_link
from emgdz.sim.plant import Plant
from emgdz.sim.subject import load_able_config

DT = 1e-3


def _locked_arm(tau_r, seconds, limit=(40.0, 25.0), sensor_cutoff=50.0):
    """Exo pushing on a locked arm: static balance gives τ_i = τ_m − τ_gc(q); the sensor is
    first-order filtered. Returns the final error and the controller."""
    g = (3.0, 1.0)
    ctl = LowLevelController(lambda q1, q2: g, limit)
    a = math.exp(-2 * math.pi * sensor_cutoff * DT)
    ti = [0.0, 0.0]
    for _ in range(int(seconds / DT)):
        u = ctl.tick(tau_r[0], tau_r[1], ti[0], ti[1], 0.5, 0.5)
        true = (u[0] - g[0], u[1] - g[1])
        ti = [a * ti[j] + (1 - a) * true[j] for j in range(2)]
    return (tau_r[0] - ti[0], tau_r[1] - ti[1]), ctl


def test_pi_tracks_constant_reference_with_zero_steady_state_error():
    err, _ = _locked_arm((5.0, -2.0), 40.0)
    assert abs(err[0]) < 1e-6 and abs(err[1]) < 1e-6


def test_integrator_stays_bounded_under_saturation():
    err, ctl = _locked_arm((100.0, -80.0), 60.0)          # beyond the 40 / 25 N·m limits
    assert ctl.saturated == (True, True)
    # without conditional integration the integral would run into its ±50 N·m·s clamp
    # (about 3,800 / −3,200 unclamped); with it, it freezes where saturation began
    # (measured 18.2 / −9.8)
    assert abs(ctl.i1) < 25.0 and abs(ctl.i2) < 25.0
    u = ctl.tick(5.0, -2.0, 37.0, -26.0, 0.5, 0.5)
    assert abs(u[0]) <= 40.0 and abs(u[1]) <= 25.0


def test_feedforward_option():
    ctl = LowLevelController(lambda q1, q2: (0.0, 0.0), gains=PIGains(feedforward=True))
    u = ctl.tick(2.0, 1.0, 2.0, 1.0, 0.0, 0.0)              # zero error: only τ_r passes
    assert u == (2.0, 1.0)


def test_gravity_compensation_holds_unpowered_exo_still():
    cfg = load_able_config()
    exo = identify_two_link(able_model(cfg))
    plant = Plant(TwoLinkParams(), exo, viscous=cfg.viscous, coulomb=cfg.coulomb,
                  limits=None)
    ctl = LowLevelController(plant.gravity_exo, cfg.torque_limit)
    q1, q2, d1, d2 = 1.1, 0.9, 0.0, 0.0
    for _ in range(10_000):
        tm = ctl.tick(0.0, 0.0, 0.0, 0.0, q1, q2)           # no human: τ_i = 0
        q1, q2, d1, d2, _ = plant.step(q1, q2, d1, d2, 0.0, 0.0, tm[0], tm[1], DT)
    assert abs(q1 - 1.1) < 1e-9 and abs(q2 - 0.9) < 1e-9
    # and it would fall without it
    q1, q2, d1, d2 = 1.1, 0.9, 0.0, 0.0
    for _ in range(200):
        q1, q2, d1, d2, _ = plant.step(q1, q2, d1, d2, 0.0, 0.0, 0.0, 0.0, DT)
    assert abs(q1 - 1.1) > 1e-3


requests = st.lists(st.tuples(
    st.one_of(st.floats(-1e4, 1e4), st.just(float("nan")), st.just(float("inf"))),
    st.one_of(st.floats(-1e4, 1e4), st.just(float("-inf")))), min_size=1, max_size=300)


@settings(max_examples=150, deadline=None)
@given(requests)
def test_limiter_respects_saturation_and_slew_for_any_input(seq):
    lim = CommandLimiter((40.0, 25.0), (400.0, 300.0), DT)
    prev = (0.0, 0.0)
    for u in seq:
        out = lim(*u)
        assert all(math.isfinite(v) for v in out)
        assert abs(out[0]) <= 40.0 and abs(out[1]) <= 25.0
        assert abs(out[0] - prev[0]) <= 0.4 + 1e-12 and abs(out[1] - prev[1]) <= 0.3 + 1e-12
        prev = out




def test_watchdog_arms_after_fresh_samples():
    wd = Watchdog(rearm_samples=10, ramp_ticks=50)
    assert wd.gain == 0.0 and wd.output() == (0.0, 0.0)
    for i in range(20):
        wd.sample(True, (4.0, -2.0))
        for _ in range(10):
            wd.tick()
        if i < 9:
            assert not wd.armed
    assert wd.armed and wd.gain == 1.0 and wd.output() == (4.0, -2.0)


def _run_healthy(wd, n_samples=20):
    for _ in range(n_samples):
        wd.sample(True, (4.0, -2.0))
        for _ in range(10):
            wd.tick()


def test_watchdog_stale_emg_ramps_to_transparent_within_bound():
    wd = Watchdog(stale_after=0.05, ramp_ticks=50, rearm_samples=10)
    _run_healthy(wd)
    gains = [wd.tick() for _ in range(50 + 50 + 5)]     # stale after 50 ticks, ramp 50
    assert gains[49] > 0.0 and gains[50 + 50] == 0.0
    assert wd.faults == 1 and wd.output() == (0.0, 0.0)


def test_watchdog_nan_feature_or_output_faults_and_rearms():
    for bad in ("feature", "output"):
        wd = Watchdog(ramp_ticks=50, rearm_samples=10)
        _run_healthy(wd)
        wd.sample(False)                                # NaN feature or model output
        gains = [wd.tick() for _ in range(50)]
        assert gains[-1] == 0.0 and not wd.armed, bad
        # re-arms only after 10 consecutive fresh valid samples
        for _ in range(10):
            assert not wd.armed
            wd.sample(True, (1.0, 1.0))
            for _ in range(10):
                wd.tick()
        assert wd.armed
        _run_healthy(wd, 6)
        assert wd.gain == 1.0 and wd.output() == (4.0, -2.0)
        assert all(np.isfinite(wd.output()))
