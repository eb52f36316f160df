"""Stage 1 records its validation losses, and they tell what a smaller patience gives: the
epoch it stops at and the model it keeps (scripts/patience_study.py relies on this)."""

import numpy as np
import pytest

from emgdz.models import model_config, train_model
from emgdz.models.train import stopping_epoch
from tests.models.test_train import synthetic_trials


def test_stopping_epoch_counts_epochs_without_a_better_loss():
    losses = [1.0, 0.5, 0.6, 0.55, 0.4, 0.45, 0.47, 0.41]
    assert stopping_epoch(losses, 2) == (4, 2)       # 0.6, 0.55: two without beating 0.5
    assert stopping_epoch(losses, 3) == (8, 5)       # 0.4 at epoch 5, then three worse
    assert stopping_epoch(losses, 9) == (8, 5)       # never stops: the whole run
    assert stopping_epoch([0.5, 0.5 - 1e-7], 1) == (2, 1)   # within 1e-6 is not better
    assert stopping_epoch([], 3) == (0, 0)


@pytest.mark.parametrize("family", ["4hnn", "lstm"])
def test_a_smaller_patience_stops_where_the_recorded_losses_say(family):
    trials = synthetic_trials(n=300)[:2]
    cfg = dict(max_epochs=25, lr=0.02)
    long = train_model(trials, model=model_config(family, patience=8, **cfg))
    losses = long.info["val_loss"]
    assert len(losses) == long.info["epochs"]
    assert long.info["best_epoch"] == stopping_epoch(losses, 8)[1] >= 1
    assert losses[long.info["best_epoch"] - 1] == min(losses)
    checked_same = checked_other = False
    for p in (1, 2, 3, 5):
        stop, best = stopping_epoch(losses, p)
        short = train_model(trials, model=model_config(family, patience=p, **cfg))
        assert short.info["epochs"] == stop
        assert short.info["val_loss"] == losses[:stop]     # the same run, cut short
        assert short.info["best_epoch"] == best
        if best == long.info["best_epoch"]:
            # the same best epoch: the same weights, hence the same bounded heads
            np.testing.assert_array_equal(short.coef, long.coef)
            assert np.array_equal(short.l_b_star, long.l_b_star)
            checked_same = True
        else:
            assert not np.array_equal(short.coef, long.coef)
            checked_other = True
    # on these data both happen: p = 1 stops on an early best, p = 5 keeps the long run's
    assert checked_same and checked_other


def test_closed_form_models_record_no_epochs():
    m = train_model(synthetic_trials(n=200)[:2], model="mvlr")
    assert m.info["epochs"] == 0 and m.info["best_epoch"] == 0 and m.info["val_loss"] == []
