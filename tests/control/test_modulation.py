import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from emgdz.control import DeadZone, Direct, Scaled, Transparent, strategy

finite = st.floats(-1e3, 1e3, allow_nan=False)
thresholds = st.floats(0, 100, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(finite, thresholds)
def test_dead_zone_properties(x, t):
    dz = DeadZone(t)
    y = float(dz(np.array(x)))
    assert float(dz(np.array(-x))) == -y                     # odd
    if abs(x) <= t:
        assert y == 0.0                                      # exactly zero inside ±T
    assert abs(y) <= abs(x)                                  # |τ_r| <= |τ̂_h|
    assert y * x >= 0                                        # never reverses the sign
    assert abs(y - (x - np.sign(x) * t if abs(x) >= t else 0.0)) <= 1e-12   # Eq. (dz)


@settings(max_examples=200, deadline=None)
@given(finite, thresholds, st.floats(1e-9, 1e-3))
def test_dead_zone_is_continuous_and_1_lipschitz(x, t, h):
    dz = DeadZone(t)
    step = (x + h) - x                                       # the increment as stored
    assert abs(float(dz(np.array(x + h))) - float(dz(np.array(x)))) <= step + 1e-12 * (
        1 + abs(x))


def test_per_joint_thresholds_and_torch():
    dz = DeadZone([2.0, 1.0])
    x = np.array([[3.0, 3.0], [-1.5, -1.5], [0.5, -0.5]])
    np.testing.assert_allclose(dz(x), [[1.0, 2.0], [0.0, -0.5], [0.0, 0.0]])
    xt = torch.tensor(x, dtype=torch.float64)
    np.testing.assert_allclose(dz(xt).numpy(), dz(x))
    for m in (Direct(), Scaled([0.15, 0.2]), Transparent()):
        np.testing.assert_allclose(m(xt).numpy(), m(x))
    np.testing.assert_allclose(Scaled(0.2)(x), 0.2 * x)
    np.testing.assert_array_equal(Transparent()(x), 0 * x)
    np.testing.assert_array_equal(Direct()(x), x)


def test_registry_and_validation():
    assert isinstance(strategy("dza", t_dz=1.0), DeadZone)
    with pytest.raises(ValueError, match="did you mean 'dza'"):
        strategy("dz")
    with pytest.raises(ValueError, match="non-negative"):
        DeadZone(-1.0)
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        Scaled(1.5)


@settings(max_examples=200, deadline=None)
@given(finite, finite, thresholds, thresholds)
def test_scalar_pair_path_equals_array_path(a, b, ta, tb):
    for m in (DeadZone([ta, tb]), Direct(), Scaled([0.15, 0.2]), Transparent()):
        np.testing.assert_allclose(m.pair(a, b), m(np.array([a, b])), rtol=0, atol=1e-12)
