"""Optional extras: import an extra's package lazily, or fail with one line naming it.

The core (``pip install emgdz``) needs none of these; each service imports its package
through :func:`require` at call time, so ``import emgdz`` stays light::

    ort = require("onnxruntime", "export")
"""

from __future__ import annotations

import importlib
from types import ModuleType

#: extra -> the packages it installs (pyproject.toml ``[project.optional-dependencies]``).
EXTRAS = {
    "export": ("onnx", "onnxruntime"),
    "sklearn": ("sklearn",),
    "slurm": ("submitit",),
    "live": ("pylsl",),
    "dask": ("dask.distributed",),
}


class MissingExtraError(ImportError):
    """An optional dependency is not installed; the message names the extra to install."""

    def __init__(self, module: str, extra: str):
        self.module = module
        self.extra = extra
        super().__init__(f"{module} is not installed: this feature needs the '{extra}' extra "
                         f"(pip install 'emgdz[{extra}]')")


def require(module: str, extra: str) -> ModuleType:
    """Import ``module`` or raise :class:`MissingExtraError` naming ``extra``."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingExtraError(module, extra) from exc


__all__ = ["EXTRAS", "MissingExtraError", "require"]
