"""Surface-EMG synthesis (reference facts §4).

Raw EMG of muscle i at 2 kHz is amplitude-modulated noise::

    s_i(t) = u_i(t)^alpha · m_i(t) · w_i(t)
    raw    = diag(g) · (X s) + e

* u: neural excitation in [0, 1]; alpha < 1 (ASSUMED 0.8): amplitude grows slightly less
  than linearly with drive.
* w: unit-variance Gaussian noise band-passed to the sEMG spectrum (2nd-order 30-250 Hz).
* m: a slowly varying log-normal scale, ``exp(k(u) z - k(u)^2)`` with z low-passed at 15 Hz
  and ``k(u) = kappa (1 - u)``: few motor units are active at low force, so the signal is
  super-Gaussian (heavy-tailed) there and close to Gaussian near MVC.
* X: crosstalk between neighbouring muscles, including the unrecorded biceps heads into
  BRA/BRD; g: per-subject electrode gains; e: white electrode noise.

Only the 8 recorded muscles are returned; the biceps only leak in through crosstalk.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy import signal

from emgdz._core import jit as _jit
from emgdz._core.sosfilt import sosfilt_axis0
from emgdz.sim.muscles import MUSCLES, RECORDED

#: Crosstalk fractions (recorded muscle <- source muscle), ASSUMED.
CROSSTALK = {
    ("TRILong", "TRILat"): 0.12, ("TRILong", "TRIMed"): 0.12, ("TRILat", "TRIMed"): 0.15,
    ("TRILat", "TRILong"): 0.12, ("TRIMed", "TRILong"): 0.12, ("TRIMed", "TRILat"): 0.15,
    ("DELTAnt", "DELTMed"): 0.10, ("DELTMed", "DELTAnt"): 0.10, ("DELTMed", "DELTPost"): 0.10,
    ("DELTPost", "DELTMed"): 0.10, ("DELTPost", "TRILong"): 0.05,
    ("BRA", "BICLong"): 0.15, ("BRA", "BICShort"): 0.15, ("BRA", "BRD"): 0.08,
    ("BRD", "BRA"): 0.08, ("BRD", "BICShort"): 0.05,
}


@dataclass(frozen=True)
class EMGSynthParams:
    fs: float = 2000.0
    alpha: float = 0.8
    kappa: float = 0.6
    band: tuple[float, float] = (30.0, 250.0)
    scale_cutoff: float = 15.0


def crosstalk_matrix() -> np.ndarray:
    """X of shape (8, 10): recorded channel <- source muscle."""
    X = np.zeros((len(RECORDED), len(MUSCLES)))
    for i, m in enumerate(RECORDED):
        X[i, MUSCLES.index(m)] = 1.0
    for (dst, src), v in CROSSTALK.items():
        X[RECORDED.index(dst), MUSCLES.index(src)] = v
    return X


class EMGSynth:
    """Stateful raw-EMG synthesiser: feeding excitations in chunks of any sizes gives exactly
    the one-chunk result (filter states carried; the three noise sources come from three
    generators seeded from ``rng``, so the order of draws does not depend on chunking).

    Parameters
    ----------
    fs_u : float
        Rate of the excitations; ``params.fs / fs_u`` must be an integer.
    gains, noise_std : arrays of shape (8,)
        Electrode gains and electrode-noise std of the recorded channels.
    rng : numpy Generator
    """

    def __init__(self, fs_u: float, gains, noise_std, rng: np.random.Generator,
                 params: EMGSynthParams = EMGSynthParams()):
        self.params = params
        self.up = int(round(params.fs / fs_u))
        if abs(self.up * fs_u - params.fs) > 1e-9:
            raise ValueError(f"EMG rate {params.fs} must be an integer multiple of {fs_u}")
        self.gains = np.asarray(gains, dtype=float)
        self.noise_std = np.asarray(noise_std, dtype=float)
        # three independent streams seeded from ``rng``'s own draws: ``rng.spawn`` would
        # advance the SeedSequence shared by every generator built from it
        self._rng_w, self._rng_z, self._rng_e = (
            np.random.default_rng(int(k)) for k in rng.integers(0, 2**63, size=3))
        self._X = crosstalk_matrix().T
        self._sos_w = signal.butter(2, params.band, btype="bandpass", fs=params.fs,
                                    output="sos")
        self._sos_z = signal.butter(1, params.scale_cutoff, fs=params.fs, output="sos")
        n_src = len(MUSCLES)
        # start the shaping filters in their stationary state (a 400-sample warm-up)
        _, self._zw = signal.sosfilt(self._sos_w, self._rng_w.standard_normal((400, n_src)),
                                     axis=0, zi=np.zeros((self._sos_w.shape[0], 2, n_src)))
        _, self._zz = signal.sosfilt(self._sos_z, self._rng_z.standard_normal((400, n_src)),
                                     axis=0, zi=np.zeros((self._sos_z.shape[0], 2, n_src)))
        # unit-variance normalisation of the shaped noises (stationary std, computed once)
        self._w_scale = 1.0 / _stationary_std(self._sos_w)
        self._z_scale = 1.0 / _stationary_std(self._sos_z)

    def __call__(self, u: np.ndarray) -> np.ndarray:
        """Raw EMG of shape (n * up, 8) from excitations ``u`` of shape (n, 10).

        With numba (:mod:`emgdz._core.jit`), the elementwise work (repeat, clip, the
        log-normal scale's exponent) runs in one compiled call of :func:`_shape_block`, in
        the operations and order of the numpy expression below; the noise draws, the two
        shaping filters (:func:`~emgdz._core.sosfilt.sosfilt_axis0`), ``u ** alpha``, ``exp``
        and the crosstalk product stay the calls they are. The output is bit-identical to
        the numpy path (a test pins it)."""
        p = self.params
        u = np.asarray(u, dtype=float)
        if _jit.ENABLED and u.ndim == 2 and u.shape[1] == len(MUSCLES):
            return self._call_compiled(u)
        u = np.clip(np.repeat(u, self.up, axis=0), 0.0, 1.0)
        n, n_src = u.shape
        w, self._zw = sosfilt_axis0(self._sos_w, self._rng_w.standard_normal((n, n_src)),
                                    self._zw)
        z, self._zz = sosfilt_axis0(self._sos_z, self._rng_z.standard_normal((n, n_src)),
                                    self._zz)
        k = p.kappa * (1.0 - u)
        s = u ** p.alpha * np.exp(k * z * self._z_scale - k * k) * (w * self._w_scale)
        raw = (s @ self._X) * self.gains
        raw += self.noise_std * self._rng_e.standard_normal(raw.shape)
        return raw

    def _call_compiled(self, u: np.ndarray) -> np.ndarray:
        """:meth:`__call__` with its elementwise steps compiled (same draws, same values)."""
        p = self.params
        n, n_src = u.shape[0] * self.up, u.shape[1]
        w, self._zw = sosfilt_axis0(self._sos_w, self._rng_w.standard_normal((n, n_src)),
                                    self._zw)
        z, self._zz = sosfilt_axis0(self._sos_z, self._rng_z.standard_normal((n, n_src)),
                                    self._zz)
        uc = np.empty((n, n_src))
        _shape_block(np.ascontiguousarray(u), self.up, float(p.kappa), self._z_scale,
                     self._w_scale, uc, z, w)
        s = uc ** p.alpha * np.exp(z) * w
        raw = (s @ self._X) * self.gains
        raw += self.noise_std * self._rng_e.standard_normal(raw.shape)
        return raw


def _shape_block(u, up, kappa, z_scale, w_scale, uc, z, w):
    """The elementwise part of :meth:`EMGSynth.__call__` on one chunk, per 2-kHz sample
    r and source j: ``uc = clip(u[r // up], 0, 1)`` (as ``np.clip``), then, in place on
    the shaped noises, ``z <- k·z·z_scale − k·k`` with ``k = kappa·(1 − uc)`` and
    ``w <- w·w_scale``."""
    n, m = w.shape
    for r in range(n):
        row = r // up
        for j in range(m):
            x = u[row, j]                                   # np.clip(x, 0.0, 1.0)
            if not np.isnan(x):
                x = x if x > 0.0 else 0.0
                x = x if x < 1.0 else 1.0
            uc[r, j] = x
            k = kappa * (1.0 - x)
            z[r, j] = k * z[r, j] * z_scale - k * k
            w[r, j] = w[r, j] * w_scale


_shape_block = _jit.njit(_shape_block)


def _stationary_std(sos: np.ndarray) -> float:
    """Std of unit white noise through ``sos`` (from the impulse response energy),
    computed once per filter (every synthesiser of a run uses the same two)."""
    sos = np.ascontiguousarray(sos, dtype=float)
    return _stationary_std_of(sos.tobytes(), sos.shape)


@functools.lru_cache(maxsize=64)
def _stationary_std_of(sos_bytes: bytes, shape: tuple) -> float:
    sos = np.frombuffer(sos_bytes, dtype=float).reshape(shape).copy()
    imp = np.zeros(20000)
    imp[0] = 1.0
    return float(np.sqrt((signal.sosfilt(sos, imp) ** 2).sum()))


def synthesize(u: np.ndarray, fs_u: float, gains: np.ndarray, noise_std: np.ndarray,
               rng: np.random.Generator, params: EMGSynthParams = EMGSynthParams()
               ) -> np.ndarray:
    """Raw EMG of shape (n * fs / fs_u, 8) from excitations ``u`` of shape (n, 10) at ``fs_u``
    (one chunk of :class:`EMGSynth`).

    Parameters
    ----------
    u : array of shape (n, 10)
        Excitations in [0, 1] of the muscles in :data:`MUSCLES` order.
    fs_u : float
        Sampling rate of ``u``; ``params.fs / fs_u`` must be an integer.
    gains : array of shape (8,)
        Electrode gains (mV per unit drive) of the recorded channels.
    noise_std : array of shape (8,)
        Electrode noise std (mV).
    """
    return EMGSynth(fs_u, gains, noise_std, rng, params)(u)


def mvc_excitation(fs: float, group: str, level: np.ndarray, duration: float = 4.0
                   ) -> np.ndarray:
    """Excitation (n, 10) of an MVC trial: rest 1 s, ramp, hold maximal drive ``level`` for
    the muscles of ``group`` ('elbow' or 'shoulder'), rest.

    Parameters
    ----------
    fs : float
        Sampling rate of the excitation (Hz).
    group : {"elbow", "shoulder"}
        The muscles driven: the elbow's (BRD, BRA, TRIMed, TRILat, both biceps heads) or
        the shoulder's (the three deltoids, TRILong); the others stay at 0.
    level : array of shape (10,)
        Maximal drive in [0, 1] per muscle, in :data:`MUSCLES` order.
    duration : float
        Trial length (s): 1 s rest, a 0.3 s ramp up, the hold, a 0.3 s ramp down ending
        1 s before the end.

    Returns
    -------
    ndarray of shape (int(duration · fs), 10)
        Excitations in [0, 1].

    Raises
    ------
    KeyError
        If ``group`` is neither ``"elbow"`` nor ``"shoulder"``.
    """
    n = int(duration * fs)
    t = np.arange(n) / fs
    env = np.clip(np.minimum((t - 1.0) / 0.3, (duration - 1.0 - t) / 0.3), 0, 1)
    groups = {"elbow": ("BRD", "BRA", "TRIMed", "TRILat", "BICLong", "BICShort"),
              "shoulder": ("DELTAnt", "DELTPost", "DELTMed", "TRILong")}
    u = np.zeros((n, len(MUSCLES)))
    for m in groups[group]:
        i = MUSCLES.index(m)
        u[:, i] = env * level[i]
    return u
