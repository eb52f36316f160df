"""The real-time assistance pipeline (paper Fig. control strategy), torch-free per tick.

    raw EMG chunks --EnvelopeStream (causal)--> envelopes at 100 Hz --numpy model-->
    τ̂_h --modulation (DZ/DA/SCA/TR)--> τ_r --watchdog--> zero-order hold at 1 kHz

The model estimates the torque at t from the EMG up to t − delay (the delay it was trained
with, ``model.delay``). The envelopes here are causal, so the model's bound covers them
only when it was trained on causal envelopes (``train_model(envelope="causal")``, the
default); a model trained on zero-phase envelopes is accepted with a warning. Each
estimate is ready ``delay`` before the moment it refers to, and the pipeline releases it on
schedule: τ_r(t) is the modulated estimate of τ_h(t), the quantity the guarantee is about.
EMG may arrive in packets no longer than the delay. The watchdog (:mod:`emgdz.control.safety`)
ramps τ_r to 0 when the EMG goes stale or a feature/output is non-finite.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from emgdz.control.safety import Watchdog
from emgdz.emg import EnvelopeStream

log = logging.getLogger("emgdz")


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
        if getattr(model, "envelope", "zero-phase") != "causal":
            log.warning("the model was trained on %s envelopes but the real-time pipeline "
                        "computes causal ones: its bound L_B* and T_dz do not cover the "
                        "online estimate", getattr(model, "envelope", "zero-phase"))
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
        self.tau_hat_log: np.ndarray | None = None
        self.reset()

    def reset(self) -> None:
        self.stream.reset()
        self.watchdog.reset()
        self.n_env = 0
        self._pending.clear()
        if self.tau_hat_log is not None:
            self.tau_hat_log.fill(np.nan)

    def record(self, n_samples: int) -> None:
        """Keep the online estimate τ̂_h of every 100-Hz sample i < ``n_samples`` in
        ``tau_hat_log[i]`` (N·m, NaN where none was made), preallocated here so that the
        loop itself does not allocate. Used to check the guarantee online."""
        self.tau_hat_log = np.full((int(n_samples), 2), np.nan)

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
        i = j + self.delay
        if self.tau_hat_log is not None and i < self.tau_hat_log.shape[0]:
            self.tau_hat_log[i, 0] = t1
            self.tau_hat_log[i, 1] = t2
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
