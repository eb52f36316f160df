"""From trials to model inputs: delay, windows and normalisation."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view


def lag_samples(seconds: float, fs: float) -> int:
    """A duration in samples, ``round(seconds * fs)``.

    Parameters
    ----------
    seconds : float
        Duration (s).
    fs : float
        Sampling rate (Hz).

    Returns
    -------
    int
    """
    return int(round(float(seconds) * float(fs)))


def make_inputs(emg: np.ndarray, *, delay: int, window: int, sequence: bool,
                pad: bool = False) -> tuple[np.ndarray, int]:
    """Model inputs for every sample t whose history is complete.

    The input for t ends at EMG sample t - delay; sequence models see the ``window``
    samples ending there. Returns ``(X, first)`` where X[i] is the input of sample
    ``first + i``; with ``pad=True`` the record is edge-padded at the start so that
    ``first = 0``.

    Parameters
    ----------
    emg : array of shape (n_samples, n_muscles)
        Envelopes of one trial (MVC-normalised).
    delay : int
        Estimation delay (samples).
    window : int
        History length of sequence models (samples; ignored when not ``sequence``).
    sequence : bool
        Sequence inputs (windows, float32) rather than one sample per input (float64).
    pad : bool
        Edge-pad the start so every sample has an input.

    Returns
    -------
    X : ndarray of shape (n, window, n_muscles) or (n, n_muscles)
    first : int
        ``delay + window − 1`` (sequence) or ``delay``; 0 with ``pad``.

    Raises
    ------
    ValueError
        The trial is shorter than the model's history (without ``pad``).
    """
    emg = np.asarray(emg, dtype=np.float32 if sequence else float)
    need = delay + (window - 1 if sequence else 0)
    if pad and need:
        emg = np.concatenate([np.repeat(emg[:1], need, axis=0), emg])
    n = emg.shape[0] - need
    if n <= 0:
        raise ValueError(f"a trial of {emg.shape[0]} samples is shorter than the model's "
                         f"history of {need + 1} samples")
    if sequence:

        win = sliding_window_view(emg, window, axis=0)          # (N-w+1, ch, w)
        X = np.ascontiguousarray(win[: n].transpose(0, 2, 1))
    else:
        X = emg[: n]
    return X, (0 if pad else need)


def stack_trials(trials: Sequence, muscles: Sequence[str], *, delay: int, window: int,
                 sequence: bool, kind: str = "zero-phase"
                 ) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Inputs (envelopes of ``kind``) and torque targets of several trials; also the
    sample count per trial.

    Parameters
    ----------
    trials : sequence of Trial
        The trials (at least one).
    muscles : sequence of str
        Muscles in input order.
    delay, window, sequence :
        As :func:`make_inputs` (no padding).
    kind : {"zero-phase", "causal"}
        Which envelopes (:meth:`emgdz.data.Trial.envelopes`).

    Returns
    -------
    X : ndarray of shape (N, window, n_muscles) or (N, n_muscles)
        The inputs of every trial, concatenated.
    Y : ndarray of shape (N, n_joints)
        The torques ``tau`` (N·m) of the samples the inputs are for.
    counts : list of int
        Samples per trial (summing to N).

    Raises
    ------
    ValueError
        A muscle is missing, or a trial is shorter than the history (:func:`make_inputs`).
    """
    Xs, Ys, counts = [], [], []
    for tr in trials:
        X, first = make_inputs(tr.select_muscles(muscles, kind), delay=delay, window=window,
                               sequence=sequence)
        Xs.append(X)
        Ys.append(tr.tau[first:])
        counts.append(X.shape[0])
    return np.concatenate(Xs), np.concatenate(Ys), counts
