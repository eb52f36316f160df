"""Content digests of nested results (tables, arrays, dicts), for skipping work whose inputs
have not changed (:meth:`emgdz.runs.RunDir.figure`).

Equal contents give equal digests however they were built (a table read back from disk, a
dict filled in another order); any changed value, type, shape, column or key changes it.
Objects of other types enter by their pickle, which can only make a digest differ where
contents are equal (redo the work), never the reverse.
"""

from __future__ import annotations

import hashlib
import pickle
from typing import Any

import numpy as np
import pandas as pd


def _feed(h, obj: Any) -> None:
    if obj is None or isinstance(obj, (bool, int, float, complex, str, bytes)):
        h.update(f"{type(obj).__name__}:{obj!r};".encode())
    elif isinstance(obj, np.generic) and not isinstance(obj, (np.datetime64, np.timedelta64)):
        _feed(h, obj.item())
    elif isinstance(obj, np.ndarray):
        h.update(f"ndarray:{obj.dtype.str}:{obj.shape};".encode())
        if obj.dtype.hasobject:
            for x in obj.ravel():
                _feed(h, x)
        else:
            h.update(np.ascontiguousarray(obj).tobytes())
    elif isinstance(obj, pd.DataFrame):
        h.update(f"DataFrame:{obj.shape};".encode())
        _feed(h, obj.index)
        for i in range(obj.shape[1]):
            _feed(h, obj.columns[i])
            _feed(h, obj.iloc[:, i])
    elif isinstance(obj, pd.Series):
        h.update(f"Series:{obj.dtype};".encode())
        _feed(h, obj.name)
        _feed(h, obj.index)
        _feed(h, obj.to_numpy())
    elif isinstance(obj, pd.Index):
        h.update(f"Index:{obj.dtype};".encode())
        _feed(h, obj.to_numpy())
    elif isinstance(obj, dict):
        h.update(f"dict:{len(obj)};".encode())
        for k in sorted(obj, key=repr):
            _feed(h, k)
            _feed(h, obj[k])
    elif isinstance(obj, (list, tuple)):
        h.update(f"{type(obj).__name__}:{len(obj)};".encode())
        for x in obj:
            _feed(h, x)
    elif isinstance(obj, (set, frozenset)):
        _feed(h, sorted(obj, key=repr))
    else:
        h.update(f"pickle:{type(obj).__module__}.{type(obj).__qualname__};".encode())
        h.update(pickle.dumps(obj, protocol=5))


def digest(*objs: Any) -> str:
    """SHA-256 (hex) of the contents of ``objs`` (module docstring)."""
    h = hashlib.sha256()
    _feed(h, list(objs))
    return h.hexdigest()


__all__ = ["digest"]
