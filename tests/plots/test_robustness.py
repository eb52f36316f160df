"""Figures of the robustness study: the data behind them is the draws table passed in, the
paper's values are marked, the shared style holds."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from emgdz.experiments import robustness as rb  # noqa: E402
from emgdz.plots.robustness import driver_heatmap, outcome_distributions  # noqa: E402
from tests.plots.test_paper import _check_style  # noqa: E402


@pytest.fixture(scope="module")
def draws():
    d = rb.sample_draws(16, seed=0)
    rng = np.random.default_rng(1)
    x = d[list(rb.RANGES)[0]]                  # any parameter
    d["isj_dza_tr"] = 1 + 0.5 * (x - x.mean()) + rng.normal(0, 0.02, 16)
    d["isj_da_tr"] = 1.2 + rng.normal(0, 0.1, 16)
    d["act_dza_vs_tr_pct"] = 20 * (x - x.median())
    d["act_dza_vs_da_pct"] = -5 + rng.normal(0, 3, 16)
    return rb.add_orderings(d)


def _points(ax):
    """(x, y) of the draws' markers in one panel (both scatter collections)."""
    offs = [c.get_offsets() for c in ax.collections if hasattr(c, "get_offsets")
            and len(c.get_offsets()) and c.get_offsets().shape[1] == 2
            and type(c).__name__ == "PathCollection"]
    return np.concatenate(offs) if offs else np.empty((0, 2))


def test_outcome_distributions_show_every_draw_and_the_paper(draws):
    fig = outcome_distributions(draws, rb.OUTCOMES, rb.ISJ_TOLERANCE)
    _check_style(fig)
    axes = fig.axes
    assert len(axes) == len(rb.OUTCOMES)
    for a, key in zip(axes, rb.OUTCOMES, strict=True):
        y = np.sort(_points(a)[:, 1])
        np.testing.assert_allclose(y, np.sort(draws[key].to_numpy()), rtol=1e-12)
        hlines = {round(float(ln.get_ydata()[0]), 6) for ln in a.get_lines()}
        ref = rb.OUTCOMES[key][1]
        assert (ref if ref is not None else 1.0) in hlines
    assert {-8.9, 0.0} <= {round(float(ln.get_ydata()[0]), 6) for ln in axes[2].get_lines()}
    assert {0.8, 1.0, 1.2} <= {round(float(ln.get_ydata()[0]), 6)
                               for ln in axes[0].get_lines()}
    k = int(draws.holds_act_dza_lt_tr.sum())
    assert f"(c) holds in {k}/16 draws" in axes[2].get_title()
    assert fig.legends, "one figure legend, outside the data"
    plt.close(fig)


def test_driver_heatmap_is_the_rank_correlation_table(draws):
    drv = rb.drivers(draws, list(rb.RANGES))
    fig = driver_heatmap(drv, rb.OUTCOMES)
    a = fig.axes[0]
    img = a.get_images()[0].get_array()
    want = drv.pivot(index="parameter", columns="outcome", values="rho").reindex(
        index=list(rb.RANGES), columns=list(rb.OUTCOMES)).to_numpy()
    np.testing.assert_allclose(np.ma.filled(img, np.nan), want, equal_nan=True)
    assert [t.get_text() for t in a.get_yticklabels()] == list(rb.RANGES)
    i, j = 0, list(rb.OUTCOMES).index("act_dza_vs_tr_pct")
    cell = [t.get_text() for t in a.texts if t.get_position() == (j, i)]
    assert cell == ["+1.00*"]                       # determined by it, significant
    plt.close(fig)
