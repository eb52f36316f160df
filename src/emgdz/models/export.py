"""A numpy export of a trained model, for inference without torch (the real-time loop).

Supports every family: linear layers + tanh, NLMap's exponential shape, LSTM cells and the
1-D convolutions, evaluated with numpy from the frozen weights. A test checks it against
the torch model to 1e-6.
"""

from __future__ import annotations

import numpy as np

from emgdz._core.validation import lookup
from emgdz.models.families import FAMILIES


class NumpyPredictor:
    """``predict(x)`` for one input (window, n_muscles) or (n_muscles,) -> τ̂ (n_joints,)."""

    def __init__(self, family, weights, x_mean, x_std, coef):
        self.family = family
        self._family = lookup(FAMILIES, family, "model")
        self.w = weights
        self.x_mean = x_mean
        self.x_std = x_std
        self.coef = coef
        self._inv_std = 1.0 / x_std
        if self._family.numpy_fast_path:     # preallocated buffers: no allocation per call
            self._bufs = [np.empty(W.shape[0]) for W, _ in weights["layers"]]
            self._x = np.empty(x_mean.shape)
            self._h1 = np.empty(coef.shape[0])
            self._h1[-1] = 1.0
            self._out = np.empty(coef.shape[1])

    def predict_into(self, x: np.ndarray) -> np.ndarray:
        """4HNN fast path: τ̂ for one input (n_muscles,) in preallocated buffers (the array
        returned is reused by the next call).

        Parameters
        ----------
        x : ndarray of shape (n_muscles,)
            One raw (unnormalised) envelope sample, MVC-normalised; other families: any
            input :meth:`predict` takes.

        Returns
        -------
        ndarray of shape (n_joints,)
            τ̂ (N·m); for the fast path a buffer overwritten by the next call (copy it to
            keep it); other families: :meth:`predict`.
        """
        if not self._family.numpy_fast_path:
            return self.predict(x)
        h = self._x
        np.subtract(x, self.x_mean, out=h)
        np.multiply(h, self._inv_std, out=h)
        for (W, b), buf in zip(self.w["layers"], self._bufs, strict=True):
            np.dot(W, h, out=buf)
            buf += b
            np.tanh(buf, out=buf)
            h = buf
        self._h1[:-1] = h
        return np.dot(self._h1, self.coef, out=self._out)

    def predict_block(self, x: np.ndarray) -> np.ndarray | None:
        """4HNN: τ̂ for k inputs (k, n_muscles) at once, (k, n_joints) — one matrix product
        per layer instead of k (the 8 samples of an EMG packet); None for other families.
        Equal to k calls of :meth:`predict_into` up to the summation order (~1e-15).

        Parameters
        ----------
        x : ndarray of shape (k, n_muscles)
            k raw envelope samples (MVC-normalised).

        Returns
        -------
        ndarray of shape (k, n_joints) or None
            τ̂ (N·m) per input; None for families without the fast path.
        """
        if not self._family.numpy_fast_path:
            return None
        h = (x - self.x_mean) * self._inv_std
        for W, b in self.w["layers"]:
            h = np.tanh(h @ W.T + b)
        return h @ self.coef[:-1] + self.coef[-1]

    def features(self, x: np.ndarray) -> np.ndarray:
        """h(x) with the constant feature, for one raw input.

        Parameters
        ----------
        x : array of shape (window, n_muscles) or (n_muscles,)
            One raw (unnormalised) input: a window for sequence families.

        Returns
        -------
        ndarray of shape (m,)
            The features h(x), the last one the constant 1.
        """
        x = (np.asarray(x, dtype=float) - self.x_mean) / self.x_std
        return np.append(self._family.numpy_features(self.w, x), 1.0)

    def predict(self, x: np.ndarray) -> np.ndarray:
        """τ̂ = h(x)ᵀ a for one raw input (:meth:`features` times the head's coefficients).

        Parameters
        ----------
        x : array of shape (window, n_muscles) or (n_muscles,)
            One raw (unnormalised) input.

        Returns
        -------
        ndarray of shape (n_joints,)
            τ̂ (N·m).
        """
        return self.features(x) @ self.coef


def export_numpy(model) -> NumpyPredictor:
    """Copy the frozen weights of a :class:`~emgdz.models.train.TrainedModel` to numpy.

    Parameters
    ----------
    model : TrainedModel
        A trained model (reads ``net``, ``config.family``, ``x_mean``, ``x_std``,
        ``coef``).

    Returns
    -------
    NumpyPredictor
        The same estimates as ``model`` (to 1e-6), float64, without torch.
    """
    sd = {k: v.detach().cpu().double().numpy() for k, v in model.net.state_dict().items()}
    fam = model.config.family
    w = lookup(FAMILIES, fam, "model").numpy_weights(sd)
    return NumpyPredictor(fam, w, model.x_mean.astype(float), model.x_std.astype(float),
                          model.coef.astype(float))
