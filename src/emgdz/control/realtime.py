"""The real-time assistance pipeline (paper Fig. control strategy), torch-free per tick.

    raw EMG chunks --EnvelopeStream (causal)--> envelopes at 100 Hz --numpy model-->
    τ̂_h --modulation (DZ/DA/SCA/TR)--> τ_r --watchdog--> zero-order hold at 1 kHz

The model estimates the torque at t from the EMG up to t − delay (the electromechanical
delay it was trained with, 0.1 s). Each estimate is therefore ready ``delay`` before the
moment it refers to, and the pipeline releases it on schedule: τ_r(t) is the modulated
estimate of τ_h(t), the quantity the guarantee is about. EMG may arrive in packets, as
long as a packet is younger than the delay. The watchdog (:mod:`emgdz.control.safety`)
ramps τ_r to 0 when the EMG goes stale or a feature/output is non-finite.
"""

from __future__ import annotations

import math

import numpy as np

from emgdz.control.safety import Watchdog
from emgdz.emg import EnvelopeStream


class AssistPipeline:
    """EMG -> τ_r for one subject's trained model.

    Parameters
    ----------
    model : emgdz.models.TrainedModel
    modulation : callable
        ``DeadZone(model.t_dz)``, ``Direct()``, ``Scaled(s)`` or ``Transparent()``.
    mvc : array of shape (n_muscles,)
        MVC normalisation of the envelope stream.
    fs_raw : float
        Raw EMG rate (Hz).
    tick_dt : float
        Control tick (s), 1e-3.
    watchdog : Watchdog, optional
    """

    def __init__(self, model, modulation, *, mvc, fs_raw: float = 2000.0,
                 tick_dt: float = 1e-3, watchdog: Watchdog | None = None):
        self.model = model
        self.modulation = modulation
        self.predictor = model.numpy_predictor()
        n_ch = len(model.muscles)
        self.stream = EnvelopeStream(fs_raw, n_ch, mvc=mvc, fs_out=model.fs,
                                     channels=model.muscles, fast_blocks=True)
        self.fs = float(model.fs)
        self.delay = int(model.delay)
        self.window = int(model.window)
        self.sequence = bool(model.config.sequence)
        self.ticks_per_sample = int(round(1.0 / (self.fs * tick_dt)))
        self.watchdog = watchdog or Watchdog(stale_after=0.1, dt=tick_dt)
        cap = 1 << max(8, (self.window + self.delay + 64).bit_length())
        self._env = np.zeros((cap, n_ch))     # ring buffer of envelope samples
        self._cap = cap
        self.n_env = 0                        # envelope samples received
        self._pending: dict[int, tuple[bool, tuple[float, float]]] = {}
        self.reset()

    def reset(self) -> None:
        self.stream.reset()
        self.watchdog.reset()
        self.n_env = 0
        self._pending.clear()

    # --- input side (100 Hz or packets) ---------------------------------------------------
    def push_raw(self, chunk: np.ndarray) -> None:
        """Feed a chunk of raw EMG (k, n_muscles); non-finite samples count as faults."""
        chunk = np.asarray(chunk, dtype=float)
        if chunk.ndim != 2 or chunk.shape[1] != self.stream.n_channels:
            raise ValueError(f"EMG chunk must have shape (k, {self.stream.n_channels}), got "
                             f"{chunk.shape}")
        if not np.isfinite(chunk).all():
            self.watchdog.sample(False)     # fault; the filter state skips the bad chunk
            return
        for row in self.stream.process(chunk, validate=False):   # checked above
            self._env[self.n_env % self._cap] = row
            self.n_env += 1
            self._predict_latest()

    def push_envelope(self, rows: np.ndarray) -> None:
        """Feed envelope samples (k, n_muscles) at the model rate, MVC-normalised, from a
        source that computes envelopes itself; a non-finite chunk counts as a fault."""
        rows = np.asarray(rows, dtype=float)
        if rows.ndim != 2 or rows.shape[1] != self.stream.n_channels:
            raise ValueError(f"envelope chunk must have shape (k, {self.stream.n_channels}), "
                             f"got {rows.shape}")
        if not np.isfinite(rows).all():
            self.watchdog.sample(False)
            return
        for row in rows:
            self._env[self.n_env % self._cap] = row
            self.n_env += 1
            self._predict_latest()

    def _predict_latest(self) -> None:
        j = self.n_env - 1                     # newest envelope sample index
        if j + 1 < self.window:
            return
        if self.sequence:
            idx = np.arange(j - self.window + 1, j + 1) % self._cap
            x = self._env[idx]
        else:
            x = self._env[j % self._cap]
        tau_hat = self.predictor.predict_into(x)
        t1, t2 = float(tau_hat[0]), float(tau_hat[1])
        # a NaN/inf anywhere in the features propagates to the output: one check suffices
        if math.isfinite(t1) and math.isfinite(t2):
            self._pending[j + self.delay] = (True, self.modulation.pair(t1, t2))
        else:
            self._pending[j + self.delay] = (False, (0.0, 0.0))

    # --- output side (1 kHz) -------------------------------------------------------------
    def tick(self, k: int) -> tuple[float, float]:
        """τ_r for control tick k (zero-order hold between 100 Hz samples)."""
        if k % self.ticks_per_sample == 0:
            i = k // self.ticks_per_sample
            item = self._pending.pop(i, None)
            if item is not None:
                self.watchdog.sample(item[0], item[1])
        self.watchdog.tick()
        out = self.watchdog.output()
        if not (math.isfinite(out[0]) and math.isfinite(out[1])):   # pragma: no cover
            return 0.0, 0.0
        return out
