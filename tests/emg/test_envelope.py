import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from emgdz.emg import EnvelopeParams, EnvelopeStream, envelope, mvc_from_recordings
from emgdz.emg.envelope import _padlen

FS = 2000.0


def _raw(n=8000, ch=3, seed=0):
    rng = np.random.default_rng(seed)
    amp = 1 + 0.8 * np.sin(2 * np.pi * 0.5 * np.arange(n) / FS)[:, None]
    return 0.3 + amp * rng.standard_normal((n, ch))


@settings(max_examples=25, deadline=None)
@given(st.lists(st.integers(1, 700), min_size=1, max_size=40), st.integers(0, 2**16))
def test_stream_in_random_chunks_equals_batch_causal(chunks, seed):
    x = _raw(n=6000, seed=seed)
    batch = envelope(x, FS, causal=True, mvc=[2.0, 1.0, 0.5])
    stream = EnvelopeStream(FS, 3, mvc=[2.0, 1.0, 0.5])
    out, i = [], 0
    sizes = iter(chunks * (6000 // max(1, sum(chunks)) + 1))
    while i < x.shape[0]:
        k = next(sizes)
        out.append(stream.process(x[i:i + k]))
        i += k
    got = np.vstack(out)
    assert got.shape == batch.shape
    np.testing.assert_allclose(got, batch, rtol=0, atol=1e-12)


def test_offline_envelope_equals_scipy_reference():
    """Independent reference: transfer-function (b, a) designs and ``filtfilt``."""
    x = _raw()
    p = EnvelopeParams()
    sos_bp, sos_lp, _ = p.design(FS)
    b1, a1 = signal.butter(4, [20, 450], btype="bandpass", fs=FS)
    b2, a2 = signal.butter(5, 3.0, btype="lowpass", fs=FS)
    y = signal.filtfilt(b1, a1, x - x.mean(axis=0), axis=0, padlen=_padlen(sos_bp))
    ref = signal.filtfilt(b2, a2, np.abs(y), axis=0, padlen=_padlen(sos_lp))[::20] / 1.7
    got = envelope(x, FS, mvc=1.7)
    # The band-pass agrees to ~1e-11. The (b, a) form of a 3 Hz order-5 low-pass at 2 kHz is
    # ill-conditioned (poles within 1e-2 of z = 1) and loses about 6 digits: measured
    # 2.6e-6 of the peak, so the cross-implementation tolerance is 1e-5 of the peak.
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-5 * np.abs(ref).max())


def test_causal_lags_zero_phase():
    x = _raw(n=20000, ch=1)
    off = envelope(x, FS)[:, 0]
    cau = envelope(x, FS, causal=True)[:, 0]
    lags = np.arange(0, 40)
    err = [np.mean((cau[50 + k:] - off[50:len(off) - k]) ** 2) for k in lags]
    assert np.argmin(err) > 2  # causal lags by several 10-ms samples


def test_mvc_normalisation_gives_unit_peak():
    mvc_rec = _raw(seed=3)
    mvc = mvc_from_recordings([mvc_rec], FS)
    assert np.allclose(envelope(mvc_rec, FS, mvc=mvc).max(axis=0), 1.0)


def test_nan_raises_naming_channel_and_count():
    x = _raw()
    x[10:13, 1] = np.nan
    x[5, 2] = np.inf
    with pytest.raises(ValueError, match=r"raw has non-finite .* BRA: 3, TRILong: 1"):
        envelope(x, FS, channels=["BRD", "BRA", "TRILong"])
    s = EnvelopeStream(FS, 3, channels=["a", "b", "c"])
    with pytest.raises(ValueError, match=r"chunk has non-finite .* b: 3"):
        s.process(x[:20])


def test_short_signal_raises_with_required_and_actual():
    with pytest.raises(ValueError, match=r"required \d+, actual 20"):
        envelope(_raw(n=20), FS)


@pytest.mark.parametrize("mvc, pattern", [
    ([1.0, 0.0, 1.0], r"bad: 1 \(0.0\)"),
    ([1.0, 1.0, -2.0], r"bad: 2 \(-2.0\)"),
    ([np.nan, 1.0, 1.0], r"bad: 0 \(nan\)"),
])
def test_bad_mvc_raises_per_channel(mvc, pattern):
    with pytest.raises(ValueError, match=pattern):
        envelope(_raw(), FS, mvc=mvc)
    with pytest.raises(ValueError, match=pattern):
        EnvelopeStream(FS, 3, mvc=mvc)


def test_cutoff_at_or_above_nyquist_raises():
    with pytest.raises(ValueError, match=r"band\[1\] \(h_freq\) \(500.0\) must be less than the "
                                         r"Nyquist frequency 500.0"):
        envelope(_raw(), 1000.0, band=(20.0, 500.0), fs_out=100.0)
    with pytest.raises(ValueError, match=r"Nyquist"):
        EnvelopeStream(800.0, 3, fs_out=100.0)


def test_non_integer_ratio_and_unknown_parameter():
    with pytest.raises(ValueError, match="must be a positive integer"):
        envelope(_raw(), FS, fs_out=300.0)
    with pytest.raises(TypeError, match="unknown envelope parameter"):
        envelope(_raw(), FS, cutoff=3)


def test_fast_block_path_matches_sosfilt_path():
    x = _raw(n=20000, ch=8)
    ref = envelope(x, FS, causal=True, mvc=np.full(8, 0.5))
    s = EnvelopeStream(FS, 8, mvc=np.full(8, 0.5), fast_blocks=True)
    got = np.vstack([s.process(x[i:i + 20]) for i in range(0, 20000, 20)])
    # block maps reassociate the filter arithmetic: ~1e-11 of the signal scale
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-10 * np.abs(ref).max())


def test_stream_align_keeps_the_output_grid_and_settle_samples():
    """align(p): the next input sample has phase p, so a stream restarted on a timestamped
    packet emits the outputs of its clock's fs_out grid; settle_samples is the low-pass
    step response's 5 % settling time in output samples."""
    from scipy import signal as sig

    from emgdz.emg import EnvelopeStream

    rng = np.random.default_rng(0)
    x = rng.standard_normal((400, 2))
    ref = EnvelopeStream(2000.0, 2, fs_out=100.0)
    full = ref.process(x)                         # outputs at inputs 0, 20, 40, ...
    s = EnvelopeStream(2000.0, 2, fs_out=100.0)
    s.align(15)                                   # a record that starts at clock index 15
    out = s.process(x[15:])
    assert out.shape[0] == 19                     # inputs 20, 40, ..., 380 of the clock
    assert full.shape[0] == 20
    n = s.settle_samples(0.05)
    y = sig.sosfilt(s._sos_lp, np.ones(4000))
    assert abs(y[n * 20:] - 1).max() <= 0.05 < abs(y[(n - 1) * 20: n * 20] - 1).max()
