"""Live operation: the real-time pipeline on timestamped streams (LSL, extra ``live``).

:mod:`emgdz.live.runner` is transport-free (numpy only); :mod:`emgdz.live.lsl` imports
pylsl when called.
"""

from emgdz.live.runner import LiveRunner, StreamMonitor

__all__ = ["LiveRunner", "StreamMonitor"]
