"""scikit-learn interface: check_estimator on EMGTorqueRegressor and BoundedLinearHead,
equality with train_model, cross-validation / grid search, and MAPIE conformal intervals.

Checks excluded, and why (everything else of ``check_estimator`` runs and passes):

* ``EMGTorqueRegressor("lstm", window=1, ...)``: ``check_regressors_train`` (R² > 0.5 on
  the check's generic data) is a training-quality check; this instance trains 2 epochs to
  keep the suite fast. The same check passes for 4HNN trained 40 epochs, below. The
  sequence instance uses ``window=1`` because the checks feed 2, 3 or 10 columns, and a
  sequence model reads ``window x n_muscles`` columns per row.
* ``BoundedLinearHead`` declares the ``poor_score`` tag (so ``check_regressors_train``
  tests fitting but not R² > 0.5): it stops at the first increase of L_B(k), which on the
  check's 200 samples is k* = 0 (the norm term of Eq. LB dominates); the bound, not the
  training fit, is its objective.
"""

import warnings

import numpy as np
import pytest

sklearn = pytest.importorskip("sklearn")

from sklearn.utils.estimator_checks import parametrize_with_checks  # noqa: E402

from emgdz.bound import BoundedLinearHead  # noqa: E402
from emgdz.models import model_config, train_model  # noqa: E402
from emgdz.sklearn import EMGTorqueRegressor, make_xy  # noqa: E402
from tests.models.test_train import FAST, synthetic_trials  # noqa: E402

LSTM_FAST = EMGTorqueRegressor("lstm", window=1, hidden=8, max_epochs=2, patience=2)


def _expected_failures(est):
    if est is LSTM_FAST:
        return {"check_regressors_train": "2-epoch training budget (suite speed); the check "
                "is about training quality and passes for 4HNN at 40 epochs"}
    return {}


@parametrize_with_checks([BoundedLinearHead(), EMGTorqueRegressor("4hnn", max_epochs=40),
                          LSTM_FAST], expected_failed_checks=_expected_failures)
def test_sklearn_compatible(estimator, check):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        check(estimator)


@pytest.mark.parametrize("name", ["4hnn", "cnn_lstm"])
def test_regressor_equals_train_model(name):
    trials = synthetic_trials()[:2]
    ref = train_model(trials, model=model_config(name, **FAST), random_state=3)
    X, y, groups = make_xy(trials, name)
    assert X.shape == (y.shape[0], ref.window * 8) and set(groups) == {0, 1}
    frac = (groups == 1).sum() / len(groups)          # train_model validates on the last trial
    est = EMGTorqueRegressor(name, **FAST, validation_fraction=frac, random_state=3).fit(X, y)
    np.testing.assert_allclose(est.model_.coef, ref.coef, rtol=0, atol=1e-12)
    np.testing.assert_allclose(est.l_b_star_, ref.l_b_star, rtol=1e-12)
    np.testing.assert_allclose(est.t_dz_, 2 * ref.l_b_star, rtol=1e-12)
    pred, first = ref.predict_emg(trials[0].emg, pad=False)
    np.testing.assert_allclose(est.predict(X[groups == 0]), pred, rtol=0, atol=1e-9)


def test_grid_search_and_group_cv():
    from sklearn.model_selection import GridSearchCV, GroupKFold, cross_val_score

    trials = synthetic_trials(n_trials=3)
    X, y, groups = make_xy(trials, "mvlr")
    scores = cross_val_score(EMGTorqueRegressor("mvlr"), X, y[:, 0], groups=groups,
                             cv=GroupKFold(3))
    assert scores.shape == (3,) and np.isfinite(scores).all()
    gs = GridSearchCV(EMGTorqueRegressor("4hnn", **FAST), {"hidden": [4, 8]},
                      cv=GroupKFold(3)).fit(X, y, groups=groups)
    assert gs.best_params_["hidden"] in (4, 8) and gs.best_estimator_.n_outputs_ == 2


def test_bad_settings_raise_one_line():
    X, y = np.random.default_rng(0).random((30, 6)), np.zeros(30)
    with pytest.raises(ValueError, match="window .* must be None or 1"):
        EMGTorqueRegressor("4hnn", window=5).fit(X, y)
    with pytest.raises(ValueError, match="not a multiple of window"):
        EMGTorqueRegressor("lstm", window=4).fit(X, y)
    with pytest.raises(ValueError, match="unknown model 'hnn4'"):
        EMGTorqueRegressor("hnn4").fit(X, y)


def test_mapie_split_conformal_on_emg_regressor():
    mapie = pytest.importorskip("mapie.regression")
    trials = synthetic_trials(n_trials=3, n=800)
    X, y, groups = make_xy(trials, "4hnn")
    y = y[:, 0]
    fit, cal, test = (groups == 0), (groups == 1), (groups == 2)
    est = EMGTorqueRegressor("4hnn", **FAST).fit(X[fit], y[fit])
    scr = mapie.SplitConformalRegressor(est, confidence_level=0.9, prefit=True)
    scr.conformalize(X[cal], y[cal])
    pred, pis = scr.predict_interval(X[test])
    np.testing.assert_allclose(pred, est.predict(X[test]), atol=1e-12)
    lo, hi = pis[:, 0, 0], pis[:, 1, 0]
    # split conformal: the half-width is the ceil(0.9 (n+1))-th absolute calibration residual
    res = np.sort(np.abs(y[cal] - est.predict(X[cal])))
    q = res[int(np.ceil(0.9 * (res.size + 1))) - 1]
    np.testing.assert_allclose(hi - pred, q, rtol=1e-9)
    np.testing.assert_allclose(pred - lo, q, rtol=1e-9)
    cover = np.mean((y[test] >= lo) & (y[test] <= hi))
    assert 0.75 < cover <= 1.0                     # exchangeable-ish trials: near 0.9
