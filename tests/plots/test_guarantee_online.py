"""The guarantee figures beyond the paper draw from small result sets: the data behind
them is what was passed; the shared style holds (units, one legend outside the data)."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402

from emgdz.plots import guarantee_online as g  # noqa: E402
from emgdz.plots.style import JOINTS  # noqa: E402


@pytest.fixture(scope="module")
def test_rows():
    rng = np.random.default_rng(1)
    rows = []
    for s in ("S1", "S2"):
        for m in ("mvlr", "4hnn"):
            for j in JOINTS:
                rows.append({"subject": s, "model": m, "joint": j, "n_test": 2000,
                             "diag_n_eff": rng.uniform(50, 150), "diag_acf_lag1": 0.99,
                             "p_ma_dza": rng.uniform(0.9, 1), "frac_zero_dza": 0.8,
                             "mean_abs_tau_r_dza": rng.uniform(0, 1)})
    return pd.DataFrame(rows)


def _units(fig):
    for a in fig.axes:                # every axis label carries its unit; a categorical
        for lab in (a.get_xlabel(), a.get_ylabel()):      # axis (models) has none
            assert not lab or "(" in lab, lab
    assert not any(a.get_legend() for a in fig.axes)     # one figure legend, outside
    assert fig.legends


def test_error_diagnostics_draws_each_subject_acf(test_rows):
    rng = np.random.default_rng(2)
    arrays = {s: {f"acf/{j}": 0.98 ** np.arange(201) for j in JOINTS}
              | {"tau_h": rng.normal(size=(400, 2)), "tau_hat": np.zeros((400, 2))}
              for s in ("S1", "S2")}
    fig = g.error_diagnostics(arrays, test_rows[test_rows.model == "4hnn"], model="4hnn")
    acf_ax = fig.axes[0]
    lines = [ln for ln in acf_ax.get_lines() if ln.get_label() == "one subject"]
    assert len(lines) == 2
    np.testing.assert_allclose(lines[0].get_ydata(), 0.98 ** np.arange(201))
    _units(fig)
    plt.close(fig)


def test_assistance_given_bars_are_means(test_rows):
    fig = g.assistance_given(test_rows)
    bars = [p.get_height() for p in fig.axes[1].patches]      # shoulder, % assisted
    assert bars == pytest.approx([20.0, 20.0])
    _units(fig)
    plt.close(fig)


def test_online_vs_offline_counts_the_bound():
    df = pd.DataFrame({"condition": ["dza", "da", "tr"], "l_b_star_shoulder": [3.0] * 3,
                       "online_l_test_shoulder": [1.0, 5.0, 2.0],
                       "l_b_star_elbow": [2.0] * 3, "online_l_test_elbow": [1.0, 1.0, 3.0]})
    fig = g.online_vs_offline(df)
    titles = " ".join(a.get_title() for a in fig.axes)
    assert "2/3 trials" in titles
    (dza,) = [c for c in fig.axes[0].collections if c.get_label().startswith("DZA")]
    np.testing.assert_allclose(dza.get_offsets(), [[3.0, 1.0]])
    _units(fig)
    plt.close(fig)
