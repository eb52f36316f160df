"""The model families: the one registry every other part reads.

A :class:`Family` carries what differs between families: its name and aliases, its label
in tables and figures, whether it reads a window of EMG (a sequence model), whether stage
1 trains it and whether its inputs are standardised, the feature extractor h(x) it builds
(a class of :mod:`emgdz.models.nets`), and its exporters (the numpy weights and features of
:mod:`emgdz.models.export`, the deployed features of :mod:`emgdz.models.onnx_export`).
:data:`FAMILIES` lists them in the paper's order, which is also the order of every table and
figure; :func:`family` resolves a name or alias.

Everything else derives from here: ``MODEL_NAMES`` and ``model_config``
(:mod:`emgdz.models.config`), ``nets.FEATURES``, the exporters, the plots' order and labels,
the default model list of ``emgdz evaluate`` and the CLI help. Adding a family is one entry
below (a subclass when its exporters differ), its network in :mod:`emgdz.models.nets` (when
it is new), its ``configs/models/<name>.yaml`` and its tests.

This module imports neither torch nor anything above :mod:`emgdz.models` (the CLI reads it
at start-up).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from emgdz._core.validation import lookup
from emgdz.models.numpy_ops import conv1d, lstm_last

if TYPE_CHECKING:
    import torch
    from torch import nn

Weights = dict[str, Any]


@dataclass(frozen=True)
class Family:
    """One model family and the behaviour that depends on it.

    Parameters
    ----------
    name : str
        Canonical name (lower case), the key of :data:`FAMILIES` and of
        ``configs/models/<name>.yaml``.
    label : str
        Name in tables and figures (e.g. ``"4HNN"``).
    features : str
        The feature-extractor class h(x) in :mod:`emgdz.models.nets`, built as
        ``cls(n_in, hidden=...)``.
    aliases : tuple of str
        Other accepted spellings (lower case).
    sequence : bool
        Whether the model reads a window of envelopes (batch, window, n_muscles) rather
        than one sample (batch, n_muscles).
    stage1 : bool
        Whether stage 1 trains h (False when h has no parameters: stage 2 refits the head
        from a = 0 anyway).
    standardise : bool
        Whether the inputs are standardised with the training statistics (False: kept in
        MVC units, e.g. NLMap's shape acts on [0, 1] activations).
    numpy_fast_path : bool
        Whether the numpy export has the preallocated one-sample and block paths
        (:meth:`~emgdz.models.export.NumpyPredictor.predict_into`).
    """

    name: str
    label: str
    features: str
    aliases: tuple[str, ...] = ()
    sequence: bool = False
    stage1: bool = True
    standardise: bool = True
    numpy_fast_path: bool = False

    def numpy_weights(self, sd: dict[str, np.ndarray]) -> Weights:
        """The weights the numpy features read, from the network's state dict.

        Parameters
        ----------
        sd : dict of str to ndarray
            ``TorqueModel.state_dict()`` in float64 numpy.

        Returns
        -------
        dict
            Weights by name (none for a parameter-free h).
        """
        return {}

    def numpy_features(self, w: Weights, x: np.ndarray) -> np.ndarray:
        """h(x) without the constant feature, in numpy, for one standardised input.

        Parameters
        ----------
        w : dict
            :meth:`numpy_weights`.
        x : ndarray of shape (n_muscles,) or (window, n_muscles)
            One input, normalised as in training.

        Returns
        -------
        ndarray of shape (m - 1,)
        """
        raise NotImplementedError(f"family {self.name!r} has no numpy export")

    def deployed_features(self, features: nn.Module) -> nn.Module:
        """The feature extractor of the exported ONNX graph (default: a copy of the
        trained one, in eval mode).

        Parameters
        ----------
        features : torch.nn.Module
            The trained ``TorqueModel.features``.

        Returns
        -------
        torch.nn.Module
        """
        return copy.deepcopy(features).eval()


class _Linear(Family):
    """h(x) = [x, 1]."""

    def numpy_features(self, w: Weights, x: np.ndarray) -> np.ndarray:
        return x


class _NLMap(Family):
    """The per-muscle exponential shape ``(exp(A x) - 1) / (exp(A) - 1)``."""

    def numpy_weights(self, sd: dict[str, np.ndarray]) -> Weights:
        return {"shape": sd["features.shape"]}

    def numpy_features(self, w: Weights, x: np.ndarray) -> np.ndarray:
        A = np.clip(w["shape"], -5.0, -1e-3)
        return np.expm1(A * x) / np.expm1(A)

    def deployed_features(self, features: nn.Module) -> nn.Module:
        return _nlmap_float64(features.get_parameter("shape"))


class _FNN(Family):
    """Hidden tanh layers ``features.net.<i>``."""

    def numpy_weights(self, sd: dict[str, np.ndarray]) -> Weights:
        idx = sorted({int(k.split(".")[2]) for k in sd if k.startswith("features.net.")})
        return {"layers": [(sd[f"features.net.{i}.weight"], sd[f"features.net.{i}.bias"])
                           for i in idx]}

    def numpy_features(self, w: Weights, x: np.ndarray) -> np.ndarray:
        h = x
        for W, b in w["layers"]:
            h = np.tanh(W @ h + b)
        return h


class _LSTM(Family):
    """An LSTM over the window, then a fully connected tanh layer on its last state."""

    def numpy_weights(self, sd: dict[str, np.ndarray]) -> Weights:
        return {"lstm": (sd["features.lstm.weight_ih_l0"], sd["features.lstm.weight_hh_l0"],
                         sd["features.lstm.bias_ih_l0"] + sd["features.lstm.bias_hh_l0"]),
                "fc": (sd["features.fc.0.weight"], sd["features.fc.0.bias"])}

    def numpy_features(self, w: Weights, x: np.ndarray) -> np.ndarray:
        h = lstm_last(self._sequence(w, x), *w["lstm"])
        W, b = w["fc"]
        return np.tanh(W @ h + b)

    def _sequence(self, w: Weights, x: np.ndarray) -> np.ndarray:
        """What the LSTM reads: the window itself."""
        return x


class _CNNLSTM(_LSTM):
    """Two ReLU 1-D convolutions over time before the LSTM."""

    def numpy_weights(self, sd: dict[str, np.ndarray]) -> Weights:
        w = super().numpy_weights(sd)
        w["convs"] = [(sd["features.conv.0.weight"], sd["features.conv.0.bias"], 2),
                      (sd["features.conv.2.weight"], sd["features.conv.2.bias"], 1)]
        return w

    def _sequence(self, w: Weights, x: np.ndarray) -> np.ndarray:
        seq = x
        for W, b, pad in w["convs"]:
            seq = np.maximum(conv1d(seq, W, b, pad), 0.0)
        return seq


def _nlmap_float64(shape: torch.Tensor) -> nn.Module:
    """NLMap's shape ``expm1(A x) / expm1(A)`` without ``expm1`` (no ONNX operator):
    ``exp(A x) - 1`` in float64, whose cancellation error (~1e-16) stays far below the
    float32 ``expm1`` of the torch model for any A in [-5, -1e-3].

    Parameters
    ----------
    shape : torch.Tensor of shape (n_muscles,)
        The trained shape A (clamped to [-5, -1e-3] as in training).

    Returns
    -------
    torch.nn.Module
        h(x) = [a(x), 1] in float64.
    """
    import torch  # lazy: torch (about 2 s) stays out of this registry's import
    from torch import nn

    class NLMapFloat64(nn.Module):
        def __init__(self, shape):
            super().__init__()
            self.register_buffer("A", torch.clamp(shape.detach().to(torch.float64),
                                                  -5.0, -1e-3))

        def forward(self, x):
            x = x.to(torch.float64)
            a = (torch.exp(self.A * x) - 1.0) / (torch.exp(self.A) - 1.0)
            return torch.cat([a, torch.ones_like(a[:, :1])], dim=1)

    return NLMapFloat64(shape)


#: The families in the paper's order (the order of every table and figure).
FAMILIES: dict[str, Family] = {f.name: f for f in (
    _Linear("mvlr", "MVLR", "MVLRFeatures", stage1=False, standardise=False),
    _NLMap("nlmap", "NLMap", "NLMapFeatures", standardise=False),
    _FNN("4hnn", "4HNN", "FNNFeatures", aliases=("hnn", "4-hnn"), numpy_fast_path=True),
    _LSTM("lstm", "LSTM", "LSTMFeatures", sequence=True),
    _CNNLSTM("cnn_lstm", "CNN-LSTM", "CNNLSTMFeatures", aliases=("cnn-lstm", "cnnlstm"),
             sequence=True),
)}


def aliases() -> dict[str, str]:
    """Every alias and the canonical name it stands for.

    Returns
    -------
    dict of str to str
    """
    return {a: f.name for f in FAMILIES.values() for a in f.aliases}


def canonical(name: str) -> str:
    """The canonical name of a family name or alias (case-insensitive), unchecked.

    Parameters
    ----------
    name : str
        A name or alias.

    Returns
    -------
    str
    """
    key = name.lower()
    return aliases().get(key, key)


def family(name: str) -> Family:
    """The family of a name or alias (case-insensitive).

    Parameters
    ----------
    name : str
        ``mvlr``, ``nlmap``, ``4hnn``, ``lstm``, ``cnn_lstm`` or an alias.

    Returns
    -------
    Family

    Raises
    ------
    ValueError
        For an unknown name, listing the valid ones with a close match.
    """
    return lookup(FAMILIES, canonical(name), "model")


def names_text() -> str:
    """The family names as a sentence fragment, e.g. for help texts.

    Returns
    -------
    str
        ``"mvlr, nlmap, 4hnn, lstm or cnn_lstm"``.
    """
    names = list(FAMILIES)
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} or {names[-1]}"


__all__ = ["FAMILIES", "Family", "aliases", "canonical", "family", "names_text"]
