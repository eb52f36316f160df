"""Model settings (``configs/models/*.yaml``) as frozen dataclasses."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

from emgdz._core.validation import lookup
from emgdz._core.yamlcfg import load_yaml, packaged
from emgdz.models.families import FAMILIES, aliases, canonical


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

    def __post_init__(self) -> None:
        """Validate the values (one message naming the key), so that a bad setting fails
        before anything is trained or written."""

        def num(key, lo, hi, *, integer=False, lo_open=False):
            v = getattr(self, key)
            ok = isinstance(v, (int, float)) and not isinstance(v, bool)
            if ok and integer:
                ok = isinstance(v, int) or v.is_integer()
            if ok:   # an int beyond float range is compared exactly (no OverflowError)
                ok = (isinstance(v, int) or math.isfinite(v)) and (
                    v > lo if lo_open else v >= lo) and v <= hi
            if not ok:
                kind = "an integer" if integer else "a number"
                rng = f"{'(' if lo_open else '['}{lo}, {hi}]"
                raise ValueError(f"model.{key} ({v!r}) must be {kind} in {rng}")

        num("hidden", 1, 1024, integer=True)
        num("delay", 0.0, 0.5)
        num("min_delay", 0.0, 0.5)
        num("max_lead", 0.0, 2.0, lo_open=True)
        num("window", 0.0, 2.0, lo_open=True)
        num("max_epochs", 1, 1e6, integer=True)
        num("patience", 0, 1e6, integer=True)
        num("batch_size", 1, 1e7, integer=True)
        num("lr", 0.0, 10.0, lo_open=True)
        num("weight_decay", 0.0, 10.0)
        num("delta", 0.0, 1.0, lo_open=True)
        num("max_steps", 1, 1e9, integer=True)
        if self.delta >= 1.0:
            raise ValueError(f"model.delta ({self.delta}) must be < 1")
        if self.stop not in ("first", "min"):
            raise ValueError(f"model.stop ({self.stop!r}) must be 'first' or 'min'")
        if self.causal_delay != "auto":
            try:
                d = float(self.causal_delay)
            except (TypeError, ValueError):
                raise ValueError(f"model.causal_delay ({self.causal_delay!r}) must be 'auto' "
                                 "or a delay in seconds") from None
            if not (math.isfinite(d) and self.min_delay <= d <= 0.5):
                raise ValueError(f"model.causal_delay ({self.causal_delay!r}) must be 'auto' "
                                 f"or in [min_delay = {self.min_delay}, 0.5] s (the EMG "
                                 "packets must arrive before their estimates are due)")
        # lazy: pandas, pyarrow, scipy, sklearn (importing this module does not load it)
        from emgdz.bound.retrain import R_RULES

        if isinstance(self.R, str):
            if self.R not in R_RULES:
                raise ValueError(f"model.R ({self.R!r}) must be one of {list(R_RULES)} or a "
                                 "positive number")
        elif not (isinstance(self.R, (int, float)) and math.isfinite(self.R) and self.R > 0):
            raise ValueError(f"model.R ({self.R!r}) must be one of {list(R_RULES)} or a "
                             "positive number")

    @property
    def sequence(self) -> bool:
        """Whether the family reads a window of envelopes (:attr:`Family.sequence
        <emgdz.models.families.Family.sequence>`; False for an unknown family)."""
        fam = FAMILIES.get(self.family)
        return fam is not None and fam.sequence


#: The family names in the paper's order (:data:`emgdz.models.families.FAMILIES`).
MODEL_NAMES = tuple(FAMILIES)
_ALIASES = aliases()


def config_file(name: str) -> Path:
    """The packaged config file of a model family (``configs/models/<name>.yaml``): what
    :func:`model_config` reads, and a listed input of the sweeps' model jobs, so that a
    changed packaged config runs them again instead of reusing their results.

    Parameters
    ----------
    name : str
        A family name or alias (case-insensitive).

    Returns
    -------
    pathlib.Path
    """
    key = canonical(name)
    lookup(FAMILIES, key, "model")
    return packaged(f"models/{key}.yaml")


def model_config(name: str, **overrides) -> ModelConfig:
    """The packaged config of a model family (``configs/models/<name>.yaml``) with overrides.

    Parameters
    ----------
    name : str
        A family name or alias (case-insensitive).
    **overrides
        Fields of :class:`ModelConfig` to replace.

    Returns
    -------
    ModelConfig
    """
    cfg = load_yaml(ModelConfig, config_file(name))
    return replace(cfg, **overrides) if overrides else cfg
