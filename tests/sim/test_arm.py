"""Physics of the arms: closed forms vs pinocchio, gravity vs the analytic two-link formula,
energy conservation, inverse-dynamics labels."""

import math

import numpy as np
import pinocchio as pin
import pytest

from emgdz.sim.arm import (
    GRAVITY,
    able_model,
    add_point_mass,
    human_arm_model,
    identify_two_link,
    model_geometry,
    point_mass_params,
)
from emgdz.sim.plant import Plant
from emgdz.sim.subject import SimulatedSubject, load_able_config, sample_subject


@pytest.fixture(scope="module")
def arm():
    m = human_arm_model(1.72, 70.0)
    return m, identify_two_link(m)


def test_reduced_model_matches_reference_facts(arm):
    m, _ = arm
    assert [m.names[i] for i in range(1, m.njoints)] == ["right_shoulder_Z", "right_elbow_Z"]
    d = m.createData()
    g = pin.computeGeneralizedGravity(m, d, np.array([math.pi / 2, 0.0]))
    np.testing.assert_allclose(g, [9.2, 3.1], atol=0.1)          # facts §3
    assert m.inertias[1].mass == pytest.approx(1.68, abs=0.01)
    assert m.inertias[2].mass == pytest.approx(1.61, abs=0.01)


def test_gravity_against_analytic_two_link_formula(arm):
    """g(q) from segment masses and CoMs by hand: torque = sum m g x_com (lever arm)."""
    m, _ = arm
    d = m.createData()
    l1 = m.jointPlacements[2].translation          # elbow in the shoulder frame
    c1, c2 = m.inertias[1].lever, m.inertias[2].lever
    m1, m2 = m.inertias[1].mass, m.inertias[2].mass
    rng = np.random.default_rng(0)
    for q in rng.uniform(-1, 2.5, size=(20, 2)):
        def rot(a, v):
            # rotation about the joint z axis, restricted to the (x, y) plane of the frame
            return np.array([math.cos(a) * v[0] - math.sin(a) * v[1],
                             math.sin(a) * v[0] + math.cos(a) * v[1]])
        # in the shoulder frame "down" is -y; horizontal lever = x in the rotated frame
        p1 = rot(q[0], c1[:2])
        pe = rot(q[0], l1[:2])
        p2 = pe + rot(q[0] + q[1], c2[:2])
        # potential V = m g y; torque needed to hold = dV/dq
        g1 = GRAVITY * (m1 * p1[0] + m2 * p2[0])
        g2 = GRAVITY * m2 * (p2 - pe)[0]
        ref = pin.computeGeneralizedGravity(m, d, q)
        np.testing.assert_allclose(ref, [g1, g2], atol=1e-6)


def test_closed_forms_equal_pinocchio(arm):
    m, p = arm
    d = m.createData()
    rng = np.random.default_rng(1)
    for _ in range(20):
        q, v, a = rng.uniform(-2, 2, 2), rng.uniform(-3, 3, 2), rng.uniform(-10, 10, 2)
        np.testing.assert_allclose(p.inverse_dynamics(q, v, a)[0], pin.rnea(m, d, q, v, a),
                                   atol=1e-9)
        np.testing.assert_allclose(p.coriolis(q, v)[0] + p.gravity(q)[0], pin.nle(m, d, q, v),
                                   atol=1e-9)


def test_point_load_and_able_are_planar_chains(arm):
    m, p = arm
    geom = model_geometry(m)
    loaded = identify_two_link(add_point_mass(m, 1.5, geom.l2 + 0.07))
    expected = p + point_mass_params(1.5, geom.l1, geom.l2 + 0.07)
    np.testing.assert_allclose(loaded.as_tuple(), expected.as_tuple(), atol=1e-9)
    exo = able_model(load_able_config())
    pe = identify_two_link(exo)
    d = exo.createData()
    q = np.array([0.7, 1.1])
    np.testing.assert_allclose(pe.gravity(q)[0], pin.computeGeneralizedGravity(exo, d, q),
                               atol=1e-9)


def test_fk_and_ik_match_pinocchio(arm):
    m, _ = arm
    geom = model_geometry(m)
    d = m.createData()
    fid = m.getFrameId("right_wrist_Z")
    rng = np.random.default_rng(2)
    qs = np.column_stack([rng.uniform(0, 2, 10), rng.uniform(0.2, 2, 10)])
    for q in qs:
        pin.framesForwardKinematics(m, d, q)
        rel = d.oMf[fid].translation - d.oMi[1].translation
        # the sagittal plane: world x forward, z up
        np.testing.assert_allclose(geom.wrist(q)[0], [rel[0], rel[2]], atol=1e-9)
    np.testing.assert_allclose(geom.inverse(geom.wrist(qs)), qs, atol=1e-9)
    with pytest.raises(ValueError, match="out of reach"):
        geom.inverse(np.array([[1.0, 0.0]]))


def test_unforced_frictionless_arm_conserves_energy(arm):
    _, p = arm
    exo = identify_two_link(able_model(load_able_config()))
    plant = Plant(p, exo, limits=None)
    q, dq = plant.simulate_passive([1.2, 0.5], [0.0, 0.0], 10.0)
    energy = (p + exo).energy(q, dq)
    assert np.ptp(energy) / energy[0] < 0.005
    assert np.ptp(q[:, 1]) > 0.5       # it really moved


def test_inverse_dynamics_labels_recover_applied_torque():
    from emgdz.sim.subject import SimSettings

    spec = sample_subject("S1", np.random.default_rng(0))
    sim = SimulatedSubject(spec, settings=SimSettings(sensor_noise=False))
    rng = np.random.default_rng(3)
    for task, mode in (("random_tracking", "viscous"), ("pp", "transparent")):
        res = sim.run(task, mode, rng)
        tr = sim.to_trial(res, "T0", rng).trial
        from scipy import signal

        sos = signal.butter(4, sim.settings.label_cutoff, fs=res.fs, output="sos")
        truth = signal.sosfiltfilt(sos, res.tau_h, axis=0)[::10]
        i0 = -(-res.ref.crop[0] // 10)
        truth = truth[i0:i0 + tr.n_samples]
        rel = np.sqrt(((tr.tau - truth) ** 2).mean(0)) / np.sqrt((truth ** 2).mean(0))
        assert (rel < 0.01).all(), (task, rel)
