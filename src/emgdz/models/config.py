"""Model settings (``configs/models/*.yaml``) as frozen dataclasses."""

from __future__ import annotations

from dataclasses import dataclass, replace

from emgdz._validation import lookup
from emgdz.config import load_yaml, packaged


@dataclass(frozen=True)
class ModelConfig:
    """Settings of one model family and its training.

    Attributes
    ----------
    family : str
        ``mvlr``, ``nlmap``, ``4hnn``, ``lstm`` or ``cnn_lstm``.
    delay : float
        Delay (s) of a model on zero-phase envelopes: the torque at t is estimated from EMG
        up to t - delay (the lab's electromechanical delay, facts §2: 0.1 s). A trained
        model stores the delay it resolved here.
    causal_delay : "auto" or float
        Delay on causal envelopes; ``"auto"`` picks it from the features
        (:func:`emgdz.models.delay.resolve_delay`).
    min_delay : float
        Least delay (s) ``"auto"`` may pick: the EMG packet period of the real-time
        pipeline (80 ms), so that every estimate is ready on schedule.
    max_lead : float
        Range (s) of the lead search of ``"auto"``.
    window : float
        Length of the EMG history read by sequence models (s); default 0.2.
    hidden : int
        Hidden width.
    max_epochs, patience, batch_size, lr, weight_decay :
        Stage-1 training (Adam, MSE, early stopping on the validation loss).
    delta : float
        Confidence of the bound (Eq. LB).
    R : str or float
        Rule for the loss bound R of Eq. (LB): ``max-abs-y`` (default), ``norm-ball``,
        ``train-max-residual`` or a number (:mod:`emgdz.bound.retrain`).
    max_steps : int
        Horizon of the bounded retraining.
    stop : str
        Early-stopping rule of the bounded retraining (``first`` or ``min``).
    """

    family: str = "4hnn"
    delay: float = 0.1
    causal_delay: str | float = "auto"
    min_delay: float = 0.08
    max_lead: float = 0.3
    window: float = 0.2
    hidden: int = 32
    max_epochs: int = 150
    patience: int = 12
    batch_size: int = 256
    lr: float = 3e-3
    weight_decay: float = 0.0
    delta: float = 0.05
    R: str | float = "max-abs-y"
    max_steps: int = 100_000
    stop: str = "first"

    @property
    def sequence(self) -> bool:
        return self.family in ("lstm", "cnn_lstm")


MODEL_NAMES = ("mvlr", "nlmap", "4hnn", "lstm", "cnn_lstm")
_ALIASES = {"cnn-lstm": "cnn_lstm", "cnnlstm": "cnn_lstm", "hnn": "4hnn", "4-hnn": "4hnn"}


def model_config(name: str, **overrides) -> ModelConfig:
    """The packaged config of a model family (``configs/models/<name>.yaml``) with overrides."""
    key = _ALIASES.get(name.lower(), name.lower())
    lookup({n: n for n in MODEL_NAMES}, key, "model")
    cfg = load_yaml(ModelConfig, packaged(f"models/{key}.yaml"))
    return replace(cfg, **overrides) if overrides else cfg
