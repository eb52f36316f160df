"""EMG-to-torque models: the five feature extractors, stage-1 training, bounded heads."""

from emgdz.models.config import MODEL_NAMES, ModelConfig, model_config
from emgdz.models.nets import FEATURES
from emgdz.models.train import JointBound, TrainedModel, train_model

#: Model registry: name -> default config.
MODELS = {name: model_config(name) for name in MODEL_NAMES}

__all__ = ["FEATURES", "MODELS", "MODEL_NAMES", "JointBound", "ModelConfig", "TrainedModel",
           "model_config", "train_model"]
