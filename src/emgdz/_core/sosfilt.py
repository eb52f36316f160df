"""``sosfilt`` along axis 0 with carried state, compiled (numba) when the ``fast`` extra is
installed.

:func:`scipy.signal.sosfilt` is the reference: on the 160-sample packets of the closed
loop and the real-time pipeline its Python wrapper (axis moves, copies, validation) costs
several times its filtering. :func:`sosfilt_axis0` runs the same transposed direct-form II
recursion as scipy's kernel, in the same order of operations (IEEE arithmetic, no fused
multiply-add), so its output equals scipy's bit for bit (a test pins it); without numba it
simply calls scipy.
"""

from __future__ import annotations

import numpy as np
from scipy import signal


def _df2t(sos, x, zi, y):
    """y[n, c] from x (n, ch) through the cascade ``sos`` (n_sec, 6), state zi
    (n_sec, 2, ch) updated in place (scipy's layout for axis=0). Each channel runs
    scipy's recursion with its operations in scipy's order; the channels are the
    innermost loop, so that their independent recursions overlap in the CPU instead of
    waiting on one another's latency (the same numbers, several times faster)."""
    n, ch = x.shape
    n_sec = sos.shape[0]
    for k in range(n):
        for c in range(ch):
            y[k, c] = x[k, c]
        for s in range(n_sec):
            b0, b1, b2, a1, a2 = sos[s, 0], sos[s, 1], sos[s, 2], sos[s, 4], sos[s, 5]
            for c in range(ch):
                x_cur = y[k, c]
                x_new = b0 * x_cur + zi[s, 0, c]
                zi[s, 0, c] = b1 * x_cur - a1 * x_new + zi[s, 1, c]
                zi[s, 1, c] = b2 * x_cur - a2 * x_new
                y[k, c] = x_new


def _kernel():
    """The compiled recursion or None (:func:`emgdz._core.jit.compiled`), imported on first
    use (numba's import costs ~1 s, which commands that never filter a packet should not
    pay)."""
    from emgdz._core import jit as _jit  # lazy: numba (importing this module does not load it)

    return _jit.compiled(_df2t)


def sosfilt_axis0(sos: np.ndarray, x: np.ndarray, zi: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """``signal.sosfilt(sos, x, axis=0, zi=zi)`` for float64 x of shape (n, ch): returns
    (y, zf) as scipy does (``zi`` is not modified). ``sos`` must be normalised (a0 = 1),
    as scipy's design functions return it."""
    kernel = _kernel()
    if kernel is None:
        return signal.sosfilt(sos, x, axis=0, zi=zi)
    x = np.ascontiguousarray(x, dtype=np.float64)
    zf = np.array(zi, dtype=np.float64, order="C")
    if x.ndim != 2 or zf.shape != (sos.shape[0], 2, x.shape[1]):
        return signal.sosfilt(sos, x, axis=0, zi=zi)
    y = np.empty_like(x)
    kernel(np.ascontiguousarray(sos, dtype=np.float64), x, zf, y)
    return y, zf


__all__ = ["sosfilt_axis0"]
