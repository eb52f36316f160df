"""The compiled EMG synthesis equals the numpy expression bit for bit.

Both paths draw the three noises with the same numpy generators in the same order and
leave ``u ** alpha``, ``exp`` and the crosstalk product to numpy; the compiled kernel runs
the rest (repeat, clip, the shaping filters, the exponent's arithmetic) in the numpy
expression's order with IEEE arithmetic, so the raw EMG and the carried filter states are
compared with ``assert_array_equal`` (not a tolerance).
"""

from __future__ import annotations

import numpy as np
import pytest

from emgdz._core import jit as _jit
from emgdz.sim.emg_synth import EMGSynth, EMGSynthParams

needs_jit = pytest.mark.skipif(not _jit.ENABLED, reason="numba not installed or EMGDZ_JIT=0")


def _excitation(n, seed):
    rng = np.random.default_rng(seed)
    u = np.clip(rng.uniform(-0.2, 1.2, (n, 10)), 0, 1) if seed % 2 else rng.random((n, 10))
    u[0, :3] = (0.0, 1.0, -0.0)
    return u


def _chunks(synth, u, sizes):
    out, i = [], 0
    for m in sizes:
        out.append(synth(u[i:i + m]))
        i += m
    return np.concatenate(out)


@needs_jit
@pytest.mark.parametrize("params", [EMGSynthParams(), EMGSynthParams(alpha=0.5, kappa=0.9),
                                    EMGSynthParams(alpha=1.0, band=(20.0, 400.0))])
def test_compiled_synthesis_is_bit_identical(monkeypatch, params):
    u = _excitation(64, 3)
    sizes = [8, 8, 1, 15, 32]                         # packets of the loop, and odd ones
    gains, noise = np.linspace(0.5, 1.5, 8), np.full(8, 0.01)
    fast_synth = EMGSynth(100.0, gains, noise, np.random.default_rng(7), params)
    fast = _chunks(fast_synth, u, sizes)
    monkeypatch.setattr(_jit, "ENABLED", False)
    ref_synth = EMGSynth(100.0, gains, noise, np.random.default_rng(7), params)
    ref = _chunks(ref_synth, u, sizes)
    assert fast.shape == ref.shape == (64 * 20, 8) and np.abs(ref).max() > 0.1
    np.testing.assert_array_equal(fast, ref)
    np.testing.assert_array_equal(fast_synth._zw, ref_synth._zw)
    np.testing.assert_array_equal(fast_synth._zz, ref_synth._zz)
    # and chunking does not matter on the compiled path either
    one = EMGSynth(100.0, gains, noise, np.random.default_rng(7), params)
    monkeypatch.setattr(_jit, "ENABLED", True)
    np.testing.assert_array_equal(one(u), ref)


@needs_jit
def test_compiled_synthesis_nan_excitation_propagates(monkeypatch):
    u = _excitation(8, 2)
    u[3, 4] = np.nan
    a = EMGSynth(100.0, np.ones(8), np.full(8, 0.01), np.random.default_rng(1))(u)
    monkeypatch.setattr(_jit, "ENABLED", False)
    b = EMGSynth(100.0, np.ones(8), np.full(8, 0.01), np.random.default_rng(1))(u)
    np.testing.assert_array_equal(a, b)
    assert np.isnan(a).any()


def test_emg_synth_is_a_compiled_source():
    assert "sim/emg_synth.py" in _jit.SOURCES
