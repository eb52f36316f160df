"""The five feature extractors h(x) (paper Sec. III-A-2). Each returns features of shape
(batch, m) whose last column is the constant 1, so that the linear head f = a^T h needs no
separate intercept (the bounded retraining fits exactly a^T h).

* MVLR (Camardella et al. 2021): h(x) = [x, 1].
* NLMap (Quesada et al. 2025): a per-muscle nonlinear EMG-to-activation shape
  ``(exp(A_i x_i) - 1) / (exp(A_i) - 1)`` (the Lloyd & Besier 2003 form, one learnt A_i per
  muscle), then linear.
* 4HNN (Zhang et al. 2020): four hidden layers of 32 tanh units.
* LSTM (Zhang et al. 2022): an LSTM block over the window, then fully connected layers.
* CNN-LSTM (Hoang et al. 2025): 1-D convolutions over time, an LSTM, fully connected
  layers.

Instantaneous models read x of shape (batch, n_muscles); sequence models (batch, window,
n_muscles).
"""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING

import torch
from torch import nn

from emgdz._core.validation import lookup
from emgdz.models.families import FAMILIES

if TYPE_CHECKING:
    from emgdz.models.config import ModelConfig


def _with_one(h: torch.Tensor) -> torch.Tensor:
    return torch.cat([h, torch.ones_like(h[:, :1])], dim=1)


class MVLRFeatures(nn.Module):
    sequence = False

    def __init__(self, n_in: int, **_):
        super().__init__()
        self.n_features = n_in + 1

    def forward(self, x):
        """h(x) = [x, 1].

        Parameters
        ----------
        x : torch.Tensor of shape (batch, n_muscles)
            Normalised envelopes (the training mean and std removed).

        Returns
        -------
        torch.Tensor of shape (batch, n_muscles + 1)
            The features, the last column the constant 1.
        """
        return _with_one(x)


class NLMapFeatures(nn.Module):
    sequence = False

    def __init__(self, n_in: int, **_):
        super().__init__()
        self.shape = nn.Parameter(torch.full((n_in,), -1.0))
        self.n_features = n_in + 1

    def forward(self, x):
        """h(x) = [(exp(A_i x_i) − 1) / (exp(A_i) − 1), 1], A_i clamped to [−5, −1e-3].

        Parameters
        ----------
        x : torch.Tensor of shape (batch, n_muscles)
            Normalised envelopes (the training mean and std removed).

        Returns
        -------
        torch.Tensor of shape (batch, n_muscles + 1)
            The features, the last column the constant 1.
        """
        A = torch.clamp(self.shape, -5.0, -1e-3)
        a = torch.expm1(A * x) / torch.expm1(A)
        return _with_one(a)


class FNNFeatures(nn.Module):
    sequence = False

    def __init__(self, n_in: int, hidden: int = 32, layers: int = 4, **_):
        super().__init__()
        mods, width = [], n_in
        for _layer in range(layers):
            mods += [nn.Linear(width, hidden), nn.Tanh()]
            width = hidden
        self.net = nn.Sequential(*mods)
        self.n_features = hidden + 1

    def forward(self, x):
        """h(x) = [tanh layers(x), 1].

        Parameters
        ----------
        x : torch.Tensor of shape (batch, n_muscles)
            Normalised envelopes (the training mean and std removed).

        Returns
        -------
        torch.Tensor of shape (batch, hidden + 1)
            The features, the last column the constant 1.
        """
        return _with_one(self.net(x))


class LSTMFeatures(nn.Module):
    sequence = True

    def __init__(self, n_in: int, hidden: int = 32, **_):
        super().__init__()
        self.lstm = nn.LSTM(n_in, hidden, batch_first=True)
        self.fc = nn.Sequential(nn.Linear(hidden, hidden), nn.Tanh())
        self.n_features = hidden + 1

    def forward(self, x):
        """h(x) = [fc(LSTM(x) at the last step), 1].

        Parameters
        ----------
        x : torch.Tensor of shape (batch, window, n_muscles)
            Normalised envelope windows (the training mean and std removed).

        Returns
        -------
        torch.Tensor of shape (batch, hidden + 1)
            The features, the last column the constant 1.
        """
        out, _ = self.lstm(x)
        return _with_one(self.fc(out[:, -1]))


class CNNLSTMFeatures(nn.Module):
    sequence = True

    def __init__(self, n_in: int, hidden: int = 32, channels: int = 16, **_):
        super().__init__()
        self.conv = nn.Sequential(
            nn.Conv1d(n_in, channels, kernel_size=5, padding=2), nn.ReLU(),
            nn.Conv1d(channels, channels, kernel_size=3, padding=1), nn.ReLU())
        self.lstm = nn.LSTM(channels, hidden, batch_first=True)
        self.fc = nn.Sequential(nn.Linear(hidden, hidden), nn.Tanh())
        self.n_features = hidden + 1

    def forward(self, x):
        """h(x) = [fc(LSTM(conv(x)) at the last step), 1].

        Parameters
        ----------
        x : torch.Tensor of shape (batch, window, n_muscles)
            Normalised envelope windows (the training mean and std removed).

        Returns
        -------
        torch.Tensor of shape (batch, hidden + 1)
            The features, the last column the constant 1.
        """
        z = self.conv(x.transpose(1, 2)).transpose(1, 2)
        out, _ = self.lstm(z)
        return _with_one(self.fc(out[:, -1]))


class TorqueModel(nn.Module):
    """Feature extractor + one linear head per joint (no bias: the constant feature)."""

    def __init__(self, features: nn.Module, n_joints: int = 2):
        super().__init__()
        self.features = features
        # n_features is the feature module's int attribute; nn.Module.__getattr__ types
        # every unknown attribute as Tensor | Module
        self.head = nn.Linear(features.n_features, n_joints, bias=False)  # type: ignore[arg-type]
        nn.init.zeros_(self.head.weight)

    def forward(self, x):
        """The linear head on the features, ``head(h(x))``.

        Parameters
        ----------
        x : torch.Tensor of shape (batch, n_muscles) or (batch, window, n_muscles)
            Normalised inputs of the feature extractor (its ``sequence`` decides which).

        Returns
        -------
        torch.Tensor of shape (batch, n_joints)
            Torque estimates (N·m, in the units of the training targets).
        """
        return self.head(self.features(x))


#: Family name -> feature-extractor class (:attr:`Family.features
#: <emgdz.models.families.Family.features>` names a class of this module).
FEATURES: dict[str, type[nn.Module]] = {
    name: getattr(sys.modules[__name__], fam.features) for name, fam in FAMILIES.items()}


def build_net(cfg: ModelConfig, n_in: int, n_joints: int) -> TorqueModel:
    """The network of a family: its feature extractor h (the class of :mod:`emgdz.models.nets`
    its :class:`~emgdz.models.families.Family` names) and a zero linear head.

    Parameters
    ----------
    cfg : ModelConfig
        The family (``cfg.family``) and its width (``cfg.hidden``).
    n_in : int
        Number of muscles.
    n_joints : int
        Number of joints (heads).

    Returns
    -------
    TorqueModel
    """
    features = getattr(sys.modules[__name__], lookup(FAMILIES, cfg.family, "model").features)
    feat = features(n_in, hidden=cfg.hidden)
    return TorqueModel(feat, n_joints)
