"""The user cache folder of emgdz: ``$EMGDZ_CACHE_DIR`` or ``~/.cache/emgdz``.

It holds what is costly to build and the same every time: the default cohort
(:func:`emgdz.evaluate.default_cohort`) and the human body models
(:func:`emgdz.sim.arm.human_arm_model`). Deleting it is always safe. (The compiled loop
has its own folder, by default ``~/.cache/emgdz/numba``: see :mod:`emgdz._core.jit`.)
"""

from __future__ import annotations

import os
from pathlib import Path


def cache_dir() -> Path:
    """``$EMGDZ_CACHE_DIR`` or ``~/.cache/emgdz`` (not created here)."""
    return Path(os.environ.get("EMGDZ_CACHE_DIR") or Path.home() / ".cache" / "emgdz")


__all__ = ["cache_dir"]
