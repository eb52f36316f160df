"""The compiled sosfilt equals scipy's bit for bit (the packets of the closed loop)."""

import numpy as np
import pytest
from scipy import signal

from emgdz._core.sosfilt import sosfilt_axis0


@pytest.mark.parametrize("n, ch", [(160, 8), (1, 3), (20, 10), (1000, 2)])
def test_equals_scipy_exactly(n, ch):
    rng = np.random.default_rng(n)
    for sos in (signal.butter(4, [20, 450], "bandpass", fs=2000, output="sos"),
                signal.butter(5, 3, fs=2000, output="sos"),
                signal.butter(2, 40, fs=1000, output="sos")):
        x = rng.standard_normal((n, ch))
        zi = rng.standard_normal((sos.shape[0], 2, ch))
        keep = zi.copy()
        y, zf = sosfilt_axis0(sos, x, zi)
        y_ref, zf_ref = signal.sosfilt(sos, x, axis=0, zi=zi)
        np.testing.assert_array_equal(y, y_ref)
        np.testing.assert_array_equal(zf, zf_ref)
        np.testing.assert_array_equal(zi, keep)          # the input state is not modified
