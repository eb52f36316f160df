"""The scikit-learn estimator base, without making scikit-learn a core dependency.

With scikit-learn installed (the ``sklearn`` or ``dev`` extra), :class:`BaseEstimator` and
:class:`RegressorMixin` *are* ``sklearn.base.BaseEstimator`` and
``sklearn.base.RegressorMixin``: clone, pipelines, grid search, ``check_estimator`` and
the HTML repr work as for any scikit-learn estimator. Without it, a minimal stand-in with
the same ``get_params`` / ``set_params`` contract (parameters are the ``__init__``
arguments, stored unchanged) and R² ``score`` keeps the core usable.
"""

from __future__ import annotations

import importlib.util
import inspect
from collections.abc import Callable
from typing import Any

import numpy as np

if importlib.util.find_spec("sklearn") is not None:
    from sklearn.base import BaseEstimator, RegressorMixin
else:  # pragma: no cover - exercised only without scikit-learn

    class BaseEstimator:  # type: ignore[no-redef]
        """get_params / set_params as scikit-learn defines them (``__init__`` arguments)."""

        @classmethod
        def _get_param_names(cls) -> list[str]:
            sig = inspect.signature(cls.__init__)
            return sorted(p.name for p in sig.parameters.values()
                          if p.name != "self" and p.kind != p.VAR_KEYWORD)

        def get_params(self, deep: bool = True) -> dict:
            out: dict[str, object] = {}
            for name in self._get_param_names():
                value = getattr(self, name)
                if deep and hasattr(value, "get_params") and not isinstance(value, type):
                    out.update((f"{name}__{k}", v) for k, v in value.get_params().items())
                out[name] = value
            return out

        def set_params(self, **params):
            valid = self._get_param_names()
            for key, value in params.items():
                if key not in valid:
                    raise ValueError(f"invalid parameter {key!r} for estimator "
                                     f"{type(self).__name__}; valid parameters: {valid}")
                setattr(self, key, value)
            return self

        def __repr__(self) -> str:
            args = ", ".join(f"{k}={v!r}" for k, v in self.get_params(deep=False).items())
            return f"{type(self).__name__}({args})"

    class RegressorMixin:  # type: ignore[no-redef]
        """R² score, as ``sklearn.base.RegressorMixin.score``."""

        predict: Callable[..., Any]   # the estimator's own (declared only, as in sklearn)

        def score(self, X, y, sample_weight=None) -> float:
            y = np.asarray(y, dtype=float)
            p = np.asarray(self.predict(X), dtype=float).reshape(y.shape)
            w = np.ones(y.shape[0]) if sample_weight is None else np.asarray(sample_weight)
            w = w.reshape((-1,) + (1,) * (y.ndim - 1))
            ss_res = (w * (y - p) ** 2).sum(axis=0)
            ss_tot = (w * (y - np.average(y, axis=0, weights=w.ravel())) ** 2).sum(axis=0)
            return float(np.mean(1.0 - ss_res / ss_tot))


__all__ = ["BaseEstimator", "RegressorMixin"]
