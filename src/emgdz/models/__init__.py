"""EMG-to-torque models: the five feature extractors, stage-1 training, bounded heads.

The families are listed once, in :mod:`emgdz.models.families`. Importing this package
does not import torch (the CLI and the plots read the registry at start-up): the names
that need it (``FEATURES``, ``MODELS``, ``TrainedModel``, ``train_model``, ``JointBound``)
load :mod:`emgdz.models.train` on first use.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from emgdz.models.config import MODEL_NAMES, ModelConfig, model_config
from emgdz.models.families import FAMILIES, Family, family

if TYPE_CHECKING:
    from emgdz.models.nets import FEATURES
    from emgdz.models.train import JointBound, TrainedModel, train_model

    #: Model registry: name -> default config.
    MODELS: dict[str, ModelConfig]

_TRAIN = ("JointBound", "TrainedModel", "train_model")


def __getattr__(name: str) -> Any:
    """The torch-backed names, imported on first use (PEP 562)."""
    if name in _TRAIN:
        from emgdz.models import train  # lazy: torch (about 2 s) only when a model is used

        return getattr(train, name)
    if name == "FEATURES":
        from emgdz.models import nets  # lazy: torch (about 2 s) only when a model is used

        return nets.FEATURES
    if name == "MODELS":
        models = {n: model_config(n) for n in MODEL_NAMES}
        globals()["MODELS"] = models
        return models
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["FAMILIES", "FEATURES", "MODELS", "MODEL_NAMES", "Family", "JointBound",
           "ModelConfig", "TrainedModel", "family", "model_config", "train_model"]
