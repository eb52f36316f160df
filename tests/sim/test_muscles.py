import logging

import numpy as np
import pytest
from scipy.optimize import minimize

from emgdz.sim.muscles import MUSCLES, MuscleModel


@pytest.fixture(scope="module")
def mm():
    return MuscleModel(strength=1.1)


def _feasible_torques(mm, n, rng):
    q = np.column_stack([rng.uniform(0, 2.2, n), rng.uniform(0.1, 2.1, n)])
    lo, hi = mm.capacity(q)
    # well inside the per-joint capacity box (the joints share TRILong and the biceps)
    frac = rng.uniform(-0.5, 0.5, (n, 2))
    tau = np.where(frac > 0, frac * hi, -frac * lo)
    return tau, q


def test_moment_arms_match_the_tables(mm):
    R = mm.moment_arms(np.deg2rad([[30.0, 90.0]]))[0] * 100
    assert R[0, MUSCLES.index("DELTAnt")] == pytest.approx(4.45)
    assert R[1, MUSCLES.index("BRD")] == pytest.approx(8.53)
    assert R[1, MUSCLES.index("DELTAnt")] == 0.0 and R[0, MUSCLES.index("BRA")] == 0.0
    # elbow moment arms do not depend on the shoulder angle
    a = mm.moment_arms(np.array([[0.2, 1.0], [1.5, 1.0]]))
    np.testing.assert_array_equal(a[0, 1], a[1, 1])


@pytest.mark.parametrize("c", [0.0, 0.1])
def test_load_sharing_reproduces_feasible_torques(mm, c):
    rng = np.random.default_rng(0)
    tau, q = _feasible_torques(mm, 2000, rng)
    a, infeasible = mm.load_share(tau, q, c)
    assert not infeasible.any()
    assert (a >= 0).all() and (a <= 1).all()
    got = np.einsum("nij,nj->ni", mm.torque_matrix(q), a)
    np.testing.assert_allclose(got, tau, atol=1e-6)


def test_load_sharing_is_the_optimum(mm):
    """Cross-check against a generic constrained optimiser (SLSQP) on a few samples."""
    rng = np.random.default_rng(1)
    tau, q = _feasible_torques(mm, 6, rng)
    a, _ = mm.load_share(tau, q, 0.05)
    A = mm.torque_matrix(q)
    for i in range(6):
        res = minimize(lambda x: ((x - 0.05) ** 2).sum(), np.full(10, 0.1), method="SLSQP",
                       bounds=[(0, 1)] * 10,
                       constraints={"type": "eq", "fun": lambda x, i=i: A[i] @ x - tau[i]},
                       options={"ftol": 1e-14, "maxiter": 500})
        assert ((a[i] - 0.05) ** 2).sum() <= res.fun + 1e-7
        np.testing.assert_allclose(a[i], res.x, atol=1e-4)


def test_cocontraction_adds_antagonist_activity(mm):
    q = np.array([[1.0, 1.0]])
    tau = np.array([[5.0, 2.0]])
    a0, _ = mm.load_share(tau, q, 0.0)
    a1, _ = mm.load_share(tau, q, 0.2)
    tri = MUSCLES.index("TRILat")
    assert a1[0, tri] > a0[0, tri] + 0.05


def test_infeasible_torque_is_reported(mm, caplog):
    q = np.array([[1.0, 1.0], [1.0, 1.0]])
    tau = np.array([[5.0, 2.0], [500.0, 0.0]])
    with caplog.at_level(logging.WARNING, logger="emgdz"):
        a, infeasible = mm.load_share(tau, q)
    assert infeasible.tolist() == [False, True]
    assert "infeasible" in caplog.text
    assert (a[1] <= 1).all()


def test_activation_dynamics_round_trip(mm):
    dt = 1e-3
    t = np.arange(0, 2, dt)
    a = 0.3 + 0.2 * np.sin(2 * np.pi * 1.0 * t)[:, None] * np.ones((1, 10))
    u = mm.excitation(a, dt)
    back = mm.activation(u, dt)
    np.testing.assert_allclose(back[50:], a[50:], atol=5e-3)   # backward difference: O(dt)


def test_bad_cocontraction_raises(mm):
    with pytest.raises(ValueError, match="cocontraction"):
        mm.load_share(np.zeros((1, 2)), np.zeros((1, 2)), 1.5)


def test_compiled_load_sharing_equals_the_vectorised_form(monkeypatch):
    """The per-sample compiled kernel runs the numpy algorithm's steps: same activations
    (to the solver's tolerance) and the same infeasible samples, feasible or not."""
    from emgdz._core import jit as _jit
    from emgdz.sim.muscles import MuscleModel

    if not _jit.ENABLED:
        pytest.skip("numba not installed (the vectorised form is the only one)")
    rng = np.random.default_rng(3)
    m = MuscleModel(strength=0.9)
    n = 400
    q = np.column_stack([rng.uniform(-0.2, 2.4, n), rng.uniform(0.0, 2.4, n)])
    tau = rng.normal(0, 15, (n, 2))
    tau[:5] *= 40                                      # beyond capacity: infeasible
    c = rng.uniform(0, 0.4, (n, 10))
    a_c, inf_c = m.load_share(tau, q, c)
    monkeypatch.setattr(_jit, "ENABLED", False)
    a_v, inf_v = m.load_share(tau, q, c)
    assert inf_c[:5].all() and inf_c.sum() >= 5
    np.testing.assert_array_equal(inf_c, inf_v)
    np.testing.assert_allclose(a_c, a_v, atol=1e-8)
    feas = ~inf_c
    np.testing.assert_allclose(np.einsum("nij,nj->ni", m.torque_matrix(q), a_c)[feas],
                               tau[feas], atol=1e-8)


def test_compiled_moment_arms_equal_pchip_exactly(monkeypatch):
    """The compiled moment arms run scipy's PPoly evaluation of the PCHIP interpolants
    step by step: bit-identical to scipy, inside and outside the tabulated range, at the
    breakpoints (half-open intervals, the last one closed) and for NaN angles."""
    from emgdz._core import jit as _jit
    from emgdz.sim.muscles import _EL_ANGLES, _SH_ANGLES

    if not _jit.ENABLED:
        pytest.skip("numba not installed (the scipy interpolants are the only path)")
    rng = np.random.default_rng(4)
    m = MuscleModel(strength=1.3)
    q = rng.uniform(-1.0, 3.5, (5000, 2))
    q[:4, 0], q[:4, 1] = _SH_ANGLES, _EL_ANGLES[::-1]
    q[4:8] = np.nextafter(q[:4], -10.0)                # just below each breakpoint
    q[8:12] = np.nextafter(q[:4], 10.0)                # and just above
    q[12, 0] = q[13, 1] = np.nan
    fast = m.moment_arms(q)
    one = m.moment_arms(q[20])                          # a single posture (2,)
    monkeypatch.setattr(_jit, "ENABLED", False)
    ref = m.moment_arms(q)
    assert fast.shape == ref.shape == (5000, 2, 10)
    np.testing.assert_array_equal(fast, ref)            # NaN where scipy gives NaN
    assert np.isnan(ref[12, 0]).all() and np.isfinite(ref[12, 1]).all()
    np.testing.assert_array_equal(one, ref[20:21])


def test_compiled_excitation_equals_numpy_exactly(monkeypatch, mm):
    """The compiled inverse activation dynamics: the numpy steps element by element
    (bit-identical), with and without the previous sample, clipping at 0 and 1."""
    from emgdz._core import jit as _jit

    if not _jit.ENABLED:
        pytest.skip("numba not installed (numpy is the only path)")
    rng = np.random.default_rng(5)
    a = np.clip(np.cumsum(rng.normal(0, 0.05, (300, 10)), axis=0) % 1.2, 0, 1)
    prev = rng.random(10)
    fast = [mm.excitation(a, 0.01), mm.excitation(a, 0.01, prev), mm.excitation(a[:1], 0.01)]
    monkeypatch.setattr(_jit, "ENABLED", False)
    ref = [mm.excitation(a, 0.01), mm.excitation(a, 0.01, prev), mm.excitation(a[:1], 0.01)]
    for f, r in zip(fast, ref, strict=True):
        np.testing.assert_array_equal(f, r)
    assert (ref[1] == 0).any() and (ref[1] == 1).any() and ((ref[1] > 0) & (ref[1] < 1)).any()
