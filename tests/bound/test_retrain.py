"""The bounded head against explicit gradient descent and least squares."""

import math

import numpy as np
import pytest

from emgdz.bound import BoundedLinearHead, l_b


def _data(n=400, m=7, seed=0, cond=1.0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, m - 1)) * np.geomspace(1, cond, m - 1)
    H = np.column_stack([np.tanh(X), np.ones(n)])
    y = H @ rng.normal(size=m) * 4 + rng.standard_t(4, size=n)
    return H, y


def _plain_gd(H, y, lr, steps, C, R, delta):
    a = np.zeros(H.shape[1])
    out = []
    n = H.shape[0]
    for _ in range(steps + 1):
        v = H @ a - y
        mae, na = np.abs(v).mean(), np.linalg.norm(a)
        out.append((mae, na, mae + 2 * C / math.sqrt(n) * na
                    + 3 * R * math.sqrt(math.log(2 / delta) / (2 * n))))
        a = a - lr * H.T @ v
    return np.array(out), a


@pytest.mark.parametrize("lr_factor, cond", [(1.0, 1.0), (1.9, 1.0), (0.5, 30.0)])
def test_trace_equals_plain_gradient_descent(lr_factor, cond):
    H, y = _data(cond=cond)
    lam = np.linalg.eigvalsh(H.T @ H).max()
    head = BoundedLinearHead(lr=lr_factor / lam, max_steps=3000, stop="min",
                             trace="full").fit(H, y)
    ref, a_end = _plain_gd(H, y, head.lr_, 3000, head.C_, head.R_, head.delta_)
    np.testing.assert_allclose(head.trace_.mae, ref[:, 0], rtol=0, atol=1e-10)
    np.testing.assert_allclose(head.trace_.norm_a, ref[:, 1], rtol=0, atol=1e-10)
    np.testing.assert_allclose(head.trace_.l_b, ref[:, 2], rtol=0, atol=1e-10)
    np.testing.assert_allclose(head.coef_at(3000), a_end, atol=1e-10)
    assert head.k_star_ == int(np.argmin(ref[:, 2]))


def test_first_increase_rule():
    H, y = _data(seed=3)
    head = BoundedLinearHead(max_steps=20000).fit(H, y)
    lb = head.trace_.l_b
    k = head.k_star_
    assert lb[k + 1] > lb[k] and (np.diff(lb[: k + 1]) <= 0).all()
    assert head.l_b_star_ == lb[k]
    assert head.l_b_star_ == pytest.approx(float(l_b(head.trace_.mae[k], head.trace_.norm_a[k],
                                                     C=head.C_, R=head.R_, n=400,
                                                     delta=0.05)))


def test_converges_to_least_squares():
    H, y = _data(n=300, m=5, seed=2)
    head = BoundedLinearHead(max_steps=200000, stop="min", trace="full").fit(H, y)
    ls = np.linalg.lstsq(H, y, rcond=None)[0]
    np.testing.assert_allclose(head.coef_at(200000), ls, atol=1e-8)


def test_defaults_and_validation():
    H, y = _data()
    head = BoundedLinearHead().fit(H, y)
    assert head.C_ == pytest.approx(np.linalg.norm(H, axis=1).max())
    assert head.R_ == pytest.approx(np.abs(y).max())
    assert head.lr_ == pytest.approx(1 / np.linalg.eigvalsh(H.T @ H).max())
    with pytest.raises(RuntimeError, match="not fitted"):
        BoundedLinearHead().predict(H)
    lam = np.linalg.eigvalsh(H.T @ H).max()
    with pytest.raises(ValueError, match="stable"):
        BoundedLinearHead(lr=2.0 / lam).fit(H, y)
    with pytest.raises(ValueError, match="stop"):
        BoundedLinearHead(stop="last").fit(H, y)
    with pytest.raises(ValueError, match="samples but y has"):
        BoundedLinearHead().fit(H, y[:-1])
    with pytest.raises(ValueError, match="non-finite"):
        BoundedLinearHead().fit(np.where(H > 0.9, np.nan, H), y)


def _problem(seed=0, n=400, m=6):
    rng = np.random.default_rng(seed)
    H = rng.standard_normal((n, m))
    y = H @ rng.standard_normal(m) + 0.5 * rng.standard_normal(n)
    return H, y


def test_R_rules_follow_their_definitions():
    from emgdz.bound import BoundedLinearHead, l_b

    H, y = _problem()
    base = BoundedLinearHead(max_steps=5000).fit(H, y)
    assert base.R_rule_ == "max-abs-y" and base.R_ == pytest.approx(np.abs(y).max())
    ball = BoundedLinearHead(R="norm-ball", max_steps=5000).fit(H, y)
    k = ball.k_star_
    assert ball.R_ == pytest.approx(np.abs(y).max() + ball.C_ * ball.trace_.norm_a[k])
    assert ball.l_b_star_ == pytest.approx(float(l_b(ball.trace_.mae[k],
                                                     ball.trace_.norm_a[k], C=ball.C_,
                                                     R=ball.R_, n=H.shape[0], delta=0.05)))
    assert ball.l_b_star_ > base.l_b_star_        # a larger R, a larger bound
    # |a^T h - y| <= R(k) on the training set, for the head it selected
    assert np.abs(H @ ball.coef_ - y).max() <= ball.R_
    res = BoundedLinearHead(R="train-max-residual", max_steps=5000).fit(H, y)
    assert res.R_ == pytest.approx(np.abs(H @ base.coef_ - y).max())
    assert res.l_b_star_ < base.l_b_star_
    user = BoundedLinearHead(R=7.5, max_steps=5000).fit(H, y)
    assert user.R_rule_ == "user" and user.R_ == 7.5
    with pytest.raises(ValueError, match="R"):
        BoundedLinearHead(R="huge").fit(H, y)


def test_a_shared_svd_gives_the_same_head():
    """The heads of several joints on the same features share one SVD of H (train.py):
    exactly the head computed with its own."""
    rng = np.random.default_rng(4)
    H = np.column_stack([rng.normal(size=(300, 5)), np.ones(300)])
    svd = np.linalg.svd(H, full_matrices=False)
    for _joint in range(2):
        y = H @ rng.normal(size=6) + rng.normal(0, 0.3, 300)
        own = BoundedLinearHead().fit(H, y)
        shared = BoundedLinearHead().fit(H, y, svd=svd)
        np.testing.assert_array_equal(own.coef_, shared.coef_)
        assert (own.k_star_, own.l_b_star_) == (shared.k_star_, shared.l_b_star_)
    with pytest.raises(ValueError, match="thin SVD"):
        BoundedLinearHead().fit(H[:200], y[:200], svd=svd)


def test_unfitted_head_raises_an_error_catchable_by_name():
    """The error is a module-level class (catchable by name), still a RuntimeError, and
    scikit-learn's NotFittedError when scikit-learn is installed."""
    from emgdz.bound.retrain import BoundedLinearHead, HeadNotFittedError

    with pytest.raises(HeadNotFittedError, match="not fitted"):
        BoundedLinearHead().predict(np.zeros((2, 3)))
    with pytest.raises(RuntimeError):
        BoundedLinearHead().predict(np.zeros((2, 3)))
    sk = pytest.importorskip("sklearn.exceptions")
    with pytest.raises(sk.NotFittedError):
        BoundedLinearHead().predict(np.zeros((2, 3)))
