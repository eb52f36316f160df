"""Numpy kernels of the torch layers the families use (an LSTM cell, a 'same' 1-D
convolution), for the torch-free export (:mod:`emgdz.models.export`)."""

from __future__ import annotations

import numpy as np


def sigmoid(x: np.ndarray) -> np.ndarray:
    """The logistic function, written with ``tanh`` (no overflow for large ``|x|``).

    Parameters
    ----------
    x : ndarray
        Any shape.

    Returns
    -------
    ndarray
        ``1 / (1 + exp(-x))``, elementwise.
    """
    return 0.5 * (1.0 + np.tanh(0.5 * x))


def conv1d(seq: np.ndarray, W: np.ndarray, b: np.ndarray, pad: int) -> np.ndarray:
    """A 1-D convolution over time with 'same' zero padding (torch's ``Conv1d``).

    Parameters
    ----------
    seq : ndarray of shape (T, c_in)
        The input sequence, oldest sample first.
    W : ndarray of shape (c_out, c_in, k)
        Kernel.
    b : ndarray of shape (c_out,)
        Bias.
    pad : int
        Zeros added at each end of the sequence.

    Returns
    -------
    ndarray of shape (T, c_out)
    """
    T = seq.shape[0]
    k = W.shape[2]
    xp = np.vstack([np.zeros((pad, seq.shape[1])), seq, np.zeros((pad, seq.shape[1]))])
    cols = np.stack([xp[i:i + T] for i in range(k)], axis=2)      # (T, c_in, k)
    return np.einsum("tik,oik->to", cols, W) + b


def lstm_last(seq: np.ndarray, Wih: np.ndarray, Whh: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The last hidden state of a one-layer LSTM (torch's gate order i, f, g, o) started
    from zero state.

    Parameters
    ----------
    seq : ndarray of shape (T, n_in)
        The input sequence, oldest sample first.
    Wih : ndarray of shape (4 H, n_in)
        Input weights.
    Whh : ndarray of shape (4 H, H)
        Recurrent weights.
    b : ndarray of shape (4 H,)
        The sum of torch's two biases.

    Returns
    -------
    ndarray of shape (H,)
    """
    H = Whh.shape[1]
    h = np.zeros(H)
    c = np.zeros(H)
    for x in seq:
        g = Wih @ x + Whh @ h + b
        i, f, gg, o = (sigmoid(g[:H]), sigmoid(g[H:2 * H]), np.tanh(g[2 * H:3 * H]),
                       sigmoid(g[3 * H:]))
        c = f * c + i * gg
        h = o * np.tanh(c)
    return h
