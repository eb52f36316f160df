"""AssistPipeline.tick_block (the 1 kHz output side, a block of ticks in one call) against
the per-tick reference AssistPipeline.tick, on randomized packet and fault scenarios.

The block path runs the same float operations in the same order as ``tick`` and the
Watchdog methods, so every output is compared bit for bit (``assert_array_equal``), and
every piece of state after each block exactly: tick clock, stale flag, release ring,
fault counts, watchdog gain / armed / good / since / faults / last_valid. Three paths are
checked: the per-tick loop, the flat Python function ``_tick_block`` (runs without numba)
and, when numba is installed, the compiled ``tick_block``.
"""

from __future__ import annotations

import numpy as np
import pytest

from emgdz._core import jit as _jit
from emgdz.control import Direct
from emgdz.control import realtime as rt
from emgdz.control.realtime import AssistPipeline
from emgdz.control.safety import Watchdog
from emgdz.models import model_config, train_model
from tests.models.test_train import synthetic_trials

needs_jit = pytest.mark.skipif(not _jit.ENABLED, reason="numba not installed or EMGDZ_JIT=0")


@pytest.fixture(scope="module")
def model():
    return train_model(synthetic_trials()[:2], model=model_config("4hnn", max_epochs=5))


def _pipe(model, tau_limit):
    wd = Watchdog(stale_after=0.03, ramp_ticks=7, rearm_samples=3)
    return AssistPipeline(model, Direct(), mvc=np.ones(8), watchdog=wd, raw_limit=200.0,
                          tau_limit=tau_limit)


def _scenario(seed: int, n_ticks: int = 12000):
    """A list of (packet, start, k0, k1): push ``packet`` (None: nothing) at raw index
    ``start``, then run ticks k0..k1-1. Faults: lost packets (gaps, stale spells), NaN
    samples, raw spikes, envelope-range bursts, replays, tick jumps forward and back."""
    rng = np.random.default_rng(seed)
    events, k, prev = [], 0, None
    while k < n_ticks:
        length = int(rng.integers(1, 121))
        chunk = rng.standard_normal((2 * length, 8)) * (1 + 0.5 * np.sin(k / 300))
        u = rng.random()
        start = 2 * k
        if u < 0.05:
            chunk = None                               # lost packet
        elif u < 0.07:
            chunk[int(rng.integers(chunk.shape[0])), int(rng.integers(8))] = np.nan
        elif u < 0.08:
            chunk[0, 3] = 1e3                          # beyond raw_limit
        elif u < 0.10:
            chunk = chunk * 25.0                       # an envelope beyond env_limits
        elif u < 0.12 and prev is not None:
            chunk, start = prev                        # replayed
        if u >= 0.05:
            prev = (chunk, start)
        if rng.random() < 0.02:
            silence = int(rng.integers(40, 400))      # no packet for a while: stale
            events.append((None, 0, k, k + silence))
            k += silence
        k0 = k
        v = rng.random()
        if v < 0.04:
            k0 = k + int(rng.integers(1, 30))          # tick jump forward
        elif v < 0.06 and k > 10:
            k0 = k - int(rng.integers(1, 6))           # and back
        events.append((chunk, start, k0, k0 + length))
        k = k0 + length
    return events


def _state(p: AssistPipeline) -> dict:
    wd = p.watchdog
    return {"last_k": p._last_k, "stale": p._stale, "rel_i": p._rel_i.copy(),
            "rel_state": p._rel_state.copy(), "rel_v": p._rel_v.copy(),
            "faults": dict(p.fault_counts), "gain": wd.gain, "armed": wd.armed,
            "good": wd.good, "since": wd.since, "wd_faults": wd.faults,
            "last_valid": wd.last_valid, "last_index": p.last_index}


def _assert_state_equal(a: dict, b: dict) -> None:
    for key in a:
        if isinstance(a[key], np.ndarray):
            np.testing.assert_array_equal(b[key], a[key], err_msg=key)
        else:
            assert b[key] == a[key], key
            assert type(b[key]) is type(a[key]), key


def _run(pipe, events, how):
    pipe.reset()
    pipe.record(1500)
    outs = []
    for chunk, start, k0, k1 in events:
        if chunk is not None:
            pipe.push_raw(chunk, start)
        out = np.full((k1 - k0, 2), np.nan)
        if how == "tick":
            for k in range(k0, k1):
                out[k - k0] = pipe.tick(k)
        elif how == "flat":
            pipe._tick_flat(rt._tick_block, k0, k1, out)
        else:
            assert pipe.tick_block(k0, k1, out) is out
        outs.append((out, _state(pipe)))
    return outs


def _limit(model) -> float:
    """|τ̂_h| limit that declares about a tenth of the estimates invalid (output faults)."""
    pipe = _pipe(model, rt.TAU_LIMIT)
    _run(pipe, _scenario(99, 3000), "tick")
    hat = pipe.tau_hat_log[np.isfinite(pipe.tau_hat_log).all(axis=1)]
    return float(np.quantile(np.abs(hat).max(axis=1), 0.9))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_flat_block_equals_per_tick(model, seed):
    """The flat function (Python, no numba needed) gives the per-tick results bit for bit,
    and the scenario exercises every fault of the output side."""
    lim = _limit(model)
    events = _scenario(seed)
    ref = _run(_pipe(model, lim), events, "tick")
    flat = _run(_pipe(model, lim), events, "flat")
    for (a, sa), (b, sb) in zip(ref, flat, strict=True):
        np.testing.assert_array_equal(b, a)
        _assert_state_equal(sa, sb)
    final = ref[-1][1]
    for kind in ("stale", "nan", "raw_range", "feature_range", "output", "replay", "gap",
                 "tick_jump"):
        assert final["faults"][kind] > 0, kind
    out = np.concatenate([o for o, _ in ref])
    assert np.abs(out).max() > 0.05 and (out == 0).any()     # assisted, and transparent
    gains = np.diff([s["gain"] for _, s in ref])
    assert (gains > 0).any() and (gains < 0).any()           # re-arming and fault ramps
    assert final["wd_faults"] > 3


@needs_jit
@pytest.mark.parametrize("seed", [0, 3])
def test_compiled_block_equals_per_tick(model, seed):
    lim = _limit(model)
    events = _scenario(seed)
    ref = _run(_pipe(model, lim), events, "tick")
    fast = _run(_pipe(model, lim), events, "block")
    assert rt._tick_kernel() is not None and rt._tick_kernel() is not rt._tick_block
    for (a, sa), (b, sb) in zip(ref, fast, strict=True):
        np.testing.assert_array_equal(b, a)
        _assert_state_equal(sa, sb)


def test_block_falls_back_to_tick(model, monkeypatch):
    """Numba disabled, a watchdog subclass overriding a method, or an ``out`` that is not
    float64: the per-tick loop itself runs."""
    events = _scenario(4, 1500)
    ref = _run(_pipe(model, rt.TAU_LIMIT), events, "tick")
    monkeypatch.setattr(_jit, "ENABLED", False)
    assert rt._tick_kernel() is None
    calls = []
    pipe = _pipe(model, rt.TAU_LIMIT)
    orig = AssistPipeline.tick
    monkeypatch.setattr(pipe, "tick", lambda k: (calls.append(k), orig(pipe, k))[1])
    got = _run(pipe, events, "block")
    assert len(calls) == sum(k1 - k0 for _, _, k0, k1 in events)
    for (a, sa), (b, sb) in zip(ref, got, strict=True):
        np.testing.assert_array_equal(b, a)
        _assert_state_equal(sa, sb)
    monkeypatch.undo()

    class Loud(Watchdog):
        def tick(self):
            return super().tick()

    pipe = _pipe(model, rt.TAU_LIMIT)
    assert pipe._flat_ok(np.zeros((3, 2)))
    assert not pipe._flat_ok(np.zeros((3, 2), dtype=np.float32))
    pipe.watchdog = Loud(stale_after=0.03, ramp_ticks=7, rearm_samples=3)
    assert not pipe._flat_ok(np.zeros((3, 2)))
    got = _run(pipe, events, "block")
    for (a, sa), (b, sb) in zip(ref, got, strict=True):
        np.testing.assert_array_equal(b, a)
        _assert_state_equal(sa, sb)


def test_block_arguments(model):
    pipe = _pipe(model, rt.TAU_LIMIT)
    with pytest.raises(ValueError, match=r"out must be an array of shape \(5, 2\)"):
        pipe.tick_block(0, 5, np.zeros((4, 2)))
    with pytest.raises(ValueError, match=r"k1 \(2\) must be >= k0 \(3\)"):
        pipe.tick_block(3, 2, np.zeros((0, 2)))
    pipe.tick_block(0, 0, np.zeros((0, 2)))                 # nothing to do
    assert pipe._last_k is None


def test_jit_sources_hash_the_block_kernel():
    """The compiled kernel's file names the numba cache directory (edits recompile)."""
    assert "control/realtime.py" in _jit.SOURCES


def test_control_imports_without_numba():
    """The live code imports the pipeline: numba is loaded only on a first tick_block."""
    import subprocess
    import sys

    code = ("import sys, emgdz.control.realtime, emgdz.control.safety; "
            "print('numba' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["False"]
